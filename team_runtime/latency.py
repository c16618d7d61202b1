"""Latency percentiles, one definition for every report (agents, field server, ping, benchmarks).

Nearest-rank percentiles: the smallest sample with at least q % of the
samples at or below it, so p99 of 100 samples is the 99th, never an
interpolated value that was not measured.
"""

from __future__ import annotations

import math
from typing import Iterable


def percentile(sorted_values: list[float], q: float) -> float:
    """Nearest-rank percentile of already sorted values (q in [0, 100]); NaN when empty."""
    if not sorted_values:
        return math.nan
    k = max(0, min(len(sorted_values) - 1, math.ceil(q / 100.0 * len(sorted_values)) - 1))
    return sorted_values[k]


def percentiles_ms(values_s: Iterable[float]) -> dict[str, float | int | None]:
    """``{"p50", "p99", "count"}`` in ms of durations given in s (p50/p99 None when empty)."""
    v = sorted(values_s)
    if not v:
        return {"p50": None, "p99": None, "count": 0}
    return {"p50": 1e3 * percentile(v, 50), "p99": 1e3 * percentile(v, 99), "count": len(v)}
