"""``team-runtime monitor --field F``: the live page of one field, on 127.0.0.1.

One process: a bus node (role ``monitor``) subscribed to the field's clock,
truth, referee events and every robot's telemetry feeds a
:class:`~.state.MonitorState`; an aiohttp server on ``127.0.0.1:<http-port>``
serves

==============  ==============================================================
``/``           the page (``static/index.html``: HTML, CSS and JavaScript in one file, no CDN)
``/ws``         WebSocket: one ``scene`` message, then a ``frame`` whenever something changed,
                at most ``--rate-hz`` times per wall second
``/state``      the scene and the newest frame as one JSON document (scripts, tests)
==============  ==============================================================

The monitor only listens: it publishes nothing, and Truth is published with
congestion control DROP, so a slow browser never stalls the field.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from importlib import resources

from team_runtime.bus import BusError, add_bus_arguments, config_from_args
from team_runtime.keys import KeyExprError
from team_runtime.node import Node
from team_runtime.options import port_number, positive_float
from team_runtime.specs import SpecError, load_pitch

from .state import MonitorState

HTTP_HOST = "127.0.0.1"  #: the page is served on loopback only (it shows everything, it asks for no login)
DEFAULT_HTTP_PORT = 8470  #: default port of the page; 0 picks a free one
DEFAULT_RATE_HZ = 20.0  #: frames per wall second pushed to each page at most, Hz
STOP_POLL_S = 0.1  #: how often the server loop looks at the stop flag, s


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--field", required=True, help="field instance name (the <field> key segment)")
    p.add_argument("--http-port", type=port_number, default=DEFAULT_HTTP_PORT, help=f"port of the page on {HTTP_HOST} (default {DEFAULT_HTTP_PORT}; 0: a free one)")
    p.add_argument("--pitch", default="four-legged", help="pitch drawn: four-legged, spl or a pitch TOML (default four-legged)")
    p.add_argument("--rate-hz", type=positive_float, default=DEFAULT_RATE_HZ, help=f"frames per second sent to each page at most (default {DEFAULT_RATE_HZ:g})")
    add_bus_arguments(p)


def page_html() -> str:
    return (resources.files("team_runtime.apps.monitor") / "static" / "index.html").read_text(encoding="utf-8")


def make_app(state: MonitorState, rate_hz: float):
    """The aiohttp application serving ``state`` (see the module docstring)."""
    from aiohttp import WSMsgType, web

    html = page_html()
    period = 1.0 / rate_hz

    async def index(_request: web.Request) -> web.Response:
        return web.Response(text=html, content_type="text/html", headers={"Cache-Control": "no-store"})

    async def snapshot(_request: web.Request) -> web.Response:
        return web.json_response({"scene": state.scene(), "frame": state.frame()})

    async def ws(request: web.Request) -> web.WebSocketResponse:
        sock = web.WebSocketResponse(heartbeat=10.0)
        await sock.prepare(request)
        await sock.send_str(json.dumps(state.scene()))
        sent = -1

        async def drain() -> None:  # the page sends nothing we need; read to notice a close
            async for msg in sock:
                if msg.type == WSMsgType.ERROR:
                    break

        reader = asyncio.ensure_future(drain())
        try:
            while not sock.closed and not reader.done():
                if state.version != sent:
                    sent = state.version
                    await sock.send_str(json.dumps(state.frame()))
                await asyncio.sleep(period)
        except (ConnectionResetError, RuntimeError):
            pass  # the page went away mid-send
        finally:
            reader.cancel()
        return sock

    app = web.Application()
    app.router.add_get("/", index)
    app.router.add_get("/state", snapshot)
    app.router.add_get("/ws", ws)
    return app


async def serve(node: Node, state: MonitorState, http_port: int, rate_hz: float) -> None:
    from aiohttp import web

    runner = web.AppRunner(make_app(state, rate_hz), access_log=None)
    await runner.setup()
    site = web.TCPSite(runner, HTTP_HOST, http_port)
    await site.start()
    port = runner.addresses[0][1]
    print(f"monitor: http://{HTTP_HOST}:{port}/ (field {state.field!r})", flush=True)
    try:
        while not node.stopping.is_set():
            await asyncio.sleep(STOP_POLL_S)
    finally:
        await runner.cleanup()


def main(args: argparse.Namespace) -> int:
    if not args.rate_hz > 0:
        print(f"team-runtime monitor: --rate-hz must be > 0, got {args.rate_hz}", file=sys.stderr)
        return 2
    if not 0 <= args.http_port <= 65535:
        print(f"team-runtime monitor: --http-port must be 0..65535, got {args.http_port}", file=sys.stderr)
        return 2
    try:
        pitch = load_pitch(args.pitch)
        node = Node("monitor", field=args.field, role="monitor", bus_config=config_from_args(args))
    except (SpecError, KeyExprError) as exc:
        print(f"team-runtime monitor: {exc}", file=sys.stderr)
        return 2
    state = MonitorState(args.field, pitch)
    try:
        with node:
            k = node.keys
            node.announce()
            watch = node.expect_field()  # says so while no field server of this name is heard

            def on_field_sample(key: str, payload: bytes) -> None:  # Zenoh thread: the field's clock or truth
                watch.seen()
                state.on_sample(key, payload)

            for expr in (k.clock(), k.truth()):
                node.bus.subscribe(expr, on_field_sample)
            for expr in (k.referee(), k.all_telemetry()):
                node.bus.subscribe(expr, state.on_sample)
            asyncio.run(serve(node, state, args.http_port, args.rate_hz))
    except BusError as exc:
        print(f"team-runtime monitor: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the HTTP port is taken
        print(f"team-runtime monitor: cannot serve on {HTTP_HOST}:{args.http_port}: {exc}", file=sys.stderr)
        return 2
    return 0
