"""Sample messages of every wire type, shared by the codec golden-file test.

``tests/data/codec_golden.json`` holds the bytes that the codec produced for
these samples (hex); the test requires the codec to produce exactly those
bytes and to decode them back to equal messages.  Edge values: range
bounds, empty and long strings, empty and full lists, ``None`` optionals,
every enum member, ints and numpy floats where floats are expected, nested lists of
``CameraObject``, ``SeenRobot``, ``RobotTruth`` and ``FeatureContribution``.

Regenerate (only when the wire format changes on purpose, with a new
``SCHEMA_VERSION``)::

    python tests/codec_samples.py --write
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "data" / "codec_golden.json"

if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from team_runtime import messages as M  # noqa: E402

PI = math.pi


def _objects(n: int) -> tuple:
    kinds = list(M.ObjectKind)
    tags = {"goal": "goal_yellow", "beacon": "beacon_pink_yellow"}
    return tuple(
        M.CameraObject(kinds[i % len(kinds)], (i * 0.137) % 1.0, (0.9 - i * 0.071) % 1.0, 0.001 * (i + 1), i % 3 == 0, tags.get(kinds[i % len(kinds)].value, ""))
        for i in range(n)
    )


def samples() -> list[tuple[str, object]]:
    """``(name, message)`` pairs, several of every top-level message type."""
    pose0 = M.Pose2D(0.0, 0.0, 0.0)
    ball = M.BallEstimate(0.4, -0.2, 0.1, 0.0, 0.01, 0.002, 0.03, 0.1)
    out: list[tuple[str, object]] = []
    # Clock
    out += [
        ("clock_first", M.Clock(tick=0, sim_time=0.0, state=M.GameState.INITIAL, lockstep=True)),
        ("clock_playing", M.Clock(tick=12345, sim_time=411.5, state=M.GameState.PLAYING, lockstep=False)),
        ("clock_max", M.Clock(tick=M.MAX_TICK, sim_time=1e9, state=M.GameState.FINISHED, lockstep=False)),
        ("clock_ready", M.Clock(tick=255, sim_time=8.5, state=M.GameState.READY, lockstep=True)),
        ("clock_set", M.Clock(tick=65536, sim_time=2184.5333333333333, state=M.GameState.SET, lockstep=True)),
        ("clock_agents", M.Clock(tick=3, sim_time=0.1, state=M.GameState.PLAYING, lockstep=True,
                                 agents=(M.RobotRef("blue", 1), M.RobotRef("blue", 2), M.RobotRef("red", 11)))),
        ("clock_agents_full", M.Clock(tick=7, sim_time=7 / 30, state=M.GameState.READY, lockstep=True,
                                      agents=tuple(M.RobotRef("blue" if i % 2 else "red", 1 + i % M.MAX_ROBOT_NUMBER) for i in range(M.MAX_ROBOTS)))),
    ]
    # Perception
    base = {"tick": 3, "sim_time": 0.1, "team": "blue", "number": 2, "head_pan": 0.0, "head_nod": 0.3, "odom_dx": 0.0, "odom_dy": 0.0, "odom_dtheta": 0.0, "pose": pose0}
    out += [
        ("perception_empty", M.Perception(**base)),
        ("perception_one_ball", M.Perception(**base, objects=(M.CameraObject(M.ObjectKind.BALL, 0.5, 0.5, 0.01),))),
        ("perception_five", M.Perception(tick=12345, sim_time=411.5, team="blue", number=2, head_pan=0.2, head_nod=0.35, odom_dx=0.004, odom_dy=-0.001, odom_dtheta=0.01, pose=M.Pose2D(-1.2, 0.4, 0.3), objects=_objects(5))),
        ("perception_full", M.Perception(tick=M.MAX_TICK, sim_time=1e9, team="a" + "z9_" * 5, number=M.MAX_ROBOT_NUMBER, head_pan=PI, head_nod=-PI, odom_dx=10.0, odom_dy=-10.0, odom_dtheta=2 * PI, pose=M.Pose2D(M.MAX_FIELD_COORD_M, -M.MAX_FIELD_COORD_M, 4 * PI), objects=_objects(M.MAX_OBJECTS))),
        ("perception_bounds", M.Perception(tick=0, sim_time=0.0, team="r", number=1, head_pan=-PI, head_nod=PI, odom_dx=-10.0, odom_dy=10.0, odom_dtheta=-2 * PI, pose=M.Pose2D(-50.0, 50.0, -4 * PI), objects=(M.CameraObject(M.ObjectKind.GOAL, 0.0, 1.0, 1.0, True, "t" * 64), M.CameraObject(M.ObjectKind.BEACON, 1.0, 0.0, 0.0, False, "beacon_µ_ü")))),
        ("perception_int_floats", M.Perception(tick=7, sim_time=1, team="red", number=3, head_pan=0, head_nod=-1, odom_dx=0, odom_dy=0, odom_dtheta=0, pose=M.Pose2D(1, -2, 0), objects=(M.CameraObject(M.ObjectKind.RIVAL, 0, 1, 0, True),))),
        ("perception_numpy_floats", M.Perception(**{**base, "sim_time": np.float64(0.2), "head_nod": np.float64(-0.25)}, objects=(M.CameraObject(M.ObjectKind.MATE, np.float64(0.75), 0.5, np.float64(0.125)),))),
        ("perception_with_clock", M.Perception(**base, objects=(M.CameraObject(M.ObjectKind.BALL, 0.5, 0.5, 0.01),),
                                               clock=M.Clock(3, 0.1, M.GameState.PLAYING, True, (M.RobotRef("blue", 1), M.RobotRef("blue", 2), M.RobotRef("red", 1))))),
        ("perception_with_realtime_clock", M.Perception(**{**base, "tick": 12345, "sim_time": 411.5}, objects=_objects(5),
                                                        clock=M.Clock(12345, 411.5, M.GameState.SET, False))),
        ("perception_tiny", M.Perception(tick=1, sim_time=5e-324, team="blue", number=5, head_pan=-0.0, head_nod=1e-300, odom_dx=-1e-17, odom_dy=2.2250738585072014e-308, odom_dtheta=0.1 + 0.2, pose=M.Pose2D(-0.0, 1 / 3, -2 / 3), objects=())),
    ]
    # Command
    cbase = {"tick": 1, "team": "red", "number": 1, "forward": 0.1, "strafe": 0.0, "turn": 0.0, "head_pan": 0.0, "head_nod": 0.0}
    out += [("command_no_kick", M.Command(**cbase))]
    out += [(f"command_kick_{k.value}", M.Command(**{**cbase, "tick": 1000 + i, "kick": k})) for i, k in enumerate(M.Kick)]
    out += [
        ("command_bounds", M.Command(tick=M.MAX_TICK, team="blue_team_12345", number=M.MAX_ROBOT_NUMBER, forward=-M.MAX_SPEED_M_S, strafe=M.MAX_SPEED_M_S, turn=-M.MAX_TURN_RAD_S, head_pan=PI, head_nod=-PI, kick=None)),
        ("command_ints", M.Command(tick=2**32, team="red", number=4, forward=1, strafe=-1, turn=0, head_pan=0, head_nod=0)),
    ]
    # TeamWorld
    out += [
        ("teamworld_minimal", M.TeamWorld(tick=10, team="blue", number=1, pose=pose0)),
        ("teamworld_ball", M.TeamWorld(tick=11, team="blue", number=2, pose=M.Pose2D(1.0, 2.0, -0.5), ball=ball, robots=(), behaviour="seek_ball")),
        ("teamworld_robots", M.TeamWorld(tick=12, team="red", number=3, pose=M.Pose2D(-3.0, 0.25, 3.0), ball=M.BallEstimate(-50.0, 50.0, -20.0, 20.0, 0.0, -1e6, 1e6, 1e9), robots=tuple(M.SeenRobot("blue" if i % 2 else "red", -4.0 + i, 3.0 - 0.5 * i) for i in range(5)), behaviour="")),
        ("teamworld_full", M.TeamWorld(tick=M.MAX_TICK, team="x", number=M.MAX_ROBOT_NUMBER, pose=M.Pose2D(0, 0, 0), ball=None, robots=tuple(M.SeenRobot("t%d" % i, 0.1 * i, -0.1 * i) for i in range(M.MAX_ROBOTS)), behaviour="b" * 64)),
    ]
    # Truth
    rt = lambda i: M.RobotTruth("blue" if i < 5 else "red", i % 5 + 1, M.Pose2D(-4.0 + 0.8 * i, 0.3 * i - 1.0, 0.1 * i), 0.05 * i - 0.2, 0.3, i == 3)  # noqa: E731
    out += [
        ("truth_empty", M.Truth(tick=0, sim_time=0.0, robots=(), ball_x=0.0, ball_y=0.0, ball_vx=0.0, ball_vy=0.0, score_blue=0, score_red=0, state=M.GameState.INITIAL)),
        ("truth_two", M.Truth(tick=30, sim_time=1.0, robots=(rt(0), rt(5)), ball_x=0.5, ball_y=-0.25, ball_vx=1.5, ball_vy=-0.75, score_blue=1, score_red=0, state=M.GameState.PLAYING)),
        ("truth_ten", M.Truth(tick=9000, sim_time=300.0, robots=tuple(rt(i) for i in range(10)), ball_x=-50.0, ball_y=50.0, ball_vx=-20.0, ball_vy=20.0, score_blue=10_000, score_red=9999, state=M.GameState.FINISHED)),
        ("truth_full", M.Truth(tick=M.MAX_TICK, sim_time=1e9, robots=tuple(rt(i % 10) for i in range(M.MAX_ROBOTS)), ball_x=1, ball_y=2, ball_vx=0, ball_vy=0, score_blue=300, score_red=70000 % 10001, state=M.GameState.SET)),
    ]
    # RefereeEvent
    out += [
        ("referee_state", M.RefereeEvent(tick=0, sim_time=0.0, kind="state", state=M.GameState.READY)),
        ("referee_goal", M.RefereeEvent(tick=450, sim_time=15.0, kind="goal", state=M.GameState.PLAYING, team="blue", detail="shot from 2.1 m", score_blue=1, score_red=0)),
        ("referee_long_detail", M.RefereeEvent(tick=M.MAX_TICK, sim_time=1e9, kind="timeout", state=M.GameState.FINISHED, team="", detail="é" * 512, score_blue=10_000, score_red=10_000)),
    ]
    out += [(f"referee_kind_{k}", M.RefereeEvent(tick=100 + i, sim_time=3.0 + i, kind=k, state=M.GameState.SET, team="red" if i % 2 else "", detail=k * 3)) for i, k in enumerate(sorted(M.REFEREE_KINDS))]
    # Telemetry
    contrib = (M.FeatureContribution("ball.u", 0.07), M.FeatureContribution("ball.area", 0.05))
    tbase = {
        "tick": 42, "sim_time": 1.4, "team": "blue", "number": 2, "model": "aibo-ers7", "mode": "play", "behaviour": "seek", "module": "seek_ball", "case_id": 17, "distance": 0.125,
        "contributions": contrib, "casebase_size": 230, "step_ms_p50": 0.9, "pose": M.Pose2D(-1.0, 0.5, 0.25), "head_pan": 0.3, "head_nod": 0.2, "ball": ball,
        "objects": (M.CameraObject(M.ObjectKind.BALL, 0.45, 0.6, 0.004, False), M.CameraObject(M.ObjectKind.GOAL, 0.99, 0.3, 0.1, True, "goal_yellow")),
    }
    out += [
        ("telemetry_retrieval", M.Telemetry(**tbase)),
        ("telemetry_nothing", M.Telemetry(**{**tbase, "module": "", "case_id": None, "distance": None, "contributions": (), "ball": None, "objects": ()})),
        ("telemetry_full", M.Telemetry(**{**tbase, "tick": M.MAX_TICK, "sim_time": 1e9, "number": M.MAX_ROBOT_NUMBER, "model": "nao-v6", "mode": "demonstrate", "case_id": M.MAX_CASES, "distance": 1e6, "contributions": tuple(M.FeatureContribution(f"f{i}.x", 1.0 - 0.1 * i) for i in range(M.MAX_CONTRIBUTIONS)), "casebase_size": M.MAX_CASES, "step_ms_p50": 1e6, "objects": _objects(M.MAX_OBJECTS)})),
        ("telemetry_zero", M.Telemetry(**{**tbase, "tick": 0, "sim_time": 0.0, "case_id": 0, "distance": 0.0, "contributions": (M.FeatureContribution("", 0.0), M.FeatureContribution("z", 1.0)), "casebase_size": 0, "step_ms_p50": 0.0, "mode": "expert", "ball": M.BallEstimate(0, 0, 0, 0, 0, 0, 0, 0)})),
    ]
    return out


def main(argv: list[str]) -> int:
    if argv != ["--write"]:
        print(__doc__)
        return 2
    from team_runtime import codec

    rows = [{"name": name, "type": type(msg).__name__, "hex": codec.encode(msg).hex()} for name, msg in samples()]
    GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "about": "codec bytes of tests/codec_samples.py samples: version byte, type byte, msgpack array (hex)",
        "schema_version": codec.SCHEMA_VERSION,
        "samples": rows,
    }
    GOLDEN.write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n")
    print(f"wrote {len(rows)} samples to {GOLDEN.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
