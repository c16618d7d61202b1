"""bench/match.py: the whole-match benchmark runs end to end over real processes and reports every figure.

Speeds are not asserted (the machine is shared; the bench prints them as
ratios against the field server alone measured in the same run); the quick
run checks that each phase produced a measurement, the scaling table has a
row for each agent count of the quick set, every issue-12 target is reported
and the JSON line is complete.  The per-part brain table is checked in-process
with and without ``brain.parts_ms`` in the agents' stats.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import pytest

from conftest import ROOT

TARGETS = {"brain_step_p50_le_0.4ms", "brain_step_p99_le_1.5ms", "brain_step_cpu_p50_le_0.4ms", "brain_step_cpu_p99_le_1.5ms", "lockstep_3v3_x_realtime_ge_10", "lockstep_3v3_over_baseline_ge_0.4",
           "lockstep_5v5_x_realtime_ge_4", "rtt_p50_le_2ms", "rtt_p99_le_10ms", "stale_skipped_eq_0"}
PHASES = {"baseline", "lockstep", "floor_echo", "floor_shell", "secured", "realtime", "baseline_5v5", "lockstep_5v5"}


def load_bench():
    spec = importlib.util.spec_from_file_location("bench_match", ROOT / "bench" / "match.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_parts_table_reads_parts_ms_and_is_none_without_it():
    bench = load_bench()
    assert bench.parts_table({"blue/1": {"brain": {"retrievals": 3}}, "red/1": {}}) is None
    stats = {"blue/1": {"brain": {"parts_ms": {"tracker": {"p50": 0.1, "p99": 0.3}, "vision": {"p50": 0.2, "p99": 0.4}}}},
             "red/1": {"brain": {"parts_ms": {"tracker": {"p50": 0.3, "p99": 0.5}}}},
             "red/2": {}}
    t = bench.parts_table(stats)
    assert set(t) == {"tracker", "vision"}
    assert t["tracker"]["p50"] == pytest.approx(0.2) and t["tracker"]["p99"] == pytest.approx(0.4)
    assert t["tracker"]["p99_max"] == pytest.approx(0.5) and t["tracker"]["agents"] == 2
    assert t["vision"]["agents"] == 1


def test_targets_compare_in_the_right_direction():
    bench = load_bench()
    assert bench.target(12.0, 10.0, True, "x")["met"] and not bench.target(9.9, 10.0, True, "x")["met"]
    assert bench.target(0.4, 0.4, False, "ms")["met"] and not bench.target(0.41, 0.4, False, "ms")["met"]
    assert not bench.target(None, 10.0, True, "x")["met"]
    assert bench.roster(4) == [("blue", 1), ("blue", 2), ("red", 1), ("red", 2)]
    with pytest.raises(ValueError, match="even"):
        bench.roster(3)


@pytest.mark.multiprocess
@pytest.mark.slow
def test_bench_match_quick_reports_every_phase(tmp_path):
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, str(ROOT / "bench" / "match.py"), "--quick", "--keep", str(tmp_path), "--out", str(out)],
                         capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    last = res.stdout.strip().splitlines()[-1]
    r = json.loads(last)
    assert json.loads((out / "result.json").read_text()) == r
    assert r["bench"] == "match" and r["pitch_5v5"] == "spl" and r["model"] == "aibo-ers7"
    for key in ("baseline_field_alone_x_realtime", "lockstep_3v3_x_realtime", "lockstep_tick_ms", "agent_step_ms_p50",
                "agent_step_ms_p99", "secured_3v3_x_realtime", "baseline_5v5_field_alone_x_realtime", "lockstep_5v5_x_realtime",
                "floor_echo_3v3_x_realtime", "floor_shell_3v3_x_realtime"):
        assert isinstance(r[key], float) and r[key] > 0, key
    assert 0 < r["agent_step_cpu_ms_p50"] <= r["agent_step_cpu_ms_p99"]
    assert r["agent_step_cpu_ms_p50"] <= 1.05 * r["agent_step_ms_p50"]  # CPU time of a step never exceeds its wall time
    assert 0 < r["lockstep_over_baseline"] and 0 < r["lockstep_5v5_over_baseline"] and 0 < r["secured_over_unsecured"]
    assert set(r["phases"]) == PHASES
    assert [k for k, ph in r["phases"].items() if ph["secured"]] == ["secured"]
    assert all(ph["x_realtime"] > 0 for ph in r["phases"].values())
    rtt = r["realtime_rtt_ms"]
    assert rtt["count"] > 0 and 0 < rtt["p50"] <= rtt["p99"]
    assert isinstance(r["realtime_skipped_stale"], int)
    # every target with its figure, met or not
    assert set(r["targets"]) == TARGETS
    for name, t in r["targets"].items():
        assert isinstance(t["met"], bool) and t["value"] is not None and t["sense"] in (">=", "<="), name
        assert (("met    " if t["met"] else "MISSED ") + t["what"]) in res.stdout, name
    # the scaling table: a row for each agent count of the quick set, in the JSON, the printed table and the plot
    rows = r["scaling"]
    assert [x["agents"] for x in rows] == list(load_bench().SCALING_AGENTS_QUICK)
    for x in rows:
        assert x["x_realtime"] > 0 and x["rtt_count"] > 0 and 0 < x["rtt_ms_p50"] <= x["rtt_ms_p99"], x
    assert r["plot"] == str(out / "scaling.png") and (out / "scaling.png").stat().st_size > 0
    # per-part brain costs: a table from the agents' stats, or n/a when they do not report them
    assert res.stdout.count("per-part brain cost") == 2
    for key in ("parts_ms_3v3", "parts_ms_5v5"):
        parts = r[key]
        assert parts is None or all(0 <= v["p50"] <= v["p99"] for v in parts.values()), key
    bp = r["brain_profile"]  # what a missed step target has left: the step's callees, from cProfile
    assert bp["steps"] > 0 and any("hierarchy" in k for k in bp["callees_of_step_ms"]) and len(bp["top_own_time_ms"]) > 0
    prof = r["profile_ms_per_tick"]
    assert len(prof) >= 6 and all(v is None or isinstance(v, float) for v in prof.values())
    # every agent of every match wrote its statistics and answered perceptions
    five = [(t, n) for t in ("blue", "red") for n in range(1, 6)]
    three = [(t, n) for t in ("blue", "red") for n in (1, 2, 3)]
    for phase, robots in [("lockstep", three), ("secured", three), ("realtime", three), ("lockstep-5v5", five),
                          ("scale2-lockstep", [("blue", 1), ("red", 1)]), ("scale2-realtime", [("blue", 1), ("red", 1)])]:
        for team, n in robots:
            s = json.loads((tmp_path / f"{phase}-{team}-{n}.json").read_text())
            assert s["commands"] > 0 and s["brain"]["casebase_sizes"]["seek_ball"] > 0, (phase, team, n)
