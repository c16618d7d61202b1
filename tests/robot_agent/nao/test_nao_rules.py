"""Adaptation rules (paper 2 §3.2) and their numeric mapping (§3.3)."""

import itertools

import numpy as np
import pytest

from robot_agent.nao.config import NaoConfigError, load_nao_config
from robot_agent.nao.features import Geometry, Situation, qualitative
from robot_agent.nao.rules import RuleAdapter, encode, load_rules, mapped_rules, parse_rules
from robot_agent.nao.truth import true_behavior, true_role

CFG = load_nao_config()


def _rules(text_rules):
    return parse_rules(text_rules, CFG, "<test>")


def test_rule_adapter_applies_a_rule_exactly():
    rs = _rules(
        {
            "behavior": [
                {
                    "id": "r1",
                    "new": {"ball_dist": "at", "alignment": ["left", "right"]},
                    "retrieved_case": {"ball_dist": "far"},
                    "retrieved": "approach_ball",
                    "then": "align_to_target",
                },
                {"id": "r2", "new": {"ball_dist": "at"}, "retrieved": "approach_ball", "then": "kick_ball"},
            ]
        }
    )
    ad = RuleAdapter(rs)
    base_n = {"ball_dist": "at", "ball_bearing": "ahead", "alignment": "left"}
    base_r = {"ball_dist": "far", "ball_bearing": "left", "alignment": "aligned"}
    # every condition holds: r1 fires
    assert ad.adapt("behavior", base_n, base_r, "approach_ball") == ("align_to_target", "r1")
    # unconstrained features may take any value
    for bearing in ("left", "right", "ahead"):
        assert ad.adapt("behavior", {**base_n, "ball_bearing": bearing}, base_r, "approach_ball")[1] == "r1"
    # one R_i condition fails: the next rule (r2) fires instead
    assert ad.adapt("behavior", base_n, {**base_r, "ball_dist": "near"}, "approach_ball") == ("kick_ball", "r2")
    # an N_i outside the list: r1 fails, r2 fires
    assert ad.adapt("behavior", {**base_n, "alignment": "aligned"}, base_r, "approach_ball") == ("kick_ball", "r2")
    # another retrieved solution: no rule fires, the retrieved solution is kept
    assert ad.adapt("behavior", base_n, base_r, "face_ball") == ("face_ball", None)
    assert ad.adapt("behavior", {**base_n, "ball_dist": "near"}, base_r, "approach_ball") == ("approach_ball", None)
    assert "IF (N.ball_dist is at, N.alignment is left|right, R.ball_dist is far)" in str(rs["behavior"].rules[0])
    assert str(rs["behavior"].rules[0]).endswith("THEN New_behavior is align_to_target")


def test_context_conditions():
    rs = _rules({"primitive": [{"id": "p", "context": {"skill": "dribble"}, "then": "left"}]})
    ad = RuleAdapter(rs)
    n = {"goalie_lateral": "centre_left", "shot_distance": "mid"}
    assert ad.adapt("primitive", n, n, "straight", {"skill": "dribble"}) == ("left", "p")
    assert ad.adapt("primitive", n, n, "straight", {"skill": "goal_score"}) == ("straight", None)


@pytest.mark.parametrize(
    "rule,match",
    [
        ({"id": "x", "new": {"ball_dist": "close"}, "then": "kick_ball"}, "unknown labels"),
        ({"id": "x", "new": {"shot_distance": "close"}, "then": "kick_ball"}, "unknown feature"),
        ({"id": "x", "then": "dance"}, r"\[behavior #1\]\.then = 'dance': must be one of"),
        ({"id": "x", "retrieved": "dance", "then": "kick_ball"}, r"\[behavior #1\]\.retrieved = 'dance': must name solutions"),
        ({"then": "kick_ball"}, r"missing key \[behavior #1\]\.id"),
        ({"id": "x", "then": "kick_ball", "when": 1}, r"unknown key \[behavior #1\]\.when"),
    ],
)
def test_bad_rules_are_named(rule, match):
    with pytest.raises(NaoConfigError, match=match):
        _rules({"behavior": [rule]})
    with pytest.raises(NaoConfigError, match=r"\[behavior #2\]\.id = 'a': duplicate rule id"):
        _rules({"behavior": [{"id": "a", "then": "kick_ball"}, {"id": "a", "then": "kick_ball"}]})


def _all_situations_by_labels(level_features):
    """Every combination of the labels of ``level_features``."""
    specs = [CFG.feature(f) for f in level_features]
    return [dict(zip(level_features, combo)) for combo in itertools.product(*(s.labels for s in specs))]


def test_shipped_role_and_behavior_rules_encode_the_conventions_exactly():
    """Whatever case is retrieved, the shipped rules give the true role / behaviour."""
    rules = load_rules(CFG)
    ad = RuleAdapter(rules)
    geo = Geometry(4.5, 4.5)
    rng = np.random.default_rng(0)
    # random true situations: the rules applied to their qualitative features give the truth
    for _ in range(3000):
        s = Situation(
            rng.uniform(-4.5, 4.5), rng.uniform(-3, 3), rng.uniform(-3.1, 3.1),
            4.2, 0.0, rng.uniform(-4.5, 4.5), rng.uniform(-3, 3),
        )
        q = qualitative(s, CFG, geo)
        for retrieved in CFG.level("role").solutions:
            assert ad.adapt("role", q, q, retrieved)[0] == true_role(s, CFG, geo)
        for retrieved in CFG.level("behavior").solutions:
            assert ad.adapt("behavior", q, q, retrieved)[0] == true_behavior(s, CFG, geo)


def test_mapping_to_numbers():
    spec = CFG.level("behavior")
    assert spec.n_inputs == 7  # Table 1: 7 inputs at Robot_Behaviors
    assert CFG.level("primitive").n_inputs == 6  # Table 1: 6 inputs at Robot_Primitives
    n = {"ball_dist": "at", "ball_bearing": "ahead", "alignment": "aligned"}
    r = {"ball_dist": "far", "ball_bearing": "right", "alignment": "left"}
    x = encode(spec, CFG, n, r, "kick_ball")
    # [N1, R1, N2, R2, N3, R3, Retrieved]: first label -1, last +1, evenly spaced
    assert x.tolist() == [-1.0, 1.0, -1.0, 1.0, -1.0, 0.0, 1.0]
    rules = load_rules(CFG)
    m = mapped_rules(rules["behavior"], CFG)
    assert m.x.shape[1] == 7 and len(m.x) == len(m.y) == len(m.rule_ids)
    assert np.all(np.abs(m.x) <= 1.0)
    assert len({tuple(row) for row in m.x}) == len(m.x)  # each concrete combination once
    assert m.n_rules == len(rules["behavior"])
    # every row is labelled with the solution of the rule that fires for it
    by_id = {r.id: r for r in rules["behavior"].rules}
    assert all(spec.solutions[y] == by_id[rid].then for y, rid in zip(m.y, m.rule_ids))
