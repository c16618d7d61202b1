"""Report folders: nothing of the user's is deleted or overwritten."""

from __future__ import annotations

import subprocess
import sys

import pytest

from team_runtime.apps.outdir import MARKER, prepare
from team_runtime.options import UsageError

from conftest import ROOT


def snapshot(folder):
    return {p.relative_to(folder).as_posix(): (p.read_bytes() if p.is_file() else None) for p in sorted(folder.rglob("*"))}


def test_a_new_folder_is_made_with_the_marker(tmp_path):
    out = prepare(tmp_path / "a" / "b", "demo", ["summary.json"])
    assert (out / MARKER).read_text().splitlines() == ["demo", "summary.json"]


def test_a_foreign_folder_is_refused_and_left_as_it_was(tmp_path):
    (tmp_path / "thesis.tex").write_text("years of work")
    (tmp_path / "casebases").mkdir()
    (tmp_path / "casebases" / "mine.sqlite").write_bytes(b"\x00\x01")
    before = snapshot(tmp_path)
    with pytest.raises(UsageError, match="was not made by 'team-runtime demo'"):
        prepare(tmp_path, "demo", ["casebases", "summary.json"])
    assert snapshot(tmp_path) == before


def test_a_file_is_refused(tmp_path):
    f = tmp_path / "report"
    f.write_text("x")
    with pytest.raises(UsageError, match="is a file"):
        prepare(f, "demo", [])
    assert f.read_text() == "x"


def test_reuse_replaces_only_what_the_command_owns(tmp_path):
    out = prepare(tmp_path / "r", "demo", ["casebases", "summary.json"])
    (out / "casebases").mkdir()
    (out / "casebases" / "old.sqlite").write_text("old")
    (out / "summary.json").write_text("{}")
    (out / "notes.txt").write_text("the user's own note")
    prepare(out, "demo", ["casebases", "summary.json"])
    assert not (out / "casebases").exists() and not (out / "summary.json").exists()
    assert (out / "notes.txt").read_text() == "the user's own note"


def test_a_folder_of_another_command_is_refused(tmp_path):
    out = prepare(tmp_path / "r", "launch", ["summary.json"])
    (out / "summary.json").write_text("{}")
    with pytest.raises(UsageError, match="made by 'team-runtime launch'"):
        prepare(out, "demo", ["summary.json"])
    assert (out / "summary.json").read_text() == "{}"


@pytest.mark.parametrize("target", [".", "foreign"])
def test_the_demo_refuses_a_foreign_folder_before_starting_anything(tmp_path, target):
    folder = tmp_path if target == "." else tmp_path / target
    folder.mkdir(exist_ok=True)
    (folder / "keep.txt").write_text("keep me")
    before = snapshot(folder)
    r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "demo", "--out", str(target)],
                       cwd=tmp_path, capture_output=True, text=True, timeout=60,
                       env={**__import__("os").environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("team-runtime demo: --out")
    assert snapshot(folder) == before
