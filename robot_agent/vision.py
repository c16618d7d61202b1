"""Camera geometry and active vision: head tracking and the search-ball motion.

Paper 1 §4.1: "Rather than including head motions in the case output, we have
simply developed a tracking function to automatically focus the on-board
camera on objects which are significant to the behavior (active vision).
Hence, our case output simply includes the robot motion vector."  This module
is that tracking function, plus the search motion that paper 2 §3.1 implies
when the ball tracker reports the ball lost (the issue: "the agent runs a
search-ball head/body motion").

Camera model (shared with the field server's projection, DESIGN.md):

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
  :func:`robot_from_image` — the geometry;
* :func:`head_angles_for_point`, :func:`head_angles_for_image` — pointing;
* :class:`SearchBall` — head sweep plus slow body turn;
* :class:`ActiveVision` — picks what to look at each frame and returns a
  :class:`HeadCommand`.

Configuration lives in ``robot_agent/vision.toml`` (:func:`load_vision_config`).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from team_runtime.messages import CameraObject, ObjectKind, Perception
from team_runtime.specs import CameraSpec, HeadSpec, RobotSpec

__all__ = [
    "ConfigError",
    "VisionConfig",
    "load_vision_config",
    "image_ray",
    "image_to_plane",
    "point_to_image",
    "robot_from_image",
    "range_from_area",
    "head_angles_for_point",
    "head_angles_for_image",
    "clamp_head",
    "HeadCommand",
    "SearchBall",
    "ActiveVision",
]


# --------------------------------------------------------------------------- config


class ConfigError(ValueError):
    """A configuration file that cannot be used; names the file and the key."""


class Section:
    """Typed access to one TOML table; errors name the file and the dotted key.

    Shared by the world model, active vision and the demonstrators.
    """

    def __init__(self, data: Mapping[str, Any], source: str, prefix: str = ""):
        self.data, self.source, self.prefix = data, source, prefix

    def _key(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def sub(self, key: str) -> "Section":
        node = self.data.get(key)
        if not isinstance(node, dict):
            raise ConfigError(f"{self.source}: missing table [{self._key(key)}]")
        return Section(node, self.source, self._key(key))

    def raw(self, key: str) -> Any:
        if key not in self.data:
            raise ConfigError(f"{self.source}: missing key {self._key(key)!r}")
        return self.data[key]

    def number(self, key: str, lo: float = -math.inf, hi: float = math.inf) -> float:
        v = self.raw(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{self.source}: {self._key(key)!r} must be a number, got {type(v).__name__}")
        v = float(v)
        if not math.isfinite(v) or v < lo or v > hi:
            raise ConfigError(f"{self.source}: {self._key(key)!r} = {v} must lie in [{lo}, {hi}]")
        return v

    def positive(self, key: str) -> float:
        v = self.number(key)
        if v <= 0.0:
            raise ConfigError(f"{self.source}: {self._key(key)!r} must be > 0, got {v}")
        return v

    def angle(self, key: str, lo_deg: float = -360.0, hi_deg: float = 360.0) -> float:
        return math.radians(self.number(key, lo_deg, hi_deg))

    def integer(self, key: str, lo: int = 0, hi: int = 2**31) -> int:
        v = self.raw(key)
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise ConfigError(f"{self.source}: {self._key(key)!r} must be an integer in [{lo}, {hi}], got {v!r}")
        return v

    def string(self, key: str) -> str:
        v = self.raw(key)
        if not isinstance(v, str):
            raise ConfigError(f"{self.source}: {self._key(key)!r} must be a string, got {type(v).__name__}")
        return v

    def numbers(self, key: str) -> tuple[float, ...]:
        v = self.raw(key)
        if not isinstance(v, list) or not v:
            raise ConfigError(f"{self.source}: {self._key(key)!r} must be a non-empty list of numbers")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise ConfigError(f"{self.source}: {self._key(key)}[{i}] must be a finite number, got {x!r}")
            out.append(float(x))
        return tuple(out)


def read_toml(path: str | Path | None, package: str, default_name: str) -> Section:
    """Read a TOML file: ``path`` if given, else ``default_name`` shipped in ``package``."""
    if path is None:
        res = resources.files(package) / default_name
        source, text = f"{package}/{default_name}", res.read_text(encoding="utf-8")
    else:
        p = Path(path)
        if not p.is_file():
            raise ConfigError(f"config file {p} does not exist")
        source, text = str(p), p.read_text(encoding="utf-8")
    try:
        return Section(tomllib.loads(text), source)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None


@dataclass(frozen=True)
class VisionConfig:
    """Numbers of ``vision.toml``; angles in rad, times in s."""

    robot_centroid_height_fraction: float  #: of the body height
    robot_cross_section_fraction: float  #: of mean(body length, width) x height
    max_plane_range: float  #: m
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
    """Load ``vision.toml`` (the shipped one when ``path`` is None)."""
    s = read_toml(path, "robot_agent", "vision.toml")
    cm, tr, se, fo = s.sub("camera_model"), s.sub("tracking"), s.sub("search"), s.sub("focus")
    cf = s.sub("camera_forward_m")
    forward = {name: cf.number(name, -1.0, 1.0) for name in cf.data}
    focus = {}
    for behaviour in fo.data:
        name = fo.string(behaviour)
        try:
            focus[behaviour] = ObjectKind(name)
        except ValueError:
            kinds = ", ".join(k.value for k in ObjectKind)
            raise ConfigError(f"{s.source}: focus.{behaviour} = {name!r} is not an object kind ({kinds})") from None
    return VisionConfig(
        robot_centroid_height_fraction=cm.number("robot_centroid_height_fraction", 0.0, 1.0),
        robot_cross_section_fraction=cm.positive("robot_cross_section_fraction"),
        max_plane_range=cm.positive("max_plane_range_m"),
        gain=tr.number("gain", 0.0, 1.0),
        idle_nod=tr.angle("idle_nod_deg", -90.0, 90.0),
        reach_tolerance=tr.angle("reach_tolerance_deg", 0.0, 90.0),
        sweep_speed=math.radians(se.positive("sweep_speed_deg_s")),
        pan_fraction=se.number("pan_fraction", 0.0, 1.0),
        nod_levels=tuple(math.radians(x) for x in se.numbers("nod_levels_deg")),
        turn_fraction=se.number("turn_fraction", 0.0, 1.0),
        turn_delay=se.number("turn_delay_s", 0.0, 1e6),
        focus=focus,
        camera_forward=forward,
        source=s.source,
    )


# --------------------------------------------------------------------------- geometry


def _check_image(u: float, v: float) -> None:
    if not (math.isfinite(u) and math.isfinite(v)):
        raise ValueError(f"image position (u={u}, v={v}) must be finite")


def image_ray(u: float, v: float, head_pan: float, head_nod: float, camera: CameraSpec) -> tuple[float, float, float]:
    """Direction (robot frame, not normalized) of the ray through image point (u, v).

    In the camera frame (forward, left, up) the ray is ``(1, -xn, -yn)`` with
    ``xn = (u - 0.5) 2 tan(hfov/2)`` (right) and ``yn = (v - 0.5) 2 tan(vfov/2)``
    (down); the head pitches it down by ``nod`` and yaws it left by ``pan``.
    """
    _check_image(u, v)
    xn = (u - 0.5) * 2.0 * math.tan(camera.hfov / 2.0)
    yn = (v - 0.5) * 2.0 * math.tan(camera.vfov / 2.0)
    cn, sn = math.cos(head_nod), math.sin(head_nod)
    fx = cn - yn * sn
    fy = -xn
    fz = -sn - yn * cn
    cp, sp = math.cos(head_pan), math.sin(head_pan)
    return (cp * fx - sp * fy, sp * fx + cp * fy, fz)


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

    The ground-plane inverse projection of the issue (with ``plane_height`` the
    height of the object's centroid: the ball's radius, half a robot's height).
    Returns None when the ray does not reach the plane in front of the camera
    (at or above the horizon for a plane below the camera).
    """
    rx, ry, rz = image_ray(u, v, head_pan, head_nod, camera)
    dz = plane_height - camera.height
    if abs(rz) < 1e-12:
        return None
    t = dz / rz
    if t <= 0.0:
        return None
    return (camera_forward + t * rx, t * ry)


def point_to_image(
    x: float, y: float, z: float, head_pan: float, head_nod: float, camera: CameraSpec, camera_forward: float = 0.0
) -> tuple[float, float] | None:
    """Normalized image position (u, v) of robot-frame point (x, y, z); None behind the camera.

    The inverse of :func:`image_ray`.  The result may lie outside [0, 1]
    (outside the field of view); callers check.
    """
    px, py, pz = x - camera_forward, y, z - camera.height
    cp, sp = math.cos(head_pan), math.sin(head_pan)
    qx, qy = cp * px + sp * py, -sp * px + cp * py  # undo the pan
    cn, sn = math.cos(head_nod), math.sin(head_nod)
    fwd = cn * qx - sn * pz  # camera forward (cos nod, 0, -sin nod)
    up = sn * qx + cn * pz  # camera up (sin nod, 0, cos nod)
    if fwd <= 1e-9:
        return None
    xn, yn = -qy / fwd, -up / fwd
    return (0.5 + xn / (2.0 * math.tan(camera.hfov / 2.0)), 0.5 + yn / (2.0 * math.tan(camera.vfov / 2.0)))


def range_from_area(area: float, object_width: float, object_height: float, camera: CameraSpec) -> float | None:
    """Distance (m) at which an object of the given frontal size fills ``area`` of the image.

    Pinhole: the image spans ``4 tan(hfov/2) tan(vfov/2)`` square units at unit
    distance, so ``area = w h / (d^2 * 4 tan(hfov/2) tan(vfov/2))``.
    """
    if not (area > 0.0) or not math.isfinite(area):
        return None
    span = 4.0 * math.tan(camera.hfov / 2.0) * math.tan(camera.vfov / 2.0)
    return math.sqrt(object_width * object_height / (area * span))


def robot_from_image(obj: CameraObject, head_pan: float, head_nod: float, robot: RobotSpec, cfg: VisionConfig) -> tuple[float, float] | None:
    """Approximate robot-frame ground position (x, y) of a seen robot (kind mate or rival).

    The centroid ray is intersected with the plane at the seen robot's centroid
    height (``robot_centroid_height_fraction`` of the body height; mates and
    rivals are assumed to share the viewer's model).  When that plane is not
    reached within ``max_plane_range`` (the ray is near the horizon), the range
    comes from the blob's area (:func:`range_from_area`) along the ray's bearing.
    A clipped blob's centroid is biased towards the image centre; the estimate
    is still used (the world model smooths and ages it).
    """
    if obj.kind not in (ObjectKind.MATE, ObjectKind.RIVAL):
        raise ValueError(f"robot_from_image needs a mate or rival, got {obj.kind.value}")
    body = robot.body
    zc = cfg.robot_centroid_height_fraction * body.height
    fwd = cfg.camera_forward_for(robot)
    p = image_to_plane(obj.u, obj.v, head_pan, head_nod, robot.camera, zc, fwd)
    if p is not None and math.hypot(p[0] - fwd, p[1]) <= cfg.max_plane_range:
        return p
    width = cfg.robot_cross_section_fraction * (body.length + body.width) / 2.0
    d = range_from_area(obj.area, width, body.height, robot.camera)
    if d is None:
        return None
    rx, ry, rz = image_ray(obj.u, obj.v, head_pan, head_nod, robot.camera)
    horiz = math.hypot(rx, ry)
    if horiz < 1e-9:
        return None
    d_ground = d * horiz / math.sqrt(rx * rx + ry * ry + rz * rz)
    return (fwd + d_ground * rx / horiz, d_ground * ry / horiz)


# --------------------------------------------------------------------------- pointing


def clamp_head(pan: float, nod: float, head: HeadSpec) -> tuple[float, float]:
    """Clamp (pan, nod) to the head's joint ranges."""
    return (min(max(pan, head.pan_min), head.pan_max), min(max(nod, head.nod_min), head.nod_max))


def head_angles_for_point(
    x: float, y: float, z: float, camera: CameraSpec, camera_forward: float = 0.0
) -> tuple[float, float]:
    """Unclamped (pan, nod) that put robot-frame point (x, y, z) at the image centre."""
    if not all(math.isfinite(c) for c in (x, y, z)):
        raise ValueError(f"target point ({x}, {y}, {z}) must be finite")
    dx = x - camera_forward
    return (math.atan2(y, dx), math.atan2(camera.height - z, math.hypot(dx, y)))


def head_angles_for_image(u: float, v: float, head_pan: float, head_nod: float, camera: CameraSpec) -> tuple[float, float]:
    """Unclamped (pan, nod) that centre the object now seen at (u, v).

    Exact for the pinhole model: the target is the direction of the object's
    ray (:func:`image_ray`), independent of its distance.
    """
    rx, ry, rz = image_ray(u, v, head_pan, head_nod, camera)
    return (math.atan2(ry, rx), math.atan2(-rz, math.hypot(rx, ry)))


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

    def __init__(self, robot: RobotSpec, cfg: VisionConfig | None = None, ball_radius: float = 0.04):
        self.robot = robot
        self.cfg = cfg or load_vision_config()
        self.ball_radius = ball_radius
        self.search = SearchBall(robot, self.cfg)
        self.camera_forward = self.cfg.camera_forward_for(robot)
        self.last_bearing = 0.0  #: robot-frame bearing of the focus object when last seen, rad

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
