"""The brain in-process against the field simulation: demonstration at 4 Hz, playing, own experience."""

from __future__ import annotations

import math

import pytest

from field_server.sim import FieldSimulation
from robot_agent.brain import AiboBrain, denormalize_motion, normalize_motion
from robot_agent.cbr import Casebase, Provenance
from team_runtime.messages import GameState
from team_runtime.specs import load_pitch, load_robot

ROBOT = load_robot("aibo-ers7")
PITCH = load_pitch("four-legged")
ME = ("blue", 1)
REACHED_M = 0.28  #: centre distance robot-ball counted as "reached": half length + ball radius + kick reach, m


def ball_distance(sim: FieldSimulation) -> float:
    t = sim.truth()
    r = next(x for x in t.robots if (x.team, x.number) == ME)
    return math.hypot(r.pose.x - t.ball_x, r.pose.y - t.ball_y)


def run_episode(brain: AiboBrain, scenario: str, seed: int, max_s: float = 20.0) -> float | None:
    sim = FieldSimulation(scenario=scenario, seed=seed)
    brain.reset()
    for _ in range(int(max_s * 30)):
        p = sim.perceptions()[ME]
        sim.step({ME: brain.step(p, sim.state)})
        if ball_distance(sim) < REACHED_M:
            return sim.sim_time
    return None


def test_motion_normalization_round_trips_through_walk_limits():
    m = normalize_motion(0.15, -0.075, 0.75, ROBOT)
    assert m.as_tuple() == pytest.approx((0.5, 0.5, -0.5))
    assert denormalize_motion(m, ROBOT) == pytest.approx((0.15, -0.075, 0.75))
    assert normalize_motion(-0.2, 0.0, 0.0, ROBOT).translation == -1.0  # backward limit
    assert normalize_motion(9.0, 0.0, 0.0, ROBOT).translation == 1.0  # clipped


def test_demonstration_records_at_4hz_votes_on_close_and_then_plays(tmp_path):
    db = tmp_path / "cb.sqlite"
    demo = AiboBrain(ROBOT, PITCH, "blue", 1, mode="demonstrate", casebase=db)
    sim = FieldSimulation(scenario="p1_ball_alone", seed=3)
    demo.reset()
    for _ in range(int(4.0 * 30)):  # 4 s of simulated time at 30 Hz
        p = sim.perceptions()[ME]
        sim.step({ME: demo.step(p, sim.state)})
    assert demo.recorded == pytest.approx(16, abs=1)  # 4 Hz of simulated time, not 30
    for seed in (4, 5, 6, 7):
        assert run_episode(demo, "p1_ball_alone", seed) is not None  # the expert reaches the ball
    recorded = demo.recorded
    demo.close()
    cb = Casebase.open(db, "seek_ball")
    assert 0 < len(cb) <= recorded  # majority vote merged equal discretized inputs
    assert all(c.provenance is Provenance.DEMONSTRATION for c in cb)
    assert len(cb.vote().removed_ids) == 0  # nothing left to merge
    cb.close()
    player = AiboBrain(ROBOT, PITCH, "blue", 1, mode="play", casebase=db)
    times = [run_episode(player, "p1_ball_alone", seed) for seed in (101, 102, 103, 104)]
    assert sum(t is not None for t in times) >= 3, times
    assert player.last_decision is not None and player.last_decision.lower[0].retrieval is not None
    player.close()


def test_learning_by_own_experience_retains_and_persists_cases(tmp_path):
    db = tmp_path / "cb.sqlite"
    brain = AiboBrain(ROBOT, PITCH, "blue", 1, mode="learn", casebase=db)
    for seed in range(3):
        run_episode(brain, "p1_ball_alone", seed, max_s=10.0)
    retained = brain.learners["seek_ball"].retained
    events = brain.learners["seek_ball"].events
    assert retained >= 1, events
    assert all(e.eta > brain.hierarchy.module("seek_ball").casebase.config.eta_threshold for e in events if e.retained)
    n = len(brain.hierarchy.module("seek_ball").casebase)
    # persisted at once: another reader sees them before the brain closes
    other = Casebase.open(db, "seek_ball")
    # (less those forgotten again: an episode that never reached the ball forgets the cases retained in it)
    kept = retained - brain.learners["seek_ball"].forgotten
    assert len(other) == n and sum(c.provenance is Provenance.OWN_EXPERIENCE for c in other) == kept >= 1
    other.close()
    brain.close()


def test_not_playing_means_standing_still():
    brain = AiboBrain(ROBOT, PITCH, "blue", 1, mode="learn")
    sim = FieldSimulation(scenario="p1_ball_alone", seed=1)
    cmd = brain.step(sim.perceptions()[ME], GameState.SET)
    assert (cmd.forward, cmd.strafe, cmd.turn, cmd.kick) == (0.0, 0.0, 0.0, None)
    brain.close()


def test_brain_refuses_someone_elses_perception():
    brain = AiboBrain(ROBOT, PITCH, "blue", 2, mode="play")
    sim = FieldSimulation(scenario="p1_ball_alone", seed=1)
    with pytest.raises(ValueError, match="blue/1"):
        brain.step(sim.perceptions()[ME])
    brain.close()


def test_stats_report_each_parts_cost_per_step():
    """``stats()["parts_ms"]``: {part: {"p50", "p99"}} in ms for the parts of the mode (bench/match.py reads it)."""
    brain = AiboBrain(ROBOT, PITCH, "blue", 1, mode="learn")
    sim = FieldSimulation(scenario="p1_ball_rival", seed=2)
    for _ in range(40):
        p = sim.perceptions()[ME]
        sim.step({ME: brain.step(p, sim.state)})
    s = brain.stats()
    parts = s["parts_ms"]
    assert set(parts) == {"RobotFit", "BallTracker", "World", "SituationFeatures", "Hierarchy", "ActiveVision", "MotionCommand", "ExperienceLearner"}
    for name, lat in parts.items():
        assert set(lat) == {"p50", "p99"} and 0.0 < lat["p50"] <= lat["p99"], name
    assert sum(v["p50"] for v in parts.values()) <= 1.5 * s["step_ms"]["p99"]
    brain.close()
    demo = AiboBrain(ROBOT, PITCH, "blue", 1, mode="demonstrate")
    sim.reset()
    for _ in range(10):
        p = sim.perceptions()[ME]
        sim.step({ME: demo.step(p, sim.state)})
    assert set(demo.stats()["parts_ms"]) == {"RobotFit", "BallTracker", "World", "ScriptedExpert", "Recorder"}
    demo.close()


def test_each_seen_robot_is_fitted_once_per_frame(monkeypatch):
    """The occlusion test and the world model share one robot fit per blob (the world fits nothing itself)."""
    import robot_agent.brain as brain_mod
    import robot_agent.world as world_mod

    calls = {"brain": 0, "world": 0}
    real = brain_mod.robot_from_image

    def counting(where):
        def fit(*a, **k):
            calls[where] += 1
            return real(*a, **k)
        return fit

    monkeypatch.setattr(brain_mod, "robot_from_image", counting("brain"))
    monkeypatch.setattr(world_mod, "robot_from_image", counting("world"))
    brain = AiboBrain(ROBOT, PITCH, "blue", 1, mode="play")
    sim = FieldSimulation(scenario="p1_ball_two_rivals", seed=5)
    blobs = 0
    for _ in range(30):
        p = sim.perceptions()[ME]
        blobs += sum(1 for o in p.objects if o.kind.value in ("mate", "rival"))
        sim.step({ME: brain.step(p, sim.state)})
    brain.close()
    assert blobs > 0 and calls == {"brain": blobs, "world": 0}


def test_a_learning_brain_judges_each_episode_by_the_nearest_its_ball_estimate_came(monkeypatch):
    brain = AiboBrain(ROBOT, PITCH, "blue", 1, mode="learn")
    judged: list[tuple[str, float, float]] = []
    for lr in brain.learners.values():
        monkeypatch.setattr(lr, "episode_over", lambda t, d, m=lr.module: judged.append((m, t, d)) or [])
    sim = FieldSimulation(scenario="p1_ball_alone", seed=1)
    brain.reset()
    assert judged == []  # no step since the last judgment: nothing to judge
    nearest, last = math.inf, None
    for _ in range(90):
        p = sim.perceptions()[ME]
        sim.step({ME: brain.step(p, sim.state)})
        est = brain.tracker.estimate
        if est is not None and not est.lost:
            nearest = min(nearest, math.hypot(est.x, est.y))
        last = p.sim_time
    brain.reset()  # the field server starts the next episode: the last one is judged once, by every learner
    assert sorted(m for m, _, _ in judged) == sorted(brain.learners)
    assert all(t == last and d == pytest.approx(nearest) for _, t, d in judged) and math.isfinite(nearest)
    brain.end_episode()
    assert len(judged) == len(brain.learners)
    brain.close()
