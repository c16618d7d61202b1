"""The robot fit's blob-independent grid, shared by the robots of one frame, changes no result."""

from __future__ import annotations

import math

import numpy as np

from robot_agent import vision
from robot_agent.vision import load_vision_config
from team_runtime import geometry
from team_runtime.messages import CameraObject, ObjectKind
from team_runtime.specs import RobotSpec, load_robot
from robot_agent.vision import VisionConfig


def reference_fit(obj: CameraObject, head_pan: float, head_nod: float, robot: RobotSpec, cfg: VisionConfig) -> tuple[float, float] | None:
    if not (obj.area > 0.0):
        return None
    if obj.clipped and min(obj.u, 1.0 - obj.u) < cfg.robot_edge_margin:
        return None  # a sliver at the side edge: a far robot mostly in view or a near one mostly out
    cam, body = robot.camera, robot.body
    ku, kv = geometry.focal_lengths(cam)
    H, h = cam.height, body.height
    w2 = cfg.robot_cross_section_fraction * (body.length + body.width) / 4.0  # half width, m
    cn, sn = math.cos(head_nod), math.sin(head_nod)
    a = cfg.robot_range_grid
    X0, Z0 = geometry.nod_rotate(a, -H, cn, sn)  # depth and height of the bottom edge (z = 0)
    X1, Z1 = geometry.nod_rotate(a, h - H, cn, sn)  # the top edge (z = h)
    ok = np.minimum(X0, X1) > 1e-3
    X0, X1 = np.maximum(X0, 1e-3), np.maximum(X1, 1e-3)
    vb = 0.5 - kv * Z0 / X0
    vt = 0.5 - kv * Z1 / X1
    v0, v1 = np.minimum(vb, vt), np.maximum(vb, vt)
    cv0, cv1 = np.maximum(v0, 0.0), np.minimum(v1, 1.0)
    vis_h = cv1 - cv0
    ok &= vis_h > 0.0
    xm = 0.5 * (X0 + X1)
    hw = (ku * w2) / xm  # half image width of the box
    u = obj.u
    sv, sa = cfg.robot_v_sigma, cfg.robot_log_area_sigma
    row = ((0.5 * (cv0 + cv1) - obj.v) / sv) ** 2
    log_a = math.log(obj.area)
    best = (math.inf, 0, 0.0)
    # the box centre's image column under three hypotheses: not cut sideways,
    # cut by the right edge, cut by the left edge (the visible part's middle is u)
    for hyp in range(3):
        if hyp == 0:
            uc = u
            fit = (hw <= min(u, 1.0 - u)) | (2.0 * hw > 1.0)  # inside, or wider than the frame
            vis_w = np.minimum(2.0 * hw, 1.0)
            if not obj.clipped:
                fit = (hw <= min(u, 1.0 - u)) & (v0 >= 0.0) & (v1 <= 1.0)
        elif not obj.clipped:
            break
        elif hyp == 1:
            uc = 2.0 * u - 1.0 + hw
            fit = (uc + hw > 1.0) & (uc >= hw)
            vis_w = 1.0 - uc + hw
        else:
            uc = 2.0 * u - hw
            fit = (uc < hw) & (uc + hw <= 1.0)
            vis_w = uc + hw
        good = fit & ok
        if not good.any():
            continue
        cost = row + ((np.log(np.maximum(vis_w * vis_h, 1e-12)) - log_a) / sa) ** 2
        cost[~good] = np.inf
        k = int(np.argmin(cost))
        if cost[k] < best[0]:
            best = (float(cost[k]), k, float(uc if hyp == 0 else uc[k]))
    if not math.isfinite(best[0]):
        return None
    _, k, uck = best
    ak = float(a[k])
    bk = (0.5 - uck) * float(xm[k]) / ku  # left of the head axis
    cp, sp = math.cos(head_pan), math.sin(head_pan)
    return (cfg.camera_forward_for(robot) + cp * ak - sp * bk, sp * ak + cp * bk)



def test_fit_with_the_shared_grid_is_bit_identical_to_the_direct_fit():
    robot, cfg = load_robot("aibo-ers7"), load_vision_config()
    rng = np.random.default_rng(11)
    fitted = 0
    for _ in range(150):
        pan, nod = float(rng.uniform(-1.5, 1.5)), float(rng.uniform(-1.2, 0.5))
        for _ in range(3):  # several robots of one frame: one grid
            clipped = bool(rng.integers(0, 2))
            o = CameraObject(ObjectKind.RIVAL, float(rng.uniform()), float(rng.uniform()), float(rng.uniform(1e-4, 0.6)), clipped, "")
            want = reference_fit(o, pan, nod, robot, cfg)
            assert vision._fit_robot(o, pan, nod, robot, cfg) == want
            fitted += want is not None
    assert fitted > 100
