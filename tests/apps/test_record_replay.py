"""record / replay / status / ctl over real processes on 127.0.0.1, ended by their pids."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from team_runtime.apps.recording import SCENE_UPDATE_JSON_SCHEMA, TOPVIEW_SCHEMA, TOPVIEW_TOPIC, Recording, RecordingError
from team_runtime.keys import with_field

from conftest import ROOT, wait_for

pytestmark = [pytest.mark.multiprocess]

PY = sys.executable


def cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "team_runtime.apps.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def status(port: int, field: str) -> dict:
    r = cli("status", "--field", field, "--port", str(port), "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def roles(st: dict) -> list[tuple[str, tuple[str, ...]]]:
    return sorted((n["role"], tuple(n["ids"])) for n in st["nodes"])


def field_proc(procs, port: int, field: str, *extra: str):
    return procs.cli("field", "--field", field, "--robots", "blue/1", "red/1", "--port", str(port), "--log-level", "WARNING", *extra)


def record_a_while(procs, port: int, field: str, out, ticks: int) -> None:
    """A realtime field recorded for at least ``ticks`` ticks: the field ends only once the recorder is up."""
    fld = field_proc(procs, port, field, "--mode", "realtime", "--ticks", "100000")
    rec = procs.cli("record", "--field", field, "-o", str(out), "--port", str(port), "--log-level", "WARNING")
    assert wait_for(lambda: rec.poll() is None and ("recorder", (str(rec.pid),)) in roles(status(port, field)), 60), rec.stderr.read()
    t0 = status(port, field)["stats"][field]["tick"]
    assert wait_for(lambda: status(port, field)["stats"][field]["tick"] >= t0 + ticks, 60)
    assert procs.stop(fld, signal.SIGINT) == 0
    assert rec.wait(30) == 0, rec.stderr.read()  # the field went away: the recorder finished its file


def test_record_replay_record_gives_the_same_keys_and_payloads(procs, free_port, tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    record_a_while(procs, free_port, "rr", a, 60)
    first = Recording(a)
    assert len(first) > 100 and {"Clock", "Perception", "Truth"} <= set(first.types.values())

    # replay under another field name to a second recorder (a standalone router links them)
    port2 = free_port + 1 if free_port < 65000 else free_port - 1
    router = procs.cli("router", "--port", str(port2), "--log-level", "WARNING")
    rec2 = procs.cli("record", "--field", "rr2", "-o", str(b), "--port", str(port2), "--pitch", "four-legged", "--log-level", "WARNING")
    assert wait_for(lambda: ("recorder", (str(rec2.pid),)) in roles(status(port2, "rr2")), 30)
    r = cli("replay", str(a), "--field", "rr2", "--speed", "4", "--port", str(port2))
    assert r.returncode == 0, r.stderr
    assert rec2.wait(30) == 0  # the replay's token went away: the recorder finished its file
    second = Recording(b)
    assert [(with_field(k, "rr"), p) for k, _, p in second] == [(k, p) for k, _, p in first]
    # timing kept at speed 4: the second recording lasts about a quarter of the first
    assert second.duration_s == pytest.approx(first.duration_s / 4, rel=0.35)
    procs.stop(router)


def test_recording_opens_with_the_mcap_reader_and_has_the_foxglove_channel(procs, free_port, tmp_path):
    from mcap.reader import make_reader

    out = tmp_path / "m.mcap"
    record_a_while(procs, free_port, "fx", out, 30)
    with open(out, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        chans = {c.topic: c for c in summary.channels.values()}
        top = chans[TOPVIEW_TOPIC]
        schema = summary.schemas[top.schema_id]
        assert (schema.name, schema.encoding, top.message_encoding) == (TOPVIEW_SCHEMA, "jsonschema", "json")
        assert json.loads(schema.data) == SCENE_UPDATE_JSON_SCHEMA
        assert summary.schemas[chans["rc/fx/truth"].schema_id].name == "Truth"
        scenes = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=[TOPVIEW_TOPIC])]
    assert scenes, "no top-view scene"
    ids = {e["id"] for e in scenes[-1]["entities"]}
    assert {"pitch", "ball", "robot/blue/1", "robot/red/1"} <= ids
    blue = next(e for e in scenes[-1]["entities"] if e["id"] == "robot/blue/1")
    assert blue["cubes"][0]["color"]["b"] > 0.5 and blue["frame_id"] == "pitch"
    # an existing file is never overwritten
    before = out.read_bytes()
    r = cli("record", "--field", "fx", "-o", str(out), "--port", str(free_port))
    assert r.returncode == 2 and "exists" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert out.read_bytes() == before


def _good_recording(tmp_path):
    from team_runtime import codec
    from team_runtime import messages as M
    from team_runtime.apps.recording import RecordingWriter, pitch_geometry

    p = tmp_path / "good.mcap"
    w = RecordingWriter(p, field="g", pitch=pitch_geometry("four-legged"))
    for k in range(200):
        w.write("rc/g/clock", 1_000_000_000 + k * 33_000_000, codec.encode(M.Clock(k, k / 30, M.GameState.PLAYING, False)))
    w.close()
    return p


@pytest.mark.parametrize("damage", ["truncated", "corrupt"])
def test_a_damaged_recording_gives_one_error_line_and_exit_2(tmp_path, damage):
    good = _good_recording(tmp_path)
    data = bytearray(good.read_bytes())
    bad = tmp_path / f"{damage}.mcap"
    if damage == "truncated":
        bad.write_bytes(bytes(data[: len(data) * 2 // 3]))
    else:
        mid = len(data) // 2
        data[mid : mid + 64] = os.urandom(64)
        bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match=bad.name):
        Recording(bad)
    r = cli("replay", str(bad), "--port", "1")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("team-runtime replay: ") and bad.name in lines[0], r.stderr


def test_recording_seek_by_time(tmp_path):
    rec = Recording(_good_recording(tmp_path))
    assert len(rec) == 200
    i = rec.seek(1_000_000_000 + 50 * 33_000_000)
    assert i == 50 and next(rec.iter_from(rec[i][1]))[1] == rec[50][1]
    assert rec.seek(0) == 0 and rec.seek(10**19) == 200


def test_status_lists_the_running_nodes_and_drops_a_killed_one(procs, free_port, tmp_path):
    field = field_proc(procs, free_port, "st", "--mode", "realtime")
    rec = procs.cli("record", "--field", "st", "-o", str(tmp_path / "s.mcap"), "--port", str(free_port), "--log-level", "WARNING")
    want = [("field", ("server",)), ("recorder", (str(rec.pid),))]
    assert wait_for(lambda: roles(status(free_port, "st")) == want, 30)
    st = status(free_port, "st")
    srv = next(n for n in st["nodes"] if n["role"] == "field")
    assert srv["pid"] == field.pid and srv["mode"] == "realtime" and srv["uptime_s"] > 0 and srv["tick"] > 0
    assert st["stats"]["st"]["robots"] == ["blue/1", "red/1"]
    os.kill(rec.pid, signal.SIGKILL)
    rec.wait(10)
    t0 = time.monotonic()
    assert wait_for(lambda: roles(status(free_port, "st")) == want[:1], 15)
    assert time.monotonic() - t0 < 12.0  # within the liveliness lease (Zenoh's default 10 s)
    text = cli("status", "--field", "st", "--port", str(free_port))
    assert text.returncode == 0 and "field st: realtime" in text.stdout and "recorder" not in text.stdout


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
def test_pause_stops_the_clock_and_step_advances_exactly_one_tick(procs, free_port, mode):
    extra = ["--mode", mode] + (["--wait-agents", "0", "--deadline", "0.01"] if mode == "lockstep" else [])
    procs.start(*(["-m", "team_runtime.apps.cli", "field", "--field", "pc", "--robots", "blue/1", "--port", str(free_port),
                   "--log-level", "WARNING"] + extra))

    def ctl(what: str) -> dict:
        r = cli("ctl", what, "--field", "pc", "--port", str(free_port))
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)

    assert wait_for(lambda: cli("ctl", "stats", "--field", "pc", "--port", str(free_port)).returncode == 0, 30)
    r = cli("ctl", "step", "--field", "pc", "--port", str(free_port))
    assert r.returncode == 1 and "pause first" in r.stderr  # step needs a paused field
    p = ctl("pause")
    assert p["paused"] is True
    time.sleep(0.8)
    s = ctl("stats")
    assert s["paused"] is True and s["tick"] == p["tick"]  # no ticks while paused
    for i in range(3):
        st = ctl("step")
        assert st["tick"] == p["tick"] + i + 1
    time.sleep(0.5)
    assert ctl("stats")["tick"] == p["tick"] + 3
    ctl("resume")
    assert wait_for(lambda: ctl("stats")["tick"] > p["tick"] + 10, 20)
