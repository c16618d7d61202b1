"""bench/match.py --quick: the whole-match benchmark runs end to end over real processes and reports every figure.

Speeds are not asserted (the machine is shared; the bench prints them as
ratios against the field server alone measured in the same run); the test
checks that each phase produced a measurement and the JSON line is complete.
"""

from __future__ import annotations

import pytest

import json
import subprocess
import sys

from conftest import ROOT

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]


def test_bench_match_quick_reports_every_phase(tmp_path):
    res = subprocess.run([sys.executable, str(ROOT / "bench" / "match.py"), "--quick", "--keep", str(tmp_path)],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    last = res.stdout.strip().splitlines()[-1]
    r = json.loads(last)
    assert r["bench"] == "match"
    for key in ("baseline_field_alone_x_realtime", "lockstep_3v3_x_realtime", "lockstep_tick_ms", "agent_step_ms_p50"):
        assert isinstance(r[key], float) and r[key] > 0, key
    assert 0 < r["lockstep_over_baseline"]
    rtt = r["realtime_rtt_ms"]
    assert rtt["count"] > 0 and 0 < rtt["p50"] <= rtt["p99"]
    assert set(r["targets"]) == {"lockstep_x_realtime_ge_10", "rtt_p50_le_2ms", "rtt_p99_le_10ms"}
    prof = r["profile_ms_per_tick"]
    assert len(prof) >= 6 and all(v is None or isinstance(v, float) for v in prof.values())
    # every agent of both matches wrote its statistics and answered perceptions
    for phase in ("lockstep", "realtime"):
        for team in ("blue", "red"):
            for n in (1, 2, 3):
                s = json.loads((tmp_path / f"{phase}-{team}-{n}.json").read_text())
                assert s["commands"] > 0 and s["brain"]["casebase_sizes"]["seek_ball"] > 0
