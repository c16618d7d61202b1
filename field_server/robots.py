"""Robot kinematic models (Aibo ERS-7, NAO), vectorised over all robots (issue item 3).

One :class:`RobotArray` holds every robot of a simulation as numpy arrays.

Walk, per robot, in the robot frame (x forward, y left):

1. the commanded ``forward, strafe, turn`` are clamped to the model's walk
   limits (``forward`` in ``[-backward_max, forward_max]``, ``|strafe| <=
   strafe_max``, ``|turn| <= turn_max``; a box, axis by axis);
2. the *walk-engine* velocity ``w`` approaches the clamped target at most by
   ``linear_accel * dt`` (forward, strafe) and ``turn_accel * dt`` per control
   tick of ``dt`` (the walk engine runs at the camera rate, one gait phase per
   frame; the physics integrates contacts at its own 100 Hz with the velocity
   held over the tick);
3. the body moves with the *executed* velocity
   ``e = w + sigma * z`` with ``sigma = floor + frac * |w|`` and ``z`` a
   standard normal drawn once per control tick (one gait phase), plus the
   systematic bias of paper 1 §2 (the "limping" robot)::

       e_strafe += bias_strafe_frac * w_forward       (m/s per m/s)
       e_turn   += bias_turn_per_m  * w_forward       (rad per m walked)

   so a biased robot commanded straight ahead drifts sideways by
   ``bias_strafe_frac`` metres per metre and turns by ``bias_turn_per_m``
   radians per metre (both signs follow the forward direction, like a car
   with misaligned wheels).

Odometry is what the robot itself would report: the walk-engine velocity
``w`` (it knows its own gait, not the noise, the bias or a robot it bumped
into) integrated over the tick in the frame of the previous perception, then
corrupted by a scale error, noise proportional to the motion and a heading
drift per metre.  Self-localization is the true pose plus a first-order
Gauss-Markov error (a stand-in for a localization module, which neither
paper covers).  The head moves to its target at the model's maximum joint
speed within its limits; the measured angles carry encoder noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from team_runtime.specs import RobotSpec

from .config import FieldConfig, ModelParams

RobotId = tuple[str, int]


@dataclass(frozen=True)
class RobotEntry:
    """One robot of a simulation: its id, model name and loaded spec."""

    team: str
    number: int
    model: str
    spec: RobotSpec
    params: ModelParams

    @property
    def rid(self) -> RobotId:
        return (self.team, self.number)


class RobotArray:
    """Walk, head, odometry and localization state of all robots, as arrays."""

    def __init__(self, entries: Sequence[RobotEntry], cfg: FieldConfig):
        self.entries = tuple(entries)
        self.cfg = cfg
        n = len(entries)
        self.n = n
        specs = [e.spec for e in entries]
        w = [s.walk for s in specs]
        h = [s.head for s in specs]
        self.lo = np.array([[-x.backward_max, -x.strafe_max, -x.turn_max] for x in w]).reshape(n, 3)
        self.hi = np.array([[x.forward_max, x.strafe_max, x.turn_max] for x in w]).reshape(n, 3)
        self.accel = np.array([[x.linear_accel, x.linear_accel, x.turn_accel] for x in w]).reshape(n, 3)
        self.head_lo = np.array([[x.pan_min, x.nod_min] for x in h]).reshape(n, 2)
        self.head_hi = np.array([[x.pan_max, x.nod_max] for x in h]).reshape(n, 2)
        self.head_speed = np.array([x.max_speed for x in h])
        ex = cfg.execution
        self.noise_frac = np.array([ex.forward_noise_frac, ex.strafe_noise_frac, ex.turn_noise_frac])
        self.noise_floor = np.array([ex.linear_noise_floor, ex.linear_noise_floor, ex.turn_noise_floor])
        self._bias3 = np.zeros((n, 3))  #: per-axis factor on the forward walk speed: (0, strafe, turn)
        self.bias = self._bias3[:, 1:]  #: view: columns strafe per forward (1), turn per metre (rad/m)
        for i, e in enumerate(entries):
            over = cfg.robots.get(f"{e.team}/{e.number}")
            bs = ex.bias_strafe_frac if over is None or over.bias_strafe_frac is None else over.bias_strafe_frac
            bt = ex.bias_turn_per_m if over is None or over.bias_turn_per_m is None else over.bias_turn_per_m
            self.bias[i] = (bs, bt)
        self._loc_cache: dict[float, tuple[float, np.ndarray]] = {}
        self.reset_state()

    def reset_state(self) -> None:
        n = self.n
        self.target = np.zeros((n, 3))  #: clamped commanded walk velocity
        self.walk = np.zeros((n, 3))  #: walk-engine velocity (acceleration limited)
        self.z = np.zeros((n, 3))  #: this tick's standard-normal execution noise draws
        self.head = np.zeros((n, 2))  #: true pan, nod (rad)
        self.head_target = np.zeros((n, 2))
        self.head_meas = np.zeros((n, 2))
        self.odom_acc = np.zeros((n, 3))  #: dx, dy, dtheta since the last tick, in that tick's robot frame
        self.odom = np.zeros((n, 3))  #: the last reported (noisy) odometry
        self.loc_err = np.zeros((n, 3))
        self.busy_until = np.zeros(n)  #: sim time until which a kick motion keeps the robot standing
        self.frozen = np.zeros(n, dtype=bool)  #: referee: may not walk (SET, penalized, ...)

    # ------------------------------------------------------------ commands

    def set_command(self, i: int, forward: float, strafe: float, turn: float, pan: float, nod: float) -> None:
        self.set_commands([i], [(forward, strafe, turn, pan, nod)])

    def set_commands(self, idx: list[int], values) -> None:
        """Walk targets (clamped to the walk limits) and head targets (clamped to the joint limits).

        ``values``: per robot ``(forward, strafe, turn, pan, nod)``, a list or a (k, 5) array.
        """
        v = np.asarray(values, dtype=float).reshape(len(idx), 5)
        ix = np.array(idx, dtype=int)
        self.target[ix] = np.minimum(np.maximum(v[:, :3], self.lo[ix]), self.hi[ix])
        self.head_target[ix] = np.minimum(np.maximum(v[:, 3:], self.head_lo[ix]), self.head_hi[ix])

    def stop(self, i: int) -> None:
        """Stand still (walk target zero), keeping the head target."""
        self.target[i] = 0.0

    def draw_tick_noise(self, rng: np.random.Generator) -> None:
        self.z = rng.standard_normal((self.n, 3))

    # ------------------------------------------------------------ walking

    def plan_tick(self, theta0: np.ndarray, dt: float, t0: float) -> tuple[list, list, list]:
        """Walk-engine update for one control tick of ``dt`` seconds starting at ``t0``.

        The walk engine runs at the control rate (a gait phase per camera
        frame); the physics integrates contacts at its own fixed step with the
        body velocities set here.  Robot bodies have infinite moment, so
        contacts never change their turn rate: the heading during the tick is
        ``theta0 + turn * t``, and the linear velocity is rotated with the
        heading at the middle of the tick.  Returns lists (over robots) of
        field-frame ``vx``, ``vy`` (m/s) and ``w`` (rad/s); the walk-engine
        odometry of the tick is accumulated.
        """
        busy = self.busy_until > t0
        target = np.where((self.frozen | busy)[:, None], 0.0, self.target)
        step = self.accel * dt
        W = self.walk + np.minimum(np.maximum(target - self.walk, -step), step)
        if busy.any():
            W[busy] = 0.0  # a kick motion stands on both feet
        self.walk = W
        sigma = self.noise_floor + self.noise_frac * np.abs(W)
        sigma *= W.any(axis=1)[:, None]  # a robot that stands does not jitter away
        E = W + sigma * self.z + W[:, :1] * self._bias3
        half = 0.5 * dt
        # rotate the robot-frame velocity into the field frame at mid-tick (complex multiply)
        v = (E[:, 0] + 1j * E[:, 1]) * np.exp(1j * (theta0 + half * E[:, 2]))
        # odometry: the walk-engine velocity integrated in the frame of the last perception
        acc = self.odom_acc
        d = (dt * W[:, 0] + (1j * dt) * W[:, 1]) * np.exp(1j * (acc[:, 2] + half * W[:, 2]))
        acc[:, 0] += d.real
        acc[:, 1] += d.imag
        acc[:, 2] += dt * W[:, 2]
        return v.real.tolist(), v.imag.tolist(), E[:, 2].tolist()

    def head_step(self, dt: float) -> None:
        lim = (self.head_speed * dt)[:, None]
        step = np.minimum(np.maximum(self.head_target - self.head, -lim), lim)
        self.head = np.minimum(np.maximum(self.head + step, self.head_lo), self.head_hi)

    # ------------------------------------------------------------ sensing

    def finish_tick(self, rng: np.random.Generator, dt_tick: float) -> None:
        """Close a tick: noisy odometry of the tick, head measurement, localization error update."""
        o = self.cfg.odometry
        acc = self.odom_acc
        z = rng.standard_normal((self.n, 8))  # 3 odometry, 2 head encoders, 3 localization
        dist = np.hypot(acc[:, 0], acc[:, 1])
        sigma = np.empty((self.n, 3))
        sigma[:, 0] = o.trans_noise_frac * dist
        sigma[:, 1] = sigma[:, 0]
        sigma[:, 2] = o.rot_noise_frac * np.abs(acc[:, 2]) + o.rot_noise_per_m * dist
        odom = acc * (1.0 + o.scale_error_frac) + sigma * z[:, :3]
        odom[:, 2] += o.drift_per_m * dist
        self.odom = odom
        acc.fill(0.0)
        self.head_meas = self.head + self.cfg.head_noise * z[:, 3:5]
        rho, ksig = self._loc_step(dt_tick)
        self.loc_err = rho * self.loc_err + ksig * z[:, 5:8]

    def _loc_step(self, dt: float) -> tuple[float, np.ndarray]:
        """Gauss-Markov update factors for a tick of ``dt``: exp(-dt/tau) and sqrt(1 - rho^2) * sigma."""
        got = self._loc_cache.get(dt)
        if got is None:
            lc = self.cfg.localization
            rho = math.exp(-dt / lc.correlation_time)
            got = (rho, math.sqrt(1.0 - rho * rho) * np.array([lc.sigma_xy, lc.sigma_xy, lc.sigma_theta]))
            self._loc_cache[dt] = got
        return got

    def init_localization(self, rng: np.random.Generator) -> None:
        """Draw the stationary localization error (at a reset)."""
        lc = self.cfg.localization
        sig = np.array([lc.sigma_xy, lc.sigma_xy, lc.sigma_theta])
        self.loc_err = sig * rng.standard_normal((self.n, 3))
