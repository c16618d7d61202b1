"""Inverse projection onto the ground plane (paper 2 §3.1: two rotations and a translation)."""

import math

import numpy as np
import pytest

from robot_agent.tracking import ProjectionError, ground_point, image_point, range_sigma, viewing_ray
from team_runtime.specs import load_robot


@pytest.mark.parametrize("model,fwd", [("nao", 0.0), ("nao", 0.05), ("aibo-ers7", 0.13)])
def test_round_trip_recovers_ground_point(model, fwd):
    cam = load_robot(model).camera
    head = load_robot(model).head
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(400):
        x, y = rng.uniform(0.2, 5.0), rng.uniform(-3.0, 3.0)
        pan = rng.uniform(head.pan_min, head.pan_max)
        nod = rng.uniform(max(head.nod_min, -0.3), head.nod_max)
        uv = image_point(x, y, 0.05, pan, nod, cam, camera_forward=fwd)
        if uv is None or not (0 <= uv[0] <= 1 and 0 <= uv[1] <= 1):
            continue
        gp = ground_point(uv[0], uv[1], pan, nod, cam, target_height=0.05, camera_forward=fwd)
        assert gp is not None
        assert gp.x == pytest.approx(x, abs=1e-9) and gp.y == pytest.approx(y, abs=1e-9)
        # polar coordinates are the lens's own
        assert gp.range == pytest.approx(math.hypot(x - fwd, y))
        assert gp.bearing == pytest.approx(math.atan2(y, x - fwd))
        checked += 1
    assert checked > 50


def test_image_conventions():
    cam = load_robot("nao").camera
    # straight ahead at camera height: image centre
    assert image_point(2.0, 0.0, cam.height, 0.0, 0.0, cam) == pytest.approx((0.5, 0.5))
    # a point to the left appears left of the centre (u < 0.5); a lower point lower (v > 0.5)
    u, v = image_point(2.0, 0.5, 0.0, 0.0, 0.0, cam)
    assert u < 0.5 and v > 0.5
    # the left edge of the image is half the horizontal field of view to the left
    ray = viewing_ray(0.0, 0.5, 0.0, 0.0, cam)
    assert math.atan2(ray[1], ray[0]) == pytest.approx(cam.hfov / 2)
    # nod down positive: the image centre looks down by nod
    ray = viewing_ray(0.5, 0.5, 0.0, 0.3, cam)
    assert math.atan2(-ray[2], ray[0]) == pytest.approx(0.3)
    # pan left positive
    ray = viewing_ray(0.5, 0.5, 0.4, 0.0, cam)
    assert math.atan2(ray[1], ray[0]) == pytest.approx(0.4)
    # behind the camera: no image point
    assert image_point(-1.0, 0.0, 0.0, 0.0, 0.0, cam) is None


def test_rays_at_or_above_horizon_miss_the_ground():
    cam = load_robot("nao").camera
    assert ground_point(0.5, 0.5, 0.0, 0.0, cam) is None  # horizontal ray
    assert ground_point(0.5, 0.1, 0.0, 0.0, cam) is None  # upwards
    gp = ground_point(0.5, 0.6, 0.0, 0.0, cam, max_range=1.0)  # shallow ray, far away
    assert gp is None


def test_bad_input_is_named():
    cam = load_robot("nao").camera
    with pytest.raises(ProjectionError, match="target_height"):
        ground_point(0.5, 0.9, 0.0, 0.3, cam, target_height=cam.height + 1)
    with pytest.raises(ProjectionError, match="u must be finite"):
        ground_point(math.nan, 0.9, 0.0, 0.3, cam)
    with pytest.raises(ProjectionError, match="drop"):
        range_sigma(1.0, 0.0, 0.01)


def test_range_sigma_matches_finite_difference():
    drop, r, da = 0.45, 3.0, 1e-6
    a = math.atan2(drop, r)
    r2 = drop / math.tan(a - da)
    assert range_sigma(r, drop, 1.0) == pytest.approx((r2 - r) / da, rel=1e-4)
