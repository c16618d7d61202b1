"""Per-frame cost of the world model, active vision and the scripted expert.

An agent has one camera frame (33 ms at 30 Hz) of wall time in realtime mode,
and far less in lockstep runs (the whole-match target is >= 10x real time for
3 v 3 on 2 cores).  Perceptions come from the field server's in-process
simulation (``p1_ball_rival``, 20 s of an expert episode, recorded first), so
the costs are measured on realistic blobs.  Baseline in the same run: the
codec's decode of the same perceptions (what every agent pays per frame
anyway).  Prints a table of µs per frame and ratios to the baseline, and a
JSON line last.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from field_server.sim import FieldSimulation  # noqa: E402
from team_runtime import codec  # noqa: E402
from team_runtime.messages import ObjectKind  # noqa: E402
from team_runtime.specs import load_robot  # noqa: E402
from robot_agent.demonstrate import Recorder, ScriptedExpert  # noqa: E402
from robot_agent.vision import ActiveVision, _FIT_CACHE, robot_from_image  # noqa: E402
from robot_agent.world import World  # noqa: E402

AIBO = load_robot("aibo-ers7")
ROUNDS = 5
SECONDS = 20.0


def record_episode():
    sim = FieldSimulation(scenario="p1_ball_rival", seed=3)
    expert = ScriptedExpert(AIBO, sim.pitch)
    frames = []
    for _ in range(int(SECONDS * 30)):
        p = sim.perceptions()[("blue", 1)]
        frames.append(p)
        sim.step({("blue", 1): expert.step(p)})
    return frames, sim.pitch


def per_frame_us(frames, make, step) -> float:
    out = []
    for _ in range(ROUNDS):
        state = make()
        t0 = time.perf_counter()
        for p in frames:
            step(state, p)
        out.append((time.perf_counter() - t0) / len(frames) * 1e6)
    return statistics.median(out)


def main() -> int:
    frames, pitch = record_episode()
    wires = [codec.encode(p) for p in frames]
    robots = sum(o.kind in (ObjectKind.MATE, ObjectKind.RIVAL) for p in frames for o in p.objects)

    def decode_all(_, p):
        codec.decode(wires[p.tick % len(wires)])

    def fit_all(state, p):
        _FIT_CACHE.clear()  # measure the fit itself, not the memo
        for o in p.objects:
            if o.kind in (ObjectKind.MATE, ObjectKind.RIVAL):
                robot_from_image(o, p.head_pan, p.head_nod, state.robot, state.vision_cfg)

    base = per_frame_us(frames, lambda: None, decode_all)
    rows = [
        ("baseline: codec decode of the perception", base),
        ("robot blob fits (no memo)", per_frame_us(frames, lambda: World("blue", 1, AIBO), fit_all)),
        ("World.step (pose EKF, robots, expiry)", per_frame_us(frames, lambda: World("blue", 1, AIBO), lambda w, p: w.step(p))),
        ("ActiveVision.step (ball)", per_frame_us(frames, lambda: ActiveVision(World("blue", 1, AIBO).robot), lambda v, p: v.step(p, ObjectKind.BALL))),
        ("ScriptedExpert.step", per_frame_us(frames, lambda: ScriptedExpert(AIBO, pitch), lambda e, p: e.step(p))),
    ]
    rec = Recorder()
    cmds = [ScriptedExpert(AIBO, pitch).step(p) for p in frames]
    rows.append(("Recorder.step", per_frame_us(frames, Recorder, lambda r, p: r.step(p, cmds[p.tick]))))
    del rec
    print(f"{len(frames)} frames of p1_ball_rival (seed 3), {robots / len(frames):.2f} robot blobs per frame; median of {ROUNDS} runs")
    print(f"{'what':48s} {'us/frame':>10s} {'x baseline':>11s}")
    for name, us in rows:
        print(f"{name:48s} {us:10.1f} {us / base:11.2f}")
    print(json.dumps({"bench": "demonstrate", "frames": len(frames), "us_per_frame": {n: round(u, 2) for n, u in rows},
                      "ratio_to_decode": {n: round(u / base, 2) for n, u in rows}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
