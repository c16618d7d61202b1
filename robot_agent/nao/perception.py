"""The opponent goalie's position from a camera percept (a case feature of paper 2 §3.2: Goalie_x, Goalie_y).

A robot's camera object gives the centroid of its image box.  Projecting it
onto the plane at half the robot's height is ill-conditioned far away (the
NAO's lens is only 0.21 m above that plane: at 4 m one pixel of elevation is
about 0.15 m of range), but the bearing is accurate.  We therefore intersect
the viewing ray's bearing with the line on which a goalie stands,
``goal_x - offset`` (canonical frame, the robot attacks +x), and fall back to
the half-height ground projection when that line is not ahead along the ray.
Only the bearing (``u``) is used, so a percept clipped at the top or bottom
of the image (a near robot is taller than the field of view) still counts;
one near the left or right edge (``u`` within ``edge_margin`` of it) may be
cut sideways and is skipped.
"""

from __future__ import annotations

import math

from team_runtime.messages import ObjectKind, Perception, Pose2D
from team_runtime.specs import CameraSpec

from ..tracking import ground_point, viewing_ray


def goalie_position(
    perception: Perception,
    pose: Pose2D,
    camera: CameraSpec,
    *,
    camera_forward: float,
    robot_height: float,
    goal_x: float,
    goalie_offset: float,
    max_lateral: float,
    edge_margin: float = 0.1,
) -> tuple[float, float] | None:
    """The field position (canonical frame of ``pose``) of the rival nearest the goalie line, or None.

    ``pose`` is the robot's pose in the same (canonical) frame as ``goal_x``;
    ``max_lateral`` bounds the goalie's |y| (beyond it a rival is not taken
    for the goalie).
    """
    best: tuple[float, float, float] | None = None
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    line_x = goal_x - goalie_offset
    lens_x, lens_y = pose.x + c * camera_forward, pose.y + s * camera_forward
    for o in perception.objects:
        if o.kind != ObjectKind.RIVAL or (o.clipped and not edge_margin <= o.u <= 1.0 - edge_margin):
            continue
        ray = viewing_ray(o.u, o.v, perception.head_pan, perception.head_nod, camera)
        bearing = pose.theta + math.atan2(ray[1], ray[0])
        dx = math.cos(bearing)
        pos = None
        if dx > 1e-3:
            t = (line_x - lens_x) / dx
            if t > 0:
                pos = (line_x, lens_y + t * math.sin(bearing))
        if pos is None:
            if o.clipped:
                continue  # its height in the image is not trustworthy
            gp = ground_point(o.u, o.v, perception.head_pan, perception.head_nod, camera,
                              target_height=min(robot_height / 2.0, 0.99 * camera.height), camera_forward=camera_forward)
            if gp is None:
                continue
            pos = (pose.x + c * gp.x - s * gp.y, pose.y + s * gp.x + c * gp.y)
        if abs(pos[1]) > max_lateral:
            continue
        score = abs(pos[0] - line_x)
        if best is None or score < best[0]:
            best = (score, pos[0], pos[1])
    return None if best is None else (best[1], best[2])
