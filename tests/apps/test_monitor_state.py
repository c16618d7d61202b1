"""The monitor without a browser: messages aggregate into frames; the server serves the page, /state and /ws."""

from __future__ import annotations

import asyncio
import json

import pytest

from team_runtime import codec
from team_runtime import messages as M
from team_runtime.apps.monitor.server import make_app, page_html
from team_runtime.apps.monitor.state import MonitorState
from team_runtime.keys import Keys
from team_runtime.specs import load_pitch

K = Keys("mon")
PITCH = load_pitch("four-legged")


def truth(tick=30, x=1.0):
    robots = (
        M.RobotTruth("blue", 1, M.Pose2D(x, -0.5, 0.3), 0.2, 0.1),
        M.RobotTruth("red", 2, M.Pose2D(-1.5, 0.7, 3.0), -0.1, 0.1, penalized=True),
    )
    return M.Truth(tick, tick / 30, robots, 0.2, 0.1, 0.0, 0.0, 1, 2, M.GameState.PLAYING)


def telemetry(team="blue", number=1, model="aibo-ers7"):
    return M.Telemetry(
        30, 1.0, team, number, model, "play", "seek", "seek_ball", 4, 0.2, (M.FeatureContribution("ball.u", 0.15),), 99, 0.7,
        M.Pose2D(1.0, -0.5, 0.3), 0.2, 0.1, M.BallEstimate(0.25, 0.1, 0.0, 0.0, 0.02, 0.0, 0.01, 0.0),
        (M.CameraObject(M.ObjectKind.BALL, 0.4, 0.55, 0.01, False), M.CameraObject(M.ObjectKind.RIVAL, 0.98, 0.5, 0.08, True)),
    )


def fed_state() -> MonitorState:
    s = MonitorState("mon", PITCH)
    assert s.on_sample(K.clock(), codec.encode(M.Clock(30, 1.0, M.GameState.PLAYING, True)))
    assert s.on_sample(K.truth(), codec.encode(truth()))
    assert s.on_sample(K.referee(), codec.encode(M.RefereeEvent(29, 0.97, "goal", M.GameState.PLAYING, "red", "red scores", 1, 2)))
    assert s.on_sample(K.telemetry("blue", 1), codec.encode(telemetry()))
    return s


def test_frame_holds_the_newest_truth_clock_events_and_telemetry():
    s = fed_state()
    f = s.frame()
    assert f["clock"] == {"tick": 30, "sim_time": 1.0, "state": "playing", "lockstep": True, "agents": []}
    t = f["truth"]
    assert t["score"] == {"blue": 1, "red": 2} and t["state"] == "playing" and t["ball"]["x"] == 0.2
    assert [(r["id"], r["x"], r["y"], r["theta"], r["penalized"]) for r in t["robots"]] == [
        ("blue/1", 1.0, -0.5, 0.3, False), ("red/2", -1.5, 0.7, 3.0, True)]
    tel = f["telemetry"]["blue/1"]
    assert tel["case_id"] == 4 and tel["contributions"] == [{"name": "ball.u", "value": 0.15}]
    assert tel["objects"][1] == {"kind": "rival", "u": 0.98, "v": 0.5, "area": 0.08, "clipped": True, "tag": ""}
    assert tel["ball"]["cov_xx"] == 0.02
    assert f["events"][0]["kind"] == "goal"
    # newer truth replaces older; the version counts accepted messages
    v = s.version
    s.on_sample(K.truth(), codec.encode(truth(tick=31, x=1.1)))
    assert s.frame()["truth"]["robots"][0]["x"] == 1.1 and s.version == v + 1
    json.dumps(s.frame())  # all plain JSON


def test_models_follow_the_telemetry_and_the_scene_has_the_pitch_to_scale():
    s = fed_state()
    s.on_sample(K.telemetry("red", 2), codec.encode(telemetry("red", 2, "nao")))
    f = s.frame()
    assert {r["id"]: r["model"] for r in f["truth"]["robots"]} == {"blue/1": "aibo-ers7", "red/2": "nao"}
    assert f["models"]["nao"]["hfov"] > 0 and f["models"]["aibo-ers7"]["width_px"] > 0
    sc = s.scene()
    assert sc["pitch"]["length"] == PITCH.length and sc["pitch"]["goals"]["width"] == PITCH.goals.width
    assert len(sc["pitch"]["beacons"]) == 4


@pytest.mark.parametrize(
    "key,payload",
    [
        (K.truth(), b"\x01"),  # too short
        (K.truth(), codec.encode(M.Clock(1, 0.0, M.GameState.PLAYING, True))),  # a clock on the truth key
        (K.telemetry("red", 3), codec.encode(telemetry("blue", 1))),  # a report on another robot's key
        ("not/ours", b""),
    ],
)
def test_bad_samples_are_counted_not_shown(key, payload):
    s = MonitorState("mon", PITCH)
    assert not s.on_sample(key, payload)
    assert s.rejected == 1 and s.version == 0 and s.frame()["truth"] is None and s.frame()["telemetry"] == {}


def test_page_is_self_contained():
    html = page_html()
    assert "window.monitorState" in html and "/ws" in html
    for external in ("http://", "https://", "<link", "src="):
        assert external not in html, f"the page must not load {external!r} resources"


def test_server_serves_page_state_and_websocket_frames():
    from aiohttp.test_utils import TestClient, TestServer

    s = fed_state()

    async def run():
        async with TestClient(TestServer(make_app(s, rate_hz=50.0), host="127.0.0.1")) as client:
            r = await client.get("/")
            assert r.status == 200 and "monitorState" in await r.text()
            st = await (await client.get("/state")).json()
            assert st["scene"]["pitch"]["name"] == "four-legged" and st["frame"]["truth"]["tick"] == 30
            ws = await client.ws_connect("/ws")
            first = json.loads((await ws.receive(timeout=5)).data)
            frame1 = json.loads((await ws.receive(timeout=5)).data)
            assert first["type"] == "scene" and frame1["type"] == "frame" and frame1["truth"]["tick"] == 30
            s.on_sample(K.truth(), codec.encode(truth(tick=40)))  # a change is pushed
            frame2 = json.loads((await ws.receive(timeout=5)).data)
            assert frame2["truth"]["tick"] == 40 and frame2["version"] > frame1["version"]
            await ws.close()

    asyncio.run(run())
