"""``team-runtime ctl reset|pause|resume|step|stats --field F``: control a running field.

Each command queries the field server's ``rc/<field>/ctl/<command>`` and
prints its JSON reply (exit 0).  ``reset`` takes ``--scenario`` and
``--seed`` (default: a new draw of the current scenario).  ``pause`` replies
once the clock stands (``{"ok": true, "paused": true, "tick": k}``);
``step`` (while paused) plays one tick and replies with the new tick;
``resume`` lets the clock run.  No field server answering, or an error
reply, gives one line ``team-runtime ctl: ...`` and exit 1.
"""

from __future__ import annotations

import argparse
import json
import sys

from team_runtime.bus import BusError, add_bus_arguments, config_from_args
from team_runtime.keys import KeyExprError, Keys
from team_runtime.node import Node
from team_runtime.options import non_negative_int, positive_float

COMMANDS = ("reset", "pause", "resume", "step", "stats")
REPLY_TIMEOUT_S = 25.0  #: a reset or a lockstep step may wait for the agents


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("command", choices=COMMANDS)
    p.add_argument("--field", required=True, help="the field to control")
    p.add_argument("--scenario", default=None, help="reset: scenario name or TOML path (default: the current one)")
    p.add_argument("--seed", type=non_negative_int, default=None, help="reset: seed (default: a new draw)")
    p.add_argument("--timeout", type=positive_float, default=REPLY_TIMEOUT_S, help=f"seconds to wait for the reply (default {REPLY_TIMEOUT_S:g})")
    add_bus_arguments(p)


def control(bus, field: str, command: str, payload: dict | None = None, timeout: float = REPLY_TIMEOUT_S) -> dict:
    """Ask the field server; return its JSON reply or raise RuntimeError naming the problem."""
    key = Keys(field).ctl(command)
    replies = bus.query(key, json.dumps(payload).encode() if payload is not None else None, timeout=timeout)
    if not replies:
        raise RuntimeError(f"no field server answered on {key} within {timeout:g} s")
    k, reply = replies[0]
    try:
        data = json.loads(reply)
    except ValueError:
        raise RuntimeError(f"{key}: the reply is not JSON: {reply[:80]!r}") from None
    if k == "error":
        raise RuntimeError(f"{key}: {data.get('error', data) if isinstance(data, dict) else data}")
    return data


def main(args: argparse.Namespace) -> int:
    payload = {"scenario": args.scenario, "seed": args.seed} if args.command == "reset" else None
    try:
        with Node("ctl", field=args.field, role="ctl", bus_config=config_from_args(args)) as node:
            reply = control(node.bus, args.field, args.command, payload, args.timeout)
    except (BusError, KeyExprError, RuntimeError) as exc:
        print(f"team-runtime ctl: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(reply, indent=2), flush=True)
    return 0
