"""Keyboard teleoperation: key mapping (pure), terminal byte parsing, the TTY reader and its refusal."""

from __future__ import annotations

import io
import os
import pty
import subprocess
import sys
import time

import pytest

from team_runtime.messages import CameraObject, Kick, ObjectKind, Perception, Pose2D
from team_runtime.specs import load_pitch, load_robot
from robot_agent.demonstrate import (
    KEYS,
    KeyReader,
    NotATerminalError,
    TeleopDemonstrator,
    TeleopState,
    apply_key,
    load_teleop_config,
    parse_keys,
    status_line,
)

AIBO = load_robot("aibo-ers7")
WALK = AIBO.walk
CFG = load_teleop_config()


def press(*keys: str, state: TeleopState | None = None) -> TeleopState:
    s = state or TeleopState()
    for k in keys:
        s = apply_key(s, k, WALK, CFG)
    return s


def test_arrows_step_forward_and_turn_within_the_walk_limits():
    f = CFG.forward_step_fraction * WALK.forward_max
    t = CFG.turn_step_fraction * WALK.turn_max
    assert press("up").forward == pytest.approx(f)
    assert press("up", "up", "down").forward == pytest.approx(f)
    assert press(*["up"] * 50).forward == pytest.approx(WALK.forward_max)
    assert press(*["down"] * 50).forward == pytest.approx(-WALK.backward_max)
    assert press("left").turn == pytest.approx(t) and press("right").turn == pytest.approx(-t)
    assert press(*["left"] * 50).turn == pytest.approx(WALK.turn_max)
    assert press("up", "down").forward == 0.0  # back to exactly zero, not -1e-17


def test_strafe_stop_kick_quit():
    s = CFG.strafe_step_fraction * WALK.strafe_max
    assert press("strafe_left").strafe == pytest.approx(s)
    assert press("strafe_right").strafe == pytest.approx(-s)
    st = press("up", "left", "strafe_left", "stop")
    assert (st.forward, st.strafe, st.turn) == (0.0, 0.0, 0.0)
    assert press("kick").kick and not press("up").kick
    q = press("up", "quit")
    assert q.quit and q.forward == 0.0
    with pytest.raises(ValueError, match="unknown teleop key 'jump'"):
        press("jump")
    assert set(KEYS) >= {"up", "down", "left", "right", "kick", "quit"}


def test_terminal_bytes_become_key_names():
    keys, rest = parse_keys(b"\x1b[A\x1b[B\x1b[C\x1b[D \x1bOA\x1b[1;2C\x1b[1;2Dadsq")
    assert keys == ["up", "down", "right", "left", "kick", "up", "strafe_right", "strafe_left",
                    "strafe_left", "strafe_right", "stop", "quit"]
    assert rest == b""
    # an arrow split across two reads waits for its end
    keys, rest = parse_keys(b"a\x1b[")
    assert keys == ["strafe_left"] and rest == b"\x1b["
    keys, rest = parse_keys(rest + b"A")
    assert keys == ["up"] and rest == b""
    # unknown sequences and letters are skipped
    keys, _ = parse_keys(b"x\x1b[15~z\x1b[1;5A q")
    assert keys == ["kick", "quit"]
    assert parse_keys(b"\x03")[0] == ["quit"]  # Ctrl-C in raw mode


def perception(k: int, objects=()) -> Perception:
    return Perception(k, k / 30, "blue", 1, 0.0, 0.2, 0.0, 0.0, 0.0, Pose2D(0.0, 0.0, 0.0), tuple(objects))


def test_demonstrator_commands_latched_speeds_a_single_kick_and_a_tracking_head():
    tele = TeleopDemonstrator(AIBO, load_pitch("four-legged"))
    tele.press(["up", "left", "kick"])
    ball = CameraObject(ObjectKind.BALL, 0.8, 0.6, 0.01)
    c1 = tele.step(perception(1, [ball]))
    c2 = tele.step(perception(2, [ball]))
    assert c1.kick is Kick.STRAIGHT and c2.kick is None
    assert c1.forward == c2.forward > 0.0 and c1.turn == c2.turn > 0.0
    assert c1.head_pan < 0.0  # the head turns towards the ball on the right of the image
    assert (c1.tick, c1.team, c1.number) == (1, "blue", 1)
    assert not tele.quit
    tele.press("quit")
    assert tele.quit


def test_reset_key_stops_the_robot_and_is_taken_once():
    tele = TeleopDemonstrator(AIBO, load_pitch("four-legged"))
    assert parse_keys(b"r")[0] == ["reset"] and parse_keys(b"R")[0] == ["reset"]
    tele.press(["up", "up"])
    assert not tele.take_reset()
    tele.press("reset")
    assert tele.state.forward == 0.0
    assert tele.take_reset() and not tele.take_reset()  # one reset query per press
    line = status_line(12, tele.state)
    assert "cases recorded:    12" in line and "forward +0.00 m/s" in line


def test_reader_refuses_when_stdin_is_not_a_terminal(tmp_path):
    with pytest.raises(NotATerminalError, match="not a TTY"):
        KeyReader(io.StringIO("up"))
    r, w = os.pipe()
    try:
        with os.fdopen(r) as pipe_in, pytest.raises(NotATerminalError, match="not a TTY"):
            KeyReader(pipe_in)
    finally:
        os.close(w)
    with open(tmp_path / "keys.txt", "w+") as f, pytest.raises(NotATerminalError):
        KeyReader(f)


def test_reader_refuses_in_a_subprocess_with_piped_stdin():
    """The check the agent relies on: a process whose stdin is a pipe gets the clear error."""
    code = (
        "from robot_agent.demonstrate import KeyReader, NotATerminalError\n"
        "try:\n    KeyReader()\nexcept NotATerminalError as e:\n    print('refused:', e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], input="", capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.startswith("refused: keyboard teleoperation needs an interactive terminal")


def test_reader_reads_arrow_keys_from_a_pseudo_terminal():
    master, slave = pty.openpty()
    try:
        with os.fdopen(slave, "rb", buffering=0, closefd=False) as tty_in:
            with KeyReader(tty_in) as reader:
                os.write(master, b"\x1b[A\x1b[A \x1b[D")
                keys = []
                deadline = time.monotonic() + 5.0
                while len(keys) < 4 and time.monotonic() < deadline:
                    keys += reader.read(timeout=0.2)
                assert keys == ["up", "up", "kick", "left"]
                assert reader.read(timeout=0.0) == []
                os.write(master, b"q")
                deadline = time.monotonic() + 5.0
                got = []
                while not got and time.monotonic() < deadline:
                    got = reader.read(timeout=0.2)
                assert got == ["quit"]
            # the terminal mode is restored on exit
            import termios

            assert termios.tcgetattr(slave)[3] & termios.ICANON
    finally:
        os.close(master)
        os.close(slave)
