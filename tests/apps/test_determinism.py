"""A seed is a seed over processes: the demo and a 3 v 3 lockstep match run twice give the same results.

Compared: the demo's summary.json without its wall-clock fields, every casebase case by case (every
column of every row), and a match's Truth at every tick as a subscriber in this test records it.
"""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from team_runtime import codec
from team_runtime import messages as M
from team_runtime.apps.launcher import Launcher, failures, load_match
from team_runtime.bus import BusConfig, ZenohBus
from team_runtime.keys import Keys

from conftest import ROOT

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

#: summary fields measured on the wall clock (they differ from run to run by nature)
WALL_FIELDS = {"wall_s", "latency", "tick_rate_hz", "x_realtime", "command_rtt_ms"}


def _strip_wall(v):
    if isinstance(v, dict):
        return {k: _strip_wall(x) for k, x in v.items() if k not in WALL_FIELDS}
    if isinstance(v, list):
        return [_strip_wall(x) for x in v]
    return v


def _cases(path: Path) -> list[tuple]:
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        return con.execute("SELECT id, behaviour, instance, solution, efficiency, provenance, timestamp FROM cases ORDER BY id").fetchall()
    finally:
        con.close()


def _demo(out: Path, seed: int) -> None:
    r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "demo", "--quick", "--seed", str(seed), "--out", str(out), "--log-level", "WARNING"],
                       cwd=ROOT, capture_output=True, text=True, timeout=900, stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]


def test_demo_twice_with_one_seed_gives_the_same_summary_and_the_same_casebases(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    _demo(a, 3)
    _demo(b, 3)
    sa, sb = (_strip_wall(json.loads((d / "summary.json").read_text())) for d in (a, b))
    assert sa == sb
    names = sorted(p.name for p in (a / "casebases").glob("*.sqlite"))
    assert names == sorted(p.name for p in (b / "casebases").glob("*.sqlite")) and "blue-1.sqlite" in names
    for name in names:
        ca, cb = _cases(a / "casebases" / name), _cases(b / "casebases" / name)
        assert len(ca) == len(cb) > 0, name
        for x, y in zip(ca, cb):
            assert x == y, f"{name}: first differing case {x} vs {y}"


MATCH_S = 10.0


def _match_truths(tmp: Path, name: str) -> list[M.Truth]:
    spec = load_match(ROOT / "team_runtime" / "apps" / "matches" / "aibo_3v3.toml")
    src = tmp / name / "match.toml"
    src.parent.mkdir(parents=True)
    text = (ROOT / "team_runtime" / "apps" / "matches" / "aibo_3v3.toml").read_text()
    text = text.replace("duration_s = 120.0", f"duration_s = {MATCH_S}\nwait_observers = 1").replace('field = "aibo3v3"', f'field = "det{name}"')
    src.write_text(text)  # casebases are created next to it (empty: blue plays and learns from nothing)
    spec = load_match(src)
    launcher = Launcher(spec, log_level="WARNING")
    truths: list[M.Truth] = []
    lock = threading.Lock()
    launcher.start()
    try:
        t_end = time.monotonic() + 20
        bus = None
        while bus is None:
            try:
                bus = ZenohBus(BusConfig.client_of(launcher.port))
            except Exception:
                if time.monotonic() > t_end:
                    raise
                time.sleep(0.05)

        def on_truth(key, payload):
            with lock:
                truths.append(codec.decode(payload, M.Truth))

        bus.subscribe(f"rc/{spec.field}/truth", on_truth)
        bus.declare_token(Keys(spec.field).alive("observer", "test"))  # the field starts once we listen
        codes = launcher.wait(timeout_s=600)
        bus.close()
    finally:
        launcher.stop_all()
    assert not failures(codes), codes
    return truths


def test_a_3v3_lockstep_match_twice_gives_the_same_truth_at_every_tick(tmp_path):
    ra, rb = _match_truths(tmp_path, "a"), _match_truths(tmp_path, "b")
    n = round(MATCH_S * 30)
    for r in (ra, rb):
        ticks = [t.tick for t in r]
        assert ticks[0] == 0, "the recorder was not up before tick 0"
        assert ticks == list(range(len(ticks))) and len(ticks) >= n, "a truth message was lost"
    for ta, tb in zip(ra[: n], rb[: n]):
        assert ta == tb, f"tick {ta.tick}: truths differ"
