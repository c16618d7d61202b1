"""Casebase store: durability under SIGKILL, schema checks, corrupt/foreign files, export."""

from __future__ import annotations

import csv
import io
import json
import signal
import sqlite3
import textwrap

import numpy as np
import pytest

from robot_agent.cbr import Case, Casebase, CaseStore, InputInstance, SceneObject, Solution, StoreError, behaviour
from robot_agent.cbr.store import APPLICATION_ID, SCHEMA_VERSION

LAYOUT = behaviour("seek_ball")


def make_case(rng: np.random.Generator, k: int) -> Case:
    objs = [("ball", SceneObject("ball", *rng.uniform(size=3)))]
    if rng.uniform() < 0.5:
        objs.append(("rival1", SceneObject("rival", *rng.uniform(size=3), clipped=bool(rng.uniform() < 0.3))))
    return Case(
        "seek_ball",
        InputInstance(tuple(objs), rng.uniform(), rng.uniform()),
        Solution.move(*np.round(rng.uniform(-1, 1, 3), 3)),
        efficiency=float(rng.uniform()),
        provenance=("demonstration", "own_experience", "manual")[k % 3],
        timestamp=0.25 * k,
    )


def test_round_trip_and_ids_persist(tmp_path):
    rng = np.random.default_rng(11)
    path = tmp_path / "cb.sqlite"
    with Casebase.open(path, LAYOUT) as cb:
        originals = [make_case(rng, k) for k in range(40)]
        ids = [cb.add(c) for c in originals]
        assert ids == sorted(ids) and len(cb) == 40
        q = originals[5].instance
        before = cb.retrieve(q)
        cb.remove(ids[:3])
    with Casebase.open(path, "seek_ball") as cb:
        assert len(cb) == 37 and cb.ids() == ids[3:]
        assert [c.to_dict() | {"id": None} for c in cb] == [c.to_dict() for c in originals[3:]]
        assert cb.retrieve(q).case_id == before.case_id
        assert cb.discretizer.name == "coarse"
        # deleted ids are never reused
        assert cb.add(make_case(rng, 99)) == ids[-1] + 1


def test_layout_mismatch_and_unregistered_behaviour_are_errors(tmp_path):
    path = tmp_path / "cb.sqlite"
    Casebase.open(path, LAYOUT).close()
    import dataclasses

    other = dataclasses.replace(LAYOUT, max_robots=2)
    with pytest.raises(StoreError, match=r"cb.sqlite.*different layout \(max_robots differ\)"):
        Casebase.open(path, other)
    with CaseStore(path) as st:
        with pytest.raises(StoreError, match="not registered"):
            st.add(Case("avoid_robot", InputInstance(), Solution.move()))
        with pytest.raises(StoreError, match="no behaviour 'nope'"):
            st.layout("nope")


def test_corrupt_and_foreign_files_raise_naming_the_path(tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database at all" * 100)
    with pytest.raises(StoreError, match=r"junk\.sqlite.*not an SQLite file"):
        Casebase.open(junk, LAYOUT)
    assert junk.read_bytes().startswith(b"this is not")  # untouched

    foreign = tmp_path / "foreign.db"
    db = sqlite3.connect(foreign)
    db.execute("CREATE TABLE songs(title TEXT)")
    db.commit()
    db.close()
    with pytest.raises(StoreError, match=r"foreign\.db.*another application"):
        CaseStore(foreign)

    good = tmp_path / "good.sqlite"
    with Casebase.open(good, LAYOUT) as cb:
        rng = np.random.default_rng(2)
        for k in range(200):
            cb.add(make_case(rng, k))
    newer = tmp_path / "newer.sqlite"
    newer.write_bytes(good.read_bytes())
    db = sqlite3.connect(newer)
    db.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    db.commit()
    db.close()
    with pytest.raises(StoreError, match=r"newer\.sqlite.*newer than this program"):
        CaseStore(newer)

    # damage the pages of the cases table: the open must fail, not load an empty casebase
    broken = tmp_path / "broken.sqlite"
    data = bytearray(good.read_bytes())
    page = 4096
    for off in range(2 * page, len(data), page):
        data[off : off + 64] = b"\xff" * 64
    broken.write_bytes(bytes(data))
    with pytest.raises(StoreError, match=r"broken\.sqlite"):
        Casebase.open(broken, LAYOUT)

    with pytest.raises(StoreError, match="no casebase file"):
        CaseStore(tmp_path / "missing.sqlite", create=False)


def test_file_is_marked_as_ours_and_in_wal_mode(tmp_path):
    path = tmp_path / "cb.sqlite"
    CaseStore(path).close()
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
    assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert dict(db.execute("SELECT key, value FROM meta")) == {"format": "robot_agent.cbr casebase", "schema_version": "1"}
    db.close()


WRITER = textwrap.dedent(
    """
    import sys
    import numpy as np
    from robot_agent.cbr import Case, Casebase, InputInstance, SceneObject, Solution, behaviour
    cb = Casebase.open(sys.argv[1], behaviour("seek_ball"))
    rng = np.random.default_rng(5)
    k = 0
    while True:
        inst = InputInstance((("ball", SceneObject("ball", *rng.uniform(size=3))),), rng.uniform(), rng.uniform())
        cid = cb.add(Case("seek_ball", inst, Solution.move(0.0, 1.0, 0.0), timestamp=float(k)))
        print(cid, flush=True)   # reported only after the commit returned
        k += 1
    """
)


def test_sigkill_mid_stream_loses_no_committed_case(tmp_path, procs):
    path = tmp_path / "killed.sqlite"
    p = procs.start("-c", WRITER, str(path))
    committed = []
    while len(committed) < 60:
        line = p.stdout.readline()
        assert line, f"writer died early: {p.stderr.read()}"
        committed.append(int(line))
    p.send_signal(signal.SIGKILL)  # mid-stream: the writer is inside its loop
    p.wait(10)
    assert p.returncode == -signal.SIGKILL
    with Casebase.open(path, "seek_ball") as cb:
        have = set(cb.ids())
        assert set(committed) <= have
        assert len(have) >= len(committed)
        assert [c.timestamp for c in cb] == [float(k) for k in range(len(have))]  # no gaps, no torn case
    with CaseStore(path) as st:
        assert st._db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def test_export_csv_and_json(tmp_path):
    rng = np.random.default_rng(4)
    path = tmp_path / "cb.sqlite"
    with Casebase.open(path, LAYOUT) as cb:
        cases = [cb.get(cb.add(make_case(rng, k))) for k in range(12)]
    with CaseStore(path, create=False) as st:
        buf = io.StringIO()
        assert st.export_csv(buf) == 12
        rows = list(csv.DictReader(io.StringIO(buf.getvalue())))
        assert len(rows) == 12
        r0, c0 = rows[0], cases[0]
        assert int(r0["id"]) == c0.id and float(r0["ball.x"]) == c0.instance.object("ball").x
        assert r0["mate1.x"] == "" and r0["mask"] == LAYOUT.mask_string(LAYOUT.vector(c0.instance)[1])
        assert float(r0["translation"]) == c0.solution.motion.translation
        assert int(r0["ball.area:class"]) in range(8)
        buf = io.StringIO()
        assert st.export_json(buf) == 12
        doc = json.loads(buf.getvalue())
        assert doc["schema_version"] == SCHEMA_VERSION
        b = doc["behaviours"]["seek_ball"]
        assert b["layout"]["name"] == "seek_ball" and b["discretization"]["name"] == "coarse"
        assert [Case.from_dict(d) for d in b["cases"]] == cases


def test_discretization_is_stored_with_the_behaviour(tmp_path):
    path = tmp_path / "cb.sqlite"
    with Casebase.open(path, LAYOUT, discretizer="fine") as cb:
        assert cb.discretizer.name == "fine"
    with Casebase.open(path, "seek_ball") as cb:
        assert cb.discretizer.name == "fine" and cb.discretizer.levels("x") == 16
    with pytest.raises(StoreError, match="stored with discretization 'fine', not 'coarse'"):
        Casebase.open(path, LAYOUT, discretizer="coarse")
    raw = tmp_path / "raw.sqlite"
    with Casebase.open(raw, LAYOUT, discretizer=False) as cb:
        assert cb.discretizer is None
    with Casebase.open(raw, LAYOUT) as cb:
        assert cb.discretizer is None
