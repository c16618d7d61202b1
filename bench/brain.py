"""Benchmark: the Aibo agent's brain step, in process (no Zenoh), against the field simulation's own tick.

Issue 12's target: an agent's brain step p50 <= 0.4 ms, p99 <= 1.5 ms in the
3 v 3.  Phases, all in one run and from one seed:

0. a small seek-ball casebase demonstrated in-process by the scripted expert
   (a few Fig. 9 starts, :mod:`team_runtime.apps.experiments.common`);
1. **match**: the 3 v 3 from kick-off, already playing
   (``match_3v3_playing``), all six robots learning (``learn`` mode, each on
   its own copy of the casebase), in lockstep exactly as the agent
   processes run it (:func:`~team_runtime.apps.experiments.common.lockstep`:
   perceptions and team-world messages through the codec, mates' messages
   delivered at tick k -> k + 1); every ``AiboBrain.step`` is timed, and the
   field simulation's tick (``sim.step`` + ``sim.perceptions``) in the same
   loop is the yardstick: the ratio brain step / field tick is printed, as
   the machine's load moves both;
2. **demo**: one learner on ``p1_ball_two_rivals`` episode after episode
   (reset at the ball or after 15 simulated s), the demo's learning phase.

Each brain step is timed in wall time (``perf_counter``) and in the
thread's CPU time (``thread_time``): on a shared machine the wall p99 is the
time a step waited for a core, the CPU time what the code costs; the
targets are printed as met / missed for both.  The brain's own per-part
costs (``AiboBrain.stats()["parts_ms"]``) are printed for both phases.  ``--profile`` runs cProfile over the demo phase's brain
steps instead and prints the top functions.  The last line is JSON.

    .venv/bin/python bench/brain.py [--ticks 600] [--demo-steps 2400] [--seed 20170213] [--profile]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # this checkout's packages, not an installed copy

import numpy as np  # noqa: E402

from team_runtime.latency import percentiles_ms  # noqa: E402

SEED = 20170213  #: one seed for the whole run (paper 1's online date)
TARGET_P50_MS, TARGET_P99_MS = 0.4, 1.5  #: issue 12: agent brain step in the 3 v 3
TRAIN_SITUATIONS = [["p1_ball_alone", 2], ["p1_ball_rival", 3], ["p1_ball_two_rivals", 2], ["p1_ball_rival_mate", 1]]
LEARNER = ("blue", 1)
EPISODE_S = 15.0  #: a demo episode ends at the ball or after this many simulated seconds
REACH_M = 0.28  #: the learner has reached the ball within this distance, m (experiments.toml)
WARMUP_TICKS = 30  #: the first second of each phase is not timed (caches, first retrievals)


def train(folder: Path, rng: np.random.Generator, quick: bool) -> Path:
    from team_runtime.apps.experiments.common import Progress, make_sim, train_by_demonstration, training_starts

    db = folder / "seed.sqlite"
    sim = make_sim("p1_ball_rival", 0)
    situations = TRAIN_SITUATIONS[:2] if quick else TRAIN_SITUATIONS
    starts, _ = training_starts(sim, situations, rng, LEARNER, 0.35)
    tr = train_by_demonstration(db, sim, starts, 1, rng, learner=LEARNER, reach_m=REACH_M, max_s=EPISODE_S,
                                progress=Progress("train", open("/dev/null", "w")))
    print(f"[train] {tr.recorded} demonstrated cases -> {tr.after_vote} after the vote", flush=True)
    return db


class StepTimer:
    """Wraps a brain's ``step``: wall time (perf_counter) and this thread's CPU time (thread_time) of each call.

    On a shared machine the wall time includes the times the process waited
    for a core; the CPU time does not, and shows what the code costs.
    """

    def __init__(self, brain: Any):
        self.wall: list[float] = []
        self.cpu: list[float] = []
        real = brain.step
        wall, cpu = self.wall.append, self.cpu.append
        clock, cpu_clock = time.perf_counter, time.thread_time

        def step(p, state):
            t0, c0 = clock(), cpu_clock()
            cmd = real(p, state)
            cpu(cpu_clock() - c0)
            wall(clock() - t0)
            return cmd

        brain.step = step


def match(folder: Path, db: Path, seed: int, ticks: int) -> dict[str, Any]:
    """Phase 1: the 3 v 3, six learners; brain step and field tick times."""
    from field_server.sim import FieldSimulation
    from robot_agent.brain import AiboBrain
    from team_runtime.apps.experiments.common import lockstep, scenario_path
    from team_runtime.specs import load_pitch, load_robot

    sim = FieldSimulation(scenario=scenario_path("match_3v3_playing"), seed=seed)
    robot, pitch = load_robot("aibo-ers7"), load_pitch("four-legged")
    brains = {}
    for team, n in sim.ids:
        cb = folder / f"{team}{n}.sqlite"
        shutil.copy(db, cb)
        brains[(team, n)] = AiboBrain(robot, pitch, team, n, mode="learn", casebase=str(cb))
    timers = [StepTimer(b) for b in brains.values()]
    field_s: list[float] = []
    field_cpu: list[float] = []
    clock, cpu_clock = time.perf_counter, time.thread_time
    real_step = sim.step

    def timed_step(cmds) -> None:  # the field's tick: physics, referee and the next tick's perceptions
        t0, c0 = clock(), cpu_clock()
        real_step(cmds)
        sim.perceptions()
        field_cpu.append(cpu_clock() - c0)
        field_s.append(clock() - t0)

    sim.step = timed_step
    try:
        lockstep(sim, brains, ticks)
        parts = {f"{t}/{n}": b.stats().get("parts_ms", {}) for (t, n), b in brains.items()}
    finally:
        for b in brains.values():
            b.close()
    w = WARMUP_TICKS
    return {
        "step_ms": percentiles_ms([s for t in timers for s in t.wall[w:]]),
        "step_cpu_ms": percentiles_ms([s for t in timers for s in t.cpu[w:]]),
        "field_tick_ms": percentiles_ms(field_s[w:]),
        "field_tick_cpu_ms": percentiles_ms(field_cpu[w:]),
        "parts_ms": parts,
    }


def demo(folder: Path, db: Path, seed: int, steps: int, profile: bool) -> dict[str, Any]:
    """Phase 2: one learner on p1_ball_two_rivals, episode after episode (optionally under cProfile)."""
    from team_runtime.apps.experiments.common import make_brain, make_sim, scenario_path

    cb = folder / "demo.sqlite"
    shutil.copy(db, cb)
    sim = make_sim(scenario_path("p1_ball_two_rivals"), seed)
    brain = make_brain("learn", cb, LEARNER)
    timer = None if profile else StepTimer(brain)
    prof = None
    if profile:
        import cProfile

        prof = cProfile.Profile()
    done = 0
    try:
        while done < steps:
            sim.reset()
            sim.events()
            brain.reset()
            for _ in range(int(EPISODE_S * sim.frame_rate)):
                p = sim.perceptions()[LEARNER]
                if prof is not None:
                    prof.enable()
                cmd = brain.step(p, sim.state)
                if prof is not None:
                    prof.disable()
                sim.step({LEARNER: cmd})
                for e in sim.events():
                    if e.kind == "collision" and "blue/1" in e.detail.split():
                        brain.collided(e.sim_time)
                done += 1
                t = sim.truth()
                r = next(x for x in t.robots if (x.team, x.number) == LEARNER)
                if done >= steps or np.hypot(r.pose.x - t.ball_x, r.pose.y - t.ball_y) <= REACH_M:
                    break
        parts = brain.stats().get("parts_ms", {})
    finally:
        brain.close()
    out: dict[str, Any] = {"parts_ms": parts}
    if timer is not None:
        out["step_ms"], out["step_cpu_ms"] = percentiles_ms(timer.wall[WARMUP_TICKS:]), percentiles_ms(timer.cpu[WARMUP_TICKS:])
    if prof is not None:
        import io
        import pstats

        buf = io.StringIO()
        st = pstats.Stats(prof, stream=buf)
        st.sort_stats("tottime").print_stats(25)
        st.sort_stats("cumulative").print_stats(40)
        out["profile"] = buf.getvalue()
        out["profile_s_per_step"] = st.total_tt / max(1, done)
        out["profile_calls_per_step"] = st.total_calls / max(1, done)
    return out


def _fmt(lat: dict) -> str:
    return f"p50 {lat['p50']:.3f} ms  p99 {lat['p99']:.3f} ms  (n={lat['count']})"


def _parts_table(parts: dict) -> str:
    rows = [f"    {name:<18} p50 {v['p50']:.3f} ms  p99 {v['p99']:.3f} ms" for name, v in parts.items()]
    return "\n".join(rows) if rows else "    (no per-part costs reported)"


def _parts_by_robot(parts: dict) -> str:
    robots = list(parts)
    names = list(dict.fromkeys(n for v in parts.values() for n in v))
    head = "    " + " " * 18 + "".join(f"{r:>9}" for r in robots)
    rows = [f"    {n:<18}" + "".join(f"{parts[r][n]['p50']:9.3f}" if n in parts[r] else f"{'-':>9}" for r in robots) for n in names]
    return "\n".join([head, *rows])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=600, help="3 v 3 ticks (default 600 = 20 simulated s)")
    ap.add_argument("--demo-steps", type=int, default=2400, help="brain steps of the demo phase (default 2400)")
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--profile", action="store_true", help="cProfile the demo phase's brain steps (skips the match)")
    ap.add_argument("--quick", action="store_true", help="a short smoke run")
    args = ap.parse_args(argv)
    if args.quick:
        args.ticks, args.demo_steps = 90, 120
    rng = np.random.default_rng(args.seed)
    result: dict[str, Any] = {"seed": args.seed}
    with tempfile.TemporaryDirectory(prefix="bench-brain-") as tmp:
        folder = Path(tmp)
        db = train(folder, rng, args.quick)
        match_seed, demo_seed = (int(s) for s in rng.integers(0, 2**31 - 1, size=2))
        if not args.profile:
            m = match(folder, db, match_seed, args.ticks)
            result["match"] = m
            ratio = m["step_ms"]["p50"] / m["field_tick_ms"]["p50"]
            ratio_cpu = m["step_cpu_ms"]["p50"] / m["field_tick_cpu_ms"]["p50"]
            m["step_over_field_tick_p50"], m["step_over_field_tick_cpu_p50"] = ratio, ratio_cpu
            print(f"[match] 3 v 3, six learners, {args.ticks} ticks: brain step wall {_fmt(m['step_ms'])}")
            print(f"[match]                                    brain step CPU  {_fmt(m['step_cpu_ms'])}")
            print(f"[match] field tick (physics + six perceptions) wall {_fmt(m['field_tick_ms'])}, CPU {_fmt(m['field_tick_cpu_ms'])}")
            print(f"[match] brain step p50 / field tick p50: wall {ratio:.2f}, CPU {ratio_cpu:.2f}")
            print("[match] per part, p50 ms of each robot (the brains' stats()['parts_ms']):\n" + _parts_by_robot(m["parts_ms"]))
        d = demo(folder, db, demo_seed, args.demo_steps, args.profile)
        result["demo"] = {k: v for k, v in d.items() if k != "profile"}
        if args.profile:
            print(d["profile"])
            print(f"[profile] {1e3 * d['profile_s_per_step']:.3f} ms and {d['profile_calls_per_step']:.0f} function calls per step under cProfile")
        else:
            print(f"[demo] p1_ball_two_rivals, {args.demo_steps} steps: brain step wall {_fmt(d['step_ms'])}")
            print(f"[demo]                                    brain step CPU  {_fmt(d['step_cpu_ms'])}")
            print("[demo] per part:\n" + _parts_table(d["parts_ms"]))
    if "match" in result:
        targets = {}
        for label, key in (("wall", "step_ms"), ("CPU", "step_cpu_ms")):
            s = result["match"][key]
            for q, target in (("p50", TARGET_P50_MS), ("p99", TARGET_P99_MS)):
                met = s[q] <= target
                targets[f"{q}_{label.lower()}"] = met
                print(f"target brain step {q} <= {target} ms (3 v 3, {label} time): {s[q]:.3f} ms {'met' if met else 'MISSED'}")
        result["targets"] = targets
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
