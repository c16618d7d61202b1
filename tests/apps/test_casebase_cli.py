"""``team-runtime casebase``: stats, show, export and maintain on a small casebase file."""

from __future__ import annotations

import argparse
import csv
import io
import json

import pytest

from robot_agent.cbr import Casebase
from team_runtime.apps import casebase as cli

from casebase_samples import SB, fill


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


def test_cli_show_says_why_a_case_was_forgotten(cbfile, capsys):
    path, ids = cbfile
    with Casebase.open(path, SB) as cb:
        cb.forget(ids["fwd"], "own-experience case retrieved 0.40 s before a collision at t = 7.00 s", sim_time=7.0)
    rc, out, _ = run(["show", str(path)], capsys)
    assert rc == 0 and "revision log: 1 case(s) removed by learning" in out and "0.40 s before a collision" in out
    rc, out, _ = run(["show", str(path), "--id", str(ids["fwd"]), "--json"], capsys)
    (c,) = json.loads(out)
    assert c["id"] == ids["fwd"] and c["forgotten"]["sim_time"] == 7.0 and "collision" in c["forgotten"]["reason"]
    rc, out, _ = run(["show", str(path), "--id", str(ids["fwd"])], capsys)
    assert rc == 0 and "forgotten" in out
