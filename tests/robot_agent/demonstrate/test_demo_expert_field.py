"""The scripted expert on the field server's own simulation (in process, no Zenoh).

``field_server.sim.FieldSimulation`` runs the pymunk pitch, the box-robot
camera with occlusion and noise, the Gauss-Markov localization error and the
walk's execution noise; its ``p1_*`` scenarios draw the paper's Fig. 9 / Fig. 11
situations at random.  The expert reads only each tick's Perception; success
and collisions are judged from the simulation's truth and its collision count.
"""

from __future__ import annotations

import math

import pytest

from field_server.sim import FieldSimulation
from robot_agent.demonstrate import Recorder, ScriptedExpert
from team_runtime.specs import load_robot

AIBO = load_robot("aibo-ers7")
ME = ("blue", 1)
SECONDS = 40.0  #: per episode, simulated
FRAME_HZ = 30.0
SEEDS = range(10)


def episode(scenario: str, seed: int, recorder: Recorder | None = None):
    sim = FieldSimulation(scenario=scenario, seed=seed)
    expert = ScriptedExpert(AIBO, sim.pitch)
    for _ in range(int(SECONDS * FRAME_HZ)):
        p = sim.perceptions()[ME]
        cmd = expert.step(p)
        if recorder is not None:
            recorder.step(p, cmd)
        sim.step({ME: cmd})
        tr = sim.truth()
        me = next(r for r in tr.robots if (r.team, r.number) == ME)
        d = math.hypot(tr.ball_x - me.pose.x, tr.ball_y - me.pose.y)
        # reached: the expert says so and the truth agrees (ball centre within 0.30 m of ours)
        if expert.behaviour == "reached" and d < 0.30:
            return tr.sim_time, sim.stats["collisions"]
    return None, sim.stats["collisions"]


@pytest.mark.parametrize(
    "scenario, min_reached",
    [
        ("p1_ball_alone", 10),
        ("p1_ball_rival", 9),  # Fig. 9 / Fig. 10a: a rival close to the ball
        ("p1_ball_behind_rival", 9),  # Fig. 11: a rival placed between robot and ball
    ],
)
def test_expert_reaches_the_ball_in_the_papers_situations_without_collisions(scenario, min_reached):
    results = [episode(scenario, seed) for seed in SEEDS]
    reached = [t for t, _ in results if t is not None]
    collisions = sum(c for _, c in results)
    assert len(reached) >= min_reached, results
    assert collisions == 0, results
    assert sum(reached) / len(reached) < 20.0  # mean time to the ball, s


def test_recording_the_expert_on_the_field_server_at_four_hertz():
    rec = Recorder()
    t, _ = episode("p1_ball_rival", 3, rec)
    assert t is not None
    n = len(rec.samples)
    assert abs(n - t * 4.0) <= 2
    gaps = [b.sim_time - a.sim_time for a, b in zip(rec.samples, rec.samples[1:])]
    assert all(0.25 - 1 / FRAME_HZ - 1e-9 < g < 0.25 + 1 / FRAME_HZ + 1e-9 for g in gaps)
