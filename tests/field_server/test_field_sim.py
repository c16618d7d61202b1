"""FieldSimulation facade: determinism, scenarios, commands, kick oracle, configuration, messages."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from field_server.config import ConfigError, load_config
from field_server.scenario import ScenarioError, load_scenario, parse_scenario, shipped_scenarios
from field_server.sim import CommandError, FieldSimulation
from team_runtime import codec
from team_runtime.messages import Command, GameState, Kick, ObjectKind, Perception, Truth
from team_runtime.specs import load_pitch, load_robot

B1, B2, R1 = ("blue", 1), ("blue", 2), ("red", 1)

PAPER_SCENARIOS = ["p1_ball_alone", "p1_ball_rival", "p1_ball_two_rivals", "p1_ball_rival_mate", "p1_ball_behind_rival", "p2_goal_score", "p2_dribble"]


def random_commands(sim, rng):
    out = {}
    for team, n in sim.ids:
        kick = list(Kick)[rng.integers(5)] if rng.random() < 0.05 else None
        out[(team, n)] = Command(sim.tick, team, n, *rng.uniform(-0.4, 0.4, 2), rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(-0.3, 0.5), kick)
    return out


def trace(seed, ticks, perceive=False):
    sim = FieldSimulation(scenario="p1_ball_rival_mate", seed=seed)
    rng = np.random.default_rng(99)
    out = []
    for _ in range(ticks):
        if perceive:
            sim.perceptions()
        out.append(sim.truth())
        sim.step(random_commands(sim, rng) if sim.tick % 10 == 0 else None)
    out.append(sim.truth())
    return out, sim


def test_same_seed_gives_an_identical_truth_trace_over_1000_ticks():
    a, sa = trace(5, 1000)
    b, _ = trace(5, 1000, perceive=True)  # computing perceptions never changes the pitch
    assert a == b
    assert sa.stats["kicks"] + sa.stats["kicks_missed"] > 0  # kicks were part of it
    c, _ = trace(6, 1000)
    assert a[0] != c[0] and a[-1] != c[-1]
    moved = math.hypot(a[-1].robots[0].pose.x - a[0].robots[0].pose.x, a[-1].robots[0].pose.y - a[0].robots[0].pose.y)
    assert moved > 0.05  # the trace is not trivially still


def test_same_seed_same_perceptions_and_reset_with_seed_reproduces():
    s1 = FieldSimulation(scenario="p1_ball_two_rivals", seed=3)
    s2 = FieldSimulation(scenario="p1_ball_two_rivals", seed=3)
    for _ in range(50):
        assert s1.perceptions() == s2.perceptions()
        c = {B1: Command(s1.tick, "blue", 1, 0.2, 0.0, 0.5, 0.3, 0.2)}
        s1.step(c)
        s2.step(c)
    first = s1.truth()
    s1.reset(seed=3)
    again = s1.truth()
    s1.reset()  # no seed: the streams go on, a new episode
    other = s1.truth()
    s2.reset(seed=3)
    assert again == s2.truth() and again.tick == 0
    assert other.robots[0].pose != again.robots[0].pose
    assert first.tick == 50


@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_shipped_scenario_starts_and_its_messages_encode(name):
    sim = FieldSimulation(scenario=name, seed=1)
    sc = load_scenario(name)
    assert sim.pitch.name == sc.pitch
    assert set(sim.ids) == {(r.team, r.number) for r in sc.robots}
    for _ in range(3):
        for p in sim.perceptions().values():
            assert codec.decode(codec.encode(p), Perception) == p
        assert codec.decode(codec.encode(sim.truth()), Truth) == sim.truth()
        sim.step()
    events = sim.events()
    assert events and events[0].kind == "scenario"
    for e in events:
        assert codec.decode(codec.encode(e)) == e


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_paper_scenarios_draw_valid_random_starts(name):
    sim = FieldSimulation(scenario=name, seed=2)
    L2, W2 = sim.pitch.half_length, sim.pitch.half_width
    starts = set()
    for k in range(25):
        sim.reset()
        tr = sim.truth()
        starts.add(round(tr.ball_x, 6))
        assert abs(tr.ball_x) <= L2 and abs(tr.ball_y) <= W2
        poses = {(r.team, r.number): r.pose for r in tr.robots}
        for rid, p in poses.items():
            assert abs(p.x) <= L2 and abs(p.y) <= W2
            assert math.hypot(p.x - tr.ball_x, p.y - tr.ball_y) >= sim.footprint[rid] + sim.pitch.ball_radius
        ids = list(poses)
        for i, a in enumerate(ids):
            for b in ids[i + 1 :]:
                assert math.hypot(poses[a].x - poses[b].x, poses[a].y - poses[b].y) >= sim.footprint[a] + sim.footprint[b]
        learner = poses[B1]
        if name == "p1_ball_behind_rival":
            r = poses[R1]
            # the rival stands on the straight path from the learner to the ball
            ux, uy = tr.ball_x - learner.x, tr.ball_y - learner.y
            n = math.hypot(ux, uy)
            along = ((r.x - learner.x) * ux + (r.y - learner.y) * uy) / n**2
            lateral = abs((r.x - learner.x) * uy - (r.y - learner.y) * ux) / n
            assert 0.55 - 1e-9 <= along <= 0.8 + 1e-9 and lateral <= 0.05 + 1e-9
        if name in ("p2_goal_score", "p2_dribble"):
            assert sim.ball_in_reach(B1)  # the ball is at the attacker's feet
            goal_dir = math.atan2(-learner.y, L2 - learner.x)
            assert abs(math.remainder(learner.theta - goal_dir, 2 * math.pi)) <= math.radians(25) + 1e-9
        if name == "p2_goal_score":
            g = poses[R1]
            assert 4.05 <= g.x <= 4.35 and abs(g.y) <= 0.5
        if name.startswith("p1"):
            assert sim.pitch.name == "four-legged"
    assert len(starts) == 25  # each reset is a new draw


def test_reset_to_another_scenario_changes_the_roster_but_not_the_pitch():
    sim = FieldSimulation(scenario="p1_ball_alone", seed=1)
    assert sim.ids == (B1,)
    sim.reset("p1_ball_rival_mate")
    assert set(sim.ids) == {B1, R1, B2}
    assert set(sim.perceptions()) == set(sim.ids)
    with pytest.raises(ScenarioError, match="pitch"):
        sim.reset("p2_goal_score")


def test_bad_commands_are_rejected_with_the_reason():
    sim = FieldSimulation(scenario="p1_ball_alone", seed=1)
    ok = Command(0, "blue", 1, 0.1, 0.0, 0.0, 0.0, 0.0)
    assert sim.validate_command(B1, ok) is None
    assert "unknown robot red/4" in sim.validate_command(None, Command(0, "red", 4, 0.1, 0.0, 0.0, 0.0, 0.0))
    assert "given for robot" in sim.validate_command(("blue", 2), ok)
    assert "forward" in sim.validate_command(B1, Command(0, "blue", 1, float("nan"), 0.0, 0.0, 0.0, 0.0))
    assert "head_nod" in sim.validate_command(B1, Command(0, "blue", 1, 0.0, 0.0, 0.0, 0.0, float("inf")))
    assert "Command" in sim.validate_command(B1, {"forward": 1})
    with pytest.raises(CommandError, match="unknown robot"):
        sim.step({("red", 4): Command(0, "red", 4, 0.1, 0.0, 0.0, 0.0, 0.0)})
    assert sim.tick == 0  # nothing happened


def test_a_robot_without_a_new_command_keeps_walking_and_kicks_only_once():
    sim = FieldSimulation(load_pitch("spl"), robots=[("blue", 1, load_robot("nao"))], config=load_config(noise=False), seed=0)
    sim.place(ball=(3.0, 2.0), robots={B1: (0.0, 0.0, 0.0)})
    sim.step({B1: Command(0, "blue", 1, 0.25, 0.0, 0.0, 0.0, 0.0)})
    sim.run(30)
    assert sim.truth().robots[0].pose.x > 0.15
    sim.stop(B1)
    x = sim.truth().robots[0].pose.x
    sim.run(30)
    a = sim.entries[0].spec.walk.linear_accel
    assert sim.truth().robots[0].pose.x - x == pytest.approx(0.25**2 / (2 * a), abs=0.01)  # decelerates...
    x = sim.truth().robots[0].pose.x
    sim.run(10)
    assert sim.truth().robots[0].pose.x == x  # ...and stands
    sim.place(ball=(0.17 + sim.truth().robots[0].pose.x, 0.0))
    sim.step({B1: Command(sim.tick, "blue", 1, 0.0, 0.0, 0.0, 0.0, 0.0, Kick.STRAIGHT)})
    sim.run(60)
    assert sim.stats["kicks"] == 1 and sim.stats["kicks_missed"] == 0


def test_play_kick_answers_the_oracle_question():
    sim = FieldSimulation(scenario="p2_goal_score", config=load_config(noise=False), seed=1)
    sim.place(ball=(3.17, 0.0), robots={B1: (3.0, 0.0, 0.0), R1: (4.2, 1.2, math.pi)})
    out = sim.play_kick(B1, Kick.STRAIGHT)
    assert out.kicked and out.scored == "blue" and out.state is GameState.FINISHED
    # the goalie in the way: no goal, the goalie touches the ball first
    sim.reset(seed=1)
    sim.place(ball=(3.17, 0.0), robots={B1: (3.0, 0.0, 0.0), R1: (4.15, 0.0, math.pi)})
    out = sim.play_kick(B1, Kick.STRAIGHT)
    assert out.kicked and out.scored == "" and out.first_touch == R1
    # a kick to the far left past the goalie from the right side scores
    sim.reset(seed=1)
    sim.place(ball=(3.37, -0.3), robots={B1: (3.2, -0.3, 0.0), R1: (4.15, -0.3, math.pi)})
    assert sim.play_kick(B1, Kick.STRAIGHT).scored == ""
    sim.reset(seed=1)
    sim.place(ball=(3.37, -0.3), robots={B1: (3.2, -0.3, 0.0), R1: (4.15, -0.3, math.pi)})
    assert sim.play_kick(B1, Kick.LEFT).scored == "blue"
    # out of reach: nothing happens
    sim.reset(seed=1)
    sim.place(ball=(3.6, 0.0), robots={B1: (3.0, 0.0, 0.0)})
    out = sim.play_kick(B1, Kick.STRAIGHT)
    assert not out.kicked and out.ball == pytest.approx((3.6, 0.0))


def test_perception_pose_is_noisy_localization_around_the_truth():
    sim = FieldSimulation(scenario="p1_ball_alone", seed=8)
    errs = []
    for _ in range(300):
        p = sim.perceptions()[B1].pose
        t = sim.truth().robots[0].pose
        errs.append((p.x - t.x, p.y - t.y))
        sim.step()
    e = np.array(errs)
    sigma = sim.cfg.localization.sigma_xy
    assert 0.3 * sigma < e.std() < 2.5 * sigma
    assert np.all(np.abs(e) < 6 * sigma)


def test_configuration_errors_name_the_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[physics]\nball_deceleration_m_s2 = -1.0\n")
    with pytest.raises(ConfigError, match=r"\[physics\]\.ball_deceleration_m_s2 = -1.0: must be float >= 0"):
        load_config(bad)
    bad.write_text("[camera]\nmiss_rate = 'often'\n")
    with pytest.raises(ConfigError, match=r"\[camera\]\.miss_rate = 'often': must be float"):
        load_config(bad)
    bad.write_text("[physicks]\nstep_hz = 100\n")
    with pytest.raises(ConfigError, match=r"bad.toml: unknown key physicks \(did you mean 'physics'\?\)"):
        load_config(bad)
    good = tmp_path / "good.toml"
    good.write_text('[physics]\nball_deceleration_m_s2 = 0.5\n[robot."blue/1"]\nbias_turn_deg_per_m = 5.0\n')
    cfg = load_config(good)
    assert cfg.physics.ball_deceleration == 0.5 and cfg.physics.step_hz == 100  # the rest from the defaults
    assert cfg.robots["blue/1"].bias_turn_per_m == pytest.approx(math.radians(5.0))
    with pytest.raises(ConfigError, match="blue/1 .. red/11"):
        load_config(overrides={"robot": {"green/1": {"bias_strafe_frac": 0.1}}})


def test_scenario_errors_name_the_problem():
    def parse(text):
        import tomllib

        return parse_scenario(tomllib.loads(textwrap.dedent(text)), "test.toml")

    base = '[[robots]]\nid = "blue/1"\nmodel = "nao"\n'
    with pytest.raises(ScenarioError, match="exactly one of"):
        parse(base)
    with pytest.raises(ScenarioError, match="lo <= hi"):
        parse(base + "x = [1.0, 0.0]\ny = 0.0\n")
    with pytest.raises(ScenarioError, match="unknown key"):
        parse(base + "x = 0.0\ny = 0.0\nspeed = 3\n")
    with pytest.raises(ScenarioError, match="not another robot or the ball"):
        parse(base + 'relative_to = "red/9"\ndistance = 1.0\nbearing_deg = 0.0\n')
    sc = parse(base + 'relative_to = "ball"\ndistance = 1.0\nbearing_deg = 0.0\n[ball]\nrelative_to = "blue/1"\ndistance = 1.0\nbearing_deg = 0.0\n')
    with pytest.raises(ScenarioError, match="cycle"):
        FieldSimulation(scenario=sc, pitch=load_pitch("spl"))
    with pytest.raises(ScenarioError, match="unknown scenario"):
        load_scenario("no_such_scenario")


def test_a_user_scenario_file_with_a_limping_learner(tmp_path):
    f = tmp_path / "limp.toml"
    f.write_text(
        textwrap.dedent(
            """
            name = "limp"
            pitch = "four-legged"
            [[robots]]
            id = "blue/1"
            model = "aibo-ers7"
            x = -1.0
            y = 0.0
            theta_deg = 0.0
            bias_turn_deg_per_m = 30.0
            [ball]
            x = 1.5
            y = 1.5
            """
        )
    )
    sim = FieldSimulation(scenario=f, config=load_config(noise=False), seed=0)
    sim.run(60, {B1: Command(0, "blue", 1, 0.3, 0.0, 0.0, 0.0, 0.0)})
    assert sim.truth().robots[0].pose.theta > math.radians(5)  # curves left although told to go straight
    assert [o.kind for o in sim.perceptions()[B1].objects].count(ObjectKind.BALL) <= 1
