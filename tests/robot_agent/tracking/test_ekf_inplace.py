"""The EKF's in-place model matrices and measurement buffers give exactly what building them anew each step gives."""

from __future__ import annotations

import math

import numpy as np

from robot_agent.tracking import BallTracker
from robot_agent.tracking.config import load_tracker_config
from robot_agent.tracking.ekf import JointPolarEKF, _q_axis, _rot
from robot_agent.world import RobotBall
from team_runtime.specs import load_robot


def reference_predict(flt: JointPolarEKF, dt: float, dx: float, dy: float, dtheta: float) -> None:
    """The model built anew (fresh arrays) and handed to filterpy."""
    r = _rot(-dtheta)
    f = np.zeros((4, 4))
    f[:2, :2] = r
    f[:2, 2:] = r * dt
    f[2:, 2:] = r
    b = np.zeros((4, 2))
    b[:2, :] = -r
    q1 = _q_axis(dt, flt.config.accel_sigma)
    q = np.zeros((4, 4))
    q[np.ix_([0, 2], [0, 2])] = q1
    q[np.ix_([1, 3], [1, 3])] = q1
    rng = math.hypot(float(flt.ekf.x[0]), float(flt.ekf.x[1]))
    q[0, 0] += flt._odom_pos_var(dx, dy, dtheta, rng)
    q[1, 1] += flt._odom_pos_var(dx, dy, dtheta, rng)
    flt.ekf.F, flt.ekf.B, flt.ekf.Q = f, b, q
    flt.ekf.predict(u=np.array([dx, dy]))


def reference_update(flt: JointPolarEKF, obs) -> None:
    """The measurement, its noise and the model functions as fresh arrays, handed to filterpy."""
    z, rm = flt._z(obs)
    flt.ekf.update(z, flt.h_jacobian, flt.hx, R=rm, args=(obs.sensor_x,), hx_args=(obs.sensor_x,), residual=flt.residual)


def test_inplace_predict_is_bit_identical_to_fresh_matrices():
    cfg = load_tracker_config()
    tracker = BallTracker.for_robot(load_robot("aibo-ers7"), ball_radius=0.04)
    a, b = JointPolarEKF(cfg), JointPolarEKF(cfg)
    obs = tracker.observation_from_point(1.2, -0.4)
    a.initialize(obs)
    b.initialize(obs)
    rng = np.random.default_rng(3)
    for k in range(200):
        dt, dx, dy, dth = 1 / 30, *(float(v) for v in rng.normal(0.0, [0.01, 0.005, 0.05]))
        a.predict(dt, dx, dy, dth)
        reference_predict(b, dt, dx, dy, dth)
        if k % 3 == 0:
            o = tracker.observation_from_point(*(float(v) for v in rng.uniform([0.3, -1.0], [2.0, 1.0])))
            a.update(o)
            reference_update(b, o)
            # what filterpy keeps of the update is its own copy, not a reused buffer
            assert np.array_equal(a.ekf.z, b.ekf.z) and np.array_equal(a.ekf.y, b.ekf.y) and np.array_equal(a.ekf.K, b.ekf.K)
            assert a.ekf.z is not a._zb and a.ekf.y is not a._hxb
        assert np.array_equal(a.ekf.x, b.ekf.x) and np.array_equal(a.ekf.P, b.ekf.P)
    assert a.position() == (float(a.ekf.x[0]), float(a.ekf.x[1]))


def test_world_takes_the_trackers_estimate_as_the_constructor_would():
    tracker = BallTracker.for_robot(load_robot("aibo-ers7"), ball_radius=0.04)
    tb = tracker.advance(0.0, (0.0, 0.0, 0.0), tracker.observation_from_point(0.8, 0.3))
    tb = tracker.advance(1 / 30, (0.01, 0.0, 0.02), None)
    fast = RobotBall.from_any(tb)
    checked = RobotBall(tb.x, tb.y, tb.vx, tb.vy, tb.cov, tb.age, tb.lost)
    assert fast == checked and fast.cov == checked.cov


def test_written_out_nis_equals_the_matrix_quadratic_form():
    """The gate's NIS for the 2 x 2 S, written out, is y @ solve(H P Hᵀ + R, y) to rounding, also for an asymmetric P."""
    flt = JointPolarEKF(load_tracker_config())
    tracker = BallTracker.for_robot(load_robot("aibo-ers7"), ball_radius=0.04)
    rng = np.random.default_rng(7)
    for _ in range(500):
        x = rng.normal(0.0, 1.0, 4) + np.array([1.5, 0.0, 0.0, 0.0])
        a = rng.normal(0.0, 0.3, (4, 4))
        p = a @ a.T + 1e-3 * np.eye(4) + rng.normal(0.0, 1e-4, (4, 4))  # not quite symmetric, as after many updates
        flt.ekf.x, flt.ekf.P = x, p
        obs = tracker.observation_from_point(*(float(v) for v in rng.uniform([0.2, -2.0], [3.0, 2.0])))
        z, rm = flt._z(obs)
        h = flt.h_jacobian(x, obs.sensor_x)
        y = flt.residual(z, flt.hx(x, obs.sensor_x))
        ref = float(y @ np.linalg.solve(h @ p @ h.T + rm, y))
        assert math.isclose(flt.nis(obs), ref, rel_tol=1e-9, abs_tol=1e-12)
