"""The NAO brain's monitor report: behaviour path, the deepest level's retrieval explained, EKF ball, camera objects."""

from __future__ import annotations

import math

import pytest

from field_server.sim import FieldSimulation
from robot_agent.nao.memory import NaoQuery
from robot_agent.nao_brain import NaoBrain
from team_runtime import codec
from team_runtime import messages as M
from team_runtime.specs import load_pitch, load_robot

NAO, SPL = load_robot("nao"), load_pitch("spl")


def play(ticks: int):
    """Blue 1 attacks a ball in front of it; yields (perception, brain) after every step."""
    sim = FieldSimulation(SPL, robots=[("blue", 1, NAO), ("red", 1, NAO)], seed=3)
    sim.place(ball=(2.6, 0.4), robots={("blue", 1): (1.4, -0.6, 1.2), ("red", 1): (4.25, -0.45, math.pi)})
    brain = NaoBrain(NAO, SPL, "blue", 1, adaptation="rules", mode="play")
    for _ in range(ticks):
        p = sim.perceptions()[("blue", 1)]
        cmd = brain.step(p)
        yield p, brain
        sim.step({("blue", 1): cmd, ("red", 1): M.Command(sim.tick, "red", 1, 0.0, 0.0, 0.0, 0.0, 0.3)})


def test_nao_telemetry_decodes_with_the_adaptation_the_ball_and_the_objects():
    first = None
    decided = []
    for p, brain in play(90):
        msg = codec.decode(codec.encode(brain.telemetry(p, 0.8)), M.Telemetry)  # the wire validates every bound
        first = first or msg
        assert (msg.tick, msg.team, msg.number, msg.model, msg.mode) == (p.tick, "blue", 1, "nao", "play")
        assert msg.objects == p.objects and msg.pose == p.pose and msg.step_ms_p50 == 0.8
        assert msg.casebase_size == len(brain.controller.adapter.memory) > 0
        d = brain.controller.last_decision
        if d is not None:
            decided.append((msg, d, brain.controller.last_situation, brain.controller.adapter.memory))
    assert decided, "the attacker never decided"
    msg, d, s, memory = decided[-1]
    applied = [lv for lv in d.levels if lv.applied]
    # behaviour: the adapted role/skill/behavior/primitive path; the retrieval: the deepest level that applied
    assert msg.behaviour == "/".join(lv.solution for lv in applied if lv.solution) and msg.behaviour.startswith(d.role)
    deepest = applied[-1]
    assert msg.module == deepest.level and msg.case_id == deepest.retrieved_index
    assert msg.distance == pytest.approx(deepest.distance)
    # the per-feature terms are the memory's own explanation (Retriever protocol) and sum to the distance
    spec = memory.config.level(deepest.level)
    assert {c.name for c in msg.contributions} <= {n for n, _ in spec.retrieval} and msg.contributions
    assert sum(c.value for c in msg.contributions) == pytest.approx(msg.distance)
    values = [c.value for c in msg.contributions]
    assert values == sorted(values, reverse=True)
    upper = {lv.level: lv.solution for lv in d.levels[: d.levels.index(deepest)]}
    best = memory.nearest(NaoQuery(deepest.level, s, upper))[0]
    assert best.case_id == msg.case_id and best.distance == pytest.approx(msg.distance)
    assert {n: v for n, v in best.contributions if v > 0} == pytest.approx({c.name: c.value for c in msg.contributions})
    # the EKF ball with its covariance, in the field frame
    assert msg.ball is not None and msg.ball.cov_xx > 0 and msg.ball.cov_yy > 0
    assert math.hypot(msg.ball.x - 2.6, msg.ball.y - 0.4) < 1.0
    # the first frame, before any decision: no retrieval, the controller's own behaviour
    assert first.case_id is None and first.module == "" and first.contributions == () and first.behaviour == "search_ball"
