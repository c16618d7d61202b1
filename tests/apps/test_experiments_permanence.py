"""Object permanence in the brain (hierarchy.toml [object_permanence]), added for paper 1 Fig. 11.

A ball that the tracker follows and that a nearer robot hides is predicted,
not lost: the seek-ball module keeps seeing it (a clipped ball percept at the
tracker's estimate) instead of the robot searching on the spot.
"""

from __future__ import annotations

import math

import pytest

from field_server.sim import FieldSimulation
from robot_agent.brain import AiboBrain
from robot_agent.hierarchy import HierarchyConfigError, load_hierarchy_config
from team_runtime.messages import ObjectKind
from team_runtime.specs import load_pitch, load_robot

ROBOT = load_robot("aibo-ers7")
PITCH = load_pitch("four-legged")
ME, RIVAL = ("blue", 1), ("red", 1)
HIDE_S = 3.0  #: longer than the tracker's lost_timeout (2 s, tracker.toml)


def _hierarchy(tmp_path, enabled: bool, margin: str = "0.05") -> str:
    text = load_hierarchy_config().source
    src = open(text, encoding="utf-8").read()
    src = src.replace("[object_permanence]\nenabled = true", f"[object_permanence]\nenabled = {'true' if enabled else 'false'}")
    src = src.replace("occlusion_margin_m = 0.05", f"occlusion_margin_m = {margin}")
    p = tmp_path / "hierarchy.toml"
    p.write_text(src)
    return str(p)


def _hide_ball(brain: AiboBrain) -> tuple[FieldSimulation, list]:
    """Ball 1.5 m straight ahead, seen for 1 s; then a rival steps in between for HIDE_S. The robot stands still."""
    sim = FieldSimulation(scenario="p1_ball_rival", seed=4)
    sim.place(ball=(0.5, 0.0), robots={ME: (-1.0, 0.0, 0.0), RIVAL: (2.0, 1.6, math.pi)}, heads={ME: (0.0, 0.3)})
    brain.reset()
    for _ in range(30):
        p = sim.perceptions()[ME]
        assert any(o.kind is ObjectKind.BALL for o in p.objects)
        brain.step(p, sim.state)
        sim.step()  # no command: the learner stands still
    sim.place(robots={RIVAL: (-0.3, 0.0, math.pi)})
    frames = []
    for _ in range(int(HIDE_S * sim.frame_rate)):
        p = sim.perceptions()[ME]
        brain.step(p, sim.state)
        dec = brain.last_decision
        frames.append((p, brain.hidden_ball, dec is not None and dec.lower[0].active, brain.tracker.estimate))
        sim.step()
    return sim, frames


def test_hidden_ball_stays_tracked_and_seen_by_the_seek_module():
    brain = AiboBrain(ROBOT, PITCH, *ME, mode="play")
    _, frames = _hide_ball(brain)
    p, hidden, active, est = frames[-1]
    assert not any(o.kind is ObjectKind.BALL for o in p.objects)  # the camera does not see it
    assert any(o.kind is ObjectKind.RIVAL for o in p.objects)
    assert hidden and active  # predicted behind the rival, seek-ball still active
    assert est is not None and not est.lost
    assert math.hypot(est.x - 1.5, est.y) < 0.3  # still where it was (the robot stood still)
    seek = brain.last_decision.lower[0]
    ball = seek.instance.object("ball")
    assert ball is not None and ball.clipped  # the predicted percept is flagged clipped
    assert brain.counts["hidden_ball_frames"] == sum(h for _, h, _, _ in frames)
    brain.close()


def test_without_permanence_the_hidden_ball_is_lost(tmp_path):
    brain = AiboBrain(ROBOT, PITCH, *ME, mode="play", hierarchy=_hierarchy(tmp_path, enabled=False))
    _, frames = _hide_ball(brain)
    _, hidden, active, est = frames[-1]
    assert not hidden and not active
    assert est is not None and est.lost  # missed for longer than lost_timeout
    brain.close()


def test_a_ball_beside_the_robot_is_not_hidden():
    brain = AiboBrain(ROBOT, PITCH, *ME, mode="play")
    sim = FieldSimulation(scenario="p1_ball_rival", seed=4)
    sim.place(ball=(0.5, 0.0), robots={ME: (-1.0, 0.0, 0.0), RIVAL: (-0.3, 0.45, math.pi)}, heads={ME: (0.0, 0.3)})
    brain.reset()
    for _ in range(20):
        p = sim.perceptions()[ME]
        brain.step(p, sim.state)
        assert not brain.hidden_ball  # the ball is in view: never replaced by a prediction
        sim.step()
    brain.close()


def test_demonstration_records_only_what_the_camera_saw(tmp_path):
    brain = AiboBrain(ROBOT, PITCH, *ME, mode="demonstrate")
    _, frames = _hide_ball(brain)
    assert not any(h for _, h, _, _ in frames)
    assert brain.recorded > 0 and brain.counts["hidden_ball_frames"] == 0
    brain.close()


@pytest.mark.parametrize("bad", ['enabled = "yes"', "occlusion_margin_m = -1.0", "unknown = 1"])
def test_bad_permanence_config_is_refused(tmp_path, bad):
    src = open(load_hierarchy_config().source, encoding="utf-8").read()
    key = bad.split(" = ")[0]
    if key == "enabled":
        src = src.replace("[object_permanence]\nenabled = true", f"[object_permanence]\n{bad}")
    elif key == "occlusion_margin_m":
        src = "\n".join(bad if line.startswith(key + " =") else line for line in src.splitlines())
    else:
        src = src.replace("[object_permanence]\n", f"[object_permanence]\n{bad}\n")
    p = tmp_path / "h.toml"
    p.write_text(src)
    with pytest.raises(HierarchyConfigError, match="object_permanence"):
        load_hierarchy_config(p)
