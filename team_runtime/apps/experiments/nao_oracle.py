"""The honest oracle: label a situation by playing every primitive out in the field server's physics.

Issue item 4: "for each goal-score / dribble situation, the correct primitive
is the one that actually succeeds when the field server's physics plays it
out (score, or keep the ball), so the accuracy is measured against outcomes,
not against the rules themselves."

For a situation (ball and goalie, field frame, the attacker attacks +x) the
attacker NAO is placed behind the ball facing the opponent goal centre with
the ball within its kick reach (the pose that the align behaviour ends in),
the red goalie NAO stands at its position facing the field, and then:

* **shots** (skill ``goal_score``): each kick primitive is played with
  :meth:`field_server.sim.FieldSimulation.play_kick`; it succeeds when blue
  scores.  Its margin is the distance of the ball's final position from the
  nearer goal post line (a ball in the middle of the goal beats one that just
  slipped in).
* **dribble pushes** (skill ``dribble``): the attacker walks at full speed
  into the ball in the primitive's direction for ``dribble_time_s``; it
  succeeds when the ball stays in play, the goalie never touched it, it lies
  within ``keep_distance_m`` of the attacker at the end and ``min_progress_m``
  nearer the goal ("keep the ball").  Its margin is the progress.

Labels: the skill is ``goal_score`` when some kick scores, else ``dribble``
(``pass`` needs a mate; there is none); the primitive is the successful one
with the largest margin (if none succeeds, the one with the largest margin).
A controller's primitive is *correct* when it succeeds under the true skill
(or equals the label when nothing succeeds).

Kick and walk execution noise are switched off (deterministic labels); the
simulation is re-seeded before every play-out, so a label does not depend on
what was played before.

This module imports :mod:`field_server` (inside :class:`PhysicsOracle`): it
belongs to the offline experiment, never to the agent's controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from field_server.config import load_config
from field_server.sim import FieldSimulation
from team_runtime import config as _config
from team_runtime.messages import Command, GameState, Kick
from team_runtime.specs import load_pitch, load_robot

from .schemas import NaoAdaptationFile

PRIMITIVES = ("straight", "left", "right", "far_left", "far_right")
ATTACKER = ("blue", 1)
GOALIE = ("red", 1)


def load_experiment_config() -> dict[str, Any]:
    """``nao_adaptation.toml`` of this package, parsed and checked against its schema."""
    data, source = _config.read_resource("team_runtime.apps.experiments", "nao_adaptation.toml")
    _config.check(data, NaoAdaptationFile, source)
    return data


@dataclass(frozen=True, slots=True)
class Outcome:
    """What one primitive did when played out."""

    primitive: str
    success: bool
    margin: float  #: m; larger is better (see the module docstring)
    result: str  #: "goal", "out", "goalie", "rest", "kept", "lost", "no_kick"
    ball: tuple[float, float]  #: ball at the end, m


@dataclass(frozen=True, slots=True)
class OracleLabel:
    skill: str
    primitive: str
    shots: tuple[Outcome, ...]
    pushes: tuple[Outcome, ...]  #: empty when the skill is goal_score (not needed)

    def outcomes(self, skill: str) -> tuple[Outcome, ...]:
        return self.shots if skill == "goal_score" else self.pushes

    def successes(self, skill: str | None = None) -> frozenset[str]:
        return frozenset(o.primitive for o in self.outcomes(skill or self.skill) if o.success)

    def correct(self, primitive: str | None) -> bool:
        """Whether ``primitive`` achieves the true skill's success (or is the label when nothing does)."""
        ok = self.successes()
        return primitive in ok if ok else primitive == self.primitive


def _best(outcomes: tuple[Outcome, ...]) -> str:
    order = {p: i for i, p in enumerate(PRIMITIVES)}
    return max(outcomes, key=lambda o: (o.success, o.margin, -order[o.primitive])).primitive


class PhysicsOracle:
    """Plays primitives out in :class:`field_server.sim.FieldSimulation` (noise-free execution)."""

    def __init__(self, *, pitch: str = "spl", robot: str = "nao", seed: int = 0, params: dict | None = None):

        p = dict(load_experiment_config()["oracle"])
        p.update(params or {})
        self.params = p
        cfg = load_config(
            overrides={
                "kick": {"direction_noise_deg": 0.0, "speed_noise_frac": 0.0},
                "execution": {
                    "forward_noise_frac": 0.0,
                    "strafe_noise_frac": 0.0,
                    "turn_noise_frac": 0.0,
                    "linear_noise_floor_m_s": 0.0,
                    "turn_noise_floor_deg_s": 0.0,
                },
            }
        )
        self.seed = int(seed)
        spec = load_robot(robot)
        self.sim = FieldSimulation(load_pitch(pitch), robots=[(*ATTACKER, spec), (*GOALIE, spec)], config=cfg, seed=self.seed)
        self.field_cfg = cfg
        self.pitch = self.sim.pitch
        e = self.sim.entries[0]
        self.spec = e.spec
        self.model = e.params
        self.goal_x = self.pitch.half_length
        self.goal_half_width = self.pitch.goals.width / 2.0
        #: attacker centre behind the ball: front edge + half the reach + the ball radius
        self.kick_offset = self.spec.body.length / 2.0 + self.model.kick_reach / 2.0 + self.pitch.ball_radius
        self.plays = 0

    # ------------------------------------------------------------ setup
    def kick_pose(self, bx: float, by: float) -> tuple[float, float, float]:
        a = math.atan2(0.0 - by, self.goal_x - bx)
        return bx - self.kick_offset * math.cos(a), by - self.kick_offset * math.sin(a), a

    def _setup(self, ball: tuple[float, float], goalie: tuple[float, float]) -> None:
        self.sim.reset(seed=self.seed)
        self.sim.place(ball=ball, robots={ATTACKER: self.kick_pose(*ball), GOALIE: (goalie[0], goalie[1], math.pi)})
        self.plays += 1

    # ------------------------------------------------------------ play-outs
    def shot(self, ball: tuple[float, float], goalie: tuple[float, float], primitive: str) -> Outcome:
        self._setup(ball, goalie)
        out = self.sim.play_kick(ATTACKER, Kick(primitive), horizon_s=float(self.params["shot_horizon_s"]))
        bx, by = out.ball
        if not out.kicked:
            return Outcome(primitive, False, -1.0, "no_kick", (bx, by))
        if out.scored == "blue":
            return Outcome(primitive, True, self.goal_half_width - abs(by), "goal", (bx, by))
        result = "goalie" if GOALIE in out.touched_by else ("out" if out.out else "rest")
        # a miss: how near the posts it went (negative, larger = nearer)
        return Outcome(primitive, False, -max(0.0, abs(by) - self.goal_half_width), result, (bx, by))

    def push(self, ball: tuple[float, float], goalie: tuple[float, float], primitive: str) -> Outcome:
        self._setup(ball, goalie)
        sim, p = self.sim, self.params
        walk = self.spec.walk
        phi = self.model.kicks[Kick(primitive)].angle  # the kick's direction, walked instead of kicked
        c, s = math.cos(phi), math.sin(phi)
        scale = min(walk.forward_max / max(abs(c), 1e-9), walk.strafe_max / max(abs(s), 1e-9))
        fwd, strafe = scale * c, scale * s
        gx0 = math.hypot(self.goal_x - ball[0], ball[1])
        ticks = max(1, int(round(float(p["dribble_time_s"]) * sim.frame_rate)))
        r_touch = self.pitch.ball_radius + float(p["touch_margin_m"])
        gl, gw = self.spec.body.length / 2.0, self.spec.body.width / 2.0
        touched = out = False
        score0 = sim.score[0]
        sim.events()
        for _ in range(ticks):
            cmd = Command(sim.tick, ATTACKER[0], ATTACKER[1], fwd, strafe, 0.0, 0.0, 0.3)
            sim.step({ATTACKER: cmd})
            t = sim.truth()
            gpose = next(r.pose for r in t.robots if (r.team, r.number) == GOALIE)
            # ball centre within the goalie's box grown by the ball radius
            dx, dy = t.ball_x - gpose.x, t.ball_y - gpose.y
            cg, sg = math.cos(gpose.theta), math.sin(gpose.theta)
            lx, ly = cg * dx + sg * dy, -sg * dx + cg * dy
            if abs(lx) <= gl + r_touch and abs(ly) <= gw + r_touch:
                touched = True
            if any(e.kind == "out" for e in sim.events()):
                out = True
            if sim.score[0] > score0:
                return Outcome(primitive, True, gx0, "goal", (t.ball_x, t.ball_y))
            if touched or out or sim.state is not GameState.PLAYING:
                break
        t = sim.truth()
        bx, by = t.ball_x, t.ball_y
        progress = gx0 - math.hypot(self.goal_x - bx, by)
        if touched:
            return Outcome(primitive, False, progress - 1.0, "goalie", (bx, by))
        if out:
            return Outcome(primitive, False, progress - 1.0, "out", (bx, by))
        apose = next(r.pose for r in t.robots if (r.team, r.number) == ATTACKER)
        kept = math.hypot(bx - apose.x, by - apose.y) <= float(p["keep_distance_m"])
        ok = kept and progress >= float(p["min_progress_m"])
        return Outcome(primitive, ok, progress if ok else progress - 1.0, "kept" if ok else "lost", (bx, by))

    def label(self, ball: tuple[float, float], goalie: tuple[float, float]) -> OracleLabel:
        """Skill and primitive labels of a situation, with every outcome that decided them."""
        ball = (float(ball[0]), float(ball[1]))
        goalie = (float(goalie[0]), float(goalie[1]))
        shots = tuple(self.shot(ball, goalie, p) for p in PRIMITIVES)
        if any(o.success for o in shots):
            return OracleLabel("goal_score", _best(shots), shots, ())
        pushes = tuple(self.push(ball, goalie, p) for p in PRIMITIVES)
        return OracleLabel("dribble", _best(pushes), shots, pushes)
