"""One retrieval protocol for every case memory (after cbrkit's ``RetrieverFunc``).

The Aibo casebase (:class:`robot_agent.cbr.retrieve.Casebase`, paper 1's
two-stage retrieval) and the NAO case memory
(:class:`robot_agent.nao.memory.HierarchicalCaseMemory`, paper 2's weighted
Euclidean retrieval per level) both implement :class:`Retriever`: a query in,
the ``k`` nearest cases out as :class:`Retrieval` records that explain
themselves (case id, distance, per-feature contributions that sum to the
distance).  Code that only needs "the nearest cases and why" takes a
``Retriever`` and works with either memory.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable


@dataclass(frozen=True, slots=True)
class Retrieval:
    """One retrieved case and why: its id, its distance, each feature's share of it."""

    case_id: int
    distance: float
    contributions: tuple[tuple[str, float], ...]  #: (feature, share); the shares sum to ``distance``

    def explain(self, k: int = 5) -> str:
        top = sorted((c for c in self.contributions if c[1] > 0), key=lambda c: -c[1])[:k]
        terms = ", ".join(f"{n} {v:.4f}" for n, v in top)
        return f"case {self.case_id} at distance {self.distance:.4f}" + (f"; largest terms: {terms}" if terms else "")


@runtime_checkable
class Retriever(Protocol):
    """What a case memory offers to the code that retrieves from it."""

    def nearest(self, query: Any, k: int = 1) -> tuple[Retrieval, ...]:
        """The ``k`` nearest cases to ``query``, nearest first (fewer when fewer match; empty when none)."""
        ...


def check_k(k: int) -> int:
    """``k`` as a positive int, or a ValueError naming it."""
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise ValueError(f"k must be a positive number of cases, got {k!r}")
    return k
