"""A mistyped --field: the agent and the monitor say which field they wait for and which fields exist; the field logs the stray agent."""

from __future__ import annotations

import re

import pytest

from conftest import wait_for

pytestmark = [pytest.mark.multiprocess]


def test_agent_and_monitor_on_a_mistyped_field_say_so_and_keep_waiting(procs, free_port):
    field = procs.cli("field", "--field", "demo-train", "--robots", "blue/1", "--port", str(free_port), "--log-level", "INFO")
    agent = procs.cli("agent", "--field", "demo-trian", "--team", "blue", "--number", "1", "--mode", "expert",
                      "--port", str(free_port), "--log-level", "INFO")
    monitor = procs.cli("monitor", "--field", "demo-trian", "--port", str(free_port), "--http-port", "0", "--log-level", "INFO")
    lines = {"agent": [], "monitor": [], "field": []}

    def grab(name, p):
        import os
        import select

        fd = p.stderr.fileno()
        os.set_blocking(fd, False)
        while select.select([fd], [], [], 0)[0]:
            chunk = p.stderr.read()
            if not chunk:
                break
            lines[name].extend(chunk.splitlines())
        return "\n".join(lines[name])

    warn = re.compile(r"no word from field server 'demo-trian' after \d+ s \(router tcp/127\.0\.0\.1:\d+\); "
                      r"field servers there: 'demo-train'; still waiting")
    assert wait_for(lambda: warn.search(grab("agent", agent)), 30), grab("agent", agent)
    assert wait_for(lambda: warn.search(grab("monitor", monitor)), 30), grab("monitor", monitor)
    assert wait_for(lambda: "agent blue/1 announced itself on field 'demo-trian', not on this field 'demo-train'"
                    in grab("field", field), 30), grab("field", field)
    assert agent.poll() is None and monitor.poll() is None  # both keep waiting
