"""Benchmark: the field server alone, 5 v 5 NAOs on the SPL field, all ten cameras on.

In-process, lockstep with no agents: every tick a scripted controller gives
ten commands; the simulation steps, and the field server's outputs for the
tick are built: ten perceptions (camera projection of every object in every
camera), the truth, the referee events.  Only the simulation's calls are
timed (the scripted controller stands in for the agents, which run in other
processes).

Two scripted matches (the cost of the cameras depends on how much robots
hide each other):

* ``roles`` — a match as teams play it: the goalie guards its goal, two
  defenders hold their half (stepping in when the ball comes near), the
  team's striker nearest to the ball goes for it and kicks, the other
  striker supports; every head tracks the ball;
* ``chase`` — the worst case for occlusion: all ten robots run at the ball
  and crowd around it.

For each: simulated seconds per wall second with cameras, and the baseline
measured in the same run, interleaved, on the same match: physics, robot
models, referee and truth alone (no camera frames); and, as a third
configuration, the same camera frames from the numpy reference
(``CameraRig.frame_numpy``) instead of the compiled kernel
(``field_server/kernels/_camera.c``).  The fastest of several rounds counts (the
machine is shared).  Targets (docs/design.md "Targets", issue 12): >= 50 x
real time with cameras; with cameras >= 0.5 of the no-camera baseline.  The
last line is JSON.

    .venv/bin/python bench/field.py [--seconds 10] [--rounds 5] [--seed 1]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # this checkout's packages, not an installed copy
from field_server.sim import FieldSimulation  # noqa: E402
from team_runtime.messages import Command, Kick  # noqa: E402
from team_runtime.specs import load_pitch, load_robot  # noqa: E402

TARGET_X_REALTIME = 50.0  #: docs/design.md, "Targets": field server alone, 5 v 5, cameras on
TARGET_RATIO = 0.5  #: issue 12: with cameras >= this share of the no-camera baseline, same run


def _go(sim: FieldSimulation, r, tx: float, ty: float, bx: float, by: float, kick_ok: bool, tick: int) -> Command:
    """Walk to (tx, ty), facing the way there (or the ball when arrived); head on the ball."""
    p = r.pose
    dx, dy = tx - p.x, ty - p.y
    dist = math.hypot(dx, dy)
    face = math.atan2(dy, dx) if dist > 0.15 else math.atan2(by - p.y, bx - p.x)
    bearing = (face - p.theta + math.pi) % (2 * math.pi) - math.pi
    fwd = (0.25 if abs(bearing) < 0.6 else 0.05) if dist > 0.15 else 0.0
    to_ball = (math.atan2(by - p.y, bx - p.x) - p.theta + math.pi) % (2 * math.pi) - math.pi
    nod = max(-0.6, min(0.5, math.atan2(0.45, max(math.hypot(bx - p.x, by - p.y), 0.1))))
    pan = max(-2.0, min(2.0, to_ball))
    kick = Kick.STRAIGHT if kick_ok and sim.ball_in_reach((r.team, r.number)) else None
    return Command(tick, r.team, r.number, fwd, 0.0, 2.0 * bearing, pan, nod, kick)


def chase(sim: FieldSimulation) -> dict:
    """Everyone walks at the ball, faces it, tracks it with the head, kicks when in reach."""
    tr = sim.truth()
    return {(r.team, r.number): _go(sim, r, tr.ball_x, tr.ball_y, tr.ball_x, tr.ball_y, True, tr.tick) for r in tr.robots}


def roles(sim: FieldSimulation) -> dict:
    """Goalie, two defenders, two strikers per team (see the module docstring)."""
    tr = sim.truth()
    bx, by = tr.ball_x, tr.ball_y
    L2, W2 = sim.pitch.half_length, sim.pitch.half_width
    cmds = {}
    for team in ("blue", "red"):
        s = 1.0 if team == "blue" else -1.0  # blue attacks +x
        mine = {r.number: r for r in tr.robots if r.team == team}
        strikers = sorted((n for n in mine if n >= 4), key=lambda n: math.hypot(mine[n].pose.x - bx, mine[n].pose.y - by))
        for n, r in mine.items():
            if n == 1:  # goalie: on its goal line, following the ball sideways
                tx, ty, kick = -s * (L2 - 0.3), max(-0.6, min(0.6, by)), False
            elif n in (2, 3):  # defenders: hold the own half, step in when the ball comes near
                hx, hy = -s * 0.5 * L2, (0.4 if n == 2 else -0.4) * W2
                near = math.hypot(bx - hx, by - hy) < 1.5
                tx, ty, kick = (bx, by, True) if near else (hx, hy, False)
            elif n == strikers[0]:  # the striker nearest to the ball goes for it
                tx, ty, kick = bx, by, True
            else:  # the other striker supports, a little behind and to the side
                tx, ty, kick = bx - s * 1.0, by + (1.0 if by < 0 else -1.0), False
            cmds[(team, n)] = _go(sim, r, tx, ty, bx, by, kick, tr.tick)
    return cmds


POLICIES = {"roles": roles, "chase": chase}


def run(seconds: float, seed: int, cameras: bool, policy: str = "roles", compiled: bool = True) -> tuple[float, float, float, int]:
    """Play ``seconds`` of a scripted match; return (simulated s, wall s, CPU s, camera objects) of the timed calls.

    ``compiled=False`` takes the camera frames from the numpy reference
    (``CameraRig.frame_numpy``) instead of the compiled kernel.
    """
    nao = load_robot("nao")
    robots = [(t, n, nao) for t in ("blue", "red") for n in range(1, 6)]
    sim = FieldSimulation(load_pitch("spl"), robots=robots, seed=seed)
    sim.rig.compiled = compiled and sim.rig.compiled
    ticks = int(round(seconds * sim.frame_rate))
    wall = cpu = 0.0
    objects = 0
    clock, cpu_clock = time.perf_counter, time.process_time
    for _ in range(ticks):
        # the field server's outputs for tick k (timed) ...
        t0, c0 = clock(), cpu_clock()
        if cameras:
            objects += sum(len(p.objects) for p in sim.perceptions().values())
        sim.truth()
        sim.events()
        wall += clock() - t0
        cpu += cpu_clock() - c0
        cmds = POLICIES[policy](sim)  # ... the agents' answers (not timed: other processes) ...
        t0, c0 = clock(), cpu_clock()
        sim.step(cmds)  # ... and the step to tick k + 1 (timed)
        wall += clock() - t0
        cpu += cpu_clock() - c0
    return sim.sim_time, wall, cpu, objects


def measure(policy: str, rounds: int, seconds: float, seed: int) -> dict:
    base_runs, cam_runs, ref_runs = [], [], []
    for _ in range(rounds):  # interleaved: the configurations see the same machine load
        base_runs.append(run(seconds, seed, False, policy))
        cam_runs.append(run(seconds, seed, True, policy))
        ref_runs.append(run(seconds, seed, True, policy, compiled=False))
    sim_b, wall_b, cpu_b, _ = min(base_runs, key=lambda r: r[1])
    sim_c, wall_c, cpu_c, objs = min(cam_runs, key=lambda r: r[1])
    sim_r, wall_r, _, _ = min(ref_runs, key=lambda r: r[1])
    ticks = sim_c * 30.0
    cam_us = (wall_c - wall_b * sim_c / sim_b) / ticks * 1e6
    ref_us = (wall_r - wall_b * sim_r / sim_b) / (sim_r * 30.0) * 1e6
    return {
        "x_realtime_cameras_numpy": sim_r / wall_r,
        "camera_us_per_tick_numpy": ref_us,
        "x_realtime_cameras": sim_c / wall_c,
        "x_realtime_baseline_no_cameras": sim_b / wall_b,
        "x_cpu_cameras": sim_c / cpu_c,
        "x_cpu_baseline_no_cameras": sim_b / cpu_b,
        "ms_per_sim_s_cameras": wall_c / sim_c * 1e3,
        "ms_per_sim_s_baseline": wall_b / sim_b * 1e3,
        "camera_us_per_tick": cam_us,
        "camera_objects_per_tick": objs / ticks,
        "simulated_s": sim_c,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per round (default 10)")
    ap.add_argument("--rounds", type=int, default=5, help="rounds per configuration, the fastest counts (default 5)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    run(2.0, args.seed, True)  # warm-up: imports, caches
    res = {name: measure(name, args.rounds, args.seconds, args.seed) for name in POLICIES}
    load1 = os.getloadavg()[0]
    print(f"5 v 5 NAO, SPL field, lockstep in-process, scripted commands; fastest of {args.rounds} x {args.seconds:g} simulated s")
    print(f"  machine load average {load0:.2f} -> {load1:.2f} on {os.cpu_count()} cores (other jobs slow both figures alike)")
    for name, r in res.items():
        print(f"  {name:5s}  baseline (physics, robots, referee, truth): {r['x_realtime_baseline_no_cameras']:7.1f} x real time ({r['ms_per_sim_s_baseline']:5.2f} ms / simulated s)")
        print(f"         + ten camera frames per tick           : {r['x_realtime_cameras']:7.1f} x real time ({r['ms_per_sim_s_cameras']:5.2f} ms / simulated s)"
              f"  cameras {r['camera_us_per_tick']:.0f} us / tick, {r['camera_objects_per_tick']:.1f} objects / tick; ratio {r['x_realtime_cameras'] / r['x_realtime_baseline_no_cameras']:.2f}")
        print(f"         + the numpy reference's frames         : {r['x_realtime_cameras_numpy']:7.1f} x real time"
              f"  cameras {r['camera_us_per_tick_numpy']:.0f} us / tick: the compiled kernel {r['camera_us_per_tick_numpy'] / max(r['camera_us_per_tick'], 1e-9):.1f} x cheaper")
    head = res["roles"]
    met = head["x_realtime_cameras"] >= TARGET_X_REALTIME
    print(f"  target >= {TARGET_X_REALTIME:g} x real time with cameras (roles match): {'met' if met else 'NOT met'}"
          f"; worst case (chase): {res['chase']['x_realtime_cameras']:.1f} x")
    ratios = {name: r["x_realtime_cameras"] / r["x_realtime_baseline_no_cameras"] for name, r in res.items()}
    ratio_met = min(ratios.values()) >= TARGET_RATIO
    print(f"  target >= {TARGET_RATIO:g} of the no-camera baseline (both matches): {'met' if ratio_met else 'NOT met'}"
          f" ({', '.join(f'{k} {v:.2f}' for k, v in ratios.items())})")
    out = {"bench": "field", "robots": 10, "rounds": args.rounds, "load_average": [round(load0, 2), round(load1, 2)],
           "target_x_realtime": TARGET_X_REALTIME, "target_met": met, "target_ratio": TARGET_RATIO, "target_ratio_met": ratio_met}
    for name, r in res.items():
        out[name] = {k: round(v, 3) for k, v in r.items()}
        out[name]["ratio_cameras_to_baseline"] = round(r["x_realtime_cameras"] / r["x_realtime_baseline_no_cameras"], 3)
    out["x_realtime_cameras"] = round(head["x_realtime_cameras"], 2)
    out["x_realtime_baseline_no_cameras"] = round(head["x_realtime_baseline_no_cameras"], 2)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
