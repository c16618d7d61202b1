"""Maintenance reports (§3.3, §5) and the ``casebase`` CLI."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json

import pytest

from robot_agent.cbr import (
    Case,
    Casebase,
    InputInstance,
    MotionVector,
    OscillationMonitor,
    SceneObject,
    Solution,
    behaviour,
    maintenance_report,
    remove_null_motion,
)
from robot_agent.cbr import cli
from robot_agent.cbr.maintain import feature_stats, oscillation_pairs

SB = behaviour("seek_ball")


def inst(x, rival=None, pan=0.5):
    objs = [("ball", SceneObject("ball", x, 0.5, 0.2))]
    if rival is not None:
        objs.append(("rival1", SceneObject("rival", rival, 0.5, 0.3)))
    return InputInstance(tuple(objs), pan, 0.5)


def fill(cb):
    ids = {}
    ids["null"] = cb.add(Case("seek_ball", inst(0.1), Solution.move(0.0, 0.01, 0.0)))
    ids["fwd"] = cb.add(Case("seek_ball", inst(0.9), Solution.move(0.0, 1.0, 0.0)))
    # oscillation: two near scenes (ball x one coarse class apart) with opposite turns
    ids["left"] = cb.add(Case("seek_ball", inst(0.45, 0.3), Solution.move(1.0, 0.2, 0.0)))
    ids["right"] = cb.add(Case("seek_ball", inst(0.55, 0.3), Solution.move(-1.0, 0.2, 0.0)))
    # conflicting duplicate: same discretized input, different output
    ids["dup_a"] = cb.add(Case("seek_ball", inst(0.76, 0.9, pan=0.1), Solution.move(0.0, 1.0, 0.0)))
    ids["dup_b"] = cb.add(Case("seek_ball", inst(0.77, 0.9, pan=0.1), Solution.move(0.0, 0.0, 1.0)))
    return ids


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


# -- CLI ------------------------------------------------------------------------------------------


def run(argv, capsys):
    p = argparse.ArgumentParser(prog="casebase")
    cli.add_arguments(p)
    rc = cli.main(p.parse_args(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.fixture
def cbfile(tmp_path):
    path = tmp_path / "cb.sqlite"
    with Casebase.open(path, SB) as cb:
        ids = fill(cb)
    return path, ids


def test_cli_stats_tables_and_json(cbfile, capsys):
    path, ids = cbfile
    rc, out, _ = run(["stats", str(path)], capsys)
    assert rc == 0 and "behaviour seek_ball: 6 cases" in out and "1000100  4" in out and "ball.x" in out
    rc, out, _ = run(["stats", str(path), "--json"], capsys)
    doc = json.loads(out)
    (b,) = doc["behaviours"]
    assert b["cases"] == 6 and b["masks"] == {"1000000": 2, "1000100": 4} and b["discretization"] == "coarse"


def test_cli_show(cbfile, capsys):
    path, ids = cbfile
    rc, out, _ = run(["show", str(path), "--limit", "2"], capsys)
    assert rc == 0 and out.count("demonstration") == 2 and "ball(0.10,0.50" in out
    rc, out, _ = run(["show", str(path), "--id", str(ids["right"]), "--json"], capsys)
    (c,) = json.loads(out)
    assert c["id"] == ids["right"] and c["solution"]["motion"]["rotation"] == -1.0
    rc, _, err = run(["show", str(path), "--id", "999"], capsys)
    assert rc == 1 and "no case 999" in err


def test_cli_export(cbfile, capsys, tmp_path):
    path, _ = cbfile
    rc, out, _ = run(["export", str(path)], capsys)
    assert rc == 0 and len(list(csv.DictReader(io.StringIO(out)))) == 6
    dest = tmp_path / "out.json"
    rc, _, err = run(["export", str(path), "--format", "json", "-o", str(dest)], capsys)
    assert rc == 0 and "wrote 6 cases" in err
    assert len(json.loads(dest.read_text())["behaviours"]["seek_ball"]["cases"]) == 6


def test_cli_maintain_reports_and_deletes_only_on_request(cbfile, capsys):
    path, ids = cbfile
    rc, out, _ = run(["maintain", str(path)], capsys)
    assert rc == 0 and "null-motion cases found" in out and "conflicting duplicates" in out and "1 groups" in out
    with Casebase.open(path, "seek_ball") as cb:
        assert len(cb) == 6
    rc, out, _ = run(["maintain", str(path), "--remove-null-motion", "--json"], capsys)
    (r,) = json.loads(out)["behaviours"]
    assert r["removed"] == [ids["null"]]
    with Casebase.open(path, "seek_ball") as cb:
        assert len(cb) == 5 and ids["null"] not in cb.ids()


def test_cli_errors_name_the_path(tmp_path, capsys):
    bad = tmp_path / "notes.txt"
    bad.write_text("hello" * 100)
    rc, _, err = run(["stats", str(bad)], capsys)
    assert rc == 2 and str(bad) in err and "not an SQLite file" in err
    rc, _, err = run(["stats", str(tmp_path / "none.sqlite")], capsys)
    assert rc == 2 and "no casebase file" in err and not (tmp_path / "none.sqlite").exists()
    rc, _, err = run(["stats", str(bad.with_name("x.sqlite")), "--behaviour", "seek_ball"], capsys)
    assert rc == 2
