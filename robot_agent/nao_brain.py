"""The NAO agent's brain: the same process shape as the Aibo's, paper 2's controller inside.

:class:`NaoBrain` adapts :class:`robot_agent.nao.controller.NaoController`
(EKF ball tracker → hierarchical CBR-neural adaptation Role / Skill /
Behaviors / Primitives → command) to the interface the agent process drives:
``step``, ``receive``, ``team_world``, ``reset``, ``collided``, ``stats``,
``close``.  ``--casebase`` names the NAO case memory file (JSON, with the MLP
weights beside it); without it the shipped memory is used.  torch is imported
only when that memory carries MLP weights.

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

from team_runtime.messages import Command, GameState, Perception, TeamWorld
from team_runtime.specs import PitchSpec, RobotSpec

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

    def stats(self) -> dict[str, Any]:
        return {"mode": self.mode, "model": "nao", "adaptation": self.controller.adaptation, "counts": dict(self.counts)}

    def close(self) -> None:
        pass
