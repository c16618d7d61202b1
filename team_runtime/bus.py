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
import re
import logging
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol

from .options import port_number

log = logging.getLogger("team_runtime.bus")

DEFAULT_PORT = 7447  #: Zenoh's default TCP port (docs/design.md "Sessions and topology")
DEFAULT_HOST = "127.0.0.1"
CONNECT_TIMEOUT_S = 10.0  #: how long a client keeps trying to reach its router
CONNECT_ATTEMPT_S = 1.0  #: one attempt of zenoh's own; between attempts the process handles its signals
OPEN_POLL_S = 0.05  #: while Zenoh opens a session in its helper thread, the caller handles its signals this often, s

#: Zenoh's own threads (its ``ZENOH_RUNTIME`` variable, RON): every internal runtime (receive,
#: transmit, accept, network) handed over to the application runtime's one worker, so a process
#: runs one Zenoh worker thread instead of up to six.  A field server, its router and up to ten
#: agents share a few cores; with the fewer threads the lockstep 3 v 3 ran about 4 % and the 5 v 5
#: about 10 % faster, the realtime round trip unchanged (docs/benchmarks.md "Zenoh's threads").
#: A ``ZENOH_RUNTIME`` set by the user wins.
ZENOH_RUNTIME = "(rx: (handover: app), acc: (handover: app), tx: (handover: app), net: (handover: app))"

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
    #: authentication (see team_runtime.security): this session's own login ...
    user: str | None = None
    password: str | None = None
    #: ... and, on a router, every user it admits (a Zenoh dictionary file) and its access_control block (JSON)
    dictionary_file: str | None = None
    acl: str | None = None
    #: TLS: the certificate authority every side trusts; a router's own certificate and key
    tls_ca: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None

    def __post_init__(self) -> None:
        if self.mode not in ("router", "client", "peer"):
            raise BusError(f"bus mode {self.mode!r} is not router, client or peer")
        if self.mode == "client" and not self.connect and self.file is None:
            raise BusError("a client session needs at least one connect endpoint")
        for ep in (*self.listen, *self.connect):
            if "/" not in ep:
                raise BusError(f"endpoint {ep!r} is not of the form proto/host:port")

    @staticmethod
    def embedded_router(port: int = DEFAULT_PORT, host: str = DEFAULT_HOST, proto: str = "tcp") -> "BusConfig":
        """The field server's session: a router hosted in-process (``proto`` tcp or tls)."""
        return BusConfig(mode="router", listen=(f"{proto}/{host}:{port}",), connect=())

    @staticmethod
    def client_of(port: int = DEFAULT_PORT, host: str = DEFAULT_HOST, proto: str = "tcp") -> "BusConfig":
        """A client session to the router at ``host:port`` (``proto`` tcp or tls)."""
        return BusConfig(mode="client", connect=(f"{proto}/{host}:{port}",))

    @property
    def secured(self) -> bool:
        """Whether this session logs in or admits users."""
        return self.user is not None or self.dictionary_file is not None

    @staticmethod
    def from_file(path: str | Path) -> "BusConfig":
        """A Zenoh JSON5 config file, parsed now so that a broken one is named before anything starts."""
        p = Path(path)
        if not p.is_file():
            raise BusError(f"bus config file {p} does not exist")
        cfg = BusConfig(mode="peer", connect=(), file=str(p))
        cfg.to_zenoh()
        return cfg

    def to_zenoh(self) -> Any:
        import zenoh

        if self.file is not None:
            try:
                return self._secure(zenoh.Config.from_file(self.file))
            except BusError:
                raise
            except Exception as exc:
                raise BusError(f"bus config file {self.file}: {zenoh_reason(exc)}") from None
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps(self.mode))
        conf.insert_json5("scouting/multicast/enabled", json.dumps(self.multicast_scouting))
        if self.listen:
            conf.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        if self.connect:
            conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        if self.mode == "client":
            # keep retrying the router for a while instead of failing at once
            conf.insert_json5("connect/timeout_ms", json.dumps(int(CONNECT_ATTEMPT_S * 1000)))
        return self._secure(conf)

    def _secure(self, conf: Any) -> Any:
        """Add the login, the user dictionary, the access control and TLS to a Zenoh config."""
        items: list[tuple[str, Any]] = []
        if self.user is not None:
            items += [("transport/auth/usrpwd/user", self.user), ("transport/auth/usrpwd/password", self.password)]
        if self.dictionary_file is not None:
            items.append(("transport/auth/usrpwd/dictionary_file", self.dictionary_file))
        if self.acl is not None:
            items.append(("access_control", json.loads(self.acl)))
        if self.tls_ca is not None:
            items.append(("transport/link/tls/root_ca_certificate", self.tls_ca))
        if self.tls_cert is not None:
            items += [("transport/link/tls/listen_certificate", self.tls_cert), ("transport/link/tls/listen_private_key", self.tls_key)]
        for key, value in items:
            try:
                conf.insert_json5(key, json.dumps(value))
            except Exception as exc:
                raise BusError(f"cannot set {key} in the Zenoh config: {exc}") from None
        return conf


_RUST_WHERE = re.compile(r"\s+at\s+\S+\.rs:\d+\.?")


def zenoh_reason(exc: BaseException) -> str:
    """A Zenoh error as one readable line: whitespace collapsed, Rust source locations dropped."""
    text = _RUST_WHERE.sub("", str(exc))
    return " ".join(text.split()).rstrip(".") or type(exc).__name__


def free_port(host: str = DEFAULT_HOST) -> int:
    """A TCP port that is free on ``host`` right now (for tests and side-by-side runs)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def add_bus_arguments(parser: Any, *, default_mode: str = "client") -> None:
    """The bus options every process subcommand shares."""
    g = parser.add_argument_group("bus")
    g.add_argument("--port", type=port_number, default=DEFAULT_PORT, help=f"router TCP port on 127.0.0.1 (default {DEFAULT_PORT})")
    g.add_argument("--host", default=DEFAULT_HOST, help="router host (default 127.0.0.1)")
    g.add_argument("--bus-config", metavar="JSON5", default=None, help="a Zenoh JSON5 config file (see deploy/); overrides --port/--host")
    g.add_argument("--credentials", metavar="FILE", default=None,
                   help="Zenoh user:password file (mode 0600): a client logs in with its line; a hosted router admits every "
                        "user in it and enforces the team access-control list (see team_runtime/security.py)")
    g.add_argument("--user", default=None, help="the user of --credentials to log in as, when the file names several")
    g.add_argument("--tls", metavar="DIR", default=None,
                   help="use TLS: DIR holds ca.pem (and, for a hosted router, router.pem and router.key); see deploy/README.md")
    g.set_defaults(bus_mode=default_mode)


def config_from_args(args: Any, *, host_router: bool = False) -> BusConfig:
    """The session of a process from its bus options (``host_router``: it hosts the embedded router)."""
    tls = getattr(args, "tls", None)
    proto = "tls" if tls else "tcp"
    if getattr(args, "bus_config", None):
        base = BusConfig.from_file(args.bus_config)
        host_router = False  # the file decides the topology; the access control lives in its router
    elif host_router:
        base = BusConfig.embedded_router(args.port, args.host, proto)
    else:
        base = BusConfig.client_of(args.port, args.host, proto)
    return secure_config(base, credentials=getattr(args, "credentials", None), user=getattr(args, "user", None),
                         tls=tls, router=host_router, field=getattr(args, "field", None) or "*")


def secure_config(base: BusConfig, *, credentials: str | None, user: str | None = None, tls: str | None = None,
                  router: bool = False, field: str = "*", acl: bool = True) -> BusConfig:
    """``base`` with authentication, access control (``router`` and ``acl``: for ``field``) and TLS added."""
    from dataclasses import replace

    from . import security as S

    try:
        extra: dict[str, Any] = {}
        if tls:
            extra.update({f"tls_{k}": v for k, v in S.tls_files(tls, router=router).items()})
        if credentials:
            if router:
                users = S.read_credentials(credentials)
                extra["dictionary_file"] = str(Path(credentials).resolve())
                if acl:
                    extra["acl"] = json.dumps(S.acl_config(field, S.teams_of(users)))
                me = user or (S.ROUTER if S.ROUTER in users else None)
                if me is not None:  # the router's own login, towards other routers
                    extra["user"], extra["password"] = S.pick_user(credentials, me)
            else:
                extra["user"], extra["password"] = S.pick_user(credentials, user)
        elif user:
            raise S.CredentialsError("--user needs --credentials")
    except S.CredentialsError as exc:
        raise BusError(str(exc)) from None
    return replace(base, **extra)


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


def _reachable(endpoint: str, timeout: float = 1.0) -> bool:
    """Whether a TCP connection to a ``tcp/`` or ``tls/`` endpoint's address is accepted."""
    import socket

    addr = endpoint.split("/", 1)[1].split("#", 1)[0]
    host, _, port = addr.rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            return True
    except (OSError, ValueError):
        return False


def _open_error(config: BusConfig, exc: Exception) -> str:
    """One line saying why a session did not open: refused login, unreachable router, or Zenoh's reason."""
    where = ", ".join(config.listen or config.connect) or config.file
    first = zenoh_reason(exc)
    if config.mode == "client" and config.connect:
        up = [ep for ep in config.connect if _reachable(ep)]
        if up and config.user is not None:
            return f"the router at {up[0]} refused the login of user {config.user!r} (wrong user or password, or a TLS mismatch)"
        if up and config.connect[0].startswith("tls/"):
            return f"the router at {up[0]} refused the TLS session (wrong certificate authority or host name?): {first}"
        if up:
            return f"the router at {up[0]} did not admit this session (does it require --credentials?): {first}"
        return f"no Zenoh router reachable at {where}"
    return f"cannot open a Zenoh {config.mode} session ({where}): {first}"


def _open_session(zenoh: Any, conf: Any) -> Any:
    """``zenoh.open(conf)`` in a helper thread while this one waits in Python, so that a signal (SIGTERM,
    Ctrl-C) that comes while Zenoh opens is handled at once: Zenoh's own open blocks in native code, where
    the interpreter cannot run a signal handler, for as long as the router takes to admit the session.
    A session that opens after its caller gave up is closed."""
    box: dict[str, Any] = {}
    lock = threading.Lock()
    done = threading.Event()

    def run() -> None:
        try:
            session = zenoh.open(conf)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller, which raises it
            with lock:
                box["error"] = exc
        else:
            with lock:
                if box.get("abandoned"):
                    session.close()
                else:
                    box["session"] = session
        done.set()

    threading.Thread(target=run, name="zenoh-open", daemon=True).start()
    try:
        while not done.wait(OPEN_POLL_S):
            pass
    except BaseException:
        with lock:
            box["abandoned"] = True
            late = box.pop("session", None)
        if late is not None:
            late.close()
        raise
    if "error" in box:
        raise box["error"]
    return box["session"]


class ZenohBus:
    """A :class:`Bus` on a real Zenoh session."""

    def __init__(self, config: BusConfig):
        # read by Zenoh when the process's first Zenoh session starts its runtime: before zenoh.open
        os.environ.setdefault("ZENOH_RUNTIME", ZENOH_RUNTIME)
        import zenoh

        self._zenoh = zenoh
        self.config = config
        self._handles: list[_Handle] = []
        self._lock = threading.Lock()
        self._closed = False
        conf = config.to_zenoh()  # a broken config file is an error now, not retried
        deadline = time.monotonic() + CONNECT_TIMEOUT_S
        while True:
            try:
                self._session = _open_session(zenoh, conf)
                break
            except Exception as exc:
                # a router still starting and a refused login look alike (a time-out): retry until the
                # deadline; a router session of our own fails at once (its port is taken)
                if time.monotonic() > deadline or config.mode == "router":
                    raise BusError(_open_error(config, exc)) from None
                time.sleep(0.2)  # signals (SIGTERM, Ctrl-C) are handled here, between attempts
                conf = config.to_zenoh()  # zenoh.open consumes its config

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
        # A concrete queryable replies on its own key: replies to a wildcard query
        # (rc/<field>/info/**) then differ by key and are not consolidated into one.
        own = keyexpr if "*" not in keyexpr else None

        def on_query(query: Any) -> None:
            key = str(query.key_expr)
            payload = query.payload.to_bytes() if query.payload is not None else None
            try:
                reply = handler(key, payload)
            except Exception as exc:
                log.warning("query %s failed: %s", key, exc)
                query.reply_err(json.dumps({"error": str(exc)}).encode())
                return
            query.reply(own or key, reply)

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
                out.append((expr if "*" not in expr else key, h(key, payload)))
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
