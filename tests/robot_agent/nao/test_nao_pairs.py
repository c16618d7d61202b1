"""Leave-one-out case pairs for the MLP adapters (robot_agent/nao/pairs.py): what they hold, and what a net learns."""

import dataclasses
import math

import numpy as np
import pytest

from robot_agent.nao.config import load_nao_config
from robot_agent.nao.features import Geometry, Situation, numeric_features, qualitative
from robot_agent.nao.hierarchy import HierarchicalAdapter
from robot_agent.nao.memory import HierarchicalCaseMemory, NaoCase
from robot_agent.nao.pairs import case_pairs, numeric_code
from robot_agent.nao.rules import load_rules

CFG = load_nao_config()
GEO = Geometry(4.5, 4.5)


def test_numeric_code_puts_edges_between_the_label_codes_and_is_monotone():
    fs = CFG.feature("goalie_lateral")
    codes = [fs.code(lb) for lb in fs.labels]
    for i, e in enumerate(fs.edges):
        assert math.isclose(numeric_code(fs, e), (codes[i] + codes[i + 1]) / 2.0)
    xs = np.linspace(-3.0, 3.0, 301)
    ys = [numeric_code(fs, x) for x in xs]
    assert all(b >= a for a, b in zip(ys, ys[1:]))
    assert ys[0] == -1.0 and ys[-1] == 1.0 and numeric_code(fs, 100.0) == 1.0
    # a value inside a label's interval lies nearer that label's code than any other's
    for x in (-0.8, -0.4, -0.1, 0.1, 0.4, 0.8):
        c = numeric_code(fs, x)
        assert min(codes, key=lambda k: abs(k - c)) == fs.code(fs.label_of(x))


def test_numeric_code_of_a_non_monotone_order_is_the_label_code():
    fs = CFG.feature("ball_bearing")  # order ahead, left, right: not the order of the value
    assert numeric_code(fs, 0.5) == fs.code("left") and numeric_code(fs, 0.0) == fs.code("ahead")


def _memory(rng, n=240, prim=None):
    cases = []
    for _ in range(n):
        bx, by = rng.uniform(2.0, 4.0), rng.uniform(-1.0, 1.0)
        s = Situation(bx - 0.25, by, math.atan2(-by, 4.5 - bx), rng.uniform(3.8, 4.3), rng.uniform(-0.8, 0.8), bx, by)
        q = qualitative(s, CFG, GEO)
        p = prim(s, q) if prim else "straight"
        cases.append(NaoCase(s, "attacker", "goal_score", "kick_ball", p))
    return HierarchicalCaseMemory(cases, CFG)


@pytest.mark.parametrize("inputs", ["qualitative", "numeric"])
def test_case_pairs_leave_the_case_out_and_target_its_own_solution(inputs):
    rng = np.random.default_rng(3)
    mem = _memory(rng, prim=lambda s, q: "left" if q["goalie_lateral"].startswith("centre") else "straight")
    pr = case_pairs(mem, CFG, GEO, "primitive", inputs)
    spec = CFG.level("primitive")
    assert len(pr.y) == len(mem) and pr.x.shape == (len(mem), spec.n_inputs)
    assert np.all(pr.case != pr.neighbour)
    for row, i, j, y in zip(pr.x, pr.case, pr.neighbour, pr.y):
        assert spec.solutions[y] == mem.cases[i].primitive
        # the nearest other case over the level's retrieval features
        d = mem.distances("primitive", mem.cases[i].situation)
        d[i] = np.inf
        assert d[j] == d.min()
        assert row[2 * len(spec.features)] == spec.solution_code(mem.cases[j].primitive)
    if inputs == "numeric":
        i = pr.case[0]
        v = numeric_features(mem.cases[i].situation, GEO)["goalie_lateral"]
        assert pr.x[0, 0] == numeric_code(CFG.feature("goalie_lateral"), v)


def test_a_net_trained_on_case_pairs_learns_the_cases_not_the_rules():
    """Cases that contradict a rule (a far-off goalie, yet the 'left' kick is labelled best): the MLP follows them."""
    from robot_agent.nao.neural import train_adapters

    rng = np.random.default_rng(4)
    label = lambda s, q: "left" if q["goalie_lateral"] in ("left", "far_left") else "straight"  # noqa: E731
    mem = _memory(rng, n=300, prim=label)
    spec = dataclasses.replace(CFG.mlp, max_epochs=150, restarts=1, train_on="cases", inputs="numeric")
    rules = load_rules(CFG)
    nets = train_adapters(CFG, rules, np.random.default_rng(1), spec=spec, memory=mem, geometry=GEO)
    assert nets["primitive"].inputs == "numeric" and nets["primitive"].topology == (6, 4, 5)
    ad = HierarchicalAdapter(mem, CFG, GEO, rules, nets)
    new = _memory(np.random.default_rng(9), n=120, prim=label)
    hits = {"rules": 0, "mlp": 0}
    for c in new.cases:
        for mode in hits:
            hits[mode] += ad.decide(c.situation, mode).primitive == c.primitive
    assert hits["mlp"] >= 0.9 * len(new) and hits["mlp"] > hits["rules"] + 10, hits


def test_training_on_cases_needs_the_memory():
    from robot_agent.nao.config import NaoConfigError
    from robot_agent.nao.neural import train_adapters

    spec = dataclasses.replace(CFG.mlp, train_on="cases")
    with pytest.raises(NaoConfigError, match="case memory"):
        train_adapters(CFG, load_rules(CFG), np.random.default_rng(1), spec=spec)
