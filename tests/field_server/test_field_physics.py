"""Field server pure core: ball physics, robot walk model, odometry, head, kicks (no Zenoh)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from field_server.config import load_config
from field_server.sim import FieldSimulation
from team_runtime.messages import Command, Kick
from team_runtime.specs import load_pitch, load_robot

B1 = ("blue", 1)


def cmd(rid=B1, fwd=0.0, strafe=0.0, turn=0.0, pan=0.0, nod=0.0, kick=None, tick=0):
    return Command(tick, rid[0], rid[1], fwd, strafe, turn, pan, nod, kick)


def quiet_sim(pitch="spl", robots=(("blue", 1, "nao"),), overrides=None, seed=0):
    return FieldSimulation(load_pitch(pitch), robots=[(t, n, load_robot(m)) for t, n, m in robots], config=load_config(noise=False, overrides=overrides), seed=seed)


def speed(tr):
    return math.hypot(tr.ball_vx, tr.ball_vy)


# ---------------------------------------------------------------- ball


@pytest.mark.parametrize("decel", [0.35, 0.8])
def test_ball_speed_decays_at_the_configured_rate(decel):
    sim = quiet_sim(overrides={"physics": {"ball_deceleration_m_s2": decel}})
    sim.place(ball=(-3.0, 0.0, 2.0, 0.0), robots={B1: (0.0, 2.5, 0.0)})
    x0, v0 = -3.0, 2.0
    for _ in range(60):
        sim.step()
        tr = sim.truth()
        t = sim.sim_time
        assert speed(tr) == pytest.approx(v0 - decel * t, abs=1e-9)
        # position: v0 t - a t^2 / 2, up to the step discretisation a t dt / 2
        assert abs(tr.ball_x - (x0 + v0 * t - 0.5 * decel * t * t)) <= 0.5 * decel * t / sim.step_hz + 1e-9
        assert tr.ball_y == pytest.approx(0.0, abs=1e-12)


def test_ball_comes_to_rest_after_v0_squared_over_2a():
    sim = quiet_sim()
    a = sim.cfg.physics.ball_deceleration
    sim.place(ball=(-3.5, -1.0, 1.2, 0.0), robots={B1: (0.0, 2.5, 0.0)})
    for _ in range(int(30 * (1.2 / a + 1))):
        sim.step()
    tr = sim.truth()
    assert speed(tr) == 0.0
    assert tr.ball_x - (-3.5) == pytest.approx(1.2**2 / (2 * a), abs=1.2 / sim.step_hz)


def test_ball_bounces_off_the_four_legged_wall_with_the_configured_restitution():
    sim = quiet_sim("four-legged", robots=(("blue", 1, "aibo-ers7"),))
    sim.place(ball=(1.0, 1.0, 0.0, 1.5), robots={B1: (-2.0, -1.5, 0.0)})
    before = None
    for _ in range(60):
        vy = sim.truth().ball_vy
        if vy < 0:
            break
        before = vy
        sim.step()
    after = -sim.truth().ball_vy
    e = sim.cfg.physics.restitution_wall
    # within one tick of rolling resistance around the impact
    assert after == pytest.approx(e * before, abs=sim.cfg.physics.ball_deceleration / 30 * 2)
    assert abs(sim.truth().ball_y) < sim.pitch.half_width


def test_a_walking_robot_pushes_the_ball_ahead_dribbling():
    sim = quiet_sim()
    sim.place(ball=(-2.75, 0.0), robots={B1: (-3.0, 0.0, 0.0)})
    sim.run(90, {B1: cmd(fwd=0.25)})
    tr = sim.truth()
    robot = tr.robots[0].pose
    assert tr.ball_x > -2.75 + 0.4  # the ball travelled with the robot
    assert tr.ball_x > robot.x  # and stays in front of it
    assert abs(tr.ball_y) < 0.1


def test_two_robots_walking_into_each_other_stop_and_the_referee_reports_a_collision():
    r1 = ("red", 1)
    sim = quiet_sim(robots=(("blue", 1, "nao"), ("red", 1, "nao")))
    sim.place(ball=(0.0, 2.5), robots={B1: (-0.5, 0.0, 0.0), r1: (0.5, 0.0, math.pi)})
    sim.events()
    sim.run(120, {B1: cmd(B1, fwd=0.25), r1: cmd(r1, fwd=0.25)})
    tr = sim.truth()
    xb, xr = tr.robots[0].pose.x, tr.robots[1].pose.x
    length = load_robot("nao").body.length
    assert xr - xb >= length - 0.02  # they did not pass through each other
    assert xb > -0.5 + 0.3 and xr < 0.5 - 0.3  # but they did walk until they met
    kinds = [e.kind for e in sim.events()]
    assert "collision" in kinds


# ---------------------------------------------------------------- walk model


@pytest.mark.parametrize("model", ["nao", "aibo-ers7"])
@pytest.mark.parametrize(
    "axis,value,limit",
    [("fwd", 10.0, "forward_max"), ("fwd", -10.0, "backward_max"), ("strafe", 10.0, "strafe_max"), ("strafe", -10.0, "strafe_max"), ("turn", 10.0, "turn_max")],
)
def test_a_robot_commanded_beyond_its_limits_moves_at_its_limits(model, axis, value, limit):
    spec = load_robot(model)
    sim = quiet_sim(robots=(("blue", 1, model),))
    sim.place(ball=(4.0, 2.5), robots={B1: (0.0, 0.0, 0.0)})
    sim.run(60, {B1: cmd(**{axis: value})})  # 2 s: the ramp is over
    p0 = sim.truth().robots[0].pose
    t0 = sim.sim_time
    sim.run(30)
    p1 = sim.truth().robots[0].pose
    dt = sim.sim_time - t0
    expected = getattr(spec.walk, limit)
    if axis == "turn":
        got = ((p1.theta - p0.theta) % (2 * math.pi)) / dt
    else:
        got = math.hypot(p1.x - p0.x, p1.y - p0.y) / dt
    assert got == pytest.approx(expected, rel=1e-6)


def test_acceleration_is_limited():
    """The walk engine gains at most linear_accel * dt per control tick of dt."""
    spec = load_robot("nao")
    sim = quiet_sim()
    sim.place(ball=(4.0, 2.5), robots={B1: (0.0, 0.0, 0.0)})
    x, t = 0.0, 0.0
    for _ in range(24):
        sim.step({B1: cmd(fwd=10.0)})
        x1, t1 = sim.truth().robots[0].pose.x, sim.sim_time
        v = (x1 - x) / (t1 - t)  # the speed held over this tick
        assert v == pytest.approx(min(spec.walk.linear_accel * t1, spec.walk.forward_max), rel=1e-9)
        x, t = x1, t1
    assert v == pytest.approx(spec.walk.forward_max)


@pytest.mark.parametrize("strafe_frac,turn_deg_per_m", [(0.1, 0.0), (-0.05, 0.0), (0.0, 20.0), (0.0, -10.0)])
def test_the_biased_robot_drifts_by_the_configured_amount(strafe_frac, turn_deg_per_m):
    over = {"robot": {"blue/1": {"bias_strafe_frac": strafe_frac, "bias_turn_deg_per_m": turn_deg_per_m}}}
    sim = quiet_sim(overrides=over)
    sim.place(ball=(4.0, 2.5), robots={B1: (-3.0, 0.0, 0.0)})
    odo = np.zeros(3)
    for _ in range(150):  # 5 s straight ahead
        sim.step({B1: cmd(fwd=0.2)})
        p = sim.perceptions()[B1]
        odo += (p.odom_dx, p.odom_dy, p.odom_dtheta)
    pose = sim.truth().robots[0].pose
    walked = odo[0]  # the walk engine's own account: straight, 0.2 m/s after the ramp
    assert walked == pytest.approx(0.2 * 5.0 - 0.2**2 / (2 * 0.5), abs=0.01)
    assert odo[1] == pytest.approx(0.0, abs=1e-12) and odo[2] == pytest.approx(0.0, abs=1e-12)  # odometry does not see the limp
    if turn_deg_per_m == 0.0:
        assert pose.y == pytest.approx(strafe_frac * (pose.x + 3.0), rel=1e-9, abs=1e-12)
        assert pose.theta == pytest.approx(0.0, abs=1e-12)
    else:
        assert pose.theta == pytest.approx(math.radians(turn_deg_per_m) * walked, rel=1e-6)


def test_set_bias_and_scenario_bias_reach_the_walk():
    sim = quiet_sim()
    sim.set_bias(B1, strafe_frac=0.2)
    sim.place(ball=(4.0, 2.5), robots={B1: (-3.0, 0.0, 0.0)})
    sim.run(60, {B1: cmd(fwd=0.2)})
    pose = sim.truth().robots[0].pose
    assert pose.y == pytest.approx(0.2 * (pose.x + 3.0), rel=1e-9)


def test_noise_free_odometry_integrates_to_the_true_pose():
    sim = quiet_sim()
    sim.place(ball=(4.0, 2.5), robots={B1: (-1.0, -1.0, 0.3)})
    x, y, th = -1.0, -1.0, 0.3
    rng = np.random.default_rng(5)
    for k in range(200):
        if k % 20 == 0:
            f, s, w = rng.uniform(-0.15, 0.25), rng.uniform(-0.2, 0.2), rng.uniform(-1.5, 1.5)
        sim.step({B1: cmd(fwd=f, strafe=s, turn=w)})
        p = sim.perceptions()[B1]
        c, sn = math.cos(th), math.sin(th)
        x, y, th = x + c * p.odom_dx - sn * p.odom_dy, y + sn * p.odom_dx + c * p.odom_dy, th + p.odom_dtheta
    pose = sim.truth().robots[0].pose
    assert (x, y) == pytest.approx((pose.x, pose.y), abs=1e-9)
    assert math.remainder(th - pose.theta, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_odometry_drift_and_noise_follow_the_configuration():
    sim = quiet_sim(overrides={"odometry": {"drift_deg_per_m": 3.0}})
    sim.place(ball=(4.0, 2.5), robots={B1: (-3.0, 0.0, 0.0)})
    dth = 0.0
    dist = 0.0
    for _ in range(90):
        sim.step({B1: cmd(fwd=0.2)})
        p = sim.perceptions()[B1]
        dth += p.odom_dtheta
        dist += math.hypot(p.odom_dx, p.odom_dy)
    assert dth == pytest.approx(math.radians(3.0) * dist, rel=1e-9)
    assert sim.truth().robots[0].pose.theta == pytest.approx(0.0, abs=1e-12)
    noisy = FieldSimulation(load_pitch("spl"), robots=[("blue", 1, load_robot("nao"))], seed=3)
    noisy.place(ball=(4.0, 2.5), robots={B1: (-3.0, 0.0, 0.0)})
    errs = []
    for _ in range(60):
        noisy.step({B1: cmd(fwd=0.2)})
        p = noisy.perceptions()[B1]
        errs.append(p.odom_dy)
    sigma = noisy.cfg.odometry.trans_noise_frac * 0.2 / 30
    assert 0.3 * sigma < np.std(errs[30:]) < 3 * sigma


def test_the_head_moves_at_its_maximum_speed_and_stops_at_its_limits():
    spec = load_robot("nao")
    sim = quiet_sim()
    sim.place(ball=(4.0, 2.5), robots={B1: (0.0, 0.0, 0.0)})
    sim.step({B1: cmd(pan=3.0, nod=-3.0)})
    dt = sim.sim_time
    h = sim.truth().robots[0]
    assert h.head_pan == pytest.approx(spec.head.max_speed * dt)
    assert h.head_nod == pytest.approx(max(spec.head.nod_min, -spec.head.max_speed * dt))
    sim.run(30)
    h = sim.truth().robots[0]
    assert (h.head_pan, h.head_nod) == pytest.approx((spec.head.pan_max, spec.head.nod_min))
    assert sim.perceptions()[B1].head_pan == pytest.approx(spec.head.pan_max)


# ---------------------------------------------------------------- kicks


@pytest.mark.parametrize("kick", list(Kick))
def test_a_kick_in_reach_sends_the_ball_along_its_primitive(kick):
    sim = quiet_sim()
    prim = sim.cfg.model("nao").kicks[kick]
    sim.place(ball=(0.17, 0.0), robots={B1: (0.0, 0.0, 0.0)})
    assert sim.ball_in_reach(B1)
    sim.step({B1: cmd(kick=kick)})
    tr = sim.truth()
    assert math.atan2(tr.ball_vy, tr.ball_vx) == pytest.approx(prim.angle, abs=1e-9)
    assert speed(tr) == pytest.approx(prim.speed - sim.cfg.physics.ball_deceleration * sim.sim_time, abs=1e-9)
    assert sim.stats["kicks"] == 1


def test_a_kick_out_of_reach_does_nothing_and_a_kicking_robot_stands():
    sim = quiet_sim()
    sim.place(ball=(0.6, 0.0), robots={B1: (0.0, 0.0, 0.0)})
    assert not sim.ball_in_reach(B1)
    sim.step({B1: cmd(kick=Kick.STRAIGHT)})
    assert speed(sim.truth()) == 0.0 and sim.stats["kicks_missed"] == 1
    # beside the robot is not in front of it either
    sim.place(ball=(0.0, 0.3), robots={B1: (0.0, 0.0, 0.0)})
    assert not sim.ball_in_reach(B1)
    # in reach: the kick acts, then the robot stands for the kick's duration despite walk commands
    sim.place(ball=(0.16, 0.02), robots={B1: (0.0, 0.0, 0.0)})
    sim.step({B1: cmd(fwd=0.25, kick=Kick.STRAIGHT)})
    x_after_kick = sim.truth().robots[0].pose.x
    dur = sim.cfg.model("nao").kick_duration
    sim.run(int(dur * 30) - 2, {B1: cmd(fwd=0.25)})
    assert sim.truth().robots[0].pose.x == pytest.approx(x_after_kick, abs=1e-9)
    sim.run(20)
    assert sim.truth().robots[0].pose.x > x_after_kick + 0.01  # walking again afterwards
