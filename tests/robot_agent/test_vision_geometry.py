"""Camera geometry of robot_agent.vision: pinhole projection, inverse projection, pointing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from team_runtime.messages import CameraObject, ObjectKind
from team_runtime.specs import load_robot
from robot_agent.vision import (
    ConfigError,
    clamp_head,
    head_angles_for_image,
    head_angles_for_point,
    image_ray,
    image_to_plane,
    load_vision_config,
    point_to_image,
    range_from_area,
    robot_blob,
    robot_from_image,
)

SEED = 20240605
AIBO = load_robot("aibo-ers7")
NAO = load_robot("nao")


@pytest.mark.parametrize("spec", [AIBO, NAO], ids=lambda s: s.name)
@pytest.mark.parametrize("fwd", [0.0, 0.13])
def test_projection_round_trip(spec, fwd):
    """point_to_image then image_to_plane gives the point back, for random heads and points."""
    rng = np.random.default_rng(SEED)
    cam, head = spec.camera, spec.head
    checked = 0
    for _ in range(3000):
        pan = rng.uniform(head.pan_min, head.pan_max)
        nod = rng.uniform(max(head.nod_min, 0.0), head.nod_max)
        x, y = rng.uniform(-3, 3), rng.uniform(-3, 3)
        z = rng.uniform(0.0, 0.2)
        uv = point_to_image(x, y, z, pan, nod, cam, fwd)
        if uv is None or not (0 <= uv[0] <= 1 and 0 <= uv[1] <= 1):
            continue
        back = image_to_plane(uv[0], uv[1], pan, nod, cam, z, fwd)
        assert back is not None
        assert back[0] == pytest.approx(x, abs=1e-9)
        assert back[1] == pytest.approx(y, abs=1e-9)
        checked += 1
    assert checked > 100  # enough points fell into the image to mean something


def test_image_centre_meets_ground_at_camera_height_over_tan_nod():
    cam = AIBO.camera
    nod = math.radians(20.0)
    x, y = image_to_plane(0.5, 0.5, 0.0, nod, cam, 0.0)
    assert x == pytest.approx(cam.height / math.tan(nod))
    assert y == pytest.approx(0.0, abs=1e-12)
    # panned left by 30 deg: the same range, bearing +30 deg
    x, y = image_to_plane(0.5, 0.5, math.radians(30), nod, cam, 0.0)
    assert math.atan2(y, x) == pytest.approx(math.radians(30))
    assert math.hypot(x, y) == pytest.approx(cam.height / math.tan(nod))


def test_image_axes_directions():
    """u grows to the right (negative y), v grows downwards (nearer ground)."""
    cam = AIBO.camera
    nod = math.radians(20.0)
    left = image_to_plane(0.2, 0.5, 0.0, nod, cam)
    right = image_to_plane(0.8, 0.5, 0.0, nod, cam)
    assert left[1] > 0.0 > right[1]
    top = image_to_plane(0.5, 0.3, 0.0, nod, cam)
    bottom = image_to_plane(0.5, 0.9, 0.0, nod, cam)
    assert top[0] > bottom[0] > 0.0


def test_rays_above_horizon_or_behind_give_none():
    cam = AIBO.camera
    assert image_to_plane(0.5, 0.5, 0.0, 0.0, cam) is None  # horizontal ray never meets the ground
    assert image_to_plane(0.5, 0.1, 0.0, math.radians(5.0), cam) is None  # above the horizon
    assert point_to_image(-1.0, 0.0, 0.0, 0.0, 0.2, cam) is None  # behind the camera
    with pytest.raises(ValueError, match="finite"):
        image_ray(float("nan"), 0.5, 0.0, 0.0, cam)


def test_head_angles_for_image_centre_the_object():
    rng = np.random.default_rng(SEED + 1)
    cam = AIBO.camera
    for _ in range(50):
        pan, nod = rng.uniform(-1.0, 1.0), rng.uniform(0.0, 0.8)
        u, v = rng.uniform(0.05, 0.95), rng.uniform(0.05, 0.95)
        ray = np.array(image_ray(u, v, pan, nod, cam))
        p2, n2 = head_angles_for_image(u, v, pan, nod, cam)
        centre = np.array(image_ray(0.5, 0.5, p2, n2, cam))
        cosang = ray @ centre / np.linalg.norm(ray) / np.linalg.norm(centre)
        assert cosang == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("fwd", [0.0, 0.13])
def test_head_angles_for_point_centre_the_point(fwd):
    cam = AIBO.camera
    for x, y, z in [(1.0, 0.0, 0.04), (0.5, 0.7, 0.0), (2.0, -1.5, 0.14)]:
        pan, nod = head_angles_for_point(x, y, z, cam, fwd)
        u, v = point_to_image(x, y, z, pan, nod, cam, fwd)
        assert (u, v) == pytest.approx((0.5, 0.5), abs=1e-9)
    with pytest.raises(ValueError, match="finite"):
        head_angles_for_point(float("inf"), 0.0, 0.0, cam)


def test_clamp_head_respects_limits():
    h = AIBO.head
    assert clamp_head(10.0, 10.0, h) == (h.pan_max, h.nod_max)
    assert clamp_head(-10.0, -10.0, h) == (h.pan_min, h.nod_min)
    assert clamp_head(0.1, 0.2, h) == (0.1, 0.2)


def test_range_from_area_inverts_the_pinhole_area():
    cam = AIBO.camera
    w, h, d = 0.25, 0.28, 1.7
    span = 4 * math.tan(cam.hfov / 2) * math.tan(cam.vfov / 2)
    area = w * h / (d * d * span)
    assert range_from_area(area, w, h, cam) == pytest.approx(d)
    assert range_from_area(0.0, w, h, cam) is None


@pytest.mark.parametrize("nod_deg", [5.0, 15.0, 30.0, 45.0])
def test_robot_from_image_inverts_the_box_blob_even_when_the_frame_cuts_it(nod_deg):
    """Near robots are cut by the image edges (feet below the frame with the head level,
    top above it with the head down); the box-model fit still finds their range."""
    cfg = load_vision_config()
    nod = math.radians(nod_deg)
    checked = clipped = 0
    for d in (0.3, 0.45, 0.7, 1.0, 1.5, 2.0, 3.0):
        for bearing in (0.0, 0.3):
            x, y = 0.13 + d * math.cos(bearing), d * math.sin(bearing)
            blob = robot_blob(x, y, bearing, nod, AIBO, cfg)
            if blob is None:
                continue
            est = robot_from_image(blob, bearing, nod, AIBO, cfg)
            assert est is not None
            assert math.hypot(est[0] - x, est[1] - y) < 0.02 * d + 0.02, (d, bearing, blob, est)
            checked += 1
            clipped += blob.clipped
    assert checked >= 4 and (clipped >= 2 or nod_deg < 10.0)


def test_the_plain_centroid_ray_would_be_badly_wrong_for_a_near_robot():
    """Why the fit: with the head level a robot 0.35 m ahead loses its feet below the frame,
    and its visible centroid's ray meets the centroid-height plane far behind it."""
    cfg = load_vision_config()
    fwd = cfg.camera_forward_for(AIBO)
    x = fwd + 0.35
    blob = robot_blob(x, 0.0, 0.0, math.radians(5.0), AIBO, cfg)
    assert blob.clipped
    zc = cfg.robot_centroid_height_fraction * AIBO.body.height
    naive = image_to_plane(blob.u, blob.v, 0.0, math.radians(5.0), AIBO.camera, zc, fwd)
    assert naive is None or naive[0] - x > 0.15
    est = robot_from_image(blob, 0.0, math.radians(5.0), AIBO, cfg)
    assert abs(est[0] - x) < 0.03


def test_robot_from_image_only_takes_robots():
    cfg = load_vision_config()
    with pytest.raises(ValueError, match="mate or rival"):
        robot_from_image(CameraObject(ObjectKind.BALL, 0.5, 0.5, 0.01), 0.0, 0.0, AIBO, cfg)
    assert robot_blob(-2.0, 0.0, 0.0, 0.2, AIBO, cfg) is None  # behind the camera


def test_camera_forward_comes_from_the_config_table():
    cfg = load_vision_config()
    assert cfg.camera_forward_for(AIBO) == pytest.approx(0.13)  # field_server/field.toml estimate
    assert cfg.camera_forward_for(NAO) == pytest.approx(0.05)


def test_bad_vision_config_names_the_key(tmp_path):
    from importlib import resources

    text = (resources.files("robot_agent") / "vision.toml").read_text()
    bad = tmp_path / "vision.toml"
    bad.write_text(text.replace("sweep_speed_deg_s = 120.0", "sweep_speed_deg_s = -1.0"))
    with pytest.raises(ConfigError, match=r"\[search\]\.sweep_speed_deg_s = -1.0: must be float > 0.0"):
        load_vision_config(bad)
    bad.write_text(text.replace('seek_ball = "ball"', 'seek_ball = "banana"'))
    with pytest.raises(ConfigError, match=r"\[focus\]\.seek_ball = .banana.: must be one of .ball., .mate."):
        load_vision_config(bad)
    with pytest.raises(ConfigError, match="does not exist"):
        load_vision_config(tmp_path / "missing.toml")
