"""``team-runtime status [--field F]``: the live nodes and the field's stats.

The live nodes are the liveliness tokens ``rc/<field>/alive/<role>/<ids...>``
(a killed process's token disappears within Zenoh's liveliness lease); for
each, the node's info queryable ``rc/<field>/info/<role>/<ids...>`` gives
pid, host, uptime and what the process adds (an agent: model, mode, last tick
seen; the field server: mode, pitch, tick).  Then the field server's
``ctl/stats``.  ``--json`` prints one JSON object instead of the tables::

    {"nodes": [{"key": ..., "field": ..., "role": ..., "ids": [...], "pid": ..., ...}],
     "stats": {"<field>": {...ctl/stats reply...}}}
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time

from team_runtime.bus import BusError, add_bus_arguments, config_from_args
from team_runtime.keys import KeyExprError, Keys, any_field_alive, any_field_info, parse
from team_runtime.node import Node

LIVELINESS_SETTLE_S = 0.5  #: wall time for the present tokens to arrive after subscribing
QUERY_TIMEOUT_S = 2.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--field", default=None, help="one field (default: every field on the router)")
    p.add_argument("--json", action="store_true", help="print one JSON object (nodes, stats) instead of tables")
    add_bus_arguments(p)


def collect(bus, field: str | None) -> dict:
    """Live nodes (tokens + their info) and each field server's stats."""
    lock = threading.Lock()
    alive: dict[str, bool] = {}

    def on_alive(key: str, up: bool) -> None:
        with lock:
            alive[key] = up

    keys = Keys(field) if field else None
    h = bus.watch_liveliness(keys.all_alive() if keys else any_field_alive(), on_alive)
    time.sleep(LIVELINESS_SETTLE_S)
    info: dict[str, dict] = {}
    for _, reply in bus.query(keys.all_info() if keys else any_field_info(), timeout=QUERY_TIMEOUT_S):
        try:
            d = json.loads(reply)
            info[Keys(d["field"]).alive(d["role"], *d["ids"])] = d
        except (ValueError, KeyError, TypeError, KeyExprError):
            continue
    with lock:
        live = sorted(k for k, up in alive.items() if up)
    h.close()
    nodes, fields = [], set()
    for key in live:
        try:
            p = parse(key)
        except KeyExprError:
            continue
        role, ids = p.rest[0], list(p.rest[1:])
        fields.add(p.field)
        row = {"key": key, "field": p.field, "role": role, "ids": ids}
        row.update({k: v for k, v in info.get(key, {}).items() if k not in ("field", "role", "ids")})
        nodes.append(row)
    stats = {}
    for f in sorted(fields if not field else {field}):
        for _, reply in bus.query(Keys(f).ctl("stats"), timeout=QUERY_TIMEOUT_S):
            try:
                stats[f] = json.loads(reply)
            except ValueError:
                pass
    return {"nodes": nodes, "stats": stats}


def _uptime(s) -> str:
    if not isinstance(s, (int, float)):
        return "-"
    s = int(s)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def render(st: dict) -> str:
    lines = [f"{'field':<10} {'role':<9} {'id':<10} {'model':<10} {'mode':<11} {'pid':>7} {'host':<14} {'uptime':>8} {'tick':>7}"]
    for n in st["nodes"]:
        ident = "/".join(n["ids"]) or "-"
        tick = n.get("tick")
        lines.append(f"{n['field']:<10} {n['role']:<9} {ident:<10} {str(n.get('model', '-')):<10} {str(n.get('mode', '-')):<11} "
                     f"{str(n.get('pid', '-')):>7} {str(n.get('host', '-'))[:14]:<14} {_uptime(n.get('uptime_s')):>8} {'-' if tick is None else tick:>7}")
    if not st["nodes"]:
        lines.append("(no live nodes)")
    for f, s in st["stats"].items():
        score = s.get("score", {})
        lines.append("")
        lines.append(f"field {f}: {s.get('mode')} {s.get('scenario')} on {s.get('pitch', '?')}, episode {s.get('episode')}, tick {s.get('tick')} "
                     f"({s.get('sim_time', 0):.1f} s), {s.get('state')}{' PAUSED' if s.get('paused') else ''}, "
                     f"blue {score.get('blue', 0)} : {score.get('red', 0)} red, {s.get('tick_rate_hz', 0):.1f} ticks/s "
                     f"({s.get('x_realtime', 0):.2f} x realtime), misses {sum(s.get('misses', {}).values())}, rejected {s.get('rejected_total', 0)}")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    try:
        if args.field is not None:
            Keys(args.field)
        with Node("status", field=args.field or "status", role="status", bus_config=config_from_args(args)) as node:
            st = collect(node.bus, args.field)
    except (BusError, KeyExprError) as exc:
        print(f"team-runtime status: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(st, indent=2, default=str) if args.json else render(st), flush=True)
    return 0
