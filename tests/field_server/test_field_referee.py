"""Referee: goals and score, SPL out-of-bounds placement, game states, kick-off, full time, penalties."""

from __future__ import annotations

import math

import pytest

from field_server.config import load_config
from field_server.sim import FieldSimulation
from team_runtime.messages import Command, GameState, Kick
from team_runtime.specs import load_pitch, load_robot

B1, R1 = ("blue", 1), ("red", 1)


def quiet(pitch="spl", robots=(("blue", 1, "nao"), ("red", 1, "nao")), scenario=None, overrides=None, seed=0):
    cfg = load_config(noise=False, overrides=overrides)
    if scenario is not None:
        return FieldSimulation(scenario=scenario, config=cfg, seed=seed)
    return FieldSimulation(load_pitch(pitch), robots=[(t, n, load_robot(m)) for t, n, m in robots], config=cfg, seed=seed)


def kinds(events, kind):
    return [e for e in events if e.kind == kind]


def roll_until(sim, cond, ticks=300):
    for _ in range(ticks):
        if cond():
            return True
        sim.step()
    return cond()


def test_a_ball_wholly_over_the_goal_line_between_the_posts_scores_for_the_attackers():
    sim = quiet()
    assert sim.state is GameState.PLAYING  # free play
    sim.place(ball=(4.2, 0.3, 1.0, 0.0), robots={B1: (0.0, 2.0, 0.0), R1: (0.0, -2.0, math.pi)})
    sim.events()
    assert roll_until(sim, lambda: sim.score == (1, 0), 60)
    (goal,) = kinds(sim.events(), "goal")
    assert goal.team == "blue" and goal.score_blue == 1
    # free play: kick-off for the team that conceded, after READY and SET
    assert sim.state is GameState.READY
    rc = sim.cfg.referee
    roll_until(sim, lambda: sim.state is GameState.SET, int(rc.ready_s * 30) + 2)
    tr = sim.truth()
    assert (tr.ball_x, tr.ball_y) == (0.0, 0.0)
    poses = {(r.team, r.number): r.pose for r in tr.robots}
    assert poses[R1].x == pytest.approx(rc.kickoff_distance) and poses[R1].theta == pytest.approx(-math.pi)  # red kicks off
    assert poses[B1].x < 0.0
    roll_until(sim, lambda: sim.state is GameState.PLAYING, int(rc.set_s * 30) + 2)
    (ko,) = kinds(sim.events(), "kickoff")
    assert ko.team == "red"


def test_red_scores_at_the_minus_x_goal_and_a_ball_on_the_line_is_no_goal():
    sim = quiet()
    sim.place(ball=(-4.2, -0.2, -1.0, 0.0), robots={B1: (0.0, 2.0, 0.0), R1: (0.0, -2.0, math.pi)})
    assert roll_until(sim, lambda: sim.score == (0, 1), 60)
    sim = quiet()
    r = sim.pitch.ball_radius
    sim.place(ball=(sim.pitch.half_length + 0.9 * r, 0.0), robots={B1: (0.0, 2.0, 0.0), R1: (0.0, -2.0, math.pi)})
    sim.run(30)
    assert sim.score == (0, 0) and not kinds(sim.events(), "goal")


def test_in_a_training_scenario_a_goal_finishes_the_episode():
    sim = quiet(scenario="p2_goal_score")
    sim.place(ball=(4.3, 0.0, 1.0, 0.0), robots={B1: (2.0, 0.0, 0.0), R1: (4.2, 1.5, math.pi)})
    assert roll_until(sim, lambda: sim.state is GameState.FINISHED, 30)
    assert sim.score == (1, 0)
    # nothing moves any more
    x = sim.truth().robots[0].pose.x
    sim.run(10, {B1: Command(sim.tick, "blue", 1, 0.25, 0.0, 0.0, 0.0, 0.0)})
    assert sim.truth().robots[0].pose.x == pytest.approx(x)


def _kick_out(sim, kicker, at, heading, kick=Kick.STRAIGHT):
    x, y = at
    c, s = math.cos(heading), math.sin(heading)
    other = R1 if kicker == B1 else B1
    sim.place(ball=(x + 0.17 * c, y + 0.17 * s), robots={kicker: (x, y, heading), other: (0.0, 0.0, 0.0)})
    sim.events()
    sim.step({kicker: Command(sim.tick, kicker[0], kicker[1], 0.0, 0.0, 0.0, 0.0, 0.0, kick)})
    assert roll_until(sim, lambda: any(e.kind == "out" for e in sim.referee.events), 150)
    return [e for e in sim.events() if e.kind == "out"][0]


def test_spl_kick_in_goes_to_the_opponents_of_the_last_toucher_on_the_touch_line():
    sim = quiet()
    ev = _kick_out(sim, B1, (1.0, 2.2), math.pi / 2)
    tr = sim.truth()
    assert ev.team == "red" and "kick_in" in ev.detail
    assert tr.ball_y == pytest.approx(sim.pitch.half_width)
    assert tr.ball_x == pytest.approx(1.0, abs=0.02)  # where it left
    assert (tr.ball_vx, tr.ball_vy) == (0.0, 0.0)
    assert sim.state is GameState.PLAYING


def test_spl_goal_line_out_goal_kick_or_corner_kick():
    sim = quiet()
    rc = sim.cfg.referee
    L2, W2 = sim.pitch.half_length, sim.pitch.half_width
    # blue (attacking +x) puts it over the +x goal line beside the goal: goal kick for red
    ev = _kick_out(sim, B1, (3.5, 1.6), 0.0)
    tr = sim.truth()
    assert ev.team == "red" and "goal_kick" in ev.detail
    assert (tr.ball_x, tr.ball_y) == pytest.approx((L2 - rc.goal_area_length, rc.goal_area_width / 2))
    # red (defending +x) puts it over its own goal line: corner kick for blue
    sim = quiet()
    ev = _kick_out(sim, R1, (3.5, -1.6), 0.0)
    tr = sim.truth()
    assert ev.team == "blue" and "corner_kick" in ev.detail
    assert (tr.ball_x, tr.ball_y) == pytest.approx((L2, -W2))


def test_the_four_legged_field_has_walls_and_no_outs():
    sim = quiet("four-legged", robots=(("blue", 1, "aibo-ers7"),))
    sim.place(ball=(1.0, 1.5, 0.3, 2.0), robots={B1: (-2.0, -1.0, 0.0)})
    sim.events()
    sim.run(120)
    tr = sim.truth()
    assert abs(tr.ball_y) < sim.pitch.half_width and not kinds(sim.events(), "out")
    sim.place(ball=(2.4, 0.1, 1.0, 0.0))
    assert roll_until(sim, lambda: sim.score == (1, 0), 40)


def test_match_flow_initial_ready_set_playing_and_full_time():
    sim = quiet(scenario="match_3v3", overrides={"referee": {"match_duration_s": 2.0}})
    rc = sim.cfg.referee
    assert sim.state is GameState.INITIAL
    seen = [sim.state]
    start_pose = sim.truth().robots[0].pose
    moving = {rid: Command(0, rid[0], rid[1], 0.3, 0.0, 0.0, 0.0, 0.0) for rid in sim.ids}
    times = {}
    for _ in range(int(30 * (rc.initial_s + rc.ready_s + rc.set_s + 2.0)) + 10):
        if sim.state in (GameState.INITIAL, GameState.SET):
            before = sim.truth().robots[0].pose
            sim.step(moving)
            if sim.state is seen[-1]:
                assert sim.truth().robots[0].pose.x == pytest.approx(before.x)  # no walking in INITIAL and SET
        else:
            sim.step(moving)
        if sim.state is not seen[-1]:
            seen.append(sim.state)
            times[sim.state] = sim.sim_time
            if sim.state is GameState.SET:
                tr = sim.truth()
                want = sim.kickoff_poses("blue")
                for r in tr.robots:
                    assert (r.pose.x, r.pose.y) == pytest.approx(want[(r.team, r.number)][:2])
    assert seen == [GameState.INITIAL, GameState.READY, GameState.SET, GameState.PLAYING, GameState.FINISHED]
    assert times[GameState.READY] == pytest.approx(rc.initial_s, abs=0.04)
    assert times[GameState.SET] - times[GameState.READY] == pytest.approx(rc.ready_s, abs=0.04)
    assert times[GameState.FINISHED] - times[GameState.PLAYING] == pytest.approx(2.0, abs=0.04)
    assert start_pose is not None
    ev = sim.events()
    assert [e.kind for e in ev].count("state") == 4 and kinds(ev, "kickoff")[0].team == "blue"


def test_kickoff_formation_is_in_the_own_half_and_mirrored():
    sim = quiet(scenario="match_5v5")
    poses = sim.kickoff_poses("red")
    for (team, n), (x, y, th) in poses.items():
        assert (x < 0) if team == "blue" else (x > 0)
        assert abs(y) <= sim.pitch.half_width
    assert poses[("red", 5)] == pytest.approx((sim.cfg.referee.kickoff_distance, 0.0, math.pi))
    assert poses[("blue", 1)][0] == pytest.approx(-poses[("red", 1)][0])


def test_a_robot_leaving_the_spl_field_is_penalized_and_returns_later():
    sim = quiet(scenario="match_5v5", overrides={"referee": {"penalty_s": 1.0, "initial_s": 0.0, "ready_s": 0.0, "set_s": 0.0}})
    roll_until(sim, lambda: sim.state is GameState.PLAYING, 10)
    rid = ("blue", 3)
    sim.place(robots={rid: (-1.0, sim.pitch.half_width + 0.8, 0.0)})
    sim.events()
    sim.step()
    tr = sim.truth()
    r = [x for x in tr.robots if (x.team, x.number) == rid][0]
    assert r.penalized
    pen = [e for e in sim.events() if "penalty" in e.detail]
    assert pen and pen[0].team == "blue" and "blue/3" in pen[0].detail
    roll_until(sim, lambda: not sim.truth().robots[2].penalized, 40)
    r = sim.truth().robots[2]
    assert not r.penalized
    assert r.pose.x == pytest.approx(-sim.cfg.referee.penalty_reentry_x)
    assert abs(r.pose.y) == pytest.approx(sim.pitch.half_width)
