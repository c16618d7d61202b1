"""The agent's brain: tracker → world model → CBR hierarchy → command (pure core).

:class:`AiboBrain` is what one Aibo agent runs each camera frame; the agent
process (:mod:`robot_agent.process`) only moves messages between the bus and
it, and the experiments drive it in-process.  Its parts, in the order they
run, with what each requires and provides (generated from their
``REQUIRES``/``PROVIDES`` by :meth:`AiboBrain.table`; ``Perception`` is each
frame's input, see :mod:`robot_agent.parts`):

=================  ================================  ========================================================  ===========
part               modes                             requires                                                  provides
=================  ================================  ========================================================  ===========
BallTracker        learn, play, demonstrate, expert  Perception                                                TrackedBall
World              learn, play, demonstrate, expert  Perception, TrackedBall                                   WorldState
SituationFeatures  learn, play                       WorldState, TrackedBall                                   Situation
Hierarchy          learn, play                       Perception, Situation                                     Decision
ActiveVision       learn, play                       Perception, Decision, TrackedBall                         HeadCommand
MotionCommand      learn, play                       Perception, Decision, HeadCommand, Situation, WorldState  Command
ExperienceLearner  learn                             Decision, Command                                         Case
ScriptedExpert     demonstrate, expert               Perception                                                Command
Recorder           demonstrate                       Perception, Command                                       DemoSample
=================  ================================  ========================================================  ===========

The tracker also takes an occlusion test (the robots seen in the frame, when
hierarchy.toml [object_permanence] is on); the world model also receives the
mates' TeamWorld messages (``receive``); the teleoperator
(:class:`~robot_agent.demonstrate.TeleopDemonstrator`, requires Perception,
TrackedBall) may replace the scripted expert.  Outside PLAYING only active
vision runs (head on the ball, no motion).

Modes: ``learn`` (autonomous, learning by own experience), ``play``
(autonomous, casebase read-only), ``demonstrate`` (the scripted expert or
the keyboard drives; cases recorded at 4 Hz, majority-voted on close),
``expert`` (the scripted expert drives, nothing recorded).
"""

from __future__ import annotations

import math
import time
from collections import Counter, deque
from pathlib import Path
from typing import Any

import msgspec

from team_runtime.geometry import angle_distance
from team_runtime.latency import percentiles_ms
from team_runtime.messages import (
    MAX_CONTRIBUTIONS,
    CameraObject,
    Command,
    FeatureContribution,
    GameState,
    Kick,
    ObjectKind,
    Perception,
    TeamWorld,
    Telemetry,
)
from team_runtime.specs import PitchSpec, RobotSpec

from .cbr import Case, MotionVector, Provenance, Solution
from .demonstrate import Recorder, ScriptedExpert
from .errors import BrainConfigError, require_spec
from .experience import ExperienceLearner
from .hierarchy import (
    Decision,
    Hierarchy,
    PredictedBallApproach,
    SituationFeatures,
    SituationParams,
    WallGuard,
    load_hierarchy_config,
)
from .parts import parts_table
from .tracking import BallTracker
from .vision import ActiveVision, HeadCommand, point_to_image, robot_from_image
from .world import World, WorldState

LATENCY_WINDOW = 100_000  #: latency samples kept for the statistics (about 55 min at 30 Hz)
PART_WINDOW = 9_000  #: per-part step times kept for ``stats()["parts_ms"]`` (the newest 5 min at 30 Hz)
ROBOT_FIT = "RobotFit"  #: ``parts_ms`` entry of the frame's one robot fit (vision.robot_from_image of each seen robot)
DEMO_BEHAVIOUR = "seek_ball"  #: the behaviour a demonstration trains unless told otherwise
MODES = ("learn", "play", "demonstrate", "expert")  #: the Aibo brain's modes (module docstring)
AUTONOMOUS = ("learn", "play")  #: the modes in which the hierarchy drives
DEMONSTRATING = ("demonstrate", "expert")  #: the modes in which a demonstrator drives


def normalize_motion(forward: float, strafe: float, turn: float, robot: RobotSpec) -> MotionVector:
    """A command in m/s and rad/s as a motion vector normalized by the walk limits (paper 1 §3.1)."""
    w = robot.walk
    tr = forward / w.forward_max if forward >= 0 else forward / w.backward_max
    return MotionVector.clipped(turn / w.turn_max, tr, strafe / w.strafe_max)


def denormalize_motion(m: MotionVector, robot: RobotSpec) -> tuple[float, float, float]:
    """(forward m/s, strafe m/s, turn rad/s) of a normalized motion vector."""
    w = robot.walk
    fwd = m.translation * (w.forward_max if m.translation >= 0 else w.backward_max)
    return fwd, m.strafe * w.strafe_max, m.rotation * w.turn_max


def _segment_meets_box(ax: float, ay: float, bx: float, by: float, x_max: float, y_half: float) -> bool:
    """Whether segment (a, b) meets the box 0 <= x <= x_max, |y| <= y_half (Liang-Barsky clipping)."""
    t0, t1 = 0.0, 1.0
    dx, dy = bx - ax, by - ay
    for p, q in ((-dx, ax), (dx, x_max - ax), (-dy, ay + y_half), (dy, y_half - ay)):
        if p == 0.0:
            if q < 0.0:
                return False  # parallel to this edge and outside it
            continue
        r = q / p
        if p < 0.0:
            t0 = max(t0, r)
        else:
            t1 = min(t1, r)
        if t0 > t1:
            return False
    return True


class MotionCommand:
    """Decision and head → Command: the emergent motion in m/s and rad/s; with no ball in the image, a turn
    (and walk) towards the world model's predicted ball, else the search's turn on the spot; the wall guard;
    and a straight kick when the behaviour shoots or passes with the ball at the feet (hierarchy.toml
    [predicted_ball], [wall_guard])."""

    REQUIRES: tuple[str, ...] = ("Perception", "Decision", "HeadCommand", "Situation", "WorldState")
    PROVIDES: tuple[str, ...] = ("Command",)

    def __init__(self, robot: RobotSpec, pitch: PitchSpec, team: str, params: SituationParams, counts: Counter,
                 approach: PredictedBallApproach | None = None, guard: WallGuard | None = None):
        self.robot, self.pitch, self.team, self.params = robot, pitch, team, params
        self.counts = counts  #: the brain's counters (search_frames, predicted_ball_frames, wall_guard_frames, kicks.*)
        self.approach = approach if approach is not None else PredictedBallApproach()
        self.guard = guard if guard is not None else WallGuard()
        self._barriers = pitch.barriers()
        #: the box ahead of the body that forward walking sweeps first (robot frame, m): x in [0, ahead], |y| <= side
        self._guard_ahead = robot.body.length / 2.0 + self.guard.clearance
        self._guard_side = robot.body.width / 2.0 + self.guard.side_clearance
        # every barrier lies at |x| >= half_length or |y| >= half_width: farther inside, none can be in the box
        reach = math.hypot(self._guard_ahead, self._guard_side)
        self._free_x, self._free_y = pitch.half_length - reach, pitch.half_width - reach

    def step(self, p: Perception, dec: Decision, head: HeadCommand, sit: dict, ws: WorldState) -> Command:
        fwd, strafe, turn = denormalize_motion(dec.motion, self.robot)
        rel = ws.ball_in_robot_frame()  # the world model's best ball, robot frame (None: no ball anywhere)
        if not any(o.active for o in dec.lower if o.module == "seek_ball"):
            to_ball = self._to_predicted_ball(rel)
            if to_ball is not None:
                fwd, strafe, turn = to_ball
                self.counts["predicted_ball_frames"] += 1
            elif head.turn is not None:
                fwd, strafe, turn = 0.0, 0.0, head.turn  # searching: turn on the spot
                self.counts["search_frames"] += 1
        if fwd > 0.0 and self.guard.enabled and self._blocked(ws, rel):
            fwd = 0.0
            if rel is not None:
                turn = self._turn_to(math.atan2(rel[1], rel[0]))
            self.counts["wall_guard_frames"] += 1
        kick = self._kick(dec, sit, ws)
        return Command(p.tick, p.team, p.number, fwd, strafe, turn, head.pan, head.nod, kick)

    def _to_predicted_ball(self, rel: tuple[float, float] | None) -> tuple[float, float, float] | None:
        """(forward m/s, strafe m/s, turn rad/s) towards a ball predicted out of the image (``rel``, robot frame), or None.

        hierarchy.toml [predicted_ball]: turn = turn_max * clip(bearing / turn_full_angle, -1, 1);
        forward = walk_fraction * forward_max when |bearing| <= walk_bearing and the ball is at
        least walk_min_distance away.  The world model's best ball: the own tracker's prediction,
        else the freshest mate's.
        """
        a = self.approach
        if rel is None or not a.enabled:
            return None
        bx, by = rel
        bearing = math.atan2(by, bx)
        walk = abs(bearing) <= a.walk_bearing and math.hypot(bx, by) >= a.walk_min_distance
        return (a.walk_fraction * self.robot.walk.forward_max if walk else 0.0), 0.0, self._turn_to(bearing)

    def _turn_to(self, bearing: float) -> float:
        """Turn rate (rad/s) towards a robot-frame bearing: turn_max * clip(bearing / turn_full_angle, -1, 1)."""
        return self.robot.walk.turn_max * min(1.0, max(-1.0, bearing / self.approach.turn_full_angle))

    def _blocked(self, ws: WorldState, rel: tuple[float, float] | None) -> bool:
        """Whether a wall or goal box (pitch barriers, by the fused pose) crosses the box just ahead of the body
        (``_guard_ahead`` forward, ``_guard_side`` to either side) while the ball (``rel``, robot frame) is not ahead."""
        pose = ws.pose
        if abs(pose.x) < self._free_x and abs(pose.y) < self._free_y:
            return False  # well inside the pitch
        if rel is not None and abs(math.atan2(rel[1], rel[0])) <= self.guard.ball_ahead:
            return False  # walking at the ball is never stopped (that left a robot facing a ball in a corner for good)
        ahead, side = self._guard_ahead, self._guard_side
        for p0, p1 in self._barriers:
            ax, ay = ws.in_robot_frame(*p0)
            bx, by = ws.in_robot_frame(*p1)
            if _segment_meets_box(ax, ay, bx, by, ahead, side):
                return True
        return False

    def _kick(self, dec: Decision, sit: dict, ws: WorldState) -> Kick | None:
        if not sit.get("have_ball"):
            return None
        prm = self.params
        if dec.behaviour == "shoot":
            gx = self.pitch.opponent_goal_x(self.team)
            gxr, gyr = ws.in_robot_frame(gx, 0.0)
            if abs(math.atan2(gyr, gxr)) <= prm.shoot_bearing:
                self.counts["kicks.shoot"] += 1
                return Kick.STRAIGHT
        elif dec.behaviour == "pass" and ws.mates:
            gx = self.pitch.opponent_goal_x(self.team)
            mate = min(ws.mates, key=lambda m: abs(gx - m.x))
            mxr, myr = ws.in_robot_frame(mate.x, mate.y)
            if abs(math.atan2(myr, mxr)) <= prm.pass_bearing:
                self.counts["kicks.pass"] += 1
                return Kick.STRAIGHT
        return None


class AiboBrain:
    """One Aibo's decision loop (see the module docstring).

    :attr:`PARTS` lists its parts in the order :meth:`step` runs them, with the
    modes they run in; :meth:`parts` gives this brain's instances.
    """

    #: (attribute, class, modes): the parts in the order they run each frame
    PARTS: tuple[tuple[str, type, tuple[str, ...]], ...] = (
        ("tracker", BallTracker, MODES),
        ("world", World, MODES),
        ("situation", SituationFeatures, AUTONOMOUS),
        ("hierarchy", Hierarchy, AUTONOMOUS),
        ("vision", ActiveVision, AUTONOMOUS),
        ("motion", MotionCommand, AUTONOMOUS),
        ("learners", ExperienceLearner, ("learn",)),
        ("demonstrator", ScriptedExpert, DEMONSTRATING),
        ("recorder", Recorder, ("demonstrate",)),
    )

    def __init__(
        self,
        robot: RobotSpec,
        pitch: PitchSpec,
        team: str,
        number: int,
        *,
        mode: str = "learn",
        casebase: str | Path | None = None,
        hierarchy: str | Path | None = None,
        demo_behaviour: str = DEMO_BEHAVIOUR,
        demonstrator: Any = None,
        adaptation: bool = True,
    ):
        require_spec(robot, RobotSpec, "robot"), require_spec(pitch, PitchSpec, "pitch")
        self.robot, self.pitch, self.team, self.number, self.mode = robot, pitch, team, number, mode
        self.config = load_hierarchy_config(hierarchy)
        self.hierarchy = Hierarchy.open(self.config, robot, casebase)
        if not adaptation:  # the closest case's motion as it is (Eq. 2 off): the Fig. 11 before/after evaluation
            for m in self.hierarchy.reactive:
                m.adaptation = False
        try:
            self._setup(robot, pitch, mode, demo_behaviour, demonstrator)
        except BaseException:
            self.hierarchy.close()
            raise

    def _setup(self, robot: RobotSpec, pitch: PitchSpec, mode: str, demo_behaviour: str, demonstrator: Any) -> None:
        self.tracker = BallTracker.for_robot(robot, ball_radius=pitch.ball_radius)
        self.vision = ActiveVision(robot, ball_radius=pitch.ball_radius)
        self.world = World(self.team, self.number, robot, vision_cfg=self.vision.cfg)  # one vision config: one robot fit
        self.permanence = self.config.permanence
        vc = self.vision.cfg
        #: half the apparent width of a seen robot across the line of sight, m (vision.robot_blob's box model)
        self._robot_half_width = vc.robot_cross_section_fraction * (robot.body.length + robot.body.width) / 4.0
        #: image area fraction of a disc of radius 1 m at 1 m (pinhole camera), for the predicted ball percept
        self._disc_area = math.pi / (4.0 * math.tan(robot.camera.hfov / 2.0) * math.tan(robot.camera.vfov / 2.0))
        self.hidden_ball = False  #: the last step predicted a ball hidden behind a robot
        self.learners: dict[str, ExperienceLearner] = {}
        self._episode_end: float | None = None  #: sim time of the newest step of this episode (learn mode)
        self._nearest_ball = math.inf  #: m, the nearest the ball estimate came this episode (learn mode)
        if mode == "learn":
            for m in self.hierarchy.reactive:
                if m.decl.learn:
                    self.learners[m.name] = ExperienceLearner(m.name, m.casebase, robot)
        self.demonstrator = demonstrator
        self.recorder = None
        self.demo_casebase = None
        self.recorded = 0
        if mode in DEMONSTRATING and demonstrator is None:
            self.demonstrator = ScriptedExpert(robot, pitch)
        if mode == "demonstrate":
            try:
                module = self.hierarchy.module(demo_behaviour)
            except KeyError:
                raise BrainConfigError(f"cannot demonstrate {demo_behaviour!r}: no such reactive module") from None
            self.demo_module = module
            self.demo_casebase = module.casebase
            self.recorder = Recorder(sink=self._record, keep=False)
        self.behaviour = "seek"
        self.counts: Counter = Counter()
        self.situation = SituationFeatures(self.config.params, pitch, self.team)
        self.motion = MotionCommand(robot, pitch, self.team, self.config.params, self.counts, self.config.predicted_ball,
                                    self.config.wall_guard)
        self.last_decision: Decision | None = None
        self.retrieval_s: deque = deque(maxlen=LATENCY_WINDOW)  #: hierarchy step wall times, s (the newest)
        #: wall time of each part's work per step, s (the newest PART_WINDOW), by part class name (PARTS),
        #: after the frame's robot fit (ROBOT_FIT) that the tracker's occlusion test and the world model share
        self.part_s: dict[str, deque] = {ROBOT_FIT: deque(maxlen=PART_WINDOW)}
        self.part_s.update((c.__name__, deque(maxlen=PART_WINDOW)) for _, c, modes in self.PARTS if mode in modes)
        if self.demonstrator is not None and type(self.demonstrator) is not ScriptedExpert:
            self.part_s[type(self.demonstrator).__name__] = self.part_s.pop(ScriptedExpert.__name__)
        self.step_s: deque = deque(maxlen=PART_WINDOW)  #: wall time of each whole step, s

    @classmethod
    def table(cls) -> str:
        """The module docstring's table of the parts, from their declarations."""
        return parts_table((c.__name__, ", ".join(m), c.REQUIRES, c.PROVIDES) for _, c, m in cls.PARTS)

    def parts(self) -> tuple[Any, ...]:
        """This brain's parts in the order :meth:`step` runs them (those of its mode)."""
        out: list[Any] = []
        for attr, _, modes in self.PARTS:
            if self.mode in modes:
                v = getattr(self, attr)
                out.extend(v.values() if isinstance(v, dict) else [v])
        return tuple(out)

    # -------------------------------------------------------------- inputs

    def receive(self, msg: TeamWorld) -> None:
        if self.world.receive(msg):
            self.counts["mate_messages"] += 1

    def end_episode(self) -> None:
        """The training episode is over: the learners judge it by the nearest the ball estimate came
        (:meth:`ExperienceLearner.episode_over`).  Nothing to judge without a step since the last one."""
        if self._episode_end is None:
            return
        for lr in self.learners.values():
            n = lr.forgotten
            lr.episode_over(self._episode_end, self._nearest_ball)
            self.counts["experience.forgotten"] += lr.forgotten - n
        self._episode_end, self._nearest_ball = None, math.inf

    def reset(self) -> None:
        """A new episode (the field server reset a scenario): the last one judged, the short-term state forgotten."""
        self.end_episode()
        self.tracker.reset()
        self.world.reset()
        self.vision.reset()  # the search side must not depend on how many ticks ran before the reset
        for lr in self.learners.values():
            lr.abandon(0.0, "reset")
        if self.demonstrator is not None and hasattr(self.demonstrator, "reset"):
            self.demonstrator.reset()
        if self.recorder is not None:
            self.recorder.restart()
        self.counts["episodes"] += 1

    def collided(self, sim_time: float) -> None:
        """A referee collision event for this robot: pending adapted cases failed, recently used own cases are forgotten."""
        self.counts["collisions"] += 1
        for lr in self.learners.values():
            n = lr.forgotten
            lr.collided(sim_time)
            if lr.forgotten > n:
                self.counts["experience.forgotten"] += lr.forgotten - n

    # -------------------------------------------------------------- the loop

    def _track(self, p: Perception, occluders: list[tuple[float, float, float]] | None = None):
        """The tracker's one per-frame path (:meth:`BallTracker.step`), with the robots seen as occluders."""
        hidden = None
        if occluders:
            def hidden(x: float, y: float) -> bool:  # a ball hidden behind a seen robot is not missed
                return self._hidden(x, y, occluders)
        bad = self.tracker.bad_percepts
        ball = self.tracker.step(p, hidden=hidden)
        if self.tracker.bad_percepts > bad:
            self.counts["bad_ball_percepts"] += 1
        return ball

    # -------------------------------------------------------------- object permanence

    def _fit_robots(self, p: Perception) -> list[tuple[CameraObject, tuple[float, float] | None]]:
        """Each seen robot's blob with its robot-frame ground position (or None): the frame's one fit,
        shared by the occlusion test and the world model."""
        out = []
        for o in p.objects:
            if o.kind is ObjectKind.MATE or o.kind is ObjectKind.RIVAL:
                out.append((o, robot_from_image(o, p.head_pan, p.head_nod, self.robot, self.vision.cfg)))
        return out

    def _occluders(self, robots: list[tuple[CameraObject, tuple[float, float] | None]]) -> list[tuple[float, float, float]]:
        """(range from the lens m, bearing rad, half angle rad) of each robot located in this frame."""
        out = []
        fwd = self.vision.camera_forward
        half = self._robot_half_width + self.pitch.ball_radius + self.permanence.occlusion_margin
        for _, xy in robots:
            if xy is None:
                continue
            d = math.hypot(xy[0] - fwd, xy[1])
            if d > 1e-6:
                out.append((d, math.atan2(xy[1], xy[0] - fwd), math.atan(half / d)))
        return out

    def _hidden(self, x: float, y: float, occluders: list[tuple[float, float, float]]) -> bool:
        fwd = self.vision.camera_forward
        d = math.hypot(x - fwd, y)
        b = math.atan2(y, x - fwd)
        return any(dr < d and angle_distance(b, br) < ha for dr, br, ha in occluders)

    def _ball_image(self, p: Perception, x: float, y: float) -> tuple[float, float] | None:
        uv = point_to_image(x, y, self.pitch.ball_radius, p.head_pan, p.head_nod, self.robot.camera, self.vision.camera_forward)
        if uv is None or not (0.0 <= uv[0] <= 1.0 and 0.0 <= uv[1] <= 1.0):
            return None
        return uv

    def _predicted_ball(self, p: Perception, ball, occluders) -> CameraObject | None:
        """The percept of a tracked ball that a nearer robot hides (hierarchy.toml [object_permanence])."""
        if ball is None or ball.lost or not occluders or any(o.kind is ObjectKind.BALL for o in p.objects):
            return None
        if not self._hidden(ball.x, ball.y, occluders):
            return None
        uv = self._ball_image(p, ball.x, ball.y)
        if uv is None:
            return None
        fwd = self.vision.camera_forward
        d2 = (ball.x - fwd) ** 2 + ball.y**2 + (self.robot.camera.height - self.pitch.ball_radius) ** 2
        area = min(1.0, self._disc_area * self.pitch.ball_radius**2 / d2)
        return CameraObject(ObjectKind.BALL, uv[0], uv[1], area, True)

    def step(self, p: Perception, state: GameState = GameState.PLAYING) -> Command:
        """One frame: the parts of this mode in order (module docstring), each part's wall time kept (:meth:`stats`)."""
        clock = time.perf_counter
        t_start = clock()
        cmd = self._step(p, state, clock, t_start)
        self.step_s.append(clock() - t_start)
        return cmd

    def _step(self, p: Perception, state: GameState, clock, t: float) -> Command:
        if p.team != self.team or p.number != self.number:
            raise ValueError(f"perception of {p.team}/{p.number} given to the brain of {self.team}/{self.number}")
        parts = self.part_s
        robots = self._fit_robots(p)
        t1 = clock()
        parts[ROBOT_FIT].append(t1 - t)
        occluders = self._occluders(robots) if self.permanence.enabled else None
        ball = self._track(p, occluders)
        t = t1
        t1 = clock()
        parts["BallTracker"].append(t1 - t)  # with the occlusion test
        ws = self.world.step(p, ball, robots=robots)
        t = clock()
        parts["World"].append(t - t1)
        est = (ball.x, ball.y) if ball is not None and not ball.lost else None
        lost = ball is None or ball.lost
        if state is not GameState.PLAYING:
            head = self.vision.step(p, ObjectKind.BALL, est, lost)
            if "ActiveVision" in parts:
                parts["ActiveVision"].append(clock() - t)
            return Command(p.tick, p.team, p.number, 0.0, 0.0, 0.0, head.pan, head.nod, None)
        if self.mode in DEMONSTRATING:
            if "TrackedBall" in getattr(self.demonstrator, "REQUIRES", ()):  # the teleoperator's head follows the tracker
                cmd = self.demonstrator.step(p, est, lost)
            else:
                cmd = self.demonstrator.step(p)
            self.behaviour = getattr(self.demonstrator, "behaviour", "demonstrate")
            t1 = clock()
            parts[type(self.demonstrator).__name__].append(t1 - t)
            if self.recorder is not None:
                self.recorder.step(p, cmd)
                parts["Recorder"].append(clock() - t1)
            return cmd
        sit = self.situation.step(ws, est)
        t1 = clock()
        parts["SituationFeatures"].append(t1 - t)
        seen = p
        hidden = self._predicted_ball(p, ball, occluders) if occluders else None
        self.hidden_ball = hidden is not None
        if hidden is not None:  # the modules see the predicted ball behind the robot that hides it
            seen = msgspec.structs.replace(p, objects=p.objects + (hidden,))
            self.counts["hidden_ball_frames"] += 1
        t0 = clock()
        dec = self.hierarchy.step(seen, sit)
        t = clock()
        self.retrieval_s.append(t - t0)
        parts["Hierarchy"].append(t - t1)  # with the predicted ball of object permanence
        self.last_decision = dec
        self.behaviour = dec.behaviour
        self.counts[f"behaviour.{dec.behaviour}"] += 1
        focus = self.vision.focus_for(dec.dominant or "seek_ball")
        head = self.vision.step(p, focus, est if focus is ObjectKind.BALL else None, lost if focus is ObjectKind.BALL else False)
        if focus is not ObjectKind.BALL and lost:
            head = self.vision.step(p, ObjectKind.BALL, est, lost)
        t1 = clock()
        parts["ActiveVision"].append(t1 - t)
        cmd = self.motion.step(p, dec, head, sit, ws)
        t = clock()
        parts["MotionCommand"].append(t - t1)
        if self.learners:
            self._episode_end = p.sim_time
            if not lost:
                self._nearest_ball = min(self._nearest_ball, math.hypot(ball.x, ball.y))
            executed = normalize_motion(cmd.forward, cmd.strafe, cmd.turn, self.robot)
            for lo in dec.lower:
                lr = self.learners.get(lo.module)
                if lr is None:
                    continue
                if not lo.active:  # its target left the view
                    n = lr.forgotten
                    lr.lost_target(p.sim_time)
                    self.counts["experience.forgotten"] += lr.forgotten - n
                    continue
                if lo.module not in dec.used_weights:  # deactivated: its output is not what the robot does
                    lr.abandon(p.sim_time, "inactive")
                    continue
                ev = lr.step(p.sim_time, lo, executed)
                if ev is not None:
                    self.counts[f"experience.{ev.reason}"] += 1
            parts["ExperienceLearner"].append(clock() - t)
        return cmd

    # -------------------------------------------------------------- demonstration

    def _record(self, sample) -> None:
        p, cmd = sample.perception, sample.command
        inst = self.demo_module.instance(p)
        motion = normalize_motion(cmd.forward, cmd.strafe, cmd.turn, self.robot)
        case = Case(self.demo_module.layout.name, inst, Solution(motion=motion), provenance=Provenance.DEMONSTRATION, timestamp=p.sim_time)
        self.demo_casebase.add(case)  # persisted at once when store-backed
        self.recorded += 1

    # -------------------------------------------------------------- outputs

    def team_world(self, tick: int) -> TeamWorld | None:
        if self.world.state is None:
            return None
        return self.world.to_team_world(tick, self.behaviour)

    def last_retrieval(self) -> tuple[str, Any]:
        """(module, RetrievalResult or None) of the newest decision: the dominant reactive module's, else the higher's."""
        dec = self.last_decision
        if dec is None:
            return "", None
        for lo in dec.lower:
            if lo.module == dec.dominant and lo.retrieval is not None:
                return lo.module, lo.retrieval
        if dec.higher.retrieval is not None:
            return dec.higher.module, dec.higher.retrieval
        return "", None

    def casebase_size(self) -> int:
        """Cases in all of this robot's casebases (a demonstration's grow as it records)."""
        return sum(len(cb) for cb in self.hierarchy.casebases.values())

    def telemetry(self, p: Perception, step_ms_p50: float) -> Telemetry:
        """The monitor report after the step on ``p``: reads the brain's state, changes nothing."""
        module, res = self.last_retrieval()
        case_id = distance = None
        contrib: tuple[FeatureContribution, ...] = ()
        if res is not None:
            case_id, distance = int(res.case_id), min(float(res.distance), 1e6)
            contrib = tuple(FeatureContribution(str(k)[:64], min(1.0, float(v))) for k, v in res.top_contributions(MAX_CONTRIBUTIONS))
        tw = self.team_world(p.tick)
        pose = tw.pose if tw is not None else p.pose
        ball = tw.ball if tw is not None else None
        return Telemetry(
            p.tick, p.sim_time, self.team, self.number, self.robot.name, self.mode, self.behaviour, module,
            case_id, distance, contrib, self.casebase_size(), max(0.0, step_ms_p50), pose, p.head_pan, p.head_nod,
            ball, p.objects,
        )

    def stats(self) -> dict[str, Any]:
        out: dict[str, Any] = {"mode": self.mode, "counts": dict(self.counts)}
        out["casebase_sizes"] = {name: len(cb) for name, cb in self.hierarchy.casebases.items()}
        out["retrievals"] = sum(getattr(m, "retrievals", 0) for m in self.hierarchy.reactive)
        if self.mode == "demonstrate":
            out["recorded"] = self.recorded
        if self.learners:
            out["retained_own_experience"] = {k: lr.retained for k, lr in self.learners.items()}
            out["forgotten_own_experience"] = {k: lr.forgotten for k, lr in self.learners.items()}
            out["candidates"] = {k: len(lr.events) for k, lr in self.learners.items()}
        if self.retrieval_s:
            lat = percentiles_ms(self.retrieval_s)
            out["hierarchy_ms_p50"], out["hierarchy_ms_p99"] = lat["p50"], lat["p99"]
        seek = next((m for m in self.hierarchy.reactive if m.name == DEMO_BEHAVIOUR), None)
        if seek is not None and seek.retrieve_s:
            lat = percentiles_ms(seek.retrieve_s)
            out["retrieval_ms_p50"], out["retrieval_ms_p99"] = lat["p50"], lat["p99"]
        if self.mode == "demonstrate" and self.demo_casebase is not None:
            out["after_vote"] = len(self.demo_casebase)
        out["parts_ms"] = self.parts_ms()
        if self.step_s:
            lat = percentiles_ms(self.step_s)
            out["step_ms"] = {"p50": lat["p50"], "p99": lat["p99"]}
        return out

    def parts_ms(self) -> dict[str, dict[str, float]]:
        """``{part: {"p50": ms, "p99": ms}}`` of each part's wall time per step (the newest PART_WINDOW
        steps it ran in; parts that have not run yet are left out).  ``RobotFit`` is the frame's one robot
        fit, shared by the tracker's occlusion test and the world model; the tracker's figure includes the
        occlusion test, the hierarchy's the predicted ball of object permanence."""
        out = {}
        for name, window in self.part_s.items():
            if window:
                lat = percentiles_ms(window)
                out[name] = {"p50": lat["p50"], "p99": lat["p99"]}
        return out

    def close(self) -> None:
        """Majority-vote a demonstration into its casebase (§4.1), then close every casebase."""
        if self.mode == "demonstrate" and self.demo_casebase is not None and self.recorded:
            res = self.demo_casebase.vote(apply=True)
            self.counts["vote_removed"] += len(res.removed_ids)
        self.hierarchy.close()
