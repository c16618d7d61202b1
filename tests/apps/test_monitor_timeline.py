"""The monitor's replay timeline without a browser: seek, play, speed, pause over a recording; the CLI's refusals."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys

import pytest

from team_runtime.apps.monitor.server import apply_control, make_app
from team_runtime.apps.monitor.state import MonitorState
from team_runtime.apps.monitor.timeline import MAX_SPEED, MIN_SPEED, Timeline, TimelineError
from team_runtime.apps.recording import Recording
from team_runtime.specs import load_pitch

from conftest import ROOT
from monitor_recording import FIELD, GOAL_TICK, TICK_NS, TICKS, truth_at, write_recording


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    return Recording(write_recording(tmp_path_factory.mktemp("rec") / "match.mcap"))


def tick_at(position_s: float) -> int:
    """The last tick received at or before ``position_s`` (ticks arrive every TICK_NS)."""
    return min(TICKS - 1, int(round(position_s * 1e9)) // TICK_NS)


def drawn(state: MonitorState) -> dict:
    f = state.frame()
    return {"tick": f["truth"]["tick"] if f["truth"] else None, "robots": f["truth"]["robots"] if f["truth"] else [],
            "telemetry_ticks": sorted({t["tick"] for t in f["telemetry"].values()}), "events": [e["kind"] for e in f["events"]],
            "score": f["truth"]["score"]["blue"] if f["truth"] else None, "timeline": f["timeline"]}


def timeline(recording) -> tuple[Timeline, MonitorState]:
    state = MonitorState(FIELD, load_pitch("four-legged"))
    return Timeline(recording, state), state


def test_opens_paused_at_the_start_over_the_whole_recording(recording):
    tl, state = timeline(recording)
    assert tl.duration_s == pytest.approx((TICKS - 1) * TICK_NS / 1e9)
    d = drawn(state)
    assert d["tick"] == 0 and not tl.playing and d["timeline"]["position_s"] == 0.0 and d["timeline"]["playing"] is False
    assert tl.advance(1e6) == 0  # paused: nothing moves however late it is


@pytest.mark.parametrize("pos", [3.0, 1.0, 4.0, 0.05, 5.99])
def test_seek_shows_exactly_what_was_received_by_then(recording, pos):
    tl, state = timeline(recording)
    tl.seek(4.5, 0.0)  # from somewhere else, forwards or backwards
    tl.seek(pos, 0.0)
    k = tick_at(pos)
    d = drawn(state)
    assert d["tick"] == k
    want = truth_at(k)
    assert [(r["x"], r["y"], r["theta"]) for r in d["robots"]] == [(r.pose.x, r.pose.y, r.pose.theta) for r in want.robots]
    assert d["telemetry_ticks"] == [k - k % 3]  # the newest telemetry of every robot, not a later one
    assert d["events"] == (["goal"] if k >= GOAL_TICK else []) and d["score"] == (1 if k >= GOAL_TICK else 0)
    assert d["timeline"]["position_s"] == pytest.approx(pos)


def test_seek_is_clamped_and_refuses_what_is_not_a_time(recording):
    tl, state = timeline(recording)
    tl.seek(-5, 0.0)
    assert tl.position_s(0.0) == 0.0 and drawn(state)["tick"] == 0
    tl.seek(99, 0.0)
    assert tl.position_s(0.0) == pytest.approx(tl.duration_s) and drawn(state)["tick"] == TICKS - 1
    for bad in ("soon", None, float("nan")):
        with pytest.raises(TimelineError, match="seek position must be a number"):
            tl.seek(bad, 0.0)


def test_play_advances_at_speed_and_pause_stops_the_drawn_tick(recording):
    tl, state = timeline(recording)
    tl.seek(1.0, 10.0)
    tl.play(10.0)
    tl.advance(10.5)  # half a wall second at 1 x
    assert tl.position_s(10.5) == pytest.approx(1.5) and drawn(state)["tick"] == tick_at(1.5)
    tl.set_speed(4, 10.5)
    tl.advance(11.0)  # half a wall second at 4 x: two recorded seconds, across the goal
    assert tl.position_s(11.0) == pytest.approx(3.5)
    d = drawn(state)
    assert d["tick"] == tick_at(3.5) and d["events"] == ["goal"] and d["timeline"]["speed"] == 4.0
    tl.pause(11.0)
    assert tl.advance(50.0) == 0 and drawn(state)["tick"] == tick_at(3.5) and tl.position_s(50.0) == pytest.approx(3.5)
    tl.set_speed(0.25, 50.0)  # speed may change while paused
    tl.play(60.0)
    tl.advance(62.0)  # two wall seconds at a quarter speed
    assert tl.position_s(62.0) == pytest.approx(4.0) and drawn(state)["tick"] == tick_at(4.0)


def test_playing_to_the_end_pauses_and_play_again_starts_over(recording):
    tl, state = timeline(recording)
    tl.set_speed(MAX_SPEED, 0.0)
    tl.play(0.0)
    tl.advance(100.0)
    assert not tl.playing and drawn(state)["tick"] == TICKS - 1 and tl.position_s(100.0) == pytest.approx(tl.duration_s)
    tl.play(200.0)
    assert tl.playing and tl.position_s(200.0) == 0.0 and drawn(state)["tick"] == 0


@pytest.mark.parametrize("speed", [0.1, 9, 0, -1, "fast", float("nan"), None])
def test_speed_outside_a_quarter_to_eight_is_refused(recording, speed):
    tl, _ = timeline(recording)
    with pytest.raises(TimelineError, match="speed must be"):
        tl.set_speed(speed, 0.0)
    assert tl.speed == 1.0
    tl.set_speed(MIN_SPEED, 0.0)
    assert tl.speed == 0.25


def test_controls_from_the_page_go_through_the_websocket(recording):
    from aiohttp.test_utils import TestClient, TestServer

    tl, state = timeline(recording)
    state.recording = "match.mcap"
    assert apply_control(tl, {"type": "control", "action": "rewind"}, 0.0).startswith("unknown control")
    assert "speed must be" in apply_control(tl, {"type": "control", "action": "speed", "speed": 20}, 0.0)

    async def run():
        app = make_app(state, rate_hz=50.0, control=lambda doc: apply_control(tl, doc, 0.0))
        async with TestClient(TestServer(app, host="127.0.0.1")) as client:
            ws = await client.ws_connect("/ws")
            scene = json.loads((await ws.receive(timeout=5)).data)
            assert scene["recording"] == "match.mcap"
            assert json.loads((await ws.receive(timeout=5)).data)["truth"]["tick"] == 0
            await ws.send_str(json.dumps({"type": "control", "action": "seek", "position_s": 2.0}))
            while True:
                f = json.loads((await ws.receive(timeout=5)).data)
                if f["truth"]["tick"] == tick_at(2.0):
                    break
            assert f["timeline"]["position_s"] == pytest.approx(2.0) and f["timeline"]["playing"] is False
            await ws.send_str(json.dumps({"type": "control", "action": "speed", "speed": 100}))
            err = json.loads((await ws.receive(timeout=5)).data)
            assert err == {"type": "error", "message": "speed must be 0.25..8 x, got 100"}
            await ws.send_str("not json")
            assert json.loads((await ws.receive(timeout=5)).data)["type"] == "error"
            await ws.close()

    asyncio.run(run())


def test_a_truncated_or_corrupt_recording_is_one_error_line_and_exit_2(tmp_path, recording):
    good = write_recording(tmp_path / "good.mcap")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    flipped = bytearray(good.read_bytes())
    flipped[len(flipped) // 3] ^= 0xFF  # one byte inside a compressed chunk
    corrupt = tmp_path / "corrupt.mcap"
    corrupt.write_bytes(bytes(flipped))
    for path, problem in ((bad, "truncated"), (corrupt, "corrupt"), (tmp_path / "none.mcap", "does not exist")):
        r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "monitor", "--recording", str(path), "--http-port", "0"],
                           cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert r.returncode == 2, r
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"team-runtime monitor: {path}") and problem in lines[0], r.stderr
        assert r.stdout == ""


def test_field_and_recording_are_one_or_the_other():
    r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "monitor"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "one of the arguments --field --recording is required" in r.stderr
