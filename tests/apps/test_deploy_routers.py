"""deploy/: two standalone router processes, a client behind each, messages cross."""

from __future__ import annotations

import time

from team_runtime import codec
from team_runtime import messages as M
from team_runtime import security as S
from team_runtime.bus import BusConfig, ZenohBus, free_port, secure_config

from conftest import ROOT, wait_for


def _with_ports(name: str, tmp_path, a: int, b: int):
    text = (ROOT / "deploy" / name).read_text().replace("7450", str(a)).replace("7451", str(b))
    out = tmp_path / name
    out.write_text(text)
    return out


def test_two_routers_bridge_clients(procs, tmp_path):
    """The shipped configs with their access-control list: blue's command crosses to a monitor behind the other router."""
    a, b = free_port(), free_port()
    files = {n: _with_ports(n, tmp_path, a, b) for n in ("router-a.json5", "router-b.json5", "client-a.json5", "client-b.json5")}
    creds = S.generate_credentials(tmp_path / "creds")
    users = str(creds / S.USERS_FILE)
    ra = procs.cli("router", "--config", str(files["router-a.json5"]), "--credentials", users)
    rb = procs.cli("router", "--config", str(files["router-b.json5"]), "--credentials", users)
    pub_bus = sub_bus = None
    try:
        pub_bus = ZenohBus(secure_config(BusConfig.from_file(files["client-a.json5"]), credentials=str(S.user_file(creds, "blue"))))
        sub_bus = ZenohBus(secure_config(BusConfig.from_file(files["client-b.json5"]), credentials=str(S.user_file(creds, "field"))))
        got = []
        sub_bus.subscribe("rc/multi/robot/*/*/cmd", lambda k, p: got.append(codec.decode(p, M.Command)))
        pub = pub_bus.publisher("rc/multi/robot/blue/1/cmd", reliable=True)
        cmd = M.Command(tick=7, team="blue", number=1, forward=0.2, strafe=0.0, turn=0.1, head_pan=0.0, head_nod=0.0)

        def delivered():
            pub.put(codec.encode(cmd))
            time.sleep(0.1)
            return bool(got)

        assert wait_for(delivered, timeout=20), "no message crossed router A -> router B"
        assert got[0] == cmd
    finally:
        for bus in (pub_bus, sub_bus):
            if bus is not None:
                bus.close()
    assert procs.stop(ra) == 0 and procs.stop(rb) == 0  # routers end cleanly on SIGTERM
