"""``team-runtime ping``: the smoke path of the foundation.

Starts an *echo* node in a child process (it hosts the embedded Zenoh router,
as the field server would), then, as a second node in this process, sends
``--count`` typed :class:`~team_runtime.messages.Command` messages over Zenoh
on loopback; the echo node decodes and validates each one and answers with a
:class:`~team_runtime.messages.TeamWorld`.  Prints round-trip p50/p99 and a
JSON line, then ends the child by its pid.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time

from team_runtime import codec
from team_runtime import messages as M
from team_runtime.bus import BusConfig, add_bus_arguments, free_port
from team_runtime.latency import percentile
from team_runtime.node import Node
from team_runtime.options import positive_float, positive_int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--count", type=positive_int, default=1000, help="messages to exchange (default 1000)")
    p.add_argument("--field", default="ping", help="field instance name (key prefix)")
    p.add_argument("--role", choices=["pinger", "echo"], default="pinger", help=argparse.SUPPRESS)
    p.add_argument("--timeout", type=positive_float, default=2.0, help="seconds to wait for one answer")
    add_bus_arguments(p)
    p.set_defaults(port=0)


def _sessions(args: argparse.Namespace, port: int) -> tuple[BusConfig, BusConfig, list[str]]:
    """(echo's config, pinger's config, the echo's bus options): its own router, or the network of --bus-config."""
    if args.bus_config:  # both ends join the user's Zenoh network instead of a router of their own
        cfg = BusConfig.from_file(args.bus_config)
        return cfg, cfg, ["--bus-config", args.bus_config]
    return (BusConfig.embedded_router(port, args.host), BusConfig.client_of(port, args.host),
            ["--port", str(port), "--host", args.host])


def _echo(args: argparse.Namespace) -> int:
    echo_cfg, _, _ = _sessions(args, args.port)
    with Node("ping-echo", field=args.field, role="echo", bus_config=echo_cfg) as node:
        pub = node.bus.publisher(node.keys.ping("rep"), reliable=True)

        def on_req(key: str, payload: bytes) -> None:
            cmd = node.decode(key, payload, M.Command)
            if cmd is None:
                return
            pub.put(codec.encode(M.TeamWorld(tick=cmd.tick, team=cmd.team, number=cmd.number, pose=M.Pose2D(cmd.forward, cmd.strafe, cmd.turn))))

        node.bus.subscribe(node.keys.ping("req"), on_req)
        node.announce()
        while not node.stopping.wait(0.2):
            pass
    return 0


def main(args: argparse.Namespace) -> int:
    if args.role == "echo":
        return _echo(args)
    port = args.port or free_port(args.host)
    _, ping_cfg, echo_bus = _sessions(args, port)  # a broken --bus-config is named before the echo starts
    child = subprocess.Popen(
        [sys.executable, "-m", "team_runtime.apps.cli", "ping", "--role", "echo", *echo_bus, "--field", args.field, "--log-level", "WARNING"],
        stdin=subprocess.DEVNULL,
    )
    rtts: list[float] = []
    lost = 0
    try:
        with Node("ping", field=args.field, role="pinger", bus_config=ping_cfg) as node:
            got = threading.Event()
            last: list[int] = [-1]

            def on_rep(key: str, payload: bytes) -> None:
                msg = node.decode(key, payload, M.TeamWorld)
                if msg is not None and msg.tick == last[0]:
                    got.set()

            node.bus.subscribe(node.keys.ping("rep"), on_rep)
            echo_up = threading.Event()
            node.bus.watch_liveliness(node.keys.alive("echo"), lambda k, alive: alive and echo_up.set())
            if not echo_up.wait(15.0):
                print("team-runtime ping: the echo node did not come up within 15 s", file=sys.stderr)
                return 1
            time.sleep(0.2)  # let the echo's subscription propagate
            pub = node.bus.publisher(node.keys.ping("req"), reliable=True)
            where = f"over {args.bus_config}" if args.bus_config else f"hosts the router on tcp/{args.host}:{port}"
            print(f"ping: echo node pid {child.pid} {where}; sending {args.count} Command messages")
            for i in range(args.count):
                got.clear()
                last[0] = i
                cmd = M.Command(tick=i, team="blue", number=1, forward=0.1, strafe=0.0, turn=0.2, head_pan=0.0, head_nod=0.3, kick=None)
                t0 = time.perf_counter()
                pub.put(codec.encode(cmd))
                if got.wait(args.timeout):
                    rtts.append(time.perf_counter() - t0)
                else:
                    lost += 1
                if node.stopping.is_set():
                    break
    finally:
        child.send_signal(signal.SIGTERM)
        try:
            child.wait(10)
        except subprocess.TimeoutExpired:
            os.kill(child.pid, signal.SIGKILL)
            child.wait()
    rtts.sort()
    p50, p99 = percentile(rtts, 50) * 1e6, percentile(rtts, 99) * 1e6
    print(f"ping: {len(rtts)} answered, {lost} lost; round trip p50 {p50:.0f} us, p99 {p99:.0f} us (typed Command -> TeamWorld over Zenoh, loopback)")
    print(json.dumps({"answered": len(rtts), "lost": lost, "rtt_p50_us": round(p50, 1), "rtt_p99_us": round(p99, 1), "echo_exit": child.returncode}))
    return 0 if lost == 0 and child.returncode == 0 else 1
