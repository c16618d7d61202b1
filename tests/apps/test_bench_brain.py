"""bench/brain.py --quick: the in-process brain benchmark runs and reports every figure.

Times are not asserted (the machine is shared); the test checks that both
phases measured wall and CPU time, that every learner reported its per-part
costs (``stats()["parts_ms"]``) and that the targets are reported.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import ROOT

pytestmark = pytest.mark.slow


def test_bench_brain_quick_reports_every_figure():
    res = subprocess.run([sys.executable, str(ROOT / "bench" / "brain.py"), "--quick"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    r = json.loads(res.stdout.strip().splitlines()[-1])
    m, d = r["match"], r["demo"]
    for lat in (m["step_ms"], m["step_cpu_ms"], m["field_tick_ms"], d["step_ms"], d["step_cpu_ms"]):
        assert lat["count"] > 0 and 0 < lat["p50"] <= lat["p99"]
    assert m["step_over_field_tick_p50"] > 0
    assert set(m["parts_ms"]) == {f"{t}/{n}" for t in ("blue", "red") for n in (1, 2, 3)}
    for parts in [*m["parts_ms"].values(), d["parts_ms"]]:
        assert {"RobotFit", "BallTracker", "World", "Hierarchy", "MotionCommand"} <= set(parts)
    assert set(r["targets"]) == {"p50_wall", "p99_wall", "p50_cpu", "p99_cpu"}
    assert "target brain step p50 <= 0.4 ms" in res.stdout
