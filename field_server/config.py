"""Field-server configuration: the parameters that only the simulator needs.

The shipped defaults live in ``field_server/field.toml`` (every number with
its unit and source).  :func:`load_config` reads them, deep-merges a user's
file over them (missing keys fall back to the defaults) and then a dict of
``overrides`` (handy in tests and experiments)::

    cfg = load_config(overrides={"camera": {"pixel_noise_px": 0.0}})

Angles are degrees in the file and radians in the dataclasses.  A wrong type,
a non-finite or out-of-range value or an unknown section raises
:class:`ConfigError` naming the file and the dotted key.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping

from team_runtime import config as _config
from team_runtime.config import Angle180, Fraction, NonNegative, Positive, PositiveInt, Schema
from team_runtime.messages import Kick
from team_runtime.specs import SpecError, load_robot, shipped


class ConfigError(_config.ConfigError):
    """A field-server configuration that cannot be used; names the file and key."""


# ---------------------------------------------------------------- file schema
# The shape of field.toml (and of a user's --config file after it is merged
# over the shipped one).  Units are in the key names; angles in degrees.

class PhysicsFile(Schema):
    step_hz: Positive  #: Hz
    substeps: PositiveInt
    iterations: PositiveInt
    ball_deceleration_m_s2: NonNegative
    ball_stop_speed_m_s: NonNegative
    ball_max_speed_m_s: Positive
    ball_friction: NonNegative
    restitution_wall: Fraction
    restitution_robot: Fraction
    restitution_post: Fraction
    restitution_net: Fraction
    robot_friction: NonNegative
    robot_corner_radius_m: NonNegative
    collision_slop_m: NonNegative
    wall_thickness_m: Positive


class ExecutionFile(Schema):
    forward_noise_frac: NonNegative
    strafe_noise_frac: NonNegative
    turn_noise_frac: NonNegative
    linear_noise_floor_m_s: NonNegative
    turn_noise_floor_deg_s: NonNegative
    bias_strafe_frac: float  #: [-1, 1], m/s sideways per m/s forward, checked by _build
    bias_turn_deg_per_m: float  #: [-360, 360] deg/m


class OdometryFile(Schema):
    scale_error_frac: float  #: [-0.5, 0.5]
    trans_noise_frac: NonNegative
    rot_noise_frac: NonNegative
    rot_noise_deg_per_m: NonNegative
    drift_deg_per_m: float  #: [-360, 360] deg/m


class LocalizationFile(Schema):
    sigma_xy_m: NonNegative
    sigma_theta_deg: NonNegative
    correlation_time_s: Positive


class HeadNoiseFile(Schema):
    measure_noise_deg: NonNegative


class CameraFile(Schema):
    pixel_noise_px: NonNegative
    area_noise_frac: NonNegative
    miss_rate: Fraction
    min_area_px: NonNegative
    near_plane_m: Positive
    occluders: list[Literal["ball", "robot", "goal", "beacon"]]


class KickNoiseFile(Schema):
    direction_noise_deg: NonNegative
    speed_noise_frac: NonNegative


class KickPrimitiveFile(Schema):
    speed_m_s: Positive  #: ball speed after the kick, m/s
    angle_deg: Angle180 | None = None  #: default: the robot file's [kick.angles_deg]


class ModelFile(Schema):
    """``[model.<name>]``: kick reach and angles come from ``robots/<name>.toml`` [kick] unless set here."""

    kick_duration_s: NonNegative
    kicks: dict[str, KickPrimitiveFile]
    kick_reach_m: Positive | None = None
    kick_lateral_reach_m: Positive | None = None


class RefereeSplFile(Schema):
    goal_area_length_m: Positive
    goal_area_width_m: Positive
    kick_in_offset_m: NonNegative


class FormationFile(Schema):
    x_frac: list[float]  #: of the half length, own half [-1, 0]
    y_frac: list[float]  #: of the half width, [-1, 1]


class RefereeFile(Schema):
    initial_s: NonNegative
    ready_s: NonNegative
    set_s: NonNegative
    match_duration_s: Positive
    kickoff_team: Literal["blue", "red"]
    kickoff_distance_m: Positive
    leave_field_margin_m: NonNegative
    penalty_s: NonNegative
    penalty_reentry_x_m: NonNegative
    min_placement_distance_m: NonNegative
    placement_attempts: PositiveInt
    spl: RefereeSplFile
    formation: FormationFile


class LockstepFile(Schema):
    deadline_s: Positive


class RealtimeFile(Schema):
    watchdog_s: Positive
    camera_phase_spread_frac: Fraction


class RobotOverrideFile(Schema):
    bias_strafe_frac: float | None = None
    bias_turn_deg_per_m: float | None = None


class FieldFile(Schema):
    """``field_server/field.toml`` (and a user's ``--config`` merged over it)."""

    physics: PhysicsFile
    execution: ExecutionFile
    odometry: OdometryFile
    localization: LocalizationFile
    head: HeadNoiseFile
    camera: CameraFile
    kick: KickNoiseFile
    model: dict[str, ModelFile]
    referee: RefereeFile
    lockstep: LockstepFile
    realtime: RealtimeFile
    robot: dict[str, RobotOverrideFile] = {}


@dataclass(frozen=True)
class PhysicsConfig:
    step_hz: float  #: physics steps per second, Hz
    substeps: int  #: pymunk steps per physics step
    iterations: int  #: pymunk solver iterations
    ball_deceleration: float  #: m/s^2
    ball_stop_speed: float  #: m/s
    ball_max_speed: float  #: m/s
    ball_friction: float
    restitution_wall: float
    restitution_robot: float
    restitution_post: float
    restitution_net: float
    robot_friction: float
    robot_corner_radius: float  #: m
    wall_thickness: float  #: m
    collision_slop: float  #: m


@dataclass(frozen=True)
class ExecutionConfig:
    forward_noise_frac: float
    strafe_noise_frac: float
    turn_noise_frac: float
    linear_noise_floor: float  #: m/s
    turn_noise_floor: float  #: rad/s
    bias_strafe_frac: float  #: (m/s) sideways per (m/s) forward, left positive
    bias_turn_per_m: float  #: rad of heading drift per metre forward


@dataclass(frozen=True)
class OdometryConfig:
    scale_error_frac: float
    trans_noise_frac: float  #: m per m
    rot_noise_frac: float  #: rad per rad
    rot_noise_per_m: float  #: rad per m
    drift_per_m: float  #: rad per m


@dataclass(frozen=True)
class LocalizationConfig:
    sigma_xy: float  #: m
    sigma_theta: float  #: rad
    correlation_time: float  #: s


@dataclass(frozen=True)
class CameraConfig:
    pixel_noise_px: float  #: px
    area_noise_frac: float
    miss_rate: float  #: probability per object and frame
    min_area_px: float  #: px^2
    near_plane: float  #: m
    occluders: frozenset[str]  #: object classes that hide what is behind them


@dataclass(frozen=True)
class KickPrimitive:
    angle: float  #: rad, relative to the robot heading, left positive
    speed: float  #: m/s of the ball after the kick


@dataclass(frozen=True)
class ModelParams:
    """Per robot model (``model.<name>`` in the TOML)."""

    kick_reach: float  #: m
    kick_lateral_reach: float  #: m
    kick_duration: float  #: s
    kicks: Mapping[Kick, KickPrimitive]


@dataclass(frozen=True)
class KickConfig:
    direction_noise: float  #: rad
    speed_noise_frac: float


@dataclass(frozen=True)
class RefereeConfig:
    initial_s: float
    ready_s: float
    set_s: float
    match_duration_s: float
    kickoff_team: str
    kickoff_distance: float  #: m
    leave_field_margin: float  #: m
    penalty_s: float
    penalty_reentry_x: float  #: m
    min_placement_distance: float  #: m
    placement_attempts: int
    goal_area_length: float  #: m
    goal_area_width: float  #: m
    kick_in_offset: float  #: m
    formation_x: tuple[float, ...]
    formation_y: tuple[float, ...]


@dataclass(frozen=True)
class RobotOverride:
    bias_strafe_frac: float | None = None
    bias_turn_per_m: float | None = None


@dataclass(frozen=True)
class FieldConfig:
    physics: PhysicsConfig
    execution: ExecutionConfig
    odometry: OdometryConfig
    localization: LocalizationConfig
    head_noise: float  #: rad
    camera: CameraConfig
    kick: KickConfig
    models: Mapping[str, ModelParams]
    referee: RefereeConfig
    lockstep_deadline_s: float
    watchdog_s: float
    #: realtime: robot slot i's camera fires at ``i / N * camera_phase_spread`` of the frame period
    #: after the tick start (fraction of the period; 0 = all cameras at once)
    camera_phase_spread: float
    robots: Mapping[str, RobotOverride] = field(default_factory=dict)
    source: str = ""

    def model(self, name: str) -> ModelParams:
        """Parameters of robot model ``name`` (``model.default`` if it has none of its own)."""
        return self.models.get(name, self.models["default"])


def _merge(base: dict, over: Mapping, where: str) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v, f"{where}.{k}" if where else k)
        else:
            out[k] = copy.deepcopy(v)
    return out


class _R:
    def __init__(self, data: dict, source: str):
        self.data, self.source = data, source

    def raw(self, dotted: str) -> Any:
        node: Any = self.data
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                raise ConfigError(f"{self.source}: missing key {dotted!r}")
            node = node[part]
        return node

    def num(self, dotted: str, lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False) -> float:
        v = self.raw(dotted)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{self.source}: {dotted!r} must be a number, got {type(v).__name__}")
        v = float(v)
        if not math.isfinite(v):
            raise ConfigError(f"{self.source}: {dotted!r} must be finite, got {v}")
        if v < lo or v > hi or (lo_open and v == lo):
            lo_s = f"({lo}" if lo_open else f"[{lo}"
            raise ConfigError(f"{self.source}: {dotted!r} = {v} is outside {lo_s}, {hi}]")
        return v

    def pos(self, dotted: str) -> float:
        return self.num(dotted, 0.0, lo_open=True)

    def nonneg(self, dotted: str) -> float:
        return self.num(dotted, 0.0)

    def frac(self, dotted: str) -> float:
        return self.num(dotted, 0.0, 1.0)

    def integer(self, dotted: str, lo: int = 1) -> int:
        v = self.raw(dotted)
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ConfigError(f"{self.source}: {dotted!r} must be an integer >= {lo}, got {v!r}")
        return v

    def string(self, dotted: str) -> str:
        v = self.raw(dotted)
        if not isinstance(v, str):
            raise ConfigError(f"{self.source}: {dotted!r} must be a string, got {type(v).__name__}")
        return v

    def numlist(self, dotted: str) -> tuple[float, ...]:
        v = self.raw(dotted)
        if not isinstance(v, list) or not v:
            raise ConfigError(f"{self.source}: {dotted!r} must be a non-empty list of numbers")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise ConfigError(f"{self.source}: {dotted}[{i}] must be a finite number, got {x!r}")
            out.append(float(x))
        return tuple(out)


def _with_robot_kick(node: dict, name: str, source: str) -> dict:
    """``[model.<name>]`` completed with the kick reach and angles of ``robots/<name>.toml``."""
    need = "kick_reach_m" not in node or "kick_lateral_reach_m" not in node or any(
        isinstance(v, dict) and "angle_deg" not in v for v in (node.get("kicks") or {}).values()
    )
    if not need:
        return node
    if name not in shipped("robot"):
        raise ConfigError(f"{source}: [model.{name!r}] must set kick_reach_m, kick_lateral_reach_m and every kick's angle_deg (no shipped robot {name!r})")
    try:
        kick = load_robot(name).kick
    except SpecError as exc:
        raise ConfigError(str(exc)) from None
    if kick is None:
        raise ConfigError(f"{source}: [model.{name!r}] lacks the kick geometry and robots/{name}.toml has no [kick] table")
    out = copy.deepcopy(node)
    out.setdefault("kick_reach_m", kick.reach)
    out.setdefault("kick_lateral_reach_m", kick.lateral_reach)
    angles = dict(kick.angles)
    for k, v in (out.get("kicks") or {}).items():
        if isinstance(v, dict) and "angle_deg" not in v and k in angles:
            v["angle_deg"] = math.degrees(angles[k])
    return out


def _model(r: _R, name: str) -> ModelParams:
    node = _with_robot_kick(r.raw("model")[name], name, r.source)
    sub = _R({"m": node}, f"{r.source} [model.{name!r}]")
    kicks_raw = node.get("kicks")
    if not isinstance(kicks_raw, dict):
        raise ConfigError(f"{r.source}: model {name!r} has no kicks table")
    kicks = {}
    for k in Kick:
        if k.value not in kicks_raw:
            raise ConfigError(f"{r.source}: model {name!r} lacks kick {k.value!r}")
        kicks[k] = KickPrimitive(
            math.radians(sub.num(f"m.kicks.{k.value}.angle_deg", -180.0, 180.0)),
            sub.pos(f"m.kicks.{k.value}.speed_m_s"),
        )
    unknown = set(kicks_raw) - {k.value for k in Kick}
    if unknown:
        raise ConfigError(f"{r.source}: model {name!r} has unknown kicks {sorted(unknown)}")
    return ModelParams(
        kick_reach=sub.pos("m.kick_reach_m"),
        kick_lateral_reach=sub.pos("m.kick_lateral_reach_m"),
        kick_duration=sub.nonneg("m.kick_duration_s"),
        kicks=kicks,
    )


def _build(data: dict, source: str) -> FieldConfig:
    _config.check(data, FieldFile, source, error=ConfigError)
    r = _R(data, source)
    physics = PhysicsConfig(
        step_hz=r.pos("physics.step_hz"),
        substeps=r.integer("physics.substeps"),
        iterations=r.integer("physics.iterations"),
        ball_deceleration=r.nonneg("physics.ball_deceleration_m_s2"),
        ball_stop_speed=r.nonneg("physics.ball_stop_speed_m_s"),
        ball_max_speed=r.pos("physics.ball_max_speed_m_s"),
        ball_friction=r.nonneg("physics.ball_friction"),
        restitution_wall=r.frac("physics.restitution_wall"),
        restitution_robot=r.frac("physics.restitution_robot"),
        restitution_post=r.frac("physics.restitution_post"),
        restitution_net=r.frac("physics.restitution_net"),
        robot_friction=r.nonneg("physics.robot_friction"),
        robot_corner_radius=r.nonneg("physics.robot_corner_radius_m"),
        wall_thickness=r.pos("physics.wall_thickness_m"),
        collision_slop=r.nonneg("physics.collision_slop_m"),
    )
    execution = ExecutionConfig(
        forward_noise_frac=r.nonneg("execution.forward_noise_frac"),
        strafe_noise_frac=r.nonneg("execution.strafe_noise_frac"),
        turn_noise_frac=r.nonneg("execution.turn_noise_frac"),
        linear_noise_floor=r.nonneg("execution.linear_noise_floor_m_s"),
        turn_noise_floor=math.radians(r.nonneg("execution.turn_noise_floor_deg_s")),
        bias_strafe_frac=r.num("execution.bias_strafe_frac", -1.0, 1.0),
        bias_turn_per_m=math.radians(r.num("execution.bias_turn_deg_per_m", -360.0, 360.0)),
    )
    odometry = OdometryConfig(
        scale_error_frac=r.num("odometry.scale_error_frac", -0.5, 0.5),
        trans_noise_frac=r.nonneg("odometry.trans_noise_frac"),
        rot_noise_frac=r.nonneg("odometry.rot_noise_frac"),
        rot_noise_per_m=math.radians(r.nonneg("odometry.rot_noise_deg_per_m")),
        drift_per_m=math.radians(r.num("odometry.drift_deg_per_m", -360.0, 360.0)),
    )
    loc = LocalizationConfig(
        sigma_xy=r.nonneg("localization.sigma_xy_m"),
        sigma_theta=math.radians(r.nonneg("localization.sigma_theta_deg")),
        correlation_time=r.pos("localization.correlation_time_s"),
    )
    occ = r.raw("camera.occluders")
    allowed = {"ball", "robot", "goal", "beacon"}
    if not isinstance(occ, list) or not set(occ) <= allowed:
        raise ConfigError(f"{source}: 'camera.occluders' must be a list drawn from {sorted(allowed)}, got {occ!r}")
    camera = CameraConfig(
        pixel_noise_px=r.nonneg("camera.pixel_noise_px"),
        area_noise_frac=r.nonneg("camera.area_noise_frac"),
        miss_rate=r.frac("camera.miss_rate"),
        min_area_px=r.nonneg("camera.min_area_px"),
        near_plane=r.pos("camera.near_plane_m"),
        occluders=frozenset(occ),
    )
    kick = KickConfig(
        direction_noise=math.radians(r.nonneg("kick.direction_noise_deg")),
        speed_noise_frac=r.nonneg("kick.speed_noise_frac"),
    )
    models_raw = r.raw("model")
    if not isinstance(models_raw, dict) or "default" not in models_raw:
        raise ConfigError(f"{source}: a [model.default] table is required")
    models = {name: _model(r, name) for name in models_raw}
    team = r.string("referee.kickoff_team")
    if team not in ("blue", "red"):
        raise ConfigError(f"{source}: 'referee.kickoff_team' must be blue or red, got {team!r}")
    fx, fy = r.numlist("referee.formation.x_frac"), r.numlist("referee.formation.y_frac")
    if len(fx) != len(fy):
        raise ConfigError(f"{source}: referee.formation x_frac and y_frac differ in length")
    if any(not -1.0 <= x <= 0.0 for x in fx) or any(not -1.0 <= y <= 1.0 for y in fy):
        raise ConfigError(f"{source}: referee.formation fractions must lie in the own half ([-1, 0] x [-1, 1])")
    referee = RefereeConfig(
        initial_s=r.nonneg("referee.initial_s"),
        ready_s=r.nonneg("referee.ready_s"),
        set_s=r.nonneg("referee.set_s"),
        match_duration_s=r.pos("referee.match_duration_s"),
        kickoff_team=team,
        kickoff_distance=r.pos("referee.kickoff_distance_m"),
        leave_field_margin=r.nonneg("referee.leave_field_margin_m"),
        penalty_s=r.nonneg("referee.penalty_s"),
        penalty_reentry_x=r.nonneg("referee.penalty_reentry_x_m"),
        min_placement_distance=r.nonneg("referee.min_placement_distance_m"),
        placement_attempts=r.integer("referee.placement_attempts"),
        goal_area_length=r.pos("referee.spl.goal_area_length_m"),
        goal_area_width=r.pos("referee.spl.goal_area_width_m"),
        kick_in_offset=r.nonneg("referee.spl.kick_in_offset_m"),
        formation_x=fx,
        formation_y=fy,
    )
    robots = {}
    for rid, over in (data.get("robot") or {}).items():
        parse_robot_id(rid, f"{source}: [robot.{rid!r}]")
        if not isinstance(over, dict) or set(over) - {"bias_strafe_frac", "bias_turn_deg_per_m"}:
            raise ConfigError(f"{source}: [robot.{rid!r}] may set only bias_strafe_frac and bias_turn_deg_per_m")
        sub = _R(over, f"{source} [robot.{rid!r}]")
        robots[rid] = RobotOverride(
            sub.num("bias_strafe_frac", -1.0, 1.0) if "bias_strafe_frac" in over else None,
            math.radians(sub.num("bias_turn_deg_per_m", -360.0, 360.0)) if "bias_turn_deg_per_m" in over else None,
        )
    return FieldConfig(
        physics=physics,
        execution=execution,
        odometry=odometry,
        localization=loc,
        head_noise=math.radians(r.nonneg("head.measure_noise_deg")),
        camera=camera,
        kick=kick,
        models=models,
        referee=referee,
        lockstep_deadline_s=r.pos("lockstep.deadline_s"),
        watchdog_s=r.pos("realtime.watchdog_s"),
        camera_phase_spread=r.frac("realtime.camera_phase_spread_frac"),
        robots=robots,
        source=source,
    )


def parse_robot_id(text: str, where: str = "robot id") -> tuple[str, int]:
    """``"blue/1"`` -> ``("blue", 1)``; raise :class:`ConfigError` otherwise."""
    team, sep, num = str(text).partition("/")
    if not sep or team not in ("blue", "red") or not num.isdigit() or not 1 <= int(num) <= 11:
        raise ConfigError(f"{where}: {text!r} is not a robot id of the form blue/1 .. red/11")
    return team, int(num)


def default_config_text() -> str:
    from importlib import resources

    return (resources.files("field_server") / "field.toml").read_text(encoding="utf-8")


#: Overrides that switch off every random perturbation (walk noise, odometry
#: noise and drift, localization error, head encoder noise, camera noise and
#: misses, kick noise).  Systematic biases stay as configured.
NOISE_FREE: dict[str, dict[str, float]] = {
    "execution": {
        "forward_noise_frac": 0.0, "strafe_noise_frac": 0.0, "turn_noise_frac": 0.0,
        "linear_noise_floor_m_s": 0.0, "turn_noise_floor_deg_s": 0.0,
    },
    "odometry": {"trans_noise_frac": 0.0, "rot_noise_frac": 0.0, "rot_noise_deg_per_m": 0.0, "drift_deg_per_m": 0.0},
    "localization": {"sigma_xy_m": 0.0, "sigma_theta_deg": 0.0},
    "head": {"measure_noise_deg": 0.0},
    "camera": {"pixel_noise_px": 0.0, "area_noise_frac": 0.0, "miss_rate": 0.0},
    "kick": {"direction_noise_deg": 0.0, "speed_noise_frac": 0.0},
}


def load_config(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None, *, noise: bool = True) -> FieldConfig:
    """Shipped defaults, merged with the TOML file at ``path``, then :data:`NOISE_FREE` if
    ``noise`` is False, then ``overrides``."""
    data, source = _config.read_resource("field_server", "field.toml", error=ConfigError)
    if path is not None:
        user, source = _config.read(Path(path), error=ConfigError)
        data = _merge(data, user, "")
    if not noise:
        data = _merge(data, NOISE_FREE, "")
        source += " (noise-free)"
    if overrides:
        data = _merge(data, overrides, "")
        source += " (+overrides)"
    return _build(data, source)
