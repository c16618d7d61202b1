"""The one percentile definition every latency report uses."""

import math

from team_runtime.latency import percentile, percentiles_ms


def test_nearest_rank_percentiles_are_measured_samples():
    v = [float(i) for i in range(1, 101)]
    assert percentile(v, 50) == 50.0 and percentile(v, 99) == 99.0 and percentile(v, 100) == 100.0
    assert percentile([7.0], 99) == 7.0
    assert math.isnan(percentile([], 50))


def test_percentiles_ms_converts_seconds_and_handles_no_samples():
    r = percentiles_ms([0.003, 0.001, 0.002])  # unsorted input, seconds
    assert r == {"p50": 2.0, "p99": 3.0, "count": 3}
    assert percentiles_ms([]) == {"p50": None, "p99": None, "count": 0}
