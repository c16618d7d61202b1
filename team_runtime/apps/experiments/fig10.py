"""``team-runtime experiment fig10``: paper 1 Fig. 10, ball seeking trained by demonstration.

Paper 1 (Herrero-Reder et al. 2017) §4.2: the robot is trained by
demonstration in the situations of Fig. 9 (4 cases per second, §4.2; equal
discretized inputs majority-voted, §4.1), then runs autonomously.  In a
*trained* situation (Fig. 10 (a)) "the emergent path is almost equal to the
trained one" and "the distance between input situations and the corresponding
retrieved cases was lower than 0.01 in a [0, 1] scale for 82 % of the
retrieved cases"; in an *untrained* situation (Fig. 10 (b)) that "could be
solved as a combination of the set of trained scenarios" the distance "was
lower than 0.01 for 60 % of retrieved cases and lower than 0.03 for 87 %".

What this runs (constants in ``experiments.toml`` ``[fig10]``):

1. Fig. 9 training set, our reading: starts drawn from the field server's
   ``p1_ball_alone``, ``p1_ball_rival`` and ``p1_ball_two_rivals`` scenarios,
   never with a robot on the straight path to the ball (that is Fig. 11's
   untrained situation); each start demonstrated ``repeats`` times by the
   scripted expert (:mod:`robot_agent.demonstrate.expert`, the stand-in for
   the paper's joystick trainer) through the brain's ``demonstrate`` mode,
   which records at 4 Hz and votes on close.
2. Trained situations: the first ``test_situations`` ball + rival training
   starts, each replayed exactly (same ball and robot poses; new walk and
   sensor noise) with the brain in ``play`` mode (autonomous, casebase
   read-only), ``test_runs`` times.
3. Untrained situations: as many held-out ball + rival starts, no robot on
   the straight path, whose learner start and ball are both at least
   ``untrained_min_offset_m`` from those of every training start.
4. For every frame in which the seek-ball module is active, the distance of
   its retrieval (Eq. 1, normalized weighted Manhattan in [0, 1]); the share
   below 0.01 and 0.03, pooled over all runs of one kind, with the range
   over situations.  The paths (first situation of each kind, like Fig. 10):
   the autonomous runs against the demonstrated path (trained) and against
   the expert's path from the same start (untrained: a reference, never
   recorded).

Writes ``fig10.json``, ``fig10.png`` (both situations, like Fig. 10) and
``fig10_distances.png`` (distribution of retrieval distances) into ``--out``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from .common import (
    Episode,
    ExperimentError,
    Progress,
    Start,
    add_common_arguments,
    blocks_path,
    ci_text,
    draw_scene,
    draw_seeds,
    draw_start,
    load_config,
    make_brain,
    make_sim,
    mean_ci95,
    paired,
    parse_rid,
    parse_seeds,
    pick,
    pitch_axes,
    pyplot,
    run_episode,
    save_figure,
    scenario_path,
    seed_runs,
    seed_stream,
    stats_of,
    table,
    train_by_demonstration,
    training_starts,
    write_json,
    zoom,
)

NAME = "fig10"
DEFAULT_SEED = 10


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_common_arguments(p, NAME, DEFAULT_SEED)
    p.add_argument("--runs", type=int, default=None, help="autonomous runs per test situation (default from the config)")
    p.add_argument("--seeds", default=None, help="comma-separated seeds: one run per seed into OUT/seed-N, then the "
                   "statistics over the seeds (mean, 95 %% interval, paired trained - untrained)")


def path_deviation(path: list[tuple[float, float]], reference: list[tuple[float, float]]) -> dict[str, float | None]:
    """Mean and largest distance (m) from each point of ``path`` to the nearest point of ``reference``."""
    if not path or not reference:
        return {"mean_m": None, "max_m": None}
    P, R = np.asarray(path), np.asarray(reference)
    d = np.sqrt(((P[:, None, :] - R[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
    return {"mean_m": float(d.mean()), "max_m": float(d.max())}


def shares(distances: list[float], levels: list[float]) -> dict[str, float | None]:
    d = np.asarray(distances, dtype=float)
    return {f"{lv:g}": (float((d < lv).mean()) if len(d) else None) for lv in levels}


def pick_untrained(sim, scenario: str, trained: list[Start], rng: np.random.Generator, learner, corridor: float,
                   min_offset: float, attempts: int = 5000) -> Start:
    for _ in range(attempts):
        st = draw_start(sim, scenario_path(scenario), draw_seeds(rng, 1)[0])
        if blocks_path(st, learner, corridor):
            continue
        x, y, _ = st.poses[learner]
        far = all(
            math.hypot(x - t.poses[learner][0], y - t.poses[learner][1]) >= min_offset
            and math.hypot(st.ball[0] - t.ball[0], st.ball[1] - t.ball[1]) >= min_offset
            for t in trained
        )
        if far:
            return st
    raise ExperimentError(f"no untrained start of {scenario} at least {min_offset} m from every trained one in {attempts} draws")


def situation_result(sits: list[list[Episode]], references: list[list[tuple[float, float]]], levels: list[float]) -> dict[str, Any]:
    """Pooled over all runs of all situations of one kind, with the spread over situations."""
    runs = [e for eps in sits for e in eps]
    dist = [d for r in runs for d in r.distances]
    per_sit = [shares([d for e in eps for d in e.distances], levels) for eps in sits]
    dev = [path_deviation(e.path, ref)["mean_m"] for eps, ref in zip(sits, references) for e in eps]
    return {
        "situations": len(sits),
        "runs": len(runs),
        "retrievals": len(dist),
        "share_below": shares(dist, levels),
        "share_below_per_situation": {k: [s[k] for s in per_sit] for k in (per_sit[0] if per_sit else {})},
        "share_below_spread": {k: stats_of(s[k] for s in per_sit) for k in (per_sit[0] if per_sit else {})},
        "distance": stats_of(dist),
        "reached": sum(r.reached for r in runs),
        "time_to_ball_s": stats_of(r.time_s for r in runs if r.reached),
        "collisions": sum(r.collisions for r in runs),
        "search_frames": sum(r.search_frames for r in runs),
        "path_deviation_m": stats_of(dev),
        "episodes": [r.summary() for r in runs],
    }


def plot(out: Path, trained: Start, demo_paths, trained_runs, untrained: Start, ref_path, untrained_runs, res, learner) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 5.0))
    panels = [
        (axes[0], trained, demo_paths, "demonstrated path", trained_runs, "(a) trained situation", res["trained"]),
        (axes[1], untrained, [ref_path], "expert's path (reference, not trained)", untrained_runs, "(b) untrained situation", res["untrained"]),
    ]
    for ax, st, refs, ref_label, runs, title, r in panels:
        pitch_axes(ax)
        for k, pth in enumerate(refs):
            if pth:
                xs, ys = zip(*pth)
                ax.plot(xs, ys, color="tab:green", lw=2.5 if k == 0 else 1.2, alpha=1.0 if k == 0 else 0.5, ls="--", label=ref_label)
        for k, ep in enumerate(runs):
            xs, ys = zip(*ep.path)
            ax.plot(xs, ys, color="tab:blue", lw=1.8 if k == 0 else 1.0, alpha=1.0 if k == 0 else 0.55, label="emergent path (autonomous)")
        draw_scene(ax, st, learner)
        zoom(ax, [p for p in refs if p] + [e.path for e in runs], st)
        s = shares([d for e in runs for d in e.distances], [0.01, 0.03])
        ax.set_title(f"{title} (first of {r['situations']})\nretrievals < 0.01: {100 * (s['0.01'] or 0):.0f} %, "
                     f"< 0.03: {100 * (s['0.03'] or 0):.0f} %", fontsize=10)
    handles: dict[str, Any] = {}
    for ax in axes:
        h, lab = ax.get_legend_handles_labels()
        handles.update(zip(lab, h))
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle("paper 1 Fig. 10: ball seeking learnt by demonstration (truth paths)", fontsize=11)
    return save_figure(fig, out / "fig10.png", rect=(0.0, 0.08, 1.0, 1.0))


def plot_distances(out: Path, trained_d: list[float], untrained_d: list[float], levels: list[float]) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for d, label, color in [(trained_d, "trained situation", "tab:blue"), (untrained_d, "untrained situation", "tab:orange")]:
        if d:
            x = np.sort(np.asarray(d))
            ax.step(x, np.arange(1, len(x) + 1) / len(x), where="post", color=color, label=label)
    for lv in levels:
        ax.axvline(lv, color="0.5", ls=":", lw=1)
    ax.plot([0.01], [0.82], "x", color="tab:blue", ms=9, label="paper, trained (< 0.01: 82 %)")
    ax.plot([0.01, 0.03], [0.60, 0.87], "x", color="tab:orange", ms=9, label="paper, untrained (60 %, 87 %)")
    ax.set_xlim(0.0, max(0.08, max(levels) * 2))
    ax.set_ylim(0.0, 1.02)
    ax.set_xlabel("retrieval distance (Eq. 1, [0, 1])")
    ax.set_ylabel("share of retrievals below")
    ax.set_title("seek-ball retrieval distances in autonomous runs")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return save_figure(fig, out / "fig10_distances.png")


def over_seeds(args: argparse.Namespace, seeds: list[int]) -> int:
    """One run per seed, then the paper's figures beside the mean and 95 % interval over the seeds, the pooled
    reached counts and the paired difference trained - untrained (the same seed's casebase serves both)."""
    runs = seed_runs(main, args, seeds, "fig10.json")
    if isinstance(runs, int):
        return runs
    out = Path(args.out)
    paper = runs[0]["paper"]
    res = [r["results"] for r in runs]
    q = {
        "trained < 0.01": [r["trained"]["share_below"]["0.01"] for r in res],
        "untrained < 0.01": [r["untrained"]["share_below"]["0.01"] for r in res],
        "untrained < 0.03": [r["untrained"]["share_below"]["0.03"] for r in res],
    }
    ref = {"trained < 0.01": paper["trained"]["0.01"], "untrained < 0.01": paper["untrained"]["0.01"],
           "untrained < 0.03": paper["untrained"]["0.03"]}
    rows = [[f"retrievals {k}", f"{100 * ref[k]:.0f} %", ", ".join(f"{100 * v:.0f} %" for v in vals),
             ci_text(mean_ci95(vals), 100) + " %"] for k, vals in q.items()]
    reached = {}
    for sit in ("trained", "untrained"):
        got, n = sum(r[sit]["reached"] for r in res), sum(r[sit]["runs"] for r in res)
        reached[sit] = {"reached": got, "runs": n, "per_seed": [f"{r[sit]['reached']}/{r[sit]['runs']}" for r in res]}
        rows.append([f"{sit}: ball reached", "yes", ", ".join(reached[sit]["per_seed"]), f"{got}/{n} pooled"])
    d = paired(q["untrained < 0.01"], q["trained < 0.01"])
    rows.append(["paired: trained - untrained, < 0.01", f"{100 * (ref['trained < 0.01'] - ref['untrained < 0.01']):+.0f} points",
                 ", ".join(f"{100 * (a - b):+.0f}" for a, b in zip(q["trained < 0.01"], q["untrained < 0.01"])),
                 ci_text(d, 100) + " points"])
    header = ["quantity", "paper 1 §4.2", f"seeds {', '.join(map(str, seeds))}", "mean [95 % interval]"]
    print()
    print(table(rows, header))
    (out / "fig10_seeds_table.txt").write_text(table(rows, header) + "\n")
    png = plot_seeds(out, q, ref, seeds)
    summary = {"experiment": NAME, "seeds": seeds, "paper": paper, "shares": q,
               "stats": {k: mean_ci95(v) for k, v in q.items()}, "reached": reached, "paired_trained_minus_untrained": d,
               "plots": [str(png)], "runs": [str(out / f"seed-{sd}" / "fig10.json") for sd in seeds]}
    js = write_json(out / "fig10_seeds.json", summary)
    print(f"[fig10] wrote {js}, {png}")
    return 0


def plot_seeds(out: Path, q: dict[str, list[float]], ref: dict[str, float], seeds: list[int]) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 4.4))
    x = np.arange(len(q))
    for j, (k, vals) in enumerate(q.items()):
        st = mean_ci95(vals)
        err = [[st["mean"] - st["ci95"][0]], [st["ci95"][1] - st["mean"]]] if st["ci95"] else None
        ax.bar(x[j], 100 * st["mean"], width=0.5, color="tab:blue", alpha=0.7, label="ours: mean, 95 % interval" if j == 0 else None)
        if err:
            ax.errorbar(x[j], 100 * st["mean"], yerr=[[100 * e for e in err[0]], [100 * e for e in err[1]]], color="k", capsize=5)
        ax.plot(np.full(len(vals), x[j]) + np.linspace(-0.12, 0.12, len(vals)), [100 * v for v in vals], "o", color="k", ms=4,
                label="ours: each seed" if j == 0 else None)
        ax.plot([x[j] + 0.33], [100 * ref[k]], "r_", ms=22, mew=2.5, label="paper 1 §4.2" if j == 0 else None)
    ax.set_xticks(x)
    ax.set_xticklabels([f"retrievals {k}" for k in q], fontsize=8)
    ax.set_ylim(0, 105)
    ax.set_ylabel("share of seek-ball retrievals (%)")
    ax.set_title(f"Fig. 10 retrieval distances over seeds {', '.join(map(str, seeds))}", fontsize=10)
    ax.legend(fontsize=8, loc="lower left")
    return save_figure(fig, out / "fig10_seeds.png")


def main(args: argparse.Namespace) -> int:
    try:
        seeds = parse_seeds(getattr(args, "seeds", None))
        if seeds is not None:
            return over_seeds(args, seeds)
        cfg = load_config(NAME, args.config)
        rng = seed_stream(args.seed)
    except ExperimentError as exc:
        print(f"experiment fig10: {exc}")
        return 2
    q = args.quick
    learner = parse_rid(cfg["learner"])
    reach, corridor = float(cfg["reach_m"]), float(cfg["blocking_corridor_m"])
    situations, repeats = pick(cfg, "situations", q), int(pick(cfg, "repeats", q))
    runs_n = args.runs if args.runs is not None else int(pick(cfg, "test_runs", q))
    max_s = float(pick(cfg, "episode_s", q))
    levels = [float(x) for x in cfg["levels"]]
    if runs_n < 1 or repeats < 1:
        print("experiment fig10: --runs and repeats must be >= 1")
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    db = out / "casebase.sqlite"
    for f in out.glob("casebase.sqlite*"):
        f.unlink()
    progress = Progress(NAME)
    progress(f"seed {args.seed}; results into {out}/" + (" (quick)" if q else ""))

    test_sc = str(cfg["test_scenario"])
    sim = make_sim(scenario_path(test_sc), 0)
    starts, skipped = training_starts(sim, situations, rng, learner, corridor)
    progress(f"Fig. 9 training set: {len(starts)} starts x {repeats} demonstrations "
             f"({skipped} draws with a robot on the straight path left out)")
    tr = train_by_demonstration(db, sim, starts, repeats, rng, learner=learner, reach_m=reach, max_s=max_s, progress=progress)
    progress(f"casebase: {tr.recorded} cases recorded, {tr.after_vote} after discretization and majority vote")

    n_sit = int(pick(cfg, "test_situations", q))
    trained_idx = [i for i, s in enumerate(starts) if Path(s.scenario).stem == test_sc][:n_sit]
    if not trained_idx:
        print(f"experiment fig10: the training set has no {test_sc} start to test as the trained situation")
        return 2
    trained = [starts[i] for i in trained_idx]
    demo_eps = [tr.episodes[i * repeats : (i + 1) * repeats] for i in trained_idx]
    untrained = []
    for _ in range(len(trained)):
        untrained.append(pick_untrained(sim, test_sc, starts + untrained, rng, learner, corridor, float(cfg["untrained_min_offset_m"])))

    expert = make_brain("expert", None, learner)
    ref_eps = [run_episode(sim, expert, st, draw_seeds(rng, 1)[0], learner=learner, reach_m=reach, max_s=max_s) for st in untrained]
    expert.close()

    player = make_brain("play", db, learner)
    runs: dict[str, list[list[Episode]]] = {"trained": [], "untrained": []}
    try:
        for label, sits in (("trained", trained), ("untrained", untrained)):
            for k, st in enumerate(sits):
                eps = [run_episode(sim, player, st, draw_seeds(rng, 1)[0], learner=learner, reach_m=reach, max_s=max_s)
                       for _ in range(runs_n)]
                runs[label].append(eps)
                sh = shares([d for e in eps for d in e.distances], levels)
                progress(f"{label} situation {k + 1}/{len(sits)}, {runs_n} autonomous run(s): reached {sum(e.reached for e in eps)}, "
                         f"{sum(len(e.distances) for e in eps)} retrievals, < 0.01: {100 * (sh['0.01'] or 0):.0f} %, "
                         f"< 0.03: {100 * (sh['0.03'] or 0):.0f} %")
        brain_stats = player.stats()
    finally:
        player.close()

    res = {
        "trained": situation_result(runs["trained"], [d[0].path for d in demo_eps], levels),
        "untrained": situation_result(runs["untrained"], [e.path for e in ref_eps], levels),
    }
    res["trained"]["starts"] = [st.to_dict() for st in trained]
    res["untrained"]["starts"] = [st.to_dict() for st in untrained]
    res["untrained"]["expert_reference"] = [e.summary() for e in ref_eps]
    res["trained"]["demonstrations"] = [[e.summary() for e in d] for d in demo_eps]
    paper = {"trained": cfg["paper_trained_below"], "untrained": cfg["paper_untrained_below"]}
    png = plot(out, trained[0], [e.path for e in demo_eps[0]], runs["trained"][0], untrained[0], ref_eps[0].path,
               runs["untrained"][0], res, learner)
    png2 = plot_distances(out, [d for eps in runs["trained"] for e in eps for d in e.distances],
                          [d for eps in runs["untrained"] for e in eps for d in e.distances], levels)

    rows = []
    for sit in ("trained", "untrained"):
        r = res[sit]
        for lv in levels:
            key = f"{lv:g}"
            ours = r["share_below"][key]
            pp = paper[sit].get(key)
            spread = r["share_below_spread"].get(key, {})
            rows.append([f"{sit}: retrievals < {key}", f"{100 * pp:.0f} %" if pp is not None else "not given",
                         f"{100 * ours:.0f} %" if ours is not None else "n/a",
                         f"{100 * spread['min']:.0f}-{100 * spread['max']:.0f} %" if spread.get("n") else "n/a"])
        rows.append([f"{sit}: ball reached (runs)", "yes", f"{r['reached']}/{r['runs']}", ""])
        t = r["time_to_ball_s"]
        rows.append([f"{sit}: time to the ball", "not given", f"{t['mean']:.1f} s" if t["n"] else "n/a",
                     f"{t['min']:.1f}-{t['max']:.1f} s" if t["n"] else ""])
        dv = r["path_deviation_m"]
        rows.append([f"{sit}: mean distance to the {'demonstrated' if sit == 'trained' else 'expert'} path",
                     "'almost equal'" if sit == "trained" else "not given", f"{dv['mean']:.2f} m" if dv["n"] else "n/a",
                     f"{dv['min']:.2f}-{dv['max']:.2f} m" if dv["n"] else ""])
    print()
    print(table(rows, ["quantity", "paper 1 §4.2", f"ours (seed {args.seed}, pooled)", f"range over the {len(trained)} situations"]))
    notes = differences(res, paper, tr)
    print()
    for n in notes:
        print(f"- {n}")
    summary = {
        "experiment": NAME,
        "reference": "Herrero-Reder et al. 2017, §4.2, Fig. 9-10",
        "seed": args.seed,
        "quick": q,
        "config": {"situations": situations, "repeats": repeats, "test_situations": len(trained), "test_runs": runs_n,
                   "episode_s": max_s, "reach_m": reach,
                   "levels": levels, "blocking_corridor_m": corridor, "source": cfg["_source"]},
        "training": {"starts": len(starts), "demonstrations": len(tr.episodes), "skipped_blocking_draws": skipped,
                     "cases_recorded": tr.recorded, "cases_after_vote": tr.after_vote,
                     "demonstrations_reached": sum(e.reached for e in tr.episodes)},
        "paper": paper,
        "results": res,
        "differences": notes,
        "brain": {k: brain_stats.get(k) for k in ("casebase_sizes", "retrieval_ms_p50", "retrieval_ms_p99", "hierarchy_ms_p50")},
        "plots": [str(png), str(png2)],
        "casebase": str(db),
        "wall_s": round(progress.elapsed, 1),
    }
    js = write_json(out / "fig10.json", summary)
    progress(f"wrote {js}, {png}, {png2}")
    return 0


def differences(res: dict[str, Any], paper: dict[str, Any], tr) -> list[str]:
    """Where and why our figures differ from the paper's (printed and stored)."""
    notes = []
    t = res["trained"]["share_below"].get("0.01")
    u1, u3 = res["untrained"]["share_below"].get("0.01"), res["untrained"]["share_below"].get("0.03")
    sp = res["trained"]["share_below_spread"].get("0.01", {})
    if t is not None:
        rel = "above" if t > paper["trained"]["0.01"] else "below"
        notes.append(
            f"trained situations: {100 * t:.0f} % of retrievals under 0.01 ({rel} the paper's 82 %; "
            f"{100 * (sp.get('min') or 0):.0f}-{100 * (sp.get('max') or 0):.0f} % between situations). The runs replay a "
            "demonstrated start exactly, but walk, odometry and camera noise differ from the demonstration's, and the "
            "robot drives by the voted cases, not by the expert, so the scenes drift apart by a class here and there; one "
            "coarse class step of one of the 30 features is about 0.004-0.005. The paper reports one situation.")
    if u1 is not None and u3 is not None:
        notes.append(
            f"untrained situations: {100 * u1:.0f} % under 0.01, {100 * u3:.0f} % under 0.03 (paper 60 %, 87 %). "
            "Each untrained start is chosen away from every trained start; how close the retrievals come depends on how "
            f"densely {tr.after_vote} voted cases cover the scenes on its way (a ball seen alone, for instance, is "
            "matched far more closely than a ball with a rival).")
    notes.append(
        "the trainer is a scripted potential-field expert, not a person with a joystick; the paper does not give its "
        "number of demonstrations for Fig. 9 (its whole casebase had 25,000 raw cases), ours is "
        f"{tr.recorded} raw cases from {len(tr.episodes)} demonstrations.")
    return notes


if __name__ == "__main__":  # pragma: no cover
    import sys

    ap = argparse.ArgumentParser(prog="python -m team_runtime.apps.experiments.fig10")
    add_arguments(ap)
    sys.exit(main(ap.parse_args()))
