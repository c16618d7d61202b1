"""The memory-prediction module hierarchy (paper 1 §2.1–2.2, Fig. 1, Fig. 2).

Every module has the same structure (Fig. 2): an input instance, its own
casebase, retrieval, adaptation and a solution.

* A :class:`ReactiveModule` (level 0) builds its instance from the camera
  objects and head angles (its behaviour layout says which objects), retrieves
  the nearest case (2-stage, Eq. 1), adapts its motion with the potential field
  (Eq. 2) and answers a :class:`ReactiveOutput`.  It is *active* — its
  behaviour id goes upwards — when the objects it needs are in view.
* The :class:`HigherModule` (level 1, "play": dribble / pass / shoot) builds
  its instance from the active lower ids and the team world (have the ball,
  a rival pressing, a mate open, near the goal), retrieves a case whose
  solution is a behaviour id with weights for the lower modules, and sends
  those weights down.
* :class:`Hierarchy` combines the lower motion vectors by those weights into
  one emergent motion (the weighted mean over active modules).

Each module declares what it ``requires`` and ``provides`` (B-Human style);
the hierarchy is built from ``robot_agent/config/hierarchy.toml``.  Pure core:
no Zenoh, plain dataclasses.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from team_runtime import config as _config
from team_runtime.messages import Perception
from team_runtime.specs import PitchSpec, RobotSpec

from .cbr import (
    Adaptation,
    BehaviourLayout,
    CameraScene,
    Case,
    Casebase,
    InputInstance,
    MotionVector,
    Provenance,
    RetrievalResult,
    Solution,
    adapt,
    load_behaviours,
)
from .cbr.adapt import potential_field
from .schemas import HierarchyFile

LATENCY_WINDOW = 100_000  #: retrieval times kept per module (about 55 min at 30 Hz)

#: The goal role of the behaviour layouts, resolved to the field server's goal tag.
ROLES = {"opponent": "goal_opponent", "own": "goal_own"}


class HierarchyConfigError(_config.ConfigError):
    """A hierarchy file that cannot be used; names the file and the entry."""


@dataclass(frozen=True)
class ModuleDecl:
    """One module of the hierarchy file: what it is, requires and provides."""

    name: str
    level: int
    layout: BehaviourLayout
    requires: tuple[str, ...]
    provides: tuple[str, ...]
    lower: tuple[str, ...] = ()
    learn: bool = False
    manual_cases: tuple[Case, ...] = ()


@dataclass(frozen=True)
class SituationParams:
    """Thresholds of the level-1 situation features (hierarchy.toml [hierarchy])."""

    have_ball_distance: float  #: m
    have_ball_bearing: float  #: rad
    rival_near_ball: float  #: m
    mate_open: float  #: m
    near_goal: float  #: m
    shoot_bearing: float  #: rad
    pass_bearing: float  #: rad


@dataclass(frozen=True)
class ObjectPermanence:
    """A ball hidden behind a seen robot is predicted, not lost (hierarchy.toml [object_permanence])."""

    enabled: bool = False
    occlusion_margin: float = 0.05  #: m, added to the robot's half width and the ball radius


@dataclass(frozen=True)
class PredictedBallApproach:
    """The body turns (and walks) to a ball that is predicted but not in the image (hierarchy.toml [predicted_ball]).

    Angles in rad, distances in m, speeds as fractions of the walk's limits.
    """

    enabled: bool = False
    turn_full_angle: float = math.radians(60.0)  #: a ball this far off the body axis turns at the full rate
    walk_bearing: float = math.radians(30.0)  #: walk towards the ball only when it is within this bearing
    walk_min_distance: float = 0.6  #: ... and at least this far away
    walk_fraction: float = 0.6  #: of the walk's forward_max


@dataclass(frozen=True)
class WallGuard:
    """Forward walking stops at a wall or goal box ahead, and the body turns to the ball (hierarchy.toml [wall_guard]).

    Distances in m, angles in rad.
    """

    enabled: bool = False
    clearance: float = 0.06  #: a barrier this close ahead of the body's front stops the walk
    side_clearance: float = 0.0  #: ... if it lies within the body's half width plus this to either side
    ball_ahead: float = math.radians(30.0)  #: ... unless the ball lies within this bearing of the body axis


@dataclass(frozen=True)
class HierarchyConfig:
    name: str
    params: SituationParams
    modules: tuple[ModuleDecl, ...]
    source: str
    permanence: ObjectPermanence = ObjectPermanence()
    predicted_ball: PredictedBallApproach = PredictedBallApproach()
    wall_guard: WallGuard = WallGuard()

    @property
    def reactive(self) -> tuple[ModuleDecl, ...]:
        return tuple(m for m in self.modules if m.level == 0)

    @property
    def higher(self) -> ModuleDecl:
        return next(m for m in self.modules if m.level == 1)


def load_hierarchy_config(path: str | Path | None = None) -> HierarchyConfig:
    """Read and check a hierarchy file (the shipped Aibo hierarchy by default).

    Ranges and the module graph are :class:`~robot_agent.schemas.HierarchyFile`'s;
    here each module's behaviour is resolved against ``behaviours.toml``.
    """
    res: Any = resources.files("robot_agent") / "config" / "hierarchy.toml" if path is None else Path(path)
    source = str(res)
    f = _config.load(res, HierarchyFile, name=source, error=HierarchyConfigError)
    h = f.hierarchy
    params = SituationParams(
        h.have_ball_distance_m, math.radians(h.have_ball_bearing_deg), h.rival_near_ball_m,
        h.mate_open_m, h.near_goal_m, math.radians(h.shoot_bearing_deg), math.radians(h.pass_bearing_deg),
    )
    shipped = load_behaviours()
    mods: list[ModuleDecl] = []
    for i, m in enumerate(f.module):
        where = f"{source}: [module #{i + 1}]"
        b = m.behaviour if m.behaviour is not None else m.name
        if m.layout is not None:
            try:
                layout = BehaviourLayout.from_file(b, m.layout)
            except ValueError as exc:
                raise HierarchyConfigError(f"{where} ({m.name}): {exc}") from None
        elif b not in shipped:
            raise HierarchyConfigError(f"{where}.behaviour = {b!r}: not defined; known: {', '.join(sorted(shipped))}")
        else:
            layout = shipped[b]
        if m.level == 0 and layout.output != "motion":
            raise HierarchyConfigError(f"{where} ({m.name}): a reactive module's behaviour must output motion")
        if m.level == 1 and layout.output != "behaviour":
            raise HierarchyConfigError(f"{where} ({m.name}): a higher module's behaviour must output behaviour ids")
        cases = []
        for j, c in enumerate(m.case):
            try:
                inst = InputInstance(scalars=tuple({**{s: 0.0 for s in layout.scalars}, **c.when}.items()))
                cases.append(Case(layout.name, inst, Solution.activate(c.behaviour, c.weights), provenance=Provenance.MANUAL))
            except ValueError as exc:
                raise HierarchyConfigError(f"{where} ({m.name}) case #{j + 1}: {exc}") from None
        mods.append(ModuleDecl(m.name, m.level, layout, tuple(m.requires), tuple(m.provides),
                               tuple(m.lower), m.learn, tuple(cases)))
    op, pb = f.object_permanence, f.predicted_ball
    approach = PredictedBallApproach(pb.enabled, math.radians(pb.turn_full_angle_deg), math.radians(pb.walk_bearing_deg),
                                     pb.walk_min_distance_m, pb.walk_fraction)
    wg = f.wall_guard
    guard = WallGuard(wg.enabled, wg.clearance_m, wg.side_clearance_m, math.radians(wg.ball_ahead_deg))
    return HierarchyConfig(h.name, params, tuple(mods), source, ObjectPermanence(op.enabled, op.occlusion_margin_m), approach, guard)


# ------------------------------------------------------------------ representations


@dataclass(frozen=True)
class ReactiveOutput:
    """What a reactive module provides for one frame."""

    module: str
    active: bool  #: its objects are in view: its behaviour id goes upwards
    instance: InputInstance
    retrieval: RetrievalResult | None  #: None when the casebase is empty
    adaptation: Adaptation
    motion: MotionVector  #: the adapted solution (Eq. 2)


@dataclass(frozen=True)
class HigherOutput:
    """What the higher module provides: a behaviour id and weights for the lower modules."""

    module: str
    behaviour: str
    weights: Mapping[str, float]
    instance: InputInstance
    retrieval: RetrievalResult | None


@dataclass(frozen=True)
class Decision:
    """The hierarchy's answer for one frame."""

    motion: MotionVector  #: emergent motion, normalized by the walk limits
    behaviour: str  #: the higher module's behaviour id (seek, search, dribble, pass, shoot)
    dominant: str  #: the active lower module with the largest weight ("" if none)
    lower: tuple[ReactiveOutput, ...]
    higher: HigherOutput
    used_weights: Mapping[str, float] = field(default_factory=dict)  #: weights of the active modules


# ------------------------------------------------------------------ modules


_IDLE = Adaptation(MotionVector(), 0.0, MotionVector(), MotionVector())  #: the output of a module that is not active


class ReactiveModule:
    """Level 0 (Fig. 2): camera instance → retrieval → Eq. 2 adaptation → motion.

    ``REQUIRES``/``PROVIDES`` name the representations of the agent's parts;
    the lower-case ``requires``/``provides`` are this module's declaration in
    hierarchy.toml (the objects it needs in view, the behaviour it provides).
    """

    REQUIRES: tuple[str, ...] = ("Perception",)
    PROVIDES: tuple[str, ...] = ("ReactiveOutput",)

    requires: tuple[str, ...]
    provides: tuple[str, ...]

    def __init__(self, decl: ModuleDecl, casebase: Casebase, robot: RobotSpec):
        self.decl, self.casebase, self.robot = decl, casebase, robot
        self.layout = decl.layout
        self.requires, self.provides = decl.requires, decl.provides
        self.name = decl.name
        target = self.layout.target
        #: the slots whose object makes the module active: its target's (by slot name or kind), else any slot
        self._active_slots: frozenset[str] | None = None if target is None else frozenset(
            s.name for s in self.layout.slots if s.name == target or s.kind == target)
        #: the object kinds those slots hold: with none of them in the frame the module cannot be active
        self._active_kinds: tuple[str, ...] = tuple(dict.fromkeys(
            s.kind for s in self.layout.slots if self._active_slots is None or s.name in self._active_slots))
        self.retrieve_s: deque = deque(maxlen=LATENCY_WINDOW)  #: wall time of each retrieval, s (the newest, for latency reports)
        self.retrievals = 0  #: retrievals so far (all of them, unlike the bounded latency window)
        #: Eq. 2 on (default); off, the module answers the closest case's motion unchanged (paper 1 §4.2 Fig. 11:
        #: "the closest case in the CBR was to try to reach the ball in a straight way")
        self.adaptation = True

    def instance(self, p: Perception, scene: CameraScene | None = None) -> InputInstance:
        """This module's input instance of the frame (a view of ``scene``, the frame's :class:`CameraScene`, when given)."""
        if scene is None:
            scene = CameraScene.of(p.objects, p.head_pan, p.head_nod, self.robot.head)
        return self.layout.instance_from_scene(scene, ROLES)

    def _inactive(self, inst: InputInstance) -> ReactiveOutput:
        return ReactiveOutput(self.name, False, inst, None, _IDLE, _IDLE.motion)

    def step(self, p: Perception, scene: CameraScene | None = None) -> ReactiveOutput:
        if scene is None:
            scene = CameraScene.of(p.objects, p.head_pan, p.head_nod, self.robot.head)
        by_kind = scene.by_kind
        if not any(by_kind.get(k) for k in self._active_kinds):
            # nothing of the kinds that make it active is in the frame: inactive without building its instance
            # (an inactive module's output carries an instance of no objects; nothing reads it)
            return self._inactive(InputInstance.unchecked((), scene.pan, scene.nod))
        inst = self.instance(p, scene)
        wanted = self._active_slots
        active = bool(inst.objects) if wanted is None else any(slot in wanted for slot, _ in inst.objects)
        if not active:  # nothing of its own in view: it does not vote (combine), so nothing to retrieve or adapt
            return self._inactive(inst)
        if len(self.casebase):
            t0 = time.perf_counter()
            res = self.casebase.retrieve(inst)
            self.retrieve_s.append(time.perf_counter() - t0)
            self.retrievals += 1
        else:
            res = None
        if res is not None and (not self.adaptation or (self.casebase.config.adapt.reuse_own_unadapted
                                                        and res.case.provenance is Provenance.OWN_EXPERIENCE)):
            m = res.solution.motion
            ad = Adaptation(m, 0.0, m, MotionVector())
        elif res is not None:
            ad = adapt(res.solution.motion, res.distance, inst, self.layout, self.robot, self.casebase.config.adapt)
        else:  # nothing learnt yet: the potential field alone (w_PF = 1)
            pf = potential_field(inst, self.layout, self.robot, self.casebase.config.adapt)
            ad = Adaptation(pf, 1.0, MotionVector(), pf)
        return ReactiveOutput(self.name, active, inst, res, ad, ad.motion)


class HigherModule:
    """Level 1 (Fig. 1): lower ids + team world → behaviour id and weights for the lower modules."""

    REQUIRES: tuple[str, ...] = ("ReactiveOutput", "Situation")
    PROVIDES: tuple[str, ...] = ("HigherOutput",)

    def __init__(self, decl: ModuleDecl, casebase: Casebase):
        self.decl, self.casebase = decl, casebase
        self.layout = decl.layout
        self.requires, self.provides = decl.requires, decl.provides
        self.name = decl.name
        if decl.manual_cases:
            casebase.seed(decl.manual_cases)  # one transaction: none or all, never a part
        #: the last retrieval, (casebase revision, scalars, result): the situation repeats frame after frame,
        #: and the same instance against the same cases retrieves the same case
        self._last: tuple[int, tuple, RetrievalResult | None] | None = None
        #: module -> its "active_<module>" scalar (only the modules the layout has such a scalar for)
        self._active_names = {n[len("active_"):]: n for n in self.layout.scalars if n.startswith("active_")}

    def step(self, lower: tuple[ReactiveOutput, ...], situation: Mapping[str, float]) -> HigherOutput:
        scalars = dict.fromkeys(self.layout.scalars, 0.0)
        names = self._active_names
        for o in lower:
            key = names.get(o.module)
            if key is not None:
                scalars[key] = 1.0 if o.active else 0.0
        for k, v in situation.items():
            if k in scalars:
                scalars[k] = min(1.0, max(0.0, float(v)))
        key = tuple(sorted(scalars.items()))
        inst = InputInstance.unchecked((), 0.5, 0.5, key)  # each value clipped to [0, 1] above
        last, rev = self._last, self.casebase.revision
        if last is not None and last[0] == rev and last[1] == key:
            res = last[2]
        else:
            res = self.casebase.retrieve(inst) if len(self.casebase) else None
            self._last = (rev, key, res)
        if res is None:
            return HigherOutput(self.name, "default", {o.module: 1.0 for o in lower}, inst, None)
        sol = res.solution
        return HigherOutput(self.name, sol.behaviour, dict(sol.weights), inst, res)


class Hierarchy:
    """Reactive modules below, one higher module above, weighted combination (§2.2).

    Its parts, in the order :meth:`step` runs them: the reactive modules, the
    higher module, then :func:`combine` (ReactiveOutput, HigherOutput → Decision).
    """

    REQUIRES: tuple[str, ...] = ("Perception", "Situation")
    PROVIDES: tuple[str, ...] = ("Decision",)

    def __init__(self, config: HierarchyConfig, casebases: Mapping[str, Casebase], robot: RobotSpec):
        self.config = config
        self.robot = robot
        missing = [m.name for m in config.modules if m.name not in casebases]
        if missing:
            raise HierarchyConfigError(f"no casebase for module(s) {', '.join(missing)}")
        self.reactive = tuple(ReactiveModule(d, casebases[d.name], robot) for d in config.reactive)
        self.higher = HigherModule(config.higher, casebases[config.higher.name])
        self.casebases = dict(casebases)

    @classmethod
    def open(cls, config: HierarchyConfig, robot: RobotSpec, path: str | Path | None = None) -> "Hierarchy":
        """Open every module's casebase in one SQLite file (or in memory when ``path`` is None)."""
        cbs: dict[str, Casebase] = {}
        try:
            for d in config.modules:
                cbs[d.name] = Casebase.open(path, d.layout) if path is not None else Casebase(d.layout)
        except BaseException:
            for cb in cbs.values():
                cb.close()
            raise
        return cls(config, cbs, robot)

    def module(self, name: str) -> ReactiveModule:
        for m in self.reactive:
            if m.name == name:
                return m
        raise KeyError(f"no reactive module {name!r}")

    def parts(self) -> tuple[Any, ...]:
        """The modules in the order :meth:`step` runs them."""
        return (*self.reactive, self.higher)

    def step(self, p: Perception, situation: Mapping[str, float]) -> Decision:
        scene = CameraScene.of(p.objects, p.head_pan, p.head_nod, self.robot.head)  # one per frame, for every module
        lower = tuple(m.step(p, scene) for m in self.reactive)
        hi = self.higher.step(lower, situation)
        return combine(lower, hi)

    def close(self) -> None:
        for cb in self.casebases.values():
            cb.close()


def combine(lower: tuple[ReactiveOutput, ...], higher: HigherOutput) -> Decision:
    """The emergent motion: the weighted mean of the active lower motions (§2.2).

    A module the higher level weights 0 is deactivated; an inactive module
    (its objects are not in view) does not vote.  With no active weighted
    module the motion is null (the agent then searches).
    """
    weights = higher.weights
    used = {o.module: w for o in lower if o.active and (w := float(weights.get(o.module, 0.0))) > 0.0}
    total = sum(used.values())
    if total <= 0.0:
        return Decision(MotionVector(), higher.behaviour, "", lower, higher, {})
    a0 = a1 = a2 = 0.0
    for o in lower:
        w = used.get(o.module, 0.0)
        if w:
            c0, c1, c2 = o.motion.as_tuple()
            a0 += w * c0
            a1 += w * c1
            a2 += w * c2
    motion = MotionVector.clipped(a0 / total, a1 / total, a2 / total)
    dominant = max(used, key=lambda k: (used[k], k))
    return Decision(motion, higher.behaviour, dominant, lower, higher, used)


# ------------------------------------------------------------------ situation


class SituationFeatures:
    """The level-1 situation of each frame (:func:`situation`) from the world model and the tracker's ball."""

    REQUIRES: tuple[str, ...] = ("WorldState", "TrackedBall")
    PROVIDES: tuple[str, ...] = ("Situation",)

    def __init__(self, params: SituationParams, pitch: PitchSpec, team: str):
        self.params, self.pitch, self.team = params, pitch, team

    def step(self, ws: Any, ball_robot: tuple[float, float] | None) -> dict[str, float]:
        """``ws`` a :class:`~robot_agent.world.WorldState`; ``ball_robot`` the tracked ball (robot frame, m) or None when lost."""
        mates = [(m.x, m.y) for m in ws.mates]
        rivals = [(r.x, r.y) for r in ws.rivals]
        ball_field = (ws.ball.x, ws.ball.y) if ws.ball is not None else None
        return situation(self.params, self.pitch, self.team, ws.pose, ball_robot, ball_field, mates, rivals)


def situation(
    params: SituationParams,
    pitch: PitchSpec,
    team: str,
    pose: Any,
    ball_robot: tuple[float, float] | None,
    ball_field: tuple[float, float] | None,
    mates: list[tuple[float, float]],
    rivals: list[tuple[float, float]],
) -> dict[str, float]:
    """The level-1 situation features (each 0 or 1) from the world model.

    ``pose`` the own field pose (x, y, theta); ``ball_robot`` the ball in the
    robot frame (m), ``ball_field`` in the field frame; ``mates``/``rivals``
    field positions (m).
    """
    out = {"have_ball": 0.0, "rival_near_ball": 0.0, "mate_open": 0.0, "near_goal": 0.0}
    if ball_robot is not None:
        d = math.hypot(*ball_robot)
        b = abs(math.atan2(ball_robot[1], ball_robot[0]))
        out["have_ball"] = 1.0 if d <= params.have_ball_distance and b <= params.have_ball_bearing else 0.0
    if ball_field is not None:
        bx, by = ball_field
        if any(math.hypot(rx - bx, ry - by) <= params.rival_near_ball for rx, ry in rivals):
            out["rival_near_ball"] = 1.0
        gx = pitch.opponent_goal_x(team)
        if math.hypot(gx - bx, by) <= params.near_goal:
            out["near_goal"] = 1.0
    for mx, my in mates:
        if all(math.hypot(rx - mx, ry - my) > params.mate_open for rx, ry in rivals):
            out["mate_open"] = 1.0
            break
    return out
