"""``team-runtime monitor --field F`` (live) or ``--recording match.mcap`` (replay): the page of one field, on 127.0.0.1.

Live: one process, a bus node (role ``monitor``) subscribed to the field's clock,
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

Replay (``--recording``, no bus): the same page fed from an MCAP recording
(:mod:`team_runtime.apps.recording`) through a :class:`~.timeline.Timeline`;
every frame carries ``timeline`` (position, duration, playing, speed) and the
page sends its controls over the same WebSocket as JSON
``{"type": "control", "action": "play" | "pause" | "seek" | "speed",
"position_s": S, "speed": X}``.  One timeline serves every open page.  A
control the timeline refuses is answered ``{"type": "error", "message"}``.
An unreadable recording: one line ``team-runtime monitor: <file>: <problem>``
and exit code 2.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import sys
import threading
import time
from importlib import resources
from pathlib import Path
from typing import Any, Callable

from team_runtime.bus import BusError, add_bus_arguments, config_from_args
from team_runtime.keys import KeyExprError
from team_runtime.node import Node
from team_runtime.options import port_number, positive_float
from team_runtime.specs import SpecError, load_pitch

from team_runtime.apps.recording import Recording, RecordingError

from .state import MonitorState
from .timeline import Timeline, TimelineError

HTTP_HOST = "127.0.0.1"  #: the page is served on loopback only (it shows everything, it asks for no login)
DEFAULT_HTTP_PORT = 8470  #: default port of the page; 0 picks a free one
DEFAULT_RATE_HZ = 20.0  #: frames per wall second pushed to each page at most, Hz
STOP_POLL_S = 0.1  #: how often the server loop looks at the stop flag, s
REPLAY_STEP_S = 0.01  #: how often a replay's timeline feeds the state, wall s (finer than any frame rate)
DEFAULT_PITCH = "four-legged"  #: drawn when neither --pitch nor the recording names one


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--field", help="field instance name (the <field> key segment): watch it live")
    src.add_argument("--recording", metavar="MATCH.mcap",
                     help="open a recording (team-runtime record) with a timeline: play, pause, seek, speed; no bus needed")
    p.add_argument("--http-port", type=port_number, default=DEFAULT_HTTP_PORT, help=f"port of the page on {HTTP_HOST} (default {DEFAULT_HTTP_PORT}; 0: a free one)")
    p.add_argument("--pitch", default=None,
                   help=f"pitch drawn: four-legged, spl or a pitch TOML (default: the recording's pitch, else {DEFAULT_PITCH})")
    p.add_argument("--rate-hz", type=positive_float, default=DEFAULT_RATE_HZ, help=f"frames per second sent to each page at most (default {DEFAULT_RATE_HZ:g})")
    add_bus_arguments(p)


def page_html() -> str:
    return (resources.files("team_runtime.apps.monitor") / "static" / "index.html").read_text(encoding="utf-8")


def make_app(state: MonitorState, rate_hz: float, control: Callable[[dict[str, Any]], str | None] | None = None):
    """The aiohttp application serving ``state`` (see the module docstring).

    ``control`` takes a page's control message and returns an error text or
    None; without it (live) the page's messages are read and ignored.
    """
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

        async def drain() -> None:  # read the page's controls (replay) and notice a close
            async for msg in sock:
                if msg.type == WSMsgType.ERROR:
                    break
                if msg.type == WSMsgType.TEXT and control is not None:
                    try:
                        doc = json.loads(msg.data)
                    except ValueError:
                        doc = None
                    err = control(doc) if isinstance(doc, dict) else "a control must be a JSON object"
                    if err is not None:
                        await sock.send_str(json.dumps({"type": "error", "message": err}))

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


async def serve(stopping: threading.Event, state: MonitorState, http_port: int, rate_hz: float, timeline: Timeline | None = None) -> None:
    from aiohttp import web

    control = None
    if timeline is not None:
        def control(doc: dict[str, Any]) -> str | None:
            return apply_control(timeline, doc, time.monotonic())

    runner = web.AppRunner(make_app(state, rate_hz, control), access_log=None)
    await runner.setup()
    site = web.TCPSite(runner, HTTP_HOST, http_port)
    await site.start()
    port = runner.addresses[0][1]
    what = f"recording {state.recording!r}, field {state.field!r}" if timeline is not None else f"field {state.field!r}"
    print(f"monitor: http://{HTTP_HOST}:{port}/ ({what})", flush=True)
    try:
        while not stopping.is_set():
            if timeline is not None:
                timeline.advance(time.monotonic())
            await asyncio.sleep(REPLAY_STEP_S if timeline is not None else STOP_POLL_S)
    finally:
        await runner.cleanup()


def apply_control(timeline: Timeline, doc: dict[str, Any], now: float) -> str | None:
    """One control message of the page applied to ``timeline``; an error text, or None when done."""
    action = doc.get("type") == "control" and doc.get("action")
    try:
        if action == "play":
            timeline.play(now)
        elif action == "pause":
            timeline.pause(now)
        elif action == "seek":
            timeline.seek(doc.get("position_s"), now)
        elif action == "speed":
            timeline.set_speed(doc.get("speed"), now)
        else:
            return f"unknown control {doc!r}: expected type 'control' with action play, pause, seek or speed"
    except TimelineError as exc:
        return str(exc)
    return None


def _fail(msg: str) -> int:
    print(f"team-runtime monitor: {msg}", file=sys.stderr, flush=True)
    return 2


def main_recording(args: argparse.Namespace) -> int:
    """``--recording``: the page fed from a file through a timeline; no bus."""
    try:
        rec = Recording(args.recording)
    except RecordingError as exc:
        return _fail(str(exc))
    if not len(rec):
        return _fail(f"{args.recording}: the recording has no messages")
    try:
        pitch = load_pitch(args.pitch or rec.metadata.get("pitch") or DEFAULT_PITCH)
    except SpecError as exc:
        return _fail(str(exc))
    fields = sorted({k.split("/")[1] for k in rec.keys if k.startswith("rc/") and k.count("/") >= 2})
    state = MonitorState(rec.metadata.get("field") or (fields[0] if fields else "?"), pitch)
    state.recording = Path(args.recording).name
    timeline = Timeline(rec, state)
    stopping = threading.Event()

    def stop(_sig: int, _frame: Any) -> None:
        stopping.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, stop)
    try:
        asyncio.run(serve(stopping, state, args.http_port, args.rate_hz, timeline))
    except OSError as exc:  # the HTTP port is taken
        return _fail(f"cannot serve on {HTTP_HOST}:{args.http_port}: {exc}")
    return 0


def main(args: argparse.Namespace) -> int:
    if not args.rate_hz > 0:
        print(f"team-runtime monitor: --rate-hz must be > 0, got {args.rate_hz}", file=sys.stderr)
        return 2
    if not 0 <= args.http_port <= 65535:
        print(f"team-runtime monitor: --http-port must be 0..65535, got {args.http_port}", file=sys.stderr)
        return 2
    if args.recording is not None:
        return main_recording(args)
    try:
        pitch = load_pitch(args.pitch or DEFAULT_PITCH)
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
            asyncio.run(serve(node.stopping, state, args.http_port, args.rate_hz))
    except BusError as exc:
        print(f"team-runtime monitor: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the HTTP port is taken
        print(f"team-runtime monitor: cannot serve on {HTTP_HOST}:{args.http_port}: {exc}", file=sys.stderr)
        return 2
    return 0
