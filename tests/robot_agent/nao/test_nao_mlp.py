"""MLP adapters (paper 2 §3.3, Table 1): learn the rules, generalise, save and reload identically."""

import dataclasses
import math

import numpy as np
import pytest

from robot_agent.nao.config import load_nao_config
from robot_agent.nao.features import Geometry, Situation
from robot_agent.nao.hierarchy import HierarchicalAdapter
from robot_agent.nao.memory import HierarchicalCaseMemory, NaoCase
from robot_agent.nao.rules import load_rules, mapped_rules
from robot_agent.nao.store import load_memory, save_memory
from robot_agent.nao.truth import true_behavior, true_role

CFG = load_nao_config()
GEO = Geometry(4.5, 4.5)
QUICK = dataclasses.replace(CFG.mlp, max_epochs=80, restarts=1, train_on="rules", inputs="qualitative")


@pytest.fixture(scope="module")
def nets():
    from robot_agent.nao.neural import train_adapters

    return train_adapters(CFG, load_rules(CFG), np.random.default_rng(11), spec=QUICK)


def test_table1_topology(nets):
    assert set(nets) == {"skill", "behavior", "primitive"}
    assert nets["skill"].topology == (5, 4, 3)  # our addition: 2 x 2 features + the retrieved skill
    assert nets["behavior"].topology == (7, 4, 5)
    assert nets["primitive"].topology == (6, 4, 5)


@pytest.mark.parametrize("level", ["behavior", "primitive"])
def test_mlp_reproduces_the_training_rules(nets, level):
    m = mapped_rules(load_rules(CFG)[level], CFG)
    pred = nets[level].predict(m.x)
    assert float(np.mean(pred == m.y)) == 1.0
    assert nets[level].report.train_accuracy == 1.0


def _situation(rng):
    bx, by = rng.uniform(-0.5, 4.2), rng.uniform(-2.7, 2.7)
    if rng.random() < 0.35:  # at the ball, roughly behind it
        a = math.atan2(-by, 4.5 - bx) + rng.normal(0, 0.3)
        d = rng.uniform(0.15, 0.4)
        th = a + rng.normal(0, 0.25)
    else:
        d, a = rng.uniform(0.15, 3.0), rng.uniform(-math.pi, math.pi)
        th = a + rng.normal(0, 0.8)
    return Situation(bx - d * math.cos(a), by - d * math.sin(a), th, rng.uniform(3.7, 4.35), rng.uniform(-0.9, 0.9), bx, by)


def _case(s):
    role = true_role(s, CFG, GEO)
    if role != "attacker":
        return NaoCase(s, role, None, None, None)
    return NaoCase(s, role, "goal_score", true_behavior(s, CFG, GEO), "straight")


def test_mlp_on_held_out_situations(nets):
    """Trained on rules only, the behaviour MLP adapts retrieved cases of unseen situations."""
    rng = np.random.default_rng(5)
    memory = HierarchicalCaseMemory([_case(_situation(rng)) for _ in range(400)], CFG)
    held_out = [_situation(rng) for _ in range(300)]
    ad = HierarchicalAdapter(memory, CFG, GEO, load_rules(CFG), nets)
    acc = {}
    for mode in ("retrieval", "mlp"):
        hits = n = 0
        for s in held_out:
            if true_role(s, CFG, GEO) != "attacker":
                continue
            d = ad.decide(s, mode)
            assert d.level("behavior").adapter == ("mlp" if mode == "mlp" else "none")
            n += 1
            hits += d.behavior == true_behavior(s, CFG, GEO)
        acc[mode] = hits / n
    assert n > 200
    assert acc["mlp"] >= 0.97, acc
    assert acc["mlp"] > acc["retrieval"] + 0.2, acc


def test_save_and_reload_give_identical_outputs(nets, tmp_path):
    rng = np.random.default_rng(2)
    memory = HierarchicalCaseMemory([_case(_situation(rng)) for _ in range(50)], CFG)
    files = save_memory(tmp_path / "nao.json", memory, nets, {"seed": 2})
    assert [f.name for f in files] == ["nao.json", "nao.skill.mlp.json", "nao.behavior.mlp.json", "nao.primitive.mlp.json"]
    loaded = load_memory(tmp_path / "nao.json", CFG)
    assert loaded.info == {"seed": 2}
    assert loaded.memory.cases == memory.cases
    nets["primitive"].inputs = "numeric"  # how the features enter is saved with the weights
    save_memory(tmp_path / "nao.json", memory, nets, {"seed": 2})
    loaded = load_memory(tmp_path / "nao.json", CFG)
    nets["primitive"].inputs = "qualitative"
    assert loaded.mlps["primitive"].inputs == "numeric" and loaded.mlps["behavior"].inputs == "qualitative"
    for level in ("skill", "behavior", "primitive"):
        x = rng.uniform(-1, 1, (500, CFG.level(level).n_inputs))
        a, b = nets[level].outputs(x), loaded.mlps[level].outputs(x)
        assert np.array_equal(a, b)  # bit for bit
        assert loaded.mlps[level].report == nets[level].report
    # the rule path loads without the weights
    assert load_memory(tmp_path / "nao.json", CFG, with_mlps=False).mlps == {}


def test_training_is_reproducible_from_the_seed():
    from robot_agent.nao.neural import MlpAdapter

    m = mapped_rules(load_rules(CFG)["behavior"], CFG)
    spec = dataclasses.replace(QUICK, max_epochs=5)
    a = MlpAdapter.train("behavior", m.x, m.y, 5, spec, np.random.default_rng(3))
    b = MlpAdapter.train("behavior", m.x, m.y, 5, spec, np.random.default_rng(3))
    assert np.array_equal(a.outputs(m.x), b.outputs(m.x))
