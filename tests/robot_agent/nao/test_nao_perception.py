"""The goalie's range from its image box: the forward model inverted, and the fusion of the two ranges."""

from __future__ import annotations

import math

import pytest

from robot_agent.nao.config import NaoConfigError, load_nao_config
from robot_agent.nao.perception import GoalieAverager, GoalieFix, GoalieSensing, fuse_ranges, goalie_box, goalie_range
from team_runtime.geometry import head_angles
from team_runtime.messages import CameraObject, ObjectKind
from team_runtime.specs import load_robot


@pytest.mark.parametrize("d,bearing", [(1.0, 0.0), (2.5, 0.3), (4.0, -0.2)])
def test_range_from_a_noise_free_box_is_exact(d, bearing):
    robot = load_robot("nao")
    cam, fwd = robot.camera, robot.camera.forward
    sensing = GoalieSensing.from_config(load_nao_config(), cam)
    x, y = fwd + d * math.cos(bearing), d * math.sin(bearing)
    pan, nod = head_angles(x, y, robot.body.height / 2, cam, fwd)
    box = goalie_box(d, bearing, pan, nod, cam, fwd, robot.body, math.pi)
    assert box is not None
    o = CameraObject(ObjectKind.RIVAL, 0.5 * (box[0] + box[1]), 0.5 * (box[2] + box[3]), (box[1] - box[0]) * (box[3] - box[2]))
    got, var, method = goalie_range(o, pan, nod, bearing, cam, fwd, robot.body, math.pi, sensing)
    assert method == "fused"
    assert got == pytest.approx(d, abs=1e-4)
    assert 0 < var < (0.05 * d) ** 2  # both measurements together: a few cm at 4 m


def test_fusion_weights_by_inverse_variance_and_rejects_nothing():
    d, v = fuse_ranges([(2.0, 0.01), (3.0, 0.04)])
    assert d == pytest.approx(2.2) and v == pytest.approx(0.008)
    with pytest.raises(NaoConfigError):
        fuse_ranges([])


def test_averager_follows_the_odometry():
    av = GoalieAverager()
    av.add(GoalieFix(0, 0, 0.01, "fused", 2.0, 0.0))
    av.move(1.0, 0.0, math.pi / 2)  # one metre forward, then a left quarter turn
    x, y = av.robot_frame()
    assert (x, y) == (pytest.approx(0.0, abs=1e-12), pytest.approx(-1.0))
