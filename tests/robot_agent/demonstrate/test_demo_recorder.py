"""Recorder: 4 samples per second of simulated time from a 30 Hz stream (paper 1 §4.2),
for both demonstrators (scripted expert and keyboard teleoperation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from team_runtime.messages import Command, Kick, Perception, Pose2D
from team_runtime.specs import load_pitch, load_robot
from robot_agent.demonstrate import Recorder, ScriptedExpert, TeleopDemonstrator, load_recorder_rate
from robot_agent.demonstrate.kinsim import KinSim
from robot_agent.vision import load_vision_config

SEED = 5
AIBO = load_robot("aibo-ers7")
PITCH = load_pitch("four-legged")
FRAME_HZ = AIBO.camera.frame_rate_hz  # 30 Hz, the stream's rate


def pair(k: int, t: float, forward: float = 0.1) -> tuple[Perception, Command]:
    p = Perception(k, t, "blue", 1, 0.0, 0.2, 0.0, 0.0, 0.0, Pose2D(0.0, 0.0, 0.0))
    return p, Command(k, "blue", 1, forward, 0.0, 0.0, 0.0, 0.2)


def check_four_hertz(rec: Recorder, seconds: float) -> None:
    times = np.array([s.sim_time for s in rec.samples])
    assert abs(len(times) - seconds * 4.0) <= 1
    gaps = np.diff(times)
    assert np.all(gaps > 0.25 - 1.0 / FRAME_HZ - 1e-9) and np.all(gaps < 0.25 + 1.0 / FRAME_HZ + 1e-9)
    assert np.mean(gaps) == pytest.approx(0.25, abs=0.01)


def test_shipped_rate_is_the_papers_four_per_second():
    assert load_recorder_rate() == 4.0
    assert Recorder().rate_hz == 4.0


def test_thirty_hertz_stream_gives_four_hertz_on_a_drift_free_grid():
    rec = Recorder(4.0)
    n = int(60 * FRAME_HZ)
    kept = [rec.step(*pair(k, 12.5 + k / FRAME_HZ)) for k in range(n)]
    check_four_hertz(rec, 60.0)
    assert rec.frames == n and rec.recorded == len(rec.samples)
    frames = np.diff([s.tick for s in rec.samples])
    assert set(frames) == {7, 8}  # 30/4 = 7.5 frames per sample
    # the k-th sample is the first frame at or after 12.5 + k/4 s: no drift over a minute
    for k, s in enumerate(rec.samples):
        assert 12.5 + k * 0.25 - 1e-9 <= s.sim_time < 12.5 + k * 0.25 + 1.0 / FRAME_HZ
    assert kept[0] is rec.samples[0] and kept[1] is None


def test_sampling_follows_sim_time_not_the_number_of_frames_or_the_wall_clock():
    """The same 10 s of simulated time at 30 Hz and at 100 Hz give the same count."""
    a, b = Recorder(4.0), Recorder(4.0)
    for k in range(300):
        a.step(*pair(k, k / 30.0))
    for k in range(1000):
        b.step(*pair(k, k / 100.0))
    assert len(a.samples) == len(b.samples) == 40
    # a simulation running 3x faster than real time in lockstep: perceptions arrive
    # instantly in wall time, sampling still keys on sim_time
    c = Recorder(4.0)
    for k in range(0, 300, 3):  # every third frame only (dropped frames)
        c.step(*pair(k, k / 30.0))
    assert len(c.samples) == 40


def test_a_gap_in_the_stream_does_not_burst():
    rec = Recorder(4.0)
    for k in range(30):
        rec.step(*pair(k, k / 30.0))
    before = len(rec.samples)
    for k in range(150, 160):  # 4 s of missing frames, then the stream resumes
        rec.step(*pair(k, k / 30.0))
    assert len(rec.samples) - before == 2  # 5.0 s and 5.25 s, not the 16 missed instants


def test_bad_streams_are_refused():
    rec = Recorder(4.0)
    rec.step(*pair(10, 1.0))
    with pytest.raises(ValueError, match="backwards"):
        rec.step(*pair(11, 0.5))
    p, _ = pair(12, 1.1)
    with pytest.raises(ValueError, match="does not answer"):
        rec.step(p, Command(13, "blue", 1, 0.0, 0.0, 0.0, 0.0, 0.0))
    with pytest.raises(TypeError, match="Perception, Command"):
        rec.step(p, "forward")
    with pytest.raises(ValueError, match="positive"):
        Recorder(0.0)
    rec.restart()  # a new clock: sampling starts again from the next perception
    assert rec.step(*pair(0, 0.0)) is not None


def test_instance_builder_and_sink_see_every_sample():
    sunk = []
    rec = Recorder(4.0, instance_fn=lambda p: ("instance", p.tick), sink=sunk.append, keep=False)
    for k in range(90):
        rec.step(*pair(k, k / 30.0))
    assert rec.samples == [] and len(sunk) == rec.recorded == 12
    assert all(s.instance == ("instance", s.tick) for s in sunk)


def test_recording_the_scripted_expert_at_four_hertz():
    fwd = load_vision_config().camera_forward_for(AIBO)
    sim = KinSim(AIBO, PITCH, np.random.default_rng(SEED), camera_forward=fwd)
    sim.add_robot("blue", 1, -1.5, 0.5, 0.0)
    sim.add_robot("red", 1, 0.0, 0.7, math.pi)  # beside the path, not hiding the ball
    sim.place_ball(1.0, 0.0)
    expert, rec = ScriptedExpert(AIBO, PITCH), Recorder()
    sent = {}
    seconds = 8.0
    for _ in range(int(seconds * FRAME_HZ)):
        p = sim.perceive("blue", 1)
        cmd = expert.step(p)
        sent[p.tick] = cmd
        rec.step(p, cmd)
        sim.command(cmd)
        sim.step()
    check_four_hertz(rec, seconds)
    assert all(s.command is sent[s.tick] for s in rec.samples)
    assert sum(s.command.forward > 0.05 for s in rec.samples) > len(rec.samples) / 2  # it was driving


def test_recording_teleoperation_at_four_hertz():
    """Scripted key presses; the recorded commands carry the latched speeds of their time."""
    tele, rec = TeleopDemonstrator(AIBO, PITCH), Recorder()
    presses = {30: ["up", "up"], 90: ["left"], 150: ["kick"], 180: ["stop"], 240: ["down"]}
    commands = []
    for k in range(300):
        if k in presses:
            tele.press(presses[k])
        p = Perception(k, k / FRAME_HZ, "blue", 1, 0.0, 0.2, 0.0, 0.0, 0.0, Pose2D(0.0, 0.0, 0.0))
        cmd = tele.step(p)
        commands.append(cmd)
        rec.step(p, cmd)
    check_four_hertz(rec, 10.0)
    step_f = tele.cfg.forward_step_fraction * AIBO.walk.forward_max
    step_t = tele.cfg.turn_step_fraction * AIBO.walk.turn_max
    for s in rec.samples:
        k = s.tick
        want_f = 0.0 if k < 30 or 180 <= k < 240 else (2 * step_f if k < 180 else -step_f)
        want_t = step_t if 90 <= k < 180 else 0.0
        assert s.command.forward == pytest.approx(want_f) and s.command.turn == pytest.approx(want_t)
    kicks = [c for c in commands if c.kick is not None]
    assert len(kicks) == 1 and kicks[0].kick is Kick.STRAIGHT and kicks[0].tick == 150
