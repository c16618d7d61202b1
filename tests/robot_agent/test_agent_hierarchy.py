"""The module hierarchy on hand-made casebases: retrieval per module, weighting, combination."""

from __future__ import annotations


import pytest

from robot_agent.cbr import Case, InputInstance, MotionVector, Provenance, Solution
from robot_agent.hierarchy import (
    Hierarchy,
    HierarchyConfigError,
    HigherOutput,
    ReactiveOutput,
    combine,
    load_hierarchy_config,
    situation,
)
from team_runtime.messages import CameraObject, ObjectKind, Perception, Pose2D
from team_runtime.specs import load_pitch, load_robot

ROBOT = load_robot("aibo-ers7")
CFG = load_hierarchy_config()


def perception(*objects: CameraObject, pan: float = 0.0, nod: float = 0.3) -> Perception:
    return Perception(tick=1, sim_time=0.1, team="blue", number=1, head_pan=pan, head_nod=nod, odom_dx=0.0, odom_dy=0.0,
                      odom_dtheta=0.0, pose=Pose2D(0.0, 0.0, 0.0), objects=tuple(objects))


BALL_LEFT = CameraObject(ObjectKind.BALL, 0.2, 0.6, 0.02)
RIVAL_AHEAD = CameraObject(ObjectKind.RIVAL, 0.5, 0.5, 0.2)
GOAL_AHEAD = CameraObject(ObjectKind.GOAL, 0.5, 0.4, 0.1, tag="goal_opponent")


def hand_made() -> Hierarchy:
    """seek_ball knows one case (ball left → turn left), go_to_goal one (goal ahead → walk)."""
    h = Hierarchy.open(CFG, ROBOT)
    seek = h.module("seek_ball")
    seek.casebase.add(Case("seek_ball", seek.instance(perception(BALL_LEFT)), Solution.move(0.8, 0.3, 0.0)))
    goal = h.module("go_to_goal")
    goal.casebase.add(Case("go_to_goal", goal.instance(perception(GOAL_AHEAD)), Solution.move(0.0, 1.0, 0.0)))
    return h


def test_modules_declare_requires_and_provides():
    h = hand_made()
    assert [m.name for m in h.reactive] == ["seek_ball", "avoid_robot", "go_to_goal"]
    assert all("motion" in m.provides and "behaviour_id" in m.provides for m in h.reactive)
    assert "camera.ball" in h.module("seek_ball").requires
    assert set(h.higher.provides) == {"behaviour_id", "weights"}
    assert h.higher.decl.lower == ("seek_ball", "avoid_robot", "go_to_goal")


def test_reactive_module_reproduces_its_case_exactly_when_the_scene_matches():
    h = hand_made()
    out = h.module("seek_ball").step(perception(BALL_LEFT))
    assert out.active and out.retrieval is not None
    assert out.retrieval.distance == pytest.approx(0.0)
    assert out.adaptation.w_pf == 0.0  # an exact match is not adapted (Eq. 2)
    assert out.motion == MotionVector(0.8, 0.3, 0.0)


def test_only_the_modules_whose_objects_are_in_view_are_active():
    h = hand_made()
    d = h.step(perception(BALL_LEFT), {"have_ball": 0.0})
    active = {o.module: o.active for o in d.lower}
    assert active == {"seek_ball": True, "avoid_robot": False, "go_to_goal": False}
    assert d.behaviour == "seek" and d.dominant == "seek_ball"
    assert d.motion == MotionVector(0.8, 0.3, 0.0)


def test_higher_module_weights_combine_lower_motions_into_a_dribble():
    h = hand_made()
    sit = {"have_ball": 1.0, "rival_near_ball": 0.0, "mate_open": 0.0, "near_goal": 0.0}
    d = h.step(perception(BALL_LEFT, GOAL_AHEAD), sit)
    assert d.behaviour == "dribble"
    w = d.used_weights
    assert w == {"seek_ball": 0.6, "go_to_goal": 1.0}
    seek = next(o for o in d.lower if o.module == "seek_ball").motion
    goal = next(o for o in d.lower if o.module == "go_to_goal").motion
    expected = [(0.6 * a + 1.0 * b) / 1.6 for a, b in zip(seek.as_tuple(), goal.as_tuple())]
    assert d.motion.as_tuple() == pytest.approx(expected)
    assert d.dominant == "go_to_goal"


def test_pass_deactivates_go_to_goal_when_a_rival_presses_and_a_mate_is_open():
    h = hand_made()
    sit = {"have_ball": 1.0, "rival_near_ball": 1.0, "mate_open": 1.0, "near_goal": 0.0}
    d = h.step(perception(BALL_LEFT, GOAL_AHEAD), sit)
    assert d.behaviour == "pass"
    assert d.used_weights["go_to_goal"] == pytest.approx(0.3)
    assert d.used_weights["seek_ball"] == pytest.approx(1.0)


def _out(module, active, motion):
    inst = InputInstance()
    from robot_agent.cbr import Adaptation

    return ReactiveOutput(module, active, inst, None, Adaptation(motion, 0.0, motion, motion), motion)


def test_combine_ignores_inactive_and_zero_weight_modules():
    a = _out("a", True, MotionVector(1.0, 0.0, 0.0))
    b = _out("b", True, MotionVector(-1.0, 1.0, 0.0))
    c = _out("c", False, MotionVector(0.0, -1.0, 1.0))
    hi = HigherOutput("play", "x", {"a": 1.0, "b": 0.0, "c": 1.0}, InputInstance(), None)
    d = combine((a, b, c), hi)
    assert d.motion == MotionVector(1.0, 0.0, 0.0) and d.used_weights == {"a": 1.0}
    hi = HigherOutput("play", "x", {"a": 0.5, "b": 0.5}, InputInstance(), None)
    assert combine((a, b, c), hi).motion.as_tuple() == pytest.approx((0.0, 0.5, 0.0))
    none = combine((c,), hi)
    assert none.motion == MotionVector() and none.dominant == ""


def test_empty_casebase_falls_back_to_the_potential_field():
    h = Hierarchy.open(CFG, ROBOT)
    out = h.module("seek_ball").step(perception(BALL_LEFT))
    assert out.retrieval is None and out.adaptation.w_pf == 1.0
    assert out.motion.rotation > 0  # attracted towards the ball on the left


def test_situation_features():
    pitch = load_pitch("four-legged")
    p = CFG.params
    s = situation(p, pitch, "blue", Pose2D(2.0, 0.0, 0.0), (0.15, 0.0), (2.15, 0.0), mates=[(1.0, 1.0)], rivals=[(2.4, 0.2)])
    assert s == {"have_ball": 1.0, "rival_near_ball": 1.0, "mate_open": 1.0, "near_goal": 1.0}
    s = situation(p, pitch, "red", Pose2D(2.0, 0.0, 0.0), (1.0, 0.5), (2.15, 0.0), mates=[(2.3, 0.1)], rivals=[(2.4, 0.2)])
    assert s == {"have_ball": 0.0, "rival_near_ball": 1.0, "mate_open": 0.0, "near_goal": 0.0}


def test_store_backed_hierarchy_keeps_every_module_in_one_file(tmp_path):
    path = tmp_path / "cb.sqlite"
    h = Hierarchy.open(CFG, ROBOT, path)
    seek = h.module("seek_ball")
    seek.casebase.add(Case("seek_ball", seek.instance(perception(BALL_LEFT)), Solution.move(0.5, 0.5, 0.0)))
    n_manual = len(h.higher.casebase)
    h.close()
    h2 = Hierarchy.open(CFG, ROBOT, path)
    assert len(h2.module("seek_ball").casebase) == 1
    assert len(h2.higher.casebase) == n_manual == len(CFG.higher.manual_cases)  # seeded once, not twice
    assert all(c.provenance is Provenance.MANUAL for c in h2.higher.casebase)
    h2.close()


def test_bad_hierarchy_file_is_named(tmp_path):
    bad = tmp_path / "h.toml"
    bad.write_text('[hierarchy]\nhave_ball_distance_m = -1\n')
    with pytest.raises(HierarchyConfigError, match="have_ball_distance_m"):
        load_hierarchy_config(bad)
    with pytest.raises(HierarchyConfigError, match="does not exist"):
        load_hierarchy_config(tmp_path / "none.toml")


def test_own_experience_cases_are_reused_as_they_are_and_adaptation_can_be_switched_off():
    h = hand_made()
    seek = h.module("seek_ball")
    far = perception(CameraObject(ObjectKind.BALL, 0.8, 0.6, 0.01), RIVAL_AHEAD)  # not the demonstrated scene
    out = seek.step(far)
    assert out.retrieval.distance > seek.casebase.config.adapt.distance_exact and out.adaptation.adapted
    seek.adaptation = False  # the Fig. 11 evaluation: the closest case as it is
    off = seek.step(far)
    assert off.motion == MotionVector(0.8, 0.3, 0.0) and not off.adaptation.adapted
    seek.adaptation = True
    assert seek.casebase.config.adapt.reuse_own_unadapted
    own = Case("seek_ball", seek.instance(perception(CameraObject(ObjectKind.BALL, 0.9, 0.6, 0.01))), Solution.move(-0.5, 0.6, 0.2),
               provenance=Provenance.OWN_EXPERIENCE)
    seek.casebase.add(own)
    reused = seek.step(far)
    assert reused.retrieval.case.provenance is Provenance.OWN_EXPERIENCE and reused.retrieval.distance > 0.0
    assert reused.motion == MotionVector(-0.5, 0.6, 0.2) and not reused.adaptation.adapted


def test_the_higher_module_retrieves_again_once_its_casebase_changes():
    """The play module remembers its last retrieval for an unchanged situation; a change of its cases ends that."""
    hi = Hierarchy.open(CFG, ROBOT).higher
    calls = []
    real = hi.casebase.retrieve
    hi.casebase.retrieve = lambda inst, *a, **k: calls.append(inst) or real(inst, *a, **k)
    lower = ()
    a = hi.step(lower, {"have_ball": 0.0})
    b = hi.step(lower, {"have_ball": 0.0})
    assert len(calls) == 1 and b.retrieval is a.retrieval  # the same situation: remembered
    scal = {s: 0.0 for s in hi.layout.scalars}
    scal["have_ball"] = 1.0
    hi.casebase.add(Case(hi.layout.name, InputInstance(scalars=tuple(sorted(scal.items()))),
                         Solution.activate("dribble", {"seek_ball": 1.0}), provenance=Provenance.MANUAL))
    hi.step(lower, {"have_ball": 0.0})
    assert len(calls) == 2  # the cases changed: retrieved again
    c = hi.step(lower, {"have_ball": 1.0})
    assert len(calls) == 3 and c.behaviour == "dribble"  # another situation: retrieved


def test_a_module_with_nothing_in_view_neither_retrieves_nor_votes():
    h = hand_made()
    goal = h.module("go_to_goal")
    before = goal.retrievals
    out = goal.step(perception(BALL_LEFT))  # no goal in view
    assert not out.active and out.retrieval is None and goal.retrievals == before
    assert out.motion == MotionVector()
    seek = h.module("seek_ball").step(perception(BALL_LEFT))
    assert seek.active and seek.retrieval is not None


def test_a_module_whose_target_kind_is_not_in_the_frame_is_inactive_without_building_its_instance(monkeypatch):
    """No object of the kinds that make a module active: the same inactive answer, and its instance is not built;
    with such an object in the frame (here the own goal, which the opponent-goal slot does not take) it is built."""
    h = hand_made()
    goal = h.module("go_to_goal")
    built = []
    real = goal.layout.instance_from_scene
    monkeypatch.setattr(type(goal.layout), "instance_from_scene",
                        lambda self, scene, roles=None, scalars=None: built.append(self.name) or real(scene, roles, scalars))
    out = goal.step(perception(BALL_LEFT))  # no goal at all in view
    assert not out.active and out.retrieval is None and out.motion == MotionVector() and out.instance.objects == ()
    assert built == []
    own_goal = CameraObject(ObjectKind.GOAL, 0.5, 0.4, 0.1, tag="goal_own")
    out = goal.step(perception(BALL_LEFT, own_goal))
    assert not out.active and built == ["go_to_goal"]  # a goal in view, but not its target: decided on the instance
    out = goal.step(perception(BALL_LEFT, GOAL_AHEAD))
    assert out.active and built == ["go_to_goal", "go_to_goal"]
