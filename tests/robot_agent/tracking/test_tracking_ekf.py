"""EKF ball tracker (paper 2 §3.1): accuracy, occlusion, loss, odometry, per-axis vs joint."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from test_tracking_sim import rolling_ball_frames, run  # noqa: E402

from robot_agent.tracking import (  # noqa: E402
    BallTracker,
    TrackerConfigError,
    TrackerError,
    load_tracker_config,
    to_field,
)
from team_runtime.messages import CameraObject, ObjectKind, Perception, Pose2D  # noqa: E402
from team_runtime.specs import load_robot  # noqa: E402

BALL_R = 0.05  # SPL ball radius, m (team_runtime/config/pitches/spl.toml)
SETTLE = 10  # frames for the filter to converge before errors are counted


def _rmse(a, b):
    d = np.sum((a - b) ** 2, axis=1)
    return float(np.sqrt(np.nanmean(d)))


@pytest.mark.parametrize("model", ["nao", "aibo-ers7"])
@pytest.mark.parametrize("mode", ["joint", "per_axis"])
def test_ekf_error_below_raw_measurement_on_rolling_ball(model, mode):
    cam = load_robot(model).camera
    raws, ekfs = [], []
    for seed in range(3):
        frames = rolling_ball_frames(np.random.default_rng(seed), cam, ball_radius=BALL_R, ball0=(3.5, 1.8))
        truth, raw, est, _ = run(BallTracker(cam, ball_radius=BALL_R, mode=mode), frames)
        raws.append(_rmse(raw[SETTLE:], truth[SETTLE:]))
        ekfs.append(_rmse(est[SETTLE:], truth[SETTLE:]))
    # the filtered track is clearly better than the raw inverse projection
    assert np.mean(ekfs) < 0.75 * np.mean(raws), (ekfs, raws)


def test_joint_polar_ekf_against_paper_per_axis_filters():
    """Paper 2 filters x and y separately; the joint polar EKF keeps the range/bearing
    correlation that the per-axis filters drop.  On an oblique far ball (45 deg, where
    the Cartesian measurement noise is most correlated) it is at least as accurate;
    both beat the raw measurement."""
    cam = load_robot("nao").camera
    err = {"joint": [], "per_axis": [], "raw": []}
    for seed in range(6):
        for mode in ("joint", "per_axis"):
            frames = rolling_ball_frames(
                np.random.default_rng(seed), cam, ball_radius=BALL_R, ball0=(3.0, 3.0), vel0=(0.3, -0.3),
                robot_v=0.0, robot_w=0.1,
            )
            truth, raw, est, _ = run(BallTracker(cam, ball_radius=BALL_R, mode=mode), frames)
            err[mode].append(_rmse(est[SETTLE:], truth[SETTLE:]))
            if mode == "joint":
                err["raw"].append(_rmse(raw[SETTLE:], truth[SETTLE:]))
    joint, per_axis, raw = (float(np.mean(err[k])) for k in ("joint", "per_axis", "raw"))
    assert joint < 0.6 * raw and per_axis < 0.6 * raw
    assert joint <= per_axis * 1.02, (joint, per_axis)


@pytest.mark.parametrize("mode", ["joint", "per_axis"])
def test_prediction_through_short_occlusion(mode):
    cam = load_robot("nao").camera
    gap = (2.0, 2.6)  # s without the ball
    frames = rolling_ball_frames(
        np.random.default_rng(3), cam, ball_radius=BALL_R, ball0=(1.5, 1.0), vel0=(0.8, -0.5), occlude=gap
    )
    tracker = BallTracker(cam, ball_radius=BALL_R, mode=mode)
    truth, raw, est, ests = run(tracker, frames)
    last_gap = max(i for i, f in enumerate(frames) if gap[0] <= f.t < gap[1])
    first_gap = min(i for i, f in enumerate(frames) if gap[0] <= f.t < gap[1])
    e = ests[last_gap]
    assert e is not None and not e.lost and not e.seen
    assert e.age == pytest.approx(frames[last_gap].t - frames[first_gap - 1].t, abs=1e-9)
    pred_err = math.dist((e.x, e.y), truth[last_gap])
    hold_err = math.dist(raw[first_gap - 1], truth[last_gap])  # keep the last raw measurement
    # the ball rolled ~0.4 m during the gap; the prediction follows it
    assert hold_err > 0.25
    # (the constant-velocity model overshoots the decelerating ball by ~0.5 a t^2 = 6 cm)
    assert pred_err < 0.15 and pred_err < 0.4 * hold_err, (pred_err, hold_err)
    # the uncertainty grew during the gap and shrinks again after it
    p_gap = np.trace(e.position_cov())
    assert p_gap > np.trace(ests[first_gap - 1].position_cov())
    assert np.trace(ests[last_gap + 5].position_cov()) < p_gap


def test_lost_after_timeout_and_reacquired():
    cam = load_robot("nao").camera
    cfg = load_tracker_config().with_(lost_timeout=0.5)
    tracker = BallTracker(cam, ball_radius=BALL_R, config=cfg)
    assert tracker.advance(0.033) is None  # never seen: no estimate
    obs = tracker.observation_from_point(2.0, 0.0)
    assert not tracker.advance(0.033, observation=obs).lost
    states = [tracker.advance(0.1) for _ in range(10)]
    ages = [s.age for s in states]
    assert ages == pytest.approx([0.1 * (k + 1) for k in range(10)])
    assert [s.lost for s in states] == [a > 0.5 for a in ages]
    assert states[-1].lost
    # seen again far away: re-initialised at the new measurement, no longer lost
    back = tracker.advance(0.033, observation=tracker.observation_from_point(-1.0, 2.0))
    assert not back.lost and back.seen and back.age == 0.0
    assert (back.x, back.y) == pytest.approx((-1.0, 2.0))


def test_odometry_compensation_rotates_and_translates_the_ball():
    """Paper 2 prediction model: a still ball seen from a moving robot moves by -dx, -dy, -dtheta."""
    cam = load_robot("nao").camera
    for mode in ("joint", "per_axis"):
        cfg = load_tracker_config().with_(odom_trans_sigma_frac=0.0, odom_rot_sigma_frac=0.0)
        tracker = BallTracker(cam, ball_radius=BALL_R, config=cfg, mode=mode)
        tracker.advance(0.0, observation=tracker.observation_from_point(2.0, 0.0))
        # walk 1 m forward (10 steps), then turn left by 90 degrees: the ball is then 1 m to the right
        for _ in range(10):
            e = tracker.advance(0.0, (0.1, 0.0, 0.0))
        assert (e.x, e.y) == pytest.approx((1.0, 0.0), abs=1e-9)
        for _ in range(9):
            e = tracker.advance(0.0, (0.0, 0.0, math.pi / 18))
        assert (e.x, e.y) == pytest.approx((0.0, -1.0), abs=1e-9), mode


def test_lens_offset_tracker_for_robot():
    spec = load_robot("aibo-ers7")
    tracker = BallTracker.for_robot(spec, ball_radius=0.04)
    assert tracker.camera_forward == pytest.approx(0.13)  # team_runtime/config/robots/aibo-ers7.toml camera.forward_m
    from robot_agent.tracking import image_point

    for _ in range(30):
        uv = image_point(1.0, -0.3, 0.04, -0.3, 0.4, spec.camera, camera_forward=0.13)
        e = tracker.advance(0.033, observation=tracker.observe(uv[0], uv[1], -0.3, 0.4))
    # body-centre coordinates, not the lens's
    assert (e.x, e.y) == pytest.approx((1.0, -0.3), abs=1e-6)


def test_gate_reinitialises_after_a_jump():
    cam = load_robot("nao").camera
    tracker = BallTracker(cam, ball_radius=BALL_R)
    for _ in range(20):
        tracker.advance(0.033, observation=tracker.observation_from_point(1.0, 0.0))
    cfg = tracker.config
    far = tracker.observation_from_point(1.0, 1.5)  # the referee moved the ball
    for k in range(cfg.reinit_after - 1):
        e = tracker.advance(0.033, observation=far)
        assert e.x == pytest.approx(1.0, abs=0.05) and not e.seen
    e = tracker.advance(0.033, observation=far)
    assert e.seen and (e.x, e.y) == pytest.approx((1.0, 1.5))


def test_perception_update_and_field_frame():
    spec = load_robot("nao")
    tracker = BallTracker(spec.camera, ball_radius=BALL_R)
    from robot_agent.tracking import image_point

    pan, nod = 0.2, 0.35
    u, v = image_point(1.2, 0.4, BALL_R, pan, nod, spec.camera, camera_forward=spec.camera.forward)
    pose = Pose2D(1.0, -0.5, math.pi / 2)
    p = Perception(
        tick=1, sim_time=0.5, team="blue", number=1, head_pan=pan, head_nod=nod,
        odom_dx=0.0, odom_dy=0.0, odom_dtheta=0.0, pose=pose,
        objects=(
            CameraObject(ObjectKind.RIVAL, 0.4, 0.5, 0.05),
            CameraObject(ObjectKind.BALL, u, v, 0.01),
        ),
    )
    e = tracker.step(p)
    assert (e.x, e.y) == pytest.approx((1.2, 0.4))
    f = to_field(e, pose)
    # robot at (1, -0.5) facing +y: forward 1.2 -> +y, left 0.4 -> -x
    assert (f.x, f.y) == pytest.approx((0.6, 0.7))
    assert f.cov_xx == pytest.approx(e.cov[1][1]) and f.cov_yy == pytest.approx(e.cov[0][0])
    # time must not go backwards
    with pytest.raises(TrackerError, match="backwards"):
        tracker.step(Perception(**{**{s: getattr(p, s) for s in p.__slots__}, "sim_time": 0.1}))


def test_bad_input_and_config_are_named(tmp_path):
    cam = load_robot("nao").camera
    tracker = BallTracker(cam, ball_radius=BALL_R)
    with pytest.raises(TrackerError, match="dt"):
        tracker.advance(-0.1)
    with pytest.raises(TrackerError, match="odometry"):
        tracker.advance(0.1, (0.0, math.nan, 0.0))
    with pytest.raises(TrackerError, match="ball_radius"):
        BallTracker(cam, ball_radius=1.0)
    with pytest.raises(TrackerError, match="mode"):
        BallTracker(cam, ball_radius=BALL_R, mode="three_axis")
    with pytest.raises(TrackerConfigError, match="lost_timeout"):
        load_tracker_config().with_(lost_timeout=0.0)
    bad = tmp_path / "t.toml"
    bad.write_text('mode = "joint"\n[process]\naccel_sigma_m_s2 = 0.5\n')
    with pytest.raises(TrackerConfigError, match="odom_trans_sigma_frac"):
        load_tracker_config(bad)


def test_a_ball_out_of_view_is_predicted_not_lost():
    """A ball below a NAO's camera (at its feet) is not in view: only max_age makes it lost."""
    cam = load_robot("nao").camera
    cfg = load_tracker_config().with_(lost_timeout=0.5, max_age=2.0)
    tracker = BallTracker(cam, ball_radius=BALL_R, config=cfg, camera_forward=0.05)
    tracker.advance(0.033, observation=tracker.observation_from_point(0.6, 0.0))
    # walking onto the ball: it slips below the image
    for _ in range(10):
        e = tracker.advance(0.1, (0.04, 0.0, 0.0), visible=lambda x, y: tracker.in_view(x, y, 0.0, 0.5))
    assert e.x == pytest.approx(0.2, abs=0.02)
    assert not tracker.in_view(e.x, e.y, 0.0, 0.5)
    assert e.age == pytest.approx(1.0) and not e.lost  # 1 s > lost_timeout, but never in view
    for _ in range(11):
        e = tracker.advance(0.1, visible=lambda x, y: False)
    assert e.age > cfg.max_age and e.lost
    # the same gap with the ball in view is lost after lost_timeout
    t2 = BallTracker(cam, ball_radius=BALL_R, config=cfg, camera_forward=0.05)
    t2.advance(0.033, observation=t2.observation_from_point(1.5, 0.0))
    states = [t2.advance(0.1, visible=lambda x, y: t2.in_view(x, y, 0.0, 0.5)) for _ in range(6)]
    assert t2.in_view(1.5, 0.0, 0.0, 0.5)
    assert [s.lost for s in states] == [False] * 5 + [True]
