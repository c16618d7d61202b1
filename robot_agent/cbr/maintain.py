"""Casebase maintenance (paper 1 §3.3, §5): reports, and deletions only on request.

* **null-motion cases** (§3.3: "any case with a null motion output should be
  removed from a fully reactive behavior because the robot would be stuck
  until the input instance changes"): every motion component within
  ``null_motion_epsilon``.  :func:`remove_null_motion` deletes them only with
  ``apply=True`` and only for reactive behaviours.
* **conflicting duplicates** (§5: "information in the casebase may lose
  integrity due to duplicated instances"): cases with equal discretized
  input and different outputs — the groups the majority vote would merge.
* **oscillating retrievals** (§3.3, §5: "the robot starts to oscillate"):
  pairs of cases closer than ``oscillation_distance`` whose motions point
  against each other (cosine ≤ ``oscillation_cosine``): alternating
  retrieval of the two reverses the robot back and forth.  Pairs are looked
  for within each presence-mask bucket; any pair across buckets is at least
  one slot's weight apart (4/30 for seek-ball), far above the threshold, so
  the restriction loses nothing while the threshold stays below that.  An
  :class:`OscillationMonitor` detects the same online from a retrieval log.
* **per-feature statistics**: presence count, min, max, mean, standard
  deviation of the raw normalized values, and the class histogram.

Nothing here deletes anything unless asked (``apply=True``).
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .case import Case, MotionVector
from .discretize import VoteGroup
from .retrieve import Casebase

_PAIR_ELEMENTS = 4_000_000  #: elements of one block of the pairwise distance computation (~32 MB of float64)


def null_motion_ids(casebase: Casebase, epsilon: float | None = None) -> list[int]:
    eps = casebase.config.maintain.null_motion_epsilon if epsilon is None else epsilon
    out = []
    for c in casebase:
        m = c.solution.motion
        if m is not None and max(abs(v) for v in m.as_tuple()) <= eps:
            out.append(c.id)
    return out


def remove_null_motion(casebase: Casebase, apply: bool = False, epsilon: float | None = None) -> list[int]:
    """Null-motion case ids of a reactive behaviour; deleted only when ``apply``.

    Non-reactive behaviours (where standing still may be the right answer)
    report nothing.
    """
    if not casebase.layout.reactive:
        return []
    ids = null_motion_ids(casebase, epsilon)
    if apply and ids:
        casebase.remove(ids)
    return ids


@dataclass(frozen=True)
class OscillationPair:
    a: int
    b: int
    distance: float
    cosine: float  #: of the two motion vectors


def _cos(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    nu = np.linalg.norm(u, axis=-1)
    nv = np.linalg.norm(v, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (u * v).sum(-1) / (nu * nv)


def oscillation_pairs(casebase: Casebase, distance: float | None = None, cosine: float | None = None) -> list[OscillationPair]:
    """Pairs of near cases with opposing motions, nearest first (see the module docstring)."""
    mc = casebase.config.maintain
    dmax = mc.oscillation_distance if distance is None else distance
    cmax = mc.oscillation_cosine if cosine is None else cosine
    if casebase.layout.output != "motion":
        return []
    out: list[OscillationPair] = []
    wn = casebase.layout.weight_vector / casebase.layout.weight_vector.sum()
    for b in casebase._buckets.values():
        n = b.n
        if n < 2:
            continue
        X = b.X[:, :n].T.astype(np.float64)
        ids = b.ids[:n]
        M = np.array([casebase.get(int(i)).solution.motion.as_tuple() for i in ids])
        w = wn[b.cols]
        step = max(1, _PAIR_ELEMENTS // (n * X.shape[1]))
        for s in range(0, n, step):
            blk = X[s : s + step]
            D = np.abs(blk[:, None, :] - X[None, :, :]) @ w
            C = _cos(M[s : s + step, None, :], M[None, :, :])
            ii, jj = np.nonzero((D <= dmax) & (C <= cmax))
            for i, j in zip(ii + s, jj):
                if i < j:
                    out.append(OscillationPair(int(ids[i]), int(ids[j]), float(D[i - s, j]), float(C[i - s, j])))
    out.sort(key=lambda p: (p.distance, p.a, p.b))
    return out


class OscillationMonitor:
    """Online detector of A-B-A-B retrieval alternations with opposing motions (§3.3).

    Feed every retrieval with :meth:`observe`; it returns the pair ``(A, B)``
    when the last ``window`` retrievals alternate between two cases whose
    motions point against each other, else ``None``.  :attr:`counts` keeps
    how often each pair was flagged, for the maintenance report.
    """

    def __init__(self, window: int | None = None, cosine: float | None = None, config: Any = None):
        from .config import default_config

        mc = (config or default_config()).maintain
        self.window = mc.oscillation_window if window is None else int(window)
        if self.window < 3:
            raise ValueError("oscillation window must be >= 3")
        self.cosine = mc.oscillation_cosine if cosine is None else float(cosine)
        self._log: deque[tuple[int, tuple[float, float, float]]] = deque(maxlen=self.window)
        self.counts: Counter[tuple[int, int]] = Counter()

    def observe(self, case_id: int, motion: MotionVector) -> tuple[int, int] | None:
        self._log.append((int(case_id), motion.as_tuple()))
        if len(self._log) < self.window:
            return None
        ids = [c for c, _ in self._log]
        a, b = ids[0], ids[1]
        if a == b or any(ids[k] != (a if k % 2 == 0 else b) for k in range(len(ids))):
            return None
        ma, mb = np.array(self._log[0][1]), np.array(self._log[1][1])
        c = float(_cos(ma, mb))
        if not c <= self.cosine:
            return None
        pair = (min(a, b), max(a, b))
        self.counts[pair] += 1
        self._log.clear()
        return pair


@dataclass(frozen=True)
class FeatureStats:
    name: str
    present: int
    minimum: float | None
    maximum: float | None
    mean: float | None
    std: float | None
    histogram: tuple[int, ...] = ()  #: cases per discretization class


def feature_stats(casebase: Casebase) -> list[FeatureStats]:
    lay = casebase.layout
    cases = list(casebase)
    X, _ = lay.matrix(c.instance for c in cases)
    comp = casebase._compiled
    codes = comp.codes(X) if comp is not None and len(X) else None
    out = []
    for j, name in enumerate(lay.feature_names):
        col = X[:, j]
        v = col[~np.isnan(col)]
        hist: tuple[int, ...] = ()
        if comp is not None:
            n_cls = int(comp.n_edges[j]) + 1
            cj = codes[:, j] if codes is not None else np.empty(0, dtype=np.int64)
            hist = tuple(np.bincount(cj[cj >= 0], minlength=n_cls).tolist())
        if len(v):
            out.append(FeatureStats(name, len(v), float(v.min()), float(v.max()), float(v.mean()), float(v.std()), hist))
        else:
            out.append(FeatureStats(name, 0, None, None, None, None, hist))
    return out


@dataclass(frozen=True)
class MaintenanceReport:
    behaviour: str
    cases: int
    provenance: dict[str, int]
    masks: dict[str, int]  #: index string -> cases
    null_motion: list[int]
    conflicts: list[VoteGroup]
    oscillations: list[OscillationPair]
    features: list[FeatureStats]
    efficiency: dict[str, float | int | None] = field(default_factory=dict)
    removed: list[int] = field(default_factory=list)  #: ids deleted on request

    def to_dict(self) -> dict[str, Any]:
        return {
            "behaviour": self.behaviour,
            "cases": self.cases,
            "provenance": self.provenance,
            "masks": self.masks,
            "efficiency": self.efficiency,
            "null_motion": self.null_motion,
            "conflicts": [
                {"case_ids": list(g.case_ids), "winner": g.winner_id, "outputs": [[list(k), n] for k, n in g.output_counts]}
                for g in self.conflicts
            ],
            "oscillations": [p.__dict__ for p in self.oscillations],
            "features": [f.__dict__ | {"histogram": list(f.histogram)} for f in self.features],
            "removed": self.removed,
        }


def maintenance_report(casebase: Casebase, *, remove_null: bool = False, apply_vote: bool = False) -> MaintenanceReport:
    """Everything §3.3/§5 asks to look at; deletes only what the flags ask for."""
    lay = casebase.layout
    removed: list[int] = []
    null = remove_null_motion(casebase, apply=remove_null)
    if remove_null:
        removed += null
    conflicts = list(casebase.vote(apply=False).conflicts) if len(casebase) else []
    if apply_vote and len(casebase):
        res = casebase.vote(apply=True)
        removed += list(res.removed_ids)
    cases: list[Case] = list(casebase)
    effs = [c.efficiency for c in cases if c.efficiency is not None]
    return MaintenanceReport(
        behaviour=lay.name,
        cases=len(casebase),
        provenance=dict(sorted(Counter(c.provenance.value for c in cases).items())),
        masks={lay.mask_string(m): n for m, n in casebase.masks().items()},
        null_motion=null,
        conflicts=conflicts,
        oscillations=oscillation_pairs(casebase),
        features=feature_stats(casebase),
        efficiency={
            "evaluated": len(effs),
            "mean": float(np.mean(effs)) if effs else None,
            "min": float(np.min(effs)) if effs else None,
            "max": float(np.max(effs)) if effs else None,
        },
        removed=sorted(removed),
    )
