"""Ball tracking: inverse projection onto the ground and an EKF tracker (paper 2 §3.1).

Pure core: numpy and filterpy only (no zenoh, no torch).

>>> from team_runtime.specs import load_robot
>>> from robot_agent.tracking import BallTracker
>>> tracker = BallTracker(load_robot("nao").camera, ball_radius=0.05)
"""

from .config import TrackerConfig, TrackerConfigError, load_tracker_config
from .ekf import (
    BallObservation,
    BallTracker,
    JointPolarEKF,
    PerAxisFilter,
    TrackedBall,
    TrackerError,
    to_field,
)
from .projection import (
    GroundPoint,
    ProjectionError,
    camera_rotation,
    focal_lengths,
    ground_point,
    image_point,
    range_sigma,
    viewing_ray,
)

__all__ = [
    "BallObservation",
    "BallTracker",
    "GroundPoint",
    "JointPolarEKF",
    "PerAxisFilter",
    "ProjectionError",
    "TrackedBall",
    "TrackerConfig",
    "TrackerConfigError",
    "TrackerError",
    "camera_rotation",
    "focal_lengths",
    "ground_point",
    "image_point",
    "load_tracker_config",
    "range_sigma",
    "to_field",
    "viewing_ray",
]
