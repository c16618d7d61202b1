"""Camera projection: optical axis, field-of-view clipping, occlusion, kinds, tags, order, noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from field_server.camera import CameraRig
from field_server.config import load_config
from field_server.sim import FieldSimulation
from team_runtime.messages import ObjectKind
from team_runtime.specs import load_pitch, load_robot

B1, B2, R1, R2 = ("blue", 1), ("blue", 2), ("red", 1), ("red", 2)


def quiet(pitch, robots, overrides=None, seed=0):
    return FieldSimulation(load_pitch(pitch), robots=[(t, n, load_robot(m)) for t, n, m in robots], config=load_config(noise=False, overrides=overrides), seed=seed)


def objs(sim, rid=B1):
    return sim.perceptions()[rid].objects


@pytest.mark.parametrize("model,pitch,d", [("nao", "spl", 1.5), ("nao", "spl", 3.0), ("aibo-ers7", "four-legged", 1.0), ("aibo-ers7", "four-legged", 0.4)])
def test_a_ball_on_the_optical_axis_projects_to_the_centre_with_the_analytic_area(model, pitch, d):
    sim = quiet(pitch, [("blue", 1, model)])
    spec = load_robot(model)
    fwd = spec.camera.forward
    r, h = sim.pitch.ball_radius, spec.camera.height
    nod = math.atan2(h - r, d)  # pitch the optical axis down onto the ball's centre
    sim.place(ball=(fwd + d, 0.0), robots={B1: (0.0, 0.0, 0.0)}, heads={B1: (0.0, nod)})
    (ball,) = [o for o in objs(sim) if o.kind is ObjectKind.BALL]
    assert (ball.u, ball.v) == pytest.approx((0.5, 0.5), abs=1e-12)
    D2 = d * d + (h - r) ** 2
    area = math.pi * r * r / (D2 - r * r) / (4 * math.tan(spec.camera.hfov / 2) * math.tan(spec.camera.vfov / 2))
    assert ball.area == pytest.approx(area, rel=1e-12)
    assert not ball.clipped


def test_image_directions_u_right_v_down():
    sim = quiet("spl", [("blue", 1, "nao")])
    sim.place(ball=(1.5, 0.3), robots={B1: (0.0, 0.0, 0.0)}, heads={B1: (0.0, 0.2)})
    left = [o for o in objs(sim) if o.kind is ObjectKind.BALL][0]
    assert left.u < 0.5  # a ball to the robot's left appears left in the image
    sim.place(ball=(1.0, 0.0))
    near = [o for o in objs(sim) if o.kind is ObjectKind.BALL][0]
    sim.place(ball=(2.5, 0.0))
    far = [o for o in objs(sim) if o.kind is ObjectKind.BALL][0]
    assert near.v > far.v  # nearer on the ground = lower in the image
    assert near.area > far.area
    # turning the head left moves the ball to the right of the image
    sim.place(ball=(1.5, 0.0), heads={B1: (0.3, 0.2)})
    assert [o for o in objs(sim) if o.kind is ObjectKind.BALL][0].u > 0.5


def test_an_object_at_the_edge_of_the_field_of_view_is_clipped_and_beyond_it_omitted():
    sim = quiet("spl", [("blue", 1, "nao")])
    spec = load_robot("nao")
    fwd = spec.camera.forward
    d = 1.5
    full = None
    # camera level (nod 0): a ball at bearing b from the lens has its centre at u = 1/2 - tan(b) / (2 tan(hfov / 2))
    for bearing, expect in [(0.0, "whole"), (-spec.camera.hfov / 2, "clipped"), (-spec.camera.hfov / 2 - 0.1, "gone")]:
        ball = (fwd + d * math.cos(bearing), d * math.sin(bearing))
        sim.place(ball=ball, robots={B1: (0.0, 0.0, 0.0)}, heads={B1: (0.0, 0.0)})
        balls = [o for o in objs(sim) if o.kind is ObjectKind.BALL]
        if expect == "whole":
            (full,) = balls
            assert not full.clipped and full.u == pytest.approx(0.5)
        elif expect == "clipped":
            (b,) = balls  # the centre is on the right edge: the left half is visible
            assert b.clipped
            assert 0.97 < b.u < 1.0
            assert b.area < 0.7 * full.area
        else:
            assert balls == []


def test_a_robot_behind_another_is_occluded():
    sim = quiet("four-legged", [("blue", 1, "aibo-ers7"), ("red", 1, "aibo-ers7"), ("red", 2, "aibo-ers7")])
    put = lambda r2y: sim.place(  # noqa: E731
        ball=(-2.0, 1.8), robots={B1: (-1.5, 0.0, 0.0), R1: (-0.5, 0.0, math.pi), R2: (0.5, r2y, math.pi)}, heads={B1: (0.0, 0.0)}
    )
    put(0.0)
    rivals = [o for o in objs(sim) if o.kind is ObjectKind.RIVAL]
    assert len(rivals) == 1 and not rivals[0].clipped  # red/2 wholly hidden behind red/1
    # partly behind: clipped, and smaller than when nothing is in the way
    put(0.15)
    near, far = sorted([o for o in objs(sim) if o.kind is ObjectKind.RIVAL], key=lambda o: -o.area)
    assert far.clipped and not near.clipped
    sim.place(robots={R1: (-0.5, 1.5, math.pi)})
    alone = max([o for o in objs(sim) if o.kind is ObjectKind.RIVAL and abs(o.u - far.u) < 0.2], key=lambda o: o.area)
    assert far.area < alone.area
    assert far.u < alone.u  # red/2 stands to the left of red/1: its visible part is its left part


def test_a_ball_behind_a_robot_is_hidden_and_beside_it_seen():
    sim = quiet("spl", [("blue", 1, "nao"), ("red", 1, "nao")])
    sim.place(ball=(2.0, 0.0), robots={B1: (0.0, 0.0, 0.0), R1: (1.0, 0.0, math.pi)}, heads={B1: (0.0, 0.2)})
    assert not [o for o in objs(sim) if o.kind is ObjectKind.BALL]
    sim.place(ball=(2.0, 0.6))
    assert [o for o in objs(sim) if o.kind is ObjectKind.BALL]


def test_mates_rivals_goal_tags_and_the_fixed_order():
    robots = [("blue", 1, "aibo-ers7"), ("blue", 2, "aibo-ers7"), ("red", 1, "aibo-ers7"), ("red", 2, "aibo-ers7")]
    sim = quiet("four-legged", robots)
    sim.place(
        ball=(-0.3, 0.0),
        robots={B1: (-1.8, 0.0, 0.0), B2: (0.4, 0.5, 0.0), R1: (0.9, -0.4, math.pi), R2: (-0.1, -0.6, math.pi)},
        heads={B1: (0.0, 0.0), R1: (0.0, 0.0)},
    )
    seen = objs(sim, B1)
    kinds = [o.kind for o in seen]
    order = [ObjectKind.BALL, ObjectKind.MATE, ObjectKind.RIVAL, ObjectKind.GOAL, ObjectKind.BEACON]
    assert kinds == sorted(kinds, key=order.index)
    assert kinds.count(ObjectKind.MATE) == 1 and kinds.count(ObjectKind.RIVAL) == 2
    rivals = [o for o in seen if o.kind is ObjectKind.RIVAL]
    assert rivals[0].area > rivals[1].area  # nearer first
    goals = [o for o in seen if o.kind is ObjectKind.GOAL]
    assert [g.tag for g in goals] == ["goal_opponent"]  # blue faces +x, the goal it attacks
    assert all(o.tag == "" for o in seen if o.kind in (ObjectKind.BALL, ObjectKind.MATE, ObjectKind.RIVAL))
    # red/1 faces -x: the goal there is the one it attacks too; blue robots are its rivals
    red = objs(sim, R1)
    assert [g.tag for g in red if g.kind is ObjectKind.GOAL] == ["goal_opponent"]
    assert {o.kind for o in red} >= {ObjectKind.RIVAL}
    # a red robot looking at the +x goal sees its own goal
    sim.place(robots={R1: (0.9, -0.4, 0.0)})
    assert "goal_own" in [g.tag for g in objs(sim, R1) if g.kind is ObjectKind.GOAL]


def test_beacons_carry_their_pitch_tag():
    sim = quiet("four-legged", [("blue", 1, "aibo-ers7")])
    b = sim.pitch.beacons[0]
    sim.place(ball=(-2.0, -1.5), robots={B1: (b.x - 1.5, b.y - 0.5, math.atan2(0.5, 1.5))}, heads={B1: (0.0, 0.0)})
    tags = [o.tag for o in objs(sim) if o.kind is ObjectKind.BEACON]
    assert b.tag in tags


def test_pixel_noise_and_miss_rate_follow_the_configuration():
    base = {"camera": {"pixel_noise_px": 2.0, "area_noise_frac": 0.0, "miss_rate": 0.0}}
    sim = FieldSimulation(load_pitch("spl"), robots=[("blue", 1, load_robot("nao"))], config=load_config(overrides=base), seed=4)
    sim.place(ball=(1.55, 0.0), robots={B1: (0.0, 0.0, 0.0)}, heads={B1: (0.0, math.atan2(0.45, 1.5))})
    us = []
    for _ in range(300):
        sim._invalidate()
        us.append([o.u for o in objs(sim) if o.kind is ObjectKind.BALL][0])
    sigma = 2.0 / load_robot("nao").camera.width_px
    assert np.mean(us) == pytest.approx(0.5, abs=3 * sigma / math.sqrt(300) * 2)
    assert np.std(us) == pytest.approx(sigma, rel=0.15)
    miss = FieldSimulation(load_pitch("spl"), robots=[("blue", 1, load_robot("nao"))], config=load_config(overrides={"camera": {"miss_rate": 0.3}}), seed=4)
    miss.place(ball=(1.55, 0.0), robots={B1: (0.0, 0.0, 0.0)}, heads={B1: (0.0, math.atan2(0.45, 1.5))})
    seen = 0
    for _ in range(400):
        miss._invalidate()
        seen += any(o.kind is ObjectKind.BALL for o in objs(miss))
    assert seen / 400 == pytest.approx(0.7, abs=0.07)


def test_occlusion_area_and_centroid_are_the_exact_box_minus_union():
    """The vectorised union of several overlapping boxes against a fine raster."""
    rng = np.random.default_rng(11)
    n, m = 3, 6
    g = 600
    grid = (np.arange(g) + 0.5) / g
    for _ in range(20):
        lo_box = rng.uniform(0.0, 0.5, size=(2, n, m))
        hi_box = lo_box + rng.uniform(0.1, 0.5, size=(2, n, m))
        cb = np.empty((4, n, m))
        cb[0], cb[1], cb[2], cb[3] = lo_box[0], hi_box[0], lo_box[1], hi_box[1]
        tri = [(i, j, k) for i in range(n) for j in range(m) for k in range(m) if j != k and rng.random() < 0.4]
        ii, jj, kk = (np.array(x) for x in zip(*tri))
        lo = np.maximum(cb[0::2, ii, jj], cb[0::2, ii, kk])
        hi = np.minimum(cb[1::2, ii, jj], cb[1::2, ii, kk])
        hit = (hi[0] > lo[0]) & (hi[1] > lo[1])
        t = (ii * m + jj)[hit]
        area = (cb[1] - cb[0]) * (cb[3] - cb[2])
        va = area.copy()
        cu, cv = 0.5 * (cb[0] + cb[1]), 0.5 * (cb[2] + cb[3])
        CameraRig._occlude(t, lo[:, hit], hi[:, hit], cb, va, cu, cv)
        for i, j in {(int(a), int(b)) for a, b in zip(ii[hit], jj[hit])}:
            U = cb[0, i, j] + grid * (cb[1, i, j] - cb[0, i, j])
            V = cb[2, i, j] + grid * (cb[3, i, j] - cb[2, i, j])
            UU, VV = np.meshgrid(U, V, indexing="ij")
            cov = np.zeros_like(UU, dtype=bool)
            for k in kk[hit][(ii[hit] == i) & (jj[hit] == j)]:
                cov |= (UU > cb[0, i, k]) & (UU < cb[1, i, k]) & (VV > cb[2, i, k]) & (VV < cb[3, i, k])
            free = ~cov
            assert va[i, j] == pytest.approx(area[i, j] * free.mean(), abs=area[i, j] * 4 / g)
            if free.mean() > 0.05:
                assert cu[i, j] == pytest.approx(UU[free].mean(), abs=0.01)
                assert cv[i, j] == pytest.approx(VV[free].mean(), abs=0.01)


def test_penalized_robots_neither_see_nor_are_seen():
    sim = quiet("spl", [("blue", 1, "nao"), ("red", 1, "nao")])
    sim.place(ball=(3.0, 2.0), robots={B1: (0.0, 0.0, 0.0), R1: (1.0, 0.0, math.pi)}, heads={B1: (0.0, 0.2)})
    assert any(o.kind is ObjectKind.RIVAL for o in objs(sim))
    sim._penalize(1)
    sim._invalidate()
    assert not any(o.kind is ObjectKind.RIVAL for o in objs(sim))
    assert objs(sim, R1) == ()
