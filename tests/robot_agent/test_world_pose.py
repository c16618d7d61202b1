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


def test_pose_update_is_the_matrix_ekf_update():
    """The written-out 3 x 3 correction equals the textbook EKF in numpy: gate, mean and covariance."""
    cfg = load_world_config()
    pf = PoseFilter(cfg)
    r = np.diag([cfg.loc_sigma_xy**2, cfg.loc_sigma_xy**2, cfg.loc_sigma_theta**2])
    rng = np.random.default_rng(5)
    pf.update(Pose2D(0.0, 0.0, 0.0))
    gated = corrected = 0
    for k in range(400):
        pf.predict(*(float(v) for v in rng.normal(0.0, [0.01, 0.005, 0.03])))
        x, p = pf.x, pf.P
        far = k % 40 == 39  # now and then a measurement the gate refuses
        z = x + (rng.normal(0.0, 1.0, 3) if far else rng.normal(0.0, [0.05, 0.05, 0.05]))
        inn = z - x
        inn[2] = wrap_angle(float(inn[2]))
        s = p + r
        d2 = float(inn @ np.linalg.solve(s, inn))
        accepted = pf.update(Pose2D(*(float(v) for v in z)))
        if d2 > cfg.gate_chi2:
            gated += 1
            assert not accepted or pf.relocalizations  # refused, unless it relocalized
            continue
        corrected += 1
        k_gain = p @ np.linalg.inv(s)
        want_x = x + k_gain @ inn
        want_x[2] = wrap_angle(float(want_x[2]))
        want_p = (np.eye(3) - k_gain) @ p
        assert accepted
        assert np.allclose(pf.x, want_x, rtol=0, atol=1e-12)
        assert np.allclose(pf.P, (want_p + want_p.T) / 2.0, rtol=1e-9, atol=1e-15)
    assert gated >= 5 and corrected >= 300
