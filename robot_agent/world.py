"""World model of one agent: own pose, ball, mates and rivals (issue #5, part 2).

Requires (per camera frame): the robot's :class:`~team_runtime.messages.Perception`
(noisy self-localization ``pose``, odometry ``odom_dx/dy/dtheta``, camera
objects, head angles, ``sim_time``) and optionally the ball tracker's
robot-frame estimate (:class:`RobotBall`, or any object with the attributes
``x, y, vx, vy, cov, age, lost``); asynchronously, the mates'
:class:`~team_runtime.messages.TeamWorld` messages (:meth:`World.receive`).

Provides: a :class:`WorldState` snapshot (field frame) after every
:meth:`World.step`, and the agent's own TeamWorld message
(:meth:`World.to_team_world`).

Own pose
    A three-state extended Kalman filter (x, y, θ) — the "noisy
    self-localization fused with odometry" of the issue.  Prediction composes
    the odometry step, given in the frame of the previous perception::

        x' = x + cos θ·dx − sin θ·dy,   y' = y + sin θ·dx + cos θ·dy,   θ' = θ + dθ

    with process noise growing with the step (``[pose]`` in ``world.toml``);
    the correction treats ``Perception.pose`` as a direct measurement of the
    state (H = I, heading innovation wrapped to (−π, π]).  Measurements whose
    Mahalanobis distance exceeds a χ² gate are skipped; after
    ``relocalize_after`` gated frames in a row the filter restarts on the
    measurement (the robot was moved by a scenario reset or a penalty).

Ball
    The tracker's robot-frame estimate b (paper 2 §3.1) goes to the field frame
    with the fused pose (t, θ): ``p = t + R(θ) b``, ``v = R(θ) v_b``, and
    ``P = R C Rᵀ + P_tt + J σθ² Jᵀ`` with ``J = ∂(R(θ) b)/∂θ`` (cross
    covariances between pose and ball neglected).  When the own ball is lost
    the freshest mate ball (younger than ``mate_ball_max_age_s``) is used.

Robots
    Each camera object of kind mate/rival becomes a ground position with
    :func:`robot_agent.vision.robot_from_image` and then a field position.
    Sightings (own and from mates' messages) are associated per team with the
    nearest track within ``associate_m`` and smoothed; tracks expire after
    ``stale_after_s`` and are dropped earlier when they should be in the image
    but are not seen for ``misses_to_drop`` frames.  A mate's own pose from its
    message stands for that mate (sightings of it are not separate robots).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from team_runtime import config as _config
from team_runtime.geometry import to_field, to_robot
from team_runtime.geometry import wrap_angle as _wrap_angle
from team_runtime.messages import (
    MAX_FIELD_COORD_M,
    MAX_ROBOTS,
    MAX_SPEED_M_S,
    BallEstimate,
    ObjectKind,
    Perception,
    Pose2D,
    SeenRobot,
    TeamWorld,
)
from team_runtime.specs import RobotSpec

from .errors import require_spec
from .tracking import TrackedBall
from .vision import ConfigError, VisionConfig, load_vision_config, point_to_image, robot_from_image
from .schemas import WorldFile

__all__ = [
    "WorldConfig",
    "load_world_config",
    "RobotBall",
    "FieldBall",
    "RobotEstimate",
    "WorldState",
    "PoseFilter",
    "World",
    "wrap_angle",
    "to_field",
    "to_robot",
]

_COV_MAX = 1e6  # codec range of BallEstimate covariances, m^2
_AGE_MAX = 1e9  # codec range of BallEstimate.age, s


def wrap_angle(a: float) -> float:
    """Angle wrapped to (−π, π]: :func:`team_runtime.geometry.wrap_angle` with its −π edge at +π.

    The pose filter's own edge, kept on purpose: a heading of exactly π (a red
    robot's kick-off pose faces −x) stays π in the pose estimate, the
    localization it is fed and the world state it publishes (``sin(π)`` and
    ``sin(−π)`` differ in sign), so every pose and what follows from it is
    unchanged.  Bit-identical to ``fmod(a + π, 2π)`` lifted to (0, 2π], minus π.
    """
    w = _wrap_angle(a)
    return math.pi if w == -math.pi else w


# --------------------------------------------------------------------------- config


@dataclass(frozen=True)
class WorldConfig:
    """Numbers of ``world.toml``; lengths in m, angles in rad, times in s."""

    loc_sigma_xy: float
    loc_sigma_theta: float
    odom_sigma_xy_floor: float
    odom_sigma_xy_fraction: float
    odom_sigma_theta_floor: float
    odom_sigma_theta_fraction: float
    odom_sigma_theta_per_m: float
    gate_chi2: float
    relocalize_after: int
    mate_ball_max_age: float
    associate: float
    smoothing: float
    stale_after: float
    visible_margin: float
    max_visible: float
    misses_to_drop: int
    share_max_age: float
    same_robot: float
    mate_stale_after: float
    rivals: Mapping[str, str]
    source: str


def load_world_config(path: str | Path | None = None) -> WorldConfig:
    """Load ``world.toml`` (the shipped one when ``path`` is None); ranges are :class:`~robot_agent.schemas.WorldFile`'s."""
    f, source = _config.load_file(path, "robot_agent", "world.toml", WorldFile, error=ConfigError)
    return _config.build(WorldConfig, f.pose, f.ball, f.robots, f.team, rivals=dict(f.team.rivals), source=source)


# --------------------------------------------------------------------------- representations


def _finite(name: str, v: Any) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {v!r}") from None
    if not math.isfinite(f):
        raise ValueError(f"{name} must be finite, got {f}")
    return f


@dataclass(frozen=True)
class RobotBall:
    """The ball tracker's estimate in the robot frame (input of the world model).

    ``x``, ``y`` in m (x forward, y left), ``vx``, ``vy`` in m/s (the ball's own
    velocity, expressed in the robot frame), ``cov`` the 2×2 position
    covariance in m² (a 4×4 covariance of (x, y, vx, vy), as the tracker's
    ``TrackedBall`` carries, is accepted and its position block kept), ``age`` the time since the ball was last seen in s, and
    ``lost`` True when the tracker no longer trusts the estimate.
    """

    x: float
    y: float
    vx: float = 0.0
    vy: float = 0.0
    cov: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))
    age: float = 0.0
    lost: bool = False

    def __post_init__(self) -> None:
        for name in ("x", "y", "vx", "vy", "age"):
            object.__setattr__(self, name, _finite(f"RobotBall.{name}", getattr(self, name)))
        try:
            c = np.asarray(self.cov, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"RobotBall.cov must be a 2x2 matrix, got {self.cov!r}") from None
        if c.shape == (4, 4):  # a tracker's (x, y, vx, vy) covariance: keep the position block
            c = c[:2, :2]
        if c.shape != (2, 2) or not np.all(np.isfinite(c)):
            raise ValueError(f"RobotBall.cov must be a finite 2x2 (or 4x4 state) matrix, got shape {c.shape}")
        if c[0, 0] < 0.0 or c[1, 1] < 0.0:
            raise ValueError(f"RobotBall.cov must have non-negative variances, got {c.tolist()}")
        c = (c + c.T) / 2.0
        object.__setattr__(self, "cov", ((float(c[0, 0]), float(c[0, 1])), (float(c[1, 0]), float(c[1, 1]))))
        if self.age < 0.0:
            raise ValueError(f"RobotBall.age must be >= 0, got {self.age}")
        object.__setattr__(self, "lost", bool(self.lost))

    @classmethod
    def from_any(cls, obj: Any) -> "RobotBall":
        """Build from any object with ``x, y, vx, vy, cov, age, lost`` attributes (or a mapping)."""
        if isinstance(obj, RobotBall):
            return obj
        if isinstance(obj, TrackedBall):
            return cls._from_tracked(obj)
        get = obj.get if isinstance(obj, Mapping) else (lambda k, d=None: getattr(obj, k, d))
        missing = [k for k in ("x", "y") if get(k, None) is None]
        if missing:
            raise ValueError(f"ball estimate lacks {', '.join(missing)}: {obj!r}")
        return cls(
            x=get("x"),
            y=get("y"),
            vx=get("vx", 0.0),
            vy=get("vy", 0.0),
            cov=get("cov", ((0.0, 0.0), (0.0, 0.0))),
            age=get("age", 0.0),
            lost=bool(get("lost", False)),
        )


    @classmethod
    def _from_tracked(cls, b: TrackedBall) -> "RobotBall":
        """The tracker's estimate: the same checks and values as the constructor, in plain floats
        (the per-frame path; a TrackedBall holds floats and a 4x4 covariance as nested tuples)."""
        vals = (b.x, b.y, b.vx, b.vy, b.age)
        (c00, c01, *_), (c10, c11, *_), *_ = b.cov
        if not all(math.isfinite(v) for v in (*vals, c00, c01, c10, c11)) or c00 < 0.0 or c11 < 0.0 or b.age < 0.0:
            return cls(b.x, b.y, b.vx, b.vy, b.cov, b.age, bool(b.lost))  # the checked way names what is wrong
        o = object.__new__(cls)
        for name, v in zip(("x", "y", "vx", "vy", "age"), vals):
            object.__setattr__(o, name, float(v))
        off = (c01 + c10) / 2.0  # (C + Cᵀ) / 2 as the constructor does it
        object.__setattr__(o, "cov", (((c00 + c00) / 2.0, off), ((c10 + c01) / 2.0, (c11 + c11) / 2.0)))
        object.__setattr__(o, "lost", bool(b.lost))
        return o


@dataclass(frozen=True)
class FieldBall:
    """A ball estimate in the field frame: m, m/s, m², s; ``source`` is ``own`` or ``mate:<n>``."""

    x: float
    y: float
    vx: float
    vy: float
    cov_xx: float
    cov_xy: float
    cov_yy: float
    age: float
    source: str


@dataclass(frozen=True)
class RobotEstimate:
    """Where another robot is, field frame (m).

    ``source`` is ``mate:<n>`` for a mate's own reported pose, ``own`` for a
    track last confirmed by our camera and ``seen:<n>`` for one reported only
    by mate n.  ``number`` is the shirt number when known, else 0; ``age`` is
    the time since the last confirmation, s.
    """

    team: str
    x: float
    y: float
    age: float
    source: str
    number: int = 0
    theta: float | None = None  #: heading, rad, when known (a mate's pose)


@dataclass(frozen=True)
class WorldState:
    """The world model's snapshot after one perception (field frame, SI units)."""

    tick: int
    sim_time: float  #: s
    team: str
    number: int
    pose: Pose2D  #: fused own pose
    pose_cov: tuple[tuple[float, float, float], ...]  #: 3x3 over (x, y, theta), m², m·rad, rad²
    ball: FieldBall | None  #: best ball: own when seen, else the freshest mate's
    own_ball: FieldBall | None  #: from our own tracker only (None when lost)
    mates: tuple[RobotEstimate, ...]
    rivals: tuple[RobotEstimate, ...]

    def in_robot_frame(self, x: float, y: float) -> tuple[float, float]:
        """Field point (x, y) in our robot frame (fused pose)."""
        return to_robot(self.pose, x, y)

    def ball_in_robot_frame(self) -> tuple[float, float] | None:
        return None if self.ball is None else to_robot(self.pose, self.ball.x, self.ball.y)


# --------------------------------------------------------------------------- pose filter


Mat3 = list[list[float]]


def _mm(a: Mat3, b: Mat3) -> Mat3:
    return [[a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] for j in range(3)] for i in range(3)]


def _inv3(m: Mat3) -> Mat3:
    (a, b, c), (d, e, f), (g, h, i) = m
    A, B, C = e * i - f * h, -(d * i - f * g), d * h - e * g
    det = a * A + b * B + c * C
    if abs(det) < 1e-300:
        raise ZeroDivisionError("singular 3x3 covariance")
    r = 1.0 / det
    return [
        [A * r, -(b * i - c * h) * r, (b * f - c * e) * r],
        [B * r, (a * i - c * g) * r, -(a * f - c * d) * r],
        [C * r, -(a * h - b * g) * r, (a * e - b * d) * r],
    ]


class PoseFilter:
    """EKF over (x, y, θ) fusing odometry and self-localization (see the module docstring).

    Plain-float 3×3 algebra (a numpy version costs ten times more per frame
    for matrices this small); :attr:`P` is exposed as a numpy array.
    """

    def __init__(self, cfg: WorldConfig):
        self.cfg = cfg
        self._x: list[float] | None = None  # state (x, y, theta)
        self._P: Mat3 = [[0.0] * 3 for _ in range(3)]
        self._R = (cfg.loc_sigma_xy**2, cfg.loc_sigma_xy**2, cfg.loc_sigma_theta**2)
        self.outliers = 0  #: consecutive gated measurements
        self.relocalizations = 0

    @property
    def initialized(self) -> bool:
        return self._x is not None

    @property
    def x(self) -> np.ndarray | None:
        """The state (x m, y m, θ rad), or None before the first measurement."""
        return None if self._x is None else np.array(self._x)

    @property
    def P(self) -> np.ndarray:
        """The 3×3 covariance over (x, y, θ): m², m·rad, rad²."""
        return np.array(self._P)

    def reset(self, pose: Pose2D | None = None) -> None:
        """Forget the estimate; restart on ``pose`` (with the measurement covariance) if given."""
        self.outliers = 0
        if pose is None:
            self._x = None
            self._P = [[0.0] * 3 for _ in range(3)]
        else:
            self._x = [pose.x, pose.y, wrap_angle(pose.theta)]
            r = self._R
            self._P = [[r[0], 0.0, 0.0], [0.0, r[1], 0.0], [0.0, 0.0, r[2]]]

    def predict(self, dx: float, dy: float, dtheta: float) -> None:
        if self._x is None:
            return
        c = self.cfg
        x, y, th = self._x
        ct, st = math.cos(th), math.sin(th)
        self._x = [x + ct * dx - st * dy, y + st * dx + ct * dy, wrap_angle(th + dtheta)]
        # F = [[1, 0, a], [0, 1, b], [0, 0, 1]]: F P Fᵀ written out
        a, b = -st * dx - ct * dy, ct * dx - st * dy
        step = math.hypot(dx, dy)
        s_xy = c.odom_sigma_xy_floor + c.odom_sigma_xy_fraction * step
        s_th = c.odom_sigma_theta_floor + c.odom_sigma_theta_fraction * abs(dtheta) + c.odom_sigma_theta_per_m * step
        (p00, p01, p02), (_, p11, p12), (_, _, p22) = self._P
        q00 = p00 + 2.0 * a * p02 + a * a * p22 + s_xy**2  # Q = G diag(s², s²) Gᵀ = s² I for a rotation G
        q01 = p01 + a * p12 + b * p02 + a * b * p22
        q02 = p02 + a * p22
        q11 = p11 + 2.0 * b * p12 + b * b * p22 + s_xy**2
        q12 = p12 + b * p22
        q22 = p22 + s_th**2
        self._P = [[q00, q01, q02], [q01, q11, q12], [q02, q12, q22]]

    def update(self, pose: Pose2D) -> bool:
        """Correct with a localization measurement; returns False when it was gated out."""
        z = (pose.x, pose.y, pose.theta)
        if not all(math.isfinite(v) for v in z):
            raise ValueError(f"localization pose must be finite, got {pose}")
        if self._x is None:
            self.reset(pose)
            return True
        x0, x1, x2 = self._x
        inn = (z[0] - x0, z[1] - x1, wrap_angle(z[2] - x2))
        P = self._P
        (p00, p01, p02), (p10, p11, p12), (p20, p21, p22) = P
        r0, r1, r2 = self._R
        # S = P + R, R diagonal (the off-diagonal "+ 0.0" kept: -0.0 + 0.0 is 0.0, as in a matrix sum)
        Si = _inv3([[p00 + r0, p01 + 0.0, p02 + 0.0], [p10 + 0.0, p11 + r1, p12 + 0.0], [p20 + 0.0, p21 + 0.0, p22 + r2]])
        d2 = 0.0  # innᵀ S⁻¹ inn, summed term by term in row order
        for a, row in zip(inn, Si):
            for s_ab, b in zip(row, inn):
                d2 += a * s_ab * b
        if d2 > self.cfg.gate_chi2:
            self.outliers += 1
            if self.outliers >= self.cfg.relocalize_after:
                self.reset(pose)
                self.relocalizations += 1
                return True
            return False
        self.outliers = 0
        K = _mm(P, Si)
        i0, i1, i2 = inn
        x = [xi + (0.0 + k0 * i0 + k1 * i1 + k2 * i2) for xi, (k0, k1, k2) in zip(self._x, K)]
        x[2] = wrap_angle(x[2])
        self._x = x
        (k00, k01, k02), (k10, k11, k12), (k20, k21, k22) = K
        IK = [[1.0 - k00, 0.0 - k01, 0.0 - k02], [0.0 - k10, 1.0 - k11, 0.0 - k12], [0.0 - k20, 0.0 - k21, 1.0 - k22]]
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = _mm(IK, P)
        self._P = [  # (P + Pᵀ) / 2
            [(a00 + a00) / 2.0, (a01 + a10) / 2.0, (a02 + a20) / 2.0],
            [(a10 + a01) / 2.0, (a11 + a11) / 2.0, (a12 + a21) / 2.0],
            [(a20 + a02) / 2.0, (a21 + a12) / 2.0, (a22 + a22) / 2.0],
        ]
        return True

    def pose(self) -> Pose2D:
        if self._x is None:
            raise RuntimeError("pose filter has no estimate yet: call update() with a localization pose first")
        return Pose2D(float(self._x[0]), float(self._x[1]), float(self._x[2]))


# --------------------------------------------------------------------------- robots


@dataclass
class _Track:
    team: str
    x: float
    y: float
    seen: float  # sim time of the last confirmation, s
    own_seen: float  # sim time of the last own-camera confirmation (-inf: never)
    reporter: int  # mate number that last reported it (0: only ourselves)
    misses: int = 0


@dataclass
class _Mate:
    msg: TeamWorld
    received: float  # our sim time at receipt, s


def _clamp(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)


class World:
    """One agent's world model (see the module docstring).

    ``team``/``number`` name the agent; ``robot`` its robot model's
    :class:`~team_runtime.specs.RobotSpec`; ``rival_team`` the other
    team's name (default from ``world.toml``: blue plays red).
    """

    REQUIRES: tuple[str, ...] = ("Perception", "TrackedBall")  #: and, as messages, the mates' TeamWorld (receive)
    PROVIDES: tuple[str, ...] = ("WorldState",)

    def __init__(
        self,
        team: str,
        number: int,
        robot: RobotSpec,
        cfg: WorldConfig | None = None,
        vision_cfg: VisionConfig | None = None,
        rival_team: str | None = None,
    ):
        self.team, self.number = team, int(number)
        self.robot = require_spec(robot, RobotSpec, "robot")
        self.cfg = cfg or load_world_config()
        self.vision_cfg = vision_cfg or load_vision_config()
        if rival_team is None:
            if team not in self.cfg.rivals:
                raise ValueError(f"no rival team known for team {team!r}: pass rival_team= or list it in [team].rivals of {self.cfg.source}")
            rival_team = self.cfg.rivals[team]
        if rival_team == team:
            raise ValueError(f"rival team must differ from own team {team!r}")
        self.rival_team = rival_team
        self.pose_filter = PoseFilter(self.cfg)
        self._fwd = self.vision_cfg.camera_forward_for(self.robot)
        self.now = 0.0  #: sim time of the latest perception, s
        self.tick = 0
        self._tracks: list[_Track] = []
        self._mates: dict[int, _Mate] = {}
        self._own_ball: FieldBall | None = None
        self._state: WorldState | None = None
        self.rejected = 0  #: TeamWorld messages refused (wrong team, own echo, out of order)

    # -------------------------------------------------------------- inputs

    def reset(self) -> None:
        """Forget everything (a new episode)."""
        self.pose_filter.reset()
        self._tracks.clear()
        self._mates.clear()
        self._own_ball = None
        self._state = None

    def step(self, perception: Perception, ball: Any | None = None, robots: Sequence[tuple[Any, tuple[float, float] | None]] | None = None) -> WorldState:
        """Fold in one perception and the tracker's robot-frame ball (or None); returns the snapshot.

        ``robots``: the frame's seen robots already fitted, ``(camera object, robot-frame (x, y) or
        None)`` for each mate and rival blob in the perception's order (the brain fits them once
        for its occlusion test and for this, with this model's vision config); fitted here when None.
        """
        if perception.team != self.team or perception.number != self.number:
            raise ValueError(
                f"perception of {perception.team}/{perception.number} given to the world model of {self.team}/{self.number}"
            )
        if perception.sim_time < self.now and self._state is not None:
            raise ValueError(f"perception sim_time {perception.sim_time} s is older than the previous {self.now} s")
        self.now, self.tick = perception.sim_time, perception.tick
        pf = self.pose_filter
        pf.predict(perception.odom_dx, perception.odom_dy, perception.odom_dtheta)
        pf.update(perception.pose)
        pose = pf.pose()
        self._own_ball = None
        if ball is not None:
            rb = RobotBall.from_any(ball)
            if not rb.lost:
                self._own_ball = self._ball_to_field(rb, pose)
        self._see_robots(perception, pose, robots)
        self._expire()
        self._state = self._snapshot(pose)
        return self._state

    def receive(self, msg: TeamWorld) -> bool:
        """Take a mate's TeamWorld message; False (and counted) when it is refused."""
        if not isinstance(msg, TeamWorld):
            raise TypeError(f"World.receive expects a TeamWorld, got {type(msg).__name__}")
        if msg.team != self.team or msg.number == self.number:
            self.rejected += 1
            return False
        old = self._mates.get(msg.number)
        if old is not None and msg.tick < old.msg.tick:
            self.rejected += 1
            return False
        self._mates[msg.number] = _Mate(msg, self.now)
        for r in msg.robots:
            self._sighting(r.team, r.x, r.y, own=False, reporter=msg.number)
        return True

    # -------------------------------------------------------------- outputs

    @property
    def state(self) -> WorldState | None:
        """The latest snapshot (None before the first perception)."""
        return self._state

    def to_team_world(self, tick: int, behaviour: str = "") -> TeamWorld:
        """Our TeamWorld message: fused pose, own ball (if not lost), robots our camera sees."""
        if self._state is None:
            raise RuntimeError("no world state yet: call step() with a perception first")
        lim = MAX_FIELD_COORD_M
        p = self._state.pose
        pose = Pose2D(_clamp(p.x, -lim, lim), _clamp(p.y, -lim, lim), wrap_angle(p.theta))
        ball = None
        b = self._own_ball
        if b is not None:
            ball = BallEstimate(
                _clamp(b.x, -lim, lim),
                _clamp(b.y, -lim, lim),
                _clamp(b.vx, -MAX_SPEED_M_S, MAX_SPEED_M_S),
                _clamp(b.vy, -MAX_SPEED_M_S, MAX_SPEED_M_S),
                _clamp(b.cov_xx, 0.0, _COV_MAX),
                _clamp(b.cov_xy, -_COV_MAX, _COV_MAX),
                _clamp(b.cov_yy, 0.0, _COV_MAX),
                _clamp(b.age, 0.0, _AGE_MAX),
            )
        seen = [t for t in self._tracks if self.now - t.own_seen <= self.cfg.share_max_age]
        seen.sort(key=lambda t: (t.x - p.x) ** 2 + (t.y - p.y) ** 2)
        robots = tuple(SeenRobot(t.team, _clamp(t.x, -lim, lim), _clamp(t.y, -lim, lim)) for t in seen[:MAX_ROBOTS])
        return TeamWorld(int(tick), self.team, self.number, pose, ball, robots, behaviour)

    # -------------------------------------------------------------- internals

    def _ball_to_field(self, b: RobotBall, pose: Pose2D) -> FieldBall:
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        bx, by = pose.x + c * b.x - s * b.y, pose.y + s * b.x + c * b.y
        vx, vy = c * b.vx - s * b.vy, s * b.vx + c * b.vy
        jx, jy = -s * b.x - c * b.y, c * b.x - s * b.y  # d(R b)/d theta
        (a, bxy), (_, d) = b.cov
        # R C Rᵀ for the symmetric C = [[a, bxy], [bxy, d]]
        cxx = c * c * a - 2 * c * s * bxy + s * s * d
        cxy = c * s * (a - d) + (c * c - s * s) * bxy
        cyy = s * s * a + 2 * c * s * bxy + c * c * d
        P = self.pose_filter._P
        return FieldBall(
            bx, by, vx, vy,
            cxx + P[0][0] + jx * jx * P[2][2],
            cxy + P[0][1] + jx * jy * P[2][2],
            cyy + P[1][1] + jy * jy * P[2][2],
            b.age, "own",
        )

    def _near_known_robot(self, x: float, y: float) -> bool:
        """True when (x, y) is where we are or a mate says it is."""
        lim = self.cfg.same_robot
        if self.pose_filter.initialized:
            p = self.pose_filter.pose()
            if math.hypot(x - p.x, y - p.y) < lim:
                return True
        return any(math.hypot(x - m.msg.pose.x, y - m.msg.pose.y) < lim for m in self._mates.values())

    def _sighting(self, team: str, x: float, y: float, own: bool, reporter: int) -> _Track | None:
        if team == self.team and self._near_known_robot(x, y):
            return None
        best, best_d = None, self.cfg.associate
        for t in self._tracks:
            if t.team != team:
                continue
            d = math.hypot(t.x - x, t.y - y)
            if d < best_d:
                best, best_d = t, d
        a = self.cfg.smoothing
        if best is None:
            best = _Track(team, x, y, self.now, self.now if own else -math.inf, 0 if own else reporter)
            self._tracks.append(best)
        else:
            best.x += a * (x - best.x)
            best.y += a * (y - best.y)
            best.seen = self.now
            if own:
                best.own_seen, best.misses, best.reporter = self.now, 0, 0
            elif self.now - best.own_seen > self.cfg.share_max_age:
                best.reporter = reporter
        return best

    def _see_robots(self, perception: Perception, pose: Pose2D, robots=None) -> None:
        confirmed: set[int] = set()
        if robots is None:
            robots = [
                (o, robot_from_image(o, perception.head_pan, perception.head_nod, self.robot, self.vision_cfg))
                for o in perception.objects if o.kind is ObjectKind.MATE or o.kind is ObjectKind.RIVAL
            ]
        for obj, rel in robots:
            team = self.team if obj.kind is ObjectKind.MATE else self.rival_team
            if rel is None:
                continue
            fx, fy = to_field(pose, *rel)
            t = self._sighting(team, fx, fy, own=True, reporter=0)
            if t is not None:
                confirmed.add(id(t))
        # negative information: tracks that should be in view but are not seen
        cam = self.robot.camera
        zc = self.vision_cfg.robot_centroid_height_fraction * self.robot.body.height
        m = self.cfg.visible_margin
        for t in self._tracks:
            if id(t) in confirmed:
                continue
            rx, ry = to_robot(pose, t.x, t.y)
            if math.hypot(rx, ry) > self.cfg.max_visible:
                continue
            uv = point_to_image(rx, ry, zc, perception.head_pan, perception.head_nod, cam, self._fwd)
            if uv is not None and m <= uv[0] <= 1.0 - m and m <= uv[1] <= 1.0 - m:
                t.misses += 1

    def _expire(self) -> None:
        c = self.cfg
        self._tracks = [t for t in self._tracks if self.now - t.seen <= c.stale_after and t.misses < c.misses_to_drop]
        for n in [n for n, m in self._mates.items() if self.now - m.received > c.mate_stale_after]:
            del self._mates[n]

    def _mate_ball(self) -> FieldBall | None:
        best = None
        for n, m in sorted(self._mates.items()):
            b = m.msg.ball
            if b is None:
                continue
            age = b.age + (self.now - m.received)
            if age > self.cfg.mate_ball_max_age:
                continue
            if best is None or age < best.age:
                best = FieldBall(b.x, b.y, b.vx, b.vy, b.cov_xx, b.cov_xy, b.cov_yy, age, f"mate:{n}")
        return best

    def _snapshot(self, pose: Pose2D) -> WorldState:
        mates = [
            RobotEstimate(self.team, m.msg.pose.x, m.msg.pose.y, self.now - m.received, f"mate:{n}", n, m.msg.pose.theta)
            for n, m in sorted(self._mates.items())
        ]
        rivals = []
        for t in self._tracks:
            src = "own" if t.own_seen == t.seen or t.reporter == 0 else f"seen:{t.reporter}"
            est = RobotEstimate(t.team, t.x, t.y, self.now - t.seen, src)
            (mates if t.team == self.team else rivals).append(est)
        own = self._own_ball
        P = self.pose_filter._P
        return WorldState(
            tick=self.tick,
            sim_time=self.now,
            team=self.team,
            number=self.number,
            pose=pose,
            pose_cov=tuple((float(a), float(b), float(c)) for a, b, c in P),
            ball=own if own is not None else self._mate_ball(),
            own_ball=own,
            mates=tuple(mates),
            rivals=tuple(rivals),
        )
