"""Configuration of the CBR engine, loaded from TOML shipped in the package.

Three files live in ``robot_agent/cbr/config/``:

* ``cbr.toml`` — retrieval, adaptation (Eq. 2), efficiency (Eq. 4), retain,
  vote, maintenance and store constants (:func:`load_config`);
* ``discretization.toml`` — the interval tables of the coarse and fine
  presets (Fig. 7, Fig. 8; :mod:`robot_agent.cbr.discretize`);
* ``behaviours.toml`` — which scene objects each behaviour uses
  (:mod:`robot_agent.cbr.layout`).

A user may pass their own file path instead of the shipped one.  A missing
key, a wrong type or a value out of range raises :class:`ConfigError` naming
the file and the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal, TypeVar

import msgspec

from team_runtime import config as _config
from team_runtime.config import Fraction, NonNegative, NonNegativeInt, Positive, PositiveInt, Schema


T = TypeVar("T")


class ConfigError(_config.ConfigError):
    """A CBR configuration file or value that cannot be used; names file and key."""


_CONFIG_DIR = resources.files("robot_agent.cbr") / "config"


# ---------------------------------------------------------------- file schemas
# The shapes of the three files with their ranges and cross-key checks; the
# builders (load_config, BehaviourLayout.from_file, Discretizer.preset) only
# convert units and assemble.


class RetrievalFile(Schema):
    tie_tolerance: Annotated[float, msgspec.Meta(ge=0.0, le=1e-3)]  #: distance units
    min_candidates: PositiveInt
    dtype: Literal["float64", "float32"]


class AdaptFile(Schema):
    distance_exact: Fraction
    distance_full: Fraction
    attraction_gain: Positive  #: normalized speed units
    repulsion_gain: NonNegative
    repulsion_range: Fraction
    repulsion_rho_min: Annotated[float, msgspec.Meta(ge=1e-6, le=1.0)]
    repulsion_max: Positive
    turn_full_angle_deg: Positive
    reuse_own_unadapted: bool

    def __post_init__(self) -> None:
        if self.distance_full <= self.distance_exact:
            raise ValueError("distance_full must be > distance_exact")


class EfficiencyFile(Schema):
    smoothness_gain: Positive
    safety_gain: Positive
    directness_gain: Positive
    decision_period_s: Positive
    trajectory_half_angle_deg: Annotated[float, msgspec.Meta(ge=0.0, le=180.0)]


class RetainFile(Schema):
    eta_threshold: Fraction
    improvement_margin: Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]
    blame_window_s: NonNegative
    blame_target_lost: bool
    blame_failed_episode: bool
    target_reached_m: Positive


class VoteFile(Schema):
    motion_levels: Annotated[int, msgspec.Meta(ge=2)]


class MaintainFile(Schema):
    null_motion_epsilon: Fraction
    oscillation_distance: Fraction
    oscillation_cosine: Annotated[float, msgspec.Meta(ge=-1.0, le=1.0)]
    oscillation_window: Annotated[int, msgspec.Meta(ge=3)]


class StoreFile(Schema):
    synchronous: Literal["FULL", "NORMAL", "EXTRA"]  #: SQLite PRAGMA synchronous
    busy_timeout_ms: NonNegativeInt


class CbrFile(Schema):
    """``robot_agent/cbr/config/cbr.toml``."""

    retrieval: RetrievalFile
    adapt: AdaptFile
    efficiency: EfficiencyFile
    retain: RetainFile
    vote: VoteFile
    maintain: MaintainFile
    store: StoreFile


class SlotFile(Schema):
    name: str
    kind: Literal["ball", "goal", "beacon", "mate", "rival"]
    tag: str = ""
    role: str = ""


class BehaviourFile(Schema):
    """One ``[<behaviour>]`` table of behaviours.toml."""

    slots: list[SlotFile]
    description: str = ""
    head: bool = True
    scalars: list[str] = []
    max_robots: NonNegativeInt | None = None
    target: str | None = None
    obstacles: list[str] = []
    reactive: bool = True
    output: Literal["motion", "behaviour"] = "motion"
    discretization: str | None = "coarse"  #: a preset of discretization.toml, or "none" (None in a snapshot)
    area_max: dict[str, Annotated[float, msgspec.Meta(gt=0.0, le=1.0)]] = {}  #: object kind -> largest image area fraction
    weights: dict[str, NonNegative] = {}


#: ``robot_agent/cbr/config/behaviours.toml``: behaviour name -> layout
BehavioursFile = dict[str, BehaviourFile]


#: the interval edges of one feature type: strictly inside (0, 1), at least one
Edges = Annotated[list[Annotated[float, msgspec.Meta(gt=0.0, lt=1.0)]], msgspec.Meta(min_length=1)]


class DiscretizationPresetFile(Schema):
    """One preset of discretization.toml: the interval edges of each feature type (normalized)."""

    x: Edges
    y: Edges
    area: Edges
    clipped: Edges
    pan: Edges
    nod: Edges
    scalar: Edges

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            edges = getattr(self, name)
            if any(b <= a for a, b in zip(edges, edges[1:])):
                raise ValueError(f"{name} edges must be strictly increasing")


#: ``robot_agent/cbr/config/discretization.toml``: preset name -> tables
DiscretizationFile = dict[str, DiscretizationPresetFile]


def load_cbr_file(name_or_path: str | Path | None, default_name: str, schema: type[T]) -> tuple[T, str]:
    """``(struct, source)`` of a CBR file: ``None`` or a bare name is a file shipped in
    robot_agent/cbr/config (``default_name`` for None), anything else a path."""
    if name_or_path is None:
        name_or_path = default_name
    p = Path(name_or_path)
    if p.is_absolute() or p.exists() or len(p.parts) > 1:
        return _config.load(p, schema, error=ConfigError), str(p)
    if not (_CONFIG_DIR / str(name_or_path)).is_file():
        raise ConfigError(f"no shipped config {name_or_path!r} in robot_agent/cbr/config")
    return _config.load_file(None, "robot_agent.cbr", f"config/{name_or_path}", schema, error=ConfigError)


@dataclass(frozen=True)
class RetrievalConfig:
    """§3.2 retrieval constants (``[retrieval]`` in cbr.toml)."""

    tie_tolerance: float = 1e-9  #: distance units; ties resolve to the lowest case id
    min_candidates: int = 1  #: stage-1 widening floor (1 = paper: best Jaccard level only)
    dtype: str = "float64"  #: in-memory array type


@dataclass(frozen=True)
class AdaptConfig:
    """§3.3 Eq. 2 adaptation and potential-field constants (``[adapt]``)."""

    distance_exact: float
    distance_full: float
    attraction_gain: float
    repulsion_gain: float
    repulsion_range: float
    repulsion_rho_min: float
    repulsion_max: float
    turn_full_angle: float  #: rad
    reuse_own_unadapted: bool = False  #: an own-experience case answers as it is (no Eq. 2)


@dataclass(frozen=True)
class EfficiencyConfig:
    """Eq. 4 gains and its evaluation constants (``[efficiency]``)."""

    smoothness_gain: float
    safety_gain: float
    directness_gain: float
    decision_period: float  #: s
    trajectory_half_angle: float  #: rad


@dataclass(frozen=True)
class MaintainConfig:
    null_motion_epsilon: float
    oscillation_distance: float
    oscillation_cosine: float
    oscillation_window: int


@dataclass(frozen=True)
class StoreConfig:
    synchronous: str
    busy_timeout_ms: int


@dataclass(frozen=True)
class CbrConfig:
    """Everything in ``cbr.toml``."""

    retrieval: RetrievalConfig
    adapt: AdaptConfig
    efficiency: EfficiencyConfig
    eta_threshold: float
    motion_levels: int
    maintain: MaintainConfig
    store: StoreConfig
    source: str
    improvement_margin: float = 0.0  #: η an adapted case must gain over its retrieved case's motion (``[retain]``)
    blame_window: float = 0.0  #: s; own-experience cases retrieved this long before a collision are forgotten
    blame_target_lost: bool = False  #: ... and before the module's target left the view
    blame_failed_episode: bool = False  #: ... and in a training episode that never reached the ball
    target_reached: float = 0.0  #: m; the ball estimate this close counts as the episode's ball reached


def load_config(path: str | Path | None = None) -> CbrConfig:
    """Load ``cbr.toml`` (the shipped one by default); ranges are :class:`CbrFile`'s."""
    f, source = load_cbr_file(path, "cbr.toml", CbrFile)
    return CbrConfig(
        retrieval=_config.build(RetrievalConfig, f.retrieval),
        adapt=_config.build(AdaptConfig, f.adapt),
        efficiency=_config.build(EfficiencyConfig, f.efficiency),
        eta_threshold=f.retain.eta_threshold,
        motion_levels=f.vote.motion_levels,
        maintain=_config.build(MaintainConfig, f.maintain),
        store=_config.build(StoreConfig, f.store),
        source=source,
        improvement_margin=f.retain.improvement_margin,
        blame_window=f.retain.blame_window_s,
        blame_target_lost=f.retain.blame_target_lost,
        blame_failed_episode=f.retain.blame_failed_episode,
        target_reached=f.retain.target_reached_m,
    )


_DEFAULT: CbrConfig | None = None


def default_config() -> CbrConfig:
    """The shipped ``cbr.toml``, loaded once."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = load_config()
    return _DEFAULT
