"""``team-runtime record --field F -o match.mcap``: every key of a field into an MCAP file.

Subscribes to ``rc/<field>/**`` and writes each sample's raw payload with its
receive time (layout: :mod:`team_runtime.apps.recording`).  The pitch of the
top view comes from the field server's stats (``ctl/stats``), else
``--pitch``.  The recording ends, and the file is finished so that it is
valid, on SIGINT/SIGTERM, after ``--duration`` wall seconds, or when the
field ends: the liveliness token of its source (``alive/field/...`` of the
field server, ``alive/replay/...`` of a replay) disappears after having been
seen.  An existing output file is never overwritten (exit 2).
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import sys
import time
from pathlib import Path

from team_runtime.bus import BusError, add_bus_arguments, config_from_args
from team_runtime.keys import KeyExprError, parse
from team_runtime.node import Node
from team_runtime.options import positive_float
from team_runtime.specs import SpecError

from .recording import RecordingError, RecordingWriter, pitch_geometry

STATS_TIMEOUT_S = 2.0  #: how long to ask the field server for its pitch at start
SOURCE_ROLES = ("field", "replay")  #: roles whose token marks the field as running
POLL_S = 0.1


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--field", required=True, help="field instance to record (the <field> segment of its keys)")
    p.add_argument("-o", "--output", required=True, help="MCAP file to write (never overwritten)")
    p.add_argument("--pitch", default=None, help="pitch of the top view when the field server does not say (default four-legged)")
    p.add_argument("--duration", type=positive_float, default=None, help="stop after this many wall seconds")
    p.add_argument("--no-stop-at-end", action="store_true", help="keep recording when the field's source goes away")
    add_bus_arguments(p)


def _fail(msg: str) -> int:
    print(f"team-runtime record: {msg}", file=sys.stderr, flush=True)
    return 2


def main(args: argparse.Namespace) -> int:
    out = Path(args.output)
    if out.exists():
        return _fail(f"{out} exists; not overwriting it (choose another -o)")
    try:
        cfg = config_from_args(args)
    except BusError as exc:
        return _fail(str(exc))
    samples: queue.Queue = queue.Queue()
    sources: dict[str, bool] = {}

    def on_sample(key: str, payload: bytes) -> None:  # Zenoh thread
        samples.put((key, time.time_ns(), payload))

    def on_alive(key: str, alive: bool) -> None:  # Zenoh thread
        try:
            info = parse(key)
        except KeyExprError:
            return
        if info.rest and info.rest[0] in SOURCE_ROLES:
            sources[key] = alive

    try:
        node = Node("record", field=args.field, role="recorder", ids=(str(os.getpid()),), bus_config=cfg)
        node.open()
    except BusError as exc:
        return _fail(str(exc))
    writer = None
    try:
        k = node.keys
        node.bus.subscribe(k.everything(), on_sample)
        node.bus.watch_liveliness(k.all_alive(), on_alive)
        pitch_name = args.pitch
        if pitch_name is None:
            for _, reply in node.bus.query(k.ctl("stats"), timeout=STATS_TIMEOUT_S):
                try:
                    pitch_name = json.loads(reply).get("pitch")
                except (ValueError, AttributeError):
                    continue
                if pitch_name:
                    break
        pitch_name = pitch_name or "four-legged"
        try:
            writer = RecordingWriter(out, field=args.field, pitch=pitch_geometry(pitch_name), pitch_name=pitch_name, start_ns=time.time_ns())
        except (RecordingError, SpecError) as exc:
            return _fail(str(exc))
        node.info.update(output=str(out))
        node.announce()
        print(f"record: field {args.field!r} -> {out} (Ctrl-C to stop)", flush=True)
        t_end = time.monotonic() + args.duration if args.duration else None
        while not node.stopping.is_set():
            if t_end is not None and time.monotonic() > t_end:
                break
            if not args.no_stop_at_end and sources and not any(sources.values()):
                time.sleep(POLL_S)  # the last samples of the source are still in flight
                break
            try:
                key, t, payload = samples.get(timeout=POLL_S)
            except queue.Empty:
                continue
            writer.write(key, t, payload)
            node.info["messages"] = writer.count
        while True:  # what arrived before we stopped
            try:
                key, t, payload = samples.get_nowait()
            except queue.Empty:
                break
            writer.write(key, t, payload)
    finally:
        node.close()
        if writer is not None:
            writer.close()
    print(f"record: {writer.count} messages in {out}", flush=True)
    return 0
