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


def _goal_percept(pose, robot, pitch_half, goal, pan, nod):
    """The GOAL percept the camera model gives (box cut to the frame, its centroid), or None."""
    from robot_agent.nao.perception import _cut
    from team_runtime.geometry import to_robot

    gx, gy = to_robot(pose, pitch_half + goal.length / 2.0, 0.0)
    fwd = robot.camera.forward
    box = goalie_box(math.hypot(gx - fwd, gy), math.atan2(gy, gx - fwd), pan, nod, robot.camera, fwd, goal, -pose.theta)
    cut = _cut(box) if box is not None else None
    if cut is None:
        return None, box
    return CameraObject(ObjectKind.GOAL, 0.5 * (cut[0] + cut[1]), 0.5 * (cut[2] + cut[3]),
                        (cut[1] - cut[0]) * (cut[3] - cut[2])), box


@pytest.mark.parametrize("pan", [0.45, -0.45])
def test_heading_from_a_goal_box_cut_at_one_side(pan):
    """Close to a wide goal the box leaves the frame at one side; its free edge still gives the heading."""
    from robot_agent.nao.perception import heading_from_goal
    from team_runtime.messages import Perception, Pose2D
    from team_runtime.specs import BodySpec, load_pitch

    robot, pitch = load_robot("nao"), load_pitch("spl")
    g = pitch.goals
    goal = BodySpec(g.depth, g.width + 2.0 * g.post_radius, g.height, 0.0)
    true = Pose2D(3.3, 0.0, 0.0)
    nod = 0.0
    o, box = _goal_percept(true, robot, pitch.half_length, goal, pan, nod)
    assert o is not None and (box[0] < 0.0) != (box[1] > 1.0)  # cut at exactly one side
    per = Perception(0, 0.0, "blue", 1, pan, nod, 0.0, 0.0, 0.0, true, (o,))
    believed = Pose2D(true.x, true.y, math.radians(4.0))  # localization 4 deg off
    kw = {"camera_forward": robot.camera.forward, "goal": goal, "goal_centre_x": pitch.half_length + g.depth / 2.0,
              "goalie": None, "goalie_body": robot.body, "max_correction": math.radians(12.0)}
    assert heading_from_goal(per, believed, robot.camera, **kw) is None  # the cut box is not used by default
    got = heading_from_goal(per, believed, robot.camera, one_side_cut=True, **kw)
    assert got == pytest.approx(true.theta, abs=1e-6)
