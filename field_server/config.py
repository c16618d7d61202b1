"""Field-server configuration: the parameters that only the simulator needs.

The shipped defaults live in ``field_server/field.toml`` (every number with
its unit and source).  :func:`load_config` reads them, deep-merges a user's
file over them (missing keys fall back to the defaults) and then a dict of
``overrides`` (handy in tests and experiments)::

    cfg = load_config(overrides={"camera": {"pixel_noise_px": 0.0}})

Angles are degrees in the file and radians in the dataclasses.  A wrong type,
a non-finite or out-of-range value or an unknown section raises
:class:`ConfigError` naming the file and the key path (the checks are
:class:`FieldFile`'s).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Mapping

from msgspec import Meta

from team_runtime import config as _config
from team_runtime.config import Angle180, Fraction, NonNegative, Positive, PositiveInt, Range, Schema
from team_runtime.messages import Kick
from team_runtime.specs import SpecError, load_robot, shipped


class ConfigError(_config.ConfigError):
    """A field-server configuration that cannot be used; names the file and key."""


# ---------------------------------------------------------------- file schema
# The shape of field.toml (and of a user's --config file after it is merged
# over the shipped one) with its ranges.  Units are in the key names; angles
# in degrees.


def _robot_id(text: str) -> tuple[str, int] | None:
    team, sep, num = str(text).partition("/")
    if not sep or team not in ("blue", "red") or not num.isdigit() or not 1 <= int(num) <= 11:
        return None
    return team, int(num)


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
    bias_strafe_frac: Range(-1.0, 1.0)  #: m/s sideways per m/s forward
    bias_turn_deg_per_m: Range(-360.0, 360.0)  #: deg/m


class OdometryFile(Schema):
    scale_error_frac: Range(-0.5, 0.5)
    trans_noise_frac: NonNegative
    rot_noise_frac: NonNegative
    rot_noise_deg_per_m: NonNegative
    drift_deg_per_m: Range(-360.0, 360.0)  #: deg/m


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

    def __post_init__(self) -> None:
        for k in Kick:
            if k.value not in self.kicks:
                raise ValueError(f"lacks kick {k.value!r}")
        unknown = set(self.kicks) - {k.value for k in Kick}
        if unknown:
            raise ValueError(f"unknown kicks {sorted(unknown)}")


class RefereeSplFile(Schema):
    goal_area_length_m: Positive
    goal_area_width_m: Positive
    kick_in_offset_m: NonNegative


class FormationFile(Schema):
    x_frac: Annotated[list[Range(-1.0, 0.0)], Meta(min_length=1)]  #: of the half length, own half
    y_frac: Annotated[list[Range(-1.0, 1.0)], Meta(min_length=1)]  #: of the half width

    def __post_init__(self) -> None:
        if len(self.x_frac) != len(self.y_frac):
            raise ValueError("x_frac and y_frac differ in length")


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
    bias_strafe_frac: Range(-1.0, 1.0) | None = None
    bias_turn_deg_per_m: Range(-360.0, 360.0) | None = None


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
    robot: dict[str, RobotOverrideFile] = {}  #: robot id (blue/1 .. red/11) -> its biases

    def __post_init__(self) -> None:
        if "default" not in self.model:
            raise ValueError("a [model.default] table is required")
        for rid in self.robot:
            if _robot_id(rid) is None:
                raise ValueError(f"{_config.key_path(('robot', rid), table_=True)}: {rid!r} is not a robot id of the form blue/1 .. red/11")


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


def _model(m: ModelFile, name: str, source: str) -> ModelParams:
    """``[model.<name>]``, its kick reach and angles completed from ``robots/<name>.toml`` [kick] where unset."""
    reach, lateral = m.kick_reach_m, m.kick_lateral_reach_m
    angles_deg = {k: v.angle_deg for k, v in m.kicks.items()}
    if reach is None or lateral is None or None in angles_deg.values():
        if name not in shipped("robot"):
            raise ConfigError(f"{source}: [model.{name!r}] must set kick_reach_m, kick_lateral_reach_m and every kick's angle_deg (no shipped robot {name!r})")
        try:
            kick = load_robot(name).kick
        except SpecError as exc:
            raise ConfigError(str(exc)) from None
        if kick is None:
            raise ConfigError(f"{source}: [model.{name!r}] lacks the kick geometry and robots/{name}.toml has no [kick] table")
        reach = kick.reach if reach is None else reach
        lateral = kick.lateral_reach if lateral is None else lateral
        angles = dict(kick.angles)
        for k, v in angles_deg.items():
            if v is None:
                if k not in angles:
                    raise ConfigError(f"{source}: missing key {_config.key_path(('model', name, 'kicks', k, 'angle_deg'))}")
                angles_deg[k] = math.degrees(angles[k])
    kicks = {k: KickPrimitive(math.radians(angles_deg[k.value]), m.kicks[k.value].speed_m_s) for k in Kick}
    return ModelParams(kick_reach=reach, kick_lateral_reach=lateral, kick_duration=m.kick_duration_s, kicks=kicks)


def _build(data: dict, source: str) -> FieldConfig:
    f = _config.check(data, FieldFile, source, error=ConfigError)
    rf = f.referee
    return FieldConfig(
        physics=_config.build(PhysicsConfig, f.physics),
        execution=_config.build(ExecutionConfig, f.execution),
        odometry=_config.build(OdometryConfig, f.odometry),
        localization=_config.build(LocalizationConfig, f.localization),
        head_noise=math.radians(f.head.measure_noise_deg),
        camera=_config.build(CameraConfig, f.camera, occluders=frozenset(f.camera.occluders)),
        kick=_config.build(KickConfig, f.kick),
        models={name: _model(m, name, source) for name, m in f.model.items()},
        referee=_config.build(
            RefereeConfig, rf, rf.spl, formation_x=tuple(rf.formation.x_frac), formation_y=tuple(rf.formation.y_frac)
        ),
        lockstep_deadline_s=f.lockstep.deadline_s,
        watchdog_s=f.realtime.watchdog_s,
        camera_phase_spread=f.realtime.camera_phase_spread_frac,
        robots={rid: _config.build(RobotOverride, o) for rid, o in f.robot.items()},
        source=source,
    )


def parse_robot_id(text: str, where: str = "robot id") -> tuple[str, int]:
    """``"blue/1"`` -> ``("blue", 1)``; raise :class:`ConfigError` otherwise."""
    rid = _robot_id(text)
    if rid is None:
        raise ConfigError(f"{where}: {text!r} is not a robot id of the form blue/1 .. red/11")
    return rid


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
