"""Own-pose fusion of the world model: self-localization plus odometry (EKF over x, y, theta)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from team_runtime.messages import Command, Perception, Pose2D
from team_runtime.specs import load_pitch, load_robot
from robot_agent.demonstrate.kinsim import KinNoise, KinSim
from robot_agent.world import PoseFilter, World, load_world_config, wrap_angle

SEED = 11
AIBO = load_robot("aibo-ers7")
PITCH = load_pitch("four-legged")


def drive(seed: int, seconds: float = 20.0):
    """A robot walking a slow S-curve; yields (perception, true pose)."""
    sim = KinSim(AIBO, PITCH, np.random.default_rng(seed), KinNoise(pose_xy=0.08, pose_theta=0.06))
    r = sim.add_robot("blue", 1, -1.5, -0.5, 0.2)
    for k in range(int(seconds * 30)):
        p = sim.perceive("blue", 1)
        yield p, (r.x, r.y, r.theta)
        t = k / 30.0
        sim.command(Command(p.tick, "blue", 1, 0.2, 0.0, 0.5 * math.sin(0.4 * t), 0.0, 0.2))
        sim.step()


def test_fusion_beats_raw_localization():
    world = World("blue", 1, AIBO)
    raw, fused, head = [], [], []
    for p, (x, y, th) in drive(SEED):
        s = world.step(p)
        raw.append(math.hypot(p.pose.x - x, p.pose.y - y))
        fused.append(math.hypot(s.pose.x - x, s.pose.y - y))
        head.append(abs(wrap_angle(s.pose.theta - th)) - abs(wrap_angle(p.pose.theta - th)))
    raw_rms = math.sqrt(np.mean(np.square(raw[30:])))
    fused_rms = math.sqrt(np.mean(np.square(fused[30:])))
    assert fused_rms < 0.6 * raw_rms, (fused_rms, raw_rms)
    assert np.mean(head[30:]) < 0.0  # heading error smaller on average too


def test_first_measurement_initializes_and_covariance_shrinks():
    cfg = load_world_config()
    f = PoseFilter(cfg)
    assert not f.initialized
    with pytest.raises(RuntimeError, match="no estimate"):
        f.pose()
    f.predict(0.1, 0.0, 0.0)  # ignored before the first measurement
    f.update(Pose2D(1.0, 2.0, 0.5))
    assert f.pose() == Pose2D(1.0, 2.0, 0.5)
    p0 = np.trace(f.P)
    for _ in range(10):
        f.predict(0.0, 0.0, 0.0)
        f.update(Pose2D(1.0, 2.0, 0.5))
    assert np.trace(f.P) < 0.5 * p0


def test_prediction_composes_odometry_in_the_robot_frame():
    f = PoseFilter(load_world_config())
    f.reset(Pose2D(0.0, 0.0, math.pi / 2))  # facing +y
    f.predict(0.5, 0.1, 0.2)  # 0.5 forward, 0.1 left
    p = f.pose()
    assert (p.x, p.y, p.theta) == pytest.approx((-0.1, 0.5, math.pi / 2 + 0.2))


def test_single_outlier_is_gated_and_a_teleport_relocalizes():
    cfg = load_world_config()
    f = PoseFilter(cfg)
    f.reset(Pose2D(0.0, 0.0, 0.0))
    for _ in range(20):
        f.predict(0.0, 0.0, 0.0)
        f.update(Pose2D(0.0, 0.0, 0.0))
    assert f.update(Pose2D(2.0, 0.0, 0.0)) is False  # one wild measurement: skipped
    assert abs(f.pose().x) < 1e-9
    for k in range(cfg.relocalize_after - 1):
        f.predict(0.0, 0.0, 0.0)
        f.update(Pose2D(2.0, 1.0, 1.0))  # the robot was carried elsewhere
    assert f.pose() == Pose2D(2.0, 1.0, 1.0)
    assert f.relocalizations == 1


def test_heading_wraps_across_pi():
    f = PoseFilter(load_world_config())
    f.reset(Pose2D(0.0, 0.0, math.pi - 0.01))
    for _ in range(30):
        f.predict(0.0, 0.0, 0.0)
        f.update(Pose2D(0.0, 0.0, -math.pi + 0.01))
    assert abs(wrap_angle(f.pose().theta - math.pi)) < 0.011
    assert -math.pi < f.pose().theta <= math.pi


def test_perception_of_another_robot_or_from_the_past_is_refused():
    world = World("blue", 1, AIBO)
    p = Perception(3, 0.1, "blue", 2, 0.0, 0.0, 0.0, 0.0, 0.0, Pose2D(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="blue/2"):
        world.step(p)
    world.step(Perception(3, 0.1, "blue", 1, 0.0, 0.0, 0.0, 0.0, 0.0, Pose2D(0.0, 0.0, 0.0)))
    with pytest.raises(ValueError, match="older"):
        world.step(Perception(2, 0.05, "blue", 1, 0.0, 0.0, 0.0, 0.0, 0.0, Pose2D(0.0, 0.0, 0.0)))


def test_pose_filter_wrap_keeps_its_upper_edge_on_the_shared_wrap():
    """world.wrap_angle is team_runtime.geometry.wrap_angle with -pi moved to +pi: (-pi, pi]."""
    from team_runtime.geometry import wrap_angle as shared

    assert wrap_angle(math.pi) == math.pi and shared(math.pi) == -math.pi
    assert wrap_angle(-math.pi) == math.pi
    for a in (0.3, -2.0, 7.0, -7.0, 3.0 * math.pi + 0.1):
        assert wrap_angle(a) == shared(a)
