"""Robot and pitch descriptions shared by the field server and the agents.

These are plain data, not simulation: the field server builds its physics and
cameras from them, and an agent needs the same numbers (its camera's field of
view and height for inverse projection, its walk limits, the pitch size) the
way a real robot's software knows its own body.  They live in
``team_runtime/config/{robots,pitches}/*.toml``; every number there names its
source.  Angles are degrees in the files and radians here.

A user passes a shipped name (``aibo-ers7``, ``nao``; ``four-legged``, ``spl``)
or a path to their own TOML file.  A missing key, a wrong type or a
non-positive size raises :class:`SpecError` naming the file and the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any


class SpecError(ValueError):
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
class RobotSpec:
    name: str
    camera: CameraSpec
    head: HeadSpec
    walk: WalkSpec
    body: BodySpec
    source: str  #: the file it was loaded from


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


_CONFIG = resources.files("team_runtime") / "config"


_DIRS = {"robot": "robots", "pitch": "pitches"}


def _load(kind: str, name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        path = p
        if not path.is_file():
            raise SpecError(f"{kind} file {path} does not exist")
        text = path.read_text(encoding="utf-8")
    else:
        res = _CONFIG / _DIRS[kind] / f"{name_or_path}.toml"
        if not res.is_file():
            shipped = sorted(r.name.removesuffix(".toml") for r in (_CONFIG / _DIRS[kind]).iterdir())
            raise SpecError(f"unknown {kind} {str(name_or_path)!r}; shipped: {', '.join(shipped)}")
        path = Path(str(res))
        text = res.read_text(encoding="utf-8")
    try:
        return tomllib.loads(text), str(path)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not valid TOML: {exc}") from None


class _Reader:
    def __init__(self, data: dict[str, Any], source: str):
        self.data, self.source = data, source

    def get(self, dotted: str, kind: type = float, default: Any = ...) -> Any:
        node: Any = self.data
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                if default is not ...:
                    return default
                raise SpecError(f"{self.source}: missing key {dotted!r}")
            node = node[part]
        if kind is float and isinstance(node, int) and not isinstance(node, bool):
            node = float(node)
        if not isinstance(node, kind) or (kind is int and isinstance(node, bool)):
            raise SpecError(f"{self.source}: {dotted!r} must be {kind.__name__}, got {type(node).__name__}")
        if kind is float and not math.isfinite(node):
            raise SpecError(f"{self.source}: {dotted!r} must be finite")
        return node

    def positive(self, dotted: str) -> float:
        v = self.get(dotted)
        if v <= 0:
            raise SpecError(f"{self.source}: {dotted!r} must be > 0, got {v}")
        return v

    def angle(self, dotted: str) -> float:
        return math.radians(self.get(dotted))


def load_robot(name_or_path: str | Path) -> RobotSpec:
    """Load a robot description by shipped name or TOML path."""
    data, source = _load("robot", name_or_path)
    r = _Reader(data, source)
    head = HeadSpec(
        r.angle("head.pan_min_deg"),
        r.angle("head.pan_max_deg"),
        r.angle("head.nod_min_deg"),
        r.angle("head.nod_max_deg"),
        math.radians(r.positive("head.max_speed_deg_s")),
    )
    if head.pan_min >= head.pan_max or head.nod_min >= head.nod_max:
        raise SpecError(f"{source}: head ranges must have min < max")
    return RobotSpec(
        name=r.get("name", str),
        camera=CameraSpec(
            math.radians(r.positive("camera.hfov_deg")),
            math.radians(r.positive("camera.vfov_deg")),
            r.get("camera.width_px", int),
            r.get("camera.height_px", int),
            r.positive("camera.frame_rate_hz"),
            r.positive("camera.height_m"),
            r.get("camera.forward_m", default=0.0),
        ),
        head=head,
        walk=WalkSpec(
            r.positive("walk.forward_max_m_s"),
            r.positive("walk.backward_max_m_s"),
            r.positive("walk.strafe_max_m_s"),
            r.positive("walk.turn_max_rad_s"),
            r.positive("walk.linear_accel_m_s2"),
            r.positive("walk.turn_accel_rad_s2"),
        ),
        body=BodySpec(
            r.positive("body.length_m"), r.positive("body.width_m"), r.positive("body.height_m"), r.positive("body.mass_kg")
        ),
        source=source,
    )


def load_pitch(name_or_path: str | Path) -> PitchSpec:
    """Load a pitch description by shipped name or TOML path."""
    data, source = _load("pitch", name_or_path)
    r = _Reader(data, source)
    length, width = r.positive("length_m"), r.positive("width_m")
    beacon_radius = r.get("beacon.radius_m", default=0.0)
    beacon_height = r.get("beacon.height_m", default=0.0)
    beacons = []
    for i, b in enumerate(data.get("beacons", [])):
        br = _Reader(b, f"{source} beacons[{i}]")
        beacons.append(BeaconSpec(br.get("tag", str), br.get("x"), br.get("y"), beacon_radius, beacon_height))
    return PitchSpec(
        name=r.get("name", str),
        length=length,
        width=width,
        walls=r.get("walls", bool),
        carpet_length=r.get("carpet_length_m", default=length),
        carpet_width=r.get("carpet_width_m", default=width),
        ball_radius=r.positive("ball_radius_m"),
        ball_mass=r.positive("ball_mass_kg"),
        goals=GoalSpec(
            r.positive("goals.width_m"),
            r.positive("goals.depth_m"),
            r.positive("goals.height_m"),
            r.positive("goals.post_radius_m"),
            r.get("goals.plus_x", str),
            r.get("goals.minus_x", str),
        ),
        beacons=tuple(beacons),
        source=source,
    )


def shipped(kind: str) -> list[str]:
    """Names of the shipped robots (``kind="robot"``) or pitches (``"pitch"``)."""
    return sorted(r.name.removesuffix(".toml") for r in (_CONFIG / _DIRS[kind]).iterdir() if r.name.endswith(".toml"))
