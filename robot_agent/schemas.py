"""Schemas of the agent's own TOML files (read by :mod:`team_runtime.config`).

``vision.toml``, ``world.toml``, ``demonstrate/demonstrate.toml`` and
``config/hierarchy.toml``: the keys each file may hold and their types (units
in the key names).  The ranges and cross-checks stay in the loaders
(:func:`robot_agent.vision.load_vision_config`, :func:`robot_agent.world.load_world_config`,
the demonstrators, :func:`robot_agent.hierarchy.load_hierarchy_config`).
"""

from __future__ import annotations

from typing import Any

from team_runtime.config import NonNegative, Positive, PositiveInt, Schema

from .cbr.config import BehaviourFile

__all__ = ["AgentFile", "VisionFile", "WorldFile", "DemonstrateFile", "HierarchyFile"]


class VisionCameraModelFile(Schema):
    robot_centroid_height_fraction: float  #: of the body height, [0, 1]
    robot_cross_section_fraction: float  #: of mean(body length, width)
    robot_range_min_m: float
    robot_range_max_m: float
    robot_range_steps: int
    robot_v_sigma: float  #: normalized image units
    robot_log_area_sigma: float
    robot_edge_margin: float  #: normalized image units, [0, 0.5]
    max_plane_range_m: float


class VisionTrackingFile(Schema):
    gain: float  #: fraction of the pointing error corrected per command, [0, 1]
    idle_nod_deg: float
    reach_tolerance_deg: float


class VisionSearchFile(Schema):
    sweep_speed_deg_s: float
    pan_fraction: float
    nod_levels_deg: list[float]
    turn_fraction: float
    turn_delay_s: float


class VisionFile(Schema):
    """``robot_agent/vision.toml``."""

    camera_model: VisionCameraModelFile
    tracking: VisionTrackingFile
    search: VisionSearchFile
    focus: dict[str, str]  #: behaviour id -> object kind
    camera_forward_m: dict[str, float] = {}  #: robot model -> lens ahead of the body centre, m


class WorldPoseFile(Schema):
    loc_sigma_xy_m: float
    loc_sigma_theta_deg: float
    odom_sigma_xy_floor_m: float
    odom_sigma_xy_fraction: float
    odom_sigma_theta_floor_deg: float
    odom_sigma_theta_fraction: float
    odom_sigma_theta_per_m_deg: float
    gate_chi2: float
    relocalize_after: int


class WorldBallFile(Schema):
    mate_ball_max_age_s: float


class WorldRobotsFile(Schema):
    associate_m: float
    smoothing: float
    stale_after_s: float
    visible_margin: float
    max_visible_m: float
    misses_to_drop: int
    share_max_age_s: float
    same_robot_m: float


class WorldTeamFile(Schema):
    mate_stale_after_s: float
    rivals: dict[str, str]  #: team -> rival team


class WorldFile(Schema):
    """``robot_agent/world.toml``."""

    pose: WorldPoseFile
    ball: WorldBallFile
    robots: WorldRobotsFile
    team: WorldTeamFile


class RecorderFile(Schema):
    rate_hz: Positive


class ExpertFile(Schema):
    speed_fraction: float
    min_forward_fraction: float
    slow_radius_m: float
    reach_m: float
    reach_bearing_deg: float
    turn_gain: float
    turn_in_place_deg: float
    back_fraction: float
    strafe_gain: float
    side_offset_max_m: float
    side_offset_gain: float
    rival_consider_m: float
    side_hysteresis_m: float
    repulse_influence_m: float
    repulse_gain: float
    block_gap_m: float
    wall_clearance_m: float
    tangential_fraction: float
    robot_radius_m: float
    memory_s: float
    max_robot_range_m: float
    associate_m: float
    occlusion_margin_m: float
    visible_margin: float
    look_ahead_margin_deg: float
    peek_bearing_deg: float
    peek_range_m: float
    peek_strafe_fraction: float
    peek_beyond_m: float
    peek_max_s: float
    relocate_after_s: float
    relocate_radius_m: float


class TeleopFile(Schema):
    forward_step_fraction: float
    strafe_step_fraction: float
    turn_step_fraction: float


class DemonstrateFile(Schema):
    """``robot_agent/demonstrate/demonstrate.toml``."""

    recorder: RecorderFile
    expert: ExpertFile
    teleop: TeleopFile


class HierarchyParamsFile(Schema):
    name: str = ""
    have_ball_distance_m: Any = None  #: > 0; the loader names a missing or bad value
    have_ball_bearing_deg: Any = None
    rival_near_ball_m: Any = None
    mate_open_m: Any = None
    near_goal_m: Any = None
    shoot_bearing_deg: Any = None
    pass_bearing_deg: Any = None


class ObjectPermanenceFile(Schema):
    enabled: bool = False
    occlusion_margin_m: NonNegative = 0.0


class HierarchyCaseFile(Schema):
    when: dict[str, float]  #: scalar -> value
    behaviour: str
    weights: dict[str, float]  #: lower behaviour -> weight


class HierarchyModuleFile(Schema):
    name: str
    level: int  #: 0 reactive, 1 higher
    behaviour: str | None = None  #: default: the module name
    requires: list[str] = []
    provides: list[str] = []
    learn: bool = False
    lower: list[str] = []
    layout: BehaviourFile | None = None  #: an own layout instead of a behaviours.toml one
    case: list[HierarchyCaseFile] = []


class HierarchyFile(Schema):
    """``robot_agent/config/hierarchy.toml``."""

    hierarchy: HierarchyParamsFile = HierarchyParamsFile()
    object_permanence: ObjectPermanenceFile = ObjectPermanenceFile()
    module: list[HierarchyModuleFile] = []




class AgentTelemetryFile(Schema):
    rate_hz: NonNegative  #: telemetry reports per simulated second at most, Hz (0: none)
    latency_window: PositiveInt  #: newest brain step times whose median a report carries


class AgentFile(Schema):
    """``robot_agent/agent.toml``: what the agent process publishes besides its commands."""

    telemetry: AgentTelemetryFile
