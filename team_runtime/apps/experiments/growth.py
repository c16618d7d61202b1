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
   ``p1_ball_rival_mate``) a fixed set of ``situations`` starts (the Fig. 9
   protocol: trained situations, never a robot on the straight path) is
   demonstrated by the scripted expert in turn, ``repeats`` rounds (each
   episode until the ball is reached or ``episode_s``), through the brain's
   ``demonstrate`` mode: 4 (perception, command) pairs per second (§4.2),
   as the agent records them (the scripted expert drives and points the
   head), as raw seek-ball cases (30 features).  One case in ``holdout_every`` is kept out as a retrieval query.
2. For the coarse and the fine preset (``robot_agent/cbr/config/discretization.toml``;
   fine doubles every table, Fig. 12 (b)): the raw cases, the cases after
   discretization and majority vote (:meth:`Casebase.vote`), and the growth
   of the voted casebase as raw cases accumulate, with its plateau (the
   share of the final cases that the last 20 % of the raw cases added); also
   for all three scenes together (the paper's 25,000 → 3,000).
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

from robot_agent.cbr import Casebase, behaviour

from .common import (
    ExperimentError,
    Progress,
    add_common_arguments,
    ci_text,
    draw_seeds,
    load_config,
    make_brain,
    make_sim,
    mean_ci95,
    paired,
    parse_rid,
    parse_seeds,
    pick,
    pyplot,
    run_episode,
    save_figure,
    seed_runs,
    seed_stream,
    table,
    training_starts,
    write_json,
)

NAME = "growth"
DEFAULT_SEED = 12
PRESETS = ("coarse", "fine")
CURVE_POINTS = 20  #: points of each growth curve
TAIL_FRACTION = 0.2  #: the plateau is judged on the last fifth of the raw cases
PLATEAU_SHARE = 0.05  #: a curve is flat when that last fifth added less than this share of its final cases


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_common_arguments(p, NAME, DEFAULT_SEED)
    p.add_argument("--repeats", type=int, default=None, help="rounds over each scene's fixed situations (default from the config)")
    p.add_argument("--seeds", default=None, help="comma-separated seeds: one run per seed into OUT/seed-N, then the "
                   "statistics over the seeds (mean, 95 %% interval, paired differences between scenes)")


def demonstrate(sim, scenario: str, situations: int, repeats: int, episode_s: float, rng: np.random.Generator, learner,
                reach_m: float, corridor_m: float, progress: Progress, label: str) -> tuple[np.ndarray, np.ndarray, int, list]:
    """Raw seek-ball cases (features (N, 30), motions (N, 3)) of a fixed set of situations demonstrated again and again.

    Paper 1 §4.2 trains "the different locations in Fig. 9": ``situations``
    starts of ``scenario`` are drawn once (never a robot on the straight path,
    like the Fig. 9 set of ``fig10``) and demonstrated in turn, round after
    round, ``repeats`` rounds; a repeat differs by walk and sensor noise only.
    The brain's ``demonstrate`` mode records at 4 Hz, as an agent demonstrating
    does.  Returns the features, the motions, the number of episodes and the
    starts.
    """
    starts, _ = training_starts(sim, [[scenario, situations]], rng, learner, corridor_m)
    brain = make_brain("demonstrate", None, learner)
    layout = brain.demo_module.layout
    try:
        simulated, episodes = 0.0, 0
        for r in range(repeats):
            for st in starts:
                ep = run_episode(sim, brain, st, draw_seeds(rng, 1)[0], learner=learner, reach_m=reach_m, max_s=episode_s)
                simulated += ep.frames / sim.frame_rate
                episodes += 1
            if r == repeats - 1 or (r + 1) % max(1, repeats // 5) == 0:
                progress(f"{label}: round {r + 1}/{repeats} of {len(starts)} situations, {simulated:.0f} simulated s, "
                         f"{brain.recorded} raw cases")
        cases = sorted(brain.demo_casebase, key=lambda c: c.id)
    finally:
        brain.hierarchy.close()  # the raw cases are what is measured here: no vote into a store
    X, _ = layout.matrix(c.instance for c in cases)
    M = np.array([c.solution.motion.as_tuple() for c in cases])
    return X, M.reshape(-1, 3), episodes, starts


def plateau(growth: list[tuple[int, int]], tail: float = TAIL_FRACTION) -> dict[str, Any]:
    """How much the last ``tail`` of the raw cases added to the voted casebase (a flat curve adds little)."""
    n, final = growth[-1]
    cut = n * (1.0 - tail)
    before = max((c for k, c in growth if k <= cut), default=0)
    return {"tail_fraction": tail, "cases_at_start_of_tail": before, "final": final,
            "added_in_tail": final - before, "added_share": (final - before) / final if final else None}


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
        pc = paper["paper_cases_coarse"]
        if preset == "coarse":
            ax.plot(x[:1] + 0.2, pc[:1], "k_", ms=24, mew=2.5, label="paper (coarse): ~500")
            ax.plot(x[1:] + 0.2, pc[1:], "k^", ms=8, label="paper (coarse): lower bounds >1,600, >3,500")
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
        ax.set_ylim(0, max(raw + voted + (pc if preset == "coarse" else [])) * 1.35)  # every bar and paper mark in view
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
    for k, (r, label) in enumerate(zip(rows, labels)):
        for preset, ls in (("coarse", "-"), ("fine", "--")):
            xs, ys = zip(*r[preset]["growth"])
            pl = r[preset]["plateau"]
            ax.plot(xs, ys, ls=ls, color=f"C{k}", label=f"{label}, {preset} (last 20 %: +{100 * pl['added_share']:.1f} %)")
            ax.axvspan(xs[-1] * (1 - TAIL_FRACTION), xs[-1], color=f"C{k}", alpha=0.04)
    ax.set_xlabel("raw cases recorded (shaded: the last 20 %, the plateau test)")
    ax.set_ylabel("cases after discretization + vote")
    ax.set_title("(d) casebase growth: a fixed set of situations demonstrated again and again", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.suptitle("paper 1 Fig. 12: casebase size against the scene's objects, 1- vs 2-stage retrieval", fontsize=11)
    return save_figure(fig, out / "growth.png")


def over_seeds(args: argparse.Namespace, seeds: list[int]) -> int:
    """One run per seed, then the paper's figures beside the mean and 95 % interval over the seeds, with the paired
    differences between scenes (the same seed's scenes share nothing but the seed: paired by seed)."""
    runs = seed_runs(main, args, seeds, "growth.json")
    if isinstance(runs, int):
        return runs
    out = Path(args.out)
    labels = [r["label"] for r in runs[0]["results"]["scenes"]]
    paper = runs[0]["paper_figures"]["paper_cases_coarse"]
    coarse = [[r["results"]["scenes"][k]["coarse"]["after_vote"] for r in runs] for k in range(len(labels))]
    tails = [[r["results"]["scenes"][k]["coarse"]["plateau"]["added_share"] for r in runs] for k in range(len(labels))]
    fine = [[r["results"]["scenes"][k]["fine"]["after_vote"] for r in runs] for k in range(len(labels))]
    rows = []
    for k, label in enumerate(labels):
        rows.append([f"{label}: cases (coarse)", f"~{paper[k]:,}" if k == 0 else f">{paper[k]:,}",
                     ", ".join(f"{v:,}" for v in coarse[k]), ci_text(mean_ci95(coarse[k]))])
        rows.append([f"{label}: last 20 % of raw added", "not given", ", ".join(f"{100 * v:.1f} %" for v in tails[k]),
                     ci_text(mean_ci95(tails[k]), 100, "{:.1f}") + " %"])
        rows.append([f"{label}: cases (fine)", "not given", ", ".join(f"{v:,}" for v in fine[k]), ci_text(mean_ci95(fine[k]))])
    pairs = {}
    for a, b in zip(range(len(labels)), range(1, len(labels))):
        d = paired(coarse[a], coarse[b])
        pairs[f"{labels[b]} - {labels[a]}"] = d
        more = sum(y > x for x, y in zip(coarse[a], coarse[b]))
        rows.append([f"paired: ({labels[b]}) - ({labels[a]})", f"{paper[b] - paper[a]:+,} (lower bound)",
                     ", ".join(f"{y - x:+,}" for x, y in zip(coarse[a], coarse[b])), f"{ci_text(d)}; more in {more}/{len(seeds)} seeds"])
    header = ["quantity", "paper 1 §4.3", f"seeds {', '.join(map(str, seeds))}", "mean [95 % interval]"]
    print()
    print(table(rows, header))
    (out / "growth_seeds_table.txt").write_text(table(rows, header) + "\n")
    png = plot_seeds(out, labels, coarse, tails, paper, seeds)
    summary = {"experiment": NAME, "seeds": seeds, "paper_cases_coarse": paper, "coarse": coarse, "fine": fine,
               "tail_added_share": tails, "coarse_stats": [mean_ci95(c) for c in coarse],
               "tail_stats": [mean_ci95(t) for t in tails], "paired": pairs, "plots": [str(png)],
               "runs": [str(out / f"seed-{sd}" / "growth.json") for sd in seeds]}
    js = write_json(out / "growth_seeds.json", summary)
    print(f"[growth] wrote {js}, {png}")
    return 0


def plot_seeds(out: Path, labels: list[str], coarse, tails, paper, seeds) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12.0, 4.6))
    x = np.arange(len(labels))
    ax = axes[0]
    stats = [mean_ci95(c) for c in coarse]
    m = [st["mean"] for st in stats]
    err = [[st["mean"] - st["ci95"][0] for st in stats], [st["ci95"][1] - st["mean"] for st in stats]] if all(st["ci95"] for st in stats) else None
    ax.bar(x, m, width=0.5, color="tab:blue", alpha=0.7, yerr=err, capsize=5, label="ours: mean, 95 % interval")
    for j, c in enumerate(coarse):
        ax.plot(np.full(len(c), x[j]) + np.linspace(-0.12, 0.12, len(c)), c, "o", color="k", ms=4, label="ours: each seed" if j == 0 else None)
    ax.plot(x[:1] + 0.33, paper[:1], "r_", ms=22, mew=2.5, label="paper: ~500")
    ax.plot(x[1:] + 0.33, paper[1:], "r^", ms=8, label="paper: lower bounds >1,600, >3,500")
    ax.set_ylim(0, max(max(max(c) for c in coarse), max(paper)) * 1.2)
    ax.set_xticks(x)
    ax.set_xticklabels(labels, fontsize=8)
    ax.set_ylabel("cases after coarse discretization + vote")
    ax.set_title(f"Fig. 12 (a), coarse: seeds {', '.join(map(str, seeds))}", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    ax = axes[1]
    for j, t in enumerate(tails):
        ax.plot(np.full(len(t), x[j]), [100 * v for v in t], "o", color=f"C{j}", ms=6)
    ax.axhline(100 * PLATEAU_SHARE, color="0.4", ls=":", label=f"flat: < {100 * PLATEAU_SHARE:.0f} %")
    ax.set_xticks(x)
    ax.set_xticklabels(labels, fontsize=8)
    ax.set_ylim(0, max(100 * PLATEAU_SHARE, max(100 * max(t) for t in tails)) * 1.3)
    ax.set_ylabel("share of the final cases added by the last 20 % of raw cases (%)")
    ax.set_title("plateau of the growth curve (coarse), each seed", fontsize=10)
    ax.legend(fontsize=8)
    return save_figure(fig, out / "growth_seeds.png")


def main(args: argparse.Namespace) -> int:
    try:
        seeds = parse_seeds(getattr(args, "seeds", None))
        if seeds is not None:
            return over_seeds(args, seeds)
        cfg = load_config(NAME, args.config)
        rng = seed_stream(args.seed)
    except ExperimentError as exc:
        print(f"experiment growth: {exc}")
        return 2
    q = args.quick
    learner = parse_rid(cfg["learner"])
    reach = float(cfg["reach_m"])
    scenarios, labels = list(cfg["scenarios"]), list(cfg["labels"])
    repeats = args.repeats if args.repeats is not None else int(pick(cfg, "repeats", q))
    episode_s = float(cfg["episode_s"])
    situations, corridor = int(pick(cfg, "situations", q)), float(cfg["blocking_corridor_m"])
    hold, n_q, rounds = int(cfg["holdout_every"]), int(pick(cfg, "queries", q)), int(cfg["rounds"])
    if repeats < 1 or hold < 2 or len(labels) != len(scenarios):
        print("experiment growth: --repeats must be >= 1, holdout_every >= 2 and one label per scenario")
        return 2

    layout = behaviour("seek_ball")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    progress = Progress(NAME)
    progress(f"seed {args.seed}; {situations} fixed situations per scene, each demonstrated {repeats} times; results into {out}/"
             + (" (quick)" if q else ""))
    sim = make_sim(scenarios[0], 0)
    scenes, all_X, all_M, all_Q = [], [], [], []
    for sc, label in zip(scenarios, labels):
        X, M, episodes, starts = demonstrate(sim, sc, situations, repeats, episode_s, rng, learner, reach, corridor, progress, label)
        keep = np.ones(len(X), dtype=bool)
        keep[hold - 1 :: hold] = False
        Xt, Mt, Xq = X[keep], M[keep], X[~keep]
        queries = [layout.instance_from_vector(v) for v in Xq[:n_q]]
        row: dict[str, Any] = {"scenario": sc, "label": label, "episodes": episodes, "situations": len(starts),
                               "starts": [st.to_dict() for st in starts], "raw_cases": int(len(Xt)),
                               "held_out_queries": int(len(Xq))}
        for preset in PRESETS:
            cb = Casebase.from_arrays(layout, Xt, Mt, discretizer=preset)
            growth = distinct_growth(cb, len(Xt))
            t0 = time.perf_counter()
            vote = cb.vote(apply=True)
            vote_s = time.perf_counter() - t0
            timing = time_retrieval(cb, queries, rounds)
            row[preset] = {"after_vote": len(cb), "removed_by_vote": len(vote.removed_ids), "masks": len(cb.masks()),
                           "growth": growth, "plateau": plateau(growth), "vote_s": round(vote_s, 2), "timing": timing}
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
    notes = differences(res, paper, situations, repeats)
    print()
    for n in notes:
        print(f"- {n}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    summary = {
        "experiment": NAME,
        "paper": "Herrero-Reder et al. 2017, §4.1, §4.3, Fig. 12",
        "seed": args.seed,
        "quick": q,
        "config": {"scenarios": scenarios, "situations": situations, "repeats": repeats, "episode_s": episode_s, "holdout_every": hold, "queries": n_q,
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


def differences(res: dict[str, Any], paper: dict[str, Any], situations: int, repeats: int) -> list[str]:
    s = res["scenes"]
    c = [r["coarse"]["after_vote"] for r in s]
    tails = [r["coarse"]["plateau"]["added_share"] for r in s]
    notes = [
        f"coarse casebase sizes {', '.join(f'{x:,}' for x in c)} against the paper's ~500, >1,600, >3,500, from "
        f"{situations} fixed situations per scene demonstrated {repeats} times each (the paper gives neither number). "
        f"The last 20 % of the raw cases added {', '.join(f'{100 * t:.1f} %' for t in tails)} of the final cases "
        + ("(panel (d)): the sizes level off, so they measure the situations trained, not the time spent."
           if max(tails) < PLATEAU_SHARE else
           f"(panel (d)): not flat yet (the target is < {100 * PLATEAU_SHARE:.0f} %), more rounds would still add cases."),
        f"all scenes together: {res['total']['raw_cases']:,} raw cases -> {res['total']['coarse']['after_vote']:,} after "
        f"coarse discretization and vote (paper 25,000 -> about 3,000, including other situations).",
    ]
    if len(c) == 3 and not (c[0] < c[1] < c[2]):
        notes.append("the order of the scenes differs from the paper's (ball + 1 rival < ball + 2 rivals < ball + rival + mate). "
                     "The paper explains its mate scene's size by 'more potential actions than when both robots were "
                     "rivals'; the scripted expert has none: it steers round a mate exactly as round a rival (only the "
                     "approach side looks at rivals), so a mate scene offers it no more distinct situations than a "
                     "second rival.")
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
