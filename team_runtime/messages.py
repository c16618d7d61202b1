"""Typed messages of the data flow in docs/design.md, as frozen msgspec Structs.

Every message is a frozen ``msgspec.Struct`` with ``array_like=True``: on the
wire (:mod:`team_runtime.codec`) it is a MessagePack array of its fields in
declaration order, nested messages arrays too.  Units are SI and angles are
radians; the field frame is centred on the centre spot with x towards the goal
that the blue team attacks; the robot frame has x forward and y to the left.
Each field's unit, valid range and doc live in its type annotation
(``Annotated[float, msgspec.Meta(ge=..., le=..., description=..., extra={"unit": ...})]``),
so the decoder checks the same numbers that the docs state.

Constructing a message does not validate it: messages built inside a process
are trusted (issue 12: validation at the process boundary, not on internal
objects in the loop).  :func:`team_runtime.codec.decode` validates every field
of what arrives; :func:`team_runtime.codec.validate` checks one that a program
built.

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

import math
from enum import Enum
from typing import Annotated, Any, Literal

import msgspec
from msgspec import Meta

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
MAX_NAME_CHARS = 64  #: longest tag, behaviour, module, model, mode or feature name
MAX_DETAIL_CHARS = 512  #: longest referee event detail
TEAM_PATTERN = r"^[a-z][a-z0-9_]{0,15}$"  #: a team name: lower case, digits, underscore; 1-16 characters
TEAM_OR_EMPTY_PATTERN = r"^(?:[a-z][a-z0-9_]{0,15})?$"  #: a team name, or empty for "no team"


def _meta(unit: str, doc: str, **constraints: Any) -> Meta:
    return Meta(**constraints, description=doc or None, extra={"unit": unit})


def _f(unit: str, lo: float, hi: float, doc: str = "") -> Any:
    """A finite float in the closed range ``[lo, hi]``, with its unit (NaN fails both bounds)."""
    return Annotated[float, _meta(unit, doc, ge=lo, le=hi)]


def _i(lo: int, hi: int, doc: str = "") -> Any:
    """An integer in the closed range ``[lo, hi]`` (a float or a boolean is refused)."""
    return Annotated[int, _meta("1", doc, ge=lo, le=hi)]


def _s(doc: str = "", max_len: int = MAX_NAME_CHARS, pattern: str | None = None) -> Any:
    """A string of at most ``max_len`` characters, optionally matching ``pattern``."""
    if pattern is not None:
        return Annotated[str, _meta("-", doc, max_length=max_len, pattern=pattern)]
    return Annotated[str, _meta("-", doc, max_length=max_len)]


def _list(item: type, max_len: int, doc: str = "") -> Any:
    """A tuple of nested messages, an array of arrays on the wire."""
    return Annotated[tuple[item, ...], _meta("-", doc, max_length=max_len)]


def _doc(tp: Any, unit: str, doc: str = "") -> Any:
    return Annotated[tp, _meta(unit, doc)]


Team = _s("team name", 16, TEAM_PATTERN)


class Message(msgspec.Struct, frozen=True, array_like=True, forbid_unknown_fields=True, gc=False):
    """Base of every message: frozen, positional on the wire, extra array items refused.

    ``gc=False``: the garbage collector does not track messages (msgspec's
    option; it makes allocating them, so decoding, cheaper).  A message holds only
    numbers, strings, enums and tuples of messages, so it cannot be part of
    a reference cycle.
    """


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


class Pose2D(Message):
    """A planar pose in the field frame."""

    x: _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    y: _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    theta: _f("rad", -4 * math.pi, 4 * math.pi, "heading, x axis = 0, counter-clockwise")


class RobotRef(Message):
    """A robot of the pitch: its team and shirt number."""

    team: Team
    number: _i(1, MAX_ROBOT_NUMBER)


class Clock(Message):
    """One simulation tick, published by the field server on ``rc/<field>/clock``.

    In lockstep mode the server waits for each live agent's command for
    ``tick`` before it advances; ``agents`` names those robots, so an agent
    knows which mates' team-world messages of this tick it must have before
    it steps on the next one (schema version 2; a version-1 clock has no
    ``agents`` and decodes with none).
    """

    tick: _i(0, MAX_TICK, "control tick number (one camera frame)")
    sim_time: _f("s", 0.0, 1e9, "simulated time since the start of the run")
    state: _doc(GameState, "-", "referee game state")
    lockstep: _doc(bool, "-", "True when the server waits for commands")
    agents: _list(RobotRef, MAX_ROBOTS, "lockstep: the robots whose commands this tick waits for, in robot order; empty in realtime") = ()


class CameraObject(Message):
    """An object seen in one camera frame (paper 1 §3.1: centroid, area, clipping).

    ``u`` grows to the right of the image and ``v`` downwards, both normalized
    to [0, 1]; ``area`` is the object's image area as a fraction of the whole
    image; ``clipped`` is True when part of the object lies outside the frame
    or behind a nearer object.  ``tag`` names which goal or beacon it is
    (for example ``goal_yellow``, ``beacon_pink_yellow``); empty for balls and
    robots.
    """

    kind: ObjectKind
    u: _f("1", 0.0, 1.0, "normalized horizontal centroid, 0 = left edge")
    v: _f("1", 0.0, 1.0, "normalized vertical centroid, 0 = top edge")
    area: _f("1", 0.0, 1.0, "fraction of the image")
    clipped: _doc(bool, "-", "part of the object is outside the frame or hidden") = False
    tag: _s("which goal or beacon; empty for balls and robots") = ""


class Perception(Message):
    """What one robot's sensors report for one camera frame.

    Published by the field server on ``rc/<field>/robot/<team>/<n>/perception``.
    ``odom_dx``, ``odom_dy`` and ``odom_dtheta`` are the robot's own (noisy,
    drifting) odometry since its previous perception, in the robot frame of
    that previous perception.  ``pose`` is a noisy self-localization estimate
    in the field frame, a stand-in for a localization module.  ``clock`` is
    the clock of the perception's own tick (schema version 3), the one the
    field server also publishes on ``rc/<field>/clock``: an agent has its
    tick's game state, mode and lockstep roster with the perception and needs
    no clock message of its own (docs/design.md "Time model").  A sender that
    does not embed it writes ``None``; a version-1 or -2 perception has none.
    """

    tick: _i(0, MAX_TICK)
    sim_time: _f("s", 0.0, 1e9)
    team: Team
    number: _i(1, MAX_ROBOT_NUMBER)
    head_pan: _f("rad", -math.pi, math.pi, "measured head pan (yaw), left positive")
    head_nod: _f("rad", -math.pi, math.pi, "measured head nod (pitch), down positive")
    odom_dx: _f("m", -10.0, 10.0)
    odom_dy: _f("m", -10.0, 10.0)
    odom_dtheta: _f("rad", -2 * math.pi, 2 * math.pi)
    pose: _doc(Pose2D, "m, rad", "noisy self-localization estimate")
    objects: _list(CameraObject, MAX_OBJECTS) = ()
    clock: _doc(Clock | None, "-", "the clock of this tick (version 3); None: not embedded") = None


class Command(Message):
    """A robot's motion command for one tick, on ``rc/<field>/robot/<team>/<n>/cmd``.

    Speeds are in the robot frame.  The field server clamps them to the robot
    model's walk limits; values beyond the codec's sanity bounds are rejected.
    ``head_pan``/``head_nod`` are joint targets, reached at the head's maximum
    speed.  ``kick`` is ``None`` for no kick.
    """

    tick: _i(0, MAX_TICK, "the clock tick this command answers")
    team: Team
    number: _i(1, MAX_ROBOT_NUMBER)
    forward: _f("m/s", -MAX_SPEED_M_S, MAX_SPEED_M_S)
    strafe: _f("m/s", -MAX_SPEED_M_S, MAX_SPEED_M_S, "left positive")
    turn: _f("rad/s", -MAX_TURN_RAD_S, MAX_TURN_RAD_S, "counter-clockwise positive")
    head_pan: _f("rad", -math.pi, math.pi)
    head_nod: _f("rad", -math.pi, math.pi)
    kick: _doc(Kick | None, "-", "None: no kick") = None


class BallEstimate(Message):
    """A ball estimate in the field frame with its position covariance."""

    x: _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    y: _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    vx: _f("m/s", -MAX_SPEED_M_S, MAX_SPEED_M_S)
    vy: _f("m/s", -MAX_SPEED_M_S, MAX_SPEED_M_S)
    cov_xx: _f("m^2", 0.0, 1e6)
    cov_xy: _f("m^2", -1e6, 1e6)
    cov_yy: _f("m^2", 0.0, 1e6)
    age: _f("s", 0.0, 1e9, "time since the ball was last seen")


class SeenRobot(Message):
    """A robot that the sender sees, in the field frame."""

    team: Team
    x: _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    y: _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)


class TeamWorld(Message):
    """One robot's world model, shared with its mates on ``rc/<field>/team/<team>/<n>/world``."""

    tick: _i(0, MAX_TICK)
    team: Team
    number: _i(1, MAX_ROBOT_NUMBER)
    pose: _doc(Pose2D, "m, rad")
    ball: _doc(BallEstimate | None, "-", "None: no ball estimate") = None
    robots: _list(SeenRobot, MAX_ROBOTS) = ()
    behaviour: _s("active behaviour id") = ""


class RobotTruth(Message):
    """Ground-truth state of one robot."""

    team: Team
    number: _i(1, MAX_ROBOT_NUMBER)
    pose: _doc(Pose2D, "m, rad")
    head_pan: _f("rad", -math.pi, math.pi)
    head_nod: _f("rad", -math.pi, math.pi)
    penalized: _doc(bool, "-") = False


class Truth(Message):
    """Ground truth of the whole pitch on ``rc/<field>/truth``.

    For recorders, monitors and experiments only: agents never read it.
    """

    tick: _i(0, MAX_TICK)
    sim_time: _f("s", 0.0, 1e9)
    robots: _list(RobotTruth, MAX_ROBOTS)
    ball_x: _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    ball_y: _f("m", -MAX_FIELD_COORD_M, MAX_FIELD_COORD_M)
    ball_vx: _f("m/s", -MAX_SPEED_M_S, MAX_SPEED_M_S)
    ball_vy: _f("m/s", -MAX_SPEED_M_S, MAX_SPEED_M_S)
    score_blue: _i(0, 10_000)
    score_red: _i(0, 10_000)
    state: GameState


RefereeKind = Literal["state", "goal", "out", "kickoff", "collision", "scenario", "timeout"]
REFEREE_KINDS = frozenset(RefereeKind.__args__)  #: every ``RefereeEvent.kind``


class RefereeEvent(Message):
    """A referee event on ``rc/<field>/referee``.

    ``kind`` is one of ``state``, ``goal``, ``out``, ``kickoff``, ``collision``,
    ``scenario``, ``timeout``; ``team`` names the team concerned (or is empty).
    """

    tick: _i(0, MAX_TICK)
    sim_time: _f("s", 0.0, 1e9)
    kind: _doc(RefereeKind, "-", "what happened")
    state: GameState
    team: _s("team concerned; empty: none", 16, TEAM_OR_EMPTY_PATTERN) = ""
    detail: _s("free text for people", MAX_DETAIL_CHARS) = ""
    score_blue: _i(0, 10_000) = 0
    score_red: _i(0, 10_000) = 0


class FeatureContribution(Message):
    """One feature's term of a retrieval distance; the terms of a retrieval sum to its distance.

    Aibo casebase: ``w_i * delta_i / sum(w)`` of the normalized Manhattan
    distance (paper 1 §3.2), 0..1.  NAO case memory: ``(w_i diff_i)^2 / d`` of
    the weighted Euclidean distance ``d`` of one adaptation level (paper 2 §4).
    """

    name: _s("feature name of the case layout")
    value: _f("1", 0.0, 1e6, "this feature's term of the retrieval distance")


class Telemetry(Message):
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

    tick: _i(0, MAX_TICK, "tick of the perception this report follows")
    sim_time: _f("s", 0.0, 1e9)
    team: Team
    number: _i(1, MAX_ROBOT_NUMBER)
    model: _s("robot model name (team_runtime/config/robots)")
    mode: _s("learn, demonstrate, play or expert")
    behaviour: _s("active behaviour id")
    module: _s("module of the last retrieval (empty: none)")
    case_id: _i(0, MAX_CASES, "retrieved case id") | None
    distance: _f("1", 0.0, 1e6, "retrieval distance (normalized Manhattan)") | None
    contributions: _list(FeatureContribution, MAX_CONTRIBUTIONS, "largest terms first")
    casebase_size: _i(0, MAX_CASES, "cases in all the robot's casebases")
    step_ms_p50: _f("ms", 0.0, 1e6, "median brain step time over the recent steps")
    pose: _doc(Pose2D, "m, rad", "the robot's own pose estimate")
    head_pan: _f("rad", -math.pi, math.pi, "measured head pan of the frame, left positive")
    head_nod: _f("rad", -math.pi, math.pi, "measured head nod of the frame, down positive")
    ball: _doc(BallEstimate | None, "-", "EKF ball estimate (None: lost)")
    objects: _list(CameraObject, MAX_OBJECTS)


#: Every top-level message, with its one-byte type code on the wire.
MESSAGE_TYPES: dict[int, type[Message]] = {
    1: Clock,
    2: Perception,
    3: Command,
    4: TeamWorld,
    5: Truth,
    6: RefereeEvent,
    7: Telemetry,
}
