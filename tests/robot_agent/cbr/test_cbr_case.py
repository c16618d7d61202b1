"""Cases, behaviour layouts and camera objects -> input instances (paper 1 §3.1, §4.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_agent.cbr import (
    BehaviourLayout,
    Case,
    CaseError,
    ConfigError,
    InputInstance,
    MotionVector,
    Provenance,
    SceneObject,
    SlotSpec,
    Solution,
    behaviour,
    load_behaviours,
)
from team_runtime.messages import CameraObject, ObjectKind
from team_runtime.specs import load_robot

AIBO = load_robot("aibo-ers7")


def cam(kind, u, v, area, clipped=False, tag=""):
    return CameraObject(ObjectKind(kind), u, v, area, clipped, tag)


def test_shipped_behaviours_and_the_paper_layout():
    bs = load_behaviours()
    assert {"seek_ball", "avoid_robot", "go_to_goal"} <= set(bs)
    sb = bs["seek_ball"]
    assert [s.name for s in sb.slots] == ["ball", "mate1", "mate2", "mate3", "rival1", "rival2", "rival3"]
    assert sb.max_robots == 3 and sb.target == "ball" and sb.n_features == 7 * 4 + 2
    assert sb.feature_names[:4] == ("ball.x", "ball.y", "ball.area", "ball.clipped")
    assert sb.feature_names[-2:] == ("head.pan", "head.nod")
    assert "ball" not in {s.kind for s in bs["avoid_robot"].slots}
    assert bs["go_to_goal"].slots[0].role == "opponent"


def test_instance_from_camera_normalizes_and_orders_nearest_first():
    sb = behaviour("seek_ball")
    objs = [
        cam("rival", 0.2, 0.5, 0.05),
        cam("ball", 0.6, 0.8, 0.05),
        cam("rival", 0.7, 0.4, 0.30, clipped=True),
        cam("goal", 0.5, 0.3, 0.2, tag="goal_yellow"),  # not used by seek-ball
        cam("beacon", 0.1, 0.1, 0.01, tag="beacon_pink_yellow"),
    ]
    inst = sb.instance_from_camera(objs, head_pan=0.0, head_nod=math.radians(22.5), head=AIBO.head)
    assert inst.slots == ("ball", "rival1", "rival2")
    r1, r2 = inst.object("rival1"), inst.object("rival2")
    assert (r1.x, r1.area, r1.clipped) == (0.7, 0.30, True) and r2.x == 0.2  # nearest (largest) first
    assert inst.object("ball").area == pytest.approx(0.05 / 0.25)  # area_max of the ball
    assert inst.pan == pytest.approx(0.5)  # symmetric +-88 deg range
    assert inst.nod == pytest.approx((22.5 + 45.0) / 135.0)
    x, mask = sb.vector(inst)
    assert mask == 0b1 | 0b10000 | 0b100000 and sb.mask_string(mask) == "1000110"
    assert np.isnan(x[4:16]).all() and x[19] == 1.0


def test_max_robots_keeps_the_nearest_robots():
    sb = behaviour("seek_ball")
    objs = [cam("mate", 0.1 * k, 0.5, 0.1 * k) for k in range(1, 4)] + [cam("rival", 0.9, 0.5, 0.25)]
    inst = sb.instance_from_camera(objs, 0.0, 0.0, AIBO.head)
    assert inst.slots == ("mate1", "mate2", "rival1")
    assert inst.object("mate1").area == pytest.approx(0.3) and inst.object("mate2").area == pytest.approx(0.2)


def test_roles_resolve_goal_tags_and_are_required():
    gg = behaviour("go_to_goal")
    objs = [cam("goal", 0.3, 0.4, 0.1, tag="goal_blue"), cam("goal", 0.6, 0.4, 0.05, tag="goal_yellow")]
    inst = gg.instance_from_camera(objs, 0.0, 0.0, AIBO.head, roles={"opponent": "goal_yellow"})
    assert inst.object("goal").tag == "goal_yellow" and inst.object("goal").x == 0.6
    with pytest.raises(CaseError, match="needs role 'opponent'"):
        gg.instance_from_camera(objs, 0.0, 0.0, AIBO.head)


def test_bad_head_angles_and_objects_raise_clear_errors():
    sb = behaviour("seek_ball")
    with pytest.raises(CaseError, match="head pan = 120.0 deg is outside the head range"):
        sb.instance_from_camera([], math.radians(120), 0.0, AIBO.head)
    with pytest.raises(CaseError, match="head nod .* not finite"):
        sb.instance_from_camera([], 0.0, math.nan, AIBO.head)
    assert sb.instance_from_camera([], math.radians(88.5), 0.0, AIBO.head).pan == 1.0  # within noise slack: clipped
    with pytest.raises(CaseError, match="object x = 1.5"):
        SceneObject("ball", 1.5, 0.5, 0.1)
    with pytest.raises(CaseError, match="kind 'puck'"):
        SceneObject("puck", 0.5, 0.5, 0.1)
    with pytest.raises(CaseError, match="holds kind 'mate', got 'rival'"):
        sb.vector(InputInstance((("mate1", SceneObject("rival", 0.5, 0.5, 0.1)),)))


def test_case_validation_and_dict_round_trip():
    inst = InputInstance({"ball": SceneObject("ball", 0.1, 0.2, 0.3, True)}, 0.4, 0.6)
    c = Case("seek_ball", inst, Solution.move(0.5, -1.0, 0.25), 0.8, Provenance.OWN_EXPERIENCE, 12.5)
    assert Case.from_dict(c.to_dict()) == c
    hi = Case("striker", InputInstance(scalars={"ball_near": 0.5}), Solution.activate("dribble", {"seek_ball": 0.7, "avoid_robot": 0.3}))
    assert Case.from_dict(hi.to_dict()) == hi
    with pytest.raises(CaseError, match="motion rotation = 1.5"):
        MotionVector(1.5, 0.0, 0.0)
    with pytest.raises(CaseError, match="exactly one of motion and behaviour"):
        Solution()
    with pytest.raises(CaseError, match="efficiency = 1.2"):
        Case("seek_ball", inst, Solution.move(), efficiency=1.2)
    with pytest.raises(CaseError, match="provenance 'dream'"):
        Case("seek_ball", inst, Solution.move(), provenance="dream")
    with pytest.raises(CaseError, match="weight 'a' = 2.0"):
        Solution.activate("x", {"a": 2.0})


def test_custom_layout_with_scalars_and_behaviour_output():
    lay = BehaviourLayout(
        "dribble",
        (SlotSpec("ball", "ball"),),
        head=False,
        scalars=("seek_active", "goal_seen"),
        output="behaviour",
        discretization=None,
    )
    assert lay.feature_names == ("ball.x", "ball.y", "ball.area", "ball.clipped", "scalar.seek_active", "scalar.goal_seen")
    x, m = lay.vector(InputInstance(scalars={"seek_active": 1.0, "goal_seen": 0.0}))
    assert m == 0 and x[-2:].tolist() == [1.0, 0.0]
    with pytest.raises(CaseError, match="needs scalar 'goal_seen'"):
        lay.vector(InputInstance(scalars={"seek_active": 1.0}))
    assert BehaviourLayout.from_dict(lay.to_dict()) == lay
    with pytest.raises(ConfigError, match="duplicate slot names"):
        BehaviourLayout("x", (SlotSpec("a", "ball"), SlotSpec("a", "ball")))
    with pytest.raises(ConfigError, match="target 'goal'"):
        BehaviourLayout("x", (SlotSpec("a", "ball"),), target="goal")


def test_behaviours_file_errors_name_the_file(tmp_path):
    p = tmp_path / "b.toml"
    p.write_text('[x]\nslots = [{ name = "a", kind = "puck" }]\n')
    with pytest.raises(ConfigError, match=r"b\.toml: \[x\.slots #1\]\.kind = 'puck': must be one of 'ball'"):
        load_behaviours(p)
    p.write_text("[x]\nhead = true\n")
    with pytest.raises(ConfigError, match=r"b\.toml: missing key \[x\]\.slots"):
        load_behaviours(p)
