"""Case adaptation by a potential field (paper 1 §3.3, Eq. 2).

§3.3: "If the retrieved case is not similar enough to the instance ... its
output needs to be adapted.  Adaptation consists of combining a Potential
Field-generated vector, V_PF [40], and the retrieved case output,
V_CBRCase (Eq. (2)).  Both vectors are weighted in terms of the similarity
... (w_PF and 1 − w_PF)":

    V_adapt = V_PF · w_PF + V_CBRCase · (1 − w_PF)                        (2)

Our reading, with the constants in ``cbr.toml`` ``[adapt]``:

* ``w_PF`` grows with the retrieval distance ``d`` (a dissimilarity in
  [0, 1]): ``w_PF = clip((d − d_exact) / (d_full − d_exact), 0, 1)`` — zero
  for a near-exact match (d ≤ 0.01, paper §4.2), one from ``d_full`` on.
* ``V_PF`` is a Khatib [40] potential field computed from the same percepts
  as the case instance: attraction of gain ``attraction_gain`` towards the
  behaviour's target object, repulsion from each obstacle object
  ``F = gain (1/rho − 1/rho0) / rho^2`` (capped) for ``rho < rho0``, where the
  proxy distance ``rho = 1 − sqrt(area)`` (apparent area falls with the
  square of the distance).  Bearings come from the head pan plus the pinhole
  angle of the object's centroid: ``pan + atan((0.5 − x) · 2 tan(hfov/2))``
  (x grows to the right, angles to the left).
* the force (robot frame, x forward, y left) becomes a motion vector:
  translation = F_x, strafe = F_y, rotation = heading of F / turn_full_angle,
  each clipped to [-1, 1].  Vectors combine component-wise in
  (rotation, translation, strafe).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .case import InputInstance, MotionVector, SceneObject
from .config import AdaptConfig, default_config
from .layout import BehaviourLayout


def adaptation_weight(distance: float, cfg: AdaptConfig | None = None) -> float:
    """Eq. 2 ``w_PF`` for a retrieval distance in [0, 1]; non-decreasing, in [0, 1]."""
    cfg = cfg or default_config().adapt
    d = float(distance)
    if math.isnan(d):
        raise ValueError("retrieval distance is NaN")
    return min(1.0, max(0.0, (d - cfg.distance_exact) / (cfg.distance_full - cfg.distance_exact)))


def head_pan_rad(pan_normalized: float, head: Any) -> float:
    """Undo the instance's pan normalization (``team_runtime.specs.HeadSpec``)."""
    return head.pan_min + pan_normalized * (head.pan_max - head.pan_min)


def object_bearing(obj: SceneObject, pan_normalized: float, robot: Any) -> float:
    """Bearing of ``obj`` in the robot frame, rad, left positive (pinhole camera on the panned head)."""
    pan = head_pan_rad(pan_normalized, robot.head)
    return pan + math.atan((0.5 - obj.x) * 2.0 * math.tan(robot.camera.hfov / 2.0))


def find_target(instance: InputInstance, layout: BehaviourLayout) -> SceneObject | None:
    """The behaviour's target object in ``instance`` (slot name, else the first present slot of that kind)."""
    if layout.target is None:
        return None
    obj = instance.object(layout.target)
    if obj is not None:
        return obj
    for s in layout.slots:
        if s.kind == layout.target:
            obj = instance.object(s.name)
            if obj is not None:
                return obj
    return None


def obstacles(instance: InputInstance, layout: BehaviourLayout) -> list[SceneObject]:
    return [o for _, o in instance.objects if o.kind in layout.obstacles]


def force_to_motion(fx: float, fy: float, cfg: AdaptConfig) -> MotionVector:
    if math.hypot(fx, fy) < 1e-12:
        return MotionVector()
    heading = math.atan2(fy, fx)
    return MotionVector.clipped(heading / cfg.turn_full_angle, fx, fy)


def potential_field_force(
    instance: InputInstance, layout: BehaviourLayout, robot: Any, cfg: AdaptConfig | None = None
) -> tuple[float, float]:
    """The potential-field force (F_x forward, F_y left) from the instance's percepts."""
    cfg = cfg or default_config().adapt
    fx = fy = 0.0
    target = find_target(instance, layout)
    if target is not None:
        b = object_bearing(target, instance.pan, robot)
        fx += cfg.attraction_gain * math.cos(b)
        fy += cfg.attraction_gain * math.sin(b)
    for o in obstacles(instance, layout):
        if o is target:
            continue
        rho = max(1.0 - math.sqrt(o.area), cfg.repulsion_rho_min)
        if rho >= cfg.repulsion_range:
            continue
        mag = min(cfg.repulsion_gain * (1.0 / rho - 1.0 / cfg.repulsion_range) / rho**2, cfg.repulsion_max)
        b = object_bearing(o, instance.pan, robot)
        fx -= mag * math.cos(b)
        fy -= mag * math.sin(b)
    return fx, fy


def potential_field(instance: InputInstance, layout: BehaviourLayout, robot: Any, cfg: AdaptConfig | None = None) -> MotionVector:
    """V_PF of Eq. 2 as a normalized motion vector."""
    cfg = cfg or default_config().adapt
    return force_to_motion(*potential_field_force(instance, layout, robot, cfg), cfg)


@dataclass(frozen=True)
class Adaptation:
    """The outcome of Eq. 2."""

    motion: MotionVector  #: V_adapt
    w_pf: float  #: the potential field's weight
    case_motion: MotionVector  #: V_CBRCase
    pf_motion: MotionVector  #: V_PF

    @property
    def adapted(self) -> bool:
        """True when the potential field changed the case output (w_PF > 0)."""
        return self.w_pf > 0.0


def combine(case_motion: MotionVector, pf_motion: MotionVector, w_pf: float) -> MotionVector:
    """Eq. 2 component-wise."""
    if not 0.0 <= w_pf <= 1.0:
        raise ValueError(f"w_PF = {w_pf} must be within [0, 1]")
    c, p = case_motion.as_tuple(), pf_motion.as_tuple()
    return MotionVector.clipped(*(pi * w_pf + ci * (1.0 - w_pf) for ci, pi in zip(c, p)))


def adapt(
    case_motion: MotionVector,
    distance: float,
    instance: InputInstance,
    layout: BehaviourLayout,
    robot: Any,
    cfg: AdaptConfig | None = None,
) -> Adaptation:
    """Adapt a retrieved case's motion to ``instance`` (Eq. 2).

    ``distance`` is the retrieval distance (``RetrievalResult.distance``);
    ``robot`` a ``team_runtime.specs.RobotSpec`` (head range, camera hfov).
    """
    cfg = cfg or default_config().adapt
    w = adaptation_weight(distance, cfg)
    pf = potential_field(instance, layout, robot, cfg)
    return Adaptation(combine(case_motion, pf, w), w, case_motion, pf)
