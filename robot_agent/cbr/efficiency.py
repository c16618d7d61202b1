"""The efficiency η of a case output (paper 1 §3.3, Eq. 3, Eq. 4).

Eq. 3: ``η = (F_sm + F_sf + F_dir) / 3`` — smoothness, safety, directness,
"classic properties of Navigation Functions": "Smoothness penalizes sharp
direction changes.  Directness favors direct approximation to targets.
Safety penalizes trajectories that bring the robot closer to obstacles."

Eq. 4 is garbled in the extracted text::

    η= 1 −2.5·|dir | ·e 3 1 + · (1 − e−0.69·(1−sizeobst )·| θrob−obst | ) 3
       target 1 −0.05· sizetarget1·−size (1−| θrob−target | ) + ·e 3

Our reading (the three 1/3 factors are Eq. 3's mean)::

    F_sm  = exp(−2.5 · |dir|)
    F_sf  = 1 − exp(−0.69 · (1 − size_obst) · |θ_rob−obst|)
    F_dir = exp(−0.05 · (1 − size_target) / (size_target · (1 − |θ_rob−target| / π)))
    η     = (F_sm + F_sf + F_dir) / 3                                    (3), (4)

* ``dir``: angle between the output motion vector and the previous heading,
  rad.  ``F_sm`` = 1 for no change of direction, 0.02 for a 90° turn.
* ``size_obst``, ``θ_rob−obst``: normalized area and angle (rad, relative to
  the direction of travel) of the nearest obstacle in the robot trajectory;
  an obstacle on the path (θ = 0) or touching (size = 1) gives ``F_sf`` = 0;
  no obstacle in the trajectory gives ``F_sf`` = 1 (the limit of a vanishing
  obstacle).  0.69 = ln 2: a far obstacle 1 rad off the path scores 0.5.
* ``size_target``, ``θ_rob−target``: normalized area and angle of the target.
  The garbled exponent holds ``size_target``, ``1 − size_target`` and
  ``(1 − |θ|)`` in a fraction whose orientation the extraction loses (both
  ``s(1−|θ|)/(1−s)`` and ``(1−s)/(s(1−|θ|))`` fit the token order).  Only
  the second "favors direct approximation to targets": it is 1 for a target
  that fills the view straight ahead, falls as the target lies off the
  direction of travel, and is 0 for a target behind (``|θ| = π``) or not
  seen (size 0); the small gain 0.05 suits the large ratio ``(1−s)/s`` of
  small image areas.  ``(1 − |θ|)`` needs ``|θ| ≤ 1``, so the angle is
  normalized by its maximum π (§3.1: features normalized by their maximum
  expected values).

The gains live in ``cbr.toml`` ``[efficiency]``.  :func:`efficiency_of`
evaluates Eq. 4 from a case instance and an output motion, with three
choices where the paper is silent (our design, measured in
``docs/papers.md`` (Fig. 11)):

* **size is the object's apparent linear size** ``sqrt(area)`` (normalized
  area -> normalized closeness, proportional to 1/distance; the same proxy
  the potential field of Eq. 2 uses, :mod:`robot_agent.cbr.adapt`).  With
  the raw area the directness of a ball 2 m away is ``exp(-10)``: no motion
  could score well until the ball is within ~0.8 m, so η could not tell a
  good approach from a bad one in the scenes it is judged in.  Both sizes
  (obstacle and target) are read the same way.
* **standing still is not direct**: ``F_dir`` is multiplied by the walking
  speed as a fraction of ``forward_max`` (clipped to 1); a null or spinning
  motion approaches nothing (paper §3.3: "any case with a null motion output
  should be removed from a fully reactive behavior").
* **a behaviour without a target** (``avoid_robot``) has no directness: η is
  the mean of the terms its goal defines, smoothness and safety (§3.1:
  "each behavior may ... be measured by different efficiency metrics"), so
  its η reaches 1 instead of at most 2/3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from team_runtime.geometry import wrap_angle

from .adapt import find_target, object_bearing, obstacles
from .case import InputInstance, MotionVector
from .config import EfficiencyConfig, default_config
from .layout import BehaviourLayout


@dataclass(frozen=True)
class EfficiencyTerms:
    smoothness: float  #: F_sm in [0, 1]
    safety: float  #: F_sf in [0, 1]
    directness: float | None  #: F_dir in [0, 1]; None for a behaviour without a target

    @property
    def eta(self) -> float:
        """Eq. 3: the mean of the three terms (of the two, for a behaviour without a target)."""
        if self.directness is None:
            return (self.smoothness + self.safety) / 2.0
        return (self.smoothness + self.safety + self.directness) / 3.0


_EXP_UNDERFLOW = 745.0  #: exp(-x) is 0.0 in float64 beyond this


def _check(name: str, v: float, lo: float, hi: float) -> float:
    v = float(v)
    if not math.isfinite(v) or not lo <= v <= hi:
        raise ValueError(f"{name} = {v} must be finite and within [{lo}, {hi}]")
    return v


def smoothness(dir_angle: float, cfg: EfficiencyConfig | None = None) -> float:
    cfg = cfg or default_config().efficiency
    return math.exp(-cfg.smoothness_gain * abs(wrap_angle(_check("dir", dir_angle, -1e6, 1e6))))


def safety(obstacle_size: float | None, obstacle_angle: float | None, cfg: EfficiencyConfig | None = None) -> float:
    cfg = cfg or default_config().efficiency
    if obstacle_size is None:
        return 1.0
    s = _check("obstacle size", obstacle_size, 0.0, 1.0)
    th = abs(wrap_angle(_check("obstacle angle", obstacle_angle, -1e6, 1e6)))
    return 1.0 - math.exp(-cfg.safety_gain * (1.0 - s) * th)


def directness(target_size: float | None, target_angle: float | None, cfg: EfficiencyConfig | None = None) -> float:
    cfg = cfg or default_config().efficiency
    if target_size is None:
        return 0.0
    s = _check("target size", target_size, 0.0, 1.0)
    align = 1.0 - abs(wrap_angle(_check("target angle", target_angle, -1e6, 1e6))) / math.pi
    denom = s * align
    if denom <= 0.0:
        return 0.0
    x = cfg.directness_gain * (1.0 - s) / denom
    return math.exp(-x) if x < _EXP_UNDERFLOW else 0.0


def eta(
    dir_angle: float,
    obstacle_size: float | None = None,
    obstacle_angle: float | None = None,
    target_size: float | None = None,
    target_angle: float | None = None,
    cfg: EfficiencyConfig | None = None,
) -> EfficiencyTerms:
    """Eq. 3-4 terms from the geometric quantities (angles in rad; sizes normalized areas).

    ``obstacle_size=None``: no obstacle in the trajectory (safety 1);
    ``target_size=None``: target not seen (directness 0).
    """
    return EfficiencyTerms(
        smoothness(dir_angle, cfg), safety(obstacle_size, obstacle_angle, cfg), directness(target_size, target_angle, cfg)
    )


def travel_direction(motion: MotionVector, walk: Any, period: float) -> float:
    """Direction of travel of a motion vector relative to the current heading, rad.

    The heading of the linear velocity (``atan2(strafe, translation)`` in
    m/s by the walk limits of ``team_runtime.specs.WalkSpec``) plus the turn
    made during one decision period.
    """
    vx = motion.translation * (walk.forward_max if motion.translation >= 0 else walk.backward_max)
    vy = motion.strafe * walk.strafe_max
    lin = math.atan2(vy, vx) if math.hypot(vx, vy) > 1e-9 else 0.0
    return wrap_angle(lin + motion.rotation * walk.turn_max * period)


def efficiency_of(
    instance: InputInstance,
    motion: MotionVector,
    layout: BehaviourLayout,
    robot: Any,
    previous_motion: MotionVector | None = None,
    cfg: EfficiencyConfig | None = None,
) -> EfficiencyTerms:
    """Eq. 4 for output ``motion`` in the scene ``instance`` (sizes as ``sqrt(area)``, see the module docstring).

    ``robot``: ``team_runtime.specs.RobotSpec`` (head range, camera, walk
    limits).  ``dir`` is the direction of travel relative to the previous
    heading (the body axis), or to the previous motion's direction of travel
    when ``previous_motion`` is given.  Obstacles are the layout's obstacle
    kinds within ``trajectory_half_angle`` of the direction of travel; the
    one with the lowest safety is "the nearer obstacle in the robot
    trajectory".  Directness is scaled by the walking speed (standing still
    scores 0) and is None for a layout without a target.
    """
    cfg = cfg or default_config().efficiency
    heading = travel_direction(motion, robot.walk, cfg.decision_period)
    prev = 0.0 if previous_motion is None else travel_direction(previous_motion, robot.walk, cfg.decision_period)
    sm = smoothness(wrap_angle(heading - prev), cfg)
    sf = 1.0
    target = find_target(instance, layout)
    for o in obstacles(instance, layout):
        if o is target:
            continue
        th = wrap_angle(object_bearing(o, instance.pan, robot) - heading)
        if abs(th) <= cfg.trajectory_half_angle:
            sf = min(sf, safety(apparent_size(o.area), th, cfg))
    dr: float | None
    if layout.target is None:
        dr = None
    elif target is None:
        dr = 0.0
    else:
        dr = directness(apparent_size(target.area), wrap_angle(object_bearing(target, instance.pan, robot) - heading), cfg)
        dr *= walking_speed(motion, robot.walk)
    return EfficiencyTerms(sm, sf, dr)


def apparent_size(area: float) -> float:
    """An object's normalized apparent linear size, ``sqrt(area)`` (our reading of Eq. 4's size)."""
    return math.sqrt(min(1.0, max(0.0, float(area))))


def walking_speed(motion: MotionVector, walk: Any) -> float:
    """Linear speed of ``motion`` as a fraction of the forward limit, in [0, 1] (0 when standing or spinning)."""
    vx = motion.translation * (walk.forward_max if motion.translation >= 0 else walk.backward_max)
    vy = motion.strafe * walk.strafe_max
    return min(1.0, math.hypot(vx, vy) / walk.forward_max)
