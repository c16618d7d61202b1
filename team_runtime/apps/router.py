"""``team-runtime router``: a standalone Zenoh router (one per host, see ``deploy/``).

With ``--config FILE`` the router takes a Zenoh JSON5 config (listen and
connect endpoints to the other hosts' routers, TLS, access control).  Without
it, it listens on ``tcp/<host>:<port>``.  It runs until SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse

from team_runtime.bus import DEFAULT_HOST, DEFAULT_PORT, BusConfig, secure_config
from team_runtime.node import Node


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="JSON5", help="Zenoh JSON5 router config (see deploy/)")
    p.add_argument("--host", default=DEFAULT_HOST, help="listen host without --config (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"listen port without --config (default {DEFAULT_PORT})")
    p.add_argument("--connect", action="append", default=[], metavar="ENDPOINT", help="another router to connect to (repeatable)")
    p.add_argument("--field", default="router", help="field name used for the router's own liveliness token")
    p.add_argument("--credentials", metavar="FILE", default=None,
                   help="the users it admits (user:password lines, mode 0600); without --config it also enforces the team access-control list")
    p.add_argument("--user", default=None, help="its own login towards other routers (default: the 'router' user of --credentials)")
    p.add_argument("--tls", metavar="DIR", default=None, help="TLS folder with ca.pem, router.pem, router.key (endpoints tls/...)")


def main(args: argparse.Namespace) -> int:
    if args.config:
        cfg = BusConfig.from_file(args.config)
    else:
        cfg = BusConfig(mode="router", listen=(f"{'tls' if args.tls else 'tcp'}/{args.host}:{args.port}",), connect=tuple(args.connect))
    # a --config file carries its own access_control block (deploy/router-*.json5 do)
    cfg = secure_config(cfg, credentials=args.credentials, user=args.user, tls=args.tls, router=True, acl=not args.config)
    with Node("router", field=args.field, role="router", bus_config=cfg) as node:
        node.announce()
        node.log.info("router up (%s); Ctrl-C to stop", args.config or f"tcp/{args.host}:{args.port}")
        print(f"router: listening ({args.config or f'tcp/{args.host}:{args.port}'}); Ctrl-C to stop", flush=True)
        while not node.stopping.wait(0.5):
            pass
    return 0
