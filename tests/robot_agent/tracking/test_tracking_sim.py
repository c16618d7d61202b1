"""Simulated camera sequences for the tracker tests, and a check of the simulation itself.

A ball rolls on the ground with the constant deceleration of docs/design.md ("Robot and field numbers")
(0.35 m/s^2, B-Human ballSpecification.cfg) while the robot walks and turns;
the head points at the true ball; the percept is the true ball projected
through the same pinhole with Gaussian centroid noise in pixels, as a real
camera would produce it, then inverse-projected by the tracker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from robot_agent.tracking import image_point

BALL_DECEL_M_S2 = 0.35  # docs/design.md "Robot and field numbers", B-Human ballSpecification.cfg


@dataclass
class Frame:
    t: float
    truth_robot: tuple[float, float]  # true ball in the robot frame
    odometry: tuple[float, float, float]  # noisy, previous robot frame
    uv: tuple[float, float] | None
    pan: float
    nod: float


def rolling_ball_frames(
    rng: np.random.Generator,
    camera,
    *,
    ball_radius: float,
    seconds: float = 4.0,
    ball0=(2.5, 1.2),
    vel0=(-0.6, -0.4),
    robot_v=0.15,
    robot_w=0.25,
    pixel_sigma=1.0,
    head_sigma=0.0035,
    odom_sigma_frac=0.03,
    occlude: tuple[float, float] | None = None,
) -> list[Frame]:
    dt = 1.0 / camera.frame_rate_hz
    n = int(round(seconds / dt))
    bx, by = ball0
    bvx, bvy = vel0
    rx = ry = rth = 0.0
    frames: list[Frame] = []
    for k in range(n):
        t = k * dt
        # robot motion over the last frame (true), in the previous robot frame
        if k > 0:
            ddx, ddy, ddth = robot_v * dt, 0.0, robot_w * dt
            c, s = math.cos(rth), math.sin(rth)
            rx += c * ddx - s * ddy
            ry += s * ddx + c * ddy
            rth += ddth
            noisy = (
                ddx + rng.normal(0, odom_sigma_frac * abs(ddx) + 1e-6),
                ddy + rng.normal(0, odom_sigma_frac * abs(ddx) + 1e-6),
                ddth + rng.normal(0, odom_sigma_frac * abs(ddth) + 1e-6),
            )
            sp = math.hypot(bvx, bvy)
            if sp > 0:
                ns = max(0.0, sp - BALL_DECEL_M_S2 * dt)
                bx += 0.5 * (bvx + bvx * ns / sp) * dt
                by += 0.5 * (bvy + bvy * ns / sp) * dt
                bvx, bvy = bvx * ns / sp, bvy * ns / sp
        else:
            noisy = (0.0, 0.0, 0.0)
        c, s = math.cos(rth), math.sin(rth)
        lx = c * (bx - rx) + s * (by - ry)
        ly = -s * (bx - rx) + c * (by - ry)
        pan = math.atan2(ly, lx)
        nod = math.atan2(camera.height - ball_radius, math.hypot(lx, ly))
        uv = image_point(lx, ly, ball_radius, pan, nod, camera, camera_forward=camera.forward)
        if uv is not None:
            uv = (
                uv[0] + rng.normal(0, pixel_sigma / camera.width_px),
                uv[1] + rng.normal(0, pixel_sigma / camera.height_px),
            )
        if occlude is not None and occlude[0] <= t < occlude[1]:
            uv = None
        # the tracker gets the measured (noisy) head angles
        frames.append(Frame(t, (lx, ly), noisy, uv, pan + rng.normal(0, head_sigma), nod + rng.normal(0, head_sigma)))
    return frames


def run(tracker, frames):
    """Feed the frames; return arrays (truth, raw or nan, estimate or nan)."""
    truth, raw, est, ests = [], [], [], []
    dt = frames[1].t - frames[0].t
    for f in frames:
        obs = tracker.observe(f.uv[0], f.uv[1], f.pan, f.nod) if f.uv is not None else None
        e = tracker.advance(dt, f.odometry, obs)
        truth.append(f.truth_robot)
        raw.append((obs.x, obs.y) if obs is not None else (math.nan, math.nan))
        est.append((e.x, e.y) if e is not None else (math.nan, math.nan))
        ests.append(e)
    return np.array(truth), np.array(raw), np.array(est), ests


def test_simulated_ball_decelerates_and_stops():
    from team_runtime.specs import load_robot

    cam = load_robot("nao").camera
    frames = rolling_ball_frames(
        np.random.default_rng(0), cam, ball_radius=0.05, seconds=4.0, vel0=(0.7, 0.0), robot_v=0.0, robot_w=0.0
    )
    xs = np.array([f.truth_robot[0] for f in frames])
    # v^2 / (2 a) = 0.49 / 0.7 = 0.7 m of rolling, then at rest
    assert xs[-1] - xs[0] == pytest.approx(0.7**2 / (2 * BALL_DECEL_M_S2), abs=0.01)
    assert xs[-1] == pytest.approx(xs[-10])
    assert all(f.uv is not None for f in frames)
