"""Keyboard teleoperation: a person drives the robot from a terminal.

Paper 1 §3.3/§4.2 trains by joystick ("a person guides the robot using a
conventional joystick"); the issue asks for the terminal equivalent: arrow
keys drive and a kick key kicks.  The head is not driven by the person: active
vision (:class:`robot_agent.vision.ActiveVision`) keeps the camera on the
ball, as in the paper ("rather than including head motions in the case output,
we have simply developed a tracking function", §4.1).

Keys (a terminal reports key repeats while a key is held, but no releases, so
speeds are *latched*: each press changes the commanded speed by one step and
the robot keeps that speed until another key changes it):

==============  =====================================================
up / down       forward speed one step up / down (down past 0: backward)
left / right    turn one step left / right (counter-clockwise positive)
a / d           strafe one step left / right (also shift+left/right)
s               stop: all speeds to zero
space           kick straight (once, with the next command)
r               reset: the field server restarts its scenario (a new episode)
q               quit
==============  =====================================================

Layers, so that everything but the terminal is testable without one:

* :func:`parse_keys` — terminal bytes → key names (pure);
* :func:`apply_key` — (state, key) → new :class:`TeleopState` (pure);
* :class:`TeleopDemonstrator` — keys plus perceptions → Commands;
* :class:`KeyReader` — raw-mode (termios) non-blocking reader of a TTY; it
  refuses with :class:`NotATerminalError` when stdin is not a terminal.
"""

from __future__ import annotations

import os
import select
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO, Iterable

from team_runtime import config as _config
from team_runtime.messages import Command, Kick, ObjectKind, Perception
from team_runtime.specs import PitchSpec, RobotSpec, WalkSpec

from ..errors import require_spec
from ..vision import ActiveVision, VisionConfig
from .config import load_demonstrate_file

__all__ = [
    "KEYS",
    "HELP",
    "TeleopConfig",
    "load_teleop_config",
    "TeleopState",
    "apply_key",
    "parse_keys",
    "TeleopDemonstrator",
    "NotATerminalError",
    "KeyReader",
    "status_line",
]

#: Key names that :func:`apply_key` understands.
KEYS = ("up", "down", "left", "right", "strafe_left", "strafe_right", "stop", "kick", "reset", "quit")

HELP = (
    "arrows: up/down forward/backward, left/right turn | a/d or shift+arrows: strafe | "
    "s: stop | space: kick | r: reset the scenario | q: quit"
)

# Terminal byte sequences (ANSI/VT100 and xterm modifiers) -> key names.
_SEQUENCES = {
    b"\x1b[A": "up",
    b"\x1b[B": "down",
    b"\x1b[C": "right",
    b"\x1b[D": "left",
    b"\x1bOA": "up",  # application cursor mode
    b"\x1bOB": "down",
    b"\x1bOC": "right",
    b"\x1bOD": "left",
    b"\x1b[1;2C": "strafe_right",  # shift+right
    b"\x1b[1;2D": "strafe_left",  # shift+left
    b"\x1b[1;2A": "up",
    b"\x1b[1;2B": "down",
}
_SINGLE = {
    b"a": "strafe_left",
    b"A": "strafe_left",
    b"d": "strafe_right",
    b"D": "strafe_right",
    b"s": "stop",
    b"S": "stop",
    b" ": "kick",
    b"r": "reset",
    b"R": "reset",
    b"q": "quit",
    b"Q": "quit",
    b"\x03": "quit",  # Ctrl-C in raw mode
    b"\x04": "quit",  # Ctrl-D
}


@dataclass(frozen=True)
class TeleopConfig:
    """``[teleop]`` of ``demonstrate.toml``: speed steps as fractions of the walk limits."""

    forward_step_fraction: float
    strafe_step_fraction: float
    turn_step_fraction: float


def load_teleop_config(path: str | Path | None = None) -> TeleopConfig:
    """``[teleop]`` of ``demonstrate.toml``; ranges are :class:`~robot_agent.schemas.TeleopFile`'s."""
    return _config.build(TeleopConfig, load_demonstrate_file(path).teleop)


@dataclass(frozen=True)
class TeleopState:
    """Latched teleoperation speeds (robot frame): m/s, m/s, rad/s."""

    forward: float = 0.0
    strafe: float = 0.0
    turn: float = 0.0
    kick: bool = False  #: kick with the next command
    reset: bool = False  #: ask the field server for a reset (taken by :meth:`TeleopDemonstrator.take_reset`)
    quit: bool = False


def _step(v: float, d: float, lo: float, hi: float) -> float:
    out = min(max(v + d, lo), hi)
    return 0.0 if abs(out) < 1e-9 else out


def apply_key(state: TeleopState, key: str, walk: WalkSpec, cfg: TeleopConfig) -> TeleopState:
    """The state after one key press (pure); speeds stay within the walk limits.

    Raises ValueError for a key name not in :data:`KEYS`.
    """
    fs = cfg.forward_step_fraction * walk.forward_max
    ss = cfg.strafe_step_fraction * walk.strafe_max
    ts = cfg.turn_step_fraction * walk.turn_max
    if key == "up":
        return replace(state, forward=_step(state.forward, fs, -walk.backward_max, walk.forward_max))
    if key == "down":
        return replace(state, forward=_step(state.forward, -fs, -walk.backward_max, walk.forward_max))
    if key == "left":
        return replace(state, turn=_step(state.turn, ts, -walk.turn_max, walk.turn_max))
    if key == "right":
        return replace(state, turn=_step(state.turn, -ts, -walk.turn_max, walk.turn_max))
    if key == "strafe_left":
        return replace(state, strafe=_step(state.strafe, ss, -walk.strafe_max, walk.strafe_max))
    if key == "strafe_right":
        return replace(state, strafe=_step(state.strafe, -ss, -walk.strafe_max, walk.strafe_max))
    if key == "stop":
        return replace(state, forward=0.0, strafe=0.0, turn=0.0)
    if key == "kick":
        return replace(state, kick=True)
    if key == "reset":
        return replace(state, forward=0.0, strafe=0.0, turn=0.0, reset=True)
    if key == "quit":
        return replace(state, forward=0.0, strafe=0.0, turn=0.0, quit=True)
    raise ValueError(f"unknown teleop key {key!r}; known: {', '.join(KEYS)}")


def parse_keys(data: bytes) -> tuple[list[str], bytes]:
    """Split terminal input into key names; returns (keys, unfinished trailing bytes).

    Unknown bytes and sequences are skipped.  A lone ESC at the end is kept as
    unfinished (the rest of an arrow sequence may follow in the next read).
    """
    keys: list[str] = []
    i = 0
    while i < len(data):
        if data[i : i + 1] == b"\x1b":
            for seq in sorted(_SEQUENCES, key=len, reverse=True):
                if data.startswith(seq, i):
                    keys.append(_SEQUENCES[seq])
                    i += len(seq)
                    break
            else:
                rest = data[i:]
                if any(seq.startswith(rest) for seq in _SEQUENCES):
                    return keys, rest  # a prefix of a known sequence: wait for more
                # an unknown escape sequence: skip ESC and its CSI/SS3 body
                j = i + 1
                if j < len(data) and data[j : j + 1] in (b"[", b"O"):
                    j += 1
                    while j < len(data) and not (0x40 <= data[j] <= 0x7E):
                        j += 1
                    j += 1
                i = j
            continue
        name = _SINGLE.get(data[i : i + 1])
        if name is not None:
            keys.append(name)
        i += 1
    return keys, b""


class TeleopDemonstrator:
    """Key presses plus perceptions → commands; the head follows the ball.

    Requires: key names (:meth:`press`, e.g. from :class:`KeyReader`) and each
    perception (and the tracker's ball).  Provides: :meth:`step` → Command with the latched speeds,
    a straight kick once after the space key, and head targets from active
    vision; :attr:`quit` after q.
    """

    REQUIRES: tuple[str, ...] = ("Perception", "TrackedBall")
    PROVIDES: tuple[str, ...] = ("Command",)

    def __init__(
        self,
        robot: RobotSpec,
        pitch: PitchSpec,
        cfg: TeleopConfig | None = None,
        vision_cfg: VisionConfig | None = None,
    ):
        self.robot = require_spec(robot, RobotSpec, "robot")
        self.pitch = require_spec(pitch, PitchSpec, "pitch")
        self.cfg = cfg or load_teleop_config()
        self.vision = ActiveVision(self.robot, vision_cfg, self.pitch.ball_radius)
        self.state = TeleopState()
        self.behaviour = "teleop"

    @property
    def quit(self) -> bool:
        return self.state.quit

    def take_reset(self) -> bool:
        """True once after the reset key: the caller asks the field server's reset queryable."""
        if not self.state.reset:
            return False
        self.state = replace(self.state, reset=False)
        return True

    def press(self, keys: str | Iterable[str]) -> TeleopState:
        """Apply one key name or several, in order."""
        for k in [keys] if isinstance(keys, str) else keys:
            self.state = apply_key(self.state, k, self.robot.walk, self.cfg)
        return self.state

    def step(self, p: Perception, ball_estimate: tuple[float, float] | None = None, ball_lost: bool = False) -> Command:
        """The command answering ``p``: latched speeds, one-shot kick, head on the ball.

        ``ball_estimate`` (robot frame, m) lets the head look where the tracker
        believes the ball is when it is not in the image.
        """
        s = self.state
        head = self.vision.step(p, ObjectKind.BALL, ball_estimate, ball_lost)
        kick = Kick.STRAIGHT if s.kick else None
        if s.kick:
            self.state = replace(s, kick=False)
        return Command(
            p.tick, p.team, p.number, float(s.forward), float(s.strafe), float(s.turn), float(head.pan), float(head.nod), kick
        )

    __call__ = step


def status_line(cases: int, state: TeleopState) -> str:
    """The live line under the key help: cases recorded so far and the latched speeds."""
    return f"cases recorded: {cases:5d} | forward {state.forward:+.2f} m/s, strafe {state.strafe:+.2f} m/s, turn {state.turn:+.2f} rad/s"


class NotATerminalError(RuntimeError):
    """Keyboard teleoperation was asked for without an interactive terminal."""


class KeyReader:
    """Non-blocking raw-mode key reader for a terminal (termios; POSIX only).

    Use as a context manager: the terminal mode is restored on exit, also on
    errors.  ``read(timeout)`` returns the key names typed since the last call.
    Refuses with :class:`NotATerminalError` when the stream is not a TTY (a
    pipe, a file, a launcher without a terminal).
    """

    def __init__(self, stream: IO | None = None):
        self.stream = sys.stdin if stream is None else stream
        try:
            self.fd = self.stream.fileno()
        except (AttributeError, OSError, ValueError):
            self.fd = -1
        if self.fd < 0 or not os.isatty(self.fd):
            raise NotATerminalError(
                "keyboard teleoperation needs an interactive terminal, but stdin is not a TTY "
                "(it is a pipe, a file or a process without a terminal); run the agent in demonstrate "
                "mode from a terminal, or use the scripted expert demonstrator instead"
            )
        self._saved = None
        self._pending = b""

    def __enter__(self) -> "KeyReader":
        import termios
        import tty

        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)  # keys arrive one by one, no echo; output processing kept
        new = termios.tcgetattr(self.fd)
        new[3] &= ~(termios.ECHO | termios.ICANON | termios.ISIG)  # Ctrl-C arrives as a key (quit)
        termios.tcsetattr(self.fd, termios.TCSANOW, new)
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._saved is not None:
            import termios

            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
            self._saved = None

    def read(self, timeout: float = 0.0) -> list[str]:
        """Key names available within ``timeout`` seconds (wall clock; 0: do not wait)."""
        ready, _, _ = select.select([self.fd], [], [], max(timeout, 0.0))
        data = b""
        while ready:
            chunk = os.read(self.fd, 1024)
            if not chunk:
                break
            data += chunk
            ready, _, _ = select.select([self.fd], [], [], 0.0)
        keys, self._pending = parse_keys(self._pending + data)
        return keys
