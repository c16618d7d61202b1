"""Teleoperation with the monitor, end to end: the agent in a pseudo terminal, a field server and the monitor as processes.

The teleoperated agent prints the monitor's URL above the key help, keeps a
live case counter that grows while it drives (and the monitor's page shows
the same robot's growing casebase), resets the scenario with ``r`` through
the field server's ``ctl/reset`` queryable (no Zenoh of the operator's own)
and quits with ``q`` (exit 0, the casebase kept).
"""

from __future__ import annotations

import json
import os
import pty
import re
import sqlite3
import subprocess
import threading
import time
import urllib.request

import pytest

from team_runtime import codec
from team_runtime import messages as M
from team_runtime.bus import BusConfig, ZenohBus, free_port
from team_runtime.keys import Keys

from conftest import wait_for

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

FIELD = "t-teleop"
COUNTER = re.compile(r"cases recorded:\s+(\d+)")


class Terminal:
    """The master side of the agent's pseudo terminal: everything it printed, keys to type."""

    def __init__(self, master: int):
        self.master, self.text, self.lock = master, "", threading.Lock()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        while True:
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            if not data:
                return
            with self.lock:
                self.text += data.decode(errors="replace")

    def output(self) -> str:
        with self.lock:
            return self.text

    def cases(self) -> int:
        found = COUNTER.findall(self.output())
        return int(found[-1]) if found else -1

    def type(self, keys: bytes) -> None:
        os.write(self.master, keys)


def test_teleop_prints_the_monitor_url_counts_cases_and_resets_the_scenario(procs, tmp_path):
    port, http = free_port(), free_port()
    bus = ["--port", str(port), "--log-level", "WARNING"]
    field = procs.cli("field", "--field", FIELD, "--scenario", "p1_ball_alone", "--mode", "lockstep", "--seed", "2", "--wait-agents", "1", *bus)
    mon = procs.cli("monitor", "--field", FIELD, "--http-port", str(http), *bus)
    url = f"http://127.0.0.1:{http}/"
    assert mon.stdout.readline().strip() == f"monitor: {url} (field {FIELD!r})"
    scenario_events = []
    watcher = ZenohBus(BusConfig.client_of(port))
    watcher.subscribe(Keys(FIELD).referee(), lambda k, p: scenario_events.append(codec.decode(p, M.RefereeEvent))
                      if codec.decode(p, M.RefereeEvent).kind == "scenario" else None)
    master, slave = pty.openpty()
    casebase = tmp_path / "taught.sqlite"
    try:
        agent = procs.cli("agent", "--field", FIELD, "--team", "blue", "--number", "1", "--mode", "demonstrate", "--teleop",
                          "--monitor-url", url, "--casebase", str(casebase), *bus,
                          stdin=slave, stdout=slave, stderr=subprocess.PIPE, text=False)
        term = Terminal(master)
        assert wait_for(lambda: "r: reset the scenario" in term.output(), timeout=60), term.output()
        out = term.output()
        assert f"watch the pitch: {url}" in out and out.index("watch the pitch") < out.index("r: reset the scenario")
        term.type(b"\x1b[A\x1b[A")  # walk forward: the demonstration records
        assert wait_for(lambda: term.cases() >= 8, timeout=90), term.output()[-500:]
        n = term.cases()
        assert wait_for(lambda: term.cases() > n, timeout=30)  # the counter is live

        def page_case_count() -> int:
            with urllib.request.urlopen(url + "state", timeout=5) as r:
                tel = json.loads(r.read())["frame"]["telemetry"].get("blue/1")
            return -1 if tel is None else tel["casebase_size"] if tel["mode"] == "demonstrate" else -2

        assert wait_for(lambda: page_case_count() >= n, timeout=30), page_case_count()  # the monitor sees the same robot learn

        before = len(scenario_events)
        term.type(b"r")  # a new draw of the scenario, asked of the field server by the agent itself
        assert wait_for(lambda: len(scenario_events) > before, timeout=60), "the reset key reached no field server"
        assert scenario_events[-1].tick == 0
        term.type(b"q")
        agent.wait(60)
        assert agent.returncode == 0, agent.stderr.read().decode(errors="replace")[-2000:]
    finally:
        watcher.close()
        os.close(slave)
        time.sleep(0.1)
        os.close(master)
    with sqlite3.connect(casebase) as db:  # the taught cases stay (majority-voted on quit, so at most those counted)
        kept = db.execute("select count(*) from cases").fetchone()[0]
    assert 0 < kept <= term.cases()
    assert procs.stop(mon) == 0
    procs.stop(field)
