"""Typed messages of the data flow in docs/design.md, as frozen plain-data classes.

Every message is a frozen, slotted dataclass.  Units are SI and angles are
radians; the field frame is centred on the centre spot with x towards the goal
that the blue team attacks; the robot frame has x forward and y to the left.
Each field's unit and valid range live in its ``metadata`` so that the codec
(:mod:`team_runtime.codec`) validates against the same numbers that the
docstrings state.

Messages and their keys (see :mod:`team_runtime.keys`):

============  =====================================================
Clock         ``rc/<field>/clock``
Perception    ``rc/<field>/robot/<team>/<n>/perception``
Command       ``rc/<field>/robot/<team>/<n>/cmd``
TeamWorld     ``rc/<field>/team/<team>/<n>/world``
Truth         ``rc/<field>/truth``
RefereeEvent  ``rc/<field>/referee``
Telemetry     ``rc/<field>/robot/<team>/<n>/telemetry``
============  =====================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

# Generous sanity bounds: anything beyond is a malformed message, not a fast
# robot.  The field server clamps commands to each robot model's own limits.
MAX_FIELD_COORD_M = 50.0  #: |x|, |y| of any position, m (SPL carpet is 10.4 m)
MAX_SPEED_M_S = 20.0  #: |linear speed| of a robot or the ball, m/s
MAX_TURN_RAD_S = 20.0  #: |angular speed|, rad/s
MAX_ROBOT_NUMBER = 11  #: highest shirt number of a team
MAX_TICK = 2**53  #: ticks are exact integers in msgpack and JSON
MAX_OBJECTS = 64  #: camera objects in one perception
MAX_ROBOTS = 32  #: robots in one truth or team-world message
MAX_CONTRIBUTIONS = 8  #: largest per-feature distance terms in one telemetry message
MAX_CASES = 10_000_000  #: sanity bound of a casebase size or case id


def _f(unit: str, lo: float = -math.inf, hi: float = math.inf, doc: str = ""):
    """A float field with its unit and closed valid range."""
    return field(metadata={"unit": unit, "range": (lo, hi), "doc": doc})


def _i(lo: int, hi: int, doc: str = ""):
    return field(metadata={"unit": "1", "range": (lo, hi), "doc": doc})


class GameState(str, Enum):
    """Referee game states (SPL rules; also used for the four-legged league)."""

    INITIAL = "initial"
    READY = "ready"
    SET = "set"
    PLAYING = "playing"
    FINISHED = "finished"


class ObjectKind(str, Enum):
    """What a camera object is, as the viewing robot classifies it."""

    BALL = "ball"
    MATE = "mate"
    RIVAL = "rival"
    GOAL = "goal"
    BEACON = "beacon"


class Kick(str, Enum):
    """The named kick set of the field server (paper 2's kick primitives)."""

    STRAIGHT = "straight"
    LEFT = "left"
    RIGHT = "right"
    FAR_LEFT = "far_left"
    FAR_RIGHT = "far_right"


@dataclass(frozen=True, slots=True)
class Pose2D:
    """A planar pose in the field frame."""

    x: float = _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    y: float = _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    theta: float = _f("rad", -4 * math.pi, 4 * math.pi, "heading, x axis = 0, counter-clockwise")


@dataclass(frozen=True, slots=True)
class Clock:
    """One simulation tick, published by the field server on ``rc/<field>/clock``.

    In lockstep mode the server waits for each live agent's command for
    ``tick`` before it advances.
    """

    tick: int = _i(0, MAX_TICK, "control tick number (one camera frame)")
    sim_time: float = _f("s", 0.0, 1e9, "simulated time since the start of the run")
    state: GameState = field(metadata={"unit": "-", "doc": "referee game state"})
    lockstep: bool = field(metadata={"unit": "-", "doc": "True when the server waits for commands"})


@dataclass(frozen=True, slots=True)
class CameraObject:
    """An object seen in one camera frame (paper 1 §3.1: centroid, area, clipping).

    ``u`` grows to the right of the image and ``v`` downwards, both normalized
    to [0, 1]; ``area`` is the object's image area as a fraction of the whole
    image; ``clipped`` is True when part of the object lies outside the frame
    or behind a nearer object.  ``tag`` names which goal or beacon it is
    (for example ``goal_yellow``, ``beacon_pink_yellow``); empty for balls and
    robots.
    """

    kind: ObjectKind = field(metadata={"unit": "-"})
    u: float = _f("1", 0.0, 1.0, "normalized horizontal centroid, 0 = left edge")
    v: float = _f("1", 0.0, 1.0, "normalized vertical centroid, 0 = top edge")
    area: float = _f("1", 0.0, 1.0, "fraction of the image")
    clipped: bool = field(default=False, metadata={"unit": "-"})
    tag: str = field(default="", metadata={"unit": "-"})


@dataclass(frozen=True, slots=True)
class Perception:
    """What one robot's sensors report for one camera frame.

    Published by the field server on ``rc/<field>/robot/<team>/<n>/perception``.
    ``odom_dx``, ``odom_dy`` and ``odom_dtheta`` are the robot's own (noisy,
    drifting) odometry since its previous perception, in the robot frame of
    that previous perception.  ``pose`` is a noisy self-localization estimate
    in the field frame, a stand-in for a localization module.
    """

    tick: int = _i(0, MAX_TICK)
    sim_time: float = _f("s", 0.0, 1e9)
    team: str = field(metadata={"unit": "-"})
    number: int = _i(1, MAX_ROBOT_NUMBER)
    head_pan: float = _f("rad", -math.pi, math.pi, "measured head pan (yaw), left positive")
    head_nod: float = _f("rad", -math.pi, math.pi, "measured head nod (pitch), down positive")
    odom_dx: float = _f("m", -10.0, 10.0)
    odom_dy: float = _f("m", -10.0, 10.0)
    odom_dtheta: float = _f("rad", -2 * math.pi, 2 * math.pi)
    pose: Pose2D = field(metadata={"unit": "m, rad"})
    objects: tuple[CameraObject, ...] = field(default=(), metadata={"unit": "-", "max_len": MAX_OBJECTS})


@dataclass(frozen=True, slots=True)
class Command:
    """A robot's motion command for one tick, on ``rc/<field>/robot/<team>/<n>/cmd``.

    Speeds are in the robot frame.  The field server clamps them to the robot
    model's walk limits; values beyond the codec's sanity bounds are rejected.
    ``head_pan``/``head_nod`` are joint targets, reached at the head's maximum
    speed.  ``kick`` is ``None`` for no kick.
    """

    tick: int = _i(0, MAX_TICK, "the clock tick this command answers")
    team: str = field(metadata={"unit": "-"})
    number: int = _i(1, MAX_ROBOT_NUMBER)
    forward: float = _f("m/s", -MAX_SPEED_M_S, MAX_SPEED_M_S)
    strafe: float = _f("m/s", -MAX_SPEED_M_S, MAX_SPEED_M_S, "left positive")
    turn: float = _f("rad/s", -MAX_TURN_RAD_S, MAX_TURN_RAD_S, "counter-clockwise positive")
    head_pan: float = _f("rad", -math.pi, math.pi)
    head_nod: float = _f("rad", -math.pi, math.pi)
    kick: Kick | None = field(default=None, metadata={"unit": "-"})


@dataclass(frozen=True, slots=True)
class BallEstimate:
    """A ball estimate in the field frame with its position covariance."""

    x: float = _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    y: float = _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    vx: float = _f("m/s", -MAX_SPEED_M_S, MAX_SPEED_M_S)
    vy: float = _f("m/s", -MAX_SPEED_M_S, MAX_SPEED_M_S)
    cov_xx: float = _f("m^2", 0.0, 1e6)
    cov_xy: float = _f("m^2", -1e6, 1e6)
    cov_yy: float = _f("m^2", 0.0, 1e6)
    age: float = _f("s", 0.0, 1e9, "time since the ball was last seen")


@dataclass(frozen=True, slots=True)
class SeenRobot:
    """A robot that the sender sees, in the field frame."""

    team: str = field(metadata={"unit": "-"})
    x: float = _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    y: float = _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)


@dataclass(frozen=True, slots=True)
class TeamWorld:
    """One robot's world model, shared with its mates on ``rc/<field>/team/<team>/<n>/world``."""

    tick: int = _i(0, MAX_TICK)
    team: str = field(metadata={"unit": "-"})
    number: int = _i(1, MAX_ROBOT_NUMBER)
    pose: Pose2D = field(metadata={"unit": "m, rad"})
    ball: BallEstimate | None = field(default=None, metadata={"unit": "-"})
    robots: tuple[SeenRobot, ...] = field(default=(), metadata={"unit": "-", "max_len": MAX_ROBOTS})
    behaviour: str = field(default="", metadata={"unit": "-", "doc": "active behaviour id"})


@dataclass(frozen=True, slots=True)
class RobotTruth:
    """Ground-truth state of one robot."""

    team: str = field(metadata={"unit": "-"})
    number: int = _i(1, MAX_ROBOT_NUMBER)
    pose: Pose2D = field(metadata={"unit": "m, rad"})
    head_pan: float = _f("rad", -math.pi, math.pi)
    head_nod: float = _f("rad", -math.pi, math.pi)
    penalized: bool = field(default=False, metadata={"unit": "-"})


@dataclass(frozen=True, slots=True)
class Truth:
    """Ground truth of the whole pitch on ``rc/<field>/truth``.

    For recorders, monitors and experiments only: agents never read it.
    """

    tick: int = _i(0, MAX_TICK)
    sim_time: float = _f("s", 0.0, 1e9)
    robots: tuple[RobotTruth, ...] = field(metadata={"unit": "-", "max_len": MAX_ROBOTS})
    ball_x: float = _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    ball_y: float = _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    ball_vx: float = _f("m/s", -MAX_SPEED_M_S, MAX_SPEED_M_S)
    ball_vy: float = _f("m/s", -MAX_SPEED_M_S, MAX_SPEED_M_S)
    score_blue: int = _i(0, 10_000)
    score_red: int = _i(0, 10_000)
    state: GameState = field(metadata={"unit": "-"})


@dataclass(frozen=True, slots=True)
class RefereeEvent:
    """A referee event on ``rc/<field>/referee``.

    ``kind`` is one of ``state``, ``goal``, ``out``, ``kickoff``, ``collision``,
    ``scenario``, ``timeout``; ``team`` names the team concerned (or is empty).
    """

    tick: int = _i(0, MAX_TICK)
    sim_time: float = _f("s", 0.0, 1e9)
    kind: str = field(metadata={"unit": "-"})
    state: GameState = field(metadata={"unit": "-"})
    team: str = field(default="", metadata={"unit": "-"})
    detail: str = field(default="", metadata={"unit": "-"})
    score_blue: int = field(default=0, metadata={"unit": "1", "range": (0, 10_000)})
    score_red: int = field(default=0, metadata={"unit": "1", "range": (0, 10_000)})


@dataclass(frozen=True, slots=True)
class FeatureContribution:
    """One feature's share ``w_i * delta_i / sum(w)`` of a retrieval distance (paper 1 §3.2)."""

    name: str = field(metadata={"unit": "-", "doc": "feature name of the case layout"})
    value: float = _f("1", 0.0, 1.0, "share of the normalized distance")


@dataclass(frozen=True, slots=True)
class Telemetry:
    """What a robot agent reports about itself for monitors, on ``rc/<field>/robot/<team>/<n>/telemetry``.

    Published at most ``telemetry_hz`` times per simulated second (the agent's
    ``robot_agent/config/agent.toml``), never read by other agents.  The last
    retrieval is the one of the dominant reactive module (the higher module's
    when no reactive module retrieved): ``case_id`` and ``distance`` are
    ``None`` when nothing was retrieved; ``contributions`` are its largest
    per-feature distance terms, largest first.  ``ball`` is the robot's EKF
    ball estimate in the field frame with its 2x2 position covariance.
    ``objects`` are the camera objects of the newest frame as the robot
    perceived them (image coordinates and clipping flags, as in
    :class:`Perception`).
    """

    tick: int = _i(0, MAX_TICK, "tick of the perception this report follows")
    sim_time: float = _f("s", 0.0, 1e9)
    team: str = field(metadata={"unit": "-"})
    number: int = _i(1, MAX_ROBOT_NUMBER)
    model: str = field(metadata={"unit": "-", "doc": "robot model name (team_runtime/config/robots)"})
    mode: str = field(metadata={"unit": "-", "doc": "learn, demonstrate, play or expert"})
    behaviour: str = field(metadata={"unit": "-", "doc": "active behaviour id"})
    module: str = field(metadata={"unit": "-", "doc": "module of the last retrieval (empty: none)"})
    case_id: int | None = field(metadata={"unit": "1", "range": (0, MAX_CASES), "doc": "retrieved case id"})
    distance: float | None = _f("1", 0.0, 1e6, "retrieval distance (normalized Manhattan)")
    contributions: tuple[FeatureContribution, ...] = field(metadata={"unit": "-", "max_len": MAX_CONTRIBUTIONS})
    casebase_size: int = _i(0, MAX_CASES, "cases in all the robot's casebases")
    step_ms_p50: float = _f("ms", 0.0, 1e6, "median brain step time over the recent steps")
    pose: Pose2D = field(metadata={"unit": "m, rad", "doc": "the robot's own pose estimate"})
    head_pan: float = _f("rad", -math.pi, math.pi, "measured head pan of the frame, left positive")
    head_nod: float = _f("rad", -math.pi, math.pi, "measured head nod of the frame, down positive")
    ball: BallEstimate | None = field(metadata={"unit": "-", "doc": "EKF ball estimate (None: lost)"})
    objects: tuple[CameraObject, ...] = field(metadata={"unit": "-", "max_len": MAX_OBJECTS})


REFEREE_KINDS = frozenset({"state", "goal", "out", "kickoff", "collision", "scenario", "timeout"})

#: Every top-level message, with its one-byte type code on the wire.
MESSAGE_TYPES: dict[int, type] = {
    1: Clock,
    2: Perception,
    3: Command,
    4: TeamWorld,
    5: Truth,
    6: RefereeEvent,
    7: Telemetry,
}
