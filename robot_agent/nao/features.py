"""Case features of a NAO situation and their qualitative values (paper 2 §3.2).

The paper's rule example compares, between the new and the retrieved case,
``Robot_x``, ``Robot_y``, ``Goalie_x`` and ``Goalie_y`` (in mm, in its own
field frame) and the ball comes from the Kalman tracker (§3.1).  Our
:class:`Situation` holds those in metres in the field frame of a robot that
attacks +x (a red robot mirrors its view, see :func:`canonical`), plus the
robot heading that the approach and alignment behaviours need.

Adaptation rules cannot compare continuous values for equality ("Robot_x in
the new case is 1432"): we read a rule's "N_i is value" as a *qualitative*
value, the interval of the feature that the value falls in.  The derived,
qualitative features are named and cut into labels in ``nao.toml``
``[features]``; :func:`qualitative` computes them.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from team_runtime.geometry import wrap_angle

from .config import NaoConfig, NaoConfigError


#: m, the lateral offset reported for a goalie behind the ball (beyond every edge of the feature)
GOALIE_BEHIND_LATERAL = 100.0


@dataclass(frozen=True, slots=True)
class Situation:
    """The problem part of a NAO case: field frame, the robot attacks +x; m and rad."""

    robot_x: float
    robot_y: float
    robot_theta: float
    goalie_x: float
    goalie_y: float
    ball_x: float
    ball_y: float

    def __post_init__(self) -> None:
        for k, v in asdict(self).items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise NaoConfigError(f"situation feature {k} must be a finite number, got {v!r}")

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Situation":
        missing = [k for k in cls.__slots__ if k not in d]
        if missing:
            raise NaoConfigError(f"situation lacks {missing}")
        return cls(**{k: float(d[k]) for k in cls.__slots__})


def canonical(team: str, x: float, y: float) -> tuple[float, float]:
    """A field point as seen by ``team`` attacking +x (red attacks -x: rotate by pi)."""
    if team == "blue":
        return x, y
    if team == "red":
        return -x, -y
    raise NaoConfigError(f"team must be 'blue' or 'red', got {team!r}")


def canonical_heading(team: str, theta: float) -> float:
    return theta if team == "blue" else wrap_angle(theta + math.pi)


@dataclass(frozen=True)
class Geometry:
    """What the qualitative features need of the pitch: the goal the robot attacks."""

    half_length: float  #: m
    goal_x: float  #: m, opponent goal line (+half_length)
    goal_y: float = 0.0  #: m, goal centre


def numeric_features(s: Situation, geo: Geometry) -> dict[str, float]:
    """The numeric derived features (m, rad) of ``s``; see ``nao.toml`` [features]."""
    dbx, dby = s.ball_x - s.robot_x, s.ball_y - s.robot_y
    to_goal = math.atan2(geo.goal_y - s.ball_y, geo.goal_x - s.ball_x)
    to_ball = math.atan2(dby, dbx)
    ux, uy = math.cos(to_goal), math.sin(to_goal)
    gdx, gdy = s.goalie_x - s.ball_x, s.goalie_y - s.ball_y
    along, lateral = gdx * ux + gdy * uy, ux * gdy - uy * gdx
    if along <= 0.0:  # the goalie is behind the ball: off the shot line
        lateral = math.copysign(GOALIE_BEHIND_LATERAL, lateral if lateral != 0.0 else 1.0)
    return {
        "ball_side": dbx,
        "ball_dist": math.hypot(dbx, dby),
        "ball_bearing": wrap_angle(to_ball - s.robot_theta),
        "alignment": wrap_angle(to_goal - to_ball),
        "goalie_lateral": lateral,
        "shot_distance": math.hypot(geo.goal_x - s.ball_x, geo.goal_y - s.ball_y),
    }


def qualitative(s: Situation, cfg: NaoConfig, geo: Geometry, names: tuple[str, ...] | None = None) -> dict[str, str]:
    """The qualitative label of every feature in ``names`` (all configured features by default)."""
    names = tuple(f.name for f in cfg.features) if names is None else names
    num = numeric_features(s, geo)
    out: dict[str, str] = {}
    for name in names:
        spec = cfg.feature(name)
        if name == "robot_zone":
            depth, half_w = spec.param("goal_area_depth"), spec.param("goal_area_half_width")
            if s.robot_x < -geo.half_length + depth and abs(s.robot_y) < half_w:
                out[name] = "own_goal_area"
            elif s.robot_x < 0.0:
                out[name] = "own_half"
            else:
                out[name] = "opp_half"
        elif name in num:
            out[name] = spec.label_of(num[name])
        else:
            raise NaoConfigError(f"feature {name!r} has no definition in robot_agent/nao/features.py")
    return out
