"""Issue 11: a ball out of view for 3 s is re-acquired by its first re-sightings.

Out of view the ball is predicted, not missed; the covariance widens with the
real time out of view (white-noise acceleration, ``Q ~ sigma^2 dt^3``, no cap),
so the chi-square gate accepts the first measurements after the gap and the
estimate converges again.
"""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from test_tracking_sim import rolling_ball_frames  # noqa: E402

from robot_agent.tracking import BallTracker, load_tracker_config  # noqa: E402
from team_runtime.specs import load_robot  # noqa: E402

BALL_R = 0.05  # SPL ball radius, m (team_runtime/config/pitches/spl.toml)
GAP = (1.0, 4.0)  # s: the head looks elsewhere, the ball is out of the image


@pytest.mark.parametrize("mode", ["joint", "per_axis"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_first_resightings_after_a_3s_gap_are_accepted(mode, seed):
    cam = load_robot("nao").camera
    frames = rolling_ball_frames(
        np.random.default_rng(seed), cam, ball_radius=BALL_R, seconds=6.0, ball0=(1.2, 0.8), vel0=(1.0, 0.6),
        robot_v=0.1, robot_w=0.15, occlude=GAP,
    )
    cfg = load_tracker_config()
    tracker = BallTracker(cam, ball_radius=BALL_R, mode=mode)
    dt = frames[1].t - frames[0].t
    ests, traces = [], []
    for f in frames:
        out_of_view = GAP[0] <= f.t < GAP[1]
        obs = None if f.uv is None else tracker.observe(f.uv[0], f.uv[1], f.pan, f.nod)
        e = tracker.advance(dt, f.odometry, obs, visible=lambda x, y: not out_of_view)
        ests.append(e)
        traces.append(float(np.trace(e.position_cov())))
    first_gap = next(i for i, f in enumerate(frames) if f.t >= GAP[0])
    back = next(i for i, f in enumerate(frames) if f.t >= GAP[1])
    before = ests[back - 1]
    # out of view for 3 s: predicted, not lost (lost_timeout counts only frames in view)
    assert before.age == pytest.approx(GAP[1] - GAP[0], abs=dt) and before.age > cfg.lost_timeout
    assert not before.lost
    # the covariance grew with the time out of view, every frame (no cap freezes it)
    gap_traces = traces[first_gap:back]
    assert all(b > a for a, b in zip(gap_traces, gap_traces[1:]))
    assert traces[back - 1] > 20 * traces[first_gap - 1]
    # the stale constant-velocity prediction is far off: the ball decelerated and stopped
    assert math.dist((before.x, before.y), frames[back - 1].truth_robot) > 0.5
    # the first re-sightings pass the gate: used as measurements, not re-initialisations
    for k in range(back, back + 3):
        assert ests[k].seen, k
    assert tracker._gated == 0
    # and the estimate converges onto the ball again
    errs = [math.dist((ests[k].x, ests[k].y), frames[k].truth_robot) for k in range(back, len(frames))]
    assert max(errs[15:]) < 0.1, errs[:20]
