"""The opponent goalie's position from camera percepts (a case feature of paper 2 §3.2: Goalie_x, Goalie_y).

A robot's camera object is the bounding box of its silhouette, reported as
the box's centroid ``(u, v)``, its ``area`` (fraction of the image) and a
``clipped`` flag.  The goalie is a box of known size (the robot spec's
``body``: width, length, height) standing on the ground, facing the field.
Along the viewing ray of the centroid (the bearing is accurate) we estimate
its range twice from the same percept and fuse the two:

* **apparent size**: the range at which a goalie box seen along this ray has
  the observed image area (the area falls off as ``1 / d^2``, so a relative
  area error ``e`` is a range error ``e d / 2``: good far away);
* **ground plane**: the range at which the box (bottom edge on the ground,
  top at the body height) has its centroid at the observed ``v`` (good near:
  far away one pixel of elevation is many centimetres of range).

Both are solved exactly by bisection on the forward pinhole model of
:mod:`team_runtime.geometry` (the box's four silhouette corners, as the
field server's camera draws them, :func:`goalie_box`); each gets the variance
that its measurement noise (``[perception]`` of ``nao.toml``: pixel noise of
the centroid, relative noise of the area) propagates to through the model's
slope, and the fused range is their inverse-variance mean
(:func:`fuse_ranges`).  A box clipped at the frame's top or bottom or hidden
in part tells neither size nor centroid: then only the bearing is used,
intersected with the line on which a goalie stands (``goal_x - offset``,
canonical frame), with the variance ``fallback_sigma_m``.  A box cut at the
left or right edge is skipped.

:class:`GoalieAverager` combines the sightings of a glance (the goalie
stands still while the robot looks at it) by their inverse variances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

from team_runtime.geometry import project, to_field, to_robot
from team_runtime.messages import CameraObject, ObjectKind, Perception, Pose2D
from team_runtime.specs import BodySpec, CameraSpec

from ..tracking import viewing_ray
from .config import NaoConfig, NaoConfigError


@dataclass(frozen=True)
class GoalieSensing:
    """``nao.toml`` [perception]: what the goalie estimate assumes of the camera and the goalie (units in names)."""

    pixel_noise_px: float  #: sigma of a percept's centroid, px
    area_noise_frac: float  #: sigma of a percept's area, relative
    width_px: float  #: image width, px (the robot spec's camera)
    height_px: float  #: image height, px
    fallback_sigma_m: float  #: sigma of a bearing-only estimate on the goalie line, m
    min_range_m: float  #: bisection bracket, m
    max_range_m: float
    edge_margin: float  #: a box whose centroid u lies within this of the left/right edge may be cut sideways

    @classmethod
    def from_config(cls, cfg: NaoConfig, camera: CameraSpec) -> "GoalieSensing":
        """From ``cfg.perception`` (checked by :class:`~robot_agent.nao.config.PerceptionFile`); the image size from the robot's ``camera`` spec."""
        if not cfg.perception:
            raise NaoConfigError(f"{cfg.source}: missing table [perception]")
        return cls(width_px=float(camera.width_px), height_px=float(camera.height_px), **dict(cfg.perception))


@dataclass(frozen=True, slots=True)
class GoalieFix:
    """One sighting: the goalie's field position (canonical frame) and the variance of its range, m^2."""

    x: float
    y: float
    variance: float
    method: str  #: "fused", "size", "ground" or "bearing"
    rx: float = math.nan  #: the same position in the robot frame of the percept, m
    ry: float = math.nan


def goalie_box(
    d: float, bearing: float, pan: float, nod: float, camera: CameraSpec, camera_forward: float, body: BodySpec, facing: float
) -> tuple[float, float, float, float] | None:
    """Image box ``(u_min, u_max, v_min, v_max)`` of a goalie at horizontal range ``d`` from the lens along ``bearing``.

    ``bearing`` is in the robot frame; ``facing`` is the goalie's heading
    relative to the robot's.  The silhouette's half-width across the line of
    sight is ``(L |sin b| + W |cos b|) / 2`` (``b``: the angle between the
    line of sight and the goalie's axis), its edges at the ground and at the
    body height give the four corners (the field server's camera model).
    """
    cb, sb = math.cos(bearing), math.sin(bearing)
    b = facing - bearing
    w = 0.5 * (body.length * abs(math.sin(b)) + body.width * abs(math.cos(b)))
    cx, cy = camera_forward + d * cb, d * sb
    us, vs = [], []
    for side in (-1.0, 1.0):
        px, py = cx - side * w * sb, cy + side * w * cb
        for z in (0.0, body.height):
            p = project(px, py, z, pan, nod, camera, camera_forward)
            if p is None:
                return None
            us.append(p[0])
            vs.append(p[1])
    return min(us), max(us), min(vs), max(vs)


def _bisect(f, lo: float, hi: float, target: float, iters: int = 40) -> float | None:
    """``d`` in ``[lo, hi]`` with ``f(d) = target`` for a monotone ``f`` (None when the target is outside)."""
    flo, fhi = f(lo), f(hi)
    if flo is None or fhi is None or not (min(flo, fhi) <= target <= max(flo, fhi)):
        return None
    up = fhi > flo
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        fm = f(mid)
        if fm is None:
            return None
        if (fm < target) == up:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def fuse_ranges(estimates: Iterable[tuple[float, float]]) -> tuple[float, float]:
    """Inverse-variance mean ``(d, var)`` of ``(d_i, var_i)`` pairs (the minimum-variance unbiased fusion)."""
    est = [(d, v) for d, v in estimates if math.isfinite(d) and v > 0 and math.isfinite(v)]
    if not est:
        raise NaoConfigError("no finite range estimate to fuse")
    w = [1.0 / v for _, v in est]
    return sum(wi * d for wi, (d, _) in zip(w, est)) / sum(w), 1.0 / sum(w)


def goalie_range(
    o: CameraObject, pan: float, nod: float, bearing: float, camera: CameraSpec, camera_forward: float, body: BodySpec,
    facing: float, sensing: GoalieSensing,
) -> tuple[float, float, str] | None:
    """Range (m, from the lens), its variance (m^2) and method from an unclipped box: size and ground plane, fused."""

    def box(d: float):
        return goalie_box(d, bearing, pan, nod, camera, camera_forward, body, facing)

    def area(d: float):
        bx = box(d)
        return None if bx is None else (bx[1] - bx[0]) * (bx[3] - bx[2])

    def centre_v(d: float):
        bx = box(d)
        return None if bx is None else 0.5 * (bx[2] + bx[3])

    lo, hi = sensing.min_range_m, sensing.max_range_m
    out: list[tuple[float, float]] = []
    methods = []
    for f, obs, sigma, name in (
        (area, o.area, sensing.area_noise_frac * o.area, "size"),
        (centre_v, o.v, sensing.pixel_noise_px / sensing.height_px, "ground"),
    ):
        d = _bisect(f, lo, hi, obs)
        if d is None:
            continue
        h = max(1e-4, 1e-3 * d)
        a, b = f(min(hi, d + h)), f(max(lo, d - h))
        if a is None or b is None or a == b:
            continue
        slope = (a - b) / (min(hi, d + h) - max(lo, d - h))
        out.append((d, (sigma / slope) ** 2))
        methods.append(name)
    if not out:
        return None
    d, var = fuse_ranges(out)
    return d, var, "fused" if len(out) == 2 else methods[0]


def goalie_fixes(
    perception: Perception,
    pose: Pose2D,
    camera: CameraSpec,
    *,
    camera_forward: float,
    body: BodySpec,
    sensing: GoalieSensing,
    goal_x: float,
    goalie_offset: float,
    max_lateral: float,
) -> list[GoalieFix]:
    """Every rival of the percept read as a goalie (canonical frame of ``pose``; it faces -x, the field)."""
    out: list[GoalieFix] = []
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    line_x = goal_x - goalie_offset
    lens_x, lens_y = pose.x + c * camera_forward, pose.y + s * camera_forward
    facing = math.pi - pose.theta  # the goalie faces the field (-x), relative to the robot's heading
    m = sensing.edge_margin
    for o in perception.objects:
        if o.kind != ObjectKind.RIVAL:
            continue
        if o.clipped and not m <= o.u <= 1.0 - m:
            continue  # may be cut sideways: not even the bearing is sure
        ray = viewing_ray(o.u, o.v, perception.head_pan, perception.head_nod, camera)
        bearing = math.atan2(ray[1], ray[0])  # robot frame
        fix = None
        if not o.clipped:
            r = goalie_range(o, perception.head_pan, perception.head_nod, bearing, camera, camera_forward, body,
                             facing, sensing)
            if r is not None:
                d, var, method = r
                rx, ry = camera_forward + d * math.cos(bearing), d * math.sin(bearing)
                gx, gy = to_field(pose, rx, ry)
                fix = GoalieFix(gx, gy, var, method, rx, ry)
        if fix is None:  # the bearing on the goalie line
            dx = math.cos(pose.theta + bearing)
            if dx <= 1e-3:
                continue
            t = (line_x - lens_x) / dx
            if t <= 0:
                continue
            gy = lens_y + t * math.sin(pose.theta + bearing)
            fix = GoalieFix(line_x, gy, sensing.fallback_sigma_m ** 2, "bearing", *to_robot(pose, line_x, gy))
        if abs(fix.y) <= max_lateral:
            out.append(fix)
    return out


def goalie_position(
    perception: Perception,
    pose: Pose2D,
    camera: CameraSpec,
    *,
    camera_forward: float,
    body: BodySpec,
    sensing: GoalieSensing,
    goal_x: float,
    goalie_offset: float,
    max_lateral: float,
) -> GoalieFix | None:
    """The sighting of the rival nearest the goalie line (``goal_x - goalie_offset``), or None."""
    fixes = goalie_fixes(
        perception, pose, camera, camera_forward=camera_forward, body=body, sensing=sensing, goal_x=goal_x,
        goalie_offset=goalie_offset, max_lateral=max_lateral,
    )
    line_x = goal_x - goalie_offset
    return min(fixes, key=lambda f: abs(f.x - line_x)) if fixes else None


class GoalieAverager:
    """Inverse-variance mean of the sightings of a standing goalie, kept in the robot frame.

    The mean is carried along by the odometry (:meth:`move`), so that at the
    decision it is turned into the field frame with the *same* pose estimate
    as the ball: the goalie's position relative to the ball then does not
    suffer the localization error of the frames it was seen in (that error is
    correlated over about a second, longer than a glance).
    """

    def __init__(self) -> None:
        self._w = 0.0
        self._x = self._y = 0.0  #: weighted mean, robot frame of the latest perception
        self.count = 0

    def move(self, dx: float, dy: float, dtheta: float) -> None:
        """The robot moved by odometry ``(dx, dy, dtheta)`` (in its previous frame): re-express the mean."""
        if self.count:
            self._x, self._y = to_robot(Pose2D(dx, dy, dtheta), self._x, self._y)

    def add(self, fix: GoalieFix) -> None:
        w = 1.0 / max(fix.variance, 1e-12)
        tot = self._w + w
        self._x += (fix.rx - self._x) * w / tot
        self._y += (fix.ry - self._y) * w / tot
        self._w = tot
        self.count += 1

    def robot_frame(self) -> tuple[float, float] | None:
        return None if self.count == 0 else (self._x, self._y)

    def estimate(self, pose: Pose2D) -> tuple[float, float] | None:
        """The mean in the field frame of ``pose`` (the latest pose estimate), or None before any sighting."""
        return None if self.count == 0 else to_field(pose, self._x, self._y)


def _cut(box: tuple[float, float, float, float]) -> tuple[float, float, float, float] | None:
    u0, u1, v0, v1 = max(box[0], 0.0), min(box[1], 1.0), max(box[2], 0.0), min(box[3], 1.0)
    return (u0, u1, v0, v1) if u1 > u0 and v1 > v0 else None


def visible_centroid_u(target: tuple[float, float, float, float], occluder: tuple[float, float, float, float] | None) -> float | None:
    """Centroid ``u`` of an image box cut to the frame, minus the part a nearer box hides (the camera's model)."""
    t = _cut(target)
    if t is None:
        return None
    area = (t[1] - t[0]) * (t[3] - t[2])
    mu = 0.5 * (t[0] + t[1]) * area
    o = _cut(occluder) if occluder is not None else None
    if o is not None:
        lo_u, hi_u, lo_v, hi_v = max(t[0], o[0]), min(t[1], o[1]), max(t[2], o[2]), min(t[3], o[3])
        if hi_u > lo_u and hi_v > lo_v:
            a = (hi_u - lo_u) * (hi_v - lo_v)
            area -= a
            mu -= 0.5 * (lo_u + hi_u) * a
    return mu / area if area > 1e-9 else None


def heading_from_goal(
    perception: Perception,
    pose: Pose2D,
    camera: CameraSpec,
    *,
    camera_forward: float,
    goal: BodySpec,
    goal_centre_x: float,
    goalie: GoalieFix | None,
    goalie_body: BodySpec,
    max_correction: float,
    one_side_cut: bool = False,
) -> float | None:
    """The heading (canonical frame) under which the opponent goal box appears where the camera sees it, or None.

    The goal is a box of ``goal`` size centred ``goal_centre_x`` on the x axis
    (the pitch spec: behind the goal line by half its depth).  For a heading
    ``theta``, the goal's image box comes from :func:`goalie_box` (pose
    position of ``pose``); the goalie seen in the same frame (``goalie``, robot
    frame) hides part of it, as in the field server's camera, so the predicted
    centroid is that of the visible part.  The heading within
    ``max_correction`` of ``pose.theta`` whose prediction matches the
    observed centroid ``u`` is found by bisection.  Several goal percepts give
    None; so does a goal box cut sideways by the image edge, unless
    ``one_side_cut``: the camera reports the centroid of the part inside the
    frame, whose free edge still moves with the heading (at half the rate), so
    a box cut at one side still tells the heading; cut at both sides it does not.
    """
    goals = [o for o in perception.objects if o.kind == ObjectKind.GOAL]
    if len(goals) != 1 or not 0.0 < goals[0].u < 1.0:
        return None
    obs_u = goals[0].u
    pan, nod = perception.head_pan, perception.head_nod
    occ = None
    if goalie is not None and math.isfinite(goalie.rx):
        dgx, dgy = goalie.rx - camera_forward, goalie.ry
        b = math.atan2(dgy, dgx)
        occ = goalie_box(math.hypot(dgx, dgy), b, pan, nod, camera, camera_forward, goalie_body, math.pi - pose.theta)

    def u_of(theta: float) -> float | None:
        p = Pose2D(pose.x, pose.y, theta)
        gx, gy = to_robot(p, goal_centre_x, 0.0)
        dx, dy = gx - camera_forward, gy
        box = goalie_box(math.hypot(dx, dy), math.atan2(dy, dx), pan, nod, camera, camera_forward, goal, -theta)
        if box is None:
            return None
        left, right = box[0] < 0.0, box[1] > 1.0
        if (left and right) or ((left or right) and not one_side_cut):
            return None  # cut sideways (at both sides): the centroid would not tell the heading
        return visible_centroid_u(box, occ)

    return _bisect(u_of, pose.theta - max_correction, pose.theta + max_correction, obs_u)


def unseen_goalie_spot(
    ball: tuple[float, float], goal_x: float, goalie_offset: float, lateral: float
) -> tuple[float, float]:
    """Where to assume a goalie that was never seen (our design, not the paper's).

    ``lateral == 0``: its usual spot, ``goalie_offset`` in front of the goal
    centre, which puts it on every shot line (the skill becomes ``dribble``).
    ``lateral > 0``: the point ``goalie_offset`` in front of the goal line,
    ``lateral`` metres off the ball -> goal-centre line (on the side of the
    goal centre's normal that points to +y), so that an unseen goalie leaves
    the shot open and the decision falls to the memory's majority skill
    (``goal_score``: 79-84 % of the attacker cases) with the straight kick.
    """
    bx, by = ball
    dx, dy = goal_x - bx, 0.0 - by
    n = math.hypot(dx, dy)
    if lateral <= 0.0 or n < 1e-9:
        return goal_x - goalie_offset, 0.0
    ux, uy = dx / n, dy / n
    x = goal_x - goalie_offset
    # the point on the shot line at x, then `lateral` along the line's left normal (-uy, ux)
    t = (x - bx) / ux if abs(ux) > 1e-9 else 0.0
    return x - lateral * uy, by + t * uy + lateral * ux
