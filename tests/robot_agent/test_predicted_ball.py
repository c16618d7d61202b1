"""The predicted ball (hierarchy.toml [predicted_ball]): a tracked ball out of the image is turned to.

A ball that leaves the image at the robot's side or behind it, beyond the
head's pan range, gives the seek-ball module no percept.  The tracker still
predicts it (it is out of view, so not missed).  With the approach on, the body
turns towards the prediction until the ball is in the image again; without it
the robot stands until the tracker gives the ball up.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import msgspec
import pytest

from field_server.sim import FieldSimulation
from robot_agent.brain import AiboBrain, MotionCommand, _segment_meets_box
from robot_agent.cbr import MotionVector
from robot_agent.cbr.case import InputInstance
from robot_agent.hierarchy import (
    Decision,
    HierarchyConfigError,
    HigherOutput,
    ReactiveOutput,
    WallGuard,
    load_hierarchy_config,
)
from robot_agent.vision import HeadCommand
from robot_agent.world import FieldBall, WorldState
from team_runtime.messages import (
    BallEstimate,
    ObjectKind,
    Perception,
    Pose2D,
    TeamWorld,
)
from team_runtime.specs import load_pitch, load_robot

ROBOT = load_robot("aibo-ers7")
PITCH = load_pitch("four-legged")
ME, MATE, RIVAL = ("blue", 1), ("blue", 2), ("red", 1)
SPIN_RAD_S = 1.5  #: the Aibo's turn_max (robots/aibo-ers7.toml)
GIVE_S = 3.0  #: the brain's control after the spin; well below the tracker's max_age (8 s)


def _hierarchy(tmp_path, enabled: bool) -> str:
    src = Path(load_hierarchy_config().source).read_text(encoding="utf-8")
    assert "[predicted_ball]\nenabled = true" in src
    p = tmp_path / "hierarchy.toml"
    p.write_text(src.replace("[predicted_ball]\nenabled = true", f"[predicted_ball]\nenabled = {'true' if enabled else 'false'}"))
    return str(p)


def _ball_seen(p) -> bool:
    return any(o.kind is ObjectKind.BALL for o in p.objects)


def _spin_away_then_let_go(brain: AiboBrain):
    """Ball 1 m ahead, seen for 1 s; the robot is spun left until the ball is behind it (its head
    following as far as it can); then the brain drives for GIVE_S.  Returns the brain's frames."""
    sim = FieldSimulation(scenario="p1_ball_rival", seed=4)
    sim.place(ball=(0.5, 0.0), robots={ME: (-0.5, 0.0, 0.0), RIVAL: (2.0, 1.6, math.pi)}, heads={ME: (0.0, 0.3)})
    brain.reset()
    for _ in range(30):
        p = sim.perceptions()[ME]
        assert _ball_seen(p)
        brain.step(p, sim.state)
        sim.step()
    spin_ticks = int(2.4 / SPIN_RAD_S * sim.frame_rate)
    for _ in range(spin_ticks):  # body turned by us, head by the brain
        p = sim.perceptions()[ME]
        cmd = brain.step(p, sim.state)
        sim.step({ME: msgspec.structs.replace(cmd, forward=0.0, strafe=0.0, turn=SPIN_RAD_S, kick=None)})
    frames = []
    for _ in range(int(GIVE_S * sim.frame_rate)):
        p = sim.perceptions()[ME]
        cmd = brain.step(p, sim.state)
        frames.append((_ball_seen(p), cmd, brain.tracker.estimate))
        sim.step({ME: cmd})
    return frames


def test_a_ball_behind_the_robot_is_turned_to_until_it_is_seen_again():
    brain = AiboBrain(ROBOT, PITCH, *ME, mode="play")
    frames = _spin_away_then_let_go(brain)
    seen0, _, est0 = frames[0]
    assert not seen0 and est0 is not None and not est0.lost  # out of view, still predicted
    assert math.atan2(est0.y, est0.x) < -math.radians(100)  # behind on the right: beyond the head's reach
    first = next(i for i, (seen, _, _) in enumerate(frames) if seen)
    turns = [cmd.turn for _, cmd, _ in frames[:first]]
    assert turns and all(t < 0.0 for t in turns)  # towards the prediction (right), not the search's side
    assert brain.counts["predicted_ball_frames"] >= len(turns)
    assert first < 2.0 * 30  # seen again within 2 s
    brain.close()


def test_without_the_approach_the_robot_stands_while_the_ball_is_predicted(tmp_path):
    brain = AiboBrain(ROBOT, PITCH, *ME, mode="play", hierarchy=_hierarchy(tmp_path, enabled=False))
    frames = _spin_away_then_let_go(brain)
    assert not any(seen for seen, _, _ in frames)
    assert all(cmd.turn == 0.0 and cmd.forward == 0.0 for _, cmd, _ in frames)
    assert all(est is not None and not est.lost for _, _, est in frames)  # predicted all along, never searched for
    assert brain.counts["predicted_ball_frames"] == 0
    brain.close()


def test_a_mates_ball_is_walked_to_when_the_own_tracker_has_none():
    """The robot never saw the ball (it is far behind it); a mate reports it 2 m straight ahead
    of the robot: the robot walks there (its head searching), rather than turning on the spot."""
    brain = AiboBrain(ROBOT, PITCH, *ME, mode="play")
    sim = FieldSimulation(scenario="p1_ball_rival", seed=4)
    sim.place(ball=(-2.4, 1.6), robots={ME: (-1.0, 0.0, 0.0), RIVAL: (2.0, -1.6, math.pi)}, heads={ME: (0.0, 0.3)})
    brain.reset()
    cmds = []
    for _ in range(15):
        p = sim.perceptions()[ME]
        assert not _ball_seen(p)
        pose = p.pose
        brain.receive(TeamWorld(p.tick, *MATE, Pose2D(1.0, -1.5, 0.0), BallEstimate(pose.x + 2.0, pose.y, 0.0, 0.0, 0.01, 0.0, 0.01, 0.0)))
        cmds.append(brain.step(p, sim.state))
        sim.step({ME: cmds[-1]})
    assert brain.counts["predicted_ball_frames"] == len(cmds)
    assert all(c.forward > 0.0 and abs(c.turn) < 0.2 for c in cmds[1:])  # walking at it, nearly straight
    brain.close()


# ------------------------------------------------------------------ the wall guard (hierarchy.toml [wall_guard])


@pytest.mark.parametrize("seg, meets", [
    (((0.1, -1.0), (0.1, 1.0)), True),     # a wall across the path, 0.1 m ahead
    (((0.3, -1.0), (0.3, 1.0)), False),    # beyond the box
    (((-0.1, -1.0), (-0.1, 1.0)), False),  # behind
    (((0.1, 0.2), (0.1, 1.0)), False),     # beside the path
    (((0.05, 0.05), (0.15, 0.05)), True),  # wholly inside
    (((-1.0, -1.0), (1.0, 1.0)), True),    # a diagonal through the box
    (((0.0, 0.5), (0.5, 0.0)), False),     # a diagonal that passes the corner outside
])
def test_segment_meets_the_box_ahead(seg, meets):
    (ax, ay), (bx, by) = seg
    assert _segment_meets_box(ax, ay, bx, by, 0.2, 0.1) is meets
    assert _segment_meets_box(bx, by, ax, ay, 0.2, 0.1) is meets  # either direction


def _motion_near_the_wall(guard_on: bool, ball_bearing: float):
    """MotionCommand on a decision that walks straight on, the robot 0.05 m from the side wall and facing it,
    the ball 0.6 m away at ``ball_bearing`` (robot frame)."""
    cfg = load_hierarchy_config()
    counts: Counter = Counter()
    mc = MotionCommand(ROBOT, PITCH, "blue", cfg.params, counts, cfg.predicted_ball, WallGuard(guard_on, 0.06, 0.0, math.radians(30.0)))
    y0 = PITCH.half_width - ROBOT.body.length / 2.0 - 0.05
    pose = Pose2D(0.0, y0, math.pi / 2.0)
    th = pose.theta + ball_bearing
    ball = FieldBall(pose.x + 0.6 * math.cos(th), pose.y + 0.6 * math.sin(th), 0.0, 0.0, 0.01, 0.0, 0.01, 0.0, "own")
    ws = WorldState(0, 0.0, "blue", 1, pose, ((0.0,) * 3,) * 3, ball, ball, (), ())
    seek = ReactiveOutput("seek_ball", True, InputInstance(), None, None, MotionVector(0.0, 1.0, 0.0))
    dec = Decision(MotionVector(0.0, 1.0, 0.0), "seek", "seek_ball", (seek,), HigherOutput("play", "seek", {}, InputInstance(), None),
                   {"seek_ball": 1.0})
    p = Perception(0, 0.0, "blue", 1, 0.0, 0.3, 0.0, 0.0, 0.0, pose)
    cmd = mc.step(p, dec, HeadCommand(0.0, 0.3, None, True, "image"), {}, ws)
    return cmd, counts


def test_the_guard_stops_walking_into_a_wall_and_turns_to_the_ball():
    cmd, counts = _motion_near_the_wall(True, math.radians(80.0))  # the ball along the wall, to the left
    assert cmd.forward == 0.0 and cmd.turn > 0.0 and counts["wall_guard_frames"] == 1
    cmd, counts = _motion_near_the_wall(True, math.radians(-80.0))
    assert cmd.forward == 0.0 and cmd.turn < 0.0


def test_the_guard_never_stops_a_walk_at_the_ball():
    """The ball within ball_ahead (30 deg) of the body axis: the walk goes on (stopping it deadlocked a robot facing a ball in a corner)."""
    cmd, counts = _motion_near_the_wall(True, math.radians(20.0))
    assert cmd.forward == ROBOT.walk.forward_max and counts["wall_guard_frames"] == 0


def test_without_the_guard_the_case_walks_into_the_wall():
    cmd, counts = _motion_near_the_wall(False, math.radians(80.0))
    assert cmd.forward == ROBOT.walk.forward_max and cmd.turn == 0.0 and counts["wall_guard_frames"] == 0


def test_the_guard_lets_the_robot_walk_along_a_wall():
    """Facing along the wall (the wall beside the path, not in it), the walk goes on."""
    mc = MotionCommand(ROBOT, PITCH, "blue", load_hierarchy_config().params, Counter(), None, WallGuard(True, 0.06, 0.0, math.radians(30.0)))
    y_side = PITCH.half_width - ROBOT.body.width / 2.0 - 0.02
    ws = WorldState(0, 0.0, "blue", 1, Pose2D(0.0, y_side, 0.0), ((0.0,) * 3,) * 3, None, None, (), ())
    assert not mc._blocked(ws, None)
    ws = WorldState(0, 0.0, "blue", 1, Pose2D(0.0, y_side, math.pi / 2.0), ((0.0,) * 3,) * 3, None, None, (), ())
    assert mc._blocked(ws, None)


def test_pitch_barriers_are_the_goal_boxes_and_the_walls_where_there_are_walls():
    spl = load_pitch("spl")
    assert not spl.walls and len(spl.barriers()) == 6  # three sides of each goal box
    segs = PITCH.barriers()
    assert PITCH.walls and len(segs) == 6 + 4 + 2  # plus the end walls beside each goal and the two side walls
    for (x0, y0), (x1, y1) in segs:  # all on or beyond the field boundary: the guard's early exit relies on it
        assert min(abs(x0), abs(x1)) >= PITCH.half_length - 1e-12 or min(abs(y0), abs(y1)) >= PITCH.half_width - 1e-12


@pytest.mark.parametrize("section, bad", [
    ("predicted_ball", 'enabled = "yes"'), ("predicted_ball", "turn_full_angle_deg = 0.0"),
    ("predicted_ball", "walk_fraction = 1.5"), ("predicted_ball", "speed = 1"),
    ("wall_guard", "clearance_m = -0.1"), ("wall_guard", "ball_ahead_deg = 200.0"),
    ("wall_guard", "enabled = 1.5"), ("wall_guard", "margin = 1"),
])
def test_bad_values_are_refused_with_the_section_named(tmp_path, section, bad):
    src = Path(load_hierarchy_config().source).read_text(encoding="utf-8")
    key = bad.split(" = ")[0]
    head, _, rest = src.partition(f"[{section}]\n")
    lines = rest.splitlines()
    if any(line.startswith(key + " =") for line in lines):
        lines = [bad if line.startswith(key + " =") else line for line in lines]
    else:
        lines.insert(0, bad)
    p = tmp_path / "h.toml"
    p.write_text(head + f"[{section}]\n" + "\n".join(lines) + "\n")
    with pytest.raises(HierarchyConfigError, match=section):
        load_hierarchy_config(p)
