"""The honest oracle (issue 6 item 4): labels are what the field server's physics does."""

import pytest

from team_runtime.apps.experiments.nao_oracle import PRIMITIVES, PhysicsOracle


@pytest.fixture(scope="module")
def oracle():
    return PhysicsOracle(seed=0)


def test_ball_in_front_of_an_empty_goal_is_the_straight_kick(oracle):
    # SPL goal at x = 4.5; the goalie stands far off at the side line, out of the way
    lab = oracle.label((3.2, 0.0), (3.0, 2.8))
    assert lab.skill == "goal_score"
    assert lab.primitive == "straight"
    shots = {o.primitive: o for o in lab.shots}
    assert shots["straight"].success and shots["straight"].result == "goal"
    # the far kicks (60 deg) cannot score from 1.3 m: they were really played and missed
    assert not shots["far_left"].success and not shots["far_right"].success
    assert lab.correct("straight") and not lab.correct("far_left")


def test_a_goalie_on_the_shot_line_blocks_the_straight_kick(oracle):
    lab = oracle.label((2.0, 0.0), (4.2, 0.0))
    shots = {o.primitive: o for o in lab.shots}
    assert shots["straight"].result == "goalie" and not shots["straight"].success
    # from 2.5 m no angled kick finds the goal either: dribble, and the pushes were played
    assert lab.skill == "dribble" and len(lab.pushes) == len(PRIMITIVES)
    assert lab.primitive in lab.successes()
    # close in front of the goalie, the angled kick past it scores
    close = oracle.label((3.6, 0.0), (4.3, 0.1))
    assert close.skill == "goal_score"
    assert close.primitive in ("left", "right", "far_left", "far_right")
    assert not {o.primitive: o for o in close.shots}["straight"].success


def test_labels_are_deterministic(oracle):
    a = oracle.label((2.7, -0.8), (4.1, 0.3))
    b = PhysicsOracle(seed=5).label((2.7, -0.8), (4.1, 0.3))
    assert a == b
