"""The process-level node base: bus, liveliness, signals, logging, an inbox.

Every process (field server, agent, router, ping, recorder) is a :class:`Node`::

    with Node("agent", field="demo", role="agent", ids=("blue", "1"), bus_config=cfg) as node:
        node.subscribe_inbox(node.keys.perception("blue", 1))
        node.announce()                      # liveliness token after the subscriptions
        while not node.stopping.is_set():
            item = node.next(timeout=0.1)    # (key, payload) or None
            ...

* ``bus_config`` with mode ``router`` hosts the Zenoh router in this process's
  own session (the embedded default of the field server; ``--host-router``
  lets two plain nodes talk without one);
* SIGINT and SIGTERM set :attr:`Node.stopping`; leaving the ``with`` block
  (normally, by exception or by signal) undeclares the token and closes the
  session, because zenoh-python can hang at exit otherwise;
* :meth:`announce` also answers queries on ``rc/<field>/info/<role>/<ids...>``
  with the node's JSON info (role, ids, pid, host, uptime and whatever the
  process keeps in :attr:`Node.info`: model, mode, last tick seen), which
  ``team-runtime status`` shows next to the liveliness tokens;
* :meth:`Node.decode` turns a payload into a message or ``None``, logging the
  :class:`~team_runtime.codec.DecodeError` and counting it per key, so that a
  malformed message never stops the process.
"""

from __future__ import annotations

import json
import logging
import os
import queue
import signal
import socket
import threading
import time
from collections import Counter
from typing import Any, Callable

from . import codec
from .bus import Bus, BusConfig, Closable, ZenohBus
from .keys import Keys

LOG_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"
FIELD_WAIT_WARN_S = 3.0  #: wall seconds without a word from the field server before a node says so
FIELD_WAIT_REPEAT_S = 10.0  #: wall seconds between two such warnings while it keeps waiting


def setup_logging(level: str = "INFO") -> None:
    """Configure the standard ``logging`` module once per process."""
    logging.basicConfig(level=getattr(logging, str(level).upper(), logging.INFO), format=LOG_FORMAT)


class Node:
    """A process's connection to the team: see the module docstring."""

    def __init__(
        self,
        name: str,
        *,
        field: str,
        role: str,
        ids: tuple[str, ...] = (),
        bus_config: BusConfig | None = None,
        bus: Bus | None = None,
        install_signals: bool = True,
        inbox_size: int = 0,
    ):
        self.name = name
        self.keys = Keys(field)
        self.role = role
        self.ids = tuple(str(i) for i in ids)
        self.log = logging.getLogger(f"team_runtime.{name}")
        self.stopping = threading.Event()
        self.rejected: Counter = Counter()  #: malformed messages per key
        self.unsigned: Counter = Counter()  #: samples dropped for a missing or wrong signature, per key (team_runtime.signing)
        self.inbox: queue.Queue = queue.Queue(maxsize=inbox_size)
        self._bus_config = bus_config or BusConfig.client_of()
        self._bus = bus
        self._own_bus = bus is None
        self._token: Closable | None = None
        self._info_q: Closable | None = None
        #: what ``team-runtime status`` shows about this node besides pid/host/uptime (model, mode, tick...)
        self.info: dict[str, Any] = {}
        self._started = time.time()
        self._install_signals = install_signals
        self._old_handlers: dict[int, Any] = {}
        self._closed = False

    # lifecycle ------------------------------------------------------------

    def open(self) -> "Node":
        if self._bus is None:  # while connecting, a signal ends the command (team_runtime.apps.cli) at once
            self._bus = ZenohBus(self._bus_config)
        if self._install_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old_handlers[sig] = signal.signal(sig, self._on_signal)
        self.log.debug("bus open (%s)", self._bus_config.mode if self._own_bus else "given")
        return self

    def _on_signal(self, signum: int, _frame: Any) -> None:
        self.log.info("%s received, stopping", signal.Signals(signum).name)
        self.stopping.set()

    def announce(self) -> None:
        """Declare this node's liveliness token ``rc/<field>/alive/<role>/<ids...>``."""
        if self._token is None:
            self._info_q = self.bus.queryable(self.keys.info(self.role, *self.ids), self._q_info)
            self._token = self.bus.declare_token(self.keys.alive(self.role, *self.ids))

    def expect_field(self, first_s: float = FIELD_WAIT_WARN_S, every_s: float = FIELD_WAIT_REPEAT_S) -> "FieldWatch":
        """Warn (and keep waiting) while nothing was heard from this node's field server; see :class:`FieldWatch`."""
        return FieldWatch(self, first_s, every_s).start()

    def describe(self) -> dict[str, Any]:
        """This node's info as ``team-runtime status`` shows it."""
        now = time.time()
        return {
            "field": self.keys.field, "role": self.role, "ids": list(self.ids), "name": self.name, "pid": os.getpid(),
            "host": socket.gethostname(), "started": self._started, "uptime_s": now - self._started,
            **dict(self.info),
        }

    def _q_info(self, key: str, payload: bytes | None) -> bytes:  # Zenoh thread
        return json.dumps(self.describe(), default=str).encode()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._token is not None:
            self._token.close()
            self._token = None
        if self._info_q is not None:
            self._info_q.close()
            self._info_q = None
        if self._own_bus and self._bus is not None:
            self._bus.close()
        for sig, old in self._old_handlers.items():
            try:
                signal.signal(sig, old)
            except (ValueError, TypeError):
                pass
        self.log.debug("closed")

    def __enter__(self) -> "Node":
        return self.open()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @property
    def bus(self) -> Bus:
        if self._bus is None:
            raise RuntimeError(f"node {self.name} is not open")
        return self._bus

    # messages -------------------------------------------------------------

    def subscribe_inbox(self, keyexpr: str, signer: Any = None) -> Closable:
        """Queue every sample on ``keyexpr`` as ``(key, payload)`` for :meth:`next`.

        With a :class:`~team_runtime.signing.Signer`, a sample whose attachment
        is not its signature is dropped and counted in :attr:`unsigned` instead.
        """
        put = self.inbox.put
        if signer is None:
            def cb(key: str, payload: bytes) -> None:
                put((key, payload))

            return self.bus.subscribe(keyexpr, cb)

        def checked(key: str, payload: bytes, attachment: bytes | None) -> None:
            if signer.check(key, payload, attachment):
                put((key, payload))
                return
            self.unsigned[key] += 1
            n = self.unsigned[key]
            if n <= 5 or n % 100 == 0:
                self.log.warning("dropped a sample on %s without a valid signature (%d so far)", key, n)

        return self.bus.subscribe(keyexpr, checked, with_attachment=True)

    def next(self, timeout: float | None = None) -> tuple[str, bytes] | None:
        """The next inbox item, or ``None`` after ``timeout`` seconds."""
        try:
            return self.inbox.get(timeout=timeout) if timeout != 0 else self.inbox.get_nowait()
        except queue.Empty:
            return None

    def drain(self) -> list[tuple[str, bytes]]:
        """Everything queued right now, oldest first."""
        out = []
        while True:
            try:
                out.append(self.inbox.get_nowait())
            except queue.Empty:
                return out

    def decode(self, key: str, payload: bytes, expect: type) -> Any | None:
        """Decode and validate, or log, count and return ``None``."""
        try:
            return codec.decode(payload, expect)
        except codec.DecodeError as exc:
            self.rejected[key] += 1
            n = self.rejected[key]
            if n <= 5 or n % 100 == 0:  # do not flood the log with one bad sender
                self.log.warning("rejected message on %s (%d so far): %s", key, n, exc)
            return None

    def wait_until(self, predicate: Callable[[], bool], timeout: float, poll: float = 0.01) -> bool:
        """Poll ``predicate`` until true, the timeout, or a stop signal."""
        import time

        deadline = time.monotonic() + timeout
        while not predicate():
            if self.stopping.is_set() or time.monotonic() > deadline:
                return False
            time.sleep(poll)
        return True


class FieldWatch:
    """Says so while a node hears nothing from its field server, naming the field, the router and the fields there.

    The node calls :meth:`seen` when the first message of its field arrives
    (a clock, a perception, a truth); until then a warning is logged after
    ``first_s`` and every ``every_s`` wall seconds, and the node keeps waiting.
    The fields the router knows come from the field servers' liveliness
    tokens (an access-control list may hide other fields: then none are named).
    """

    def __init__(self, node: Node, first_s: float, every_s: float):
        self.node, self.first_s, self.every_s = node, first_s, every_s
        self._seen = threading.Event()
        self._fields: set[str] = set()
        self._lock = threading.Lock()
        self._handle: Closable | None = None
        self.warnings = 0

    def start(self) -> "FieldWatch":
        from .keys import every_field_server_alive, parse

        def on_alive(key: str, alive: bool) -> None:  # Zenoh thread
            try:
                field = parse(key).field
            except ValueError:
                return
            with self._lock:
                (self._fields.add if alive else self._fields.discard)(field)

        try:
            self._handle = self.node.bus.watch_liveliness(every_field_server_alive(), on_alive)
        except Exception:  # a router that refuses the watch (access control) only costs the list of fields
            self._handle = None
        threading.Thread(target=self._run, name="field-watch", daemon=True).start()
        return self

    def seen(self) -> None:
        self._seen.set()

    @property
    def fields(self) -> list[str]:
        with self._lock:
            return sorted(self._fields)

    def _run(self) -> None:
        wait = self.first_s
        waited = 0.0
        while not self._seen.wait(wait) and not self.node.stopping.is_set():
            waited += wait
            cfg = self.node._bus_config
            where = ", ".join(cfg.connect or cfg.listen) or (cfg.file or "?")
            others = [f for f in self.fields if f != self.node.keys.field]
            self.node.log.warning("no word from field server %r after %.0f s (router %s); field servers there: %s; still waiting",
                                  self.node.keys.field, waited, where, ", ".join(repr(f) for f in others) or "none seen")
            self.warnings += 1
            wait = self.every_s
        if self._handle is not None:
            try:
                self._handle.close()
            except Exception:
                pass
