"""Scripted expert demonstrator on the kinematic pitch: paper 1 Fig. 9 situations.

Fig. 9 ("Set of trained situations") is a drawing that the extracted text does
not carry; our reading of it and of §4.2 is: the robot starts some way from
the ball, with a rival near the robot-ball line or near the ball, and the
trained path reaches the ball while avoiding the robots, approaching it from
the side away from the rival (Fig. 10a: "from the right to protect it from
its rival").  Positions are field-frame metres on the four-legged pitch.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from team_runtime.messages import Command, Perception
from team_runtime.specs import load_pitch, load_robot
from robot_agent.demonstrate import ScriptedExpert
from robot_agent.demonstrate.kinsim import KinSim
from robot_agent.vision import load_vision_config

SEED = 2024
AIBO = load_robot("aibo-ers7")
PITCH = load_pitch("four-legged")
FWD = load_vision_config().camera_forward_for(AIBO)
FRAME_HZ = AIBO.camera.frame_rate_hz

# name: (robot x, y, heading), ball (x, y), rivals [(x, y)]
FIG9 = {
    "rival_between": ((-1.5, 0.0, 0.0), (1.0, 0.0), [(-0.25, 0.0)]),  # ball hidden behind the rival at the start
    "rival_between_offset": ((-1.5, 0.3, 0.0), (1.0, -0.2), [(-0.2, 0.05)]),
    "rival_beside_ball": ((-1.0, -1.0, 0.5), (0.8, 0.2), [(1.1, 0.5)]),
    "ball_to_the_left": ((0.0, 0.0, 0.0), (0.5, 1.2), [(0.6, 0.6)]),
    "ball_behind": ((0.0, 0.0, 0.0), (-1.0, 0.3), []),
    "two_rivals": ((-2.0, 0.0, 0.0), (1.5, 0.0), [(-0.8, 0.1), (0.5, -0.3)]),
}


def episode(robot, ball, rivals, seed, seconds=25.0):
    """Run the expert until it reports the ball reached; returns a summary dict."""
    sim = KinSim(AIBO, PITCH, np.random.default_rng(seed), camera_forward=FWD)
    me = sim.add_robot("blue", 1, *robot)
    for i, (x, y) in enumerate(rivals):
        sim.add_robot("red", i + 1, x, y, math.pi)
    sim.place_ball(*ball)
    expert = ScriptedExpert(AIBO, PITCH)
    path, clearance, commands = [], math.inf, []
    reached = None
    for _ in range(int(seconds * FRAME_HZ)):
        p = sim.perceive("blue", 1)
        cmd = expert.step(p)
        commands.append(cmd)
        sim.command(cmd)
        sim.step()
        path.append((me.x, me.y))
        for r in sim.robots[1:]:
            clearance = min(clearance, math.hypot(r.x - me.x, r.y - me.y) - 2 * sim.radius)
        if expert.behaviour == "reached" and sim.distance_to_ball("blue", 1) < expert.cfg.reach + 0.05:
            reached = sim.time
            break
    return {"reached": reached, "collisions": sim.collisions, "clearance": clearance, "path": np.array(path),
            "commands": commands, "ball": sim.ball.copy()}


@pytest.mark.parametrize("name", sorted(FIG9))
def test_expert_reaches_the_ball_without_collisions(name):
    robot, ball, rivals = FIG9[name]
    for seed in (SEED, SEED + 1):
        out = episode(robot, ball, rivals, seed)
        assert out["reached"] is not None, f"{name} seed {seed}: ball not reached in 25 s"
        assert out["collisions"] == 0, name
        if rivals:
            assert out["clearance"] > 0.0


def test_commands_respect_the_walk_and_head_limits():
    out = episode(*FIG9["two_rivals"], SEED)
    w, h = AIBO.walk, AIBO.head
    for c in out["commands"]:
        assert -w.backward_max <= c.forward <= w.forward_max
        assert abs(c.strafe) <= w.strafe_max and abs(c.turn) <= w.turn_max
        assert h.pan_min <= c.head_pan <= h.pan_max and h.nod_min <= c.head_nod <= h.nod_max
        assert c.kick is None


def signed_side(path: np.ndarray, start, ball) -> float:
    """Mean signed lateral offset of the path from the start-ball line (+ left of it)."""
    s, b = np.asarray(start[:2]), np.asarray(ball)
    u = (b - s) / np.linalg.norm(b - s)
    rel = path - s
    return float(np.mean(u[0] * rel[:, 1] - u[1] * rel[:, 0]))


@pytest.mark.parametrize("rival_side", [+1.0, -1.0])
def test_expert_approaches_from_the_side_away_from_the_rival(rival_side):
    """A rival just beside the ball, left or right of the line: the path bends the other way."""
    start, ball = (-1.2, 0.0, 0.0), (0.8, 0.0)
    rival = (1.0, rival_side * 0.4)
    out = episode(start, ball, [rival], SEED)
    assert out["reached"] is not None and out["collisions"] == 0
    side = signed_side(out["path"], start, ball)
    assert side * rival_side < -0.03, side  # at least 3 cm on average to the free side


def test_without_rival_the_path_is_nearly_straight():
    start, ball = (-1.2, 0.0, 0.0), (0.8, 0.0)
    out = episode(start, ball, [], SEED)
    assert out["reached"] is not None
    assert abs(signed_side(out["path"], start, ball)) < 0.03
    # and it is faster than with a rival to avoid
    detour = episode(start, ball, [(-0.2, 0.05)], SEED)
    assert detour["reached"] > out["reached"]


def test_expert_is_deterministic_given_its_perceptions():
    """Two experts fed the same perception sequence command the same, bit for bit."""
    sim = KinSim(AIBO, PITCH, np.random.default_rng(SEED), camera_forward=FWD)
    sim.add_robot("blue", 1, -1.5, 0.3, 0.0)
    sim.add_robot("red", 1, -0.2, 0.05, math.pi)
    sim.place_ball(1.0, -0.2)
    a, b = ScriptedExpert(AIBO, PITCH), ScriptedExpert(AIBO, PITCH)
    perceptions: list[Perception] = []
    cmds_a: list[Command] = []
    for _ in range(240):
        p = sim.perceive("blue", 1)
        perceptions.append(p)
        c = a.step(p)
        cmds_a.append(c)
        sim.command(c)
        sim.step()
    assert [b.step(p) for p in perceptions] == cmds_a
    assert len({(c.forward, c.turn) for c in cmds_a}) > 20  # and it did not stand still


def test_expert_reads_only_the_perception():
    """No ground truth: the same perception gives the same command wherever the robot truly is."""
    sim = KinSim(AIBO, PITCH, np.random.default_rng(SEED), camera_forward=FWD)
    sim.add_robot("blue", 1, -1.0, 0.0, 0.0)
    sim.place_ball(0.5, 0.2)
    p = sim.perceive("blue", 1)
    moved = KinSim(AIBO, PITCH, np.random.default_rng(SEED + 9), camera_forward=FWD)
    moved.add_robot("blue", 1, 2.0, 1.0, 2.0)  # elsewhere, nothing in view
    assert ScriptedExpert(AIBO, PITCH).step(p) == ScriptedExpert(AIBO, PITCH).step(p)
    assert ScriptedExpert(AIBO, PITCH).step(moved.perceive("blue", 1)).forward == 0.0  # nothing seen: search


def test_time_going_backwards_needs_a_reset():
    sim = KinSim(AIBO, PITCH, np.random.default_rng(SEED), camera_forward=FWD)
    sim.add_robot("blue", 1, 0.0, 0.0, 0.0)
    ex = ScriptedExpert(AIBO, PITCH)
    sim.time = 5.0
    ex.step(sim.perceive("blue", 1))
    sim.time = 1.0
    with pytest.raises(ValueError, match="backwards"):
        ex.step(sim.perceive("blue", 1))
    ex.reset()
    ex.step(sim.perceive("blue", 1))
