"""Two real hosts: two network namespaces joined by a veth pair, a router from deploy/ in each.

Host A (198.18.0.1) runs router A and the field server; host B (198.18.0.2)
runs router B and the agents.  The addresses are from 198.18.0.0/15, the
range reserved for network benchmark tests (RFC 2544).  The test makes both
namespaces and removes them, whatever happens.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from team_runtime import security as S

from conftest import ROOT, wait_for

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

ADDR_A, ADDR_B, PREFIX = "198.18.0.1", "198.18.0.2", 30


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True)


@pytest.fixture
def hosts():
    """Namespaces ``(a, b)`` joined by a veth pair; removed at the end."""
    tag = f"{os.getpid() % 100000}"
    a, b = f"trt-a-{tag}", f"trt-b-{tag}"
    made = []
    try:
        r = _ip("netns", "add", a)
        if r.returncode != 0:
            pytest.skip(f"the kernel refuses network namespaces here: {r.stderr.strip()}")
        made.append(a)
        for cmd in (["netns", "add", b], ["link", "add", f"va{tag}", "type", "veth", "peer", "name", f"vb{tag}"]):
            r = _ip(*cmd)
            assert r.returncode == 0, r.stderr
            if cmd[0] == "netns":
                made.append(b)
        for ns, dev, addr in ((a, f"va{tag}", ADDR_A), (b, f"vb{tag}", ADDR_B)):
            for cmd in (["link", "set", dev, "netns", ns],
                        ["-n", ns, "addr", "add", f"{addr}/{PREFIX}", "dev", dev],
                        ["-n", ns, "link", "set", dev, "up"], ["-n", ns, "link", "set", "lo", "up"]):
                r = _ip(*cmd)
                assert r.returncode == 0, f"ip {' '.join(cmd)}: {r.stderr}"
        yield a, b
    finally:
        for ns in made:  # deleting a namespace deletes its end of the veth pair, and so the pair
            _ip("netns", "del", ns)


def _deploy(tmp_path, name: str) -> str:
    """A deploy/ config with host A's router address instead of loopback."""
    text = (ROOT / "deploy" / name).read_text().replace("127.0.0.1:7450", f"{ADDR_A}:7450")
    out = tmp_path / name
    out.write_text(text)
    return str(out)


def test_lockstep_match_over_a_veth_link(procs, hosts, tmp_path):
    ns_a, ns_b = hosts
    creds = S.generate_credentials(tmp_path / "creds")
    users = str(creds / S.USERS_FILE)
    cfg = {n: _deploy(tmp_path, n) for n in ("router-a.json5", "router-b.json5", "client-a.json5", "client-b.json5")}

    def on(ns: str, *args: str, log: str = "WARNING") -> subprocess.Popen:
        # `ip netns exec` execs the program: the pid is the Python process's own
        p = subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, "-m", "team_runtime.apps.cli", *args, "--log-level", log],
                             cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=dict(os.environ, PYTHONUNBUFFERED="1"))
        procs.procs.append(p)
        return p

    on(ns_a, "router", "--config", cfg["router-a.json5"], "--credentials", users)
    on(ns_b, "router", "--config", cfg["router-b.json5"], "--credentials", users)
    field = on(ns_a, "field", "--field", "twohost", "--scenario", "p1_ball_rival", "--mode", "lockstep", "--duration", "2",
               "--wait-agents", "2", "--wait-timeout", "90", "--bus-config", cfg["client-a.json5"],
               "--credentials", str(S.user_file(creds, S.FIELD)), log="INFO")
    agents = [on(ns_b, "agent", "--field", "twohost", "--team", team, "--number", "1", "--mode", "expert",
                 "--bus-config", cfg["client-b.json5"], "--credentials", str(S.user_file(creds, team))) for team in ("blue", "red")]
    assert wait_for(lambda: field.poll() is not None, timeout=150), "the match over the veth link did not end"
    err = field.stderr.read()
    assert field.returncode == 0, err
    done = re.search(r"done: (\d+) ticks .* (\d+) misses", err)
    assert done, err
    assert int(done.group(1)) == 60 and int(done.group(2)) == 0, done.group(0)  # every tick answered across the link
    assert "agent blue/1 is live" in err and "agent red/1 is live" in err
    for p in agents:
        assert p.poll() is None  # still waiting for ticks: ended by the fixture
