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

A candidate is abandoned (not retained) when the module goes inactive (its
objects left the view) or when the robot collides (a referee event seen by the
brain), since either means the motion was not a good answer to the scene.
"""

from __future__ import annotations

import math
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
    etas: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class ExperienceEvent:
    """One decision about a candidate (for the agent's statistics and the demo report)."""

    module: str
    sim_time: float
    retained: bool
    eta: float
    case_id: int | None
    reason: str  #: retained, low_eta, inactive, collision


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

    @property
    def retained(self) -> int:
        return sum(1 for e in self.events if e.retained)

    def abandon(self, sim_time: float, reason: str) -> None:
        if self.pending is not None:
            c = self.pending
            eta = sum(c.etas) / len(c.etas) if c.etas else 0.0
            self.events.append(ExperienceEvent(self.module, sim_time, False, eta, None, reason))
            self.pending = None

    def step(self, sim_time: float, out: ReactiveOutput, executed: MotionVector) -> ExperienceEvent | None:
        """Feed one frame: this module's output and the motion the robot executed (normalized)."""
        event = None
        c = self.pending
        if c is not None:
            if not out.active:
                self.abandon(sim_time, "inactive")
                c = None
            else:
                terms = efficiency_of(out.instance, executed, self.layout, self.robot, self._prev_motion, self.casebase.config.efficiency)
                c.etas.append(terms.eta)
                if sim_time - c.started >= self.window_s and len(c.etas) >= self.min_frames:
                    eta = sum(c.etas) / len(c.etas)
                    case = Case(self.layout.name, c.instance, Solution(motion=c.motion), efficiency=min(1.0, max(0.0, eta)),
                                provenance=Provenance.OWN_EXPERIENCE, timestamp=sim_time)
                    d = retain(self.casebase, case, case.efficiency)
                    event = ExperienceEvent(self.module, sim_time, d.retained, d.eta, d.case_id, "retained" if d.retained else "low_eta")
                    self.events.append(event)
                    self.pending = None
        if self.pending is None and event is None and out.active:
            dist = out.retrieval.distance if out.retrieval is not None else math.inf
            if dist > self.novelty_distance and out.adaptation.adapted:
                self.pending = _Candidate(out.instance, out.motion, sim_time, dist)
        self._prev_motion = executed
        return event
