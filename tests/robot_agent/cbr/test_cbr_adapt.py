"""Adaptation (Eq. 2), efficiency (Eq. 3-4) and retain (§3.3)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_agent.cbr import (
    Case,
    Casebase,
    CaseError,
    InputInstance,
    MotionVector,
    Provenance,
    SceneObject,
    Solution,
    adapt,
    adaptation_weight,
    behaviour,
    default_config,
    efficiency_of,
    eta,
    object_bearing,
    potential_field,
    retain,
)
from robot_agent.cbr.efficiency import directness, safety, smoothness, travel_direction
from team_runtime.specs import load_robot

AIBO = load_robot("aibo-ers7")
SB = behaviour("seek_ball")
CFG = default_config()
FRONT = 0.5  # normalized pan straight ahead (symmetric Aibo pan range)


def scene(ball=None, rivals=(), pan=FRONT):
    objs = []
    if ball is not None:
        objs.append(("ball", SceneObject("ball", ball[0], 0.6, ball[1])))
    for k, (x, a) in enumerate(rivals, 1):
        objs.append((f"rival{k}", SceneObject("rival", x, 0.5, a)))
    return InputInstance(tuple(objs), pan, 0.5)


# -- Eq. 2 -------------------------------------------------------------------------------------


def test_adaptation_weight_limits_and_monotonicity():
    a = CFG.adapt
    assert adaptation_weight(0.0) == 0.0 and adaptation_weight(a.distance_exact) == 0.0
    assert adaptation_weight(a.distance_full) == 1.0 and adaptation_weight(1.0) == 1.0
    ds = np.linspace(0, 1, 101)
    ws = [adaptation_weight(d) for d in ds]
    assert all(b >= a_ for a_, b in zip(ws, ws[1:])) and all(0 <= w <= 1 for w in ws)
    with pytest.raises(ValueError, match="NaN"):
        adaptation_weight(math.nan)


def test_bearing_follows_the_pinhole_camera_and_the_head_pan():
    ball = SceneObject("ball", 0.0, 0.5, 0.1)  # left image edge
    assert object_bearing(ball, FRONT, AIBO) == pytest.approx(AIBO.camera.hfov / 2)
    right = SceneObject("ball", 1.0, 0.5, 0.1)
    assert object_bearing(right, 1.0, AIBO) == pytest.approx(AIBO.head.pan_max - AIBO.camera.hfov / 2)


def test_potential_field_attracts_to_the_target_and_repels_from_obstacles():
    straight = potential_field(scene(ball=(0.5, 0.3)), SB, AIBO)
    assert straight.translation == pytest.approx(1.0) and abs(straight.rotation) < 1e-9 and abs(straight.strafe) < 1e-9
    left = potential_field(scene(ball=(0.2, 0.3)), SB, AIBO)
    assert left.rotation > 0 and left.strafe > 0  # ball on the left: turn and step left
    # a near rival just right of the path to the ball pushes the robot left
    dodge = potential_field(scene(ball=(0.5, 0.3), rivals=[(0.6, 0.5)]), SB, AIBO)
    assert dodge.strafe > 0.05 and dodge.rotation > 0 and dodge.translation < 1.0
    # a far rival (small area, beyond the repulsion range) changes nothing
    far = potential_field(scene(ball=(0.5, 0.3), rivals=[(0.6, 0.01)]), SB, AIBO)
    assert far == straight
    assert potential_field(scene(), SB, AIBO) == MotionVector()  # nothing seen: no field


def test_eq2_blends_the_case_and_the_field_by_distance():
    inst = scene(ball=(0.2, 0.3))
    case_motion = MotionVector(0.0, 1.0, 0.0)
    pf = potential_field(inst, SB, AIBO)
    near = adapt(case_motion, 0.0, inst, SB, AIBO)
    assert near.motion == case_motion and not near.adapted
    far = adapt(case_motion, 1.0, inst, SB, AIBO)
    assert far.motion == pf and far.w_pf == 1.0
    mid = adapt(case_motion, 0.03, inst, SB, AIBO)
    w = adaptation_weight(0.03)
    assert 0 < w < 1 and mid.adapted
    assert mid.motion.as_tuple() == pytest.approx(tuple(p * w + c * (1 - w) for p, c in zip(pf.as_tuple(), case_motion.as_tuple())))


# -- Eq. 3-4 -----------------------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-10, 10),
    st.one_of(st.none(), st.floats(0, 1)),
    st.floats(-10, 10),
    st.one_of(st.none(), st.floats(0, 1)),
    st.floats(-10, 10),
)
def test_every_term_and_eta_stay_in_unit_interval(d, so, to, s_t, tt):
    e = eta(d, so, to, s_t, tt)
    for v in (e.smoothness, e.safety, e.directness, e.eta):
        assert 0.0 <= v <= 1.0
    assert e.eta == pytest.approx((e.smoothness + e.safety + e.directness) / 3)


def test_eq4_limits():
    assert smoothness(0.0) == 1.0 and smoothness(math.pi / 2) < 0.02
    assert smoothness(0.1) > smoothness(0.5) > smoothness(1.0)
    assert safety(None, None) == 1.0  # no obstacle in the trajectory
    assert safety(0.3, 0.0) == 0.0  # obstacle right on the path
    assert safety(1.0, 1.0) == 0.0  # touching
    assert safety(0.0, 1.0) == pytest.approx(0.5, abs=2e-3)  # 0.69 = ln 2
    assert safety(0.2, 1.0) > safety(0.6, 1.0) and safety(0.2, 1.0) > safety(0.2, 0.3)
    assert directness(None, None) == 0.0 and directness(0.0, 0.0) == 0.0  # target not seen
    assert directness(1.0, 0.0) == 1.0  # target fills the view straight ahead
    assert directness(0.3, math.pi) == 0.0  # target behind
    assert directness(0.3, 0.0) > directness(0.3, 0.5) > directness(0.3, 1.5)
    assert directness(0.5, 0.0) > directness(0.1, 0.0)


def test_straight_approach_to_a_free_target_scores_high():
    e = efficiency_of(scene(ball=(0.5, 0.4)), MotionVector(0.0, 1.0, 0.0), SB, AIBO)
    assert e.smoothness == 1.0 and e.safety == 1.0 and e.directness > 0.9
    assert e.eta > 0.95 > CFG.eta_threshold


def test_sharp_turn_scores_low():
    inst = scene(ball=(0.5, 0.4))
    straight = efficiency_of(inst, MotionVector(0.0, 1.0, 0.0), SB, AIBO)
    sideways = efficiency_of(inst, MotionVector(0.0, 0.0, 1.0), SB, AIBO)  # strafe: 90 deg off the heading
    back = efficiency_of(inst, MotionVector(0.0, -1.0, 0.0), SB, AIBO)  # reverse
    swerve = efficiency_of(inst, MotionVector(1.0, 0.3, 1.0), SB, AIBO)  # turn at full rate while side-stepping
    for t in (sideways, back, swerve):
        assert t.smoothness < 0.05 and t.eta < straight.eta - CFG.improvement_margin
    # spinning on the spot changes the direction by turn_max * one decision period: milder, still below straight
    spin = efficiency_of(inst, MotionVector(1.0, 0.0, 0.0), SB, AIBO)
    assert travel_direction(MotionVector(1.0, 0.0, 0.0), AIBO.walk, CFG.efficiency.decision_period) == pytest.approx(
        AIBO.walk.turn_max * CFG.efficiency.decision_period
    )
    e = CFG.efficiency
    assert spin.smoothness == pytest.approx(math.exp(-e.smoothness_gain * AIBO.walk.turn_max * e.decision_period))
    assert spin.eta < straight.eta


def test_brushing_an_obstacle_scores_low():
    # a big rival right on the path to the ball
    e = efficiency_of(scene(ball=(0.5, 0.4), rivals=[(0.52, 0.6)]), MotionVector(0.0, 1.0, 0.0), SB, AIBO)
    free = efficiency_of(scene(ball=(0.5, 0.4)), MotionVector(0.0, 1.0, 0.0), SB, AIBO)
    assert e.safety < 0.05 and e.eta < free.eta - 0.3  # a third of eta lost: the relative judgment rejects it
    # the same rival far off to the side is safe enough
    side = efficiency_of(scene(ball=(0.5, 0.4), rivals=[(0.0, 0.05)], pan=0.9), MotionVector(0.0, 1.0, 0.0), SB, AIBO)
    assert side.safety > 0.5


def test_standing_still_is_not_direct_and_a_far_ball_can_still_score():
    inst = scene(ball=(0.5, 0.005))  # a ball about 2 m away: normalized area 0.005
    walk = efficiency_of(inst, MotionVector(0.0, 1.0, 0.0), SB, AIBO)
    still = efficiency_of(inst, MotionVector(), SB, AIBO)
    spin = efficiency_of(inst, MotionVector(0.3, 0.0, 0.0), SB, AIBO)
    assert still.directness == 0.0 and spin.directness == 0.0
    assert walk.directness > 0.4 and walk.eta > 0.8 > still.eta  # sqrt(area): a good approach scores from afar
    half = efficiency_of(inst, MotionVector(0.0, 0.5, 0.0), SB, AIBO)
    assert half.directness == pytest.approx(walk.directness / 2)


def test_a_behaviour_without_target_reaches_the_full_range():
    avoid = behaviour("avoid_robot")
    assert avoid.target is None
    inst = InputInstance((("rival1", SceneObject("rival", 0.0, 0.5, 0.05)),), 1.0, 0.5)  # far to the left: off the path
    e = efficiency_of(inst, MotionVector(0.0, 1.0, 0.0), avoid, AIBO)
    assert e.directness is None and e.eta == pytest.approx((e.smoothness + e.safety) / 2) and e.eta > 0.9


def test_smoothness_against_a_previous_motion():
    inst = scene(ball=(0.5, 0.4))
    same = efficiency_of(inst, MotionVector(0.0, 0.0, 1.0), SB, AIBO, previous_motion=MotionVector(0.0, 0.0, 1.0))
    assert same.smoothness == pytest.approx(1.0)
    reverse = efficiency_of(inst, MotionVector(0.0, -1.0, 0.0), SB, AIBO, previous_motion=MotionVector(0.0, 1.0, 0.0))
    assert reverse.smoothness < 1e-3


# -- retain --------------------------------------------------------------------------------------


def test_retain_only_above_the_threshold_and_persisted(tmp_path):
    path = tmp_path / "cb.sqlite"
    cb = Casebase.open(path, SB)
    inst = scene(ball=(0.5, 0.4))
    c = Case("seek_ball", inst, Solution.move(0.0, 1.0, 0.0), provenance=Provenance.OWN_EXPERIENCE, timestamp=3.0)
    thr = CFG.eta_threshold
    low = retain(cb, c, thr)  # equal is not larger
    assert not low.retained and low.case_id is None and len(cb) == 0
    hi = retain(cb, c, thr + 0.01)
    assert hi.retained and len(cb) == 1 and cb.get(hi.case_id).efficiency == pytest.approx(thr + 0.01)
    assert retain(cb, dataclasses.replace(c, efficiency=0.99)).retained
    assert not retain(cb, c, 0.9, threshold=0.95).retained
    with pytest.raises(CaseError, match="needs an efficiency"):
        retain(cb, c)
    with pytest.raises(CaseError, match="within \\[0, 1\\]"):
        retain(cb, c, 1.5)
    # persisted at once: a second reader sees both retained cases without any close
    other = Casebase.open(path, "seek_ball")
    assert len(other) == 2 and {x.provenance for x in other} == {Provenance.OWN_EXPERIENCE}
    other.close()
    cb.close()
