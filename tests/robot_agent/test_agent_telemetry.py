"""The brain's monitor report: what it decided and perceived, read without changing the decisions."""

from __future__ import annotations

import math

from field_server.sim import FieldSimulation
from robot_agent.brain import AiboBrain
from robot_agent.process import load_agent_config, telemetry_every
from team_runtime import codec
from team_runtime import messages as M
from team_runtime.specs import load_pitch, load_robot

ROBOT = load_robot("aibo-ers7")
PITCH = load_pitch("four-legged")
ME = ("blue", 1)


def test_rate_is_at_most_the_configured_one():
    cfg = load_agent_config()
    assert 0 < cfg.telemetry_hz <= 10.0  # issue 13: <= 10 Hz
    every = telemetry_every(ROBOT.camera.frame_rate_hz, cfg.telemetry_hz)
    assert ROBOT.camera.frame_rate_hz / every <= cfg.telemetry_hz
    assert telemetry_every(30.0, 10.0) == 3 and telemetry_every(30.0, 7.0) == 5 and telemetry_every(30.0, 0.0) == 0
    assert telemetry_every(30.0, 100.0) == 1


def _run(brain: AiboBrain, sim: FieldSimulation, ticks: int, report: bool) -> list:
    cmds, reports = [], []
    for _ in range(ticks):
        p = sim.perceptions()[ME]
        cmd = brain.step(p, sim.state)
        cmds.append(cmd)
        if report:
            reports.append((p, brain.telemetry(p, 0.5)))
        sim.step({ME: cmd})
    return cmds, reports


def test_telemetry_reports_the_decision_and_the_frame_and_changes_nothing():
    plain = AiboBrain(ROBOT, PITCH, "blue", 1, mode="learn")
    watched = AiboBrain(ROBOT, PITCH, "blue", 1, mode="learn")
    c1, _ = _run(plain, FieldSimulation(scenario="p1_ball_rival", seed=5), 90, report=False)
    c2, reports = _run(watched, FieldSimulation(scenario="p1_ball_rival", seed=5), 90, report=True)
    assert c1 == c2  # reporting reads the brain only
    p, t = reports[-1]
    assert isinstance(t, M.Telemetry) and codec.decode(codec.encode(t)) == t
    assert (t.team, t.number, t.model, t.mode, t.tick) == ("blue", 1, "aibo-ers7", "learn", p.tick)
    assert t.objects == p.objects and (t.head_pan, t.head_nod) == (p.head_pan, p.head_nod)
    assert t.behaviour == watched.behaviour and t.step_ms_p50 == 0.5
    # an empty learner casebase: the last retrieval is the play module's (its manual cases)
    module, res = watched.last_retrieval()
    assert t.module == module and t.case_id == res.case_id and math.isclose(t.distance, res.distance)
    assert t.casebase_size == watched.casebase_size() > 0
    assert [c.name for c in t.contributions] == [k for k, _ in res.top_contributions(M.MAX_CONTRIBUTIONS)]
    assert math.isclose(sum(c.value for c in t.contributions), res.distance, abs_tol=1e-9) or len(t.contributions) == M.MAX_CONTRIBUTIONS
    seen_ball = [r for _, r in reports if r.ball is not None]
    assert seen_ball, "the robot saw the ball in 3 s"
    b = seen_ball[-1].ball
    assert b.cov_xx > 0 and b.cov_yy > 0 and b.cov_xy**2 <= b.cov_xx * b.cov_yy  # a covariance
