"""A NAO attacker and a NAO goalie as agent processes with the field server, over Zenoh in lockstep."""

from __future__ import annotations

import json

from team_runtime import codec
from team_runtime import messages as M
from team_runtime.bus import BusConfig, ZenohBus
from team_runtime.keys import Keys

from conftest import ROOT, wait_for

SCENARIO = ROOT / "team_runtime" / "apps" / "matches" / "scenarios" / "nao_shootout.toml"


def test_nao_attacker_shoots_at_the_goal_over_zenoh(procs, free_port, tmp_path):
    field = "t-nao"
    fp = procs.cli("field", "--field", field, "--scenario", str(SCENARIO), "--mode", "lockstep", "--seed", "4",
                   "--port", str(free_port), "--wait-agents", "2", "--log-level", "WARNING")
    agents = [procs.cli("agent", "--field", field, "--team", team, "--number", "1", "--model", "nao", "--pitch", "spl",
                        "--mode", "play", "--port", str(free_port), "--stats-out", str(tmp_path / f"{team}.json"), "--log-level", "WARNING")
              for team in ("blue", "red")]
    bus = ZenohBus(BusConfig.client_of(free_port))
    seen = {"max_ball_x": -99.0, "goals": 0, "kick_cmds": 0}

    def on_truth(key, payload):
        t = codec.decode(payload, M.Truth)
        seen["max_ball_x"] = max(seen["max_ball_x"], t.ball_x)
        seen["goals"] = max(seen["goals"], t.score_blue)

    def on_cmd(key, payload):
        if codec.decode(payload, M.Command).kick is not None:
            seen["kick_cmds"] += 1

    reports: list[M.Telemetry] = []

    def on_telemetry(key, payload):
        reports.append(codec.decode(payload, M.Telemetry))  # decodes and validates

    bus.subscribe(Keys(field).truth(), on_truth)
    bus.subscribe(Keys(field).command("blue", 1), on_cmd)
    bus.subscribe(Keys(field).telemetry("blue", 1), on_telemetry)
    try:
        # a shot: the attacker kicks and the ball travels to the goal line (4.5 m) or scores
        assert wait_for(lambda: seen["kick_cmds"] > 0 and (seen["max_ball_x"] > 4.0 or seen["goals"] > 0), timeout=240), seen
    finally:
        bus.close()
    # the NAO agent's telemetry: mode, the adapted path, the deepest level's retrieval, the EKF ball, camera objects
    assert reports and all((r.model, r.mode, r.team, r.number) == ("nao", "play", "blue", 1) for r in reports)
    decided = [r for r in reports if r.case_id is not None]
    assert decided, [r.behaviour for r in reports]
    r = decided[-1]
    assert r.behaviour.split("/")[0] in ("attacker", "defender", "goalie") and r.module in ("role", "skill", "behavior", "primitive")
    assert r.distance is not None and r.contributions and sum(c.value for c in r.contributions) <= r.distance + 1e-9
    assert any(x.ball is not None and x.ball.cov_xx > 0 for x in reports) and any(x.objects for x in reports)
    ticks = [x.tick for x in reports]
    assert all(b - a >= 3 for a, b in zip(ticks, ticks[1:]) if b > a)  # at most 10 Hz of a 30 Hz camera
    for a in agents:
        assert procs.stop(a) == 0
    procs.stop(fp)
    blue = json.loads((tmp_path / "blue.json").read_text())
    assert blue["brain"]["model"] == "nao" and blue["commands"] > 0
    assert any(k.startswith("kick.") for k in blue["brain"]["counts"])
