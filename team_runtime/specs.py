"""Robot and pitch descriptions shared by the field server and the agents.

These are plain data, not simulation: the field server builds its physics and
cameras from them, and an agent needs the same numbers (its camera's field of
view and height for inverse projection, its walk limits, the pitch size) the
way a real robot's software knows its own body.  They live in
``team_runtime/config/{robots,pitches}/*.toml``; every number there names its
source.  Angles are degrees in the files and radians here.

A user passes a shipped name (``aibo-ers7``, ``nao``; ``four-legged``, ``spl``)
or a path to their own TOML file.  The files are read by
:mod:`team_runtime.config` against the schemas below: a missing or unknown
key, a wrong type or a non-positive size raises :class:`SpecError` (a
:class:`~team_runtime.config.ConfigError`) naming the file and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

import msgspec

from team_runtime.config import Angle180, ConfigError, NonNegative, Positive, PositiveInt, Schema, load


class SpecError(ConfigError):
    """A robot or pitch description that cannot be used; names the file and key."""


@dataclass(frozen=True)
class CameraSpec:
    hfov: float  #: horizontal field of view, rad
    vfov: float  #: vertical field of view, rad
    width_px: int  #: image width, px
    height_px: int  #: image height, px
    frame_rate_hz: float  #: camera frames per second, Hz
    height: float  #: camera height above the ground, head level, m
    forward: float = 0.0  #: lens ahead of the body centre along the robot's x axis, m


@dataclass(frozen=True)
class HeadSpec:
    pan_min: float  #: rad, left positive
    pan_max: float  #: rad
    nod_min: float  #: rad, camera pitch, down positive
    nod_max: float  #: rad
    max_speed: float  #: rad/s per joint


@dataclass(frozen=True)
class WalkSpec:
    forward_max: float  #: m/s
    backward_max: float  #: m/s (a positive magnitude)
    strafe_max: float  #: m/s
    turn_max: float  #: rad/s
    linear_accel: float  #: m/s^2
    turn_accel: float  #: rad/s^2


@dataclass(frozen=True)
class BodySpec:
    length: float  #: m, along the robot's x axis
    width: float  #: m
    height: float  #: m
    mass: float  #: kg


@dataclass(frozen=True)
class KickGeometry:
    """Where a robot's kick reaches and where each kick primitive sends the ball (``[kick]``)."""

    reach: float  #: m, ball centre up to this far beyond the body's front edge (+ ball radius)
    lateral_reach: float  #: m, and within this of the robot's x axis
    angles: tuple[tuple[str, float], ...]  #: primitive -> rad, relative to the heading, left positive

    def angle(self, primitive: str) -> float:
        return dict(self.angles)[primitive]


@dataclass(frozen=True)
class RobotSpec:
    name: str
    camera: CameraSpec
    head: HeadSpec
    walk: WalkSpec
    body: BodySpec
    source: str  #: the file it was loaded from
    kick: KickGeometry | None = None  #: None: the robot file has no [kick] table


@dataclass(frozen=True)
class GoalSpec:
    width: float  #: m, between the inner sides of the posts
    depth: float  #: m
    height: float  #: m
    post_radius: float  #: m
    plus_x_color: str  #: colour of the goal at +x (attacked by the blue team)
    minus_x_color: str


@dataclass(frozen=True)
class BeaconSpec:
    tag: str
    x: float  #: m, field frame
    y: float  #: m
    radius: float  #: m
    height: float  #: m


@dataclass(frozen=True)
class PitchSpec:
    name: str
    length: float  #: m, field of play along x
    width: float  #: m, along y
    walls: bool  #: True: the ball and robots bounce off walls on the boundary
    carpet_length: float  #: m; equals ``length`` when there is no margin
    carpet_width: float  #: m
    ball_radius: float  #: m
    ball_mass: float  #: kg
    goals: GoalSpec
    beacons: tuple[BeaconSpec, ...]
    source: str

    @property
    def half_length(self) -> float:
        return self.length / 2.0

    @property
    def half_width(self) -> float:
        return self.width / 2.0

    def opponent_goal_x(self, team: str) -> float:
        """x of the goal line that ``team`` attacks (blue attacks +x), m."""
        return self.half_length if team == "blue" else -self.half_length

    def barriers(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """Field-frame segments ((x0, y0), (x1, y1)) that a robot cannot cross, m: the goal boxes and,
        if the pitch has them, the walls on the field boundary beside the goals and along the sides."""
        L, W = self.half_length, self.half_width
        g, dpt = self.goals.width / 2.0, self.goals.depth
        segs = []
        for sx in (1.0, -1.0):
            back = sx * (L + dpt)
            segs += [((back, -g), (back, g)), ((sx * L, g), (back, g)), ((sx * L, -g), (back, -g))]
            if self.walls:
                segs += [((sx * L, g), (sx * L, W)), ((sx * L, -g), (sx * L, -W))]
        if self.walls:
            segs += [((-L, W), (L, W)), ((-L, -W), (L, -W))]
        return segs


_CONFIG = resources.files("team_runtime") / "config"


_DIRS = {"robot": "robots", "pitch": "pitches"}


# ---------------------------------------------------------------- file schemas
# The shape of robots/*.toml and pitches/*.toml; units in the key names,
# angles in degrees (converted to radians by load_robot / load_pitch).


class RobotCameraFile(Schema):
    hfov_deg: Annotated[float, msgspec.Meta(gt=0.0, lt=180.0)]  #: horizontal field of view, deg
    vfov_deg: Annotated[float, msgspec.Meta(gt=0.0, lt=180.0)]  #: vertical field of view, deg
    width_px: PositiveInt  #: image width, px
    height_px: PositiveInt  #: image height, px
    frame_rate_hz: Positive  #: Hz
    height_m: Positive  #: lens above the ground, head level, m
    forward_m: float = 0.0  #: lens ahead of the body centre, m


class RobotHeadFile(Schema):
    pan_min_deg: float  #: deg, left positive
    pan_max_deg: float
    nod_min_deg: float  #: deg, camera pitch, down positive
    nod_max_deg: float
    max_speed_deg_s: Positive  #: deg/s per joint

    def __post_init__(self) -> None:
        if self.pan_min_deg >= self.pan_max_deg or self.nod_min_deg >= self.nod_max_deg:
            raise ValueError("head ranges must have min < max")


class RobotWalkFile(Schema):
    forward_max_m_s: Positive
    backward_max_m_s: Positive  #: a positive magnitude
    strafe_max_m_s: Positive
    turn_max_rad_s: Positive
    linear_accel_m_s2: Positive
    turn_accel_rad_s2: Positive


class RobotBodyFile(Schema):
    length_m: Positive  #: along the robot's x axis
    width_m: Positive
    height_m: Positive
    mass_kg: Positive


class RobotKickFile(Schema):
    reach_m: Positive  #: ball centre up to this far beyond the body's front edge (+ ball radius), m
    lateral_reach_m: Positive  #: and within this of the robot's x axis, m
    angles_deg: dict[str, Angle180]  #: kick primitive -> direction relative to the heading, deg, left positive


class RobotFile(Schema):
    """``team_runtime/config/robots/<name>.toml``."""

    name: str
    camera: RobotCameraFile
    head: RobotHeadFile
    walk: RobotWalkFile
    body: RobotBodyFile
    kick: RobotKickFile | None = None  #: absent: the field server's ``[model.default]`` kick applies


class PitchGoalsFile(Schema):
    width_m: Positive  #: between the inner sides of the posts
    depth_m: Positive
    height_m: Positive
    post_radius_m: Positive
    plus_x: str  #: colour of the goal at +x (attacked by blue)
    minus_x: str


class PitchBeaconFile(Schema):
    tag: str
    x: float  #: m, field frame
    y: float  #: m


class PitchBeaconSizeFile(Schema):
    radius_m: NonNegative = 0.0
    height_m: NonNegative = 0.0


class PitchFile(Schema):
    """``team_runtime/config/pitches/<name>.toml``."""

    name: str
    length_m: Positive  #: field of play along x
    width_m: Positive  #: along y
    walls: bool  #: ball and robots bounce off walls on the boundary
    ball_radius_m: Positive
    ball_mass_kg: Positive
    goals: PitchGoalsFile
    ball_color: str = ""  #: documentation only
    wall_margin_m: NonNegative = 0.0  #: documentation only: the walls stand on the boundary
    carpet_length_m: Positive | None = None  #: m; default: length_m
    carpet_width_m: Positive | None = None
    beacons: list[PitchBeaconFile] = []
    beacon: PitchBeaconSizeFile = PitchBeaconSizeFile()


def _load(kind: str, name_or_path: str | Path, schema: type[Any]) -> tuple[Any, str]:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise SpecError(f"{kind} file {p} does not exist")
        return load(p, schema, error=SpecError), str(p)
    res = _CONFIG / _DIRS[kind] / f"{name_or_path}.toml"
    if not res.is_file():
        raise SpecError(f"unknown {kind} {str(name_or_path)!r}; shipped: {', '.join(shipped(kind))}")
    return load(res, schema, name=str(res), error=SpecError), str(res)


def load_robot(name_or_path: str | Path) -> RobotSpec:
    """Load a robot description by shipped name or TOML path."""
    f, source = _load("robot", name_or_path, RobotFile)
    rad = math.radians
    h, c, w, b = f.head, f.camera, f.walk, f.body
    kick = None
    if f.kick is not None:
        kick = KickGeometry(f.kick.reach_m, f.kick.lateral_reach_m, tuple((k, rad(a)) for k, a in f.kick.angles_deg.items()))
    return RobotSpec(
        name=f.name,
        camera=CameraSpec(rad(c.hfov_deg), rad(c.vfov_deg), c.width_px, c.height_px, c.frame_rate_hz, c.height_m, c.forward_m),
        head=HeadSpec(rad(h.pan_min_deg), rad(h.pan_max_deg), rad(h.nod_min_deg), rad(h.nod_max_deg), rad(h.max_speed_deg_s)),
        walk=WalkSpec(
            w.forward_max_m_s, w.backward_max_m_s, w.strafe_max_m_s, w.turn_max_rad_s, w.linear_accel_m_s2, w.turn_accel_rad_s2
        ),
        body=BodySpec(b.length_m, b.width_m, b.height_m, b.mass_kg),
        source=source,
        kick=kick,
    )


def load_pitch(name_or_path: str | Path) -> PitchSpec:
    """Load a pitch description by shipped name or TOML path."""
    f, source = _load("pitch", name_or_path, PitchFile)
    g = f.goals
    return PitchSpec(
        name=f.name,
        length=f.length_m,
        width=f.width_m,
        walls=f.walls,
        carpet_length=f.carpet_length_m if f.carpet_length_m is not None else f.length_m,
        carpet_width=f.carpet_width_m if f.carpet_width_m is not None else f.width_m,
        ball_radius=f.ball_radius_m,
        ball_mass=f.ball_mass_kg,
        goals=GoalSpec(g.width_m, g.depth_m, g.height_m, g.post_radius_m, g.plus_x, g.minus_x),
        beacons=tuple(BeaconSpec(bc.tag, bc.x, bc.y, f.beacon.radius_m, f.beacon.height_m) for bc in f.beacons),
        source=source,
    )


def shipped(kind: str) -> list[str]:
    """Names of the shipped robots (``kind="robot"``) or pitches (``"pitch"``)."""
    return sorted(r.name.removesuffix(".toml") for r in (_CONFIG / _DIRS[kind]).iterdir() if r.name.endswith(".toml"))
