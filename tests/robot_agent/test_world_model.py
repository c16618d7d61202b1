"""World model: ball to the field frame, robots from the camera and from mates, expiry, TeamWorld out."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from team_runtime import codec
from team_runtime.messages import BallEstimate, CameraObject, ObjectKind, Perception, Pose2D, SeenRobot, TeamWorld
from team_runtime.specs import load_pitch, load_robot
from robot_agent.demonstrate.kinsim import KinNoise, KinSim
from robot_agent.vision import load_vision_config, robot_blob
from robot_agent.world import RobotBall, World, load_world_config

SEED = 3
AIBO = load_robot("aibo-ers7")
PITCH = load_pitch("four-legged")
VCFG = load_vision_config()
WCFG = load_world_config()
FWD = VCFG.camera_forward_for(AIBO)


def still(t: float, pose=Pose2D(0.0, 0.0, 0.0), objects=(), pan=0.0, nod=0.2, number=1) -> Perception:
    return Perception(int(round(t * 30)), t, "blue", number, pan, nod, 0.0, 0.0, 0.0, pose, tuple(objects))


def rival_at(x: float, y: float, pan=0.0, nod=0.2, kind=ObjectKind.RIVAL) -> CameraObject:
    blob = robot_blob(x, y, pan, nod, AIBO, VCFG, kind)
    assert blob is not None
    return blob


def test_ball_goes_to_the_field_frame_with_rotated_velocity_and_covariance():
    w = World("blue", 1, AIBO)
    pose = Pose2D(1.0, 1.0, math.pi / 2)  # facing +y
    ball = RobotBall(1.0, 0.0, vx=0.5, vy=0.0, cov=((0.04, 0.0), (0.0, 0.01)), age=0.1)
    s = w.step(still(0.0, pose), ball)
    b = s.own_ball
    assert (b.x, b.y) == pytest.approx((1.0, 2.0))
    assert (b.vx, b.vy) == pytest.approx((0.0, 0.5))
    # robot-frame x variance (0.04) became field-frame y variance, plus the pose's share;
    # the heading variance displaces the ball across the line of sight (field x) by its range (1 m)
    P = np.array(s.pose_cov)
    assert b.cov_yy == pytest.approx(0.04 + P[1, 1], rel=1e-9)
    assert b.cov_xx == pytest.approx(0.01 + P[0, 0] + P[2, 2] * 1.0**2, rel=1e-9)
    assert b.age == 0.1 and b.source == "own"
    assert s.ball == b
    assert s.ball_in_robot_frame() == pytest.approx((1.0, 0.0))


def test_ball_input_is_duck_typed_and_validated():
    w = World("blue", 1, AIBO)
    tracked = SimpleNamespace(x=0.5, y=0.2, vx=0.0, vy=0.0, cov=np.eye(2) * 0.01, age=0.0, lost=False)
    assert w.step(still(0.0), tracked).own_ball is not None
    assert w.step(still(0.1), {"x": 0.5, "y": 0.2, "lost": False}).own_ball is not None
    assert w.step(still(0.2), RobotBall(0.5, 0.2, lost=True)).own_ball is None
    state_cov = np.diag([0.01, 0.02, 0.5, 0.5])  # a tracker's 4x4 (x, y, vx, vy) covariance
    assert RobotBall(0.5, 0.2, cov=state_cov).cov == ((0.01, 0.0), (0.0, 0.02))
    with pytest.raises(ValueError, match="cov"):
        RobotBall(0.5, 0.2, cov=((1.0, 0.0),))
    with pytest.raises(ValueError, match="finite"):
        RobotBall(float("nan"), 0.2)
    with pytest.raises(ValueError, match="lacks y"):
        RobotBall.from_any({"x": 1.0})


def test_the_ball_trackers_estimate_is_accepted_as_it_is():
    from robot_agent.tracking.ekf import TrackedBall

    cov = tuple(tuple(0.01 if i == j else 0.0 for j in range(4)) for i in range(4))
    tb = TrackedBall(1.0, 0.5, 0.1, 0.0, cov, 0.2, False, True)
    s = World("blue", 1, AIBO).step(still(0.0, Pose2D(1.0, 0.0, 0.0)), tb)
    assert (s.own_ball.x, s.own_ball.y, s.own_ball.age) == pytest.approx((2.0, 0.5, 0.2))


def test_a_rival_seen_by_the_camera_lands_near_its_true_position():
    """Kinematic pitch with camera noise: rival estimate within 0.15 m after a second of looking."""
    sim = KinSim(AIBO, PITCH, np.random.default_rng(SEED), KinNoise(), camera_forward=FWD)
    sim.add_robot("blue", 1, -1.0, 0.0, 0.0)
    sim.add_robot("red", 1, 0.2, 0.3, math.pi)
    sim.place_ball(2.0, -1.5)  # out of view: only the rival is seen
    w = World("blue", 1, AIBO)
    for _ in range(30):
        s = w.step(sim.perceive("blue", 1))
        sim.step()
    assert len(s.rivals) == 1 and not s.mates
    r = s.rivals[0]
    assert r.team == "red" and r.source == "own"
    assert math.hypot(r.x - 0.2, r.y - 0.3) < 0.15


def test_unseen_tracks_expire_and_missing_in_view_tracks_are_dropped_early():
    w = World("blue", 1, AIBO)
    w.step(still(0.0, objects=[rival_at(1.0, 0.0)]))
    assert len(w.state.rivals) == 1
    # head turned fully left: the rival is out of view, so it stays until stale_after
    t = 0.0
    while t < WCFG.stale_after - 0.1:
        t += 1 / 30
        s = w.step(still(t, pan=1.5))
    assert len(s.rivals) == 1 and s.rivals[0].age == pytest.approx(t, abs=1e-9)
    s = w.step(still(WCFG.stale_after + 0.05, pan=1.5))
    assert s.rivals == ()
    # a rival that should be in view but is not seen goes after misses_to_drop frames
    w.step(still(10.0, objects=[rival_at(1.0, 0.0)]))
    for k in range(WCFG.misses_to_drop - 1):
        assert len(w.step(still(10.0 + (k + 1) / 30)).rivals) == 1
    assert w.step(still(10.0 + WCFG.misses_to_drop / 30)).rivals == ()


def test_repeated_sightings_associate_to_one_track():
    w = World("blue", 1, AIBO)
    for k in range(10):
        s = w.step(still(k / 30, objects=[rival_at(1.0 + 0.02 * (k % 2), 0.0), rival_at(1.4, -0.5)]))
    assert len(s.rivals) == 2


def mate_msg(tick: int, number=2, pose=Pose2D(0.5, -1.0, 0.0), ball=None, robots=(), team="blue") -> TeamWorld:
    return TeamWorld(tick, team, number, pose, ball, tuple(robots), "seek_ball")


def test_mates_from_team_world_messages_expire_and_bad_ones_are_refused():
    w = World("blue", 1, AIBO)
    w.step(still(0.0))
    assert w.receive(mate_msg(1, robots=[SeenRobot("red", 1.5, 1.5)]))
    s = w.step(still(1 / 30))
    assert [(m.number, m.source, m.x, m.y) for m in s.mates] == [(2, "mate:2", 0.5, -1.0)]
    assert [(r.team, r.source, r.x, r.y) for r in s.rivals] == [("red", "seen:2", 1.5, 1.5)]
    assert not w.receive(mate_msg(2, team="red"))  # another team's message
    assert not w.receive(mate_msg(2, number=1))  # our own echo
    assert w.receive(mate_msg(5))
    assert not w.receive(mate_msg(4))  # older than the one we hold
    assert w.rejected == 3
    s = w.step(still(WCFG.mate_stale_after + 0.1))
    assert s.mates == ()


def test_a_mate_seen_by_the_camera_is_not_a_second_robot():
    w = World("blue", 1, AIBO)
    w.step(still(0.0))
    w.receive(mate_msg(1, pose=Pose2D(1.0, 0.0, math.pi)))
    s = w.step(still(1 / 30, objects=[rival_at(1.05, 0.05, kind=ObjectKind.MATE)]))
    assert len(s.mates) == 1 and s.mates[0].source == "mate:2"
    # a mate robot that does not talk to us is still tracked from the camera
    s = w.step(still(2 / 30, objects=[rival_at(1.6, 0.6, kind=ObjectKind.MATE)]))
    assert len(s.mates) == 2 and {m.source for m in s.mates} == {"mate:2", "own"}


def test_lost_own_ball_falls_back_to_the_freshest_mate_ball():
    w = World("blue", 1, AIBO)
    w.step(still(0.0))
    w.receive(mate_msg(1, number=2, ball=BallEstimate(1.0, 1.0, 0.0, 0.0, 0.01, 0.0, 0.01, 0.5)))
    w.receive(mate_msg(1, number=3, ball=BallEstimate(2.0, 1.0, 0.0, 0.0, 0.01, 0.0, 0.01, 0.1)))
    s = w.step(still(0.1), RobotBall(0.3, 0.0, lost=True))
    assert s.own_ball is None
    assert s.ball.source == "mate:3" and (s.ball.x, s.ball.y) == (2.0, 1.0)
    assert s.ball.age == pytest.approx(0.2)
    s = w.step(still(0.2), RobotBall(0.3, 0.0))
    assert s.ball.source == "own"
    # too old mate balls are not used
    s = w.step(still(WCFG.mate_ball_max_age + 0.05), None)
    assert s.ball is None


def test_team_world_message_round_trips_through_the_codec():
    w = World("blue", 1, AIBO)
    with pytest.raises(RuntimeError, match="no world state"):
        w.to_team_world(0)
    w.step(still(0.0, pose=Pose2D(0.3, -0.2, 3.0), objects=[rival_at(1.0, 0.0)]), RobotBall(0.4, 0.1, cov=np.eye(2) * 0.02))
    w.receive(mate_msg(1, robots=[SeenRobot("red", 2.0, 2.0)]))
    w.step(still(1 / 30, pose=Pose2D(0.3, -0.2, 3.0), objects=[rival_at(1.0, 0.0)]), RobotBall(0.4, 0.1))
    msg = w.to_team_world(1, behaviour="seek_ball")
    assert msg.team == "blue" and msg.number == 1 and msg.tick == 1 and msg.behaviour == "seek_ball"
    assert msg.ball is not None
    assert len(msg.robots) == 1  # only what our own camera sees, not the mate's report
    back = codec.decode(codec.encode(msg), expect=TeamWorld)
    assert back == msg
    # a lost ball is not shared
    w.step(still(2 / 30, pose=Pose2D(0.3, -0.2, 3.0)), RobotBall(0.4, 0.1, lost=True))
    assert w.to_team_world(2).ball is None


def test_unknown_team_needs_an_explicit_rival():
    with pytest.raises(ValueError, match="rival team"):
        World("green", 1, AIBO)
    assert World("green", 1, AIBO, rival_team="red").rival_team == "red"


def test_reset_forgets_everything():
    w = World("blue", 1, AIBO)
    w.step(still(5.0, objects=[rival_at(1.0, 0.0)]))
    w.reset()
    assert w.state is None
    s = w.step(still(0.0, pose=Pose2D(2.0, 0.0, 0.0)))  # time may restart after a reset
    assert s.rivals == () and s.pose == Pose2D(2.0, 0.0, 0.0)
