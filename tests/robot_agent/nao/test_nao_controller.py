"""The agent's NAO controller in-process with the field facade: the attacker shoots at the goal."""

import math

import pytest

from field_server.sim import FieldSimulation
from robot_agent.nao.config import NaoConfigError
from robot_agent.nao.controller import NaoController, default_memory_path
from team_runtime.messages import Command
from team_runtime.specs import load_pitch, load_robot

NAO, SPL = load_robot("nao"), load_pitch("spl")

TICKS = 30 * 30  # 30 s of play at 30 Hz


def _play(sim, ctl, rid, keeper, ticks=TICKS):
    behaviours = []
    for _ in range(ticks):
        p = sim.perceptions()[rid]
        cmd = ctl.step(p)
        assert cmd.tick == p.tick and (cmd.team, cmd.number) == rid
        if not behaviours or behaviours[-1] != ctl.behaviour:
            behaviours.append(ctl.behaviour)
        sim.step({rid: cmd, keeper: Command(sim.tick, keeper[0], keeper[1], 0.0, 0.0, 0.0, 0.0, 0.3)})
        if sim.score != (0, 0):
            break
    return behaviours


def test_the_shipped_memory_exists():
    assert default_memory_path().is_file()


@pytest.mark.parametrize("adaptation", ["rules", "mlp"])
def test_blue_attacker_shoots_at_the_goal(adaptation):
    sim = FieldSimulation(SPL, robots=[("blue", 1, NAO), ("red", 1, NAO)], seed=3)
    sim.place(ball=(2.6, 0.4), robots={("blue", 1): (1.4, -0.6, 1.2), ("red", 1): (4.25, -0.45, math.pi)})
    ctl = NaoController(NAO, SPL, "blue", 1, None, 3, adaptation=adaptation)
    assert ctl.adaptation == adaptation
    beh = _play(sim, ctl, ("blue", 1), ("red", 1))
    assert sim.score == (1, 0), beh
    # the Goal-Score decomposition (paper 2 Fig. 3) was walked through
    assert "approach_ball" in beh and any(b.startswith("kick_") for b in beh)
    d = ctl.last_decision
    assert d is None or d.role == "attacker"


def test_red_attacker_scores_at_the_other_end():
    """A red robot's view is mirrored into the canonical frame; it attacks -x."""
    sim = FieldSimulation(SPL, robots=[("blue", 1, NAO), ("red", 1, NAO)], seed=4)
    sim.place(ball=(-3.0, -0.3), robots={("red", 1): (-2.2, 0.2, math.pi), ("blue", 1): (-4.25, 0.5, 0.0)})
    ctl = NaoController(NAO, SPL, "red", 1, None, 4, adaptation="rules")
    beh = _play(sim, ctl, ("red", 1), ("blue", 1))
    assert sim.score == (0, 1), beh


def test_ball_estimate_in_the_field_frame():
    sim = FieldSimulation(SPL, robots=[("blue", 1, NAO)], seed=5)
    sim.place(ball=(1.5, 1.0), robots={("blue", 1): (0.0, 0.0, 0.6)})
    ctl = NaoController(NAO, SPL, "blue", 1, None, 5, adaptation="rules")
    assert ctl.ball_estimate() is None
    for _ in range(20):
        p = sim.perceptions()[("blue", 1)]
        sim.step({("blue", 1): ctl.step(p)})
    b = ctl.ball_estimate()
    t = sim.truth()
    # within the self-localisation error of the field server (0.08 m, 3 deg)
    assert b is not None and math.hypot(b.x - t.ball_x, b.y - t.ball_y) < 0.3
    assert b.cov_xx > 0 and b.cov_yy > 0 and b.age < 0.5


def test_bad_use_is_named():
    with pytest.raises(NaoConfigError, match="team"):
        NaoController(NAO, SPL, "green", 1, None, 0, adaptation="rules")
    ctl = NaoController(NAO, SPL, "blue", 2, None, 0, adaptation="rules")
    sim = FieldSimulation(SPL, robots=[("blue", 1, NAO)], seed=0)
    with pytest.raises(NaoConfigError, match="blue/1 given to the controller of blue/2"):
        ctl.step(sim.perceptions()[("blue", 1)])
