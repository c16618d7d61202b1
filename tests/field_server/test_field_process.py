"""The field-server process with a scripted client process over real Zenoh on 127.0.0.1.

The client (the ``__main__`` part of this file, run as its own process) is an
honest agent: it sees only its perception (the ball's centroid in its camera
image), turns towards the ball and walks at it, one command per lockstep tick.
Before anything else it sends a garbage payload on its command key.  The test
process watches the truth, queries the stats and resets a scenario; every
process is ended by its own pid.
"""

from __future__ import annotations

import pytest

import argparse
import json
import math
import sys
import threading
from pathlib import Path

HERE = Path(__file__).resolve()


# ---------------------------------------------------------------- the scripted client


def client_main(argv: list[str]) -> int:
    from team_runtime import codec
    from team_runtime import messages as M
    from team_runtime.bus import BusConfig
    from team_runtime.lockstep import LockstepParticipant
    from team_runtime.node import Node, setup_logging

    ap = argparse.ArgumentParser()
    ap.add_argument("--client", action="store_true")
    ap.add_argument("--field", required=True)
    ap.add_argument("--port", type=int, required=True)
    a = ap.parse_args(argv)
    setup_logging("WARNING")
    team, number = "blue", 1
    node = Node("walker", field=a.field, role="agent", ids=(team, str(number)), bus_config=BusConfig.client_of(a.port))
    with node:
        k = node.keys
        node.subscribe_inbox(k.perception(team, number))
        pub = node.bus.publisher(k.command(team, number), reliable=True)
        pub.put(b"\x01\x03garbage, not a command")  # must be counted as rejected, and the run goes on
        node.bus.publisher(k.command("red", 7), reliable=True).put(codec.encode(M.Command(0, "red", 7, 0.1, 0.0, 0.0, 0.0, 0.0)))
        node.announce()
        part = LockstepParticipant()
        nod = 0.3
        while not node.stopping.is_set():
            item = node.next(timeout=30.0)
            if item is None:
                return 0  # the field went away
            p = node.decode(item[0], item[1], M.Perception)
            if p is not None and part.last_answered is not None and p.tick < part.last_answered:
                part = LockstepParticipant()  # a reset: ticks restart at 0 (lockstep never steps without our answer)
            if p is None or not part.on_tick(p.tick):
                continue
            balls = [o for o in p.objects if o.kind is M.ObjectKind.BALL]
            if balls:
                b = balls[0]
                err = 0.5 - b.u  # > 0: the ball is left of the image centre
                turn = max(-1.5, min(1.5, 3.0 * err))
                fwd = 0.3 if abs(err) < 0.15 else 0.05
                nod = max(-0.5, min(1.2, p.head_nod + 0.6 * (b.v - 0.5)))  # keep the ball vertically centred
            else:
                fwd, turn, nod = 0.0, 1.0, 0.3  # search: turn on the spot
            pub.put(codec.encode(M.Command(p.tick, team, number, fwd, 0.0, turn, 0.0, nod)))
    return 0


if __name__ == "__main__":
    sys.exit(client_main(sys.argv[1:]))


# ---------------------------------------------------------------- the test


from conftest import wait_for  # noqa: E402

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]


@pytest.mark.timeout(180)
def test_field_server_and_a_scripted_client_over_zenoh(procs, free_port):
    from team_runtime import messages as M
    from team_runtime.bus import BusConfig
    from team_runtime.node import Node

    name = "t3field"
    field = procs.cli(
        "field", "--field", name, "--scenario", "p1_ball_alone", "--seed", "3", "--mode", "lockstep",
        "--port", str(free_port), "--wait-agents", "1", "--log-level", "INFO",
    )
    obs = Node("observer", field=name, role="monitor", bus_config=BusConfig.client_of(free_port), install_signals=False)
    truths: list[M.Truth] = []
    events: list[M.RefereeEvent] = []
    lock = threading.Lock()
    with obs:
        def on_truth(key, payload):
            t = obs.decode(key, payload, M.Truth)
            if t is not None:
                with lock:
                    truths.append(t)

        obs.bus.subscribe(obs.keys.truth(), on_truth)
        obs.bus.subscribe(obs.keys.referee(), lambda k, p: events.append(obs.decode(k, p, M.RefereeEvent)))
        alive: set[str] = set()
        obs.bus.watch_liveliness(obs.keys.all_alive(), lambda k, a: (alive.add if a else alive.discard)(k))
        assert wait_for(lambda: f"rc/{name}/alive/field/server" in alive, 60), "the field server did not come up"
        client = procs.start(str(HERE), "--client", "--field", name, "--port", str(free_port))

        def arrived():
            with lock:
                if not truths:
                    return False
                t = truths[-1]
            r = t.robots[0].pose
            return math.hypot(r.x - t.ball_x, r.y - t.ball_y) < 0.32

        assert wait_for(arrived, 120), f"the robot did not reach the ball (last truth {truths[-1] if truths else None})"
        with lock:
            first, last = truths[0], truths[-1]
        start_dist = math.hypot(first.robots[0].pose.x - first.ball_x, first.robots[0].pose.y - first.ball_y)
        assert start_dist > 0.5  # it really walked there
        assert first.tick <= 1 and last.tick > 30

        stats = json.loads(obs.bus.query(obs.keys.ctl("stats"), None, timeout=10.0)[0][1])
        assert stats["rejected"].get(f"rc/{name}/robot/blue/1/cmd", 0) >= 1  # the garbage payload
        assert stats["rejected"].get(f"rc/{name}/robot/red/7/cmd", 0) >= 1  # the unknown robot
        assert stats["agents"] == ["blue/1"] and stats["tick"] >= last.tick
        assert stats["commands"] >= last.tick - 2 and stats["tick_rate_hz"] > 0
        assert sum(stats["misses"].values()) <= 3  # lockstep: the client answered (almost) every tick

        # reset to another scenario over the queryable; a bad request is refused with the reason
        bad = obs.bus.query(obs.keys.ctl("reset"), json.dumps({"scenario": "no_such"}).encode(), timeout=10.0)
        assert bad[0][0] == "error" and b"unknown scenario" in bad[0][1]
        with lock:
            n_before = len(truths)  # before the request: the new episode's first ticks may arrive before its reply
        reply = obs.bus.query(obs.keys.ctl("reset"), json.dumps({"scenario": "p1_ball_rival", "seed": 5}).encode(), timeout=20.0)
        body = json.loads(reply[0][1])
        assert body["ok"] and body["tick"] == 0 and body["robots"] == ["blue/1", "red/1"]
        assert wait_for(lambda: len(truths[-1].robots) == 2 and truths[-1].tick > 5, 60)
        with lock:
            after = [t for t in truths[n_before:] if len(t.robots) == 2]  # the new scenario's truths
        assert min(t.tick for t in after) <= 1  # the new episode started again at tick 0
        assert ("red", 1) in {(r.team, r.number) for r in after[-1].robots}
        assert wait_for(lambda: any(e is not None and e.kind == "scenario" and "p1_ball_rival seed=5" in e.detail for e in events), 20)
        assert None not in events  # every referee event decoded

    assert procs.stop(client) == 0
    assert procs.stop(field) == 0  # SIGTERM: a clean exit with the session closed
    out = field.stderr.read()
    # each rejection is logged with the key and the reason
    assert f"rejected message on rc/{name}/robot/blue/1/cmd" in out and "not valid msgpack" in out
    assert f"rejected command on rc/{name}/robot/red/7/cmd" in out and "unknown robot red/7" in out
    assert "field t3field done" in out
