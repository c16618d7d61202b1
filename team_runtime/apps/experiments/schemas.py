"""Schemas of the experiments' TOML files (read by :mod:`team_runtime.config`).

``experiments.toml`` (paper 1's figures: ``[common]`` plus one section per
experiment; ``quick_<key>`` is the value of ``<key>`` in quick mode) and
``nao_adaptation.toml`` (paper 2's experiment and its physics oracle).
Units are in the key names.
"""

from __future__ import annotations

from team_runtime.config import Fraction, NonNegative, Positive, PositiveInt, Schema

Situations = list[tuple[str, int]]  #: (scenario name, number of situations)


class CommonFile(Schema):
    reach_m: Positive  #: the ball counts as reached within this distance
    blocking_corridor_m: Positive  #: half width of the corridor a rival blocks
    learner: str  #: robot id of the learner


class Fig10File(Schema):
    situations: Situations
    repeats: PositiveInt
    test_scenario: str
    test_situations: PositiveInt
    test_runs: PositiveInt
    episode_s: Positive
    levels: list[Positive]  #: similarity thresholds
    paper_trained_below: dict[str, float]  #: threshold -> fraction read off the paper's figure
    paper_untrained_below: dict[str, float]
    untrained_min_offset_m: NonNegative
    quick_situations: Situations | None = None
    quick_repeats: PositiveInt | None = None
    quick_test_situations: PositiveInt | None = None
    quick_test_runs: PositiveInt | None = None
    quick_episode_s: Positive | None = None


class Fig11File(Schema):
    scenario: str
    learn_episodes: PositiveInt
    eval_seeds: PositiveInt
    episode_s: Positive
    target_collision_ratio: Positive  #: target: pooled collisions after / before at most this
    target_own_cases: PositiveInt  #: target: own-experience cases kept, on every seed, at least
    target_own_share: Fraction  #: ... answering at least this share of the after-retrievals
    quick_learn_episodes: PositiveInt | None = None
    quick_eval_seeds: PositiveInt | None = None
    quick_episode_s: Positive | None = None


class GrowthFile(Schema):
    scenarios: list[str]
    labels: list[str]
    situations: PositiveInt  #: fixed Fig. 9 starts per scene, demonstrated over and over
    repeats: PositiveInt  #: rounds over a scene's situations
    episode_s: Positive
    paper_cases_coarse: list[int]
    paper_raw_total: int
    paper_after_vote_total: int
    paper_fine_one_stage_s: Positive
    paper_fine_two_stage_s: Positive
    holdout_every: PositiveInt
    queries: PositiveInt
    rounds: PositiveInt
    quick_situations: PositiveInt | None = None
    quick_repeats: PositiveInt | None = None
    quick_queries: PositiveInt | None = None


class LimpFile(Schema):
    bias_turn_deg_per_m: float  #: the limp: heading drift per metre walked forward, counter-clockwise positive
    bias_strafe_frac: float  #: sideways drift per unit forward speed, left positive
    probe_forward_m_s: Positive  #: the straight-walk probe's command
    probe_s: Positive
    situations: Situations  #: training starts, demonstrated on both bodies
    repeats: PositiveInt
    test_scenarios: list[str]  #: evaluation draws, round robin
    eval_draws: PositiveInt
    episode_s: Positive
    within_frac: Positive  #: target: (a) within this fraction of (c)
    trainer_min_forward_m: Positive  #: the trainer counter-steers once it has driven this far (robot_agent/demonstrate/trainer.py)
    quick_situations: Situations | None = None
    quick_repeats: PositiveInt | None = None
    quick_test_scenarios: list[str] | None = None
    quick_eval_draws: PositiveInt | None = None
    quick_episode_s: Positive | None = None


class ExperimentsFile(Schema):
    """``team_runtime/apps/experiments/experiments.toml``."""

    common: CommonFile
    fig10: Fig10File
    fig11: Fig11File
    growth: GrowthFile
    limp: LimpFile


Interval = tuple[float, float]  #: a uniform range [lo, hi]


class SplitFile(Schema):
    memory: PositiveInt  #: situations in the case memory
    test: PositiveInt  #: held-out situations
    quick_memory: PositiveInt | None = None
    quick_test: PositiveInt | None = None
    quick_max_epochs: PositiveInt | None = None


class OracleFile(Schema):
    shot_horizon_s: Positive
    dribble_time_s: Positive
    keep_distance_m: Positive
    min_progress_m: NonNegative
    touch_margin_m: NonNegative


class SituationsFile(Schema):
    ball_x: Interval  #: m
    ball_y: Interval
    goalie_x: Interval
    goalie_y: Interval
    p_goal_mouth: float  #: probabilities of the situation kinds
    mouth_ball_x: Interval
    mouth_ball_y: Interval
    mouth_goalie_off_line_m: float
    p_defender: float
    p_goalie: float
    p_kick_pose: float
    p_at_ball: float
    at_ball_distance: Interval
    near_distance: Interval
    near_bearing_deg: float
    heading_sigma_deg: float
    line_sigma_deg: float
    at_ball_heading_sigma: float  #: rad
    walk_in_at_ball_m: Interval
    walk_in_near_m: Interval
    ball_speed_m_s: Interval
    defender_x: Interval
    defender_ball_behind_m: Interval
    goalie_robot_from_line_m: Interval
    goalie_robot_y: Interval
    non_attacker_ball_x: Interval
    non_attacker_heading_sigma: float  #: rad
    min_robot_separation_m: NonNegative
    min_ball_goalie_m: NonNegative


class ObservationFile(Schema):
    duration_s: Positive
    stand_s: NonNegative
    search_period_s: Positive
    search_pan_frac: NonNegative
    search_far_nod_deg: float
    glance_start_s: NonNegative
    glance_s: NonNegative
    goal_heading: bool  #: correct the heading from the goal box seen beside the goalie
    max_heading_correction_deg: NonNegative
    goal_heading_one_side_cut: bool  #: heading also from a goal box cut at one image side
    goalie_default_offset_m: float
    unseen_goalie_lateral_m: float  #: m off the shot line an unseen goalie is assumed (0: its usual spot)


class TrackPlotFile(Schema):
    duration_s: Positive
    robot_start: tuple[float, float, float]  #: x m, y m, heading deg
    robot_forward_m_s: float
    robot_turn_deg_s: float
    ball_start: tuple[float, float]  #: m
    ball_velocity: tuple[float, float]  #: m/s


class NaoAdaptationFile(Schema):
    """``team_runtime/apps/experiments/nao_adaptation.toml``."""

    split: SplitFile
    oracle: OracleFile
    situations: SituationsFile
    observation: ObservationFile
    track_plot: TrackPlotFile
