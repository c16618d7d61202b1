"""The one geometry of the project: angles, frames, the pinhole camera and head pointing.

Pure functions on floats (and, where marked, numpy arrays of any shape); no
state, no configuration of their own.  The field server's camera
(``field_server/camera.py``) projects with these formulas, the agent's
vision and ball tracker invert them; ``tests/test_geometry_contract.py``
checks the round trip between the two sides.

Units and conventions (docs/design.md, "Units"; ``team_runtime.messages``):

* lengths in m, angles in rad, counter-clockwise positive;
* **angles** are wrapped to ``[-pi, pi)`` (:func:`wrap_angle`);
* **field frame**: x towards the opponent goal of blue, y left, origin at the
  centre spot; a robot's pose is ``(x, y, theta)``;
* **robot frame**: origin on the ground below the body centre, x forward,
  y left, z up;
* **camera**: a pinhole whose lens sits ``camera_forward`` ahead of the body
  centre along the body axis (the pan does not move it) at ``camera.height``
  above the ground, on a head with two angles: ``pan`` (yaw, left positive)
  and ``nod`` (camera pitch, *down* positive); the camera orientation in the
  robot frame is ``Rz(pan) @ Ry(nod)``.  In the camera frame a point has
  ``depth`` (along the optical axis), ``left`` and ``up``;
* **image**: normalized ``u`` in [0, 1] left to right, ``v`` in [0, 1] top to
  bottom; focal lengths ``fu = 0.5 / tan(hfov / 2)``,
  ``fv = 0.5 / tan(vfov / 2)`` (image units per unit of tangent), so
  ``u = 0.5 - fu * left / depth`` and ``v = 0.5 - fv * up / depth``
  (paper 1 §3.1: the camera's pose is given by the head's PAN and NOD).

``camera`` arguments are anything with ``hfov``, ``vfov`` and ``height``
attributes (a :class:`team_runtime.specs.CameraSpec`).
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

__all__ = [
    "TAU",
    "wrap_angle",
    "angle_distance",
    "to_field",
    "to_robot",
    "pose_to_field",
    "pose_to_robot",
    "focal_lengths",
    "image_from_tangent",
    "nod_rotate",
    "camera_point",
    "camera_rotation",
    "project",
    "image_ray",
    "ray_plane",
    "image_to_plane",
    "head_angles",
    "head_angles_for_ray",
    "MIN_DEPTH",
    "HEAD_MIN_RANGE",
]

TAU = 2.0 * math.pi  #: one turn, rad
MIN_DEPTH = 1e-9  #: m, a point nearer the lens plane than this (or behind it) has no image
HEAD_MIN_RANGE = 1e-3  #: m, horizontal-distance floor when pointing at a point (almost) under the lens: the nod stays below pi/2


class Camera(Protocol):
    hfov: float  #: rad
    vfov: float  #: rad
    height: float  #: m, lens above the ground


class Pose(Protocol):
    x: float
    y: float
    theta: float


# --------------------------------------------------------------------------- angles


def wrap_angle(a: Any) -> Any:
    """Angle ``a`` (rad; float or numpy array) wrapped to ``[-pi, pi)``: ``(a + pi) mod 2 pi - pi``.

    ``pi`` itself maps to ``-pi`` (so does anything within an ulp below it:
    ``a + pi`` is rounded, the result is within an ulp of pi of the exact
    one).  The agent's pose filter keeps its ``(-pi, pi]`` edge on top of
    this: ``robot_agent.world.wrap_angle``.
    """
    return (a + math.pi) % TAU - math.pi


def angle_distance(a: float, b: float) -> float:
    """Unsigned angle between directions ``a`` and ``b``, in ``[0, pi]`` (exact: ``|remainder(a - b, 2 pi)|``)."""
    return abs(math.remainder(a - b, TAU))


# --------------------------------------------------------------------------- frames


def to_field(pose: Pose, x: float, y: float) -> tuple[float, float]:
    """Field-frame position of robot-frame point ``(x, y)`` for a robot at field ``pose``."""
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    return (pose.x + c * x - s * y, pose.y + s * x + c * y)


def to_robot(pose: Pose, x: float, y: float) -> tuple[float, float]:
    """Robot-frame position of field point ``(x, y)`` for a robot at field ``pose`` (inverse of :func:`to_field`)."""
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    dx, dy = x - pose.x, y - pose.y
    return (c * dx + s * dy, -s * dx + c * dy)


def pose_to_field(pose: Pose, x: float, y: float, theta: float) -> tuple[float, float, float]:
    """Field pose of the robot-frame pose ``(x, y, theta)`` (heading wrapped to ``[-pi, pi)``)."""
    fx, fy = to_field(pose, x, y)
    return (fx, fy, wrap_angle(pose.theta + theta))


def pose_to_robot(pose: Pose, x: float, y: float, theta: float) -> tuple[float, float, float]:
    """Robot-frame pose of the field pose ``(x, y, theta)`` (inverse of :func:`pose_to_field`)."""
    rx, ry = to_robot(pose, x, y)
    return (rx, ry, wrap_angle(theta - pose.theta))


# --------------------------------------------------------------------------- pinhole camera


def focal_lengths(camera: Camera) -> tuple[float, float]:
    """Normalized focal lengths ``(fu, fv) = (0.5 / tan(hfov / 2), 0.5 / tan(vfov / 2))``, image units per tangent unit."""
    return 0.5 / math.tan(camera.hfov / 2.0), 0.5 / math.tan(camera.vfov / 2.0)


def image_from_tangent(qu: Any, qv: Any, fu: Any, fv: Any) -> tuple[Any, Any]:
    """Image ``(u, v)`` of tangent-plane point ``(qu, qv) = (left / depth, up / depth)``; floats or arrays."""
    return 0.5 - fu * qu, 0.5 - fv * qv


def nod_rotate(forward: Any, dz: Any, cos_nod: Any, sin_nod: Any) -> tuple[Any, Any]:
    """Camera ``(depth, up)`` of a point ``forward`` ahead (in the head's yawed frame) and ``dz`` above the lens.

    The camera pitched down by ``nod``: ``depth = forward cos(nod) - dz sin(nod)``,
    ``up = forward sin(nod) + dz cos(nod)``.  Floats or arrays (broadcast).
    """
    return forward * cos_nod - dz * sin_nod, forward * sin_nod + dz * cos_nod


def camera_point(
    x: float, y: float, z: float, head_pan: float, head_nod: float, camera: Camera, camera_forward: float = 0.0
) -> tuple[float, float, float]:
    """Camera-frame ``(depth, left, up)`` of robot-frame point ``(x, y, z)``."""
    px, py, pz = x - camera_forward, y, z - camera.height
    cp, sp = math.cos(head_pan), math.sin(head_pan)
    qx, qy = cp * px + sp * py, -sp * px + cp * py  # undo the pan
    depth, up = nod_rotate(qx, pz, math.cos(head_nod), math.sin(head_nod))
    return depth, qy, up


def camera_rotation(head_pan: float, head_nod: float) -> np.ndarray:
    """Rotation from the camera frame (depth, left, up) to the robot frame: ``Rz(pan) @ Ry(nod)``.

    ``Ry(nod)`` with nod positive tilts the optical axis down: ``Ry(a) @ (1, 0, 0) = (cos a, 0, -sin a)``.
    """
    cp, sp = math.cos(head_pan), math.sin(head_pan)
    cn, sn = math.cos(head_nod), math.sin(head_nod)
    rz = np.array([[cp, -sp, 0.0], [sp, cp, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cn, 0.0, sn], [0.0, 1.0, 0.0], [-sn, 0.0, cn]])
    return rz @ ry


def project(
    x: float, y: float, z: float, head_pan: float, head_nod: float, camera: Camera, camera_forward: float = 0.0
) -> tuple[float, float] | None:
    """Normalized image ``(u, v)`` of robot-frame point ``(x, y, z)``; None when its depth is below :data:`MIN_DEPTH`.

    The result may lie outside [0, 1] (outside the field of view): callers decide what is visible.
    """
    depth, left, up = camera_point(x, y, z, head_pan, head_nod, camera, camera_forward)
    if depth <= MIN_DEPTH:
        return None
    fu, fv = focal_lengths(camera)
    return image_from_tangent(left / depth, up / depth, fu, fv)


def image_ray(u: float, v: float, head_pan: float, head_nod: float, camera: Camera) -> tuple[float, float, float]:
    """Direction (robot frame, not normalized, from the lens) of the ray through image point ``(u, v)``.

    The inverse of :func:`project` up to the depth: in the camera frame the ray
    is ``(1, left, up) = (1, (0.5 - u) / fu, (0.5 - v) / fv)``, then pitched
    down by ``nod`` and yawed left by ``pan``.
    """
    if not (math.isfinite(u) and math.isfinite(v)):
        raise ValueError(f"image position (u={u}, v={v}) must be finite")
    xn = (u - 0.5) * 2.0 * math.tan(camera.hfov / 2.0)  # right, per unit depth (= (u - 0.5) / fu)
    yn = (v - 0.5) * 2.0 * math.tan(camera.vfov / 2.0)  # down, per unit depth
    cn, sn = math.cos(head_nod), math.sin(head_nod)
    fx = cn - yn * sn
    fy = -xn
    fz = -sn - yn * cn
    cp, sp = math.cos(head_pan), math.sin(head_pan)
    return (cp * fx - sp * fy, sp * fx + cp * fy, fz)


def ray_plane(
    ray: tuple[float, float, float], camera: Camera, plane_height: float = 0.0, camera_forward: float = 0.0
) -> tuple[float, float] | None:
    """Robot-frame ``(x, y)`` where ``ray`` from the lens meets the plane ``z = plane_height``.

    None when the ray is parallel to the plane or meets it behind the lens.
    """
    rx, ry, rz = ray
    dz = plane_height - camera.height
    if abs(rz) < 1e-12:
        return None
    t = dz / rz
    if t <= 0.0:
        return None
    return (camera_forward + t * rx, t * ry)


def image_to_plane(
    u: float,
    v: float,
    head_pan: float,
    head_nod: float,
    camera: Camera,
    plane_height: float = 0.0,
    camera_forward: float = 0.0,
) -> tuple[float, float] | None:
    """The inverse pinhole: robot-frame ``(x, y)`` on the plane ``z = plane_height`` seen at image ``(u, v)``.

    ``plane_height`` is the height of the object's centroid (a ball's radius).
    None when the ray does not reach the plane in front of the camera (at or
    above the horizon for a plane below the lens).
    """
    return ray_plane(image_ray(u, v, head_pan, head_nod, camera), camera, plane_height, camera_forward)


# --------------------------------------------------------------------------- head pointing


def head_angles(
    x: float, y: float, z: float, camera: Camera, camera_forward: float = 0.0, min_range: float = 0.0
) -> tuple[float, float]:
    """Unclamped ``(pan, nod)`` that put robot-frame point ``(x, y, z)`` at the image centre.

    ``pan = atan2(y, x - camera_forward)``, ``nod = atan2(camera.height - z, max(d, min_range))``
    with ``d`` the point's horizontal distance from the lens (``min_range`` keeps
    the nod finite for a point under the lens).
    """
    if not all(math.isfinite(c) for c in (x, y, z)):
        raise ValueError(f"target point ({x}, {y}, {z}) must be finite")
    dx = x - camera_forward
    return (math.atan2(y, dx), math.atan2(camera.height - z, max(math.hypot(dx, y), min_range)))


def head_angles_for_ray(ray: tuple[float, float, float]) -> tuple[float, float]:
    """``(pan, nod)`` that put the robot-frame direction ``ray`` at the image centre."""
    rx, ry, rz = ray
    return (math.atan2(ry, rx), math.atan2(-rz, math.hypot(rx, ry)))
