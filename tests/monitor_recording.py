"""A short synthetic match recording for the monitor's replay tests, written with the recording writer.

Three robots drive along known curves at 30 ticks per second; the
receive time of tick ``k`` is ``START_NS + k * TICK_NS``; every message of
a tick (clock, truth, perceptions and commands that the monitor skips,
telemetry every third tick) carries that receive time; a goal event at
``GOAL_TICK``.  :func:`truth_at` gives the truth of a tick without the
file.
"""

from __future__ import annotations

import math
from pathlib import Path

from team_runtime import codec
from team_runtime import messages as M
from team_runtime.apps.recording import RecordingWriter, pitch_geometry
from team_runtime.keys import Keys

FIELD = "t-replay"
START_NS = 1_800_000_000_000_000_000  #: receive time of tick 0, ns since the Unix epoch
TICK_NS = 33_333_333  #: 30 Hz
TICKS = 181  #: ticks 0..180: 6 s
GOAL_TICK = 100
TELEMETRY_EVERY = 3
ROBOTS = (("blue", 1), ("blue", 2), ("red", 1))


def truth_at(k: int) -> M.Truth:
    """The truth of tick ``k``: every robot on its own circle, the ball on a line."""
    robots = []
    for j, (team, n) in enumerate(ROBOTS):
        a = 0.02 * k + 2.0 * j
        robots.append(M.RobotTruth(team, n, M.Pose2D(round(-1.5 + j * 1.4 + 0.6 * math.cos(a), 6), round(0.8 * math.sin(a), 6),
                                                     round(math.remainder(a + math.pi / 2, 2 * math.pi), 6)), 0.1, 0.2))
    score_blue = 1 if k >= GOAL_TICK else 0
    return M.Truth(k, k / 30.0, tuple(robots), round(-2.0 + 0.02 * k, 6), 0.3, 0.6, 0.0, score_blue, 0, M.GameState.PLAYING)


def telemetry_at(k: int, team: str, n: int) -> M.Telemetry:
    r = next(r for r in truth_at(k).robots if (r.team, r.number) == (team, n))
    return M.Telemetry(k, k / 30.0, team, n, "aibo-ers7", "expert", "seek_ball", "seek_ball", k, 0.1, (M.FeatureContribution("ball.u", 0.05),),
                       10, 0.5, r.pose, 0.1, 0.2, None, (M.CameraObject(M.ObjectKind.BALL, 0.5, 0.6, 0.01, False),))


def write_recording(path: Path) -> Path:
    k_ = Keys(FIELD)
    w = RecordingWriter(path, field=FIELD, pitch=pitch_geometry("four-legged"), pitch_name="four-legged", start_ns=START_NS)
    try:
        for k in range(TICKS):
            t = START_NS + k * TICK_NS
            w.write(k_.clock(), t, codec.encode(M.Clock(k, k / 30.0, M.GameState.PLAYING, True)))
            for team, n in ROBOTS:
                w.write(k_.command(team, n), t, codec.encode(M.Command(k, team, n, 0.1, 0.0, 0.0, 0.0, 0.0, None)))
                if k % TELEMETRY_EVERY == 0:
                    w.write(k_.telemetry(team, n), t, codec.encode(telemetry_at(k, team, n)))
            w.write(k_.truth(), t, codec.encode(truth_at(k)))
            if k == GOAL_TICK:
                w.write(k_.referee(), t, codec.encode(M.RefereeEvent(k, k / 30.0, "goal", M.GameState.PLAYING, "blue", "blue scores", 1, 0)))
    finally:
        w.close()
    return path
