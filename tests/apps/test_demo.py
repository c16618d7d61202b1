"""The main job end to end: `team-runtime demo --quick` over real processes and Zenoh."""

from __future__ import annotations

import pytest

import json
import subprocess
import sys

from conftest import ROOT

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]


def test_demo_quick_runs_every_phase_and_writes_its_report(tmp_path):
    out = tmp_path / "report"
    r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "demo", "--quick", "--out", str(out), "--log-level", "WARNING"],
                       cwd=ROOT, capture_output=True, text=True, timeout=600, stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    for words in ("[demonstration] episode", "[autonomous]    episode", "[match]", "summary", "ball reached"):
        assert words in r.stdout
    s = json.loads((out / "summary.json").read_text())
    d, a, m, lat = s["demonstration"], s["autonomous"], s["match"], s["latency"]
    assert d["cases_recorded"] > 0 and 0 < d["cases_after_vote"] <= d["cases_recorded"]
    assert a["episodes"] == 3 and 0 <= a["reached"] <= 3 and len(a["per_episode"]) == 3
    assert 0 <= a["cases_forgotten_own_experience"] <= a["cases_retained_own_experience"]  # only what this run retained
    assert "forgotten again" in r.stdout
    assert m["score_blue"] >= 0 and m["score_red"] >= 0 and m["collisions"] >= 0
    assert 0 < lat["retrieval_ms_p50"] <= lat["retrieval_ms_p99"]
    assert 0 < lat["command_rtt_ms_p50"] <= lat["command_rtt_ms_p99"]
    assert (out / "trajectory.png").stat().st_size > 10_000
    assert (out / "episodes.png").stat().st_size > 10_000 and (out / "match.png").stat().st_size > 10_000
    from team_runtime.apps.recording import Recording

    match = Recording(out / "recordings" / "match.mcap")
    assert {f"rc/demo-match/robot/{t}/{n}/cmd" for t in ("blue", "red") for n in (1, 2, 3)} <= match.keys
    assert sum(1 for _ in match.truths()) > 100
    assert (out / "casebases" / "blue-1.sqlite").exists() and (out / "casebases" / "blue-3.sqlite").exists()
    assert {p.name for p in (out / "agents").iterdir()} >= {"demonstrate-blue-1.json", "learn-blue-1.json", "match-red-1.json"}
