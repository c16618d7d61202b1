"""Benchmark: the field server alone, 5 v 5 NAOs on the SPL field, all ten cameras on.

In-process, lockstep with no agents: every tick a scripted controller (each
robot walks at the ball, turning towards it, head tracking it, kicking when it
can) gives ten commands; the simulation steps, and the field server's outputs
for the tick are built: ten perceptions (camera projection of every object in
every camera), the truth, the referee events.  Only the simulation's calls are
timed (the scripted controller stands in for the agents, which run in other
processes).

Reported: simulated seconds per wall second with cameras, and the baseline
measured in the same run on the same scripted match: physics, robot models,
referee and truth alone (no camera frames).  Target (DESIGN.md): >= 50 x real
time with cameras.  The last line is JSON.

    .venv/bin/python bench/field.py [--seconds 20] [--rounds 3] [--seed 1]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

from team_runtime.messages import Command, Kick

from field_server.sim import FieldSimulation

TARGET_X_REALTIME = 50.0  #: DESIGN.md, "Targets": field server alone, 5 v 5, cameras on


def scripted(sim: FieldSimulation) -> dict:
    """Walk at the ball, face it, track it with the head, kick straight when in reach."""
    tr = sim.truth()
    bx, by = tr.ball_x, tr.ball_y
    cmds = {}
    for r in tr.robots:
        p = r.pose
        dx, dy = bx - p.x, by - p.y
        bearing = math.atan2(dy, dx) - p.theta
        bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
        dist = math.hypot(dx, dy)
        fwd = 0.25 if abs(bearing) < 0.6 else 0.05
        nod = max(-0.6, min(0.5, math.atan2(0.45, max(dist, 0.1))))
        pan = max(-2.0, min(2.0, bearing))
        kick = Kick.STRAIGHT if sim.ball_in_reach((r.team, r.number)) else None
        cmds[(r.team, r.number)] = Command(tr.tick, r.team, r.number, fwd, 0.0, 2.0 * bearing, pan, nod, kick)
    return cmds


def run(seconds: float, seed: int, cameras: bool) -> tuple[float, float, float, int]:
    """Play ``seconds`` of the scripted match; return (simulated s, wall s, CPU s, camera objects) of the timed calls."""
    robots = [(t, n, "nao") for t in ("blue", "red") for n in range(1, 6)]
    sim = FieldSimulation("spl", robots=robots, seed=seed)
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
        cmds = scripted(sim)  # ... the agents' answers (not timed: other processes) ...
        t0, c0 = clock(), cpu_clock()
        sim.step(cmds)  # ... and the step to tick k + 1 (timed)
        wall += clock() - t0
        cpu += cpu_clock() - c0
    return sim.sim_time, wall, cpu, objects


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per round (default 20)")
    ap.add_argument("--rounds", type=int, default=3, help="rounds per configuration, the fastest counts (default 3)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    run(2.0, args.seed, True)  # warm-up: imports, caches
    # interleave the two configurations so that both see the same machine load
    base_runs, cam_runs = [], []
    for _ in range(args.rounds):
        base_runs.append(run(args.seconds, args.seed, False))
        cam_runs.append(run(args.seconds, args.seed, True))
    sim_b, wall_b, cpu_b, _ = min(base_runs, key=lambda r: r[1])
    sim_c, wall_c, cpu_c, objs = min(cam_runs, key=lambda r: r[1])
    load1 = os.getloadavg()[0]
    x_base, x_cam = sim_b / wall_b, sim_c / wall_c
    xc_base, xc_cam = sim_b / cpu_b, sim_c / cpu_c
    ticks = sim_c * 30.0
    print(f"5 v 5 NAO, SPL field, {args.rounds} x {args.seconds:g} simulated s per configuration (fastest round), lockstep in-process, scripted commands")
    print(f"  machine load average {load0:.2f} -> {load1:.2f} on {os.cpu_count()} cores (shared: other processes slow both figures alike)")
    print(f"  physics + robots + referee + truth (baseline): {x_base:8.1f} x real time  ({wall_b / sim_b * 1e3:6.2f} ms per simulated s; CPU time: {xc_base:.1f} x)")
    print(f"  ... plus 10 camera frames per tick           : {x_cam:8.1f} x real time  ({wall_c / sim_c * 1e3:6.2f} ms per simulated s; CPU time: {xc_cam:.1f} x)")
    print(f"  cameras cost {((wall_c - wall_b * sim_c / sim_b) / ticks) * 1e6:.0f} us per tick for 10 robots; {objs / ticks:.1f} camera objects per tick")
    print(f"  with cameras / baseline = {x_cam / x_base:.2f}; target >= {TARGET_X_REALTIME:g} x real time: {'met' if x_cam >= TARGET_X_REALTIME else 'NOT met'}")
    print(
        json.dumps(
            {
                "bench": "field",
                "robots": 10,
                "simulated_s": round(sim_c, 3),
                "rounds": args.rounds,
                "x_realtime_cameras": round(x_cam, 2),
                "x_realtime_baseline_no_cameras": round(x_base, 2),
                "ratio_cameras_to_baseline": round(x_cam / x_base, 3),
                "x_cpu_cameras": round(xc_cam, 2),
                "x_cpu_baseline_no_cameras": round(xc_base, 2),
                "camera_objects_per_tick": round(objs / ticks, 2),
                "load_average": [round(load0, 2), round(load1, 2)],
                "target_x_realtime": TARGET_X_REALTIME,
                "target_met": x_cam >= TARGET_X_REALTIME,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
