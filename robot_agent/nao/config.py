"""Configuration of the NAO hierarchical CBR-neural controller (``nao.toml``).

Paper 2 §3 (Fig. 4): four levels adapted top-down.  Every level, feature and
MLP setting lives in ``robot_agent/nao/nao.toml``; this module reads it into
frozen dataclasses and validates it (a wrong key names the file and the key).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from team_runtime import config as _config
from team_runtime.config import NonNegative, Positive, Schema
from team_runtime.specs import KickGeometry, SpecError, load_robot

LEVELS = ("role", "skill", "behavior", "primitive")
#: raw case features (the paper's rule example: Robot_x, Robot_y, Goalie_x, Goalie_y; plus the ball and heading)
RAW_FEATURES = ("robot_x", "robot_y", "robot_theta", "goalie_x", "goalie_y", "ball_x", "ball_y")
ADAPTERS = ("rules", "mlp")
ACTIVATIONS = ("tanh",)


class NaoConfigError(_config.ConfigError):
    """A NAO configuration, rule file or memory that cannot be used; names the file and key."""


# ---------------------------------------------------------------- file schema
# The shape of nao.toml; the cross-checks (levels in order, features known,
# labels and edges consistent) stay in load_nao_config.


class LevelFile(Schema):
    solutions: list[str]
    retrieval: dict[str, Positive]  #: raw case feature -> weight per metre or per radian
    features: list[str]
    adapter: str
    max_distance: Positive
    context: list[str] = []
    constrained_by: list[str] = []
    applies_to: dict[str, list[str]] = {}


class FeatureFile(Schema):
    labels: list[str]
    order: list[str] | None = None  #: default: labels
    edges: list[float] | None = None  #: None: categorical
    goal_area_depth: Positive | None = None  #: m, robot_zone only
    goal_area_half_width: Positive | None = None  #: m, robot_zone only


class MlpFile(Schema):
    hidden: int
    learning_rate: float
    momentum: float
    activation: str
    target_rmse: float
    max_epochs: int
    batch_size: int
    target_value: float
    restarts: int
    train_on: str = "rules"  #: "rules" (the mapped rules, §3.3) or "cases" (leave-one-out case pairs, pairs.py)
    inputs: str = "qualitative"  #: "qualitative" (label codes, §3.3) or "numeric" (feature values), pairs.py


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


class NaoFile(Schema):
    """``robot_agent/nao/nao.toml``."""

    pitch: str
    robot: str  #: the robot spec; its [kick] table gives the kick reach and angles
    levels: dict[str, LevelFile]
    features: dict[str, FeatureFile]
    mlp: MlpFile
    controller: ControllerFile | None = None
    perception: PerceptionFile | None = None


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


class _Reader:
    def __init__(self, data: dict[str, Any], source: str):
        self.data, self.source = data, source

    def get(self, node: dict[str, Any], key: str, where: str, kind: type | tuple[type, ...], default: Any = ...) -> Any:
        if key not in node:
            if default is not ...:
                return default
            raise NaoConfigError(f"{self.source}: missing key {where + key!r}")
        v = node[key]
        if kind in (float, int) and isinstance(v, bool):
            raise NaoConfigError(f"{self.source}: {where + key!r} must be a number, got {v!r}")
        if kind is float and isinstance(v, int):
            v = float(v)
        if not isinstance(v, kind):
            raise NaoConfigError(f"{self.source}: {where + key!r} has the wrong type {type(v).__name__}")
        if isinstance(v, float) and not math.isfinite(v):
            raise NaoConfigError(f"{self.source}: {where + key!r} must be finite")
        return v

    def strings(self, node: dict[str, Any], key: str, where: str, default: Any = ...) -> tuple[str, ...]:
        v = self.get(node, key, where, list, default)
        if not all(isinstance(s, str) for s in v):
            raise NaoConfigError(f"{self.source}: {where + key!r} must be a list of strings")
        return tuple(v)


def load_nao_config(path: str | Path | None = None) -> NaoConfig:
    """Load the shipped ``nao.toml`` or a user file with the same keys."""
    if path is None:
        data, source = _config.read_resource("robot_agent.nao", "nao.toml", error=NaoConfigError)
    else:
        data, source = _config.read(Path(path), error=NaoConfigError)
    _config.check(data, NaoFile, source, error=NaoConfigError)
    r = _Reader(data, source)

    feats: list[FeatureSpec] = []
    fdata = r.get(data, "features", "", dict)
    for name, node in fdata.items():
        w = f"features.{name}."
        labels = r.strings(node, "labels", w)
        order = r.strings(node, "order", w, default=list(labels))
        if sorted(order) != sorted(labels) or len(set(labels)) != len(labels):
            raise NaoConfigError(f"{source}: {w}order must be a permutation of the distinct labels {labels}")
        edges = None
        if "edges" in node:
            e = r.get(node, "edges", w, list)
            if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in e):
                raise NaoConfigError(f"{source}: {w}edges must be numbers")
            edges = tuple(float(x) for x in e)
            if list(edges) != sorted(edges) or len(set(edges)) != len(edges):
                raise NaoConfigError(f"{source}: {w}edges must be strictly ascending")
            if len(labels) != len(edges) + 1:
                raise NaoConfigError(f"{source}: {w}labels must number len(edges) + 1 = {len(edges) + 1}")
        params = tuple(
            (k, float(v)) for k, v in node.items()
            if k not in ("labels", "order", "edges") and isinstance(v, (int, float)) and not isinstance(v, bool)
        )
        feats.append(FeatureSpec(name, labels, order, edges, params))
    fnames = {f.name for f in feats}

    levels: list[LevelSpec] = []
    ldata = r.get(data, "levels", "", dict)
    if tuple(ldata) != LEVELS:
        raise NaoConfigError(f"{source}: [levels] must define {LEVELS} in this (top-down) order, got {tuple(ldata)}")
    for name, node in ldata.items():
        w = f"levels.{name}."
        retrieval = r.get(node, "retrieval", w, dict)
        for k, v in retrieval.items():
            if k not in RAW_FEATURES:
                raise NaoConfigError(f"{source}: {w}retrieval: unknown case feature {k!r} (known: {RAW_FEATURES})")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                raise NaoConfigError(f"{source}: {w}retrieval.{k} must be a positive weight")
        features = r.strings(node, "features", w)
        for f in features:
            if f not in fnames:
                raise NaoConfigError(f"{source}: {w}features: unknown feature {f!r}")
        upper = LEVELS[: LEVELS.index(name)]
        context = r.strings(node, "context", w, default=[])
        constrained = r.strings(node, "constrained_by", w, default=[])
        for lv in (*context, *constrained):
            if lv not in upper:
                raise NaoConfigError(f"{source}: {w}: {lv!r} is not a level above {name!r}")
        adapter = r.get(node, "adapter", w, str)
        if adapter not in ADAPTERS:
            raise NaoConfigError(f"{source}: {w}adapter must be one of {ADAPTERS}, got {adapter!r}")
        applies = r.get(node, "applies_to", w, dict, default={})
        applies_to = []
        for lv, labels in applies.items():
            if lv not in upper or not isinstance(labels, list):
                raise NaoConfigError(f"{source}: {w}applies_to.{lv} must name a level above with a list of solutions")
            applies_to.append((lv, tuple(labels)))
        max_d = r.get(node, "max_distance", w, float)
        if max_d <= 0:
            raise NaoConfigError(f"{source}: {w}max_distance must be > 0")
        levels.append(
            LevelSpec(
                name, r.strings(node, "solutions", w), tuple((k, float(v)) for k, v in retrieval.items()),
                features, context, constrained, adapter, max_d, tuple(applies_to),
            )
        )
    for lv in levels:
        for up, labels in lv.applies_to:
            known = next(x for x in levels if x.name == up).solutions
            bad = [s for s in labels if s not in known]
            if bad:
                raise NaoConfigError(f"{source}: levels.{lv.name}.applies_to.{up}: unknown solutions {bad}")

    m = r.get(data, "mlp", "", dict)
    mlp = MlpSpec(
        hidden=r.get(m, "hidden", "mlp.", int),
        learning_rate=r.get(m, "learning_rate", "mlp.", float),
        momentum=r.get(m, "momentum", "mlp.", float),
        activation=r.get(m, "activation", "mlp.", str),
        target_rmse=r.get(m, "target_rmse", "mlp.", float),
        max_epochs=r.get(m, "max_epochs", "mlp.", int),
        batch_size=r.get(m, "batch_size", "mlp.", int),
        target_value=r.get(m, "target_value", "mlp.", float),
        restarts=r.get(m, "restarts", "mlp.", int),
        train_on=r.get(m, "train_on", "mlp.", str) if "train_on" in m else "rules",
        inputs=r.get(m, "inputs", "mlp.", str) if "inputs" in m else "qualitative",
    )
    _check_mlp(mlp, source)

    robot = r.get(data, "robot", "", str)
    try:
        kick = load_robot(robot).kick
    except SpecError as exc:
        raise NaoConfigError(f"{source}: robot = {robot!r}: {exc}") from None
    prim = next(lv for lv in levels if lv.name == "primitive")
    if kick is None or set(dict(kick.angles)) != set(prim.solutions):
        raise NaoConfigError(
            f"{source}: the [kick] table of robot {robot!r} must give angles_deg for exactly the primitives {prim.solutions}"
        )
    return NaoConfig(
        pitch=r.get(data, "pitch", "", str),
        robot=robot,
        levels=tuple(levels),
        features=tuple(feats),
        mlp=mlp,
        kick=kick,
        source=source,
        controller=tuple(r.get(data, "controller", "", dict, default={}).items()),
        perception=tuple(r.get(data, "perception", "", dict, default={}).items()),
    )


def _check_mlp(mlp: MlpSpec, source: str) -> None:
    if min(mlp.hidden, mlp.max_epochs, mlp.restarts, mlp.batch_size) < 1:
        raise NaoConfigError(f"{source}: mlp.hidden, max_epochs, batch_size and restarts must be >= 1")
    if not 0 < mlp.learning_rate <= 10 or not 0 <= mlp.momentum < 1:
        raise NaoConfigError(f"{source}: mlp.learning_rate must lie in (0, 10], mlp.momentum in [0, 1)")
    if mlp.train_on not in ("rules", "cases"):
        raise NaoConfigError(f"{source}: mlp.train_on must be 'rules' or 'cases', got {mlp.train_on!r}")
    if mlp.inputs not in ("qualitative", "numeric"):
        raise NaoConfigError(f"{source}: mlp.inputs must be 'qualitative' or 'numeric', got {mlp.inputs!r}")
    if mlp.train_on == "rules" and mlp.inputs != "qualitative":
        raise NaoConfigError(f"{source}: mlp.inputs = 'numeric' needs mlp.train_on = 'cases' (rules have no values)")
    if mlp.activation not in ACTIVATIONS:
        raise NaoConfigError(f"{source}: mlp.activation must be one of {ACTIVATIONS}, got {mlp.activation!r}")
    if not 0 < mlp.target_value <= 1 or mlp.target_rmse <= 0:
        raise NaoConfigError(f"{source}: mlp.target_value must lie in (0, 1], mlp.target_rmse > 0")
