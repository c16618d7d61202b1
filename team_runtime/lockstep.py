"""The lockstep clock protocol and the realtime watchdog (docs/design.md "Time model").

Pure logic: no bus, no threads.  The field side drives a
:class:`LockstepCoordinator`; each agent runs a :class:`LockstepParticipant`.

Lockstep, one tick::

    field                               participant p
    begin(k) ── publishes tick k ─────▶ on_tick(k)  → answers once for k
    answer(p, k) ◀──── command(k) ────
    complete()?  or  deadline passed → finish(): TickReport(missed = not answered)

An answer for an older tick (it missed its deadline) is *late*: counted, not
applied to the current tick.  Realtime mode does not wait; a
:class:`Watchdog` reports robots whose commands stopped for longer than its
timeout, and the field halts them.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass
from enum import Enum
from typing import Callable, Hashable, Iterable

Participant = Hashable


class Answer(str, Enum):
    """What the coordinator made of one answer."""

    ON_TIME = "on_time"  #: first answer of a registered participant for the current tick
    DUPLICATE = "duplicate"  #: a second answer for the current tick (ignored)
    LATE = "late"  #: an answer for an earlier tick (ignored, counted)
    EARLY = "early"  #: an answer for a tick not yet begun (ignored, counted)
    UNKNOWN = "unknown"  #: a participant that is not registered (ignored, counted)


@dataclass(frozen=True)
class TickReport:
    """The outcome of one lockstep tick."""

    tick: int
    answered: frozenset
    missed: frozenset  #: registered participants without an answer at the deadline
    waited_s: float  #: wall time from begin() to finish()
    timed_out: bool


class LockstepCoordinator:
    """Field side: wait for every registered participant's answer to tick k, or a deadline.

    ``deadline_s`` is the wall-clock budget per tick; ``clock`` is injectable
    for tests (default ``time.monotonic``).
    """

    def __init__(self, deadline_s: float, clock: Callable[[], float] = time.monotonic):
        if not deadline_s > 0:
            raise ValueError(f"lockstep deadline must be > 0 s, got {deadline_s!r}")
        self.deadline_s = float(deadline_s)
        self._clock = clock
        self.participants: set[Participant] = set()
        self.tick: int | None = None
        self._answered: set[Participant] = set()
        self._began = 0.0
        self.misses: Counter = Counter()
        self.counts: Counter = Counter()  #: per Answer kind

    def register(self, p: Participant) -> None:
        """Add a participant; it is waited for from the next tick on (or this one if none answered yet)."""
        self.participants.add(p)

    def unregister(self, p: Participant) -> None:
        self.participants.discard(p)
        self._answered.discard(p)

    def begin(self, tick: int) -> None:
        if self.tick is not None and tick <= self.tick:
            raise ValueError(f"lockstep tick must increase: {tick} after {self.tick}")
        self.tick = tick
        self._answered = set()
        self._began = self._clock()

    def answer(self, p: Participant, tick: int) -> Answer:
        if p not in self.participants:
            kind = Answer.UNKNOWN
        elif self.tick is None or tick > self.tick:
            kind = Answer.EARLY
        elif tick < self.tick:
            kind = Answer.LATE
        elif p in self._answered:
            kind = Answer.DUPLICATE
        else:
            self._answered.add(p)
            kind = Answer.ON_TIME
        self.counts[kind] += 1
        return kind

    def unanswered(self) -> set:
        """The registered participants that have not answered the current tick yet."""
        return set(self.participants) - self._answered

    def complete(self) -> bool:
        """All registered participants answered the current tick."""
        return self.participants <= self._answered

    def time_left(self) -> float:
        """Seconds until the current tick's deadline (never negative)."""
        return max(0.0, self._began + self.deadline_s - self._clock())

    def finish(self) -> TickReport:
        """Close the current tick; participants that did not answer get a miss."""
        if self.tick is None:
            raise RuntimeError("finish() before begin()")
        missed = frozenset(self.participants - self._answered)
        for p in missed:
            self.misses[p] += 1
        return TickReport(
            tick=self.tick,
            answered=frozenset(self._answered & self.participants),
            missed=missed,
            waited_s=self._clock() - self._began,
            timed_out=bool(missed),
        )

    def wait(self, next_item: Callable[[float], object | None], on_item: Callable[[object], None]) -> TickReport:
        """Block until complete or deadline: ``next_item(timeout)`` yields inbox items, ``on_item`` handles them.

        ``on_item`` is expected to call :meth:`answer` for commands.
        """
        while not self.complete():
            left = self.time_left()
            if left <= 0.0:
                break
            item = next_item(left)
            if item is not None:
                on_item(item)
        return self.finish()


class LockstepParticipant:
    """Agent side: answer each tick exactly once, skip ticks that are already stale.

    ``on_tick(k)`` returns True when the agent should compute and publish its
    answer for tick ``k`` (the first time it sees ``k`` and ``k`` is newer
    than anything answered so far).
    """

    def __init__(self) -> None:
        self.last_answered: int | None = None
        self.skipped = 0

    def on_tick(self, tick: int, newest_seen: int | None = None) -> bool:
        if self.last_answered is not None and tick <= self.last_answered:
            return False
        if newest_seen is not None and newest_seen > tick:
            # a newer tick is already waiting: answering this one would be late
            self.skipped += 1
            return False
        self.last_answered = tick
        return True


class Watchdog:
    """Realtime mode: which participants have not been heard from for ``timeout_s``."""

    def __init__(self, timeout_s: float, clock: Callable[[], float] = time.monotonic):
        if not timeout_s > 0:
            raise ValueError(f"watchdog timeout must be > 0 s, got {timeout_s!r}")
        self.timeout_s = float(timeout_s)
        self._clock = clock
        self._last: dict[Participant, float] = {}

    def feed(self, p: Participant) -> None:
        self._last[p] = self._clock()

    def forget(self, p: Participant) -> None:
        self._last.pop(p, None)

    def expired(self, among: Iterable[Participant] | None = None) -> set[Participant]:
        now = self._clock()
        keys = self._last.keys() if among is None else among
        return {p for p in keys if now - self._last.get(p, -float("inf")) > self.timeout_s}
