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

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec

from team_runtime import config as _config
from team_runtime.config import Fraction, NonNegative, NonNegativeInt, Positive, PositiveInt, Schema


class ConfigError(_config.ConfigError):
    """A CBR configuration file or value that cannot be used; names file and key."""


_CONFIG_DIR = resources.files("robot_agent.cbr") / "config"


# ---------------------------------------------------------------- file schemas
# The shapes of the three files; the cross-checks (ranges between keys,
# strictly increasing edges, known slot kinds) stay in their builders.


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
    kind: str  #: ball, goal, beacon, mate, rival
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
    discretization: str = "coarse"  #: a preset of discretization.toml, or "none"
    area_max: dict[str, Positive] = {}  #: object kind -> largest image area fraction
    weights: dict[str, NonNegative] = {}


#: ``robot_agent/cbr/config/behaviours.toml``: behaviour name -> layout
BehavioursFile = dict[str, BehaviourFile]


class DiscretizationPresetFile(Schema):
    """One preset of discretization.toml: the interval edges of each feature type (normalized)."""

    x: list[float]
    y: list[float]
    area: list[float]
    clipped: list[float]
    pan: list[float]
    nod: list[float]
    scalar: list[float]


#: ``robot_agent/cbr/config/discretization.toml``: preset name -> tables
DiscretizationFile = dict[str, DiscretizationPresetFile]


def read_toml(name_or_path: str | Path | None, default_name: str, schema: Any = None) -> tuple[dict[str, Any], str]:
    """Read a TOML file (``None``: ``default_name`` shipped in robot_agent/cbr/config, or a path)
    and check it against ``schema``."""
    if name_or_path is None:
        name_or_path = default_name
    p = Path(name_or_path)
    if p.is_absolute() or p.exists() or len(p.parts) > 1:
        data, source = _config.read(p, error=ConfigError)
    else:
        if not (_CONFIG_DIR / str(name_or_path)).is_file():
            raise ConfigError(f"no shipped config {name_or_path!r} in robot_agent/cbr/config")
        data, source = _config.read_resource("robot_agent.cbr", f"config/{name_or_path}", error=ConfigError)
    if schema is not None:
        _config.check(data, schema, source, error=ConfigError)
    return data, source


class Reader:
    """Typed access to a TOML table with errors naming the file and key."""

    def __init__(self, data: dict[str, Any], source: str, prefix: str = ""):
        self.data, self.source, self.prefix = data, source, prefix

    def _name(self, key: str) -> str:
        return f"{self.prefix}{key}"

    def table(self, key: str) -> "Reader":
        node = self.data.get(key)
        if not isinstance(node, dict):
            raise ConfigError(f"{self.source}: missing table [{self._name(key)}]")
        return Reader(node, self.source, f"{self._name(key)}.")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        if key not in self.data:
            if default is not ...:
                return default
            raise ConfigError(f"{self.source}: missing key {self._name(key)!r}")
        return self.data[key]

    def number(self, key: str, default: Any = ..., lo: float = -math.inf, hi: float = math.inf) -> float:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{self.source}: {self._name(key)!r} must be a number, got {type(v).__name__}")
        v = float(v)
        if not math.isfinite(v) or not lo <= v <= hi:
            raise ConfigError(f"{self.source}: {self._name(key)!r} = {v} must be finite and within [{lo}, {hi}]")
        return v

    def positive(self, key: str, default: Any = ...) -> float:
        v = self.number(key, default)
        if v <= 0:
            raise ConfigError(f"{self.source}: {self._name(key)!r} must be > 0, got {v}")
        return v

    def integer(self, key: str, default: Any = ..., lo: int = -(2**62), hi: int = 2**62) -> int:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise ConfigError(f"{self.source}: {self._name(key)!r} must be an integer, got {type(v).__name__}")
        if not lo <= v <= hi:
            raise ConfigError(f"{self.source}: {self._name(key)!r} = {v} must be within [{lo}, {hi}]")
        return v

    def string(self, key: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        v = self.raw(key, default)
        if not isinstance(v, str):
            raise ConfigError(f"{self.source}: {self._name(key)!r} must be a string, got {type(v).__name__}")
        if choices is not None and v not in choices:
            raise ConfigError(f"{self.source}: {self._name(key)!r} = {v!r} must be one of {', '.join(choices)}")
        return v

    def boolean(self, key: str, default: Any = ...) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            raise ConfigError(f"{self.source}: {self._name(key)!r} must be true or false, got {type(v).__name__}")
        return v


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


def load_config(path: str | Path | None = None) -> CbrConfig:
    """Load ``cbr.toml`` (the shipped one by default)."""
    data, source = read_toml(path, "cbr.toml", CbrFile)
    r = Reader(data, source)
    rt = r.table("retrieval")
    retrieval = RetrievalConfig(
        tie_tolerance=rt.number("tie_tolerance", lo=0.0, hi=1e-3),
        min_candidates=rt.integer("min_candidates", lo=1),
        dtype=rt.string("dtype", choices=("float64", "float32")),
    )
    at = r.table("adapt")
    adapt = AdaptConfig(
        distance_exact=at.number("distance_exact", lo=0.0, hi=1.0),
        distance_full=at.number("distance_full", lo=0.0, hi=1.0),
        attraction_gain=at.positive("attraction_gain"),
        repulsion_gain=at.number("repulsion_gain", lo=0.0),
        repulsion_range=at.number("repulsion_range", lo=0.0, hi=1.0),
        repulsion_rho_min=at.number("repulsion_rho_min", lo=1e-6, hi=1.0),
        repulsion_max=at.positive("repulsion_max"),
        turn_full_angle=math.radians(at.positive("turn_full_angle_deg")),
        reuse_own_unadapted=at.boolean("reuse_own_unadapted"),
    )
    if adapt.distance_full <= adapt.distance_exact:
        raise ConfigError(f"{source}: adapt.distance_full must be > adapt.distance_exact")
    et = r.table("efficiency")
    eff = EfficiencyConfig(
        smoothness_gain=et.positive("smoothness_gain"),
        safety_gain=et.positive("safety_gain"),
        directness_gain=et.positive("directness_gain"),
        decision_period=et.positive("decision_period_s"),
        trajectory_half_angle=math.radians(et.number("trajectory_half_angle_deg", lo=0.0, hi=180.0)),
    )
    mt = r.table("maintain")
    maintain = MaintainConfig(
        null_motion_epsilon=mt.number("null_motion_epsilon", lo=0.0, hi=1.0),
        oscillation_distance=mt.number("oscillation_distance", lo=0.0, hi=1.0),
        oscillation_cosine=mt.number("oscillation_cosine", lo=-1.0, hi=1.0),
        oscillation_window=mt.integer("oscillation_window", lo=3),
    )
    st = r.table("store")
    store = StoreConfig(
        synchronous=st.string("synchronous", choices=("FULL", "NORMAL", "EXTRA")),
        busy_timeout_ms=st.integer("busy_timeout_ms", lo=0),
    )
    return CbrConfig(
        retrieval=retrieval,
        adapt=adapt,
        efficiency=eff,
        eta_threshold=r.table("retain").number("eta_threshold", lo=0.0, hi=1.0),
        motion_levels=r.table("vote").integer("motion_levels", lo=2),
        maintain=maintain,
        store=store,
        source=source,
        improvement_margin=r.table("retain").number("improvement_margin", lo=0.0, hi=1.0),
        blame_window=r.table("retain").number("blame_window_s", lo=0.0),
        blame_target_lost=r.table("retain").boolean("blame_target_lost"),
    )


_DEFAULT: CbrConfig | None = None


def default_config() -> CbrConfig:
    """The shipped ``cbr.toml``, loaded once."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = load_config()
    return _DEFAULT
