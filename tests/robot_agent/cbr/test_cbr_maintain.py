"""Maintenance reports (§3.3, §5) and the ``casebase`` CLI."""

from __future__ import annotations

import dataclasses
import json

import pytest

from robot_agent.cbr import (
    Casebase,
    MotionVector,
    OscillationMonitor,
    maintenance_report,
    remove_null_motion,
)
from robot_agent.cbr.maintain import feature_stats, oscillation_pairs

from casebase_samples import SB, fill


def test_null_motion_removed_only_when_asked_and_only_for_reactive_behaviours():
    cb = Casebase(SB)
    ids = fill(cb)
    assert remove_null_motion(cb) == [ids["null"]] and len(cb) == 6  # reported, kept
    passive = Casebase(dataclasses.replace(SB, reactive=False))
    fill(passive)
    assert remove_null_motion(passive, apply=True) == [] and len(passive) == 6
    assert remove_null_motion(cb, apply=True) == [ids["null"]]
    assert ids["null"] not in cb.ids() and len(cb) == 5


def test_report_finds_conflicts_oscillations_and_feature_statistics():
    cb = Casebase(SB)
    ids = fill(cb)
    rep = maintenance_report(cb)
    assert rep.cases == 6 and rep.removed == [] and len(cb) == 6
    assert rep.null_motion == [ids["null"]]
    (g,) = rep.conflicts
    assert g.case_ids == (ids["dup_a"], ids["dup_b"]) and g.winner_id == ids["dup_a"]
    pairs = {(p.a, p.b) for p in rep.oscillations}
    assert (ids["left"], ids["right"]) in pairs
    assert all(p.cosine <= -0.5 for p in rep.oscillations)
    feats = {f.name: f for f in rep.features}
    assert feats["ball.x"].present == 6 and feats["rival1.x"].present == 4 and feats["mate1.x"].present == 0
    assert feats["ball.x"].minimum == 0.1 and feats["ball.x"].maximum == 0.9
    assert sum(feats["ball.x"].histogram) == 6 and len(feats["ball.x"].histogram) == 8
    assert rep.masks == {"1000000": 2, "1000100": 4}
    d = rep.to_dict()
    assert json.loads(json.dumps(d))["conflicts"][0]["winner"] == ids["dup_a"]
    # with the oscillation threshold below the pair's distance it is not reported
    assert (ids["left"], ids["right"]) not in {(p.a, p.b) for p in oscillation_pairs(cb, distance=1e-4)}
    rep2 = maintenance_report(cb, remove_null=True, apply_vote=True)
    assert sorted(rep2.removed) == sorted([ids["null"], ids["dup_b"]]) and len(cb) == 4


def test_oscillation_monitor_flags_alternating_opposite_retrievals():
    mon = OscillationMonitor(window=4)
    L, R, F = MotionVector(1.0, 0.0, 0.0), MotionVector(-1.0, 0.0, 0.0), MotionVector(0.0, 1.0, 0.0)
    assert [mon.observe(*x) for x in [(1, L), (2, R), (1, L)]] == [None, None, None]
    assert mon.observe(2, R) == (1, 2) and mon.counts[(1, 2)] == 1
    mon2 = OscillationMonitor(window=4)
    assert all(mon2.observe(*x) is None for x in [(1, F), (3, F), (1, F), (3, F)])  # same direction: fine
    mon3 = OscillationMonitor(window=4)
    assert all(mon3.observe(*x) is None for x in [(1, L), (2, R), (5, L), (2, R)])  # not an A-B-A-B
    with pytest.raises(ValueError, match=">= 3"):
        OscillationMonitor(window=2)


def test_feature_stats_on_an_empty_casebase():
    stats = feature_stats(Casebase(SB))
    assert all(f.present == 0 and f.mean is None for f in stats)
