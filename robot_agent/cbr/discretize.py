"""Discretization of case input features and the majority vote (paper 1 §3.1, §4.1, Fig. 7, Fig. 8).

§3.1: "Input features in the case instance can be discretized and indexed.
This process decreases the number of stored cases and also turns numeric data
into conceptual information."  §4.1: PAN classes were changed from eight
equal intervals to intervals denser in front of the robot (Fig. 7); the area
has eight classes "where the interval size grew in a quadratic form, because
area is defined over two dimensions" (Fig. 8); "Categorized cases with the
same input and different outputs were grouped by a majority vote to share the
most frequent output."  Fig. 12(b) "duplicated the discretization levels":
the fine preset.

The tables live in ``config/discretization.toml`` (preset name -> feature
type -> interior edges on the normalized [0, 1] scale).

Our reading of how a discretized feature enters the distance: a value in
class ``k`` of a feature with ``n`` classes is represented by its ordinal
``k / (n - 1)`` in [0, 1], so neighbouring classes are equally far apart
whatever their width (the denser front PAN classes thus weigh more in the
Manhattan distance, which is why they were made denser), and the per-feature
distance stays in [0, 1].  An absent object's features stay absent (NaN raw,
code -1).

Majority vote tie rule: among output groups of equal size, the one holding
the lowest case id wins (the earliest demonstrated answer, matching the
retrieval tie rule of :mod:`robot_agent.cbr.retrieve`); the kept case is the
lowest-id case of the winning group.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import msgspec
import numpy as np

from .case import Case
from .config import ConfigError, DiscretizationFile, load_cbr_file

FEATURE_TYPES = ("x", "y", "area", "clipped", "pan", "nod", "scalar")  #: the feature types a table may describe
PRESETS = ("coarse", "fine")  #: shipped presets


def _check_edges(source: str, name: str, edges: Any) -> tuple[float, ...]:
    if not isinstance(edges, (list, tuple)) or not edges:
        raise ConfigError(f"{source}: {name} must be a non-empty list of interval edges")
    out = []
    for e in edges:
        if isinstance(e, bool) or not isinstance(e, (int, float)):
            raise ConfigError(f"{source}: {name} edges must be numbers, got {e!r}")
        out.append(float(e))
    if not all(0.0 < e < 1.0 for e in out):
        raise ConfigError(f"{source}: {name} edges must lie strictly inside (0, 1)")
    if any(b <= a for a, b in zip(out, out[1:])):
        raise ConfigError(f"{source}: {name} edges must be strictly increasing")
    return tuple(out)


@dataclass(frozen=True)
class Discretizer:
    """Per-feature-type interval tables of one preset.

    ``tables`` maps a feature type (see :data:`FEATURE_TYPES`) to its
    interior edges.  :meth:`compile` binds the tables to a behaviour's
    column types for vectorised use.
    """

    name: str
    tables: tuple[tuple[str, tuple[float, ...]], ...]

    def __post_init__(self) -> None:
        t = self.tables
        if isinstance(t, Mapping):
            t = tuple(t.items())
        t = tuple(sorted((str(k), _check_edges(f"discretization {self.name!r}", str(k), v)) for k, v in t))
        missing = [f for f in FEATURE_TYPES if f not in dict(t)]
        if missing:
            raise ConfigError(f"discretization {self.name!r} lacks tables for {', '.join(missing)}")
        object.__setattr__(self, "tables", t)

    @classmethod
    def preset(cls, name: str = "coarse", path: str | Path | None = None) -> "Discretizer":
        """Load a preset (``coarse`` or ``fine``) from ``discretization.toml``."""
        presets, source = load_cbr_file(path, "discretization.toml", DiscretizationFile)
        if name not in presets:
            raise ConfigError(f"{source}: no discretization preset {name!r}; have {', '.join(sorted(presets))}")
        tables = {k: tuple(v) for k, v in msgspec.structs.asdict(presets[name]).items()}
        return cls(name, tuple(tables.items()))

    def edges(self, feature_type: str) -> tuple[float, ...]:
        for k, v in self.tables:
            if k == feature_type:
                return v
        raise ConfigError(f"discretization {self.name!r} has no table for feature type {feature_type!r}")

    def levels(self, feature_type: str) -> int:
        """Number of classes of ``feature_type``."""
        return len(self.edges(feature_type)) + 1

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "tables": {k: list(v) for k, v in self.tables}}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Discretizer":
        try:
            return cls(str(d["name"]), tuple(d["tables"].items()))
        except (KeyError, AttributeError):
            raise ConfigError("discretization snapshot needs 'name' and 'tables'") from None

    def compile(self, feature_types: Sequence[str]) -> "CompiledDiscretizer":
        return CompiledDiscretizer(self, tuple(feature_types))

    def labels(self, feature_type: str) -> list[str]:
        """Human-readable class intervals, e.g. ``[0.000, 0.016)``."""
        e = (0.0,) + self.edges(feature_type) + (1.0,)
        return [f"[{a:.3f}, {b:.3f}{']' if i == len(e) - 2 else ')'}" for i, (a, b) in enumerate(zip(e, e[1:]))]


class CompiledDiscretizer:
    """A :class:`Discretizer` bound to one column layout (vectorised numpy).

    Raw vectors hold NaN for the features of absent objects; their codes are
    -1 and their ordinals NaN.
    """

    _BULK_ROWS = 64  #: above this many rows, discretize column by column (memory), below in one broadcast

    def __init__(self, disc: Discretizer, feature_types: tuple[str, ...]):
        self.discretizer = disc
        self.feature_types = feature_types
        edges = [disc.edges(t) for t in feature_types]
        self._edges = edges
        width = max((len(e) for e in edges), default=1)
        mat = np.full((len(edges), width), np.inf)
        for i, e in enumerate(edges):
            mat[i, : len(e)] = e
        self._mat = mat
        self.n_edges = np.array([len(e) for e in edges], dtype=np.float64)  #: classes - 1 per column

    def _codes1(self, x: np.ndarray) -> np.ndarray:
        """Class index per feature of one vector: the number of edges ``<= x`` (NaN -> 0).

        Compared value by value against each column's own edges, so every
        value lands in the class the interval table says (edges belong to the
        class above them: intervals ``[a, b)``, the last ``[a, 1]``).
        """
        return (x[:, None] >= self._mat).sum(axis=1)

    def codes(self, x: np.ndarray) -> np.ndarray:
        """Class index per feature (int64, -1 for NaN) of a vector (F,) or matrix (N, F)."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape[-1] != len(self._edges):
            raise ValueError(f"expected {len(self._edges)} features, got {x.shape[-1]}")
        nan = np.isnan(x)
        if x.ndim == 1:
            c = self._codes1(x)
        elif x.shape[0] <= self._BULK_ROWS:
            c = (x[..., None] >= self._mat).sum(axis=-1).astype(np.int64)
        else:
            c = np.empty(x.shape, dtype=np.int64)
            for j, e in enumerate(self._edges):
                c[:, j] = np.searchsorted(np.asarray(e), x[:, j], side="right")
        c[nan] = -1
        return c

    def coded(self, x: np.ndarray, absent: float) -> np.ndarray:
        """Ordinals of one vector with ``absent`` in place of NaN (the retrieval query form)."""
        c = self._codes1(x)
        return np.where(np.isnan(x), absent, c / self.n_edges)

    def ordinal(self, x: np.ndarray) -> np.ndarray:
        """Ordinal value ``k / (n - 1)`` in [0, 1] per feature; NaN stays NaN."""
        c = self.codes(x)
        out = c / self.n_edges
        out[c < 0] = np.nan
        return out


# -- majority vote ---------------------------------------------------------------------------


@dataclass(frozen=True)
class VoteGroup:
    """Cases sharing one discretized input (§4.1)."""

    input_key: tuple[int, ...]  #: discretized codes, -1 for absent features
    case_ids: tuple[int, ...]  #: ascending
    winner_id: int  #: the case kept
    output_counts: tuple[tuple[tuple, int], ...]  #: output key -> count, most frequent first

    @property
    def conflicting(self) -> bool:
        """True when the group holds more than one distinct output."""
        return len(self.output_counts) > 1


@dataclass(frozen=True)
class VoteResult:
    kept: tuple[Case, ...]  #: one case per distinct discretized input, in id order
    removed_ids: tuple[int, ...]  #: the cases that the vote merges away
    groups: tuple[VoteGroup, ...]  #: groups of more than one case

    @property
    def conflicts(self) -> tuple[VoteGroup, ...]:
        return tuple(g for g in self.groups if g.conflicting)


def vote(cases: Iterable[Case], codes: Sequence[Sequence[int]], motion_levels: int) -> VoteResult:
    """Group cases with equal discretized input; each group shares its most frequent output (§4.1).

    ``codes[i]`` is the discretized input of ``cases[i]`` (see
    :meth:`robot_agent.cbr.retrieve.Casebase.discretize`); cases must have ids.
    Output equality uses :meth:`Solution.key` with ``motion_levels``.  Tie
    rule: equal counts -> the output group holding the lowest case id.  The
    kept case of a group is the lowest-id case with the winning output.
    """
    cases = list(cases)
    if len(cases) != len(codes):
        raise ValueError("vote needs one code row per case")
    groups: dict[tuple[int, ...], list[Case]] = {}
    for c, k in zip(cases, codes):
        if c.id is None:
            raise ValueError("vote needs cases with ids")
        groups.setdefault(tuple(int(v) for v in k), []).append(c)
    kept: list[Case] = []
    removed: list[int] = []
    out_groups: list[VoteGroup] = []
    for key, members in groups.items():
        members.sort(key=lambda c: c.id)
        by_out: dict[tuple, list[Case]] = {}
        for c in members:
            by_out.setdefault(c.solution.key(motion_levels), []).append(c)
        # most frequent; tie -> the group containing the lowest case id (members are id-sorted)
        ranked = sorted(by_out.items(), key=lambda kv: (-len(kv[1]), kv[1][0].id))
        winner = ranked[0][1][0]
        kept.append(winner)
        removed.extend(c.id for c in members if c.id != winner.id)
        if len(members) > 1:
            out_groups.append(
                VoteGroup(key, tuple(c.id for c in members), winner.id, tuple((k, len(v)) for k, v in ranked))
            )
    kept.sort(key=lambda c: c.id)
    out_groups.sort(key=lambda g: g.case_ids[0])
    return VoteResult(tuple(kept), tuple(sorted(removed)), tuple(out_groups))
