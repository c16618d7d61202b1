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
from typing import Any

import numpy as np

from team_runtime import config as _config
from team_runtime.config import Schema
from team_runtime.geometry import wrap_angle
from team_runtime.messages import GameState
from team_runtime.specs import PitchSpec, RobotSpec, load_pitch, load_robot

from .config import ConfigError, parse_robot_id
from .referee import Rules

Value = tuple[float, float]  #: a uniform range; a fixed value has lo == hi


class ScenarioError(_config.ConfigError):
    """A scenario that cannot be used; names the file and the entry."""


# ---------------------------------------------------------------- file schema
# The keys a scenario file may hold; placement rules, ranges and references
# are checked by parse_scenario.

Range = float | list[float]  #: a value, or a uniform range [lo, hi]


class TeamFile(Schema):
    count: int  #: 1..11
    model: str  #: robot spec name


class BallFile(Schema):
    x: Range | None = None  #: m, field frame
    y: Range | None = None
    relative_to: str | None = None  #: a robot id
    distance: Range | None = None  #: m
    bearing_deg: Range | None = None
    between: list[str] | None = None  #: two references
    fraction: Range | None = None  #: along the segment
    lateral: Range | None = None  #: m, left of the segment
    vx: Range | None = None  #: m/s
    vy: Range | None = None


class ScenarioRobotFile(Schema):
    id: str  #: blue/1 .. red/11
    model: str | None = None
    role: str | None = None
    x: Range | None = None
    y: Range | None = None
    relative_to: str | None = None
    distance: Range | None = None
    bearing_deg: Range | None = None
    between: list[str] | None = None
    fraction: Range | None = None
    lateral: Range | None = None
    theta_deg: Range | None = None
    face: str | None = None  #: goal_opponent, goal_own, ball or a robot id
    head_pan_deg: Range | None = None
    head_nod_deg: Range | None = None
    bias_strafe_frac: float | None = None
    bias_turn_deg_per_m: float | None = None


class ScenarioFile(Schema):
    """``field_server/scenarios/*.toml`` (and a user's scenario file)."""

    name: str | None = None
    description: str = ""
    source: str = ""  #: where the scenario comes from (paper, section)
    mode: str = "scenario"  #: scenario or match
    pitch: str | None = None
    start_state: str | None = None
    on_goal: str | None = None
    on_out: str | None = None
    duration_s: float | None = None
    penalties: bool | None = None
    kickoff_team: str | None = None
    ball: BallFile | None = None
    robots: list[ScenarioRobotFile] | None = None
    teams: dict[str, TeamFile] | None = None
    min_separation_m: float | None = None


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


def _value(v: Any, where: str, scale: float = 1.0) -> Value:
    if isinstance(v, bool):
        raise ScenarioError(f"{where}: expected a number or [lo, hi], got {v!r}")
    if isinstance(v, (int, float)):
        if not math.isfinite(v):
            raise ScenarioError(f"{where}: must be finite, got {v!r}")
        return (float(v) * scale, float(v) * scale)
    if isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        lo, hi = float(v[0]), float(v[1])
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
            raise ScenarioError(f"{where}: range [{lo}, {hi}] must be finite with lo <= hi")
        return (lo * scale, hi * scale)
    raise ScenarioError(f"{where}: expected a number or [lo, hi], got {v!r}")


def _placement(d: dict, where: str) -> Placement:
    deg = math.pi / 180.0
    forms = [k for k in ("x", "relative_to", "between") if k in d]
    if len(forms) != 1:
        raise ScenarioError(f"{where}: give exactly one of x/y, relative_to, between (got {forms or 'none'})")
    if "x" in d:
        if "y" not in d:
            raise ScenarioError(f"{where}: 'x' needs 'y'")
        return Placement(x=_value(d["x"], f"{where}.x"), y=_value(d["y"], f"{where}.y"))
    if "relative_to" in d:
        ref = d["relative_to"]
        if not isinstance(ref, str):
            raise ScenarioError(f"{where}.relative_to: expected a robot id or 'ball'")
        for k in ("distance", "bearing_deg"):
            if k not in d:
                raise ScenarioError(f"{where}: relative_to needs '{k}'")
        return Placement(relative_to=ref, distance=_value(d["distance"], f"{where}.distance"), bearing=_value(d["bearing_deg"], f"{where}.bearing_deg", deg))
    b = d["between"]
    if not (isinstance(b, list) and len(b) == 2 and all(isinstance(x, str) for x in b)):
        raise ScenarioError(f"{where}.between: expected two names")
    if "fraction" not in d:
        raise ScenarioError(f"{where}: between needs 'fraction'")
    return Placement(between=(b[0], b[1]), fraction=_value(d["fraction"], f"{where}.fraction"), lateral=_value(d.get("lateral", 0.0), f"{where}.lateral"))


_TOP_KEYS = {
    "name", "description", "source", "mode", "pitch", "start_state", "on_goal", "on_out", "duration_s",
    "penalties", "kickoff_team", "ball", "robots", "teams", "min_separation_m",
}
_ROBOT_KEYS = {
    "id", "model", "role", "x", "y", "relative_to", "distance", "bearing_deg", "between", "fraction", "lateral",
    "theta_deg", "face", "head_pan_deg", "head_nod_deg", "bias_strafe_frac", "bias_turn_deg_per_m",
}
_BALL_KEYS = {"x", "y", "relative_to", "distance", "bearing_deg", "between", "fraction", "lateral", "vx", "vy"}


def parse_scenario(data: dict, source: str) -> Scenario:
    """Build a :class:`Scenario` from parsed TOML ``data`` (``source`` names it in errors)."""
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ScenarioError(f"{source}: unknown key(s) {sorted(unknown)}")
    deg = math.pi / 180.0
    mode = data.get("mode", "scenario")
    if mode not in ("scenario", "match"):
        raise ScenarioError(f"{source}: mode must be 'scenario' or 'match', got {mode!r}")
    try:
        start = GameState(data.get("start_state", "initial" if mode == "match" else "playing"))
    except ValueError:
        raise ScenarioError(f"{source}: start_state {data.get('start_state')!r} is not one of {[s.value for s in GameState]}") from None
    try:
        rules = Rules(
            start_state=start,
            on_goal=data.get("on_goal", "kickoff" if mode == "match" else "finish"),
            on_out=data.get("on_out", "place" if mode == "match" else "finish"),
            duration_s=float(data["duration_s"]) if "duration_s" in data else None,
            penalties=bool(data.get("penalties", mode == "match")),
            kickoff_team=data.get("kickoff_team", "blue"),
        )
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    robots: list[ScenarioRobot] = []
    if mode == "match":
        teams = data.get("teams")
        if not isinstance(teams, dict) or not teams:
            raise ScenarioError(f"{source}: a match needs [teams] with blue/red = {{count, model}}")
        for team, spec in teams.items():
            if team not in ("blue", "red") or not isinstance(spec, dict):
                raise ScenarioError(f"{source}: teams.{team}: expected blue/red = {{count = N, model = NAME}}")
            count, model = spec.get("count"), spec.get("model")
            if not isinstance(count, int) or isinstance(count, bool) or not 1 <= count <= 11 or not isinstance(model, str):
                raise ScenarioError(f"{source}: teams.{team}: count must be 1..11 and model a robot name")
            for n in range(1, count + 1):
                robots.append(ScenarioRobot(team, n, model, Placement()))
        if "robots" in data:
            raise ScenarioError(f"{source}: a match takes [teams], not [[robots]]")
    else:
        raw = data.get("robots")
        if not isinstance(raw, list) or not raw:
            raise ScenarioError(f"{source}: a scenario needs at least one [[robots]] entry")
        for i, r in enumerate(raw):
            where = f"{source} robots[{i}]"
            if not isinstance(r, dict):
                raise ScenarioError(f"{where}: expected a table")
            bad = set(r) - _ROBOT_KEYS
            if bad:
                raise ScenarioError(f"{where}: unknown key(s) {sorted(bad)}")
            try:
                team, number = parse_robot_id(r.get("id", ""), where)
            except ConfigError as exc:
                raise ScenarioError(str(exc)) from None
            if not isinstance(r.get("model"), str):
                raise ScenarioError(f"{where}: 'model' (robot name or TOML path) is required")
            face = r.get("face")
            if face is not None and not isinstance(face, str):
                raise ScenarioError(f"{where}.face: expected a name")
            robots.append(
                ScenarioRobot(
                    team, number, r["model"], _placement(r, where),
                    theta=_value(r.get("theta_deg", 0.0), f"{where}.theta_deg", deg),
                    face=face,
                    head_pan=_value(r.get("head_pan_deg", 0.0), f"{where}.head_pan_deg", deg),
                    head_nod=_value(r.get("head_nod_deg", 0.0), f"{where}.head_nod_deg", deg),
                    bias_strafe_frac=float(r["bias_strafe_frac"]) if "bias_strafe_frac" in r else None,
                    bias_turn_per_m=float(r["bias_turn_deg_per_m"]) * deg if "bias_turn_deg_per_m" in r else None,
                    role=str(r.get("role", "")),
                )
            )
    ids = [r.rid for r in robots]
    if len(set(ids)) != len(ids):
        raise ScenarioError(f"{source}: duplicate robot ids")
    names = {r.name for r in robots} | {"ball"}
    ball = Placement(x=(0.0, 0.0), y=(0.0, 0.0))
    bvx = bvy = (0.0, 0.0)
    if "ball" in data:
        b = data["ball"]
        bad = set(b) - _BALL_KEYS
        if bad:
            raise ScenarioError(f"{source} [ball]: unknown key(s) {sorted(bad)}")
        ball = _placement(b, f"{source} [ball]")
        bvx = _value(b.get("vx", 0.0), f"{source} ball.vx")
        bvy = _value(b.get("vy", 0.0), f"{source} ball.vy")
    for who, p in [("ball", ball)] + [(r.name, r.place) for r in robots]:
        for ref in p.refs():
            if ref not in names or ref == who:
                raise ScenarioError(f"{source}: {who} is placed relative to {ref!r}, which is not another robot or the ball")
    for r in robots:
        if r.face is not None and r.face not in names | {"goal_opponent", "goal_own"}:
            raise ScenarioError(f"{source}: {r.name} faces {r.face!r}, which is not a robot, the ball or goal_opponent/goal_own")
    sep = data.get("min_separation_m")
    if sep is not None and (isinstance(sep, bool) or not isinstance(sep, (int, float)) or sep < 0):
        raise ScenarioError(f"{source}: min_separation_m must be a number >= 0")
    return Scenario(
        name=str(data.get("name", Path(source).stem)),
        description=str(data.get("description", "")),
        source=str(data.get("source", "")),
        mode=mode,
        pitch=data.get("pitch"),
        rules=rules,
        robots=tuple(robots),
        ball=ball,
        ball_vx=bvx,
        ball_vy=bvy,
        min_separation=float(sep) if sep is not None else None,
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
    _config.check(data, ScenarioFile, source, error=ScenarioError)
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
