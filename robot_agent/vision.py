"""Camera geometry and active vision: head tracking and the search-ball motion.

Paper 1 §4.1: "Rather than including head motions in the case output, we have
simply developed a tracking function to automatically focus the on-board
camera on objects which are significant to the behavior (active vision).
Hence, our case output simply includes the robot motion vector."  This module
is that tracking function, plus the search motion that paper 2 §3.1 implies
when the ball tracker reports the ball lost (the issue: "the agent runs a
search-ball head/body motion").

Camera model (shared with the field server's projection, docs/design.md "Units and frames"):

* a pinhole camera ``camera_forward`` ahead of the body centre along the body
  axis and ``camera.height`` above the ground (the field server's geometry),
  on a head with two angles: ``pan`` (yaw, left positive) and ``nod`` (the
  camera pitch, *down* positive);
* image coordinates ``u`` (0 = left edge, 1 = right edge) and ``v`` (0 = top,
  1 = bottom), normalized; the image plane at unit distance spans
  ``2 tan(hfov/2)`` by ``2 tan(vfov/2)``;
* robot frame x forward, y left, z up.

Provides (B-Human style, pure functions on plain data):

* :func:`image_ray`, :func:`image_to_plane`, :func:`point_to_image`,
  :func:`robot_from_image` (and its forward model :func:`robot_blob`) — the geometry;
* :func:`head_angles_for_point`, :func:`head_angles_for_image` — pointing;
* :class:`SearchBall` — head sweep plus slow body turn;
* :class:`ActiveVision` — picks what to look at each frame and returns a
  :class:`HeadCommand`.

Configuration lives in ``robot_agent/vision.toml`` (:func:`load_vision_config`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from team_runtime import config as _config
from team_runtime import geometry
from team_runtime.messages import CameraObject, ObjectKind, Perception
from team_runtime.specs import CameraSpec, HeadSpec, RobotSpec

try:  # the compiled robot fit (robot_agent/kernels/_fit.c, built by ``pip install -e .``)
    from .kernels._fit import fit as _kernel_fit
    from .kernels._fit import grid as _kernel_grid
except ImportError:  # pragma: no cover - a checkout used without installing it
    _kernel_fit = _kernel_grid = None
    logging.getLogger(__name__).warning(
        "robot_agent.kernels._fit is not built (run `pip install -e .` in the checkout): "
        "robot fits use the numpy reference, about 5x slower"
    )

#: Whether the compiled robot fit is available (:func:`robot_from_image` falls back to the numpy reference).
HAVE_KERNEL = _kernel_fit is not None

__all__ = [
    "ConfigError",
    "VisionConfig",
    "load_vision_config",
    "image_ray",
    "image_to_plane",
    "point_to_image",
    "robot_from_image",
    "robot_blob",
    "range_from_area",
    "head_angles_for_point",
    "head_angles_for_image",
    "clamp_head",
    "HeadCommand",
    "SearchBall",
    "ActiveVision",
]


# --------------------------------------------------------------------------- config


class ConfigError(_config.ConfigError):
    """A configuration file that cannot be used; names the file and the key."""


@dataclass(frozen=True)
class VisionConfig:
    """Numbers of ``vision.toml``; angles in rad, times in s."""

    robot_centroid_height_fraction: float  #: of the body height
    robot_cross_section_fraction: float  #: of mean(body length, width)
    max_plane_range: float  #: m
    robot_range_grid: np.ndarray  #: candidate forward distances of a seen robot from the lens, m
    robot_v_sigma: float  #: normalized image units
    robot_log_area_sigma: float  #: natural log of the area ratio
    robot_edge_margin: float  #: normalized image units
    gain: float  #: fraction of the pointing error corrected per command
    idle_nod: float  #: rad, down positive
    reach_tolerance: float  #: rad
    sweep_speed: float  #: rad/s
    pan_fraction: float  #: of the smaller pan limit
    nod_levels: tuple[float, ...]  #: rad, down positive
    turn_fraction: float  #: of the walk's turn_max
    turn_delay: float  #: s
    focus: Mapping[str, ObjectKind]  #: behaviour id -> object kind
    camera_forward: Mapping[str, float]  #: robot model name -> lens ahead of the body centre, m
    source: str

    def camera_forward_for(self, robot: RobotSpec) -> float:
        """The lens offset (m) of ``robot``: its spec's ``camera.forward`` if present, else this table, else 0."""
        own = getattr(robot.camera, "forward", None)
        if own is not None:
            return float(own)
        return self.camera_forward.get(robot.name, 0.0)


def load_vision_config(path: str | Path | None = None) -> VisionConfig:
    """Load ``vision.toml`` (the shipped one when ``path`` is None); ranges are :class:`~robot_agent.schemas.VisionFile`'s."""
    from .schemas import VisionFile

    f, source = _config.load_file(path, "robot_agent", "vision.toml", VisionFile, error=ConfigError)
    cm = f.camera_model
    grid = np.geomspace(cm.robot_range_min_m, cm.robot_range_max_m, cm.robot_range_steps)
    grid.setflags(write=False)
    return _config.build(
        VisionConfig, cm, f.tracking, f.search,
        robot_range_grid=grid, focus=dict(f.focus), camera_forward=dict(f.camera_forward_m), source=source,
    )


# --------------------------------------------------------------------------- geometry


def image_ray(u: float, v: float, head_pan: float, head_nod: float, camera: CameraSpec) -> tuple[float, float, float]:
    """Direction (robot frame, not normalized) of the ray through image point (u, v): :func:`team_runtime.geometry.image_ray`."""
    return geometry.image_ray(u, v, head_pan, head_nod, camera)


def image_to_plane(
    u: float,
    v: float,
    head_pan: float,
    head_nod: float,
    camera: CameraSpec,
    plane_height: float = 0.0,
    camera_forward: float = 0.0,
) -> tuple[float, float] | None:
    """Robot-frame (x, y) where the ray through (u, v) meets the plane z = ``plane_height``.

    The ground-plane inverse projection (:func:`team_runtime.geometry.image_to_plane`), with
    ``plane_height`` the height of the object's centroid (the ball's radius, half a robot's height).
    Returns None when the ray does not reach the plane in front of the camera.
    """
    return geometry.image_to_plane(u, v, head_pan, head_nod, camera, plane_height, camera_forward)


def point_to_image(
    x: float, y: float, z: float, head_pan: float, head_nod: float, camera: CameraSpec, camera_forward: float = 0.0
) -> tuple[float, float] | None:
    """Normalized image position (u, v) of robot-frame point (x, y, z); None behind the camera.

    The inverse of :func:`image_ray`.  The result may lie outside [0, 1]
    (outside the field of view); callers check.
    """
    return geometry.project(x, y, z, head_pan, head_nod, camera, camera_forward)


def range_from_area(area: float, object_width: float, object_height: float, camera: CameraSpec) -> float | None:
    """Distance (m) at which an object of the given frontal size fills ``area`` of the image.

    Pinhole: the image spans ``4 tan(hfov/2) tan(vfov/2)`` square units at unit
    distance, so ``area = w h / (d^2 * 4 tan(hfov/2) tan(vfov/2))``.
    """
    if not (area > 0.0) or not math.isfinite(area):
        return None
    span = 4.0 * math.tan(camera.hfov / 2.0) * math.tan(camera.vfov / 2.0)
    return math.sqrt(object_width * object_height / (area * span))


def _silhouette(
    d: np.ndarray, bearing: np.ndarray | float, head_pan: float, head_nod: float, camera: CameraSpec, width: float, height: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Image box (u0, u1, v0, v1) and validity of an upright box robot at lens ground distances ``d``.

    The robot's centre stands at ground distance ``d`` (array, m) from the lens
    along ``bearing`` (robot frame, rad); its silhouette spans ``width`` across
    the line of sight and ``height`` from the ground up, the same box model as
    the field server's camera (``field_server/camera.py``).
    """
    ku, kv = geometry.focal_lengths(camera)
    a = d * np.cos(bearing - head_pan)  # forward in the yawed head frame
    b = d * np.sin(bearing - head_pan)  # left
    cn, sn = math.cos(head_nod), math.sin(head_nod)
    vs = []
    xs = []
    for dz in (-camera.height, height - camera.height):
        X, Z = geometry.nod_rotate(a, dz, cn, sn)
        xs.append(X)
        vs.append(0.5 - kv * Z / np.maximum(X, 1e-6))
    X = np.minimum(xs[0], xs[1])
    valid = X > 1e-3
    xm = np.maximum(0.5 * (xs[0] + xs[1]), 1e-6)
    uc = 0.5 - ku * b / xm
    hw = ku * (width / 2.0) / xm
    return uc - hw, uc + hw, np.minimum(vs[0], vs[1]), np.maximum(vs[0], vs[1]), valid


def robot_blob(
    x: float, y: float, head_pan: float, head_nod: float, robot: RobotSpec, cfg: VisionConfig, kind: ObjectKind = ObjectKind.RIVAL
) -> CameraObject | None:
    """The forward model of :func:`robot_from_image`: the noise-free blob of a robot at robot-frame (x, y).

    None when no part of it is in the image.  Used by the tests and the
    kinematic pitch (:mod:`robot_agent.demonstrate.kinsim`).
    """
    fwd = cfg.camera_forward_for(robot)
    d = math.hypot(x - fwd, y)
    bearing = math.atan2(y, x - fwd)
    width = cfg.robot_cross_section_fraction * (robot.body.length + robot.body.width) / 2.0
    u0, u1, v0, v1, ok = (float(a[0]) for a in _silhouette(np.array([d]), bearing, head_pan, head_nod, robot.camera, width, robot.body.height))
    cu0, cu1, cv0, cv1 = (min(max(a, 0.0), 1.0) for a in (u0, u1, v0, v1))
    if not ok or cu1 <= cu0 or cv1 <= cv0:
        return None
    clipped = (cu0, cu1, cv0, cv1) != (u0, u1, v0, v1)
    return CameraObject(kind, (cu0 + cu1) / 2.0, (cv0 + cv1) / 2.0, (cu1 - cu0) * (cv1 - cv0), clipped)


_FIT_CACHE: dict[tuple, tuple[VisionConfig, RobotSpec, tuple[float, float] | None]] = {}
_FIT_CACHE_SIZE = 64  # blobs of the last few frames: the world model and a demonstrator fit the same ones


def robot_from_image(obj: CameraObject, head_pan: float, head_nod: float, robot: RobotSpec, cfg: VisionConfig) -> tuple[float, float] | None:
    """Approximate robot-frame ground position (x, y) of a seen robot (kind mate or rival).

    Results are memoized for the last few blobs (the world model and a
    demonstrator fit the same blobs of a frame; a fit takes about 0.1 ms).

    The camera reports a blob's centroid and area only, and a near robot's
    blob is cut by the image edges (its feet below the frame, its top above it
    when the head looks down, its side beyond the left or right edge), so a
    plain ground-plane intersection of the centroid ray is badly biased exactly
    when it matters.  Instead the blob is explained by a model
    (:func:`robot_blob`): an upright box robot of the viewer's own size (mates
    and rivals are assumed to share it; apparent width
    ``robot_cross_section_fraction`` × (length + width) / 2) standing on the
    ground, its box cut to the frame.

    Candidates are the robot centre's forward distance ``a`` from the lens in
    the head's yawed frame, on a log grid (``robot_range_*``).  For each ``a``
    the box's image rows follow from the head nod, and its column from the
    observed centroid ``u`` under three hypotheses: not cut sideways (centre
    column = ``u``), cut by the right edge (the visible part [c − w, 1] has
    its middle at ``u``) or by the left edge; the hypothesis must be
    consistent with the box's image width.  The candidate whose visible
    centroid row and log visible area best match the blob (weights
    ``robot_v_sigma``, ``robot_log_area_sigma``) is the estimate.  A blob not
    flagged ``clipped`` must be wholly inside the frame.  Returns None when no
    candidate explains it, and for a clipped blob whose centroid lies within
    ``robot_edge_margin`` of the left or right edge: such a sliver fits a far
    robot just leaving the image as well as a near one mostly outside it.
    """
    if obj.kind not in (ObjectKind.MATE, ObjectKind.RIVAL):
        raise ValueError(f"robot_from_image needs a mate or rival, got {obj.kind.value}")
    key = (obj.u, obj.v, obj.area, obj.clipped, head_pan, head_nod, id(robot), id(cfg))
    hit = _FIT_CACHE.get(key)
    if hit is not None and hit[0] is cfg and hit[1] is robot:  # the entry holds them: ids not reused
        return hit[2]
    out = (_fit_robot if HAVE_KERNEL else _fit_robot_numpy)(obj, head_pan, head_nod, robot, cfg)
    if len(_FIT_CACHE) >= _FIT_CACHE_SIZE:
        _FIT_CACHE.pop(next(iter(_FIT_CACHE)))
    _FIT_CACHE[key] = (cfg, robot, out)
    return out


_GRID: dict[tuple, tuple] = {}  #: the grid's blob-independent arrays of the newest head nod (one entry)
_TABLE: dict[tuple, tuple] = {}  #: the same for the compiled fit: its table of rows (one entry)
_NROW, _ROW_XM = 8, 2  #: rows of the compiled fit's table and the row of the mean depth (robot_agent/kernels/_fit.c)


def _per_nod(cache: dict[tuple, tuple], build, head_nod: float, robot: RobotSpec, cfg: VisionConfig) -> tuple:
    """``build(head_nod, robot, cfg)``, kept in ``cache`` for the newest nod only: the robots of one frame share it."""
    key = (head_nod, id(robot), id(cfg))
    hit = cache.get(key)
    if hit is not None and hit[0] is cfg and hit[1] is robot:  # the entry holds them: ids not reused
        return hit[2]
    out = build(head_nod, robot, cfg)
    cache.clear()
    cache[key] = (cfg, robot, out)
    return out


def _unfittable(obj: CameraObject, cfg: VisionConfig) -> bool:
    """A blob no fit is tried on: no area, or a clipped sliver at the side edge (a far robot mostly in view
    or a near one mostly out)."""
    return not (obj.area > 0.0) or (obj.clipped and min(obj.u, 1.0 - obj.u) < cfg.robot_edge_margin)


def _ground_point(k: int, uck: float, a, xm, ku: float, forward: float, head_pan: float) -> tuple[float, float]:
    """Robot-frame (x, y) of candidate ``k`` (range ``a[k]``, mean depth ``xm[k]``) whose box centre is at image column ``uck``."""
    ak = float(a[k])
    bk = (0.5 - uck) * float(xm[k]) / ku  # left of the head axis
    cp, sp = math.cos(head_pan), math.sin(head_pan)
    return (forward + cp * ak - sp * bk, sp * ak + cp * bk)


def _fit_table(head_nod: float, robot: RobotSpec, cfg: VisionConfig) -> tuple:
    """:func:`_fit_grid_numpy` for the compiled fit: the same rows, as one (8, G) table, for the newest nod."""
    return _per_nod(_TABLE, _build_table, head_nod, robot, cfg)


def _build_table(head_nod: float, robot: RobotSpec, cfg: VisionConfig) -> tuple:
    cam, body = robot.camera, robot.body
    ku, kv = geometry.focal_lengths(cam)
    w2 = cfg.robot_cross_section_fraction * (body.length + body.width) / 4.0  # half width, m
    a = cfg.robot_range_grid
    g = len(a)
    tab = np.empty((_NROW, g))
    _kernel_grid(a, tab, cam.height, body.height, w2, math.cos(head_nod), math.sin(head_nod), ku, kv, np.log)
    return (tab, ku, a, tab[_ROW_XM], cfg.camera_forward_for(robot), np.empty(2 * g), np.empty(2 * g))


def _fit_robot(obj: CameraObject, head_pan: float, head_nod: float, robot: RobotSpec, cfg: VisionConfig) -> tuple[float, float] | None:
    """:func:`_fit_robot_numpy` compiled (robot_agent/kernels/_fit.c): the same candidates, costs and choice, bit for bit."""
    if _unfittable(obj, cfg):
        return None
    tab, ku, a, xm, forward, scratch, cost = _fit_table(head_nod, robot, cfg)
    got = _kernel_fit(tab, obj.u, obj.v, math.log(obj.area), obj.clipped, cfg.robot_v_sigma, cfg.robot_log_area_sigma,
                      _SIDE_EPS, np.log, scratch, cost)
    if got is None:
        return None
    return _ground_point(*got, a, xm, ku, forward, head_pan)


def _fit_grid_numpy(head_nod: float, robot: RobotSpec, cfg: VisionConfig) -> tuple:
    """What :func:`robot_from_image`'s candidates share for one head nod, whatever the blob: the box's
    image rows, visible height, mean depth, half image width, and the log visible area when not cut
    sideways.  Kept for the newest nod: the robots of one frame share it."""
    return _per_nod(_GRID, _build_grid, head_nod, robot, cfg)


def _build_grid(head_nod: float, robot: RobotSpec, cfg: VisionConfig) -> tuple:
    cam, body = robot.camera, robot.body
    ku, kv = geometry.focal_lengths(cam)
    H, h = cam.height, body.height
    w2 = cfg.robot_cross_section_fraction * (body.length + body.width) / 4.0  # half width, m
    cn, sn = math.cos(head_nod), math.sin(head_nod)
    a = cfg.robot_range_grid
    acn, asn = a * cn, a * sn  # geometry.nod_rotate of the grid, its products shared by both edges
    X0, Z0 = acn - (-H) * sn, asn + (-H) * cn  # depth and height of the bottom edge (z = 0)
    X1, Z1 = acn - (h - H) * sn, asn + (h - H) * cn  # the top edge (z = h)
    ok = np.minimum(X0, X1) > 1e-3
    X0, X1 = np.maximum(X0, 1e-3), np.maximum(X1, 1e-3)
    vb = 0.5 - kv * Z0 / X0
    vt = 0.5 - kv * Z1 / X1
    v0, v1 = np.minimum(vb, vt), np.maximum(vb, vt)
    cv0, cv1 = np.maximum(v0, 0.0), np.minimum(v1, 1.0)
    vis_h = cv1 - cv0
    ok &= vis_h > 0.0
    xm = 0.5 * (X0 + X1)
    hw = (ku * w2) / xm  # half image width of the box
    mid_v = 0.5 * (cv0 + cv1)
    width = 2.0 * hw
    wide = width > 1.0
    inside_v = (v0 >= 0.0) & (v1 <= 1.0)
    log_vis0 = np.log(np.maximum(np.minimum(width, 1.0) * vis_h, 1e-12))  # not cut sideways
    ok_inside = ok & inside_v  # an unclipped blob's box lies wholly inside the frame
    ok_wide = ok & wide
    return (a, ku, ok, vis_h, xm, hw, mid_v, ok_wide, ok_inside, log_vis0, cfg.camera_forward_for(robot))


_SIDE_EPS = 1e-9  #: margin around u = 0.5 beyond which an edge hypothesis cannot fit, far above the rounding of uc


def _fit_robot_numpy(obj: CameraObject, head_pan: float, head_nod: float, robot: RobotSpec, cfg: VisionConfig) -> tuple[float, float] | None:
    """The robot fit in numpy (:func:`robot_from_image`'s reference; :func:`_fit_robot` is it compiled)."""
    if _unfittable(obj, cfg):
        return None
    a, ku, ok, vis_h, xm, hw, mid_v, ok_wide, ok_inside, log_vis0, forward = _fit_grid_numpy(head_nod, robot, cfg)
    u = obj.u
    sv, sa = cfg.robot_v_sigma, cfg.robot_log_area_sigma
    row = ((mid_v - obj.v) / sv) ** 2
    log_a = math.log(obj.area)
    best = (math.inf, 0, 0.0)
    # the box centre's image column under three hypotheses: not cut sideways,
    # cut by the right edge, cut by the left edge (the visible part's middle is u);
    # a hypothesis no candidate fits has every cost inf and never beats ``best``
    for hyp in range(3):
        if hyp == 0:
            uc = u
            inside = hw <= min(u, 1.0 - u)
            if obj.clipped:
                good = (inside & ok) | ok_wide  # inside, or wider than the frame
            else:
                good = inside & ok_inside
            log_vis = log_vis0
        elif not obj.clipped:
            break
        elif (hyp == 1 and u < 0.5 - _SIDE_EPS) or (hyp == 2 and u > 0.5 + _SIDE_EPS):
            continue  # cut by the right edge needs u >= 0.5 (uc >= hw), by the left edge u <= 0.5 (uc + hw <= 1)
        else:
            if hyp == 1:
                uc = 2.0 * u - 1.0 + hw
                good = (uc + hw > 1.0) & (uc >= hw) & ok
                vis_w = 1.0 - uc + hw
            else:
                uc = 2.0 * u - hw
                good = (uc < hw) & (uc + hw <= 1.0) & ok
                vis_w = uc + hw
            log_vis = np.log(np.maximum(vis_w * vis_h, 1e-12))
        cost = np.where(good, row + ((log_vis - log_a) / sa) ** 2, np.inf)
        k = int(np.argmin(cost))
        if cost[k] < best[0]:
            best = (float(cost[k]), k, float(uc if hyp == 0 else uc[k]))
    if not math.isfinite(best[0]):
        return None
    _, k, uck = best
    return _ground_point(k, uck, a, xm, ku, forward, head_pan)


# --------------------------------------------------------------------------- pointing


def clamp_head(pan: float, nod: float, head: HeadSpec) -> tuple[float, float]:
    """Clamp (pan, nod) to the head's joint ranges."""
    return (min(max(pan, head.pan_min), head.pan_max), min(max(nod, head.nod_min), head.nod_max))


def head_angles_for_point(
    x: float, y: float, z: float, camera: CameraSpec, camera_forward: float = 0.0
) -> tuple[float, float]:
    """Unclamped (pan, nod) that put robot-frame point (x, y, z) at the image centre (:func:`team_runtime.geometry.head_angles`)."""
    return geometry.head_angles(x, y, z, camera, camera_forward)


def head_angles_for_image(u: float, v: float, head_pan: float, head_nod: float, camera: CameraSpec) -> tuple[float, float]:
    """Unclamped (pan, nod) that centre the object now seen at (u, v).

    Exact for the pinhole model: the target is the direction of the object's
    ray (:func:`image_ray`), independent of its distance.
    """
    return geometry.head_angles_for_ray(geometry.image_ray(u, v, head_pan, head_nod, camera))


@dataclass(frozen=True)
class HeadCommand:
    """What active vision asks of the head (and, while searching, of the body).

    ``pan``/``nod`` are joint targets within the head limits, rad.  ``turn`` is
    a body turn rate (rad/s, counter-clockwise positive) that the search asks
    for, else None: the behaviour decides the body motion.  ``reachable`` is
    False when the target lies beyond the pan range (the body should turn
    towards it).  ``mode`` is ``image`` (centring a seen object), ``estimate``
    (pointing at an estimated position), ``search`` or ``idle``.
    """

    pan: float
    nod: float
    turn: float | None
    reachable: bool
    mode: str


class SearchBall:
    """Search motion when the ball is lost: a head sweep plus a slow body turn.

    The pan follows a triangle wave over ``±pan_fraction`` of the smaller pan
    limit at ``sweep_speed``, starting at pan 0 and moving first towards
    ``side`` (+1 left, −1 right: where the ball was last seen).  At each end of
    a sweep the camera pitch steps to the next of ``nod_levels`` (near and far
    ground).  After ``turn_delay`` the body turns towards ``side`` at
    ``turn_fraction`` of the walk's maximum turn rate.  The motion is a pure
    function of the simulated time since :meth:`start`.
    """

    def __init__(self, robot: RobotSpec, cfg: VisionConfig):
        self.head, self.cfg = robot.head, cfg
        self.amplitude = cfg.pan_fraction * min(-robot.head.pan_min, robot.head.pan_max)
        self.turn_rate = cfg.turn_fraction * robot.walk.turn_max
        self.t0: float | None = None
        self.side = 1.0

    @property
    def active(self) -> bool:
        return self.t0 is not None

    def start(self, sim_time: float, side: float = 1.0) -> None:
        self.t0 = sim_time
        self.side = 1.0 if side >= 0.0 else -1.0

    def stop(self) -> None:
        self.t0 = None

    def step(self, sim_time: float) -> tuple[float, float, float]:
        """(pan, nod, body turn) at ``sim_time``; starts the search if needed."""
        if self.t0 is None:
            self.start(sim_time)
        t = max(0.0, sim_time - self.t0)
        a = self.amplitude
        if a <= 0.0:
            pan, sweeps = 0.0, int(t * self.cfg.sweep_speed)
        else:
            x = a + self.cfg.sweep_speed * t  # position along the unrolled 4a cycle
            sweeps = int(x // (2.0 * a))
            r = x % (4.0 * a)
            pan = (-a + r) if r < 2.0 * a else (3.0 * a - r)
        nod = self.cfg.nod_levels[sweeps % len(self.cfg.nod_levels)]
        pan, nod = clamp_head(self.side * pan, nod, self.head)
        turn = self.side * self.turn_rate if t >= self.cfg.turn_delay else 0.0
        return pan, nod, turn


class ActiveVision:
    """Head tracking for the active behaviour (paper 1 §4.1).

    Requires: the perception (camera objects, measured head angles, sim time),
    the object kind the active behaviour needs (:meth:`focus_for`), and
    optionally that object's estimated robot-frame position with a lost flag
    (from the ball tracker / world model).  Provides: a :class:`HeadCommand`.

    Priority each frame: centre the focus object if it is in the image (the
    largest blob of that kind, the nearest); else point at its estimate; else,
    for the ball, run :class:`SearchBall`; else look ahead at ``idle_nod``.
    """

    REQUIRES: tuple[str, ...] = ("Perception", "Decision", "TrackedBall")  #: Decision: the focus object (focus_for)
    PROVIDES: tuple[str, ...] = ("HeadCommand",)

    def __init__(self, robot: RobotSpec, cfg: VisionConfig | None = None, ball_radius: float = 0.04):
        self.robot = robot
        self.cfg = cfg or load_vision_config()
        self.ball_radius = ball_radius
        self.search = SearchBall(robot, self.cfg)
        self.camera_forward = self.cfg.camera_forward_for(robot)
        self.last_bearing = 0.0  #: robot-frame bearing of the focus object when last seen, rad

    def reset(self) -> None:
        """A new episode: forget the search (its side and start time) and the last bearing."""
        self.search = SearchBall(self.robot, self.cfg)
        self.last_bearing = 0.0

    def focus_for(self, behaviour: str) -> ObjectKind:
        """The object kind the camera should follow for ``behaviour`` (ball if unlisted)."""
        return self.cfg.focus.get(behaviour, ObjectKind.BALL)

    def target_height(self, kind: ObjectKind) -> float:
        """Height (m) of the centre of an object of ``kind``, for pointing at estimates."""
        if kind is ObjectKind.BALL:
            return self.ball_radius
        if kind in (ObjectKind.MATE, ObjectKind.RIVAL):
            return self.cfg.robot_centroid_height_fraction * self.robot.body.height
        return 0.0

    def _command(self, pan: float, nod: float, turn: float | None, mode: str) -> HeadCommand:
        head = self.robot.head
        cp, cn = clamp_head(pan, nod, head)
        reachable = head.pan_min - self.cfg.reach_tolerance <= pan <= head.pan_max + self.cfg.reach_tolerance
        return HeadCommand(cp, cn, turn, reachable, mode)

    def step(
        self,
        perception: Perception,
        focus: ObjectKind = ObjectKind.BALL,
        estimate: tuple[float, float] | None = None,
        lost: bool = False,
    ) -> HeadCommand:
        """Head targets for this frame.

        ``estimate`` is the focus object's robot-frame ground position (m);
        ``lost`` means the tracker no longer trusts it (search instead).
        """
        cam, g = self.robot.camera, self.cfg.gain
        pan0, nod0 = perception.head_pan, perception.head_nod
        seen = [o for o in perception.objects if o.kind is focus]
        if seen:
            obj = max(seen, key=lambda o: o.area)
            pan_t, nod_t = head_angles_for_image(obj.u, obj.v, pan0, nod0, cam)
            self.last_bearing = pan_t
            self.search.stop()
            return self._command(pan0 + g * (pan_t - pan0), nod0 + g * (nod_t - nod0), None, "image")
        if estimate is not None and not lost:
            x, y = estimate
            pan_t, nod_t = head_angles_for_point(x, y, self.target_height(focus), cam, self.camera_forward)
            self.last_bearing = pan_t
            self.search.stop()
            return self._command(pan0 + g * (pan_t - pan0), nod0 + g * (nod_t - nod0), None, "estimate")
        if focus is ObjectKind.BALL:
            if not self.search.active:
                self.search.start(perception.sim_time, 1.0 if self.last_bearing >= 0.0 else -1.0)
            pan, nod, turn = self.search.step(perception.sim_time)
            return self._command(pan, nod, turn, "search")
        return self._command(0.0, self.cfg.idle_nod, None, "idle")
