"""The message bus: a small protocol with a Zenoh and an in-process implementation.

Processes talk only through :class:`Bus`.  :class:`ZenohBus` is the real one
(Eclipse Zenoh 1.x); :class:`FakeBus` on a shared :class:`FakeNetwork` is an
in-process stand-in for unit tests (like dora-rs's mock node): it delivers
synchronously, records everything published and lets a test inject scripted
inputs.

Topology is a :class:`BusConfig`:

* the embedded default: the field server's own session is a Zenoh *router*
  listening on ``tcp/127.0.0.1:7447``; every other process opens a *client*
  session to it; multicast scouting is off;
* any other topology comes from a Zenoh JSON5 config file (see ``deploy/``):
  ``BusConfig.from_file(path)``.

Callbacks run on Zenoh's threads; a node that wants its messages on its own
thread subscribes with a queue (see :mod:`team_runtime.node`).
"""

from __future__ import annotations

import json
import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol

log = logging.getLogger("team_runtime.bus")

DEFAULT_PORT = 7447  #: Zenoh's default TCP port (docs/design.md "Sessions and topology")
DEFAULT_HOST = "127.0.0.1"
CONNECT_TIMEOUT_S = 10.0  #: how long a client keeps trying to reach its router

SampleCallback = Callable[[str, bytes], None]
QueryHandler = Callable[[str, "bytes | None"], bytes]
LivelinessCallback = Callable[[str, bool], None]


class BusError(RuntimeError):
    """The bus could not be opened or used (wrong config, router unreachable...)."""


class Closable(Protocol):
    def close(self) -> None: ...


class Publisher(Protocol):
    def put(self, payload: bytes, attachment: bytes | None = None) -> None: ...


class Bus(Protocol):
    """What a node may do on the bus."""

    def publisher(self, key: str, *, reliable: bool) -> Publisher:
        """A publisher for one key; ``reliable`` selects congestion control BLOCK (else DROP)."""

    def subscribe(self, keyexpr: str, callback: SampleCallback, *, with_attachment: bool = False) -> Closable:
        """Call ``callback(key, payload)`` for every sample matching ``keyexpr``.

        ``with_attachment``: ``callback(key, payload, attachment)``, the sample's
        attachment as bytes or None (a signature, see :mod:`team_runtime.signing`).
        """

    def queryable(self, keyexpr: str, handler: QueryHandler) -> Closable:
        """Answer queries on ``keyexpr``: ``handler(key, payload) -> reply bytes``."""

    def query(self, selector: str, payload: bytes | None = None, timeout: float = 2.0) -> list[tuple[str, bytes]]:
        """Ask the queryables matching ``selector``; return (key, reply) pairs."""

    def declare_token(self, key: str) -> Closable:
        """Declare a liveliness token that disappears when closed or when the process dies."""

    def watch_liveliness(self, keyexpr: str, callback: LivelinessCallback) -> Closable:
        """Call ``callback(key, alive)`` for tokens present now and appearing/disappearing later."""

    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""


# ---------------------------------------------------------------- config


@dataclass(frozen=True)
class BusConfig:
    """How to open a session.

    ``mode`` is ``router``, ``client`` or ``peer``; ``listen`` and ``connect``
    are Zenoh endpoints (``tcp/127.0.0.1:7447``).  ``file`` overrides all of
    it with a Zenoh JSON5 config file.
    """

    mode: str = "client"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = (f"tcp/{DEFAULT_HOST}:{DEFAULT_PORT}",)
    multicast_scouting: bool = False
    file: str | None = None

    def __post_init__(self) -> None:
        if self.mode not in ("router", "client", "peer"):
            raise BusError(f"bus mode {self.mode!r} is not router, client or peer")
        if self.mode == "client" and not self.connect and self.file is None:
            raise BusError("a client session needs at least one connect endpoint")
        for ep in (*self.listen, *self.connect):
            if "/" not in ep:
                raise BusError(f"endpoint {ep!r} is not of the form proto/host:port")

    @staticmethod
    def embedded_router(port: int = DEFAULT_PORT, host: str = DEFAULT_HOST) -> "BusConfig":
        """The field server's session: a router hosted in-process."""
        return BusConfig(mode="router", listen=(f"tcp/{host}:{port}",), connect=())

    @staticmethod
    def client_of(port: int = DEFAULT_PORT, host: str = DEFAULT_HOST) -> "BusConfig":
        """A client session to the router at ``host:port``."""
        return BusConfig(mode="client", connect=(f"tcp/{host}:{port}",))

    @staticmethod
    def from_file(path: str | Path) -> "BusConfig":
        p = Path(path)
        if not p.is_file():
            raise BusError(f"bus config file {p} does not exist")
        return BusConfig(mode="peer", connect=(), file=str(p))

    def to_zenoh(self) -> Any:
        import zenoh

        if self.file is not None:
            try:
                return zenoh.Config.from_file(self.file)
            except Exception as exc:
                raise BusError(f"bus config file {self.file}: {exc}") from None
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps(self.mode))
        conf.insert_json5("scouting/multicast/enabled", json.dumps(self.multicast_scouting))
        if self.listen:
            conf.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        if self.connect:
            conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        if self.mode == "client":
            # keep retrying the router for a while instead of failing at once
            conf.insert_json5("connect/timeout_ms", json.dumps(int(CONNECT_TIMEOUT_S * 1000)))
        return conf


def free_port(host: str = DEFAULT_HOST) -> int:
    """A TCP port that is free on ``host`` right now (for tests and side-by-side runs)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def add_bus_arguments(parser: Any, *, default_mode: str = "client") -> None:
    """The bus options every process subcommand shares."""
    g = parser.add_argument_group("bus")
    g.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"router TCP port on 127.0.0.1 (default {DEFAULT_PORT})")
    g.add_argument("--host", default=DEFAULT_HOST, help="router host (default 127.0.0.1)")
    g.add_argument("--bus-config", metavar="JSON5", default=None, help="a Zenoh JSON5 config file (see deploy/); overrides --port/--host")
    g.set_defaults(bus_mode=default_mode)


def config_from_args(args: Any, *, host_router: bool = False) -> BusConfig:
    if getattr(args, "bus_config", None):
        return BusConfig.from_file(args.bus_config)
    if host_router:
        return BusConfig.embedded_router(args.port, args.host)
    return BusConfig.client_of(args.port, args.host)


# ---------------------------------------------------------------- zenoh


class _ZPublisher:
    __slots__ = ("_pub",)

    def __init__(self, pub: Any):
        self._pub = pub

    def put(self, payload: bytes, attachment: bytes | None = None) -> None:
        if attachment is None:
            self._pub.put(payload)
        else:
            self._pub.put(payload, attachment=attachment)


class _Handle:
    """Wraps a Zenoh entity so that close() undeclares it once."""

    def __init__(self, owner: "ZenohBus", entity: Any):
        self._owner, self._entity = owner, entity

    def close(self) -> None:
        ent, self._entity = self._entity, None
        if ent is not None:
            self._owner._forget(self)
            try:
                ent.undeclare()
            except Exception:  # session already closed
                pass


class ZenohBus:
    """A :class:`Bus` on a real Zenoh session."""

    def __init__(self, config: BusConfig):
        import zenoh

        self._zenoh = zenoh
        self.config = config
        self._handles: list[_Handle] = []
        self._lock = threading.Lock()
        self._closed = False
        deadline = time.monotonic() + CONNECT_TIMEOUT_S
        while True:
            try:
                self._session = zenoh.open(config.to_zenoh())
                break
            except Exception as exc:
                if time.monotonic() > deadline or config.mode == "router":
                    where = ", ".join(config.listen or config.connect) or config.file
                    raise BusError(f"cannot open a Zenoh {config.mode} session ({where}): {exc}") from None
                time.sleep(0.2)

    def _keep(self, entity: Any) -> _Handle:
        h = _Handle(self, entity)
        with self._lock:
            self._handles.append(h)
        return h

    def _forget(self, h: _Handle) -> None:
        with self._lock:
            if h in self._handles:
                self._handles.remove(h)

    def publisher(self, key: str, *, reliable: bool) -> Publisher:
        z = self._zenoh
        cc = z.CongestionControl.BLOCK if reliable else z.CongestionControl.DROP
        pub = self._session.declare_publisher(key, congestion_control=cc)
        self._keep(pub)
        return _ZPublisher(pub)

    def subscribe(self, keyexpr: str, callback: SampleCallback, *, with_attachment: bool = False) -> Closable:
        def on_sample(sample: Any) -> None:
            try:
                if with_attachment:
                    att = sample.attachment
                    callback(str(sample.key_expr), sample.payload.to_bytes(), None if att is None else att.to_bytes())
                    return
                callback(str(sample.key_expr), sample.payload.to_bytes())
            except Exception:  # a callback must never kill Zenoh's thread
                log.exception("subscriber callback for %s failed", keyexpr)

        return self._keep(self._session.declare_subscriber(keyexpr, on_sample))

    def queryable(self, keyexpr: str, handler: QueryHandler) -> Closable:
        def on_query(query: Any) -> None:
            key = str(query.key_expr)
            payload = query.payload.to_bytes() if query.payload is not None else None
            try:
                reply = handler(key, payload)
            except Exception as exc:
                log.warning("query %s failed: %s", key, exc)
                query.reply_err(json.dumps({"error": str(exc)}).encode())
                return
            query.reply(key, reply)

        return self._keep(self._session.declare_queryable(keyexpr, on_query))

    def query(self, selector: str, payload: bytes | None = None, timeout: float = 2.0) -> list[tuple[str, bytes]]:
        out = []
        for reply in self._session.get(selector, payload=payload, timeout=timeout):
            if reply.ok is not None:
                out.append((str(reply.ok.key_expr), reply.ok.payload.to_bytes()))
            else:
                out.append(("error", reply.err.payload.to_bytes()))
        return out

    def declare_token(self, key: str) -> Closable:
        return self._keep(self._session.liveliness().declare_token(key))

    def watch_liveliness(self, keyexpr: str, callback: LivelinessCallback) -> Closable:
        put = self._zenoh.SampleKind.PUT

        def on_sample(sample: Any) -> None:
            try:
                callback(str(sample.key_expr), sample.kind == put)
            except Exception:
                log.exception("liveliness callback for %s failed", keyexpr)

        sub = self._session.liveliness().declare_subscriber(keyexpr, on_sample, history=True)
        return self._keep(sub)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for h in list(self._handles):
            h.close()
        try:
            self._session.close()
        except Exception:
            pass


# ---------------------------------------------------------------- fake


def keyexpr_matches(expr: str, key: str) -> bool:
    """Whether concrete ``key`` matches ``expr`` with Zenoh's ``*`` and ``**`` wildcards."""
    return _match(expr.split("/"), key.split("/"))


def _match(e: list[str], k: list[str]) -> bool:
    if not e:
        return not k
    if e[0] == "**":
        return any(_match(e[1:], k[i:]) for i in range(len(k) + 1))
    if not k:
        return False
    if e[0] == "*" or e[0] == k[0]:
        return _match(e[1:], k[1:])
    return False


@dataclass
class FakeNetwork:
    """The shared medium of several :class:`FakeBus` instances in one process."""

    subscribers: list[tuple[str, SampleCallback, "FakeBus"]] = field(default_factory=list)
    queryables: list[tuple[str, QueryHandler]] = field(default_factory=list)
    tokens: dict[str, int] = field(default_factory=dict)
    watchers: list[tuple[str, LivelinessCallback]] = field(default_factory=list)
    lock: threading.RLock = field(default_factory=threading.RLock)

    def deliver(self, key: str, payload: bytes, attachment: bytes | None = None) -> None:
        with self.lock:
            subs = [cb for expr, cb, _ in self.subscribers if keyexpr_matches(expr, key)]
        for cb in subs:
            _call(cb, key, payload, attachment)

    def _set_alive(self, key: str, alive: bool) -> None:
        with self.lock:
            watchers = [cb for expr, cb in self.watchers if keyexpr_matches(expr, key)]
        for cb in watchers:
            cb(key, alive)


class _WithAttachment:
    """A fake subscriber callback that wants the attachment too."""

    __slots__ = ("cb",)

    def __init__(self, cb: Callable[..., None]):
        self.cb = cb


def _call(cb: Any, key: str, payload: bytes, attachment: bytes | None) -> None:
    if isinstance(cb, _WithAttachment):
        cb.cb(key, payload, attachment)
    else:
        cb(key, payload)


class _FakeHandle:
    def __init__(self, on_close: Callable[[], None]):
        self._on_close: Callable[[], None] | None = on_close

    def close(self) -> None:
        f, self._on_close = self._on_close, None
        if f is not None:
            f()


class _FakePublisher:
    def __init__(self, bus: "FakeBus", key: str, reliable: bool):
        self.bus, self.key, self.reliable = bus, key, reliable

    def put(self, payload: bytes, attachment: bytes | None = None) -> None:
        self.bus._publish(self.key, payload, self.reliable, attachment)


class FakeBus:
    """In-process :class:`Bus`: synchronous delivery, a record of what was published.

    ``published`` lists ``(key, payload)`` in order; ``inject(key, payload)``
    plays a scripted input to this bus's subscribers as if another process had
    published it.
    """

    def __init__(self, network: FakeNetwork | None = None):
        self.network = network or FakeNetwork()
        self.published: list[tuple[str, bytes]] = []
        self.reliability: dict[str, bool] = {}
        self._handles: list[_FakeHandle] = []
        self.closed = False

    def _check_open(self) -> None:
        if self.closed:
            raise BusError("bus is closed")

    def _publish(self, key: str, payload: bytes, reliable: bool, attachment: bytes | None = None) -> None:
        self._check_open()
        if not isinstance(payload, (bytes, bytearray)):
            raise TypeError(f"payload for {key} must be bytes, got {type(payload).__name__}")
        self.published.append((key, bytes(payload)))
        self.reliability[key] = reliable
        self.network.deliver(key, bytes(payload), attachment)

    def published_on(self, expr: str) -> list[bytes]:
        return [p for k, p in self.published if keyexpr_matches(expr, k)]

    def inject(self, key: str, payload: bytes, attachment: bytes | None = None) -> None:
        with self.network.lock:
            subs = [cb for expr, cb, owner in self.network.subscribers if owner is self and keyexpr_matches(expr, key)]
        for cb in subs:
            _call(cb, key, payload, attachment)

    def publisher(self, key: str, *, reliable: bool) -> Publisher:
        self._check_open()
        return _FakePublisher(self, key, reliable)

    def _handle(self, on_close: Callable[[], None]) -> _FakeHandle:
        h = _FakeHandle(on_close)
        self._handles.append(h)
        return h

    def subscribe(self, keyexpr: str, callback: SampleCallback, *, with_attachment: bool = False) -> Closable:
        self._check_open()
        entry = (keyexpr, _WithAttachment(callback) if with_attachment else callback, self)
        with self.network.lock:
            self.network.subscribers.append(entry)
        return self._handle(lambda: self.network.subscribers.remove(entry))

    def queryable(self, keyexpr: str, handler: QueryHandler) -> Closable:
        self._check_open()
        entry = (keyexpr, handler)
        with self.network.lock:
            self.network.queryables.append(entry)
        return self._handle(lambda: self.network.queryables.remove(entry))

    def query(self, selector: str, payload: bytes | None = None, timeout: float = 2.0) -> list[tuple[str, bytes]]:
        self._check_open()
        key = selector.split("?", 1)[0]
        with self.network.lock:
            handlers = [(e, h) for e, h in self.network.queryables if keyexpr_matches(e, key) or keyexpr_matches(key, e)]
        out = []
        for expr, h in handlers:
            try:
                out.append((key, h(key, payload)))
            except Exception as exc:
                out.append(("error", json.dumps({"error": str(exc)}).encode()))
        return out

    def declare_token(self, key: str) -> Closable:
        self._check_open()
        net = self.network
        with net.lock:
            net.tokens[key] = net.tokens.get(key, 0) + 1
        net._set_alive(key, True)

        def drop() -> None:
            with net.lock:
                net.tokens[key] -= 1
                gone = net.tokens[key] == 0
                if gone:
                    del net.tokens[key]
            if gone:
                net._set_alive(key, False)

        return self._handle(drop)

    def watch_liveliness(self, keyexpr: str, callback: LivelinessCallback) -> Closable:
        self._check_open()
        entry = (keyexpr, callback)
        with self.network.lock:
            self.network.watchers.append(entry)
            present = [k for k in self.network.tokens if keyexpr_matches(keyexpr, k)]
        for k in present:
            callback(k, True)
        return self._handle(lambda: self.network.watchers.remove(entry))

    def close(self) -> None:
        if self.closed:
            return
        for h in reversed(self._handles):
            h.close()
        self.closed = True
