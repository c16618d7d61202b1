"""``team-runtime replay match.mcap``: publish a recording back on Zenoh as if live.

Each recorded message is published on its key (``--field NEW`` renames the
field segment of every key) at its recorded receive time relative to the
first message, divided by ``--speed``; ``--as-fast-as-possible`` drops the
waits.  Clock, command and referee keys go out reliably (congestion control
BLOCK) as live, the others with DROP.  While it plays, the replay holds the
liveliness token ``rc/<field>/alive/replay/<pid>`` (a recorder stops when it
goes away).  It is a client of the router at ``--host``/``--port`` unless
``--host-router`` makes it host one (no field server running).

A recording that cannot be read (missing, truncated, corrupt) gives one line
``team-runtime replay: <file>: <problem>`` and exit code 2.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from team_runtime.bus import BusError, add_bus_arguments, config_from_args
from team_runtime.keys import KeyExprError, is_reliable, parse, with_field
from team_runtime.node import Node
from team_runtime.options import positive_float

from .recording import Recording, RecordingError

SUBSCRIBERS_WAIT_S = 0.5  #: after announcing, so that late-joining subscribers get the first message
LINGER_S = 0.5  #: after the last message, before closing the session (let the last samples leave)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("recording", help="MCAP file written by team-runtime record")
    p.add_argument("--speed", type=positive_float, default=1.0, help="playback speed (2 = twice as fast; default 1)")
    p.add_argument("--field", default=None, help="publish under this field name instead of the recorded one")
    p.add_argument("--as-fast-as-possible", action="store_true", help="publish without waiting between messages")
    p.add_argument("--host-router", action="store_true", help="host the Zenoh router in this process (when no field server runs)")
    add_bus_arguments(p)


def _fail(msg: str) -> int:
    print(f"team-runtime replay: {msg}", file=sys.stderr, flush=True)
    return 2


def main(args: argparse.Namespace) -> int:
    if not args.speed > 0:
        return _fail(f"--speed must be > 0, got {args.speed}")
    try:
        rec = Recording(args.recording)
    except RecordingError as exc:
        return _fail(str(exc))
    if not len(rec):
        return _fail(f"{args.recording}: the recording has no messages")
    try:
        recorded = {parse(k).field for k in rec.keys}
        field = args.field or rec.metadata.get("field") or sorted(recorded)[0]
        keys = {k: (with_field(k, field) if args.field else k) for k in rec.keys}
        cfg = config_from_args(args, host_router=args.host_router)
    except (KeyExprError, BusError) as exc:
        return _fail(str(exc))
    try:
        node = Node("replay", field=field, role="replay", ids=(str(os.getpid()),), bus_config=cfg)
        node.open()
    except BusError as exc:
        return _fail(str(exc))
    n = 0
    try:
        pubs = {}
        for k, out in keys.items():
            try:
                kind = parse(k).kind
            except KeyExprError:
                kind = ""
            pubs[k] = node.bus.publisher(out, reliable=is_reliable(kind))
        node.info.update(recording=str(args.recording), messages=len(rec), speed=args.speed)
        node.announce()
        print(f"replay: {args.recording}: {len(rec)} messages, {rec.duration_s:.1f} s recorded, field {field!r}, speed {args.speed:g}"
              + (" (as fast as possible)" if args.as_fast_as_possible else ""), flush=True)
        node.stopping.wait(SUBSCRIBERS_WAIT_S)
        t0_rec, t0_wall = rec.start_ns, time.monotonic()
        for key, t, payload in rec:
            if node.stopping.is_set():
                break
            if not args.as_fast_as_possible:
                due = t0_wall + (t - t0_rec) / 1e9 / args.speed
                left = due - time.monotonic()
                if left > 0 and node.stopping.wait(left):
                    break
            pubs[key].put(payload)
            n += 1
            node.info["index"] = n
        node.stopping.wait(LINGER_S)
    finally:
        node.close()
    print(f"replay: published {n} of {len(rec)} messages", flush=True)
    return 0
