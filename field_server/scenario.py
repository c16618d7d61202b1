"""Scenarios: who is on the pitch, where they start, and how the referee behaves (issue item 6).

A scenario is a TOML file (shipped ones in ``field_server/scenarios/``; a
user passes a path to their own).  Two modes:

* ``mode = "scenario"``: a training situation.  Every start value is either a
  number or a range ``[lo, hi]`` drawn uniformly from the simulation's seeded
  generator, so each :meth:`FieldSimulation.reset` starts a new episode.
* ``mode = "match"``: teams of ``count`` robots of one model, placed in the
  kick-off formation; the referee runs the full game flow.

Placement of the ball and of each robot (``[ball]`` and ``[[robots]]``),
one of:

* absolute: ``x = ..``, ``y = ..`` (field frame, m);
* polar: ``relative_to = "<id>" | "ball"``, ``distance = ..`` (m),
  ``bearing_deg = ..`` (relative to that robot's heading; to +x for the ball);
* between: ``between = ["<id or ball>", "<id or ball>"]``, ``fraction = ..``
  (0 at the first, 1 at the second), ``lateral = ..`` (m, left of the line).

Heading of a robot: ``theta_deg = ..`` alone is absolute; with
``face = "ball" | "<id>" | "goal_opponent" | "goal_own"`` it is an offset
from the bearing to that target.  Optional per robot: ``head_pan_deg``,
``head_nod_deg``, ``bias_strafe_frac``, ``bias_turn_deg_per_m`` (the limping
robot), ``role`` (free text).  Draws that put anything outside the field or
two things closer than their footprints allow (robots: plus
``min_separation_m``) are redrawn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from msgspec import Meta

from team_runtime import config as _config
from team_runtime.config import IntRange, NonNegative, Schema
from team_runtime.geometry import wrap_angle
from team_runtime.messages import GameState
from team_runtime.specs import PitchSpec, RobotSpec, load_pitch, load_robot

from .config import parse_robot_id
from .referee import Rules

Value = tuple[float, float]  #: a uniform range; a fixed value has lo == hi


class ScenarioError(_config.ConfigError):
    """A scenario that cannot be used; names the file and the entry."""


# ---------------------------------------------------------------- file schema
# The keys a scenario file may hold, their types, ranges and the cross-key
# rules (one placement form, references to robots that exist, a match takes
# [teams]); parse_scenario only converts units and assembles.

#: a value, or a uniform range [lo, hi] (lo <= hi, checked by the table holding it)
Range = float | Annotated[list[float], Meta(min_length=2, max_length=2)]


def _check_ranges(table: Any) -> None:
    for k in table.__struct_fields__:
        v = getattr(table, k)
        if k != "between" and isinstance(v, list) and v[0] > v[1]:
            raise ValueError(f"{k}: range [{v[0]}, {v[1]}] must be finite with lo <= hi")


def _check_placement(p: Any) -> None:
    """Exactly one placement form, with the keys it needs."""
    forms = [k for k in ("x", "relative_to", "between") if getattr(p, k) is not None]
    if len(forms) != 1:
        raise ValueError(f"give exactly one of x/y, relative_to, between (got {forms or 'none'})")
    needs = {"x": ("y",), "relative_to": ("distance", "bearing_deg"), "between": ("fraction",)}[forms[0]]
    for k in needs:
        if getattr(p, k) is None:
            raise ValueError(f"{forms[0]} needs {k!r}")
    _check_ranges(p)


class TeamFile(Schema):
    count: IntRange(1, 11)
    model: str  #: robot spec name


class BallFile(Schema):
    x: Range | None = None  #: m, field frame
    y: Range | None = None
    relative_to: str | None = None  #: a robot id
    distance: Range | None = None  #: m
    bearing_deg: Range | None = None
    between: Annotated[list[str], Meta(min_length=2, max_length=2)] | None = None  #: two references
    fraction: Range | None = None  #: along the segment
    lateral: Range | None = None  #: m, left of the segment
    vx: Range | None = None  #: m/s
    vy: Range | None = None

    def __post_init__(self) -> None:
        _check_placement(self)


class ScenarioRobotFile(Schema):
    id: str  #: blue/1 .. red/11
    model: str  #: a robot name or TOML path
    role: str = ""
    x: Range | None = None
    y: Range | None = None
    relative_to: str | None = None
    distance: Range | None = None
    bearing_deg: Range | None = None
    between: Annotated[list[str], Meta(min_length=2, max_length=2)] | None = None
    fraction: Range | None = None
    lateral: Range | None = None
    theta_deg: Range = 0.0
    face: str | None = None  #: goal_opponent, goal_own, ball or a robot id
    head_pan_deg: Range = 0.0
    head_nod_deg: Range = 0.0
    bias_strafe_frac: float | None = None
    bias_turn_deg_per_m: float | None = None

    def __post_init__(self) -> None:
        parse_robot_id(self.id, "id")
        _check_placement(self)


class ScenarioFile(Schema):
    """``field_server/scenarios/*.toml`` (and a user's scenario file)."""

    name: str | None = None  #: default: the file's stem
    description: str = ""
    source: str = ""  #: where the scenario comes from (paper, section)
    mode: Literal["scenario", "match"] = "scenario"
    pitch: str | None = None
    start_state: GameState | None = None  #: default: initial for a match, playing for a scenario
    on_goal: str | None = None
    on_out: str | None = None
    duration_s: float | None = None
    penalties: bool | None = None
    kickoff_team: str | None = None
    ball: BallFile | None = None
    robots: list[ScenarioRobotFile] | None = None
    teams: dict[str, TeamFile] | None = None
    min_separation_m: NonNegative | None = None

    def __post_init__(self) -> None:
        if self.mode == "match":
            if not self.teams:
                raise ValueError("a match needs [teams] with blue/red = {count, model}")
            for team in self.teams:
                if team not in ("blue", "red"):
                    raise ValueError(f"[teams.{team}]: expected blue/red = {{count = N, model = NAME}}")
            if self.robots is not None:
                raise ValueError("a match takes [teams], not [[robots]]")
            ids = [f"{t}/{n}" for t, spec in self.teams.items() for n in range(1, spec.count + 1)]
            robots: list[ScenarioRobotFile] = []
        else:
            if not self.robots:
                raise ValueError("a scenario needs at least one [[robots]] entry")
            robots = self.robots
            ids = ["%s/%d" % parse_robot_id(r.id) for r in robots]
        if len(set(ids)) != len(ids):
            raise ValueError("duplicate robot ids")
        names = set(ids) | {"ball"}
        placed = ([("ball", self.ball)] if self.ball is not None else []) + list(zip(ids, robots))
        for who, p in placed:
            refs = [p.relative_to] if p.relative_to is not None else list(p.between or ())
            for ref in refs:
                if ref not in names or ref == who:
                    raise ValueError(f"{who} is placed relative to {ref!r}, which is not another robot or the ball")
        for who, r in zip(ids, robots):
            if r.face is not None and r.face not in names | {"goal_opponent", "goal_own"}:
                raise ValueError(f"{who} faces {r.face!r}, which is not a robot, the ball or goal_opponent/goal_own")


@dataclass(frozen=True)
class Placement:
    """How to place one entity (robot or ball)."""

    x: Value | None = None
    y: Value | None = None
    relative_to: str | None = None
    distance: Value | None = None
    bearing: Value | None = None  #: rad
    between: tuple[str, str] | None = None
    fraction: Value | None = None
    lateral: Value = (0.0, 0.0)

    def refs(self) -> tuple[str, ...]:
        if self.relative_to:
            return (self.relative_to,)
        if self.between:
            return self.between
        return ()


@dataclass(frozen=True)
class ScenarioRobot:
    team: str
    number: int
    model: str
    place: Placement
    theta: Value = (0.0, 0.0)  #: rad; absolute, or an offset from ``face``
    face: str | None = None
    head_pan: Value = (0.0, 0.0)
    head_nod: Value = (0.0, 0.0)
    bias_strafe_frac: float | None = None
    bias_turn_per_m: float | None = None  #: rad/m
    role: str = ""

    @property
    def rid(self) -> tuple[str, int]:
        return (self.team, self.number)

    @property
    def name(self) -> str:
        return f"{self.team}/{self.number}"


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    source: str
    mode: str  #: "scenario" or "match"
    pitch: str | None
    rules: Rules
    robots: tuple[ScenarioRobot, ...]
    ball: Placement = field(default_factory=Placement)
    ball_vx: Value = (0.0, 0.0)
    ball_vy: Value = (0.0, 0.0)
    min_separation: float | None = None
    file: str = ""

    @property
    def roster(self) -> list[tuple[str, int, str]]:
        return [(r.team, r.number, r.model) for r in self.robots]

    def pitch_spec(self) -> PitchSpec | None:
        """The pitch the scenario names, resolved to its spec (None when it names none)."""
        return load_pitch(self.pitch) if self.pitch is not None else None

    def robot_specs(self) -> list[tuple[str, int, RobotSpec]]:
        """The roster with each robot model name resolved once to its spec."""
        specs = {m: load_robot(m) for m in dict.fromkeys(r.model for r in self.robots)}
        return [(r.team, r.number, specs[r.model]) for r in self.robots]


@dataclass(frozen=True)
class Start:
    """One drawn start: ball position and velocity, robot poses and head angles."""

    ball: tuple[float, float, float, float]
    poses: dict[tuple[str, int], tuple[float, float, float]]
    heads: dict[tuple[str, int], tuple[float, float]]


# ---------------------------------------------------------------- loading

_DIR = resources.files("field_server") / "scenarios"


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``field_server/scenarios``."""
    return sorted(r.name.removesuffix(".toml") for r in _DIR.iterdir() if r.name.endswith(".toml"))


def _value(v: float | list[float], scale: float = 1.0) -> Value:
    """A checked number or ``[lo, hi]`` as ``(lo, hi)``, times ``scale``."""
    lo, hi = (v, v) if isinstance(v, (int, float)) else v
    return (float(lo) * scale, float(hi) * scale)


def _placement(p: BallFile | ScenarioRobotFile) -> Placement:
    deg = math.pi / 180.0
    if p.x is not None:
        return Placement(x=_value(p.x), y=_value(p.y))
    if p.relative_to is not None:
        return Placement(relative_to=p.relative_to, distance=_value(p.distance), bearing=_value(p.bearing_deg, deg))
    return Placement(between=(p.between[0], p.between[1]), fraction=_value(p.fraction), lateral=_value(p.lateral if p.lateral is not None else 0.0))


def parse_scenario(data: dict, source: str) -> Scenario:
    """Build a :class:`Scenario` from parsed TOML ``data`` (``source`` names it in errors), checked by :class:`ScenarioFile`."""
    f = _config.check(data, ScenarioFile, source, error=ScenarioError)
    deg = math.pi / 180.0
    match = f.mode == "match"
    try:
        rules = Rules(
            start_state=f.start_state if f.start_state is not None else GameState.INITIAL if match else GameState.PLAYING,
            on_goal=f.on_goal if f.on_goal is not None else "kickoff" if match else "finish",
            on_out=f.on_out if f.on_out is not None else "place" if match else "finish",
            duration_s=f.duration_s,
            penalties=f.penalties if f.penalties is not None else match,
            kickoff_team=f.kickoff_team if f.kickoff_team is not None else "blue",
        )
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    robots: list[ScenarioRobot] = []
    if match:
        for team, spec in (f.teams or {}).items():
            robots += [ScenarioRobot(team, n, spec.model, Placement()) for n in range(1, spec.count + 1)]
    else:
        for r in f.robots or ():
            team, number = parse_robot_id(r.id)
            robots.append(
                ScenarioRobot(
                    team, number, r.model, _placement(r),
                    theta=_value(r.theta_deg, deg),
                    face=r.face,
                    head_pan=_value(r.head_pan_deg, deg),
                    head_nod=_value(r.head_nod_deg, deg),
                    bias_strafe_frac=r.bias_strafe_frac,
                    bias_turn_per_m=r.bias_turn_deg_per_m * deg if r.bias_turn_deg_per_m is not None else None,
                    role=r.role,
                )
            )
    ball, bvx, bvy = Placement(x=(0.0, 0.0), y=(0.0, 0.0)), (0.0, 0.0), (0.0, 0.0)
    if f.ball is not None:
        ball = _placement(f.ball)
        bvx = _value(f.ball.vx if f.ball.vx is not None else 0.0)
        bvy = _value(f.ball.vy if f.ball.vy is not None else 0.0)
    return Scenario(
        name=f.name if f.name is not None else Path(source).stem,
        description=f.description,
        source=f.source,
        mode=f.mode,
        pitch=f.pitch,
        rules=rules,
        robots=tuple(robots),
        ball=ball,
        ball_vx=bvx,
        ball_vy=bvy,
        min_separation=f.min_separation_m,
        file=source,
    )


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name, or a TOML file by path."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ScenarioError(f"scenario file {p} does not exist")
        data, source = _config.read(p, error=ScenarioError)
    else:
        if not (_DIR / f"{name_or_path}.toml").is_file():
            raise ScenarioError(f"unknown scenario {str(name_or_path)!r}; shipped: {', '.join(shipped_scenarios())}")
        data, source = _config.read_resource("field_server", f"scenarios/{name_or_path}.toml", error=ScenarioError)
    return parse_scenario(data, source)


# ---------------------------------------------------------------- sampling


def _draw(rng: np.random.Generator, v: Value) -> float:
    lo, hi = v
    return lo if lo == hi else float(rng.uniform(lo, hi))


def draw_start(
    sc: Scenario,
    rng: np.random.Generator,
    *,
    half_length: float,
    half_width: float,
    ball_radius: float,
    footprints: dict[tuple[str, int], float],
    min_separation: float,
    attempts: int,
) -> Start:
    """Draw one start of a training scenario (``mode = "scenario"``).

    ``footprints`` maps each robot id to its footprint radius (m).  Redraws
    until everything is inside the field and apart; raises
    :class:`ScenarioError` after ``attempts`` failures.
    """
    sep = sc.min_separation if sc.min_separation is not None else min_separation
    robots = {r.name: r for r in sc.robots}
    for _ in range(attempts):
        pos: dict[str, tuple[float, float]] = {}
        heading: dict[str, float] = {}
        pending = ["ball"] + list(robots)
        facing: list[str] = []
        while pending or facing:
            progress = False
            for who in list(pending):
                p = sc.ball if who == "ball" else robots[who].place
                if any(ref not in pos for ref in p.refs()):
                    continue
                if p.relative_to not in (None, "ball") and p.relative_to not in heading:
                    continue
                if p.x is not None:
                    xy = (_draw(rng, p.x), _draw(rng, p.y))
                elif p.relative_to is not None:
                    base = pos[p.relative_to]
                    ang = _draw(rng, p.bearing) + heading.get(p.relative_to, 0.0)
                    d = _draw(rng, p.distance)
                    xy = (base[0] + d * math.cos(ang), base[1] + d * math.sin(ang))
                else:
                    a, b = pos[p.between[0]], pos[p.between[1]]
                    f, lat = _draw(rng, p.fraction), _draw(rng, p.lateral)
                    ux, uy = b[0] - a[0], b[1] - a[1]
                    n = math.hypot(ux, uy) or 1.0
                    xy = (a[0] + f * ux - lat * uy / n, a[1] + f * uy + lat * ux / n)
                pos[who] = xy
                pending.remove(who)
                progress = True
                if who != "ball":
                    if robots[who].face is None:
                        heading[who] = _draw(rng, robots[who].theta)
                    else:
                        facing.append(who)
            for who in list(facing):
                r = robots[who]
                tgt = _face_point(r, pos, half_length)
                if tgt is not None:
                    x, y = pos[who]
                    heading[who] = math.atan2(tgt[1] - y, tgt[0] - x) + _draw(rng, r.theta)
                    facing.remove(who)
                    progress = True
            if not progress:
                raise ScenarioError(f"{sc.file}: placements depend on each other in a cycle ({', '.join(pending + facing)})")
        if _acceptable(pos, robots, half_length, half_width, ball_radius, footprints, sep):
            bvx, bvy = _draw(rng, sc.ball_vx), _draw(rng, sc.ball_vy)
            poses = {robots[w].rid: (pos[w][0], pos[w][1], wrap_angle(heading[w])) for w in robots}
            heads = {r.rid: (_draw(rng, r.head_pan), _draw(rng, r.head_nod)) for r in sc.robots}
            return Start((pos["ball"][0], pos["ball"][1], bvx, bvy), poses, heads)
    raise ScenarioError(f"{sc.file}: no valid start in {attempts} draws (everything inside the field, apart by footprints and {sep} m)")


def _face_point(r: ScenarioRobot, pos: dict, half_length: float) -> tuple[float, float] | None:
    f = r.face
    if f == "goal_opponent":
        return (half_length if r.team == "blue" else -half_length, 0.0)
    if f == "goal_own":
        return (-half_length if r.team == "blue" else half_length, 0.0)
    return pos.get(f)


def _acceptable(pos, robots, L2, W2, rb, footprints, sep) -> bool:
    for who, (x, y) in pos.items():
        if abs(x) > L2 or abs(y) > W2:
            return False
    bx, by = pos["ball"]
    names = list(robots)
    for i, a in enumerate(names):
        ra = footprints[robots[a].rid]
        ax, ay = pos[a]
        if math.hypot(ax - bx, ay - by) < ra + rb:
            return False
        for b in names[i + 1 :]:
            if math.hypot(ax - pos[b][0], ay - pos[b][1]) < ra + footprints[robots[b].rid] + sep:
                return False
    return True
