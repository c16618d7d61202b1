"""``team-runtime experiment growth``: paper 1 §4.3 and Fig. 12, casebase growth and 1- vs 2-stage retrieval time.

Paper 1 (Herrero-Reder et al. 2017) §4.3: "if we only train situations with
the ball and one rival, a coarse discretization returns approximately 500
cases.  A second rival in the field would raise the number of cases over
1600.  However, if we include one rival and one mate in the scenario, the
number of cases grows over 3500 ... Fig. 12 shows the number of cases ...
both for coarse and fine discretization, plus the evolution of retrieval
times with respect to the volume of the casebase, both for conventional
(1 stage) and proposed (2-stages) retrieval."  §4.1: "After discretization,
we reduced our casebase from 25,000 to barely 3000 cases", equal discretized
inputs grouped by majority vote.  Fig. 12 (b) "duplicated the discretization
levels"; there the 1-stage time "goes up to 0.07 seconds" and the 2-stage
stays "under 0.03 seconds".

What this runs (constants in ``experiments.toml`` ``[growth]``):

1. For each scene (ball + 1 rival, ball + 2 rivals, ball + 1 rival + 1 mate:
   the field server's ``p1_ball_rival``, ``p1_ball_two_rivals``,
   ``p1_ball_rival_mate``) the scripted expert demonstrates ball seeking for
   ``demo_s`` simulated seconds (fresh draws, each until the ball is reached
   or ``episode_s``); the demonstration recorder keeps 4 (perception,
   command) pairs per second (§4.2) as raw seek-ball cases (30 features).
   One case in ``holdout_every`` is kept out as a retrieval query.
2. For the coarse and the fine preset (``robot_agent/cbr/config/discretization.toml``;
   fine doubles every table, Fig. 12 (b)): the raw cases, the cases after
   discretization and majority vote (:meth:`Casebase.vote`), and the growth
   of the voted casebase as raw cases accumulate; also for all three scenes
   together (the paper's 25,000 → 3,000).
3. On every voted casebase: median time of one 2-stage retrieval (Eq. 1
   Jaccard on the presence index, then Manhattan over the best masks) and of
   one 1-stage retrieval (Manhattan over all cases), on prepared queries
   (:meth:`Casebase.query`), smallest median of ``rounds`` interleaved
   rounds; and how often the 2-stage answer is the 1-stage (global) nearest.

Writes ``growth.json``, ``growth.png`` (Fig. 12 (a) coarse, (b) fine, (c)
retrieval time against casebase size, (d) growth curves) and a table into ``--out``.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from robot_agent.brain import normalize_motion
from robot_agent.cbr import Casebase, behaviour
from robot_agent.demonstrate import Recorder, ScriptedExpert
from robot_agent.hierarchy import ROLES
from team_runtime.specs import load_pitch, load_robot

from .common import (
    ExperimentError,
    Progress,
    add_common_arguments,
    draw_seeds,
    draw_start,
    learner_distance,
    load_config,
    make_sim,
    parse_rid,
    pick,
    place_start,
    pyplot,
    save_figure,
    seed_stream,
    table,
    write_json,
)

NAME = "growth"
DEFAULT_SEED = 12
PRESETS = ("coarse", "fine")
CURVE_POINTS = 12  #: points of each growth curve


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_common_arguments(p, NAME, DEFAULT_SEED)
    p.add_argument("--demo-s", type=float, default=None, help="demonstrated simulated seconds per scene (default from the config)")


def demonstrate(sim, scenario: str, demo_s: float, episode_s: float, rng: np.random.Generator, learner, reach_m: float,
                progress: Progress, label: str) -> tuple[np.ndarray, np.ndarray, int]:
    """Raw seek-ball cases (features (N, 30), motions (N, 3)) from the scripted expert at 4 Hz; and the episode count."""

    robot, pitch = load_robot("aibo-ers7"), load_pitch("four-legged")
    layout = behaviour("seek_ball")
    expert = ScriptedExpert(robot, pitch)
    rec = Recorder(instance_fn=lambda p: layout.instance_from_camera(p.objects, p.head_pan, p.head_nod, robot.head, ROLES))
    ticks_per_episode = int(math.ceil(episode_s * sim.frame_rate))
    simulated, episodes, next_report = 0.0, 0, demo_s / 5
    while simulated < demo_s:
        st = draw_start(sim, scenario, draw_seeds(rng, 1)[0])
        place_start(sim, st, draw_seeds(rng, 1)[0])
        expert.reset()
        rec.restart()
        for _ in range(ticks_per_episode):
            p = sim.perceptions()[learner]
            cmd = expert.step(p)
            rec.step(p, cmd)
            sim.step({learner: cmd})
            if learner_distance(sim.truth(), learner)[0] <= reach_m:
                break
        simulated += sim.sim_time
        episodes += 1
        if simulated >= next_report or simulated >= demo_s:
            progress(f"{label}: {min(simulated, demo_s):6.0f}/{demo_s:.0f} simulated s demonstrated, {rec.recorded} raw cases")
            while next_report <= simulated:
                next_report += demo_s / 5
    X, _ = layout.matrix(s.instance for s in rec.samples)
    M = np.array([normalize_motion(s.command.forward, s.command.strafe, s.command.turn, robot).as_tuple() for s in rec.samples])
    return X, M.reshape(-1, 3), episodes


def distinct_growth(cb, n: int, points: int = CURVE_POINTS) -> list[tuple[int, int]]:
    """(raw cases, distinct discretized inputs among the first raw cases) along the recording order."""
    ids, A = cb.coded_rows()
    order = np.argsort(ids)
    A = np.ascontiguousarray(A[order])
    out = []
    for k in sorted(set(int(round(x)) for x in np.linspace(n / points, n, points))):
        out.append((k, int(len(np.unique(A[:k], axis=0)))))
    return out


def time_retrieval(cb, queries, rounds: int) -> dict[str, Any]:
    """Median µs of one 2-stage and one 1-stage retrieval (smallest of interleaved rounds) and their agreement."""
    qs = [cb.query(i) for i in queries]
    for q in qs[:10]:
        cb.retrieve(q)
    best = {"two": math.inf, "one": math.inf}
    clock = time.perf_counter_ns
    first: dict[str, list] = {}
    for r in range(rounds):
        for key, fn in (("two", lambda q: cb.retrieve(q)), ("one", lambda q: cb.retrieve(q, two_stage=False))):
            ts, res = [], []
            for q in qs:
                t0 = clock()
                x = fn(q)
                ts.append(clock() - t0)
                res.append(x)
            best[key] = min(best[key], statistics.median(ts) / 1e3)
            if r == 0:
                first[key] = res
    same = sum(a.case_id == b.case_id or abs(a.distance - b.distance) <= 1e-9 for a, b in zip(first["two"], first["one"]))
    cands = [r.candidates for r in first["two"]]
    return {"two_stage_us": best["two"], "one_stage_us": best["one"], "queries": len(qs),
            "two_stage_finds_global_nearest": same / len(qs) if qs else None,
            "mean_candidates": float(np.mean(cands)) if cands else None,
            "mean_distance_two_stage": float(np.mean([r.distance for r in first["two"]])) if qs else None}


def plot(out: Path, res: dict[str, Any], labels: list[str], paper: dict[str, Any]) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(13.0, 9.0))
    x = np.arange(len(labels))
    rows = res["scenes"]
    for ax, preset, tag in ((axes[0, 0], "coarse", "(a)"), (axes[0, 1], "fine", "(b)")):
        voted = [r[preset]["after_vote"] for r in rows]
        raw = [r["raw_cases"] for r in rows]
        ax.bar(x - 0.2, raw, width=0.4, color="0.8", label="raw cases (4 Hz)")
        ax.bar(x + 0.2, voted, width=0.4, color="tab:blue", label="after discretization + vote")
        if preset == "coarse":
            ax.plot(x + 0.2, paper["paper_cases_coarse"], "k_", ms=24, mew=2.5, label="paper (coarse): ~500, >1,600, >3,500")
        ax.set_xticks(x)
        ax.set_xticklabels(labels, fontsize=8)
        ax.set_ylabel("cases")
        ax2 = ax.twinx()
        t2 = [r[preset]["timing"]["two_stage_us"] for r in rows]
        t1 = [r[preset]["timing"]["one_stage_us"] for r in rows]
        ax2.plot(x, t1, "o-", color="tab:red", label="1-stage retrieval")
        ax2.plot(x, t2, "s-", color="tab:green", label="2-stage retrieval")
        ax2.set_ylabel("median time per retrieval (µs)")
        ax2.set_ylim(0, max(t1 + t2) * 1.3)
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper left")
        ax.set_ylim(0, max(raw) * 1.35)
        ax.set_title(f"{tag} {preset} discretization: cases and retrieval time per scene", fontsize=10)
    ax = axes[1, 0]
    for preset, marker in (("coarse", "o"), ("fine", "s")):
        pts = sorted([(r[preset]["after_vote"], r[preset]["timing"]) for r in rows] + [(res["total"][preset]["after_vote"], res["total"][preset]["timing"])],
                     key=lambda p: p[0])
        n = [p[0] for p in pts]
        ax.plot(n, [p[1]["one_stage_us"] for p in pts], marker=marker, color="tab:red", ls="-" if preset == "coarse" else "--", label=f"1-stage, {preset}")
        ax.plot(n, [p[1]["two_stage_us"] for p in pts], marker=marker, color="tab:green", ls="-" if preset == "coarse" else "--", label=f"2-stage, {preset}")
    ax.set_xlabel("cases in the casebase (each scene, and all three together)")
    ax.set_ylabel("median time per retrieval (µs)")
    ax.set_title("(c) retrieval time against the casebase volume", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    for r, label in zip(rows, labels):
        for preset, ls in (("coarse", "-"), ("fine", "--")):
            xs, ys = zip(*r[preset]["growth"])
            ax.plot(xs, ys, ls=ls, label=f"{label}, {preset}")
    ax.set_xlabel("raw cases recorded")
    ax.set_ylabel("cases after discretization + vote")
    ax.set_title("(d) casebase growth while demonstrating", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.suptitle("paper 1 Fig. 12: casebase size against the scene's objects, 1- vs 2-stage retrieval", fontsize=11)
    return save_figure(fig, out / "growth.png")


def main(args: argparse.Namespace) -> int:
    try:
        cfg = load_config(NAME, args.config)
        rng = seed_stream(args.seed)
    except ExperimentError as exc:
        print(f"experiment growth: {exc}")
        return 2
    q = args.quick
    learner = parse_rid(cfg["learner"])
    reach = float(cfg["reach_m"])
    scenarios, labels = list(cfg["scenarios"]), list(cfg["labels"])
    demo_s = args.demo_s if args.demo_s is not None else float(pick(cfg, "demo_s", q))
    episode_s = float(cfg["episode_s"])
    hold, n_q, rounds = int(cfg["holdout_every"]), int(pick(cfg, "queries", q)), int(cfg["rounds"])
    if not demo_s > 0 or hold < 2 or len(labels) != len(scenarios):
        print("experiment growth: --demo-s must be > 0, holdout_every >= 2 and one label per scenario")
        return 2

    layout = behaviour("seek_ball")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    progress = Progress(NAME)
    progress(f"seed {args.seed}; {demo_s:.0f} simulated s of demonstration per scene; results into {out}/" + (" (quick)" if q else ""))
    sim = make_sim(scenarios[0], 0)
    scenes, all_X, all_M, all_Q = [], [], [], []
    for sc, label in zip(scenarios, labels):
        X, M, episodes = demonstrate(sim, sc, demo_s, episode_s, rng, learner, reach, progress, label)
        keep = np.ones(len(X), dtype=bool)
        keep[hold - 1 :: hold] = False
        Xt, Mt, Xq = X[keep], M[keep], X[~keep]
        queries = [layout.instance_from_vector(v) for v in Xq[:n_q]]
        row: dict[str, Any] = {"scenario": sc, "label": label, "episodes": episodes, "raw_cases": int(len(Xt)),
                               "held_out_queries": int(len(Xq))}
        for preset in PRESETS:
            cb = Casebase.from_arrays(layout, Xt, Mt, discretizer=preset)
            growth = distinct_growth(cb, len(Xt))
            t0 = time.perf_counter()
            vote = cb.vote(apply=True)
            vote_s = time.perf_counter() - t0
            timing = time_retrieval(cb, queries, rounds)
            row[preset] = {"after_vote": len(cb), "removed_by_vote": len(vote.removed_ids), "masks": len(cb.masks()),
                           "growth": growth, "vote_s": round(vote_s, 2), "timing": timing}
            if growth[-1][1] != len(cb):
                raise RuntimeError(f"{label} {preset}: {growth[-1][1]} distinct inputs but {len(cb)} cases after the vote")
            progress(f"{label}, {preset}: {len(Xt)} raw -> {len(cb)} after vote; retrieval 2-stage "
                     f"{timing['two_stage_us']:.1f} us, 1-stage {timing['one_stage_us']:.1f} us")
        raw_cb = Casebase.from_arrays(layout, Xt, Mt, discretizer=False)
        row["raw_timing"] = time_retrieval(raw_cb, queries, rounds)
        scenes.append(row)
        all_X.append(Xt)
        all_M.append(Mt)
        all_Q.append(queries)
    X, M = np.concatenate(all_X), np.concatenate(all_M)
    mixed = [q for qs in all_Q for q in qs[: max(1, n_q // len(all_Q))]]  # queries of every scene
    total: dict[str, Any] = {"raw_cases": int(len(X))}
    for preset in PRESETS:
        cb = Casebase.from_arrays(layout, X, M, discretizer=preset)
        cb.vote(apply=True)
        total[preset] = {"after_vote": len(cb), "timing": time_retrieval(cb, mixed, rounds)}
    progress(f"all three scenes: {len(X)} raw -> {total['coarse']['after_vote']} (coarse), {total['fine']['after_vote']} (fine)")
    res = {"scenes": scenes, "total": total}
    paper = {k: cfg[k] for k in ("paper_cases_coarse", "paper_raw_total", "paper_after_vote_total", "paper_fine_one_stage_s", "paper_fine_two_stage_s")}
    png = plot(out, res, labels, paper)

    rows = []
    for r, pc in zip(scenes, paper["paper_cases_coarse"]):
        c, f = r["coarse"], r["fine"]
        rows.append([r["label"], f"~{pc:,}" if pc == paper["paper_cases_coarse"][0] else f">{pc:,}", r["raw_cases"], c["after_vote"], f["after_vote"],
                     c["timing"]["two_stage_us"], c["timing"]["one_stage_us"], f["timing"]["two_stage_us"], f["timing"]["one_stage_us"],
                     f"{100 * f['timing']['two_stage_finds_global_nearest']:.0f} %"])
    rows.append(["all three scenes", f"{paper['paper_raw_total']:,} raw -> ~{paper['paper_after_vote_total']:,}", total["raw_cases"],
                 total["coarse"]["after_vote"], total["fine"]["after_vote"], total["coarse"]["timing"]["two_stage_us"],
                 total["coarse"]["timing"]["one_stage_us"], total["fine"]["timing"]["two_stage_us"], total["fine"]["timing"]["one_stage_us"],
                 f"{100 * total['fine']['timing']['two_stage_finds_global_nearest']:.0f} %"])
    header = ["scene", "paper (coarse)", "raw", "coarse", "fine", "coarse 2-st us", "coarse 1-st us", "fine 2-st us", "fine 1-st us",
              "fine 2-st = global nearest"]
    print()
    print(table(rows, header))
    tbl = out / "growth_table.txt"
    tbl.write_text(table(rows, header) + "\n")
    notes = differences(res, paper, demo_s)
    print()
    for n in notes:
        print(f"- {n}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    summary = {
        "experiment": NAME,
        "paper": "Herrero-Reder et al. 2017, §4.1, §4.3, Fig. 12",
        "seed": args.seed,
        "quick": q,
        "config": {"scenarios": scenarios, "demo_s": demo_s, "episode_s": episode_s, "holdout_every": hold, "queries": n_q,
                   "rounds": rounds, "source": cfg["_source"]},
        "paper_figures": paper,
        "results": res,
        "differences": notes,
        "load_average_end": load,
        "plots": [str(png)],
        "table": str(tbl),
        "wall_s": round(progress.elapsed, 1),
    }
    js = write_json(out / "growth.json", summary)
    progress(f"wrote {js}, {png}, {tbl}")
    return 0


def differences(res: dict[str, Any], paper: dict[str, Any], demo_s: float) -> list[str]:
    s = res["scenes"]
    c = [r["coarse"]["after_vote"] for r in s]
    notes = [
        f"coarse casebase sizes {', '.join(f'{x:,}' for x in c)} against the paper's ~500, >1,600, >3,500. The paper does "
        f"not say how long each scene was trained; ours is {demo_s:.0f} simulated s per scene, and the voted size still "
        "grows with more demonstration (panel (c)), so the absolute sizes depend on that choice; the order of the scenes "
        "is the comparable part.",
        f"all scenes together: {res['total']['raw_cases']:,} raw cases -> {res['total']['coarse']['after_vote']:,} after "
        f"coarse discretization and vote (paper 25,000 -> about 3,000, including other situations).",
    ]
    if len(c) == 3 and not (c[0] < c[1] < c[2]):
        notes.append("the order of the scenes differs from the paper's (ball + 1 rival < ball + 2 rivals < ball + rival + mate).")
    agree = min(r[p]["timing"]["two_stage_finds_global_nearest"] for r in s for p in PRESETS)
    f1 = max(r["fine"]["timing"]["one_stage_us"] for r in s)
    f2 = max(r["fine"]["timing"]["two_stage_us"] for r in s)
    notes.append(
        f"retrieval time: fine 1-stage up to {f1:.0f} us and 2-stage up to {f2:.0f} us per query here, against the "
        "paper's 0.07 s and < 0.03 s on the Aibo's 576 MHz MIPS CPU with the casebase in its own code; the ratio "
        f"1-stage / 2-stage is the comparable part. 2-stage retrieval is exact within the Jaccard-best masks (Eq. 1); it "
        f"returned the global (1-stage) nearest case for {100 * agree:.0f} % of the queries (a mask mismatch costs a whole "
        "feature per missing object, so the nearest case nearly always shares the query's mask).")
    return notes


if __name__ == "__main__":  # pragma: no cover
    import sys

    ap = argparse.ArgumentParser(prog="python -m team_runtime.apps.experiments.growth")
    add_arguments(ap)
    sys.exit(main(ap.parse_args()))
