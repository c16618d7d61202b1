"""team_runtime.geometry: angle wrap, frames, the pinhole camera and its inverse, head pointing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from team_runtime import geometry as g
from team_runtime.messages import Pose2D
from team_runtime.specs import load_robot

NAO = load_robot("nao").camera
AIBO = load_robot("aibo-ers7").camera


# --------------------------------------------------------------------------- angles


def test_wrap_angle_lands_in_minus_pi_to_pi_and_keeps_the_direction():
    rng = np.random.default_rng(0)
    for a in rng.uniform(-50.0, 50.0, 2000):
        w = g.wrap_angle(float(a))
        assert -math.pi <= w < math.pi
        assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-12)
        assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-12)
    assert g.wrap_angle(0.3) == pytest.approx(0.3, abs=1e-15)  # (a + pi) is rounded: within an ulp of pi
    assert g.wrap_angle(-2.0) == pytest.approx(-2.0, abs=1e-15)


def test_wrap_angle_edge_is_closed_below_open_above():
    assert g.wrap_angle(math.pi) == -math.pi
    assert g.wrap_angle(-math.pi) == -math.pi
    assert g.wrap_angle(3.0 * math.pi) == pytest.approx(-math.pi)
    assert g.wrap_angle(math.nextafter(math.pi, 0.0)) == -math.pi  # a + pi rounds to 2 pi: still in range
    assert g.wrap_angle(math.pi - 1e-12) == pytest.approx(math.pi - 1e-12)


def test_wrap_angle_on_arrays_is_elementwise_and_bit_identical_to_scalars():
    a = np.random.default_rng(1).uniform(-20.0, 20.0, (7, 3))
    w = g.wrap_angle(a)
    assert w.shape == a.shape
    assert all(w.flat[i] == g.wrap_angle(float(a.flat[i])) for i in range(a.size))


def test_angle_distance_is_the_unsigned_smaller_angle():
    assert g.angle_distance(0.1, -0.1) == pytest.approx(0.2)
    assert g.angle_distance(math.pi - 0.1, -math.pi + 0.1) == pytest.approx(0.2)
    assert g.angle_distance(1.0, 1.0 + 4.0 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert g.angle_distance(0.0, math.pi) == pytest.approx(math.pi)


# --------------------------------------------------------------------------- frames


def test_to_field_and_to_robot_known_values_and_round_trip():
    pose = Pose2D(1.0, 2.0, math.pi / 2.0)
    assert g.to_field(pose, 1.0, 0.0) == pytest.approx((1.0, 3.0))  # ahead of a robot facing +y
    assert g.to_field(pose, 0.0, 1.0) == pytest.approx((0.0, 2.0))  # to its left: -x
    assert g.to_robot(pose, 1.0, 3.0) == pytest.approx((1.0, 0.0))
    rng = np.random.default_rng(2)
    for _ in range(200):
        p = Pose2D(*rng.uniform(-4, 4, 2), rng.uniform(-math.pi, math.pi))
        x, y = rng.uniform(-5, 5, 2)
        assert g.to_robot(p, *g.to_field(p, x, y)) == pytest.approx((x, y), abs=1e-12)


def test_pose_transforms_compose_and_invert():
    pose = Pose2D(-1.0, 0.5, 3.0)
    fx, fy, fth = g.pose_to_field(pose, 0.2, -0.1, 0.5)
    assert -math.pi <= fth < math.pi
    assert fth == pytest.approx(g.wrap_angle(3.5))
    assert g.pose_to_robot(pose, fx, fy, fth) == pytest.approx((0.2, -0.1, 0.5), abs=1e-12)


# --------------------------------------------------------------------------- pinhole


def test_focal_lengths_of_a_ninety_degree_camera_are_one_half():
    class Cam:
        hfov = vfov = math.pi / 2.0
        height = 0.3

    assert g.focal_lengths(Cam) == pytest.approx((0.5, 0.5))
    fu, fv = g.focal_lengths(NAO)
    assert fu == 0.5 / math.tan(NAO.hfov / 2.0) and fv == 0.5 / math.tan(NAO.vfov / 2.0)


def test_image_from_tangent_on_arrays():
    u, v = g.image_from_tangent(np.array([0.0, 0.1]), np.array([0.0, -0.1]), 2.0, 3.0)
    assert u.tolist() == pytest.approx([0.5, 0.3]) and v.tolist() == pytest.approx([0.5, 0.8])


def test_nod_rotate_is_a_rotation_and_nod_down_lowers_the_axis():
    depth, up = g.nod_rotate(1.0, 0.0, math.cos(0.3), math.sin(0.3))
    assert math.hypot(depth, up) == pytest.approx(1.0)
    assert up > 0.0  # a point level with the lens is above the optical axis of a camera looking down
    a = np.linspace(0.1, 3.0, 5)
    d2, u2 = g.nod_rotate(a, -0.5, math.cos(0.3), math.sin(0.3))
    assert np.allclose(d2 * d2 + u2 * u2, a * a + 0.25)


def test_camera_point_agrees_with_the_rotation_matrix():
    rng = np.random.default_rng(3)
    for _ in range(50):
        pan, nod = rng.uniform(-1.5, 1.5), rng.uniform(-0.5, 1.0)
        x, y, z = rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(0, 0.6)
        want = g.camera_rotation(pan, nod).T @ np.array([x - 0.05, y, z - NAO.height])
        assert g.camera_point(x, y, z, pan, nod, NAO, 0.05) == pytest.approx(tuple(want), abs=1e-12)


def test_project_centre_directions_and_behind():
    assert g.project(2.0, 0.0, NAO.height, 0.0, 0.0, NAO) == pytest.approx((0.5, 0.5))
    u, v = g.project(2.0, 0.5, 0.0, 0.0, 0.0, NAO)
    assert u < 0.5 and v > 0.5  # left of the axis: left in the image; below the lens: lower
    assert g.project(-1.0, 0.0, 0.0, 0.0, 0.0, NAO) is None
    assert g.project(-1.0, 0.0, 0.0, math.pi, 0.0, NAO) is not None  # head turned round


@pytest.mark.parametrize("cam,fwd", [(NAO, NAO.forward), (AIBO, AIBO.forward)])
def test_image_to_plane_inverts_project(cam, fwd):
    rng = np.random.default_rng(4)
    for _ in range(300):
        pan, nod = rng.uniform(-1.2, 1.2), rng.uniform(0.05, 0.9)
        z = rng.uniform(0.0, 0.9 * cam.height)
        x, y = rng.uniform(0.2, 4.0), rng.uniform(-3.0, 3.0)
        uv = g.project(x, y, z, pan, nod, cam, fwd)
        if uv is None:
            continue
        back = g.image_to_plane(uv[0], uv[1], pan, nod, cam, z, fwd)
        assert back == pytest.approx((x, y), abs=1e-9)


def test_image_ray_is_the_direction_of_the_projected_point():
    x, y, z, pan, nod = 1.5, -0.4, 0.1, -0.3, 0.4
    u, v = g.project(x, y, z, pan, nod, NAO, 0.05)
    r = np.array(g.image_ray(u, v, pan, nod, NAO))
    p = np.array([x - 0.05, y, z - NAO.height])
    assert np.allclose(r / np.linalg.norm(r), p / np.linalg.norm(p), atol=1e-12)
    with pytest.raises(ValueError, match="must be finite"):
        g.image_ray(math.nan, 0.5, 0.0, 0.0, NAO)


def test_ray_plane_misses():
    assert g.ray_plane((1.0, 0.0, 0.0), NAO) is None  # parallel to the ground
    assert g.ray_plane((1.0, 0.0, 0.1), NAO) is None  # rising: meets the ground behind the lens
    assert g.ray_plane((1.0, 0.0, -1.0), NAO, 0.0, 0.1) == pytest.approx((0.1 + NAO.height, 0.0))


# --------------------------------------------------------------------------- head pointing


@pytest.mark.parametrize("cam,fwd", [(NAO, NAO.forward), (AIBO, AIBO.forward)])
def test_head_angles_put_the_point_at_the_image_centre(cam, fwd):
    rng = np.random.default_rng(5)
    for _ in range(100):
        x, y, z = rng.uniform(0.3, 4.0), rng.uniform(-3.0, 3.0), rng.uniform(0.0, 0.5)
        pan, nod = g.head_angles(x, y, z, cam, fwd)
        assert g.project(x, y, z, pan, nod, cam, fwd) == pytest.approx((0.5, 0.5), abs=1e-9)
        assert g.head_angles_for_ray((x - fwd, y, z - cam.height)) == pytest.approx((pan, nod), abs=1e-12)


def test_head_angles_floor_keeps_the_nod_finite_under_the_lens():
    pan, nod = g.head_angles(0.05, 0.0, 0.0, NAO, 0.05, min_range=g.HEAD_MIN_RANGE)
    assert nod == pytest.approx(math.atan2(NAO.height, g.HEAD_MIN_RANGE))
    assert g.head_angles(0.05, 0.0, 0.0, NAO, 0.05)[1] == pytest.approx(math.pi / 2.0)
    with pytest.raises(ValueError, match="must be finite"):
        g.head_angles(math.inf, 0.0, 0.0, NAO)
