"""The casebase and its 1-stage and 2-stage retrieval (paper 1 §3.2, Eq. 1, Fig. 5).

Distance (§3.2: "dimensions are perceptually separable, so we use a
Manhattan normalized distance"): for a query ``q`` and a case ``c`` with
per-feature weights ``w`` (the behaviour's layout),

    d(q, c) = sum_i w_i * delta_i(q_i, c_i) / sum_i w_i              in [0, 1]

with ``delta_i = |q_i - c_i|`` when the feature is present in both (values
are normalized, or discretized ordinals, in [0, 1]), ``0`` when the object is
absent from both, and ``1`` — the largest per-feature distance — when the
object is present in only one of them.  (The paper does not say how absent
objects enter the Manhattan stage; this is our reading: an object seen in one
scene and not in the other is as different as a feature can be.)  In memory
absent features hold the sentinel ``-1``, so ``delta_i = min(|q_i - c_i|, 1)``
realises all three cases in one vectorised expression.

**1-stage** retrieval: the case with the smallest ``d`` among all cases.

**2-stage** retrieval (Eq. 1): every case has a binary presence index (bit
``i`` = slot ``i`` present).  Stage 1 compares the query's index ``p`` with
each case's index ``c_i`` by the Jaccard similarity

    J(p, c_i) = M11 / (M01 + M10 + M11)                                  (1)

(M11: objects in both; M10: in ``p`` only; M01: in ``c_i`` only; the
extracted text prints "M10" twice, the second is M01).  Empty-set case: when
neither index has any object (M01 + M10 + M11 = 0) the scenes agree, J = 1.
"A list with the most similar strings is generated": the candidate set is
every case whose index has the highest Jaccard similarity among the indices
present in the casebase (``min_candidates`` in ``cbr.toml`` may widen it to
the next levels; 1 = the paper's rule).  Stage 2 is the Manhattan distance
above over the candidates only.  Cases are kept in buckets by presence mask
(contiguous arrays holding only the columns present for that mask), so stage
1 ranks the distinct masks — at most ``2**slots``, cached per query mask — and
never scans cases.

Ties: distances within ``tie_tolerance`` of the minimum are equal and the
lowest case id wins (deterministic; the oldest case).

Memory layout and speed (the retrieval target is <= 20 us per query at 3,500
cases): each bucket is column-major (columns x cases, float64 by default) so
numpy's inner loops run along the cases; buckets above ``BLOCK_ELEMENTS`` are
scanned in cache-sized blocks; and in a discretized casebase a bucket of at
least ``LUT_MIN_ROWS`` cases also keeps each case's joint class code per
column group (one object slot, 8 x 8 x 8 x 2 codes, is one group), so a query
builds one small table of per-code distances per group and gathers from it —
the same per-feature terms, summed in a different order (ties are then
within the tolerance).  The stage-1 ranking is cached per query mask and
rebuilt only when a mask appears or disappears.

A :class:`RetrievalResult` explains itself: case id, distance, each
feature's contribution (lazily computed; they sum to the distance), the
stage-1 candidate count and masks, the best Jaccard similarity and which
stage decided (``"stage1"`` when a single candidate was left, else
``"stage2"``; ``"1-stage"`` for 1-stage retrieval).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np

from .protocol import Retrieval, check_k
from .case import Case, CaseError, InputInstance, MotionVector, Solution
from .config import CbrConfig, RetrievalConfig, default_config
from .discretize import CompiledDiscretizer, Discretizer, VoteResult, vote
from .layout import BehaviourLayout

ABSENT = -1.0  #: in-memory value of an absent object's features: |ABSENT - v| >= 1 for every v in [0, 1]
#: Buckets above this many elements (rows x columns) are scanned in blocks of about this size, so that
#: the temporaries stay in the CPU cache (512 KiB of float64) instead of streaming through memory.
BLOCK_ELEMENTS = 65_536


def jaccard(p: int, c: int) -> float:
    """Eq. 1 on two presence masks; J(empty, empty) = 1."""
    union = (p | c).bit_count()
    return 1.0 if union == 0 else (p & c).bit_count() / union


#: Buckets of a discretized casebase with at least this many cases compute distances through joint-code
#: lookup tables (exact: the same per-feature terms, summed per column group) instead of float arrays.
LUT_MIN_ROWS = 8192
#: Largest joint-code table: columns are grouped while the product of their class counts stays within
#: this (a coarse object slot, 8 x 8 x 8 x 2 = 1024 codes, is one group; pan x nod another).
LUT_TABLE_MAX = 4096


def _column_groups(levels: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Greedy grouping of consecutive columns: (local columns, strides of the joint code)."""
    groups, cur, prod = [], [], 1
    for c, L in enumerate(levels.tolist()):
        if cur and prod * L > LUT_TABLE_MAX:
            groups.append(cur)
            cur, prod = [], 1
        cur.append(c)
        prod *= L
    if cur:
        groups.append(cur)
    out = []
    for g in groups:
        lv = levels[g]
        strides = np.array([int(np.prod(lv[i + 1 :])) for i in range(len(g))], dtype=np.intp)
        out.append((np.array(g, dtype=np.intp), strides))
    return out


class _Bucket:
    """The cases of one presence mask: ids and their present columns, contiguous.

    ``X`` is column-major, shape (columns, capacity): numpy's inner loops
    then run along the cases, not along the ~10 columns of one case, which is
    up to 3 times faster for the bucket sizes of a real casebase.

    For a discretized casebase the bucket also keeps (lazily, once it is
    large) each row's joint class code per column group, so that a query
    costs one table gather per group instead of |x - q| over every column.
    """

    __slots__ = ("mask", "cols", "X", "ids", "n", "levels", "grid", "groups", "lut", "lut_n", "ascending")

    def __init__(self, mask: int, cols: np.ndarray, dtype: np.dtype, cap: int = 16, levels: np.ndarray | None = None):
        self.mask = mask
        self.cols = cols
        self.X = np.empty((len(cols), cap), dtype=dtype)
        self.ids = np.empty(cap, dtype=np.int64)
        self.n = 0
        self.levels = None if levels is None else levels[cols].astype(np.intp)
        self.grid = None if levels is None else [np.arange(L) / (L - 1) for L in self.levels.tolist()]
        self.groups = None if levels is None or not len(cols) else _column_groups(self.levels)
        self.lut: np.ndarray | None = None
        self.lut_n = 0
        self.ascending = True  #: ids strictly increasing along the bucket (then the first near-minimum is the lowest id)

    def _reserve(self, extra: int) -> None:
        need = self.n + extra
        if need > len(self.ids):
            cap = max(need, 2 * len(self.ids))
            X = np.empty((self.X.shape[0], cap), dtype=self.X.dtype)
            X[:, : self.n] = self.X[:, : self.n]
            ids = np.empty(cap, dtype=np.int64)
            ids[: self.n] = self.ids[: self.n]
            self.X, self.ids = X, ids

    def extend(self, rows_full: np.ndarray, ids: np.ndarray) -> None:
        k = len(ids)
        self._reserve(k)
        self.X[:, self.n : self.n + k] = rows_full[:, self.cols].T
        if self.ascending and k and ((self.n and ids[0] <= self.ids[self.n - 1]) or (k > 1 and (np.diff(ids) <= 0).any())):
            self.ascending = False
        self.ids[self.n : self.n + k] = ids
        self.n += k

    def keep(self, keep: np.ndarray) -> None:
        X, ids = self.X[:, : self.n][:, keep], self.ids[: self.n][keep]
        self.n = len(ids)
        self.X = np.ascontiguousarray(X) if self.n else np.empty((len(self.cols), 16), dtype=self.X.dtype)
        self.ids = ids if self.n else np.empty(16, dtype=np.int64)
        self.lut, self.lut_n = None, 0

    def lut_index(self) -> np.ndarray:
        """Joint class codes (groups, n), extended incrementally as cases arrive."""
        n = self.n
        if self.lut is None or self.lut.shape[1] < n:
            new = np.empty((len(self.groups), len(self.ids)), dtype=np.intp)
            if self.lut is not None:
                new[:, : self.lut_n] = self.lut[:, : self.lut_n]
            self.lut = new
        if self.lut_n < n:
            s = self.lut_n
            codes = np.rint(self.X[:, s:n].T.astype(np.float64) * (self.levels - 1)).astype(np.intp)
            for g, (cols, strides) in enumerate(self.groups):
                self.lut[g, s:n] = codes[:, cols] @ strides
            self.lut_n = n
        return self.lut[:, :n]

    def distances(self, qb: np.ndarray, wl: np.ndarray, scratch: np.ndarray) -> np.ndarray:
        """Weighted Manhattan terms ``|X - qb| @ wl`` of every row (without the presence penalty)."""
        n = self.n
        if self.groups is None or n < LUT_MIN_ROWS:
            return _bucket_distances(self.X[:, :n], qb, wl, scratch)
        idx = self.lut_index()
        d = None
        for g, (cols, _) in enumerate(self.groups):
            T = None
            for c in cols.tolist():
                t = float(wl[c]) * np.abs(self.grid[c] - float(qb[c]))
                T = t if T is None else (T[:, None] + t).ravel()
            v = T[idx[g]]
            d = v if d is None else np.add(d, v, out=d)
        return d


def _bucket_distances(Xt: np.ndarray, qb: np.ndarray, wl: np.ndarray, scratch: np.ndarray) -> np.ndarray:
    """``wl @ |Xt - qb|`` for a column-major (k, n) bucket, blockwise for large buckets (same arithmetic)."""
    k, n = Xt.shape
    if k == 0:
        return np.zeros(n, dtype=Xt.dtype)
    qc = qb[:, None]
    if n * k <= BLOCK_ELEMENTS:
        B = Xt - qc
        np.abs(B, out=B)
        return wl @ B
    cols = max(1, BLOCK_ELEMENTS // k)
    d = np.empty(n, dtype=Xt.dtype)
    for s in range(0, n, cols):
        e = min(s + cols, n)
        buf = scratch[: (e - s) * k].reshape(k, e - s)
        np.subtract(Xt[:, s:e], qc, out=buf)
        np.abs(buf, out=buf)
        np.dot(wl, buf, out=d[s:e])
    return d


class _Plan:
    """Stage-1 outcome for one query mask: candidate buckets with their weights."""

    __slots__ = ("parts", "masks", "jaccard", "single")

    def __init__(self, parts, masks, jac):
        self.parts = parts  # list of (bucket, w_local / W, penalty / W)
        self.masks = masks
        self.jaccard = jac
        self.single = parts[0] if len(parts) == 1 else None


class QueryError(ValueError):
    """A retrieval query that does not fit the casebase's layout; the message names what is wrong."""


class QueryLengthError(QueryError):
    """The query vector has the wrong number of features."""


class QueryNaNError(QueryError):
    """A query feature is NaN (absent objects are marked by the mask and ``ABSENT``, never NaN)."""


class QueryInfError(QueryError):
    """A query feature is infinite."""


class QueryRangeError(QueryError):
    """A present feature lies outside [0, 1], or an absent object's feature is not ``ABSENT``."""


class QueryMaskError(QueryError):
    """The presence mask has bits of object slots the layout does not have (or is negative)."""


class Query:
    """A prepared query: coded feature vector (ABSENT for absent objects) and mask.

    Queries made by :meth:`Casebase.query` come from a validated
    :class:`InputInstance` and are marked ``checked``.  A query built by hand
    (``Query(vector, mask)``) is validated by :meth:`Casebase.retrieve` and
    :meth:`Casebase.candidates` the first time it is used (raising a
    :class:`QueryError` subclass) and then marked checked.  ``checked=True``
    is the documented unchecked path for internal callers that built the
    vector from validated parts: no validation is paid on the hot path, and a
    wrong vector gives a meaningless result instead of an error.
    """

    __slots__ = ("vector", "mask", "instance", "checked")

    def __init__(self, vector: np.ndarray, mask: int, instance: InputInstance | None = None, *, checked: bool = False):
        self.vector = vector
        self.mask = int(mask)
        self.instance = instance
        self.checked = bool(checked)


class RetrievalResult:
    """The retrieved case and why (see the module docstring)."""

    __slots__ = (
        "case_id",
        "distance",
        "stage",
        "candidates",
        "candidate_masks",
        "jaccard",
        "query_mask",
        "_cb",
        "_q",
        "_row",
        "_cols",
        "_contrib",
    )

    def __init__(self, cb, case_id, distance, stage, candidates, masks, jac, qmask, q, row, cols):
        self.case_id: int = case_id
        self.distance: float = distance
        self.stage: str = stage  #: "stage1", "stage2" or "1-stage"
        self.candidates: int = candidates  #: cases compared in the Manhattan stage
        self.candidate_masks: tuple[int, ...] = masks
        self.jaccard: float | None = jac  #: best Eq. 1 similarity (None for 1-stage)
        self.query_mask: int = qmask
        self._cb, self._q, self._row, self._cols = cb, q, row, cols
        self._contrib = None

    @property
    def case(self) -> Case:
        return self._cb.get(self.case_id)

    @property
    def solution(self) -> Solution:
        return self._cb.get(self.case_id).solution

    @property
    def case_vector(self) -> np.ndarray:
        """The retrieved case's coded feature vector (ABSENT for absent objects)."""
        full = np.full(len(self._q), ABSENT)
        full[self._cols] = self._row
        return full

    @property
    def contributions(self) -> tuple[tuple[str, float], ...]:
        """Per-feature share ``w_i * delta_i / sum(w)`` of the distance; they sum to it."""
        if self._contrib is None:
            lay = self._cb.layout
            w = lay.weight_vector / lay.weight_vector.sum()
            delta = np.minimum(np.abs(self.case_vector - self._q.astype(np.float64)), 1.0)
            self._contrib = tuple(zip(lay.feature_names, (w * delta).tolist()))
        return self._contrib

    def top_contributions(self, k: int = 5) -> list[tuple[str, float]]:
        return sorted((c for c in self.contributions if c[1] > 0), key=lambda c: -c[1])[:k]

    def to_dict(self) -> dict[str, Any]:
        lay = self._cb.layout
        return {
            "case_id": self.case_id,
            "distance": self.distance,
            "stage": self.stage,
            "candidates": self.candidates,
            "candidate_masks": [lay.mask_string(m) for m in self.candidate_masks],
            "jaccard": self.jaccard,
            "query_mask": lay.mask_string(self.query_mask),
            "contributions": {k: v for k, v in self.contributions if v > 0},
        }

    def explain(self) -> str:
        lay = self._cb.layout
        parts = ", ".join(f"{k} {v:.4f}" for k, v in self.top_contributions())
        j = "" if self.jaccard is None else f", Jaccard {self.jaccard:.3f}"
        return (
            f"case {self.case_id} at distance {self.distance:.4f} ({self.stage}; "
            f"{self.candidates} candidates in masks {', '.join(lay.mask_string(m) for m in self.candidate_masks)}{j})"
            + (f"; largest terms: {parts}" if parts else "")
        )

    def __repr__(self) -> str:
        return f"RetrievalResult({self.explain()})"


class Casebase:
    """One behaviour's casebase: cases in numpy buckets by presence mask, optionally store-backed.

    ``Casebase(layout)`` is in memory; :meth:`open` binds it to a SQLite
    :class:`~robot_agent.cbr.store.CaseStore` file so that :meth:`add`
    persists each case at once (one transaction).  ``discretizer``: a
    :class:`Discretizer`, a preset name, or ``None`` for the layout's own
    ``discretization`` setting; pass ``False`` to use raw normalized values.
    """

    def __init__(
        self,
        layout: BehaviourLayout,
        cases: Iterable[Case] = (),
        *,
        discretizer: Discretizer | str | None | bool = None,
        config: CbrConfig | None = None,
        store: Any = None,
    ):
        self.layout = layout
        self.config = config or default_config()
        self.rconfig: RetrievalConfig = self.config.retrieval
        if discretizer is None or discretizer is True:
            discretizer = layout.discretization
        if isinstance(discretizer, str):
            discretizer = Discretizer.preset(discretizer)
        self.discretizer: Discretizer | None = discretizer or None
        self._compiled: CompiledDiscretizer | None = (
            self.discretizer.compile(layout.feature_types) if self.discretizer else None
        )
        self._dtype = np.dtype(self.rconfig.dtype)
        self._w = np.asarray(layout.weight_vector, dtype=np.float64)
        self._W = float(self._w.sum())
        self._wn = (self._w / self._W).astype(self._dtype)
        self._tol = self.rconfig.tie_tolerance
        self._scratch = np.empty(BLOCK_ELEMENTS + layout.n_features, dtype=self._dtype)
        self._levels = None if self._compiled is None else (self._compiled.n_edges + 1).astype(np.intp)
        self.store = store
        self.revisions: list[dict[str, Any]] = []  #: cases forgotten through this object (:meth:`forget`)
        self._reset()
        self._bulk: tuple[np.ndarray, np.ndarray | None, int] | None = None
        if store is not None:
            self._insert([self._check(c) for c in store.cases(layout.name)])
            for c in cases:  # extra cases given with a store are persisted like any other
                self.add(c)
        else:
            self._insert([self._check(c) for c in cases])

    # -- construction ------------------------------------------------------------------------

    def _reset(self) -> None:
        self._buckets: dict[int, _Bucket] = {}
        self._plans: dict[int, _Plan] = {}
        self._cases: dict[int, Case] = {}
        F = self.layout.n_features
        self._all = np.empty((16, F), dtype=self._dtype)
        self._all_ids = np.empty(16, dtype=np.int64)
        self._n = 0
        self._next_id = 1
        self._removed: set[int] = set()
        self.revision = getattr(self, "revision", -1) + 1  #: grows with every change of the cases (a memo's validity)

    @classmethod
    def open(
        cls,
        path: str | Path,
        layout: BehaviourLayout | str,
        *,
        discretizer: Discretizer | str | None | bool = None,
        config: CbrConfig | None = None,
    ) -> "Casebase":
        """Open (or create) the store at ``path`` and load ``layout``'s cases.

        ``layout`` may be a behaviour name already in the store.  A layout
        differing from the stored one raises ``StoreError``.  ``discretizer``
        (a :class:`Discretizer`, a preset name, ``False`` for raw features, or
        ``None``) is recorded with a new behaviour (``None``: the layout's
        preset); for a stored behaviour ``None`` uses the stored tables and
        anything else must equal them.
        """
        from .store import CaseStore

        store = CaseStore(path, config=config)
        try:
            if isinstance(layout, str):
                layout = store.layout(layout)
            if isinstance(discretizer, str):
                discretizer = Discretizer.preset(discretizer)
            disc = store.register(layout, discretizer)
            return cls(layout, discretizer=disc if disc is not None else False, config=config, store=store)
        except BaseException:
            store.close()
            raise

    @classmethod
    def from_arrays(
        cls,
        layout: BehaviourLayout,
        features: np.ndarray,
        motions: np.ndarray | None = None,
        *,
        discretizer: Discretizer | str | None | bool = None,
        config: CbrConfig | None = None,
        first_id: int = 1,
    ) -> "Casebase":
        """A casebase from raw normalized feature rows (NaN = absent object), for bulk analysis and benchmarks.

        Case ``k`` gets id ``first_id + k``; :meth:`get` materialises a
        :class:`Case` on demand (motion solution, demonstration provenance).
        """
        cb = cls(layout, discretizer=discretizer, config=config)
        X = np.asarray(features, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != layout.n_features:
            raise ValueError(f"features must be (N, {layout.n_features}), got {X.shape}")
        masks = cb._masks_of(X)
        if motions is not None:
            motions = np.asarray(motions, dtype=np.float64)
            if motions.shape != (len(X), 3) or np.abs(motions).max(initial=0) > 1:
                raise ValueError("motions must be (N, 3) within [-1, 1]")
        ids = np.arange(first_id, first_id + len(X), dtype=np.int64)
        cb._bulk = (X, motions, first_id)
        cb._insert_rows(cb._code(X), masks, ids)
        cb._next_id = first_id + len(X)
        return cb

    def _masks_of(self, X: np.ndarray) -> np.ndarray:
        """Presence masks from the NaN pattern (an object's 4 columns are all NaN or all set)."""
        n_slots = self.layout.n_slots
        masks = np.zeros(len(X), dtype=np.int64)
        ok = ~np.isnan(X)
        for i in range(n_slots):
            blk = ok[:, 4 * i : 4 * i + 4]
            present = blk.all(axis=1)
            if not np.array_equal(present, blk.any(axis=1)):
                raise ValueError(f"slot {self.layout.slots[i].name!r}: features must be all NaN or all set")
            masks |= present.astype(np.int64) << i
        rest = X[:, 4 * n_slots :]
        if np.isnan(rest).any():
            raise ValueError("head and scalar features must not be NaN")
        vals = X[ok]
        if vals.size and (vals.min() < 0 or vals.max() > 1):
            raise ValueError("features must be normalized to [0, 1]")
        return masks

    def _code(self, X: np.ndarray) -> np.ndarray:
        C = self._compiled.ordinal(X) if self._compiled is not None else np.array(X, dtype=np.float64)
        C[np.isnan(C)] = ABSENT
        return C

    def _check(self, case: Case) -> Case:
        if not isinstance(case, Case):
            raise CaseError(f"expected a Case, got {type(case).__name__}")
        if case.behaviour != self.layout.name:
            raise CaseError(f"case of behaviour {case.behaviour!r} added to the {self.layout.name!r} casebase")
        if self.layout.output == "motion" and case.solution.motion is None:
            raise CaseError(f"behaviour {self.layout.name!r} expects motion solutions")
        if self.layout.output == "behaviour" and case.solution.behaviour is None:
            raise CaseError(f"behaviour {self.layout.name!r} expects behaviour-id solutions")
        self.layout.vector(case.instance)  # slots, kinds and scalars must fit the layout (before any store write)
        return case

    def _insert(self, cases: list[Case]) -> list[int]:
        if not cases:
            return []
        self.revision += 1
        out = []
        for c in cases:
            if c.id is None:
                c = c.with_id(self._next_id)
            if c.id in self._cases:
                raise CaseError(f"case id {c.id} is already in the casebase")
            self._cases[c.id] = c
            self._next_id = max(self._next_id, c.id + 1)
            out.append(c)
        X, masks = self.layout.matrix(c.instance for c in out)
        self._insert_rows(self._code(X), masks, np.array([c.id for c in out], dtype=np.int64))
        return [c.id for c in out]

    def _insert_rows(self, C: np.ndarray, masks: np.ndarray, ids: np.ndarray) -> None:
        k = len(ids)
        if k == 0:
            return
        need = self._n + k
        if need > len(self._all_ids):
            cap = max(need, 2 * len(self._all_ids))
            A = np.empty((cap, self.layout.n_features), dtype=self._dtype)
            A[: self._n] = self._all[: self._n]
            I = np.empty(cap, dtype=np.int64)
            I[: self._n] = self._all_ids[: self._n]
            self._all, self._all_ids = A, I
        self._all[self._n : need] = C
        self._all_ids[self._n : need] = ids
        self._n = need
        new_mask = False
        if k == 1:
            groups = [(int(masks[0]), np.array([0]))]
        else:
            order = np.argsort(masks, kind="stable")
            sm = masks[order]
            cuts = np.flatnonzero(np.diff(sm)) + 1
            groups = [(int(sm[s]), order[s:e]) for s, e in zip(np.r_[0, cuts], np.r_[cuts, len(sm)])]
        for m, idx in groups:
            b = self._buckets.get(m)
            if b is None or b.n == 0:
                new_mask = True
                if b is None:
                    b = self._buckets[m] = _Bucket(
                        m, self.layout.present_columns(m), self._dtype, max(16, len(idx)), self._levels
                    )
            b.extend(C[idx], ids[idx])
        if new_mask or self.rconfig.min_candidates > 1:
            self._plans.clear()

    # -- public API ----------------------------------------------------------------------------

    def __len__(self) -> int:
        return self._n

    def __iter__(self) -> Iterator[Case]:
        for i in sorted(self.ids()):
            yield self.get(i)

    def ids(self) -> list[int]:
        return self._all_ids[: self._n].tolist()

    def get(self, case_id: int) -> Case:
        """The case with ``case_id`` (KeyError when absent)."""
        c = self._cases.get(case_id)
        if c is not None:
            return c
        if self._bulk is not None:
            X, motions, first = self._bulk
            k = case_id - first
            if 0 <= k < len(X) and case_id not in self._removed:
                m = MotionVector(*motions[k]) if motions is not None else MotionVector()
                return Case(self.layout.name, self.layout.instance_from_vector(X[k]), Solution(motion=m), id=case_id)
        raise KeyError(f"no case {case_id} in the {self.layout.name!r} casebase")

    def add(self, case: Case) -> int:
        """Add one case; with a store it is committed (one transaction) before this returns."""
        case = self._check(case)
        if case.id is not None and (case.id in self._cases):
            raise CaseError(f"case id {case.id} is already in the casebase")
        if self.store is not None:
            case = case.with_id(self.store.add(case))
        return self._insert([case])[0]

    def add_many(self, cases: Iterable[Case]) -> list[int]:
        """Add several cases; store-backed, in ONE transaction (a kill leaves none or all of them)."""
        return self._add_many(cases, only_if_empty=False)

    def seed(self, cases: Iterable[Case]) -> list[int]:
        """Add ``cases`` only if the casebase holds none of its behaviour yet, atomically.

        Store-backed, the emptiness check and the inserts are one transaction
        (a kill during start-up leaves none or all of the seeds; a restart
        then seeds again or finds them all).  If another connection seeded
        first, its cases are loaded instead.  Returns the ids added here.
        """
        if len(self):
            return []
        ids = self._add_many(cases, only_if_empty=True)
        if not ids and self.store is not None and not len(self):
            self._insert([self._check(c) for c in self.store.cases(self.layout.name)])
        return ids

    def _add_many(self, cases: Iterable[Case], only_if_empty: bool) -> list[int]:
        cases = [self._check(c) for c in cases]
        for c in cases:
            if c.id is not None and c.id in self._cases:
                raise CaseError(f"case id {c.id} is already in the casebase")
        if self.store is None:
            if only_if_empty and len(self):
                return []
            return self._insert(cases)
        ids = self.store.add_many(cases, only_if_empty=only_if_empty)
        return self._insert([c.with_id(i) for c, i in zip(cases, ids)])

    def remove(self, ids: Iterable[int]) -> int:
        """Delete cases by id (from the store too, one transaction); returns how many."""
        ids = sorted({int(i) for i in ids})
        have = set(self._all_ids[: self._n].tolist())
        missing = [i for i in ids if i not in have]
        if missing:
            raise KeyError(f"no case {missing[0]} in the {self.layout.name!r} casebase")
        if not ids:
            return 0
        if self.store is not None:
            self.store.delete(ids)
        self.revision += 1
        drop = np.array(ids, dtype=np.int64)
        keep = ~np.isin(self._all_ids[: self._n], drop)
        self._all = np.ascontiguousarray(self._all[: self._n][keep])
        self._all_ids = self._all_ids[: self._n][keep].copy()
        self._n = len(self._all_ids)
        if len(self._all_ids) == 0:
            self._all = np.empty((16, self.layout.n_features), dtype=self._dtype)
            self._all_ids = np.empty(16, dtype=np.int64)
        for b in self._buckets.values():
            if b.n:
                kb = ~np.isin(b.ids[: b.n], drop)
                if not kb.all():
                    b.keep(kb)
        for i in ids:
            self._cases.pop(i, None)
            self._removed.add(i)
        self._plans.clear()
        return len(ids)

    def forget(self, case_id: int, reason: str, *, sim_time: float | None = None, detail: dict[str, Any] | None = None) -> Case:
        """Remove one case and log why (store-backed: the store's revision log, one transaction).

        In memory the log is :attr:`revisions`; returns the removed case.
        """
        case = self.get(int(case_id))
        if self.store is not None:
            self.store.forget(case, reason, sim_time=sim_time, detail=detail)
            store, self.store = self.store, None  # the store already deleted it
            try:
                self.remove([case.id])
            finally:
                self.store = store
        else:
            self.remove([case.id])
        self.revisions.append({"case_id": case.id, "behaviour": self.layout.name, "action": "forgotten", "reason": reason,
                               "sim_time": sim_time, "detail": {"case": case.to_dict(), **(detail or {})}})
        return case

    def close(self) -> None:
        if self.store is not None:
            self.store.close()
            self.store = None

    def __enter__(self) -> "Casebase":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def masks(self) -> dict[int, int]:
        """Presence mask -> number of cases (non-empty buckets only)."""
        return {m: b.n for m, b in sorted(self._buckets.items()) if b.n}

    # -- queries --------------------------------------------------------------------------------

    def query(self, instance: InputInstance) -> Query:
        """Prepare an instance for retrieval (normalized, discretized, ABSENT-filled)."""
        x, mask = self.layout.vector(instance)
        if self._compiled is not None:
            q = self._compiled.coded(x, ABSENT)
        else:
            q = np.where(np.isnan(x), ABSENT, x)
        return Query(q.astype(self._dtype, copy=False), mask, instance, checked=True)

    def validate(self, query: Query) -> Query:
        """Check a hand-built :class:`Query` against the layout; raises a :class:`QueryError` subclass.

        Checks, in order: vector length, mask bits (only slots the layout
        has), NaN, infinity, present features within [0, 1] and absent
        objects' features equal to ``ABSENT``.  Marks the query checked.
        """
        lay = self.layout
        v = np.asarray(query.vector)
        if v.ndim != 1 or v.shape[0] != lay.n_features:
            raise QueryLengthError(
                f"{lay.name!r} query: vector of shape {v.shape}, expected ({lay.n_features},) features"
            )
        if query.mask < 0 or query.mask >> lay.n_slots:
            extra = [i for i in range(max(query.mask.bit_length(), 1)) if i >= lay.n_slots and query.mask >> i & 1]
            raise QueryMaskError(
                f"{lay.name!r} query: mask {query.mask:#b} has bits {extra or 'of a negative mask'} but the layout has "
                f"{lay.n_slots} slots ({', '.join(s.name for s in lay.slots)})"
            )
        try:
            v = v.astype(np.float64)
        except (TypeError, ValueError):
            raise QueryRangeError(f"{lay.name!r} query: vector of dtype {v.dtype} is not numeric") from None
        names = lay.feature_names
        bad = np.flatnonzero(np.isnan(v))
        if len(bad):
            raise QueryNaNError(f"{lay.name!r} query: NaN in {', '.join(names[i] for i in bad[:5])}")
        bad = np.flatnonzero(np.isinf(v))
        if len(bad):
            raise QueryInfError(f"{lay.name!r} query: infinite {', '.join(names[i] for i in bad[:5])}")
        present = np.zeros(lay.n_features, dtype=bool)
        present[lay.present_columns(query.mask)] = True
        bad = np.flatnonzero(present & ((v < 0.0) | (v > 1.0)))
        if len(bad):
            i = bad[0]
            raise QueryRangeError(f"{lay.name!r} query: {names[i]} = {v[i]} is outside [0, 1]")
        bad = np.flatnonzero(~present & (v != ABSENT))
        if len(bad):
            i = bad[0]
            raise QueryRangeError(
                f"{lay.name!r} query: {names[i]} = {v[i]} but its object is absent from mask "
                f"{lay.mask_string(query.mask)} (expected ABSENT = {ABSENT})"
            )
        if query.vector.dtype != self._dtype:
            query.vector = query.vector.astype(self._dtype)
        query.checked = True
        return query

    def discretize(self, instance: InputInstance) -> tuple[int, ...]:
        """Class index per feature (-1 for absent objects) of ``instance``."""
        if self._compiled is None:
            raise ValueError(f"the {self.layout.name!r} casebase has no discretization")
        x, _ = self.layout.vector(instance)
        return tuple(self._compiled.codes(x).tolist())

    def coded_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """(ids, coded matrix) of all cases in insertion order (ABSENT for absent features)."""
        return self._all_ids[: self._n].copy(), self._all[: self._n].copy()

    def _prep(self, query) -> Query:
        if isinstance(query, Query):
            return query if query.checked else self.validate(query)
        if isinstance(query, Case):
            query = query.instance
        if isinstance(query, InputInstance):
            return self.query(query)
        raise TypeError(f"retrieve needs an InputInstance, Case or Query, got {type(query).__name__}")

    def _plan(self, qmask: int) -> _Plan:
        plan = self._plans.get(qmask)
        if plan is not None:
            return plan
        live = [(m, b) for m, b in self._buckets.items() if b.n]
        levels: dict[float, list] = {}
        for m, b in live:
            levels.setdefault(jaccard(qmask, m), []).append((m, b))
        chosen: list = []
        count = 0
        best = None
        for j in sorted(levels, reverse=True):
            if best is None:
                best = j
            chosen += levels[j]
            count += sum(b.n for _, b in levels[j])
            if count >= self.rconfig.min_candidates:
                break
        qcols = self.layout.present_columns(qmask)
        w = self._w
        parts = []
        for m, b in sorted(chosen, key=lambda mb: mb[0]):
            shared = np.isin(b.cols, qcols)
            wl = np.where(shared, w[b.cols], 0.0) / self._W
            pen = (w[b.cols][~shared].sum() + w[qcols][~np.isin(qcols, b.cols)].sum()) / self._W
            parts.append((b, wl.astype(self._dtype), float(pen)))
        plan = _Plan(parts, tuple(m for m, _ in sorted(chosen, key=lambda mb: mb[0])), float(best))
        self._plans[qmask] = plan
        return plan

    def retrieve(self, query: InputInstance | Case | Query, two_stage: bool = True) -> RetrievalResult | None:
        """The most similar case, or ``None`` for an empty casebase (§3.2).

        A hand-built :class:`Query` is validated first (see :meth:`validate`).
        """
        q = self._prep(query)
        if self._n == 0:
            return None
        qv = q.vector
        tol = self._tol
        if not two_stage:
            A = self._all[: self._n]
            d = np.minimum(np.abs(A - qv), 1.0) @ self._wn
            i = int(d.argmin())
            dmin = d[i]
            if tol:
                cand = np.flatnonzero(d <= dmin + tol)
                if len(cand) > 1:
                    i = int(cand[self._all_ids[cand].argmin()])
            cid = int(self._all_ids[i])
            row = A[i]
            cols = np.arange(len(qv))
            return RetrievalResult(self, cid, float(d[i]), "1-stage", self._n, (), None, q.mask, qv, row.copy(), cols)
        plan = self._plan(q.mask)
        one = plan.single
        if one is not None:
            b, wl, pen = one
            n = b.n
            d = b.distances(qv[b.cols], wl, self._scratch)
            if n == 1:
                i = 0
            elif b.ascending:
                # lowest id among the near-minima = the first of them
                i = int((d <= d.min() + tol).argmax())
            else:
                cand = np.flatnonzero(d <= d.min() + tol)
                i = int(cand[b.ids[cand].argmin()])
            stage = "stage1" if n == 1 else "stage2"
            return RetrievalResult(
                self, int(b.ids[i]), float(d[i] + pen), stage, n, plan.masks, plan.jaccard, q.mask, qv, b.X[:, i].copy(), b.cols
            )
        total = 0
        ds = []
        gmin = math.inf
        for b, wl, pen in plan.parts:
            n = b.n
            total += n
            d = b.distances(qv[b.cols], wl, self._scratch) + pen
            ds.append(d)
            gmin = min(gmin, float(d.min()))
        best = None  # (case id, bucket, row)
        for (b, _, _), d in zip(plan.parts, ds):
            cand = np.flatnonzero(d <= gmin + tol)
            if len(cand):
                i = int(cand[b.ids[cand].argmin()])
                if best is None or b.ids[i] < best[0]:
                    best = (int(b.ids[i]), b, i, float(d[i]))
        cid, b, i, dist = best
        stage = "stage1" if total == 1 else "stage2"
        return RetrievalResult(self, cid, dist, stage, total, plan.masks, plan.jaccard, q.mask, qv, b.X[:, i].copy(), b.cols)

    def nearest(self, query: InputInstance | Case | Query, k: int = 1) -> tuple[Retrieval, ...]:
        """:class:`~robot_agent.cbr.protocol.Retriever`: the nearest case of the two-stage retrieval.

        Paper 1's retrieval returns one case (the nearest in the most similar
        mask group); ``k > 1`` has no defined meaning there and raises.
        """
        if check_k(k) != 1:
            raise ValueError(f"the two-stage casebase retrieval returns one case; k must be 1, got {k}")
        r = self.retrieve(query)
        if r is None:
            return ()
        return (Retrieval(r.case_id, r.distance, r.contributions),)

    def candidates(self, query: InputInstance | Case | Query) -> tuple[np.ndarray, tuple[int, ...], float]:
        """Stage 1 only: (candidate case ids, candidate masks, best Jaccard)."""
        q = self._prep(query)
        if self._n == 0:
            return np.empty(0, dtype=np.int64), (), math.nan
        plan = self._plan(q.mask)
        ids = np.concatenate([b.ids[: b.n] for b, _, _ in plan.parts])
        return np.sort(ids), plan.masks, plan.jaccard

    # -- vote -------------------------------------------------------------------------------------

    def vote(self, apply: bool = False) -> VoteResult:
        """Majority vote over equal discretized inputs (§4.1); removes the merged cases only if ``apply``."""
        cases = list(self)
        X, _ = self.layout.matrix(c.instance for c in cases)
        if self._compiled is not None:
            codes = self._compiled.codes(X).tolist()
        else:
            codes = np.where(np.isnan(X), -1.0, X).tolist()
        res = vote(cases, codes, self.config.motion_levels)
        if apply and res.removed_ids:
            self.remove(res.removed_ids)
        return res
