"""The casebase store: SQLite in WAL mode, one transaction per retained case.

The issue's requirements and how they are met:

* **durability** — every :meth:`CaseStore.add` is its own ``BEGIN IMMEDIATE
  ... COMMIT`` in WAL mode with ``synchronous = FULL`` (``cbr.toml``
  ``[store]``): once ``add`` has returned, the case survives a killed process
  (and, with FULL, an OS crash or power loss).  A case whose transaction had
  not committed is absent, never half-written.
* **schema version** — ``PRAGMA application_id`` marks the file as ours
  (``0x43425231``, "CBR1"), ``PRAGMA user_version`` holds
  :data:`SCHEMA_VERSION`, and the ``meta`` table repeats both in words.
* **corrupt or foreign files** raise :class:`StoreError` naming the path and
  what is wrong (not SQLite, another application's SQLite, a newer schema,
  failed integrity check) — never a silent empty casebase.  A missing or
  zero-byte file is a new casebase (unless ``create=False``).
* **self-describing** — each behaviour's layout and discretization tables are
  stored with it (table ``behaviours``), so a casebase keeps its meaning when
  the shipped configuration changes.
* **export** — :meth:`CaseStore.export_csv` (one behaviour, one row per case,
  one column per feature) and :meth:`CaseStore.export_json` (everything).

Tables::

    meta(key TEXT PRIMARY KEY, value TEXT)
    behaviours(name TEXT PRIMARY KEY, layout TEXT, discretization TEXT)   -- JSON
    cases(id INTEGER PRIMARY KEY AUTOINCREMENT, behaviour TEXT, instance TEXT,
          solution TEXT, efficiency REAL, provenance TEXT, timestamp REAL)

``AUTOINCREMENT`` keeps case ids unique for the file's lifetime: a deleted
id is never reused.

The revision log (learning by own experience, :mod:`robot_agent.experience`:
a case forgotten because the robot collided soon after retrieving it) lives
in a table created with its first entry, so files without it stay valid::

    revisions(seq INTEGER PRIMARY KEY AUTOINCREMENT, case_id INTEGER, behaviour TEXT,
              action TEXT, reason TEXT, sim_time REAL, detail TEXT)   -- detail: JSON

:meth:`CaseStore.forget` deletes the case and writes its entry (with the
case itself in ``detail``) in one transaction.
"""

from __future__ import annotations

import csv
import json
import os
import sqlite3
import threading
from pathlib import Path
from typing import IO, Any, Iterable, Iterator

from .case import Case, CaseError
from .config import CbrConfig, default_config
from .discretize import Discretizer
from .layout import BehaviourLayout

SCHEMA_VERSION = 1  #: bump with a migration when the tables change
APPLICATION_ID = 0x43425231  #: "CBR1" in PRAGMA application_id
FORMAT = "robot_agent.cbr casebase"
_SQLITE_MAGIC = b"SQLite format 3\x00"

_REVISIONS = """CREATE TABLE IF NOT EXISTS revisions(
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    case_id INTEGER NOT NULL,
    behaviour TEXT NOT NULL,
    action TEXT NOT NULL,
    reason TEXT NOT NULL,
    sim_time REAL,
    detail TEXT NOT NULL
)"""

_SCHEMA = """
CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE behaviours(name TEXT PRIMARY KEY, layout TEXT NOT NULL, discretization TEXT);
CREATE TABLE cases(
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    behaviour TEXT NOT NULL REFERENCES behaviours(name),
    instance TEXT NOT NULL,
    solution TEXT NOT NULL,
    efficiency REAL,
    provenance TEXT NOT NULL CHECK (provenance IN ('demonstration', 'own_experience', 'manual')),
    timestamp REAL NOT NULL
);
CREATE INDEX cases_behaviour ON cases(behaviour, id);
"""


class StoreError(RuntimeError):
    """A casebase file that cannot be used; the message names the path."""


def _layout_key(d: dict[str, Any]) -> dict[str, Any]:
    d = dict(d)
    d.pop("description", None)
    return d


class _Connection:
    """The process's one SQLite connection to one casebase file (see :class:`CaseStore`)."""

    __slots__ = ("db", "pid", "refs", "lock")

    def __init__(self, db: sqlite3.Connection):
        self.db = db
        self.pid = os.getpid()
        self.refs = 0
        self.lock = threading.RLock()  #: serialises transactions of the stores sharing the connection


_OPEN: dict[str, _Connection] = {}  #: resolved path -> the process's connection to it
_OPEN_LOCK = threading.Lock()


def open_connections() -> dict[str, int]:
    """Resolved path -> number of :class:`CaseStore` objects sharing this process's connection to it."""
    with _OPEN_LOCK:
        return {k: c.refs for k, c in _OPEN.items() if c.pid == os.getpid()}


class CaseStore:
    """A SQLite casebase file (see the module docstring).

    **One connection per file per process.**  Every ``CaseStore`` on the same
    file (by resolved path) in one process shares one SQLite connection,
    reference-counted: :meth:`close` closes the connection when the last
    store on it closes.  The file is never touched with plain file I/O: its
    header is checked through SQLite.  (Opening and closing a database file
    with plain I/O drops the process's POSIX locks on it; another process
    then believes it holds the last connection, checkpoints and deletes the
    WAL file still being written into, and committed cases are lost at the
    next kill.)  A connection inherited over ``fork`` is never used or
    closed by the child; the child opens its own.  The first store to open a
    file sets the connection's ``busy_timeout`` and ``synchronous``.
    """

    def __init__(self, path: str | Path, *, config: CbrConfig | None = None, create: bool = True):
        self.path = Path(path)
        self._db = None
        cfg = (config or default_config()).store
        if self.path.exists() and not self.path.is_file():
            raise StoreError(f"{self.path}: is not a file")
        key = str(self.path.resolve())
        with _OPEN_LOCK:
            conn = _OPEN.get(key)
            if conn is not None and conn.pid != os.getpid():
                del _OPEN[key]  # inherited over fork: the parent's, never touched here
                conn = None
            if conn is None:
                conn = _Connection(self._connect(cfg, create))
                _OPEN[key] = conn
            conn.refs += 1
        self._key, self._conn, self._db = key, conn, conn.db

    def _connect(self, cfg, create: bool) -> sqlite3.Connection:
        """Open and check (or create) the file: the first connection to it in this process."""
        exists = self.path.is_file() and self.path.stat().st_size > 0
        if not exists and not create:
            raise StoreError(f"{self.path}: no casebase file there")
        try:
            db = sqlite3.connect(str(self.path), isolation_level=None, check_same_thread=False)
        except sqlite3.Error as exc:
            raise StoreError(f"{self.path}: cannot open: {exc}") from None
        self._db = db
        try:
            db.execute(f"PRAGMA busy_timeout = {int(cfg.busy_timeout_ms)}")
            if exists:
                try:  # the header check, through SQLite: a file that is not SQLite fails its first read
                    db.execute("PRAGMA schema_version").fetchone()
                except sqlite3.DatabaseError:
                    raise StoreError(f"{self.path}: not a casebase (not an SQLite file; corrupt or foreign)") from None
                if create and self._blank():
                    self._create()  # a creation killed before its commit leaves an SQLite file with nothing in it
                else:
                    self._validate()
            else:
                self._create()
            mode = db.execute("PRAGMA journal_mode = WAL").fetchone()[0]
            if str(mode).lower() != "wal":
                raise StoreError(f"{self.path}: cannot switch to WAL mode (got {mode})")
            db.execute(f"PRAGMA synchronous = {cfg.synchronous}")
            db.execute("PRAGMA foreign_keys = ON")
        except sqlite3.DatabaseError as exc:
            db.close()
            raise StoreError(f"{self.path}: not a usable casebase (corrupt or foreign file): {exc}") from None
        except BaseException:
            db.close()
            raise
        finally:
            self._db = None
        return db

    # -- opening ---------------------------------------------------------------------------------

    def _blank(self) -> bool:
        """An SQLite file with no schema object and no application id: nothing anybody could lose."""
        db = self._db
        return (db.execute("PRAGMA application_id").fetchone()[0] == 0
                and db.execute("SELECT count(*) FROM sqlite_master").fetchone()[0] == 0)

    def _create(self) -> None:
        db = self._db
        db.execute("BEGIN IMMEDIATE")
        if not self._blank():  # another process created it while we waited for the write lock
            db.execute("ROLLBACK")
            self._validate()
            return
        try:
            for stmt in filter(None, (s.strip() for s in _SCHEMA.split(";"))):
                db.execute(stmt)
            db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
            db.executemany(
                "INSERT INTO meta(key, value) VALUES (?, ?)",
                [("format", FORMAT), ("schema_version", str(SCHEMA_VERSION))],
            )
            db.execute("COMMIT")
        except BaseException:
            db.execute("ROLLBACK")
            raise

    def _validate(self) -> None:
        db = self._db
        app = db.execute("PRAGMA application_id").fetchone()[0]
        if app != APPLICATION_ID:
            raise StoreError(f"{self.path}: an SQLite file of another application (application_id {app:#x}), not a casebase")
        ver = db.execute("PRAGMA user_version").fetchone()[0]
        if ver > SCHEMA_VERSION:
            raise StoreError(f"{self.path}: casebase schema {ver} is newer than this program's {SCHEMA_VERSION}")
        if ver != SCHEMA_VERSION:
            raise StoreError(f"{self.path}: casebase schema {ver} is not supported (expected {SCHEMA_VERSION})")
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        missing = {"meta", "behaviours", "cases"} - tables
        if missing:
            raise StoreError(f"{self.path}: casebase tables missing: {', '.join(sorted(missing))}")
        fmt = db.execute("SELECT value FROM meta WHERE key = 'format'").fetchone()
        if fmt is None or fmt[0] != FORMAT:
            raise StoreError(f"{self.path}: meta.format is {fmt and fmt[0]!r}, not {FORMAT!r}")
        check = db.execute("PRAGMA quick_check").fetchall()
        if [tuple(r) for r in check] != [("ok",)]:
            raise StoreError(f"{self.path}: integrity check failed: {check[0][0]}")

    # -- behaviours ------------------------------------------------------------------------------

    def behaviours(self) -> list[str]:
        return [r[0] for r in self._db.execute("SELECT name FROM behaviours ORDER BY name")]

    def layout(self, name: str) -> BehaviourLayout:
        row = self._db.execute("SELECT layout FROM behaviours WHERE name = ?", (name,)).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no behaviour {name!r}; has {', '.join(self.behaviours()) or 'none'}")
        return BehaviourLayout.from_dict(json.loads(row[0]), f"{self.path} behaviour {name!r}")

    def discretizer(self, name: str) -> Discretizer | None:
        row = self._db.execute("SELECT discretization FROM behaviours WHERE name = ?", (name,)).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no behaviour {name!r}")
        return None if row[0] is None else Discretizer.from_dict(json.loads(row[0]))

    def register(self, layout: BehaviourLayout, discretizer: Discretizer | bool | None = None) -> Discretizer | None:
        """Record ``layout`` (once); a different layout under the same name is an error.

        ``discretizer``: the tables to record with a new behaviour (``None``:
        the layout's preset; ``False``: raw features).  For a behaviour
        already stored, ``None`` accepts the stored tables and anything else
        must equal them.  Returns the discretization stored with the
        behaviour (``None`` for raw features).
        """
        row = self._db.execute("SELECT layout FROM behaviours WHERE name = ?", (layout.name,)).fetchone()
        if row is not None:
            stored = _layout_key(json.loads(row[0]))
            given = _layout_key(layout.to_dict())
            if stored != given:
                diff = sorted(k for k in set(stored) | set(given) if stored.get(k) != given.get(k))
                raise StoreError(
                    f"{self.path}: behaviour {layout.name!r} is stored with a different layout ({', '.join(diff)} differ)"
                )
            stored_disc = self.discretizer(layout.name)
            if discretizer is not None:
                want = None if discretizer is False else discretizer
                if want != stored_disc:
                    have = stored_disc.name if stored_disc else "none"
                    raise StoreError(
                        f"{self.path}: behaviour {layout.name!r} is stored with discretization {have!r}, "
                        f"not {want.name if want else 'none'!r}"
                    )
            return stored_disc
        if discretizer is None:
            discretizer = Discretizer.preset(layout.discretization) if layout.discretization else False
        if discretizer is False:
            discretizer = None
        snap = None if discretizer is None else json.dumps(discretizer.to_dict())
        self._tx(
            "INSERT INTO behaviours(name, layout, discretization) VALUES (?, ?, ?)",
            (layout.name, json.dumps(layout.to_dict()), snap),
        )
        return discretizer

    # -- cases -------------------------------------------------------------------------------------

    def _tx(self, sql: str, params: Any = (), many: bool = False) -> sqlite3.Cursor:
        db = self._db
        with self._conn.lock:
            db.execute("BEGIN IMMEDIATE")
            try:
                cur = db.executemany(sql, params) if many else db.execute(sql, params)
                db.execute("COMMIT")
                return cur
            except BaseException:
                if db.in_transaction:
                    db.execute("ROLLBACK")
                raise

    def _row(self, case: Case) -> tuple[str, list[Any]]:
        if not isinstance(case, Case):
            raise CaseError(f"expected a Case, got {type(case).__name__}")
        d = case.to_dict()
        cols = "behaviour, instance, solution, efficiency, provenance, timestamp"
        vals = [case.behaviour, json.dumps(d["instance"]), json.dumps(d["solution"]), case.efficiency, d["provenance"], case.timestamp]
        if case.id is not None:
            cols = "id, " + cols
            vals = [case.id] + vals
        return cols, vals

    def add_many(self, cases: Iterable[Case], *, only_if_empty: bool = False) -> list[int]:
        """Insert ``cases`` in ONE transaction (all or none survive a kill); returns their ids.

        ``only_if_empty``: insert only when no case of the cases' behaviour
        is stored yet, checked inside the same transaction (the seeding of
        manual cases: a kill leaves none or all of them, and a restart or a
        second process seeding at the same time never doubles them);
        returns ``[]`` when the behaviour already has cases.
        """
        cases = list(cases)
        rows = [self._row(c) for c in cases]
        if not rows:
            return []
        names = {c.behaviour for c in cases}
        for name in sorted(names):
            if self._db.execute("SELECT 1 FROM behaviours WHERE name = ?", (name,)).fetchone() is None:
                raise StoreError(f"{self.path}: behaviour {name!r} is not registered (register its layout first)")
        db = self._db
        with self._conn.lock:
            db.execute("BEGIN IMMEDIATE")
            try:
                if only_if_empty:
                    q = f"SELECT COUNT(*) FROM cases WHERE behaviour IN ({', '.join('?' * len(names))})"
                    if db.execute(q, sorted(names)).fetchone()[0]:
                        db.execute("ROLLBACK")
                        return []
                ids = []
                for cols, vals in rows:
                    ids.append(int(db.execute(f"INSERT INTO cases({cols}) VALUES ({', '.join('?' * len(vals))})", vals).lastrowid))
                db.execute("COMMIT")
                return ids
            except sqlite3.IntegrityError as exc:
                if db.in_transaction:
                    db.execute("ROLLBACK")
                raise StoreError(f"{self.path}: cannot store cases: {exc}") from None
            except BaseException:
                if db.in_transaction:
                    db.execute("ROLLBACK")
                raise

    def add(self, case: Case) -> int:
        """Insert one case in its own transaction; returns its id once committed."""
        cols, vals = self._row(case)
        if self._db.execute("SELECT 1 FROM behaviours WHERE name = ?", (case.behaviour,)).fetchone() is None:
            raise StoreError(f"{self.path}: behaviour {case.behaviour!r} is not registered (register its layout first)")
        try:
            cur = self._tx(f"INSERT INTO cases({cols}) VALUES ({', '.join('?' * len(vals))})", vals)
        except sqlite3.IntegrityError as exc:
            raise StoreError(f"{self.path}: cannot store case: {exc}") from None
        return int(cur.lastrowid)

    def delete(self, ids: Iterable[int]) -> int:
        """Delete cases by id in one transaction; returns how many were deleted."""
        ids = [(int(i),) for i in ids]
        if not ids:
            return 0
        before = self.count()
        self._tx("DELETE FROM cases WHERE id = ?", ids, many=True)
        return before - self.count()

    def forget(self, case: Case, reason: str, *, action: str = "forgotten", sim_time: float | None = None,
               detail: dict[str, Any] | None = None) -> None:
        """Delete ``case`` and log why, in ONE transaction (the revision log of the module docstring)."""
        if case.id is None:
            raise CaseError("forget needs a stored case (with an id)")
        d = {"case": case.to_dict(), **(detail or {})}
        db = self._db
        with self._conn.lock:
            db.execute("BEGIN IMMEDIATE")
            try:
                db.execute(_REVISIONS)
                db.execute("DELETE FROM cases WHERE id = ?", (int(case.id),))
                db.execute("INSERT INTO revisions(case_id, behaviour, action, reason, sim_time, detail) VALUES (?, ?, ?, ?, ?, ?)",
                           (int(case.id), case.behaviour, action, reason, sim_time, json.dumps(d)))
                db.execute("COMMIT")
            except BaseException:
                if db.in_transaction:
                    db.execute("ROLLBACK")
                raise

    def revisions(self, behaviour: str | None = None) -> list[dict[str, Any]]:
        """The revision log in order (empty when the file has none)."""
        if self._db.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'revisions'").fetchone() is None:
            return []
        sql = "SELECT seq, case_id, behaviour, action, reason, sim_time, detail FROM revisions"
        params: list[Any] = []
        if behaviour is not None:
            sql += " WHERE behaviour = ?"
            params.append(behaviour)
        out = []
        for seq, cid, beh, action, reason, t, detail in self._db.execute(sql + " ORDER BY seq", params):
            out.append({"seq": seq, "case_id": cid, "behaviour": beh, "action": action, "reason": reason, "sim_time": t,
                        "detail": json.loads(detail)})
        return out

    def count(self, behaviour: str | None = None) -> int:
        if behaviour is None:
            return self._db.execute("SELECT COUNT(*) FROM cases").fetchone()[0]
        return self._db.execute("SELECT COUNT(*) FROM cases WHERE behaviour = ?", (behaviour,)).fetchone()[0]

    def cases(self, behaviour: str | None = None, ids: Iterable[int] | None = None) -> Iterator[Case]:
        """Stored cases in id order (one behaviour, or all; optionally only ``ids``)."""
        sql = "SELECT id, behaviour, instance, solution, efficiency, provenance, timestamp FROM cases"
        where, params = [], []
        if behaviour is not None:
            where.append("behaviour = ?")
            params.append(behaviour)
        if ids is not None:
            ids = [int(i) for i in ids]
            where.append(f"id IN ({', '.join('?' * len(ids))})" if ids else "0")
            params += ids
        if where:
            sql += " WHERE " + " AND ".join(where)
        sql += " ORDER BY id"
        try:
            rows = self._db.execute(sql, params).fetchall()
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path}: cannot read cases: {exc}") from None
        for cid, beh, inst, sol, eff, prov, ts in rows:
            try:
                yield Case.from_dict(
                    {
                        "id": cid,
                        "behaviour": beh,
                        "instance": json.loads(inst),
                        "solution": json.loads(sol),
                        "efficiency": eff,
                        "provenance": prov,
                        "timestamp": ts,
                    }
                )
            except (ValueError, TypeError, KeyError) as exc:
                raise StoreError(f"{self.path}: case {cid} is malformed: {exc}") from None

    def close(self) -> None:
        """Release this store; the shared connection closes with the last store on the file."""
        if getattr(self, "_db", None) is None:
            return
        self._db = None
        conn = self._conn
        with _OPEN_LOCK:
            conn.refs -= 1
            if conn.refs > 0:
                return
            if _OPEN.get(self._key) is conn:
                del _OPEN[self._key]
        if conn.pid == os.getpid():
            conn.db.close()

    def __enter__(self) -> "CaseStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- export ------------------------------------------------------------------------------------

    def _only_behaviour(self, behaviour: str | None) -> str:
        names = self.behaviours()
        if behaviour is None:
            if len(names) != 1:
                raise StoreError(f"{self.path}: holds behaviours {', '.join(names) or 'none'}; name one")
            return names[0]
        if behaviour not in names:
            raise StoreError(f"{self.path}: no behaviour {behaviour!r}; has {', '.join(names) or 'none'}")
        return behaviour

    def export_csv(self, out: IO[str], behaviour: str | None = None) -> int:
        """Write one behaviour's cases as CSV (raw normalized features, empty when absent); returns rows."""
        name = self._only_behaviour(behaviour)
        layout = self.layout(name)
        disc = self.discretizer(name)
        comp = disc.compile(layout.feature_types) if disc else None
        w = csv.writer(out)
        header = ["id", "behaviour", "provenance", "timestamp", "efficiency", "mask"] + list(layout.feature_names)
        if comp is not None:
            header += [f"{n}:class" for n in layout.feature_names]
        header += ["rotation", "translation", "strafe", "out_behaviour", "out_weights"]
        w.writerow(header)
        n = 0
        for c in self.cases(name):
            x, mask = layout.vector(c.instance)
            row: list[Any] = [c.id, c.behaviour, c.provenance.value, c.timestamp, "" if c.efficiency is None else c.efficiency]
            row.append(layout.mask_string(mask))
            row += ["" if v != v else repr(float(v)) for v in x]
            if comp is not None:
                row += ["" if k < 0 else int(k) for k in comp.codes(x)]
            m = c.solution.motion
            row += [m.rotation, m.translation, m.strafe] if m else ["", "", ""]
            row += [c.solution.behaviour or "", json.dumps(dict(c.solution.weights)) if c.solution.weights else ""]
            w.writerow(row)
            n += 1
        return n

    def export_json(self, out: IO[str], behaviour: str | None = None) -> int:
        """Write layouts, discretizations and cases as one JSON document; returns the case count."""
        names = [self._only_behaviour(behaviour)] if behaviour is not None else self.behaviours()
        doc = {
            "format": FORMAT,
            "schema_version": SCHEMA_VERSION,
            "path": str(self.path),
            "behaviours": {
                n: {
                    "layout": self.layout(n).to_dict(),
                    "discretization": (d.to_dict() if (d := self.discretizer(n)) else None),
                    "cases": [c.to_dict() for c in self.cases(n)],
                }
                for n in names
            },
        }
        json.dump(doc, out, indent=1)
        out.write("\n")
        return sum(len(b["cases"]) for b in doc["behaviours"].values())
