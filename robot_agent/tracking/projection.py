"""Inverse camera projection of a percept onto the ground plane (paper 2 §3.1).

Paper 2 §3.1 says: "we have conducted two rotations and a translation to move
the perceived vision information to a fixed coordinate frame relative to the
robot's torso".  Our reading: the two rotations are the head's pan (yaw about
the torso's z axis) and nod (pitch about the head's y axis), the translation
is the camera's height above the ground.  The ball's image centroid then
defines a viewing ray which we intersect with the horizontal plane at the
ball centre's height (the centroid of a sphere's image is, to first order,
the image of its centre).

Conventions (docs/design.md "Units and frames", ``team_runtime.messages``):

* robot frame: x forward, y left, z up, origin on the ground below the body
  centre;
* camera frame: forward ``f``, left ``l``, up ``w``; the lens sits at
  ``(camera_forward, 0, camera.height)`` (ahead of the body centre along the
  body axis; the pan does not move it, as in the field server's
  ``field_server/camera.py``) and its orientation is ``Rz(pan) @ Ry(nod)``,
  ``nod`` positive = looking down, ``pan`` positive = looking left;
* normalized image coordinates: ``u`` in [0, 1] left to right, ``v`` in
  [0, 1] top to bottom; a pinhole with focal lengths
  ``fu = 0.5 / tan(hfov / 2)`` and ``fv = 0.5 / tan(vfov / 2)`` (image
  half-widths per unit depth), so ``u = 0.5 - fu * l / f`` and
  ``v = 0.5 - fv * w / f``.

The formulas are :mod:`team_runtime.geometry`'s (one pinhole model for the
field server's camera and the agent); these functions add the tracker's
checks and polar form.  ``tests/test_geometry_contract.py`` checks the round
trip against the field server's own forward projection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from team_runtime import geometry
from team_runtime.geometry import camera_rotation  # noqa: F401  (re-exported by robot_agent.tracking)
from team_runtime.specs import CameraSpec


class ProjectionError(ValueError):
    """A percept or pose that cannot be projected; names the bad quantity."""


@dataclass(frozen=True, slots=True)
class GroundPoint:
    """A ground-plane point in the robot frame, also in polar form as seen from the lens."""

    x: float  #: m, forward of the body centre
    y: float  #: m, left
    range: float  #: m, horizontal distance from the lens
    bearing: float  #: rad, from the lens, left positive
    elevation: float  #: rad, depression angle of the viewing ray below the horizon


def _check_finite(**values: float) -> None:
    for name, value in values.items():
        if not math.isfinite(value):
            raise ProjectionError(f"{name} must be finite, got {value!r}")


def focal_lengths(camera: CameraSpec) -> tuple[float, float]:
    """Normalized focal lengths ``(fu, fv)`` of the pinhole (:func:`team_runtime.geometry.focal_lengths`)."""
    return geometry.focal_lengths(camera)


def image_point(
    x: float,
    y: float,
    z: float,
    head_pan: float,
    head_nod: float,
    camera: CameraSpec,
    *,
    camera_forward: float = 0.0,
) -> tuple[float, float] | None:
    """Forward pinhole projection of a robot-frame point to normalized ``(u, v)`` (:func:`team_runtime.geometry.project`).

    Returns ``None`` when the point lies behind the camera.  The result may lie
    outside [0, 1] (outside the field of view); callers decide what is visible.
    """
    _check_finite(x=x, y=y, z=z, head_pan=head_pan, head_nod=head_nod, camera_forward=camera_forward)
    return geometry.project(x, y, z, head_pan, head_nod, camera, camera_forward)


def viewing_ray(u: float, v: float, head_pan: float, head_nod: float, camera: CameraSpec) -> np.ndarray:  # noqa: D401
    """Unit direction, in the robot frame, of the ray through image point ``(u, v)``."""
    _check_finite(u=u, v=v, head_pan=head_pan, head_nod=head_nod)
    ray = np.array(geometry.image_ray(u, v, head_pan, head_nod, camera))
    return ray / np.linalg.norm(ray)


def ground_point(
    u: float,
    v: float,
    head_pan: float,
    head_nod: float,
    camera: CameraSpec,
    *,
    target_height: float = 0.0,
    max_range: float = math.inf,
    camera_forward: float = 0.0,
) -> GroundPoint | None:
    """Intersect the viewing ray through ``(u, v)`` with the plane ``z = target_height``.

    For a ball pass ``target_height = ball_radius`` (its centre).  Returns
    ``None`` when the ray does not descend to the plane (at or above the
    horizon) or the intersection lies beyond ``max_range`` from the lens.
    ``x, y`` are relative to the body centre; ``range``, ``bearing`` and
    ``elevation`` are seen from the lens (the sensor's own polar coordinates).
    The intersection is :func:`team_runtime.geometry.ray_plane`.
    """
    if not 0.0 <= target_height < camera.height:
        raise ProjectionError(
            f"target_height must lie in [0, camera height {camera.height} m), got {target_height!r}"
        )
    _check_finite(u=u, v=v, head_pan=head_pan, head_nod=head_nod)
    ray = geometry.image_ray(u, v, head_pan, head_nod, camera)
    if ray[2] >= -1e-9 * math.sqrt(ray[0] * ray[0] + ray[1] * ray[1] + ray[2] * ray[2]):
        return None  # at or above the horizon (unit ray's z >= -1e-9)
    hit = geometry.ray_plane(ray, camera, target_height)
    if hit is None:
        return None
    lx, ly = hit
    rng = math.hypot(lx, ly)
    if rng > max_range:
        return None
    return GroundPoint(lx + camera_forward, ly, rng, math.atan2(ly, lx), math.atan2(camera.height - target_height, rng))


def range_sigma(range_m: float, drop: float, elevation_sigma: float, floor: float = 0.0) -> float:
    """Range standard deviation caused by an elevation-angle error (ground-plane geometry).

    With depression angle ``a = atan(drop / r)``, ``dr/da = -(drop^2 + r^2) / drop``,
    so ``sigma_r = (drop^2 + r^2) / drop * sigma_a`` (first order).  ``drop`` is the
    camera height above the target plane.
    """
    if drop <= 0:
        raise ProjectionError(f"drop (camera height above the target plane) must be > 0, got {drop!r}")
    return max(floor, (drop * drop + range_m * range_m) / drop * elevation_sigma)


def polar_to_cartesian_cov(range_m: float, bearing: float, sigma_r: float, sigma_b: float) -> np.ndarray:
    """Cartesian 2x2 covariance of a polar measurement ``(r, b)`` with independent noises.

    ``J = d(x, y)/d(r, b) = [[cos b, -r sin b], [sin b, r cos b]]``, ``C = J diag(sr^2, sb^2) J^T``.
    """
    c, s = math.cos(bearing), math.sin(bearing)
    jac = np.array([[c, -range_m * s], [s, range_m * c]])
    return jac @ np.diag([sigma_r**2, sigma_b**2]) @ jac.T
