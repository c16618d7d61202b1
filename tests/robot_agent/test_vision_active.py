"""Active vision (paper 1 §4.1): head tracking of the needed object and the search-ball motion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from team_runtime.messages import CameraObject, Command, ObjectKind, Perception, Pose2D
from team_runtime.specs import load_pitch, load_robot
from robot_agent.demonstrate.kinsim import KinSim
from robot_agent.vision import ActiveVision, SearchBall, image_ray, load_vision_config, point_to_image

SEED = 7
AIBO = load_robot("aibo-ers7")
PITCH = load_pitch("four-legged")
CFG = load_vision_config()


def perception(t: float, objects=(), pan=0.0, nod=0.2) -> Perception:
    return Perception(int(round(t * 30)), t, "blue", 1, pan, nod, 0.0, 0.0, 0.0, Pose2D(0.0, 0.0, 0.0), tuple(objects))


def angle_between(a, b) -> float:
    a, b = np.asarray(a), np.asarray(b)
    return float(math.acos(min(1.0, a @ b / np.linalg.norm(a) / np.linalg.norm(b))))


def test_tracking_centres_a_seen_ball_and_follows_the_largest():
    av = ActiveVision(AIBO, CFG)
    far = CameraObject(ObjectKind.BALL, 0.2, 0.4, 0.001)
    near = CameraObject(ObjectKind.BALL, 0.8, 0.7, 0.02)
    p = perception(0.0, [far, near], pan=0.1, nod=0.3)
    h = av.step(p, ObjectKind.BALL)
    assert h.mode == "image" and h.turn is None and h.reachable
    # after the move, the camera axis points along the near ball's ray
    assert angle_between(image_ray(0.5, 0.5, h.pan, h.nod, AIBO.camera), image_ray(0.8, 0.7, 0.1, 0.3, AIBO.camera)) < 1e-9
    assert h.pan < 0.1  # the ball was right of centre: pan right


def test_tracking_points_at_an_estimate_when_the_object_is_not_in_view():
    av = ActiveVision(AIBO, CFG, PITCH.ball_radius)
    h = av.step(perception(0.0), ObjectKind.BALL, estimate=(0.6, 0.6))
    assert h.mode == "estimate"
    u, v = point_to_image(0.6, 0.6, PITCH.ball_radius, h.pan, h.nod, AIBO.camera, av.camera_forward)
    assert (u, v) == pytest.approx((0.5, 0.5), abs=1e-9)


def test_targets_stay_within_the_head_limits_and_flag_unreachable():
    av = ActiveVision(AIBO, CFG)
    h = av.step(perception(0.0), ObjectKind.BALL, estimate=(-1.0, 0.1))  # behind, slightly left
    assert AIBO.head.pan_min <= h.pan <= AIBO.head.pan_max
    assert AIBO.head.nod_min <= h.nod <= AIBO.head.nod_max
    assert not h.reachable and h.pan == AIBO.head.pan_max


def test_focus_follows_the_behaviour_table():
    av = ActiveVision(AIBO, CFG)
    assert av.focus_for("seek_ball") is ObjectKind.BALL
    assert av.focus_for("pass") is ObjectKind.MATE
    assert av.focus_for("something_new") is ObjectKind.BALL
    mate = CameraObject(ObjectKind.MATE, 0.3, 0.5, 0.02)
    ball = CameraObject(ObjectKind.BALL, 0.7, 0.5, 0.02)
    h = av.step(perception(0.0, [mate, ball]), av.focus_for("pass"))
    assert h.pan > 0.0  # towards the mate on the left, not the ball on the right
    h = av.step(perception(0.0, [mate]), ObjectKind.GOAL)
    assert h.mode == "idle" and h.nod == pytest.approx(CFG.idle_nod)


def test_search_sweeps_the_pan_range_steps_the_nod_and_turns_late():
    s = SearchBall(AIBO, CFG)
    s.start(10.0, side=-1.0)
    times = np.arange(10.0, 16.0, 1 / 30)
    out = np.array([s.step(t) for t in times])
    pan, nod, turn = out[:, 0], out[:, 1], out[:, 2]
    amp = CFG.pan_fraction * min(-AIBO.head.pan_min, AIBO.head.pan_max)
    assert pan[0] == pytest.approx(0.0)
    assert pan[5] < 0.0  # first towards the side where the ball was last seen (right)
    assert pan.max() == pytest.approx(amp, abs=0.08) and pan.min() == pytest.approx(-amp, abs=0.08)
    assert np.all(np.abs(np.diff(pan)) <= CFG.sweep_speed / 30 + 1e-9)  # constant joint speed
    assert set(np.round(nod, 6)) == set(np.round(CFG.nod_levels, 6))
    assert np.all(turn[times - 10.0 < CFG.turn_delay - 1e-9] == 0.0)
    late = turn[times - 10.0 >= CFG.turn_delay + 1e-9]
    assert late.size and np.all(late == pytest.approx(-CFG.turn_fraction * AIBO.walk.turn_max))
    # deterministic: the same times give the same motion
    s2 = SearchBall(AIBO, CFG)
    s2.start(10.0, side=-1.0)
    assert np.array_equal(out, np.array([s2.step(t) for t in times]))


def test_active_vision_searches_when_lost_towards_the_last_seen_side():
    av = ActiveVision(AIBO, CFG)
    av.step(perception(0.0, [CameraObject(ObjectKind.BALL, 0.1, 0.5, 0.01)]))  # seen on the left
    h = av.step(perception(0.1), ObjectKind.BALL, estimate=(1.0, 0.5), lost=True)
    assert h.mode == "search"
    h = av.step(perception(0.1 + CFG.turn_delay + 0.5), ObjectKind.BALL, lost=True)
    assert h.turn > 0.0  # turning left, where the ball was


def test_search_finds_a_ball_behind_the_robot():
    """Closed loop on the kinematic pitch: head sweep plus body turn bring a ball behind into view."""
    sim = KinSim(AIBO, PITCH, np.random.default_rng(SEED), camera_forward=CFG.camera_forward_for(AIBO))
    sim.add_robot("blue", 1, 0.0, 0.0, 0.0)
    sim.place_ball(-1.2, -0.4)
    av = ActiveVision(AIBO, CFG, PITCH.ball_radius)
    found = None
    for _ in range(30 * 20):
        p = sim.perceive("blue", 1)
        if any(o.kind is ObjectKind.BALL for o in p.objects):
            found = p.sim_time
            break
        h = av.step(p, ObjectKind.BALL, lost=True)
        sim.command(Command(p.tick, "blue", 1, 0.0, 0.0, h.turn or 0.0, h.pan, h.nod))
        sim.step()
    assert found is not None and found < 12.0


def test_reset_forgets_the_last_bearing_and_the_search():
    from robot_agent.vision import ActiveVision
    from team_runtime.specs import load_robot

    av = ActiveVision(load_robot("aibo-ers7"))
    fresh = (av.last_bearing, av.search.t0, av.search.side)
    av.last_bearing = -0.7
    av.search.start(3.0, -1.0)
    av.reset()
    assert (av.last_bearing, av.search.t0, av.search.side) == fresh
