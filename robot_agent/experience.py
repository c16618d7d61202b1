"""Learning by own experience (paper 1 §3.3, Fig. 11).

In autonomous mode, when a reactive module's retrieved case is not similar
enough to the scene (retrieval distance above ``novelty_distance``, or an
empty casebase), its output is the Eq. 2 adaptation of the case towards the
potential field.  That adapted (instance, motion) pair becomes a *candidate*;
its efficiency η (Eq. 3–4) is evaluated on each of the following frames
while the candidate's motion is what the robot does, over ``window_s`` of
simulated time; the mean η decides: above the retain threshold the case is
added to the module's casebase — persisted at once when the casebase is
store-backed (:func:`robot_agent.cbr.retain`).

Three steps where the paper is silent (our design; ``cbr.toml`` ``[retain]``,
measured in ``docs/papers.md`` (Fig. 11)):

* **relative judgment**: on the same frames the learner also evaluates η of
  the retrieved case's own, unadapted motion.  The candidate is retained only
  when its η also beats that by ``improvement_margin`` (reason ``no_gain``
  otherwise): an adaptation that changes nothing, or is worse than the case
  it adapts, is not new knowledge.
* **credit assignment** (a revise step of its own): the learner remembers
  which own-experience cases it retrieved while its module drove the robot.
  When the robot collides, every own-experience case retrieved within
  ``blame_window_s`` before the collision is forgotten —
  :meth:`robot_agent.cbr.Casebase.forget` deletes it and logs the reason in
  the casebase's revision log (``team-runtime casebase show`` lists it) —
  and an :class:`ExperienceEvent` with reason ``forgotten`` is recorded.
  With ``blame_target_lost`` the same holds when the module's target left
  the view while the module drove (the other failure that abandons a
  candidate).
* **credit assignment over an episode** (``blame_failed_episode``): a
  retained case is judged over ``window_s``, but what its motion leads to
  shows only later (a detour that, continued, loses the ball beside the
  rival).  The brain tells the learner when a training episode ends
  (:meth:`ExperienceLearner.episode_over`, with the nearest its ball
  estimate came); when that never came within ``target_reached_m``, every
  own-experience case that drove the robot in the episode (retrieved while
  its module's output was part of the motion, or retained in it) is
  forgotten in the same way, whichever module it belongs to: the episode's
  outcome judges the combined behaviour that every module served.
  Demonstrated cases are never blamed: the demonstration is the teacher.

A candidate is abandoned (not retained) when the module goes inactive (its
objects left the view) or when the robot collides (a referee event seen by the
brain), since either means the motion was not a good answer to the scene.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from team_runtime.specs import RobotSpec

from .cbr import Case, Casebase, InputInstance, MotionVector, Provenance, Solution, efficiency_of, retain
from .hierarchy import ReactiveOutput

NOVELTY_DISTANCE = 0.03  #: retrieval distance above which a scene is "not similar enough" (paper §4.2's 0.03 level)
WINDOW_S = 0.75  #: simulated seconds over which a candidate's η is averaged (3 decisions at 4 Hz)
MIN_FRAMES = 5  #: frames of evaluation needed before a decision


@dataclass
class _Candidate:
    instance: InputInstance
    motion: MotionVector
    started: float
    distance: float
    case_motion: MotionVector | None = None  #: the retrieved case's unadapted motion (None: empty casebase)
    etas: list[float] = field(default_factory=list)
    case_etas: list[float] = field(default_factory=list)  #: η of case_motion on the same frames


@dataclass(frozen=True)
class ExperienceEvent:
    """One decision about a candidate (for the agent's statistics and the demo report)."""

    module: str
    sim_time: float
    retained: bool
    eta: float
    case_id: int | None
    reason: str  #: retained, low_eta, no_gain, inactive, collision, reset, forgotten
    case_eta: float | None = None  #: η of the retrieved case's own motion on the same frames (judged candidates)
    failure: str | None = None  #: what made a forgotten case fail: collision, target_lost or episode


class ExperienceLearner:
    """Per reactive module: candidates from novel scenes, η over the following frames, retain.

    Requires the module's output in the frame's :class:`Decision` and the
    motion the robot executed (the :class:`Command`); provides retained cases
    (its module's casebase) and :class:`ExperienceEvent` records.
    """

    REQUIRES: tuple[str, ...] = ("Decision", "Command")
    PROVIDES: tuple[str, ...] = ("Case",)

    def __init__(self, module: str, casebase: Casebase, robot: RobotSpec, *, novelty_distance: float = NOVELTY_DISTANCE,
                 window_s: float = WINDOW_S, min_frames: int = MIN_FRAMES):
        if not (novelty_distance >= 0 and window_s > 0 and min_frames >= 1):
            raise ValueError("novelty_distance >= 0, window_s > 0 and min_frames >= 1 are required")
        self.module, self.casebase, self.robot = module, casebase, robot
        self.layout = casebase.layout
        self.novelty_distance, self.window_s, self.min_frames = novelty_distance, window_s, min_frames
        self.pending: _Candidate | None = None
        self.events: list[ExperienceEvent] = []
        self._prev_motion: MotionVector | None = None
        cfg = casebase.config
        self.margin, self.blame_window = cfg.improvement_margin, cfg.blame_window
        self.blame_target_lost = cfg.blame_target_lost
        #: own-experience cases of the casebase (the only ones credit assignment may forget)
        self.own_ids: set[int] = {c.id for c in casebase if c.provenance is Provenance.OWN_EXPERIENCE and c.id is not None}
        self._recent: deque[tuple[float, int]] = deque()  #: (sim time, case id) of own cases retrieved lately
        #: whether an episode that never reached the ball forgets the own cases that drove the robot in it
        self.judges_episodes = cfg.blame_failed_episode
        self.target_reached = cfg.target_reached
        self._episode: dict[int, float] = {}  #: own case id -> when it was last retrieved or retained this episode

    @property
    def retained(self) -> int:
        return sum(1 for e in self.events if e.retained)

    @property
    def forgotten(self) -> int:
        return sum(1 for e in self.events if e.reason == "forgotten")

    def collided(self, sim_time: float) -> list[int]:
        """The robot collided: abandon the candidate, forget the own cases retrieved within the blame window."""
        self.abandon(sim_time, "collision")
        return self._blame(sim_time, "a collision", "collision")

    def lost_target(self, sim_time: float) -> list[int]:
        """The module's target left the view while it drove: forget the own cases retrieved within the window."""
        self.abandon(sim_time, "inactive")
        return self._blame(sim_time, "the target left the view", "target_lost") if self.blame_target_lost else []

    def episode_over(self, sim_time: float, nearest_ball: float) -> list[int]:
        """A training episode ended at ``sim_time``; its ball estimate came ``nearest_ball`` m close at best.

        When that is farther than ``target_reached_m`` (the ball never
        reached), the own cases retrieved or retained in the episode are
        forgotten (when :attr:`judges_episodes`).  Returns the
        forgotten ids.
        """
        used, self._episode = self._episode, {}
        self.abandon(sim_time, "reset")
        if not self.judges_episodes or nearest_ball <= self.target_reached:
            return []
        what = f"an episode that never reached the ball (nearest estimate {nearest_ball:.2f} m, reached: {self.target_reached:g} m)"

        def why(t: float) -> str:
            return f"own-experience case last used at t = {t:.2f} s in {what}, ended at t = {sim_time:.2f} s"

        return self._forget(used, sim_time, what, "episode", why)

    def _blame(self, sim_time: float, what: str, failure: str) -> list[int]:
        blamed: dict[int, float] = {}
        for t, cid in self._recent:
            if 0.0 <= sim_time - t <= self.blame_window:
                blamed[cid] = t  # the latest retrieval of each case
        self._recent.clear()

        def why(t: float) -> str:
            return (f"own-experience case retrieved {sim_time - t:.2f} s before {what} at t = {sim_time:.2f} s "
                    f"(blame window {self.blame_window:g} s)")

        return self._forget(blamed, sim_time, what, failure, why)

    def _forget(self, blamed: dict[int, float], sim_time: float, what: str, failure: str, why: Callable[[float], str]) -> list[int]:
        """Forget the own cases of ``blamed`` (case id -> when last used); ``why(t)`` is each one's logged reason."""
        out = []
        for cid, t in sorted(blamed.items()):
            if cid not in self.own_ids:
                continue
            reason = why(t)
            case = self.casebase.forget(cid, reason, sim_time=sim_time, detail={"retrieved_at": t, "failure_at": sim_time, "failure": what})
            self.own_ids.discard(cid)
            out.append(cid)
            self.events.append(ExperienceEvent(self.module, sim_time, False, case.efficiency or 0.0, cid, "forgotten", failure=failure))
        return out

    def abandon(self, sim_time: float, reason: str) -> None:
        if self.pending is not None:
            c = self.pending
            eta = sum(c.etas) / len(c.etas) if c.etas else 0.0
            self.events.append(ExperienceEvent(self.module, sim_time, False, eta, None, reason))
            self.pending = None

    def step(self, sim_time: float, out: ReactiveOutput, executed: MotionVector) -> ExperienceEvent | None:
        """Feed one frame: this module's output and the motion the robot executed (normalized)."""
        event = None
        if out.active and out.retrieval is not None and int(out.retrieval.case_id) in self.own_ids:
            self._recent.append((sim_time, int(out.retrieval.case_id)))
            self._episode[int(out.retrieval.case_id)] = sim_time
        while self._recent and sim_time - self._recent[0][0] > self.blame_window:
            self._recent.popleft()
        if not out.active:
            self.lost_target(sim_time)
        c = self.pending
        if c is not None:
            ecfg = self.casebase.config.efficiency
            c.etas.append(efficiency_of(out.instance, executed, self.layout, self.robot, self._prev_motion, ecfg).eta)
            if c.case_motion is not None:
                c.case_etas.append(efficiency_of(out.instance, c.case_motion, self.layout, self.robot, self._prev_motion, ecfg).eta)
            if sim_time - c.started >= self.window_s and len(c.etas) >= self.min_frames:
                event = self._judge(c, sim_time)
                self.events.append(event)
                self.pending = None
        if self.pending is None and event is None and out.active:
            dist = out.retrieval.distance if out.retrieval is not None else math.inf
            if dist > self.novelty_distance and out.adaptation.adapted:
                case_motion = out.adaptation.case_motion if out.retrieval is not None else None
                self.pending = _Candidate(out.instance, out.motion, sim_time, dist, case_motion)
        self._prev_motion = executed
        return event

    def _judge(self, c: _Candidate, sim_time: float) -> ExperienceEvent:
        """Retain when η passes the threshold and beats the retrieved case's own η by the margin."""
        eta = min(1.0, max(0.0, sum(c.etas) / len(c.etas)))
        base = sum(c.case_etas) / len(c.case_etas) if c.case_etas else None
        if base is not None and eta <= base + self.margin:
            return ExperienceEvent(self.module, sim_time, False, eta, None, "no_gain", base)
        case = Case(self.layout.name, c.instance, Solution(motion=c.motion), efficiency=eta,
                    provenance=Provenance.OWN_EXPERIENCE, timestamp=sim_time)
        d = retain(self.casebase, case, eta)
        if d.retained and d.case_id is not None:
            self.own_ids.add(d.case_id)
            self._episode[d.case_id] = sim_time
        return ExperienceEvent(self.module, sim_time, d.retained, d.eta, d.case_id, "retained" if d.retained else "low_eta", base)
