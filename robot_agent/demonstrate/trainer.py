"""A demonstrator that learns its robot's systematic turn drift and steers against it (paper 1 §3.3).

Paper 1 §3.3: "a supervisor guiding a limping legged robot would naturally
compensate any associated route deviation to achieve a straight trajectory,
so the robot would learn that it has to steer slightly in a given direction
to reach a goal in front of it".  The scripted expert
(:class:`~robot_agent.demonstrate.expert.ScriptedExpert`) steers by what it
sees each frame, so it corrects a drift only after the drift has moved the
ball in the image; a person who has driven the robot for a while also knows
*that* it drifts and counter-steers with the ball straight ahead.

:class:`DriftCompensatingTrainer` is that person (our design; the paper
names no method): it wraps a demonstrator and, from the robot's own
self-localization estimate (``Perception.pose``, what a supervisor watching
the robot on the pitch sees), estimates the heading change per metre
commanded forward that the robot makes beyond what it was commanded::

    k = sum_t (wrap(theta_{t+1} - theta_t) - turn_t dt) / sum_t (forward_t dt)     (rad/m)

over every frame it has driven (all episodes: the trainer keeps what it
learnt about the robot across resets), and from ``min_forward_m`` on it
commands ``turn - k forward`` (inside the robot's turn limit).  The sums
telescope, so the localization error (bounded, Gauss-Markov) does not
accumulate; on a sound robot ``k`` stays near 0 and the trainer commands
what the expert does.  The recorded cases hold the compensated commands.
"""

from __future__ import annotations

import math
from typing import Any

import msgspec

from team_runtime.geometry import wrap_angle
from team_runtime.messages import Command, Perception
from team_runtime.specs import RobotSpec


class DriftCompensatingTrainer:
    """Wraps a demonstrator; learns the robot's turn drift per metre forward and steers against it.

    Requires: each :class:`~team_runtime.messages.Perception` of its robot, in
    order.  Provides: :meth:`step` → the wrapped demonstrator's
    :class:`~team_runtime.messages.Command` with ``turn`` corrected by the
    drift estimate (rad/s).
    """

    REQUIRES: tuple[str, ...] = ("Perception",)
    PROVIDES: tuple[str, ...] = ("Command",)

    def __init__(self, demonstrator: Any, robot: RobotSpec, min_forward_m: float):
        if not (math.isfinite(min_forward_m) and min_forward_m > 0.0):
            raise ValueError(f"min_forward_m must be a positive number of metres, got {min_forward_m!r}")
        self.demonstrator = demonstrator
        self.min_forward_m = float(min_forward_m)
        self.max_turn = robot.walk.turn_max  # rad/s
        self.dt = 1.0 / robot.camera.frame_rate_hz  # s per perception
        self.excess_turn_rad = 0.0  #: heading change beyond the commanded turn, summed, rad
        self.forward_m = 0.0  #: commanded forward distance, summed, m
        self._last: tuple[int, float, Command] | None = None  # (tick, heading estimate, command) of the previous frame

    @property
    def behaviour(self) -> str:
        return getattr(self.demonstrator, "behaviour", "demonstrate")

    def drift_per_m(self) -> float:
        """The estimated drift, rad per metre commanded forward (0 until ``min_forward_m`` was driven)."""
        return self.excess_turn_rad / self.forward_m if self.forward_m >= self.min_forward_m else 0.0

    def reset(self) -> None:
        """A new episode: the wrapped demonstrator forgets it; the drift estimate stays (it is the robot's)."""
        self._last = None
        if hasattr(self.demonstrator, "reset"):
            self.demonstrator.reset()

    def step(self, p: Perception) -> Command:
        last = self._last
        if last is not None and p.tick == last[0] + 1:
            _, theta, cmd = last
            self.excess_turn_rad += wrap_angle(p.pose.theta - theta) - cmd.turn * self.dt
            self.forward_m += max(cmd.forward, 0.0) * self.dt
        cmd = self.demonstrator.step(p)
        k = self.drift_per_m()
        if k and cmd.forward > 0.0:
            turn = min(self.max_turn, max(-self.max_turn, cmd.turn - k * cmd.forward))
            cmd = msgspec.structs.replace(cmd, turn=turn)
        self._last = (p.tick, p.pose.theta, cmd)
        return cmd
