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
    """``[robots]``: the tracks of the robots seen (the file says what each number does)."""

    associate_m: Positive  #: a same-team sighting this close updates a track
    smoothing: Fraction  #: of a track's position by a new own-camera sighting
    stale_after_s: Positive  #: a track not confirmed for this long is dropped
    visible_margin: Range(0.0, 0.5)  #: normalized image units
    max_visible_m: Positive  #: a track nearer than this should be in view
    misses_to_drop: IntRange(1, 10_000)  #: frames in a row not seen while in view
    share_max_age_s: Positive  #: own sightings at most this old are shared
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
    """``[expert]``: the scripted expert's approach, avoidance, memory and search (m, deg, s, fractions of walk limits)."""

    speed_fraction: Fraction  #: cruise forward speed, of walk.forward_max
    min_forward_fraction: Fraction  #: forward speed close to the ball, of the cruise speed
    slow_radius_m: Positive  #: start slowing down within this ball distance
    reach_m: Positive
    reach_bearing_deg: Range(0.0, 180.0)
    turn_gain: Positive  #: rad/s of turn per rad of heading error
    turn_in_place_deg: Range(0.0, 180.0)  #: beyond this heading error: walk along the field, face the target
    back_fraction: Fraction  #: of walk.backward_max when walking along a field that points back
    strafe_gain: Range(0.0, 10.0)  #: of walk.strafe_max per unit sine of the heading error
    side_offset_max_m: Range(0.0, 10.0)
    side_offset_gain: Range(0.0, 10.0)  #: offset per metre of ball distance
    rival_consider_m: Positive  #: a rival this close to the ball decides the approach side
    side_hysteresis_m: Range(0.0, 10.0)  #: a robot nearer than this to the line keeps the side chosen before
    repulse_influence_m: Positive
    repulse_gain: Range(0.0, 100.0)
    block_gap_m: Range(0.0, 10.0)
    wall_clearance_m: Positive
    tangential_fraction: Range(0.0, 10.0)
    robot_radius_m: Positive  #: of every robot: half the diagonal of the Aibo footprint 0.32 x 0.18 m (robot spec)
    memory_s: Positive
    max_robot_range_m: Positive  #: sightings beyond this are ignored
    associate_m: Positive  #: a new sighting this close to a remembered robot replaces it
    occlusion_margin_m: Range(0.0, 10.0)
    visible_margin: Range(0.0, 0.5)
    look_ahead_margin_deg: Range(0.0, 90.0)
    peek_bearing_deg: Range(0.0, 180.0)
    peek_range_m: Positive
    peek_strafe_fraction: Fraction  #: of walk.strafe_max
    peek_beyond_m: Positive  #: the head looks this far past the robot ahead
    peek_max_s: Positive  #: then give up peeking and search (head sweep, body turn)
    relocate_after_s: Positive
    relocate_radius_m: Positive  #: close enough to the centre spot: search there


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


class PredictedBallFile(Schema):
    enabled: bool = False
    turn_full_angle_deg: Range(1.0, 180.0) = 60.0
    walk_bearing_deg: Range(0.0, 180.0) = 30.0
    walk_min_distance_m: NonNegative = 0.6
    walk_fraction: Fraction = 0.6


class WallGuardFile(Schema):
    enabled: bool = False
    clearance_m: Range(0.0, 1.0) = 0.06
    side_clearance_m: Range(0.0, 1.0) = 0.0
    ball_ahead_deg: Range(0.0, 180.0) = 30.0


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
    predicted_ball: PredictedBallFile = PredictedBallFile()
    wall_guard: WallGuardFile = WallGuardFile()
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
