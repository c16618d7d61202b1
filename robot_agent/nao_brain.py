"""The NAO agent's brain: the same process shape as the Aibo's, paper 2's controller inside.

:class:`NaoBrain` adapts :class:`robot_agent.nao.controller.NaoController`
(EKF ball tracker → hierarchical CBR-neural adaptation Role / Skill /
Behaviors / Primitives → command) to the interface the agent process drives:
``step``, ``receive``, ``team_world``, ``reset``, ``collided``, ``stats``,
``close``.  ``--casebase`` names the NAO case memory file (JSON, with the MLP
weights beside it); without it the shipped memory is used.  torch is imported
only when that memory carries MLP weights.

After each step :meth:`NaoBrain.telemetry` builds the monitor's report
(:class:`~team_runtime.messages.Telemetry`): the behaviour string is the
adapted path ``role/skill/behavior/primitive`` of the last decision (the
controller's own behaviour while it searches the ball), the retrieval is
the deepest adaptation level that applied (``module`` = the level name; case
index, weighted Euclidean distance and per-feature terms from the case
memory's :class:`~robot_agent.cbr.protocol.Retriever` record, paper 2 §4),
the ball is the EKF estimate with its covariance.

Its parts, in the order they run each frame (generated from their
``REQUIRES``/``PROVIDES`` by :meth:`NaoBrain.table`; see
:mod:`robot_agent.parts`); the controller runs its own tracker first:

=============  ===========  =======================  ===========
part           modes        requires                 provides
=============  ===========  =======================  ===========
BallTracker    play, learn  Perception               TrackedBall
NaoController  play, learn  Perception, TrackedBall  Command
=============  ===========  =======================  ===========
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

from team_runtime.messages import (
    MAX_CONTRIBUTIONS,
    MAX_NAME_CHARS,
    Command,
    FeatureContribution,
    GameState,
    Perception,
    TeamWorld,
    Telemetry,
)
from team_runtime.specs import PitchSpec, RobotSpec

from .cbr.protocol import Retrieval
from .errors import BrainConfigError, require_spec
from .parts import declaration, parts_table

NAO_MODES = ("play", "learn")  #: paper 2 adapts online but does not retain cases: both modes play


class NaoBrain:
    def __init__(self, robot: RobotSpec, pitch: PitchSpec, team: str, number: int, *, casebase: str | Path | None = None,
                 seed: int = 0, mode: str = "play", adaptation: str | None = None):
        from .nao.config import NaoConfigError
        from .nao.controller import NaoController

        require_spec(robot, RobotSpec, "robot"), require_spec(pitch, PitchSpec, "pitch")
        if mode not in NAO_MODES:
            raise BrainConfigError(f"the NAO agent plays paper 2's controller: --mode must be one of {', '.join(NAO_MODES)}, got {mode!r}")
        if casebase is not None and not Path(casebase).is_file():
            raise BrainConfigError(f"NAO case memory {casebase} does not exist (build one with 'team-runtime experiment nao-adaptation')")
        def build() -> NaoController:
            return NaoController(robot, pitch, team, number, casebase, seed, adaptation=adaptation)

        try:
            self.controller = build()
        except (NaoConfigError, ValueError, OSError) as exc:
            raise BrainConfigError(f"NAO controller: {exc}") from None
        self._build = build
        self.robot = robot
        self.team, self.number, self.mode = team, number, mode
        self.counts: Counter = Counter()
        self._pose = None

    def parts(self) -> tuple[Any, ...]:
        """The parts in the order they run each frame: the controller's ball tracker, then the controller."""
        return (self.controller.tracker, self.controller)

    def table(self) -> str:
        """The module docstring's table of the parts, from their declarations."""
        return parts_table((type(p).__name__, ", ".join(NAO_MODES), *declaration(p)) for p in self.parts())

    def step(self, p: Perception, state: GameState = GameState.PLAYING) -> Command:
        self._pose = p.pose
        if state is not GameState.PLAYING:
            return Command(p.tick, p.team, p.number, 0.0, 0.0, 0.0, p.head_pan, p.head_nod, None)
        cmd = self.controller.step(p)
        self.counts[f"behaviour.{self.controller.behaviour}"] += 1
        if cmd.kick is not None:
            self.counts[f"kick.{cmd.kick.value}"] += 1
        return cmd

    def receive(self, msg: TeamWorld) -> None:
        self.counts["mate_messages"] += 1

    def reset(self) -> None:
        """A new episode: a fresh controller (tracker, goalie estimate, timers) on the same memory file."""
        self.controller = self._build()
        self.counts["episodes"] += 1

    def collided(self, sim_time: float) -> None:
        self.counts["collisions"] += 1

    def team_world(self, tick: int) -> TeamWorld | None:
        if self._pose is None:
            return None
        return TeamWorld(tick=tick, team=self.team, number=self.number, pose=self._pose, ball=self.controller.ball_estimate(),
                         behaviour=self.controller.behaviour)

    def last_retrieval(self) -> tuple[str, Retrieval | None]:
        """(level, Retrieval) of the deepest adaptation level that applied in the last decision; ("", None) when none."""
        c = self.controller
        d, s = c.last_decision, c.last_situation
        if d is None or s is None:
            return "", None
        applied = [lv for lv in d.levels if lv.applied and lv.retrieved_index is not None]
        if not applied:
            return "", None
        lv = applied[-1]
        return lv.level, c.adapter.memory.explain(lv.level, s, lv.retrieved_index, lv.distance)

    def behaviour_path(self) -> str:
        """``role/skill/behavior/primitive`` adapted in the last decision (the levels that applied), else the controller's behaviour."""
        d = self.controller.last_decision
        if d is None:
            return self.controller.behaviour
        return "/".join(lv.solution for lv in d.levels if lv.applied and lv.solution) or self.controller.behaviour

    def telemetry(self, p: Perception, step_ms_p50: float) -> Telemetry:
        """The monitor report after the step on ``p``: reads the controller's state, changes nothing."""
        level, res = self.last_retrieval()
        case_id = distance = None
        contrib: tuple[FeatureContribution, ...] = ()
        if res is not None:
            case_id, distance = int(res.case_id), min(float(res.distance), 1e6)
            top = sorted((t for t in res.contributions if t[1] > 0), key=lambda t: -t[1])[:MAX_CONTRIBUTIONS]
            contrib = tuple(FeatureContribution(n[:MAX_NAME_CHARS], min(1e6, float(v))) for n, v in top)
        return Telemetry(
            p.tick, p.sim_time, self.team, self.number, self.robot.name, self.mode, self.behaviour_path()[:MAX_NAME_CHARS], level,
            case_id, distance, contrib, len(self.controller.adapter.memory), max(0.0, step_ms_p50), p.pose, p.head_pan, p.head_nod,
            self.controller.ball_seen_estimate(), p.objects,
        )

    def stats(self) -> dict[str, Any]:
        return {"mode": self.mode, "model": "nao", "adaptation": self.controller.adaptation, "counts": dict(self.counts)}

    def close(self) -> None:
        pass
