"""Learning by own experience: the relative judgment and credit assignment (robot_agent.experience)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from robot_agent.cbr import Case, Casebase, InputInstance, MotionVector, Provenance, SceneObject, Solution, adapt, behaviour
from robot_agent.cbr.config import load_config
from robot_agent.experience import ExperienceLearner
from robot_agent.hierarchy import ReactiveOutput
from team_runtime.specs import load_robot

AIBO = load_robot("aibo-ers7")
SB = behaviour("seek_ball")


def inst(x: float, area: float = 0.02) -> InputInstance:
    return InputInstance((("ball", SceneObject("ball", x, 0.6, area)),), 0.5, 0.5)


def output(cb: Casebase, instance: InputInstance) -> ReactiveOutput:
    res = cb.retrieve(instance)
    ad = adapt(res.solution.motion, res.distance, instance, SB, AIBO, cb.config.adapt)
    return ReactiveOutput("seek_ball", True, instance, res, ad, ad.motion)


def test_a_collision_forgets_the_own_cases_retrieved_just_before_and_logs_why(tmp_path):
    path = tmp_path / "cb.sqlite"
    cb = Casebase.open(path, SB)
    demo = cb.add(Case("seek_ball", inst(0.1), Solution.move(0.0, 1.0, 0.0), provenance=Provenance.DEMONSTRATION))
    own = cb.add(Case("seek_ball", inst(0.9), Solution.move(0.0, 1.0, 0.0), efficiency=0.8, provenance=Provenance.OWN_EXPERIENCE))
    old = cb.add(Case("seek_ball", inst(0.5), Solution.move(0.0, 1.0, 0.0), efficiency=0.8, provenance=Provenance.OWN_EXPERIENCE))
    lr = ExperienceLearner("seek_ball", cb, AIBO)
    assert lr.own_ids == {own, old} and lr.blame_window == pytest.approx(1.5)
    fwd = MotionVector(0.0, 1.0, 0.0)
    lr.step(0.0, output(cb, inst(0.5)), fwd)  # `old`: retrieved 3 s before the collision, outside the window
    lr.step(1.0, output(cb, inst(0.1)), fwd)  # the demonstration: never blamed
    lr.step(2.5, output(cb, inst(0.9)), fwd)  # `own`: 0.5 s before
    assert lr.collided(3.0) == [own]
    assert own not in cb.ids() and {demo, old} <= set(cb.ids())
    (ev,) = [e for e in lr.events if e.reason == "forgotten"]
    assert ev.case_id == own and lr.forgotten == 1
    cb.close()
    again = Casebase.open(path, SB)  # the deletion is persisted, with its reason in the revision log
    assert own not in again.ids()
    (rev,) = again.store.revisions("seek_ball")
    assert rev["case_id"] == own and rev["action"] == "forgotten" and "0.50 s before a collision" in rev["reason"]
    assert rev["detail"]["case"]["provenance"] == "own_experience"
    again.close()


def test_an_adaptation_that_gains_nothing_is_not_retained():
    cb = Casebase(SB)
    cb.add(Case("seek_ball", inst(0.1), Solution.move(0.0, 1.0, 0.0), provenance=Provenance.DEMONSTRATION))
    lr = ExperienceLearner("seek_ball", cb, AIBO, novelty_distance=0.0)
    scene = inst(0.9)
    out = output(cb, scene)
    assert out.adaptation.adapted
    # the robot keeps doing exactly what the retrieved case says: the judged eta equals the case's own
    t = 0.0
    while not lr.events:
        lr.step(t, out, out.adaptation.case_motion)
        t += 1 / 30
    (ev,) = lr.events
    assert ev.reason == "no_gain" and ev.case_eta == pytest.approx(ev.eta) and len(cb) == 1


def test_losing_the_target_forgets_the_own_case_that_drove_just_before():
    cb = Casebase(SB)
    own = cb.add(Case("seek_ball", inst(0.9), Solution.move(0.0, 1.0, 0.0), efficiency=0.8, provenance=Provenance.OWN_EXPERIENCE))
    lr = ExperienceLearner("seek_ball", cb, AIBO)
    lr.blame_target_lost = True  # off in the shipped cbr.toml (measured, docs/papers.md, Fig. 11)
    lr.step(1.0, output(cb, inst(0.9)), MotionVector(0.0, 1.0, 0.0))
    lr.lost_target(1.4)
    assert own not in cb.ids() and lr.forgotten == 1
    (rev,) = cb.revisions
    assert "the target left the view" in rev["reason"] and rev["detail"]["failure_at"] == 1.4


def far_demo_casebase() -> Casebase:
    """One demonstrated case far from every test scene (w_PF = 1: the adaptation is the potential field's motion)."""
    cb = Casebase(SB)
    far = InputInstance((("ball", SceneObject("ball", 0.0, 1.0, 0.001)),), 0.0, 0.0)
    cb.add(Case("seek_ball", far, Solution.move(0.0, -1.0, 0.0), provenance=Provenance.DEMONSTRATION))
    return cb


def test_an_episode_that_never_reaches_the_ball_forgets_the_own_cases_used_in_it(tmp_path):
    cb = Casebase.open(tmp_path / "cb.sqlite", SB)
    demo = cb.add(Case("seek_ball", inst(0.1), Solution.move(0.0, 1.0, 0.0), provenance=Provenance.DEMONSTRATION))
    used = cb.add(Case("seek_ball", inst(0.9), Solution.move(0.0, 1.0, 0.0), efficiency=0.8, provenance=Provenance.OWN_EXPERIENCE))
    idle = cb.add(Case("seek_ball", inst(0.5), Solution.move(0.0, 1.0, 0.0), efficiency=0.8, provenance=Provenance.OWN_EXPERIENCE))
    lr = ExperienceLearner("seek_ball", cb, AIBO)
    assert lr.judges_episodes and lr.target_reached == pytest.approx(0.36)  # the shipped cbr.toml [retain]
    fwd = MotionVector(0.0, 1.0, 0.0)
    lr.step(1.0, output(cb, inst(0.9)), fwd)  # `used` drove 9 s before the end: outside any blame window
    lr.step(2.0, output(cb, inst(0.1)), fwd)  # the demonstration: never blamed
    assert lr.collided(2.8) == []  # a collision blames only what was retrieved within 1.5 s (here: the demonstration)
    assert lr.episode_over(10.0, nearest_ball=0.8) == [used]
    assert set(cb.ids()) == {demo, idle}
    (ev,) = [e for e in lr.events if e.reason == "forgotten"]
    assert ev.case_id == used and ev.failure == "episode"
    (rev,) = cb.store.revisions("seek_ball")
    assert rev["case_id"] == used and rev["action"] == "forgotten"
    assert "never reached the ball (nearest estimate 0.80 m" in rev["reason"] and "t = 1.00 s" in rev["reason"]
    assert rev["detail"]["failure_at"] == 10.0
    cb.close()


def test_a_reached_ball_keeps_the_cases_and_each_episode_is_judged_on_its_own():
    cb = Casebase(SB)
    own = cb.add(Case("seek_ball", inst(0.9), Solution.move(0.0, 1.0, 0.0), efficiency=0.8, provenance=Provenance.OWN_EXPERIENCE))
    lr = ExperienceLearner("seek_ball", cb, AIBO)
    lr.step(1.0, output(cb, inst(0.9)), MotionVector(0.0, 1.0, 0.0))
    assert lr.episode_over(5.0, nearest_ball=0.36) == []  # at the threshold: reached
    assert lr.episode_over(9.0, nearest_ball=2.0) == []  # `own` was not used in this episode
    assert own in cb.ids() and lr.forgotten == 0


def test_a_case_retained_in_a_failed_episode_is_forgotten_with_it():
    cb = far_demo_casebase()
    lr = ExperienceLearner("seek_ball", cb, AIBO, novelty_distance=0.0)
    scene = InputInstance((("ball", SceneObject("ball", 0.5, 0.6, 0.2)),), 0.5, 0.5)
    out = output(cb, scene)
    t = 0.0
    while not lr.events:  # the adapted motion (straight at the ball) is executed until it is judged
        lr.step(t, out, out.motion)
        t += 1 / 30
    (ev,) = lr.events
    assert ev.retained and ev.case_id in cb.ids()
    assert lr.episode_over(t, nearest_ball=math.inf) == [ev.case_id]  # the ball was never seen again
    assert ev.case_id not in cb.ids() and len(cb) == 1


def test_every_learning_module_is_judged_by_the_episode_and_the_switch_turns_it_off():
    avoid = Casebase(behaviour("avoid_robot"))
    rival = InputInstance((("rival1", SceneObject("rival", 0.5, 0.5, 0.1)),), 0.5, 0.5)
    own = avoid.add(Case("avoid_robot", rival, Solution.move(0.5, 0.5, 0.0), efficiency=0.7, provenance=Provenance.OWN_EXPERIENCE))
    lr = ExperienceLearner("avoid_robot", avoid, AIBO)
    res = avoid.retrieve(rival)
    lr.step(1.0, ReactiveOutput("avoid_robot", True, rival, res, None, res.solution.motion), MotionVector(0.5, 0.5, 0.0))
    assert lr.judges_episodes and lr.episode_over(5.0, nearest_ball=3.0) == [own]  # a module without a target too
    cb = Casebase(SB, config=dataclasses.replace(load_config(), blame_failed_episode=False))
    own = cb.add(Case("seek_ball", inst(0.9), Solution.move(0.0, 1.0, 0.0), efficiency=0.8, provenance=Provenance.OWN_EXPERIENCE))
    lr = ExperienceLearner("seek_ball", cb, AIBO)
    lr.step(1.0, output(cb, inst(0.9)), MotionVector(0.0, 1.0, 0.0))
    assert not lr.judges_episodes and lr.episode_over(5.0, nearest_ball=3.0) == [] and own in cb.ids()
