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


AGENT_LEARNER = textwrap.dedent(
    """
    import sys
    import numpy as np
    from robot_agent.cbr import Case, InputInstance, SceneObject, Solution
    from robot_agent.hierarchy import Hierarchy, load_hierarchy_config
    from team_runtime.specs import load_robot
    # the agent's way of opening its file: every module of the hierarchy on the same casebase
    h = Hierarchy.open(load_hierarchy_config(), load_robot("aibo-ers7"), sys.argv[1])
    cb = h.casebases["seek_ball"]
    rng = np.random.default_rng(11)
    with open(sys.argv[2], "a") as log:
        print("ready", flush=True)
        k = 0
        while True:
            inst = InputInstance((("ball", SceneObject("ball", *rng.uniform(size=3))),), rng.uniform(), rng.uniform())
            cid = cb.add(Case("seek_ball", inst, Solution.move(0.0, 1.0, 0.0), provenance="own_experience", timestamp=float(k)))
            log.write(f"{cid}\\n")   # written only after add() returned (the commit)
            log.flush()
            k += 1
    """
)


def test_reader_process_with_the_cli_while_an_agent_learns_then_sigkill_loses_nothing(tmp_path, procs):
    """Every case add() returned survives a SIGKILL even while another process reads the file repeatedly."""
    import os
    import time

    path, log = tmp_path / "agent.sqlite", tmp_path / "committed.txt"
    agent = procs.start("-c", AGENT_LEARNER, str(path), str(log))
    assert agent.stdout.readline().strip() == "ready", agent.stderr.read()
    reads = 0
    deadline = time.monotonic() + 60
    while reads < 6 and time.monotonic() < deadline:
        r = procs.cli("casebase", "stats", str(path))
        out, err = r.communicate(timeout=60)
        assert r.returncode == 0, err
        reads += 1
    time.sleep(0.3)  # more cases committed after the last reader closed the file
    os.kill(agent.pid, signal.SIGKILL)
    agent.wait(10)
    assert agent.returncode == -signal.SIGKILL
    committed = [int(x) for x in log.read_text().split()]
    assert len(committed) > 50 and reads == 6
    with CaseStore(path, create=False) as st:
        have = {c.id for c in st.cases("seek_ball")}
        assert st._db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    lost = sorted(set(committed) - have)
    assert not lost, f"{len(lost)} of {len(committed)} committed cases lost (first {lost[:5]})"


def test_one_shared_connection_per_file_per_process_reference_counted(tmp_path):
    from robot_agent.cbr.store import open_connections

    path = tmp_path / "shared.sqlite"
    a = Casebase.open(path, LAYOUT)
    b = CaseStore(tmp_path / "." / "shared.sqlite")  # another spelling of the same file
    key = str(path.resolve())
    assert a.store._db is b._db and open_connections()[key] == 2
    a.add(make_case(np.random.default_rng(0), 0))
    a.close()
    assert open_connections()[key] == 1 and b.count() == 1  # still usable after the other closed
    b.close()
    b.close()  # idempotent
    assert key not in open_connections()


def test_add_many_is_one_transaction_all_or_none(tmp_path):
    path = tmp_path / "atomic.sqlite"
    rng = np.random.default_rng(1)
    with Casebase.open(path, LAYOUT) as cb:
        cases = [make_case(rng, k).with_id(100 + k) for k in range(5)] + [make_case(rng, 9).with_id(100)]
        with pytest.raises(StoreError, match="cannot store cases"):
            cb.store.add_many(cases)  # the sixth collides with the first: the whole batch rolls back
        assert cb.store.count() == 0
        assert len(cb.seed(cases[:5])) == 5 and cb.seed(cases[:5]) == []
    with CaseStore(path) as st:
        assert st.add_many([make_case(rng, 1)], only_if_empty=True) == []  # seeded already, checked in the transaction
        assert st.count() == 5


def test_manual_play_cases_are_seeded_once_in_one_transaction(tmp_path):
    from robot_agent.hierarchy import Hierarchy, load_hierarchy_config
    from team_runtime.specs import load_robot

    cfg, robot = load_hierarchy_config(), load_robot("aibo-ers7")
    n = len(cfg.higher.manual_cases)
    assert n > 1
    path = tmp_path / "agent.sqlite"
    for _ in range(2):  # a restart finds them all and adds none
        h = Hierarchy.open(cfg, robot, path)
        assert len(h.higher.casebase) == n
        h.close()
    with CaseStore(path) as st:
        assert st.count(cfg.higher.name) == n


STARTER = textwrap.dedent(
    """
    import sys
    from robot_agent.hierarchy import Hierarchy, load_hierarchy_config
    from team_runtime.specs import load_robot
    print("importing done", flush=True)
    Hierarchy.open(load_hierarchy_config(), load_robot("aibo-ers7"), sys.argv[1])
    print("opened", flush=True)
    import time; time.sleep(60)
    """
)


def test_a_kill_during_start_up_leaves_none_or_all_manual_cases_and_a_restart_completes(tmp_path, procs):
    import time

    from robot_agent.hierarchy import load_hierarchy_config

    name, n = load_hierarchy_config().higher.name, len(load_hierarchy_config().higher.manual_cases)
    path = tmp_path / "start.sqlite"
    for delay in (0.0, 0.02, 0.05, 0.1):
        p = procs.start("-c", STARTER, str(path))
        assert p.stdout.readline().strip() == "importing done", p.stderr.read()
        time.sleep(delay)  # the kill lands somewhere in the opening and seeding
        p.send_signal(signal.SIGKILL)
        p.wait(10)
        if path.exists():
            with CaseStore(path) as st:
                if name in st.behaviours():
                    assert st.count(name) in (0, n)
    p = procs.start("-c", STARTER, str(path))
    assert p.stdout.readline().strip() == "importing done"
    assert p.stdout.readline().strip() == "opened", p.stderr.read()
    procs.stop(p, signal.SIGKILL)
    with CaseStore(path) as st:
        assert st.count(name) == n
