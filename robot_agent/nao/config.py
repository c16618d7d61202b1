"""Configuration of the NAO hierarchical CBR-neural controller (``nao.toml``).

Paper 2 §3 (Fig. 4): four levels adapted top-down.  Every level, feature and
MLP setting lives in ``robot_agent/nao/nao.toml``; this module reads it into
frozen dataclasses; :class:`NaoFile` validates it (a wrong key or value names
the file and the key path).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec
from msgspec import Meta

from team_runtime import config as _config
from team_runtime.config import NonNegative, Positive, PositiveInt, Schema
from team_runtime.specs import KickGeometry, SpecError, load_robot

LEVELS = ("role", "skill", "behavior", "primitive")
#: raw case features (the paper's rule example: Robot_x, Robot_y, Goalie_x, Goalie_y; plus the ball and heading)
RAW_FEATURES = ("robot_x", "robot_y", "robot_theta", "goalie_x", "goalie_y", "ball_x", "ball_y")
ADAPTERS = ("rules", "mlp")
ACTIVATIONS = ("tanh",)


class NaoConfigError(_config.ConfigError):
    """A NAO configuration, rule file or memory that cannot be used; names the file and key."""


# ---------------------------------------------------------------- file schema
# The shape of nao.toml with its ranges and cross-key checks (levels in order,
# features known, labels and edges consistent); load_nao_config only assembles
# and checks the robot spec's kick against the primitives.


class LevelFile(Schema):
    solutions: list[str]
    retrieval: dict[str, Positive]  #: raw case feature -> weight per metre or per radian
    features: list[str]
    adapter: Literal["rules", "mlp"]
    max_distance: Positive
    context: list[str] = []
    constrained_by: list[str] = []
    applies_to: dict[str, list[str]] = {}

    def __post_init__(self) -> None:
        for k in self.retrieval:
            if k not in RAW_FEATURES:
                raise ValueError(f"retrieval: unknown case feature {k!r} (known: {', '.join(RAW_FEATURES)})")


class FeatureFile(Schema):
    labels: list[str]
    order: list[str] | None = None  #: default: labels
    edges: list[float] | None = None  #: None: categorical
    goal_area_depth: Positive | None = None  #: m, robot_zone only
    goal_area_half_width: Positive | None = None  #: m, robot_zone only

    def __post_init__(self) -> None:
        order = self.labels if self.order is None else self.order
        if sorted(order) != sorted(self.labels) or len(set(self.labels)) != len(self.labels):
            raise ValueError(f"order must be a permutation of the distinct labels {tuple(self.labels)}")
        if self.edges is not None:
            if any(b <= a for a, b in zip(self.edges, self.edges[1:])):
                raise ValueError("edges must be strictly ascending")
            if len(self.labels) != len(self.edges) + 1:
                raise ValueError(f"labels must number len(edges) + 1 = {len(self.edges) + 1}")


class MlpFile(Schema):
    hidden: PositiveInt
    learning_rate: Annotated[float, Meta(gt=0.0, le=10.0)]
    momentum: Annotated[float, Meta(ge=0.0, lt=1.0)]
    activation: Literal["tanh"]
    target_rmse: Positive
    max_epochs: PositiveInt
    batch_size: PositiveInt
    target_value: Annotated[float, Meta(gt=0.0, le=1.0)]  #: the tanh target
    restarts: PositiveInt
    train_on: Literal["rules", "cases"] = "rules"  #: the mapped rules (§3.3) or leave-one-out case pairs (pairs.py)
    inputs: Literal["qualitative", "numeric"] = "qualitative"  #: label codes (§3.3) or feature values (pairs.py)

    def __post_init__(self) -> None:
        if self.train_on == "rules" and self.inputs != "qualitative":
            raise ValueError("inputs = 'numeric' needs train_on = 'cases' (rules have no values)")


class ControllerFile(Schema):
    """``[controller]``, read by controller.py (units in the names)."""

    memory: str  #: case memory path, relative to the package
    turn_gain: NonNegative  #: 1/s
    walk_gain: NonNegative  #: 1/s
    approach_slow_m: NonNegative
    kick_margin_m: NonNegative
    kick_heading_tolerance_deg: NonNegative
    push_s: NonNegative
    search_turn_rad_s: NonNegative
    search_back_m_s: NonNegative
    search_back_within_m: NonNegative
    search_period_s: NonNegative
    search_pan_frac: NonNegative
    search_far_nod_deg: NonNegative
    glance_every_s: NonNegative
    glance_s: NonNegative
    goalie_offset_m: NonNegative
    goalie_memory: NonNegative
    defender_distance_m: NonNegative
    keeper_line_m: NonNegative
    keeper_max_y_m: NonNegative


class PerceptionFile(Schema):
    """``[perception]``, read by perception.py: the goalie estimate (units in the names)."""

    pixel_noise_px: NonNegative
    area_noise_frac: NonNegative
    fallback_sigma_m: Positive
    min_range_m: Positive
    max_range_m: Positive
    edge_margin: NonNegative

    def __post_init__(self) -> None:
        if self.min_range_m >= self.max_range_m:
            raise ValueError("min_range_m must be below max_range_m")


class NaoFile(Schema):
    """``robot_agent/nao/nao.toml``."""

    pitch: str
    robot: str  #: the robot spec; its [kick] table gives the kick reach and angles
    levels: dict[str, LevelFile]
    features: dict[str, FeatureFile]
    mlp: MlpFile
    controller: ControllerFile | None = None
    perception: PerceptionFile | None = None

    def __post_init__(self) -> None:
        if tuple(self.levels) != LEVELS:
            raise ValueError(f"[levels] must define {LEVELS} in this (top-down) order, got {tuple(self.levels)}")
        for name, lv in self.levels.items():
            where = f"[levels.{name}]"
            for f in lv.features:
                if f not in self.features:
                    raise ValueError(f"{where}.features: unknown feature {f!r}")
            upper = LEVELS[: LEVELS.index(name)]
            for key, named in (("context", lv.context), ("constrained_by", lv.constrained_by), ("applies_to", lv.applies_to)):
                for up in named:
                    if up not in upper:
                        raise ValueError(f"{where}.{key}: {up!r} is not a level above {name!r}")
            for up, labels in lv.applies_to.items():
                bad = [s for s in labels if s not in self.levels[up].solutions]
                if bad:
                    raise ValueError(f"{where}.applies_to.{up}: unknown solutions {bad}")


@dataclass(frozen=True)
class FeatureSpec:
    """A qualitative feature: numeric value cut at ``edges`` into ``labels``, or categorical."""

    name: str
    labels: tuple[str, ...]
    order: tuple[str, ...]  #: labels in the order of their MLP code
    edges: tuple[float, ...] | None  #: None for categorical features
    params: tuple[tuple[str, float], ...] = ()

    def param(self, key: str) -> float:
        return dict(self.params)[key]

    def label_of(self, value: float) -> str:
        """The label of numeric ``value``: ``labels[i]`` for ``edges[i-1] <= value < edges[i]``."""
        if self.edges is None:
            raise NaoConfigError(f"feature {self.name!r} is categorical, not numeric")
        if not math.isfinite(value):
            raise NaoConfigError(f"feature {self.name!r}: value must be finite, got {value!r}")
        i = 0
        while i < len(self.edges) and value >= self.edges[i]:
            i += 1
        return self.labels[i]

    def code(self, label: str) -> float:
        """The §3.3 numeric mapping of ``label``: its position in ``order`` spread evenly over [-1, 1]."""
        try:
            k = self.order.index(label)
        except ValueError:
            raise NaoConfigError(f"feature {self.name!r} has no label {label!r} (labels: {self.labels})") from None
        n = len(self.order)
        return 0.0 if n == 1 else -1.0 + 2.0 * k / (n - 1)


@dataclass(frozen=True)
class LevelSpec:
    name: str
    solutions: tuple[str, ...]
    retrieval: tuple[tuple[str, float], ...]  #: (raw feature, weight per metre or per radian)
    features: tuple[str, ...]
    context: tuple[str, ...]  #: upper levels whose adapted solution is an MLP input
    constrained_by: tuple[str, ...]  #: upper levels whose adapted solution restricts retrieval
    adapter: str
    max_distance: float
    applies_to: tuple[tuple[str, tuple[str, ...]], ...] = ()

    @property
    def n_inputs(self) -> int:
        """MLP input width: N_i, R_i per feature, the retrieved solution, the context (§3.3)."""
        return 2 * len(self.features) + 1 + len(self.context)

    def solution_code(self, solution: str) -> float:
        """Scalar code of a retrieved solution in [-1, 1] (its position in ``solutions``)."""
        try:
            k = self.solutions.index(solution)
        except ValueError:
            raise NaoConfigError(f"level {self.name!r} has no solution {solution!r} (solutions: {self.solutions})") from None
        n = len(self.solutions)
        return 0.0 if n == 1 else -1.0 + 2.0 * k / (n - 1)

    def applies(self, upper: dict[str, str | None]) -> bool:
        """Whether this level is used for a situation whose upper solutions are ``upper``."""
        return all(upper.get(level) in labels for level, labels in self.applies_to)


@dataclass(frozen=True)
class MlpSpec:
    hidden: int
    learning_rate: float
    momentum: float
    activation: str
    target_rmse: float
    max_epochs: int
    batch_size: int
    target_value: float
    restarts: int
    train_on: str = "rules"  #: what the MLPs learn from: "rules" or "cases"
    inputs: str = "qualitative"  #: how features enter: "qualitative" or "numeric"


#: The robot's kick as the controller knows it: the robot spec's [kick] table.
KickSpec = KickGeometry


@dataclass(frozen=True)
class NaoConfig:
    pitch: str
    robot: str
    levels: tuple[LevelSpec, ...]
    features: tuple[FeatureSpec, ...]
    mlp: MlpSpec
    kick: KickSpec
    source: str
    controller: tuple[tuple[str, Any], ...] = ()  #: the [controller] table, read by controller.py
    perception: tuple[tuple[str, Any], ...] = ()  #: the [perception] table, read by perception.py

    def level(self, name: str) -> LevelSpec:
        for lv in self.levels:
            if lv.name == name:
                return lv
        raise NaoConfigError(f"no level {name!r} (levels: {[lv.name for lv in self.levels]})")

    def feature(self, name: str) -> FeatureSpec:
        for f in self.features:
            if f.name == name:
                return f
        raise NaoConfigError(f"no feature {name!r} (features: {[f.name for f in self.features]})")


def load_nao_config(path: str | Path | None = None) -> NaoConfig:
    """Load the shipped ``nao.toml`` or a user file with the same keys; ranges are :class:`NaoFile`'s."""
    f, source = _config.load_file(path, "robot_agent.nao", "nao.toml", NaoFile, error=NaoConfigError)
    feats = tuple(
        FeatureSpec(
            name,
            tuple(ff.labels),
            tuple(ff.labels if ff.order is None else ff.order),
            None if ff.edges is None else tuple(ff.edges),
            tuple((k, getattr(ff, k)) for k in ("goal_area_depth", "goal_area_half_width") if getattr(ff, k) is not None),
        )
        for name, ff in f.features.items()
    )
    levels = tuple(
        LevelSpec(
            name, tuple(lv.solutions), tuple(lv.retrieval.items()), tuple(lv.features), tuple(lv.context),
            tuple(lv.constrained_by), lv.adapter, lv.max_distance, tuple((k, tuple(v)) for k, v in lv.applies_to.items()),
        )
        for name, lv in f.levels.items()
    )
    mlp = MlpSpec(**msgspec.structs.asdict(f.mlp))
    try:
        kick = load_robot(f.robot).kick
    except SpecError as exc:
        raise NaoConfigError(f"{source}: robot = {f.robot!r}: {exc}") from None
    prim = f.levels["primitive"]
    if kick is None or set(dict(kick.angles)) != set(prim.solutions):
        raise NaoConfigError(
            f"{source}: the [kick] table of robot {f.robot!r} must give angles_deg for exactly the primitives {tuple(prim.solutions)}"
        )
    return NaoConfig(
        pitch=f.pitch,
        robot=f.robot,
        levels=levels,
        features=feats,
        mlp=mlp,
        kick=kick,
        source=source,
        controller=() if f.controller is None else tuple(msgspec.structs.asdict(f.controller).items()),
        perception=() if f.perception is None else tuple(msgspec.structs.asdict(f.perception).items()),
    )
