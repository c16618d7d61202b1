"""Tracker configuration loaded from ``tracker.toml`` shipped in this package."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

from team_runtime import config as _config
from team_runtime.config import NonNegative, Positive, PositiveInt, Schema
from team_runtime.specs import CameraSpec

MODES = ("joint", "per_axis")


class TrackerConfigError(_config.ConfigError):
    """A tracker configuration that cannot be used; names the file and key."""


class ProcessFile(Schema):
    accel_sigma_m_s2: Positive  #: white-noise acceleration of the CV model, m/s^2
    odom_trans_sigma_frac: NonNegative  #: per metre
    odom_rot_sigma_frac: NonNegative  #: per radian


class MeasurementFile(Schema):
    centroid_sigma_px: Positive  #: px
    head_angle_sigma_rad: NonNegative  #: rad
    range_sigma_floor_m: NonNegative  #: m
    max_range_m: Positive  #: m
    accept_clipped: bool


class InitFile(Schema):
    velocity_sigma_m_s: Positive


class TrackFile(Schema):
    lost_timeout_s: Positive
    max_age_s: Positive
    gate_chi2: Positive  #: normalized innovation squared gate (2 dof)
    reinit_after: PositiveInt


class TrackerFile(Schema):
    """``robot_agent/tracking/tracker.toml``."""

    mode: Literal["joint", "per_axis"]
    process: ProcessFile
    measurement: MeasurementFile
    init: InitFile
    track: TrackFile


@dataclass(frozen=True)
class TrackerConfig:
    """Noise and timing of the ball tracker (see ``tracker.toml`` for sources)."""

    mode: str = "joint"
    accel_sigma: float = 0.5  #: m/s^2, white-noise acceleration of the CV model
    odom_trans_sigma_frac: float = 0.05  #: odometry translation noise per metre
    odom_rot_sigma_frac: float = 0.05  #: odometry rotation noise per radian
    centroid_sigma_px: float = 1.0  #: px, image-centroid noise of a percept
    head_angle_sigma: float = 0.0035  #: rad, head joint angle noise
    range_sigma_floor: float = 0.01  #: m
    max_range: float = 12.0  #: m
    accept_clipped: bool = False  #: use ball percepts that are clipped (biased centroid)
    init_velocity_sigma: float = 1.5  #: m/s
    lost_timeout: float = 2.0  #: s missed while in view
    max_age: float = 8.0  #: s without any sighting
    gate_chi2: float = 13.8  #: normalized innovation squared gate (2 dof)
    reinit_after: int = 3  #: consecutive gated measurements before re-initializing

    def __post_init__(self) -> None:
        # one set of ranges: a config built in code (or by with_) passes the file's schema too
        _config.check(self._as_file(), TrackerFile, "TrackerConfig", error=TrackerConfigError)

    def _as_file(self) -> dict[str, Any]:
        """This config as the tables of ``tracker.toml``."""
        out: dict[str, Any] = {}
        for name, keys in _KEYS.items():
            node = out
            for k in keys[:-1]:
                node = node.setdefault(k, {})
            node[keys[-1]] = getattr(self, name)
        return out

    def angular_sigmas(self, camera: CameraSpec) -> tuple[float, float]:
        """``(azimuth, elevation)`` 1-sigma angular noise of a percept on ``camera``, rad.

        A centroid error of one pixel is ``fov / resolution`` radians near the
        image centre; the head joint noise adds in quadrature.
        """
        az = math.hypot(self.centroid_sigma_px * camera.hfov / camera.width_px, self.head_angle_sigma)
        el = math.hypot(self.centroid_sigma_px * camera.vfov / camera.height_px, self.head_angle_sigma)
        return az, el

    def with_(self, **changes: Any) -> "TrackerConfig":
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


_KEYS = {
    "mode": ("mode",),
    "accel_sigma": ("process", "accel_sigma_m_s2"),
    "odom_trans_sigma_frac": ("process", "odom_trans_sigma_frac"),
    "odom_rot_sigma_frac": ("process", "odom_rot_sigma_frac"),
    "centroid_sigma_px": ("measurement", "centroid_sigma_px"),
    "head_angle_sigma": ("measurement", "head_angle_sigma_rad"),
    "range_sigma_floor": ("measurement", "range_sigma_floor_m"),
    "max_range": ("measurement", "max_range_m"),
    "accept_clipped": ("measurement", "accept_clipped"),
    "init_velocity_sigma": ("init", "velocity_sigma_m_s"),
    "lost_timeout": ("track", "lost_timeout_s"),
    "max_age": ("track", "max_age_s"),
    "gate_chi2": ("track", "gate_chi2"),
    "reinit_after": ("track", "reinit_after"),
}


def load_tracker_config(path: str | Path | None = None) -> TrackerConfig:
    """Load the shipped ``tracker.toml`` or a user file with the same keys."""
    f, _ = _config.load_file(path, "robot_agent.tracking", "tracker.toml", TrackerFile, error=TrackerConfigError)
    values: dict[str, Any] = {}
    for name, keys in _KEYS.items():
        node: Any = f
        for k in keys:
            node = getattr(node, k)
        values[name] = node
    return TrackerConfig(**values)
