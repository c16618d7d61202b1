"""The inverse projection matches the field server's forward camera model (field_server/camera.py).

A test may import field_server; robot_agent code must not.
"""

import math

import numpy as np
import pytest

from field_server.camera import K_BALL
from field_server.sim import FieldSimulation
from robot_agent.tracking import BallTracker, ground_point
from team_runtime.specs import load_pitch, load_robot

CASES = [("nao", "spl"), ("aibo-ers7", "four-legged")]


def _robot_frame(pose, bx, by):
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    return c * (bx - pose.x) + s * (by - pose.y), -s * (bx - pose.x) + c * (by - pose.y)


@pytest.mark.parametrize("model,pitch", CASES)
def test_recovers_the_ground_position_of_the_field_servers_projection(model, pitch):
    spec = load_robot(model)
    fwd = spec.camera.forward  # team_runtime/config/robots/*.toml camera.forward_m
    sim = FieldSimulation(load_pitch(pitch), robots=[("blue", 1, spec)], seed=0)
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(300):
        x, y, th = rng.uniform(-1.5, 1.5), rng.uniform(-1.2, 1.2), rng.uniform(-math.pi, math.pi)
        d, a = rng.uniform(0.35, 3.0), rng.uniform(-0.5, 0.5)
        bx, by = x + d * math.cos(th + a), y + d * math.sin(th + a)
        pan = rng.uniform(-0.6, 0.6)
        nod = rng.uniform(max(spec.head.nod_min, 0.0), spec.head.nod_max)
        sim.place(ball=(bx, by), robots={("blue", 1): (x, y, th)}, heads={("blue", 1): (pan, nod)})
        fr = sim.camera_frame(noise=False)
        seen = [s for s in fr.of(0) if s.kind == K_BALL and not s.clipped]
        if not seen:
            continue
        t = sim.truth()
        rt = t.robots[0]
        gp = ground_point(seen[0].u, seen[0].v, rt.head_pan, rt.head_nod, spec.camera,
                          target_height=sim.pitch.ball_radius, camera_forward=fwd)
        assert gp is not None
        want = _robot_frame(rt.pose, t.ball_x, t.ball_y)
        assert (gp.x, gp.y) == pytest.approx(want, abs=1e-6)
        checked += 1
    assert checked > 40  # of 300 draws, those with the whole ball in view


@pytest.mark.parametrize("model,pitch", CASES)
def test_tracker_on_the_field_servers_noisy_perception(model, pitch):
    """With the field's pixel, head and localisation noise a still ball is tracked to a few cm."""
    spec = load_robot(model)
    sim = FieldSimulation(load_pitch(pitch), robots=[("blue", 1, spec)], seed=2)
    sim.place(ball=(1.0, 0.3), robots={("blue", 1): (0.0, 0.0, 0.2)}, heads={("blue", 1): (0.1, 0.45)})
    tracker = BallTracker.for_robot(spec, ball_radius=sim.pitch.ball_radius)
    raw_err, est = [], None
    for _ in range(60):
        p = sim.perceptions()[("blue", 1)]
        est = tracker.step(p)
        t = sim.truth()
        want = _robot_frame(t.robots[0].pose, t.ball_x, t.ball_y)
        if tracker.last_observation is not None:
            raw_err.append(math.dist((tracker.last_observation.x, tracker.last_observation.y), want))
        sim.step()
    assert len(raw_err) == 60 and est is not None and not est.lost
    err = math.dist((est.x, est.y), want)
    assert err < 0.05
    assert err < np.mean(raw_err)
