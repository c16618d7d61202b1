"""Schemas of the agent's own TOML files (read by :mod:`team_runtime.config`).

``vision.toml``, ``world.toml``, ``demonstrate/demonstrate.toml`` and
``config/hierarchy.toml``: the keys each file may hold and their types (units
in the key names), their ranges and cross-key checks.  The loaders
(:func:`robot_agent.vision.load_vision_config`, :func:`robot_agent.world.load_world_config`,
the demonstrators, :func:`robot_agent.hierarchy.load_hierarchy_config`) build
their objects from the checked Structs.
"""

from __future__ import annotations

from typing import Annotated, Literal

from msgspec import Meta

from team_runtime.config import Fraction, IntRange, NonNegative, Positive, PositiveInt, Range, Schema
from team_runtime.messages import ObjectKind

from .cbr.config import BehaviourFile

__all__ = ["AgentFile", "VisionFile", "WorldFile", "DemonstrateFile", "HierarchyFile"]


class VisionCameraModelFile(Schema):
    robot_centroid_height_fraction: Fraction  #: of the body height
    robot_cross_section_fraction: Positive  #: of mean(body length, width)
    robot_range_min_m: Positive
    robot_range_max_m: Positive
    robot_range_steps: IntRange(2, 100_000)
    robot_v_sigma: Positive  #: normalized image units
    robot_log_area_sigma: Positive
    robot_edge_margin: Range(0.0, 0.5)  #: normalized image units
    max_plane_range_m: Positive

    def __post_init__(self) -> None:
        if self.robot_range_min_m >= self.robot_range_max_m:
            raise ValueError("robot_range_min_m must be below robot_range_max_m")


class VisionTrackingFile(Schema):
    gain: Fraction  #: fraction of the pointing error corrected per command
    idle_nod_deg: Range(-90.0, 90.0)
    reach_tolerance_deg: Range(0.0, 90.0)


class VisionSearchFile(Schema):
    sweep_speed_deg_s: Positive
    pan_fraction: Fraction
    nod_levels_deg: Annotated[list[float], Meta(min_length=1)]
    turn_fraction: Fraction
    turn_delay_s: Range(0.0, 1e6)


class VisionFile(Schema):
    """``robot_agent/vision.toml``."""

    camera_model: VisionCameraModelFile
    tracking: VisionTrackingFile
    search: VisionSearchFile
    focus: dict[str, ObjectKind]  #: behaviour id -> object kind
    camera_forward_m: dict[str, Range(-1.0, 1.0)] = {}  #: robot model -> lens ahead of the body centre, m


class WorldPoseFile(Schema):
    loc_sigma_xy_m: Positive
    loc_sigma_theta_deg: Positive
    odom_sigma_xy_floor_m: Positive
    odom_sigma_xy_fraction: Range(0.0, 10.0)  #: of the step length
    odom_sigma_theta_floor_deg: Positive
    odom_sigma_theta_fraction: Range(0.0, 10.0)  #: of the step's rotation
    odom_sigma_theta_per_m_deg: Range(0.0, 360.0)
    gate_chi2: Positive
    relocalize_after: IntRange(1, 10_000)


class WorldBallFile(Schema):
    mate_ball_max_age_s: Positive


class WorldRobotsFile(Schema):
    associate_m: Positive
    smoothing: Fraction
    stale_after_s: Positive
    visible_margin: Range(0.0, 0.5)
    max_visible_m: Positive
    misses_to_drop: IntRange(1, 10_000)
    share_max_age_s: Positive
    same_robot_m: Positive


class WorldTeamFile(Schema):
    mate_stale_after_s: Positive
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
    speed_fraction: Fraction
    min_forward_fraction: Fraction
    slow_radius_m: Positive
    reach_m: Positive
    reach_bearing_deg: Range(0.0, 180.0)
    turn_gain: Positive
    turn_in_place_deg: Range(0.0, 180.0)
    back_fraction: Fraction
    strafe_gain: Range(0.0, 10.0)
    side_offset_max_m: Range(0.0, 10.0)
    side_offset_gain: Range(0.0, 10.0)
    rival_consider_m: Positive
    side_hysteresis_m: Range(0.0, 10.0)
    repulse_influence_m: Positive
    repulse_gain: Range(0.0, 100.0)
    block_gap_m: Range(0.0, 10.0)
    wall_clearance_m: Positive
    tangential_fraction: Range(0.0, 10.0)
    robot_radius_m: Positive
    memory_s: Positive
    max_robot_range_m: Positive
    associate_m: Positive
    occlusion_margin_m: Range(0.0, 10.0)
    visible_margin: Range(0.0, 0.5)
    look_ahead_margin_deg: Range(0.0, 90.0)
    peek_bearing_deg: Range(0.0, 180.0)
    peek_range_m: Positive
    peek_strafe_fraction: Fraction
    peek_beyond_m: Positive
    peek_max_s: Positive
    relocate_after_s: Positive
    relocate_radius_m: Positive


class TeleopFile(Schema):
    forward_step_fraction: Range(1e-3, 1.0)  #: of walk.forward_max per press
    strafe_step_fraction: Range(1e-3, 1.0)  #: of walk.strafe_max
    turn_step_fraction: Range(1e-3, 1.0)  #: of walk.turn_max


class DemonstrateFile(Schema):
    """``robot_agent/demonstrate/demonstrate.toml``."""

    recorder: RecorderFile
    expert: ExpertFile
    teleop: TeleopFile


class HierarchyParamsFile(Schema):
    """``[hierarchy]``: the thresholds of the level-1 situation features."""

    have_ball_distance_m: Positive
    have_ball_bearing_deg: Positive
    rival_near_ball_m: Positive
    mate_open_m: Positive
    near_goal_m: Positive
    shoot_bearing_deg: Positive
    pass_bearing_deg: Positive
    name: str = "hierarchy"


class ObjectPermanenceFile(Schema):
    enabled: bool = False
    occlusion_margin_m: NonNegative = 0.05  #: m, added to the robot's half width and the ball radius


class HierarchyCaseFile(Schema):
    when: dict[str, float]  #: scalar -> value
    behaviour: str
    weights: dict[str, float]  #: lower behaviour -> weight


class HierarchyModuleFile(Schema):
    name: Annotated[str, Meta(min_length=1)]
    level: Literal[0, 1]  #: 0 reactive, 1 higher
    behaviour: str | None = None  #: default: the module name
    requires: list[str] = []
    provides: list[str] = []
    learn: bool = False
    lower: list[str] = []
    layout: BehaviourFile | None = None  #: an own layout instead of a behaviours.toml one
    case: list[HierarchyCaseFile] = []


class HierarchyFile(Schema):
    """``robot_agent/config/hierarchy.toml``: one level-1 module over level-0 modules."""

    hierarchy: HierarchyParamsFile
    object_permanence: ObjectPermanenceFile = ObjectPermanenceFile()
    module: list[HierarchyModuleFile] = []

    def __post_init__(self) -> None:
        names = [m.name for m in self.module]
        for i, n in enumerate(names):
            if n in names[:i]:
                raise ValueError(f"[module #{i + 1}].name = {n!r}: module names must be unique")
        highers = [i for i, m in enumerate(self.module) if m.level == 1]
        if len(highers) != 1 or len(highers) == len(names):
            raise ValueError("need one level-1 [[module]] and at least one level-0 [[module]]")
        i = highers[0]
        levels = {m.name: m.level for m in self.module}
        for low in self.module[i].lower:
            if levels.get(low) != 0:
                raise ValueError(f"[module #{i + 1}].lower: module {names[i]!r} lists unknown lower module {low!r}")


class AgentTelemetryFile(Schema):
    rate_hz: NonNegative  #: telemetry reports per simulated second at most, Hz (0: none)
    latency_window: PositiveInt  #: newest brain step times whose median a report carries


class AgentFile(Schema):
    """``robot_agent/agent.toml``: what the agent process publishes besides its commands."""

    telemetry: AgentTelemetryFile
