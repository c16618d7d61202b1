"""The camera contract: the field server's camera projects, the agent inverts (team_runtime.geometry).

The field server's camera (``field_server/camera.py``, through
``FieldSimulation.perceptions`` as the field process uses it, noise off) puts
the ball into a robot's image; the agent's inverses — the ball tracker's
``ground_point`` and active vision's ``image_to_plane`` — recover its field
position from ``(u, v)`` and the measured head angles, and head pointing
(``head_angles``) centres it.  Both robot models, several poses and head
angles.  Tolerance: 1e-6 m (the two sides share one pinhole; what is left is
float rounding).  This test may import both sides; the packages may not.
"""

from __future__ import annotations

import itertools
import math

import pytest

from field_server.config import load_config
from field_server.sim import FieldSimulation
from robot_agent.tracking import ground_point
from robot_agent.vision import image_to_plane
from team_runtime import geometry
from team_runtime.messages import ObjectKind, Pose2D
from team_runtime.specs import load_pitch, load_robot

TOL_M = 1e-6  #: m, recovered minus true ball position
RID = ("blue", 1)
MODELS = [("nao", "spl"), ("aibo-ers7", "four-legged")]
POSES = [(0.0, 0.0, 0.0), (-1.2, 0.8, 2.5), (0.9, -0.6, -1.9), (0.3, 0.4, math.pi)]
HEADS = [(-0.5, 0.15), (0.0, 0.35), (0.45, 0.55), (0.2, 0.8)]
OFFSETS = [(-0.45, 0.1), (0.0, -0.3), (0.35, 0.6)]  #: (bearing offset from the head's pan, rad; added range, m)


def _sim(pitch: str, model: str) -> FieldSimulation:
    return FieldSimulation(load_pitch(pitch), robots=[(*RID, load_robot(model))], config=load_config(noise=False), seed=0)


@pytest.mark.parametrize("model,pitch", MODELS)
def test_agent_inverse_recovers_field_points_projected_by_the_field_camera(model, pitch):
    spec = load_robot(model)
    cam, fwd = spec.camera, spec.camera.forward
    sim = _sim(pitch, model)
    r = sim.pitch.ball_radius
    checked = 0
    for (x, y, th), (pan, nod), (db, dr) in itertools.product(POSES, HEADS, OFFSETS):
        nod = min(max(nod, spec.head.nod_min), spec.head.nod_max)
        # a ball near where the camera looks: along the head's bearing, at the optical axis' ground range
        rng = (cam.height - r) / math.tan(nod) + dr
        lens = geometry.to_field(Pose2D(x, y, th), fwd, 0.0)
        bx, by = lens[0] + rng * math.cos(th + pan + db), lens[1] + rng * math.sin(th + pan + db)
        sim.place(ball=(bx, by), robots={RID: (x, y, th)}, heads={RID: (pan, nod)})
        per = sim.perceptions()[RID]
        balls = [o for o in per.objects if o.kind is ObjectKind.BALL and not o.clipped]
        if not balls:
            continue
        (o,) = balls
        truth = next(t for t in sim.truth().robots if (t.team, t.number) == RID)
        pose = truth.pose
        gp = ground_point(o.u, o.v, per.head_pan, per.head_nod, cam, target_height=r, camera_forward=fwd)
        assert gp is not None
        assert geometry.to_field(pose, gp.x, gp.y) == pytest.approx((bx, by), abs=TOL_M)
        xy = image_to_plane(o.u, o.v, per.head_pan, per.head_nod, cam, r, fwd)
        assert xy is not None
        assert geometry.to_field(pose, *xy) == pytest.approx((bx, by), abs=TOL_M)
        checked += 1
    assert checked >= 0.6 * len(POSES) * len(HEADS) * len(OFFSETS)  # most balls land wholly in the image


@pytest.mark.parametrize("model,pitch", MODELS)
def test_head_angles_centre_a_field_point_in_the_field_camera(model, pitch):
    spec = load_robot(model)
    cam, fwd = spec.camera, spec.camera.forward
    sim = _sim(pitch, model)
    r = sim.pitch.ball_radius
    for (x, y, th), (bx_r, by_r) in itertools.product(POSES, [(0.6, 0.2), (1.5, -0.5), (0.9, 0.0)]):
        pose = Pose2D(x, y, th)
        bx, by = geometry.to_field(pose, bx_r, by_r)
        pan, nod = geometry.head_angles(*geometry.to_robot(pose, bx, by), r, cam, fwd)
        if not (spec.head.pan_min <= pan <= spec.head.pan_max and spec.head.nod_min <= nod <= spec.head.nod_max):
            continue
        sim.place(ball=(bx, by), robots={RID: (x, y, th)}, heads={RID: (pan, nod)})
        (o,) = [o for o in sim.perceptions()[RID].objects if o.kind is ObjectKind.BALL]
        assert (o.u, o.v) == pytest.approx((0.5, 0.5), abs=1e-9)
