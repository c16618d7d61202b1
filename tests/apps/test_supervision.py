"""Supervision in the launcher: agents SIGKILLed during a lockstep 3 v 3 are restarted, and keep every case."""

from __future__ import annotations

import json
import os
import re
import signal
import sqlite3
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from team_runtime.apps.launcher import RestartPolicy, load_match

from conftest import ROOT, wait_for

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

STARTED = re.compile(r"started agent (\w+)/(\d+): pid (\d+)")
RESTARTED = re.compile(r"agent (\w+)/(\d+) restarted \(pid (\d+)\)")


def cases(path) -> int:
    if not os.path.exists(path):
        return 0
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=10)
    try:
        return db.execute("SELECT count(*) FROM cases").fetchone()[0]
    except sqlite3.OperationalError:  # not created yet
        return 0
    finally:
        db.close()


MATCH_LONG_S = 3600.0  #: simulated s of the match the kills happen in (ended by the test long before)


def match_file(tmp_path, duration_s: float) -> str:
    text = (f'[match]\nfield = "chaos"\nscenario = "match_3v3"\nmode = "lockstep"\nseed = 5\nduration_s = {duration_s}\n'
            'restart = "on-failure"\nmax_restarts = 3\nrestart_backoff_s = 0.2\n')
    for team, mode in (("blue", "demonstrate"), ("red", "expert")):
        for n in (1, 2, 3):
            text += f'[[agent]]\nteam = "{team}"\nnumber = {n}\nmode = "{mode}"\n'
            if team == "blue":
                text += f'casebase = "cb/{team}-{n}.sqlite"\n'
    path = tmp_path / "chaos.toml"
    path.write_text(text)
    return str(path)


def test_restart_policies_from_a_match_file(tmp_path):
    spec = load_match(match_file(tmp_path, 10.0))
    assert {a.restart for a in spec.agents} == {RestartPolicy("on-failure", 3, 0.2)}
    p = RestartPolicy("on-failure", 2, 0.5)
    assert p.wants(-9, 0) and p.wants(1, 1) and not p.wants(0, 0) and not p.wants(-9, 2)
    assert RestartPolicy("always", 1, 0.5).wants(0, 0) and not RestartPolicy("never", 5, 0.5).wants(-9, 0)
    assert [p.delay(k) for k in range(3)] == [0.5, 1.0, 2.0]


def test_sigkilled_agents_are_restarted_and_lose_no_case(tmp_path):
    rng = np.random.default_rng(20261215)
    # long enough that it is still on after the kills on any machine (a lockstep match runs as fast as it can);
    # the test ends it by SIGTERM to the launcher, as Ctrl-C would
    match = match_file(tmp_path, MATCH_LONG_S)
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "team_runtime.apps.cli", "launch", match, "--no-record", "--quiet",
                          "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         stdin=subprocess.DEVNULL)
    pids: dict[str, int] = {}
    lines: list[str] = []

    def read():
        for line in p.stdout:
            lines.append(line)
            m = STARTED.search(line) or RESTARTED.search(line)
            if m:
                pids[f"{m.group(1)}/{m.group(2)}"] = int(m.group(3))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert wait_for(lambda: len(pids) == 6, 60), "".join(lines)
        killed = []
        for _ in range(3):
            time.sleep(2.5)
            victim = sorted(pids)[int(rng.integers(len(pids)))]
            old = pids[victim]
            team, n = victim.split("/")
            cb = tmp_path / "cb" / f"{team}-{n}.sqlite"
            before = cases(cb)
            os.kill(old, signal.SIGKILL)
            assert wait_for(lambda: pids[victim] != old, 30), f"{victim} was not restarted:\n" + "".join(lines)
            time.sleep(1.0)  # the restarted agent reopened its casebase
            # every case the killed agent had retained is still there (the vote at the match's end may merge some later)
            assert cases(cb) >= before, f"{victim}: cases lost over its restart"
            killed.append(victim)
        time.sleep(1.0)  # the match goes on with the restarted agents
        p.send_signal(signal.SIGTERM)
        assert p.wait(60) == 0, "".join(lines)
    finally:
        if p.poll() is None:
            p.kill()
    reader.join(5)
    summary = json.loads((out / "summary.json").read_text())
    restarts = {r["robot"]: r["restarts"] for r in summary["robots"]}
    for victim in killed:
        assert restarts[victim] >= 1
    assert sum(restarts.values()) == 3
    assert summary["simulated_s"] and 0.0 < summary["simulated_s"] < MATCH_LONG_S, "the match did not run until the launcher was stopped"
