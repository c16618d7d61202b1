"""Recording (perception instance, commanded motion) pairs at 4 Hz of simulated time.

Paper 1 §4.2: "During this stage, 4 cases per second were acquired, which is
fast enough considering the speed of the robot."  The camera delivers 30
frames per second, so the recorder keeps one (perception, command) pair per
sampling period.  Sampling follows ``Perception.sim_time`` (never the wall
clock), on a fixed grid ``t0 + k / rate`` anchored at the first perception:
a frame is taken when it is the first at or after the next grid instant, so
at 30 Hz the intervals alternate between 7 and 8 frames and the long-run rate
is exactly ``rate``, with no drift.

Requires: the stream of (Perception, Command) pairs that the demonstrator
produced (the command answering that perception: same tick, team and number).
Provides: :class:`DemoSample` records, in order, to a list and/or a callback
(for instance the CBR engine's case builder).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from team_runtime.messages import Command, Perception

from .config import load_demonstrate_file

__all__ = ["DemoSample", "Recorder", "load_recorder_rate"]

_EPS_S = 1e-9  # tolerance for float sim times on the sampling grid, s


def load_recorder_rate(path: str | Path | None = None) -> float:
    """``[recorder].rate_hz`` of ``demonstrate.toml``, Hz."""
    return load_demonstrate_file(path).recorder.rate_hz


@dataclass(frozen=True)
class DemoSample:
    """One demonstrated case before discretization.

    ``instance`` is what the optional ``instance_fn`` built from the
    perception (the CBR input instance), else None.
    """

    tick: int
    sim_time: float  #: s
    perception: Perception
    command: Command
    instance: Any = None


class Recorder:
    """Samples a 30 Hz (Perception, Command) stream at ``rate_hz`` of simulated time.

    ``instance_fn(perception)`` may turn each kept perception into the CBR
    input instance; ``sink(sample)`` receives each kept sample (for example to
    store it at once); ``keep`` (default True) also collects them in
    :attr:`samples`.
    """

    REQUIRES: tuple[str, ...] = ("Perception", "Command")
    PROVIDES: tuple[str, ...] = ("DemoSample",)

    def __init__(
        self,
        rate_hz: float | None = None,
        instance_fn: Callable[[Perception], Any] | None = None,
        sink: Callable[[DemoSample], None] | None = None,
        keep: bool = True,
    ):
        rate = load_recorder_rate() if rate_hz is None else float(rate_hz)
        if not (math.isfinite(rate) and rate > 0.0):
            raise ValueError(f"recording rate must be a positive number of Hz, got {rate_hz!r}")
        self.rate_hz = rate
        self.period = 1.0 / rate
        self.instance_fn, self.sink, self.keep = instance_fn, sink, keep
        self.samples: list[DemoSample] = []
        self.frames = 0  #: pairs stepped
        self._t0: float | None = None
        self._k = 0  # samples kept
        self._grid_k = 0  # index of the next grid instant
        self._last_time: float | None = None

    @property
    def recorded(self) -> int:
        """Samples kept so far (also those only sent to the sink)."""
        return self._k

    def restart(self) -> None:
        """Start a new grid at the next perception (a new episode or a clock reset); keeps samples."""
        self._t0, self._last_time, self._grid_k = None, None, 0

    def step(self, perception: Perception, command: Command) -> DemoSample | None:
        """Consider one pair; returns the sample when this frame is kept, else None."""
        if not isinstance(perception, Perception) or not isinstance(command, Command):
            raise TypeError(
                f"Recorder.step expects (Perception, Command), got ({type(perception).__name__}, {type(command).__name__})"
            )
        if command.tick != perception.tick or command.team != perception.team or command.number != perception.number:
            raise ValueError(
                f"command {command.team}/{command.number} tick {command.tick} does not answer "
                f"perception {perception.team}/{perception.number} tick {perception.tick}"
            )
        t = perception.sim_time
        if self._last_time is not None and t < self._last_time:
            raise ValueError(
                f"perception sim_time went backwards ({t} s after {self._last_time} s): call restart() for a new clock"
            )
        self.frames += 1
        self._last_time = t
        if self._t0 is None:
            self._t0 = t
            self._grid_k = 0
        due = self._t0 + self._grid_k * self.period
        if t + _EPS_S < due:
            return None
        # skip grid instants that fell into a gap of the stream (dropped frames)
        self._grid_k = max(self._grid_k + 1, int(math.floor((t - self._t0) / self.period + _EPS_S)) + 1)
        self._k += 1
        inst = self.instance_fn(perception) if self.instance_fn is not None else None
        sample = DemoSample(perception.tick, t, perception, command, inst)
        if self.keep:
            self.samples.append(sample)
        if self.sink is not None:
            self.sink(sample)
        return sample
