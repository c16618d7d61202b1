"""Hierarchical case memory (paper 2 Fig. 4): top-down constrained retrieval, storage, errors."""

import json
import math

import pytest

from robot_agent.nao.config import NaoConfigError, load_nao_config
from robot_agent.nao.features import Geometry, Situation, qualitative
from robot_agent.nao.hierarchy import HierarchicalAdapter
from robot_agent.nao.memory import HierarchicalCaseMemory, NaoCase
from robot_agent.nao.rules import load_rules
from robot_agent.nao.store import load_memory, save_memory

CFG = load_nao_config()
GEO = Geometry(4.5, 4.5)


def S(rx, ry, th, bx, by, gx=4.2, gy=0.0):
    return Situation(rx, ry, th, gx, gy, bx, by)


def test_retrieval_is_constrained_top_down():
    near_def = NaoCase(S(1.0, 0.0, 0.0, 1.2, 0.0), "defender", None, None, None)
    far_att = NaoCase(S(2.0, 1.0, 0.0, 2.2, 1.0), "attacker", "dribble", "kick_ball", "straight")
    far_att2 = NaoCase(S(3.0, 1.0, 0.0, 3.2, 1.0), "attacker", "goal_score", "kick_ball", "left")
    mem = HierarchicalCaseMemory([near_def, far_att, far_att2], CFG)
    q = S(1.0, 0.1, 0.0, 1.2, 0.1)
    assert mem.retrieve("role", q).index == 0
    # skill retrieval only among attackers (role constraint)
    assert mem.retrieve("skill", q, {"role": "attacker"}).index == 1
    # primitive retrieval among the adapted skill's cases
    assert mem.retrieve("primitive", q, {"role": "attacker", "skill": "goal_score"}).index == 2
    assert mem.retrieve("primitive", q, {"role": "attacker", "skill": "pass"}) is None
    assert mem.retrieve("role", q, exclude=0).index == 1
    with pytest.raises(NaoConfigError, match="constrained by 'role'"):
        mem.retrieve("skill", q)
    # heading differences wrap around
    a = NaoCase(S(0, 0, math.pi - 0.05, 1, 0), "attacker", "dribble", "face_ball", "straight")
    b = NaoCase(S(0, 0, 0.0, 1, 0), "attacker", "dribble", "kick_ball", "straight")
    m2 = HierarchicalCaseMemory([a, b], CFG)
    got = m2.retrieve("behavior", S(0, 0, -math.pi + 0.05, 1, 0), {"role": "attacker", "skill": "dribble"})
    assert got.index == 0 and got.distance == pytest.approx(0.5 * 0.1)


def test_hierarchy_adapts_top_down_and_skips_levels_that_do_not_apply():
    cases = [
        NaoCase(S(-4.3, 0.0, 0.0, -3.0, 0.0), "goalie", None, None, None),
        NaoCase(S(2.0, 0.0, 0.0, 3.5, 0.0), "attacker", "goal_score", "approach_ball", "straight"),
    ]
    ad = HierarchicalAdapter(HierarchicalCaseMemory(cases, CFG), CFG, GEO, load_rules(CFG))
    # a robot in its own goal area: role rule 1 makes it the goalie even though an attacker is nearer
    d = ad.decide(S(-4.2, 0.5, 0.0, -1.0, 0.0), "rules")
    assert d.role == "goalie" and d.level("role").rule_id == "role-1"
    assert [x.applied for x in d.levels] == [True, False, False, False]
    assert d.skill is None and d.primitive is None
    # an attacker at the ball, aligned: the behaviour rules turn the retrieved approach into a kick
    s = S(3.3, 0.0, 0.0, 3.5, 0.0, gy=0.6)
    q = qualitative(s, CFG, GEO)
    assert (q["ball_dist"], q["ball_bearing"], q["alignment"]) == ("at", "ahead", "aligned")
    d = ad.decide(s, "rules")
    assert d.role == "attacker" and d.level("behavior").retrieved == "approach_ball"
    assert d.behavior == "kick_ball" and d.level("behavior").rule_id == "beh-07"
    assert ad.decide(s, "retrieval").behavior == "approach_ball"
    with pytest.raises(NaoConfigError, match="trained MLP"):
        ad.decide(s, "mlp")
    with pytest.raises(NaoConfigError, match="mode"):
        ad.decide(s, "guess")


def test_memory_storage_and_errors(tmp_path):
    cases = [NaoCase(S(2.0, 0.0, 0.0, 3.5, 0.0), "attacker", "goal_score", "approach_ball", "straight")]
    mem = HierarchicalCaseMemory(cases, CFG)
    save_memory(tmp_path / "m.json", mem)
    assert load_memory(tmp_path / "m.json", CFG).memory.cases == mem.cases
    with pytest.raises(NaoConfigError, match="not one of"):
        HierarchicalCaseMemory([NaoCase(S(0, 0, 0, 1, 0), "striker", None, None, None)], CFG)
    with pytest.raises(NaoConfigError, match="finite"):
        S(math.nan, 0, 0, 1, 0)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "something-else", "cases": []}))
    with pytest.raises(NaoConfigError, match="not a NAO case memory"):
        load_memory(bad, CFG)
    with pytest.raises(NaoConfigError, match="does not exist"):
        load_memory(tmp_path / "none.json", CFG)


def test_config_errors_are_named(tmp_path):
    from importlib import resources

    text = (resources.files("robot_agent.nao") / "nao.toml").read_text()
    p = tmp_path / "nao.toml"
    p.write_text(text.replace('adapter = "mlp"            # Table 2: "NN trained on 20 rules"', 'adapter = "svm"'))
    with pytest.raises(NaoConfigError, match=r"\[levels\.behavior\]\.adapter = 'svm': must be one of 'rules', 'mlp'"):
        load_nao_config(p)
    p.write_text(text.replace("edges = [0.35, 1.0]", "edges = [1.0, 0.35]"))
    with pytest.raises(NaoConfigError, match=r"\[features\.ball_dist\]: edges must be strictly ascending"):
        load_nao_config(p)
