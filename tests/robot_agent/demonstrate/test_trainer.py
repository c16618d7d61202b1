"""The drift-compensating trainer learns a robot's systematic turn drift and steers against it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_agent.demonstrate.expert import ScriptedExpert
from robot_agent.demonstrate.trainer import DriftCompensatingTrainer
from team_runtime.apps.experiments.common import draw_start, make_brain, run_episode, scenario_path
from team_runtime.apps.experiments.limp import make_body
from team_runtime.messages import Command, Perception, Pose2D
from team_runtime.specs import load_pitch, load_robot

ROBOT = load_robot("aibo-ers7")
DT = 1.0 / ROBOT.camera.frame_rate_hz


class Straight:
    """A demonstrator that always walks straight ahead at ``forward`` m/s."""

    behaviour = "seek_ball"

    def __init__(self, forward: float):
        self.forward = forward
        self.resets = 0

    def step(self, p: Perception) -> Command:
        return Command(p.tick, p.team, p.number, self.forward, 0.0, 0.0, 0.0, 0.0)

    def reset(self) -> None:
        self.resets += 1


def _frame(tick: int, theta: float) -> Perception:
    return Perception(tick, tick * DT, "blue", 1, 0.0, 0.0, 0.0, 0.0, 0.0, Pose2D(0.0, 0.0, theta))


def test_the_estimate_is_the_heading_change_beyond_the_commands_and_the_turn_goes_against_it():
    drift = math.radians(25.0)  # rad/m
    trainer = DriftCompensatingTrainer(Straight(0.3), ROBOT, min_forward_m=0.5)
    theta, cmds = 0.0, []
    for tick in range(120):  # 3.6 m at 0.3 m/s
        cmd = trainer.step(_frame(tick, math.remainder(theta, 2 * math.pi)))
        cmds.append(cmd)
        theta += (drift * cmd.forward + cmd.turn) * DT  # the body turns as commanded plus its drift
    assert trainer.drift_per_m() == pytest.approx(drift, rel=1e-9)
    walked_before = 0.5 / (0.3 * DT)  # frames until the estimate is trusted
    assert all(c.turn == 0.0 for c in cmds[: int(walked_before)])
    assert cmds[-1].turn == pytest.approx(-drift * 0.3, rel=1e-9) and cmds[-1].forward == 0.3
    trainer.reset()  # a new episode: the demonstrator forgets it, the drift estimate stays
    assert trainer.demonstrator.resets == 1 and trainer.drift_per_m() == pytest.approx(drift)
    assert trainer.step(_frame(0, 1.0)).turn == pytest.approx(-drift * 0.3)  # no frame before: nothing added


def test_the_compensation_stays_within_the_turn_limit():
    trainer = DriftCompensatingTrainer(Straight(ROBOT.walk.forward_max), ROBOT, min_forward_m=0.1)
    theta = 0.0
    for tick in range(60):
        cmd = trainer.step(_frame(tick, math.remainder(theta, 2 * math.pi)))
        theta += 10.0 * cmd.forward * DT + cmd.turn * DT  # an absurd limp of 10 rad/m
    assert cmd.turn == -ROBOT.walk.turn_max


def test_bad_minimum_distance_is_refused():
    with pytest.raises(ValueError, match="min_forward_m"):
        DriftCompensatingTrainer(Straight(0.3), ROBOT, min_forward_m=float("nan"))


def _estimate(limp_deg_per_m: float, episodes: int = 3) -> DriftCompensatingTrainer:
    """The trainer after ``episodes`` episodes of p1_ball_alone on a body with this limp (same draws for every limp)."""
    learner = ("blue", 1)
    scenario = scenario_path("p1_ball_alone")
    sim = make_body(scenario, learner, (0.0, math.radians(limp_deg_per_m)) if limp_deg_per_m else None)
    trainer = DriftCompensatingTrainer(ScriptedExpert(ROBOT, load_pitch("four-legged")), ROBOT, min_forward_m=1.0)
    brain = make_brain("expert", None, learner, demonstrator=trainer)
    rng = np.random.default_rng(3)
    try:
        for seed in rng.integers(0, 2**31, episodes):
            run_episode(sim, brain, draw_start(sim, scenario, int(seed)), int(seed), learner=learner, reach_m=0.28, max_s=12.0)
    finally:
        brain.close()
    assert trainer.forward_m > 2.0
    return trainer


def test_on_the_simulated_pitch_it_learns_the_walk_bias_from_the_robot_s_self_localization():
    """Over the same draws, the limping body's estimate exceeds the sound body's by the limp.

    The sound body's own estimate is small but not 0: the walk does not turn exactly as commanded
    (acceleration limits, contacts), and the trainer learns that too.
    """
    sound = math.degrees(_estimate(0.0).drift_per_m())
    assert abs(sound) < 10.0
    for limp in (25.0, -40.0):
        assert math.degrees(_estimate(limp).drift_per_m()) - sound == pytest.approx(limp, abs=2.0)
