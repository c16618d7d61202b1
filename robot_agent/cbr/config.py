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
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any


class ConfigError(ValueError):
    """A CBR configuration file or value that cannot be used; names file and key."""


_CONFIG_DIR = resources.files("robot_agent.cbr") / "config"


def read_toml(name_or_path: str | Path, default_name: str) -> tuple[dict[str, Any], str]:
    """Read a TOML file: ``None``-like default name from the package, or a path."""
    if name_or_path is None:
        name_or_path = default_name
    p = Path(name_or_path)
    if p.is_absolute() or p.exists() or len(p.parts) > 1:
        if not p.is_file():
            raise ConfigError(f"config file {p} does not exist")
        text, source = p.read_text(encoding="utf-8"), str(p)
    else:
        res = _CONFIG_DIR / str(name_or_path)
        if not res.is_file():
            raise ConfigError(f"no shipped config {name_or_path!r} in robot_agent/cbr/config")
        text, source = res.read_text(encoding="utf-8"), f"robot_agent/cbr/config/{name_or_path}"
    try:
        return tomllib.loads(text), source
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None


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


def load_config(path: str | Path | None = None) -> CbrConfig:
    """Load ``cbr.toml`` (the shipped one by default)."""
    data, source = read_toml(path, "cbr.toml")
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
    )


_DEFAULT: CbrConfig | None = None


def default_config() -> CbrConfig:
    """The shipped ``cbr.toml``, loaded once."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = load_config()
    return _DEFAULT
