"""The monitor's timeline over a recording: play, pause, seek, speed (pure: no network, no clock of its own).

:class:`Timeline` feeds a :class:`~.state.MonitorState` from a
:class:`~team_runtime.apps.recording.Recording` as if the field were live.
The time axis is the recording's receive time (``log_time``); a *position*
is seconds from the first message.  At position ``p`` the state holds
exactly what a live monitor would have held at that moment: the newest
clock, truth and telemetry per robot and the last referee events received
at or before ``start + p``.

Every method that depends on time takes the caller's wall clock ``now`` (s,
monotonic) so that tests drive it without sleeping.  While playing, the
position advances by ``speed`` seconds per wall second from the moment of
the last play, seek or speed change; at the end of the recording the
timeline pauses itself, and a play at the end starts from the beginning.
"""

from __future__ import annotations

import bisect
from typing import Any, Protocol

from team_runtime.keys import KeyExprError, parse

from .state import EVENTS_KEPT, MonitorState

SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)  #: the page's speed choices, x real time
MIN_SPEED, MAX_SPEED = SPEEDS[0], SPEEDS[-1]  #: accepted speed range, x real time
FED_KINDS = ("clock", "truth", "referee", "telemetry")  #: the keys a monitor subscribes to (the rest is skipped)


class TimelineError(ValueError):
    """A control the timeline cannot follow (a speed out of range, a position that is not a number)."""


class Messages(Protocol):
    """What the timeline needs of a recording (:class:`~team_runtime.apps.recording.Recording`)."""

    start_ns: int
    end_ns: int

    def __iter__(self): ...


class Timeline:
    """Replays the monitored messages of a recording into ``state``."""

    def __init__(self, recording: Messages, state: MonitorState, *, speed: float = 1.0):
        self.state = state
        self.start_ns = int(recording.start_ns)
        self.end_ns = int(recording.end_ns)
        self._items: list[tuple[str, int, bytes, str]] = []  # (key, t_ns, payload, kind), time order
        kinds: dict[str, str] = {}  # a recording has few keys and many messages: parse each key once
        for key, t, payload in recording:
            kind = kinds.get(key)
            if kind is None:
                try:
                    kind = kinds[key] = parse(key).kind
                except KeyExprError:
                    kind = kinds[key] = ""
            if kind in FED_KINDS:
                self._items.append((key, int(t), payload, kind))
        self._times = [t for _, t, _, _ in self._items]
        self._telemetry_keys = {k for k, _, _, kind in self._items if kind == "telemetry"}
        self.speed = self._check_speed(speed)
        self.playing = False
        self._pos_ns = self.start_ns  # position at the anchor
        self._anchor_wall = 0.0  # wall time (s) of the anchor while playing
        self._next = 0  # index of the first item not yet fed
        self.seek(0.0, 0.0)

    # ------------------------------------------------------------ queries

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9

    def position_ns(self, now: float) -> int:
        """Recording time (ns, receive clock) at wall time ``now``."""
        if not self.playing:
            return self._pos_ns
        return min(self.end_ns, self._pos_ns + int(round((now - self._anchor_wall) * self.speed * 1e9)))

    def position_s(self, now: float) -> float:
        return (self.position_ns(now) - self.start_ns) / 1e9

    def info(self, now: float) -> dict[str, Any]:
        """The timeline as the page shows it (part of every frame)."""
        return {"position_s": self.position_s(now), "duration_s": self.duration_s, "playing": self.playing,
                "speed": self.speed, "speeds": list(SPEEDS), "start_ns": self.start_ns}

    # ------------------------------------------------------------ controls

    def _check_speed(self, speed: Any) -> float:
        try:
            x = float(speed)
        except (TypeError, ValueError):
            raise TimelineError(f"speed must be a number, got {speed!r}") from None
        if not MIN_SPEED <= x <= MAX_SPEED:  # also false for NaN
            raise TimelineError(f"speed must be {MIN_SPEED:g}..{MAX_SPEED:g} x, got {speed!r}")
        return x

    def _anchor(self, now: float) -> None:
        self._pos_ns = self.position_ns(now)
        self._anchor_wall = now

    def play(self, now: float) -> None:
        if self.playing:
            return
        if self._pos_ns >= self.end_ns:
            self.seek(0.0, now)
        self.playing = True
        self._anchor_wall = now
        self._publish(now)

    def pause(self, now: float) -> None:
        if not self.playing:
            return
        self.advance(now)
        self._anchor(now)
        self.playing = False
        self._publish(now)

    def set_speed(self, speed: Any, now: float) -> None:
        x = self._check_speed(speed)
        self.advance(now)
        self._anchor(now)
        self.speed = x
        self._publish(now)

    def seek(self, position_s: Any, now: float) -> None:
        """Jump to ``position_s`` seconds from the start (clamped to the recording); playing goes on from there."""
        try:
            p = float(position_s)
        except (TypeError, ValueError):
            raise TimelineError(f"seek position must be a number of seconds, got {position_s!r}") from None
        if p != p:
            raise TimelineError("seek position must be a number of seconds, got NaN")
        t = min(self.end_ns, max(self.start_ns, self.start_ns + int(round(p * 1e9))))
        self._pos_ns, self._anchor_wall = t, now
        self._rebuild(t)
        self._publish(now)

    def advance(self, now: float) -> int:
        """Feed what was received up to the position at ``now``; pauses at the end.  Returns the messages fed."""
        if not self.playing:
            return 0
        t = self.position_ns(now)
        stop = bisect.bisect_right(self._times, t)
        n = 0
        for i in range(self._next, stop):
            key, _, payload, _ = self._items[i]
            self.state.on_sample(key, payload)
            n += 1
        self._next = max(self._next, stop)
        if t >= self.end_ns:
            self._pos_ns, self.playing = self.end_ns, False
        self._publish(now)
        return n

    # ------------------------------------------------------------ internals

    def _rebuild(self, t_ns: int) -> None:
        """The state at ``t_ns``: walk back from it for the newest of each kind, feed those in time order."""
        stop = bisect.bisect_right(self._times, t_ns)
        want_tel = set(self._telemetry_keys)
        have_clock = have_truth = False
        events = 0
        picked: list[int] = []
        for i in range(stop - 1, -1, -1):
            key, _, _, kind = self._items[i]
            if kind == "clock" and not have_clock:
                have_clock = True
            elif kind == "truth" and not have_truth:
                have_truth = True
            elif kind == "referee" and events < EVENTS_KEPT:
                events += 1
            elif kind == "telemetry" and key in want_tel:
                want_tel.discard(key)
            else:
                continue
            picked.append(i)
            if have_clock and have_truth and events >= EVENTS_KEPT and not want_tel:
                break
        self.state.clear()
        for i in reversed(picked):
            key, _, payload, _ = self._items[i]
            self.state.on_sample(key, payload)
        self._next = stop

    def _publish(self, now: float) -> None:
        self.state.set_timeline(self.info(now))
