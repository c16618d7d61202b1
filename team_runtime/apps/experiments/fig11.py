"""``team-runtime experiment fig11``: paper 1 Fig. 11, the ball behind a rival, before and after learning by own experience.

Paper 1 (Herrero-Reder et al. 2017) §4.2: "In this situation, the ball is
behind a rival.  We had purposefully avoided training situations like this
one to test adaptation later, so the closest case in the CBR was to try to
reach the ball in a straight way.  This initial trajectory clearly led to
collisions.  However, after acquiring new knowledge using the proposed
adaptation function, the robot learnt to avoid this rival on its own."  The
paper gives no numbers for it; this experiment measures collisions and the
time to reach the ball over several draws of the situation, before and after.

What this runs (constants in ``experiments.toml`` ``[fig11]``, the training
set of ``[fig10]``):

1. The casebase *before*: demonstrations of the Fig. 9 situations only
   (:mod:`team_runtime.apps.experiments.fig10`'s training set: never a robot on
   the straight path to the ball).
2. Evaluation draws of ``scenarios/fig11_ball_behind_rival.toml`` (the rival
   on the straight path just in front of the ball; the ball visible beside
   it at the start), each with a fixed noise seed; the brain in ``play`` mode
   (autonomous, casebase read-only): collisions (referee events naming the
   learner), ball reached, time to the ball.  The scripted expert on the same
   draws is shown as a reference.
3. Learning by own experience: the brain in ``learn`` mode on fresh draws of
   the same situation (§3.3: novel scenes adapted by the potential field,
   Eq. 2; adapted cases whose efficiency η, Eq. 3-4, passes the threshold
   retained; a collision abandons the candidate; credit assignment forgets
   the own cases retrieved just before a collision, and those that drove
   an episode that never reached the ball, :mod:`robot_agent.experience`).
4. The casebase *after*: the evaluation draws again, same noise seeds, in
   ``play`` mode: a paired before/after comparison.

Writes ``fig11.json`` and ``fig11.png`` (path before and after on one draw,
collisions and time to the ball per draw) into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import shutil
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from robot_agent.brain import normalize_motion
from robot_agent.cbr import Casebase, Provenance, efficiency_of

from .common import (
    Episode,
    ExperimentError,
    Progress,
    add_common_arguments,
    blocks_path,
    draw_scene,
    draw_seeds,
    draw_start,
    load_config,
    make_brain,
    make_sim,
    parse_rid,
    pick,
    mean_ci95,
    paired,
    pitch_axes,
    pyplot,
    run_episode,
    save_figure,
    scenario_path,
    seed_stream,
    stats_of,
    table,
    train_by_demonstration,
    training_starts,
    write_json,
    zoom,
)

NAME = "fig11"
DEFAULT_SEED = 11


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_common_arguments(p, NAME, DEFAULT_SEED)
    p.add_argument("--learn-episodes", type=int, default=None, help="episodes of learning by own experience (default from the config)")
    p.add_argument("--eval-seeds", type=int, default=None, help="evaluation draws, before and after (default from the config; >= 10)")
    p.add_argument("--seeds", default=None, help="comma-separated seeds: one run each into OUT/seed_<s>/, then paired "
                                                 "statistics over the seeds (OUT/fig11_seeds.json, .png)")


def outcome(eps: list[Episode], episode_s: float) -> dict[str, Any]:
    return {
        "episodes": len(eps),
        "reached": sum(e.reached for e in eps),
        "collisions": stats_of(e.collisions for e in eps),
        "episodes_with_collision": sum(e.collisions > 0 for e in eps),
        "time_to_ball_s": stats_of(e.time_s for e in eps if e.reached),
        # an episode that did not reach the ball counts with the time limit (a lower bound)
        "time_to_ball_censored_s": stats_of(e.time_s if e.reached else episode_s for e in eps),
        "hidden_ball_or_search_frames": sum(e.search_frames for e in eps),
        "per_episode": [e.summary() for e in eps],
    }


def plot(out: Path, start, before: Episode, after: Episode, ref: Episode, res: dict[str, Any], episode_s: float, learner) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15.0, 4.9), gridspec_kw={"width_ratios": [1.25, 1.0, 1.0]})
    ax = axes[0]
    pitch_axes(ax)
    same = before.path == after.path
    for ep, color, ls, lw, label in [(ref, "tab:green", "--", 1.5, "scripted expert (reference)"),
                                     (before, "tab:red", "-", 4.0, f"before learning ({before.collisions} collisions)"),
                                     (after, "tab:blue", ":" if same else "-", 2.0,
                                      f"after learning ({after.collisions} collisions)" + (" = before" if same else ""))]:
        xs, ys = zip(*ep.path)
        ax.plot(xs, ys, color=color, ls=ls, lw=lw, label=label)
    draw_scene(ax, start, learner)
    zoom(ax, [before.path, after.path, ref.path], start)
    ax.set_title(f"(a) ball behind a rival: one draw (seed {start.seed})", fontsize=10)
    ax.legend(fontsize=7, loc="lower left")
    n = res["before"]["episodes"]
    idx = np.arange(n)
    for ax, key, ylabel, title in [
        (axes[1], "collisions", "collisions per episode", "(b) collisions, each draw"),
        (axes[2], "time", f"time to the ball (s; x = not reached in {episode_s:.0f} s)", "(c) time to the ball, each draw"),
    ]:
        for phase, color, dx in (("before", "tab:red", -0.15), ("after", "tab:blue", 0.15)):
            eps = res[phase]["per_episode"]
            if key == "collisions":
                ax.bar(idx + dx, [e["collisions"] for e in eps], width=0.3, color=color, label=f"{phase} learning")
            else:
                reached = [(i, e["time_s"]) for i, e in enumerate(eps) if e["reached"]]
                missed = [i for i, e in enumerate(eps) if not e["reached"]]
                if reached:
                    ax.plot([i + dx for i, _ in reached], [t for _, t in reached], "o", color=color, label=f"{phase} learning")
                if missed:
                    ax.plot([i + dx for i in missed], [episode_s] * len(missed), "x", color=color, ms=8, label=f"{phase}: not reached")
        ax.set_xticks(idx)
        ax.set_xlabel("evaluation draw")
        ax.set_ylabel(ylabel, fontsize=9)
        ax.set_title(title, fontsize=10)
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize=8)
    axes[2].set_ylim(0, episode_s * 1.08)
    b, a = res["before"], res["after"]
    fig.suptitle(f"paper 1 Fig. 11 (ball behind a rival), our run: collisions {sum(e['collisions'] for e in b['per_episode'])} before, "
                 f"{sum(e['collisions'] for e in a['per_episode'])} after learning; reached {b['reached']}/{b['episodes']} before, "
                 f"{a['reached']}/{a['episodes']} after (closest case, no adaptation)", fontsize=10)
    return save_figure(fig, out / "fig11.png")


def main(args: argparse.Namespace) -> int:
    if args.seeds is None:
        return run_seed(args)
    try:
        seeds = [int(x) for x in str(args.seeds).split(",") if x.strip()]
    except ValueError:
        print(f"experiment fig11: --seeds must be comma-separated integers, got {args.seeds!r}")
        return 2
    if not seeds or len(set(seeds)) != len(seeds):
        print("experiment fig11: --seeds needs distinct seeds")
        return 2
    try:
        cfg = load_config(NAME, args.config)
    except ExperimentError as exc:
        print(f"experiment fig11: {exc}")
        return 2
    out = Path(args.out)
    runs = []
    for sd in seeds:
        sub = argparse.Namespace(**{**vars(args), "seed": sd, "out": str(out / f"seed_{sd}"), "seeds": None})
        rc = run_seed(sub)
        if rc:
            return rc
        runs.append(json.loads((out / f"seed_{sd}" / "fig11.json").read_text()))
    return pool(out, runs, cfg)


def targets(res: dict[str, Any], cfg: dict[str, Any]) -> dict[str, Any]:
    """Issue 10's Fig. 11 targets judged on the pooled results (``experiments.toml`` ``[fig11]`` target_*)."""
    ratio = res["collisions_per_episode"]["pooled_ratio"]
    own, share = res["own_experience"]["retained"], res["own_experience"]["after_retrieval_share_per_seed"]
    n_own, min_share = int(cfg["target_own_cases"]), float(cfg["target_own_share"])
    own_ok = [k >= n_own and sh >= min_share for k, sh in zip(own, share)]
    out = {
        "collisions_after_at_most_ratio_of_before": ratio is not None and ratio <= float(cfg["target_collision_ratio"]),
        "reached_after_not_below_before_every_seed": res["reached"]["after_not_below_before_every_seed"],
        "time_to_ball_not_longer": res["time_to_ball_censored_s"]["paired_change"]["mean"] <= 0.0,
        "own_cases_answering_every_seed": all(own_ok),
        "own_cases_answering_per_seed": own_ok,
    }
    out["all_met"] = all(v for k, v in out.items() if k != "own_cases_answering_per_seed")
    return out


def pool(out: Path, runs: list[dict[str, Any]], cfg: dict[str, Any]) -> int:
    """Paired statistics over seeds (each seed: the same draws and noise before and after)."""
    def per(phase: str, f) -> list[float]:
        return [f(r["results"][phase]) for r in runs]

    n_eps = [r["results"]["before"]["episodes"] for r in runs]
    coll_b = per("before", lambda x: sum(e["collisions"] for e in x["per_episode"]))
    coll_a = per("after", lambda x: sum(e["collisions"] for e in x["per_episode"]))
    reach_b, reach_a = per("before", lambda x: x["reached"]), per("after", lambda x: x["reached"])
    tcen_b = per("before", lambda x: x["time_to_ball_censored_s"]["mean"])
    tcen_a = per("after", lambda x: x["time_to_ball_censored_s"]["mean"])
    own = [r["learning"]["retained"] for r in runs]
    share = per("after", lambda x: x["own_experience_retrieval_share"]["mean"] or 0.0)
    forgotten = [r["learning"]["candidates"].get("forgotten", 0) for r in runs]
    # own-experience cases answering >= 10 % of one seed's after-retrievals
    res = {
        "seeds": [r["seed"] for r in runs],
        "episodes_per_seed": n_eps,
        "collisions_per_episode": {"before": mean_ci95(c / n for c, n in zip(coll_b, n_eps)),
                                   "after": mean_ci95(c / n for c, n in zip(coll_a, n_eps)),
                                   "paired_change": paired([c / n for c, n in zip(coll_b, n_eps)], [c / n for c, n in zip(coll_a, n_eps)]),
                                   "pooled_before": sum(coll_b), "pooled_after": sum(coll_a),
                                   "pooled_ratio": (sum(coll_a) / sum(coll_b)) if sum(coll_b) else None},
        "reached": {"before": reach_b, "after": reach_a, "paired_change": paired(reach_b, reach_a),
                    "after_not_below_before_every_seed": all(a >= b for a, b in zip(reach_a, reach_b))},
        "time_to_ball_censored_s": {"before": mean_ci95(tcen_b), "after": mean_ci95(tcen_a), "paired_change": paired(tcen_b, tcen_a)},
        "own_experience": {"retained": own, "forgotten": forgotten, "after_retrieval_share": mean_ci95(share),
                           "after_retrieval_share_per_seed": share},
    }
    tg = res["targets"] = targets(res, cfg)
    rows = []
    cp = res["collisions_per_episode"]
    def ci(m):
        return f"{m['mean']:.2f} [{m['ci95'][0]:.2f}, {m['ci95'][1]:.2f}]" if m.get("ci95") else f"{m['mean']:.2f}"
    rows.append(["collisions per episode, before", "'clearly led to collisions'", ci(cp["before"])])
    rows.append(["collisions per episode, after", "'learnt to avoid this rival'", ci(cp["after"])])
    rows.append(["paired change (after - before)", "fewer", ci(cp["paired_change"])])
    rows.append(["pooled collisions after / before", "not given", f"{sum(coll_a)} / {sum(coll_b)}" + (f" = {cp['pooled_ratio']:.2f}" if cp["pooled_ratio"] is not None else "")])
    rows.append(["ball reached per seed, before -> after", "not given", ", ".join(f"{b}->{a}/{n}" for b, a, n in zip(reach_b, reach_a, n_eps))])
    rows.append(["time to the ball (s, unreached = limit), before", "not given", ci(res["time_to_ball_censored_s"]["before"])])
    rows.append(["time to the ball (s, unreached = limit), after", "not given", ci(res["time_to_ball_censored_s"]["after"])])
    rows.append(["paired change of that time", "not given", ci(res["time_to_ball_censored_s"]["paired_change"])])
    rows.append(["own-experience cases kept after learning / forgotten, per seed", "not given", ", ".join(f"{a}/{b}" for a, b in zip(own, forgotten))])
    rows.append(["share of after-retrievals answered by them", "not given", ci(res["own_experience"]["after_retrieval_share"])])
    print()
    print(table(rows, ["over seeds " + ",".join(map(str, res["seeds"])) + " (mean [95 % CI])", "paper 1 §4.2, Fig. 11", "ours"]))
    verdict = {True: "met", False: "NOT MET"}
    per_seed = ", ".join(f"seed {r['seed']}: {verdict[ok]}" for r, ok in zip(runs, tg["own_cases_answering_per_seed"]))
    print()
    print(f"targets (issue 10; experiments.toml [fig11] target_*):\n"
          f"  pooled collisions after <= {float(cfg['target_collision_ratio']):g} of before: {verdict[tg['collisions_after_at_most_ratio_of_before']]}\n"
          f"  reached after >= before on every seed: {verdict[tg['reached_after_not_below_before_every_seed']]}\n"
          f"  time to the ball not longer (paired mean): {verdict[tg['time_to_ball_not_longer']]}\n"
          f"  >= {int(cfg['target_own_cases'])} own cases answering >= {float(cfg['target_own_share']):.0%} of the after-retrievals "
          f"on every seed: {verdict[tg['own_cases_answering_every_seed']]} "
          f"({per_seed})")
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13.0, 4.2))
    idx = np.arange(len(runs))
    for ax, (b, a, ylabel) in zip(axes, [([c / n for c, n in zip(coll_b, n_eps)], [c / n for c, n in zip(coll_a, n_eps)], "collisions per episode"),
                                         (reach_b, reach_a, "episodes reaching the ball"),
                                         (tcen_b, tcen_a, "time to the ball, s (unreached = limit)")]):
        ax.bar(idx - 0.18, b, width=0.36, color="tab:red", label="before learning")
        ax.bar(idx + 0.18, a, width=0.36, color="tab:blue", label="after learning")
        ax.set_xticks(idx)
        ax.set_xticklabels([f"seed {r['seed']}" for r in runs])
        ax.set_ylabel(ylabel, fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"paper 1 Fig. 11 over {len(runs)} seeds (paper: no numbers): collisions {sum(coll_b)} before, {sum(coll_a)} after; "
                 f"reached {sum(reach_b)} before, {sum(reach_a)} after", fontsize=10)
    png = save_figure(fig, out / "fig11_seeds.png")
    js = write_json(out / "fig11_seeds.json", {"experiment": NAME, "paper": "Herrero-Reder et al. 2017, §4.2, Fig. 11 (no numbers given)",
                                               "results": res, "plots": [str(png)]})
    print(f"wrote {js}, {png}")
    return 0


def run_seed(args: argparse.Namespace) -> int:
    try:
        cfg = load_config(NAME, args.config)
        cfg10 = load_config("fig10", args.config)
        rng = seed_stream(args.seed)
    except ExperimentError as exc:
        print(f"experiment fig11: {exc}")
        return 2
    q = args.quick
    learner = parse_rid(cfg["learner"])
    reach, corridor = float(cfg["reach_m"]), float(cfg["blocking_corridor_m"])
    n_learn = args.learn_episodes if args.learn_episodes is not None else int(pick(cfg, "learn_episodes", q))
    n_eval = args.eval_seeds if args.eval_seeds is not None else int(pick(cfg, "eval_seeds", q))
    episode_s = float(pick(cfg, "episode_s", q))
    if n_learn < 0 or n_eval < 1:
        print("experiment fig11: --learn-episodes must be >= 0 and --eval-seeds >= 1")
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for f in list(out.glob("casebase_*.sqlite*")):
        f.unlink()
    db_before, db_after = out / "casebase_before.sqlite", out / "casebase_after.sqlite"
    progress = Progress(NAME)
    progress(f"seed {args.seed}; results into {out}/" + (" (quick)" if q else ""))
    scenario = scenario_path(str(cfg["scenario"]))
    sim = make_sim(scenario, 0)

    # 1. the casebase before: Fig. 9 only
    starts, skipped = training_starts(sim, pick(cfg10, "situations", q), rng, learner, corridor)
    tr = train_by_demonstration(db_before, sim, starts, int(pick(cfg10, "repeats", q)), rng, learner=learner, reach_m=reach,
                                max_s=float(pick(cfg10, "episode_s", q)), progress=progress)
    progress(f"casebase before: {tr.after_vote} cases ({tr.recorded} recorded) from the Fig. 9 situations; "
             f"{skipped} draws with a robot on the straight path left out")

    # 2. evaluation draws
    evals = [draw_start(sim, scenario, s) for s in draw_seeds(rng, n_eval)]
    noise = draw_seeds(rng, n_eval)
    blocking = sum(blocks_path(st, learner, corridor) for st in evals)

    def evaluate(brain, label: str) -> list[Episode]:
        eps = []
        for k, (st, ns) in enumerate(zip(evals, noise)):
            ep = run_episode(sim, brain, st, ns, learner=learner, reach_m=reach, max_s=episode_s)
            eps.append(ep)
        progress(f"{label}: reached {sum(e.reached for e in eps)}/{len(eps)}, collisions {sum(e.collisions for e in eps)}")
        return eps

    expert = make_brain("expert", None, learner)
    ref = evaluate(expert, "scripted expert on the evaluation draws")
    expert.close()
    player = make_brain("play", db_before, learner, adaptation=False)
    before = evaluate(player, "before learning by own experience")
    player.close()

    # 3. learning by own experience on fresh draws
    shutil.copyfile(db_before, db_after)
    learn_starts = [draw_start(sim, scenario, s) for s in draw_seeds(rng, n_learn)]
    learn_noise = draw_seeds(rng, n_learn)
    brain = make_brain("learn", db_after, learner)
    learning = []
    learn_distances: list[float] = []
    terms: list[tuple[float, float, float, float]] = []  # (ball area, F_sm, F_sf, F_dir) of every seek-ball frame

    def observe(b, cmd) -> None:

        dec = b.last_decision
        if dec is None or not dec.lower or not dec.lower[0].active:
            return
        seek = dec.lower[0]
        ball = seek.instance.object("ball")
        if ball is None:
            return
        t = efficiency_of(seek.instance, normalize_motion(cmd.forward, cmd.strafe, cmd.turn, b.robot),
                          b.hierarchy.module("seek_ball").layout, b.robot)
        terms.append((ball.area, t.smoothness, t.safety, t.directness))

    try:
        for k, (st, ns) in enumerate(zip(learn_starts, learn_noise)):
            ep = run_episode(sim, brain, st, ns, learner=learner, reach_m=reach, max_s=episode_s, observer=observe)
            retained = brain.learners["seek_ball"].retained
            learning.append({**ep.summary(), "retained_so_far": retained})
            learn_distances += ep.distances
            if k + 1 == n_learn or (k + 1) % max(1, n_learn // 6) == 0:
                progress(f"learning by own experience {k + 1}/{n_learn}: {retained} cases retained so far, "
                         f"last episode {'reached' if ep.reached else 'not reached'}, {ep.collisions} collisions")
        events = brain.learners["seek_ball"].events
        reasons = Counter(e.reason for e in events)
        forgotten_by = Counter(e.failure for e in events if e.reason == "forgotten")
        etas = [e.eta for e in events if e.reason in ("retained", "low_eta")]
        learn_stats = brain.stats()
    finally:
        brain.close()

    cb = Casebase.open(db_after, "seek_ball")
    try:
        size_after = len(cb)
        own_cases = [c for c in cb if c.provenance is Provenance.OWN_EXPERIENCE]
        own = len(own_cases)
        own_ids = {c.id for c in own_cases}
        retained_cases = [{"id": c.id, "eta": c.efficiency, "pan": c.instance.pan, "nod": c.instance.nod,
                           "objects": {slot: [o.x, o.y, o.area, o.clipped] for slot, o in c.instance.objects},
                           "motion_rot_tr_st": list(c.solution.motion.as_tuple())} for c in own_cases]
        eta_threshold = cb.config.eta_threshold
    finally:
        cb.close()

    # what eta (Eq. 3-4) is made of while the robot learns: each term's mean, and directness against the ball's size
    T = np.asarray(terms) if terms else np.zeros((0, 4))
    eta_frames = T[:, 1:].mean(axis=1) if len(T) else np.zeros(0)
    bins = [0.0, 0.02, 0.05, 0.1, 0.2, 1.0]
    by_size = []
    for lo, hi in zip(bins, bins[1:]):
        m = (T[:, 0] >= lo) & (T[:, 0] < hi) if len(T) else np.zeros(0, dtype=bool)
        by_size.append({"ball_area": [lo, hi], "frames": int(m.sum()),
                        "directness_mean": float(T[m, 3].mean()) if m.any() else None,
                        "eta_above_threshold_share": float((eta_frames[m] > eta_threshold).mean()) if m.any() else None})
    eta_terms = {"frames": int(len(T)),
                 "smoothness_mean": float(T[:, 1].mean()) if len(T) else None,
                 "safety_mean": float(T[:, 2].mean()) if len(T) else None,
                 "directness_mean": float(T[:, 3].mean()) if len(T) else None,
                 "eta_above_threshold_share": float((eta_frames > eta_threshold).mean()) if len(T) else None,
                 "by_ball_area": by_size}
    if len(T):
        progress(f"eta terms over {len(T)} learning frames: smoothness {eta_terms['smoothness_mean']:.2f}, safety "
                 f"{eta_terms['safety_mean']:.2f}, directness {eta_terms['directness_mean']:.2f}; eta > {eta_threshold} in "
                 f"{100 * eta_terms['eta_above_threshold_share']:.1f} % of the frames")

    # 4. after
    player = make_brain("play", db_after, learner, adaptation=False)
    after = evaluate(player, "after learning by own experience")
    player.close()

    res = {"expert": outcome(ref, episode_s), "before": outcome(before, episode_s), "after": outcome(after, episode_s)}
    # how much the retained cases drive the robot after learning, and in which episodes
    use = [sum(i in own_ids for i in e.case_ids) / len(e.case_ids) if e.case_ids else 0.0 for e in after]
    res["after"]["own_experience_retrieval_share"] = stats_of(use)
    res["after"]["own_experience_retrieval_share_with_collision"] = stats_of(u for u, e in zip(use, after) if e.collisions)
    res["after"]["own_experience_retrieval_share_without_collision"] = stats_of(u for u, e in zip(use, after) if not e.collisions)
    res["paired_collision_change"] = paired([b.collisions for b in before], [a.collisions for a in after])
    res["paired_censored_time_change_s"] = paired([b.time_s if b.reached else episode_s for b in before],
                                                  [a.time_s if a.reached else episode_s for a in after])
    k_show = int(np.argmax([e.collisions + (0 if e.reached else 0.5) for e in before]))
    png = plot(out, evals[k_show], before[k_show], after[k_show], ref[k_show], res, episode_s, learner)

    rows = []
    for label, key in (("collisions per episode", "collisions"),):
        for ph in ("before", "after"):
            s = res[ph][key]
            rows.append([f"{ph}: {label} (mean +- sd)", "before: 'clearly led to collisions'" if ph == "before" else "after: 'learnt to avoid this rival'",
                         f"{s['mean']:.2f} +- {s['std']:.2f}", f"{s['min']:.0f}-{s['max']:.0f}"])
    for ph in ("before", "after"):
        r = res[ph]
        rows.append([f"{ph}: episodes with a collision", "not given", f"{r['episodes_with_collision']}/{r['episodes']}", ""])
        rows.append([f"{ph}: ball reached", "not given", f"{r['reached']}/{r['episodes']}", ""])
        t = r["time_to_ball_s"]
        rows.append([f"{ph}: time to the ball (reached)", "not given",
                     f"{t['mean']:.1f} +- {t['std']:.1f} s" if t["n"] else "n/a", f"{t['min']:.1f}-{t['max']:.1f} s" if t["n"] else ""])
    r = res["expert"]
    rows.append(["scripted expert: reached, collisions", "-", f"{r['reached']}/{r['episodes']}, {int(r['collisions']['mean'] * r['episodes'])}", ""])
    rows.append(["cases retained by own experience", "not given", f"{own}", f"of {reasons.get('retained', 0) + reasons.get('low_eta', 0)} judged"])
    print()
    print(table(rows, ["quantity", "paper 1 §4.2, Fig. 11", f"ours (seed {args.seed}, {n_eval} draws)", "range"]))
    notes = differences(res, reasons, etas, eta_threshold, own, blocking, n_eval, eta_terms, forgotten_by)
    print()
    for n in notes:
        print(f"- {n}")
    summary = {
        "experiment": NAME,
        "paper": "Herrero-Reder et al. 2017, §4.2, Fig. 11 (no numbers given)",
        "seed": args.seed,
        "quick": q,
        "config": {"scenario": scenario, "learn_episodes": n_learn, "eval_seeds": n_eval, "episode_s": episode_s, "reach_m": reach,
                   "source": cfg["_source"]},
        "training": {"starts": len(starts), "demonstrations": len(tr.episodes), "cases_recorded": tr.recorded,
                     "cases_before": tr.after_vote, "skipped_blocking_draws": skipped},
        "evaluation": {"draws": [s.to_dict() for s in evals], "noise_seeds": noise, "draws_with_rival_on_the_path": blocking},
        "learning": {"episodes": learning, "candidates": dict(reasons), "forgotten_by": dict(forgotten_by),
                     "retrieval_distance_percentiles": dict(zip(("p10", "p50", "p90", "p99", "max"),
                                                                (np.percentile(learn_distances, [10, 50, 90, 99, 100]).tolist()
                                                                 if learn_distances else [None] * 5))), "retained": own, "cases_after": size_after,
                     "retained_cases": retained_cases, "eta_terms": eta_terms,
                     "eta_threshold": eta_threshold, "eta_of_judged_candidates": stats_of(etas),
                     "brain": {k: learn_stats.get(k) for k in ("counts", "retrieval_ms_p50", "hierarchy_ms_p50")}},
        "results": res,
        "differences": notes,
        "plots": [str(png)],
        "wall_s": round(progress.elapsed, 1),
    }
    js = write_json(out / "fig11.json", summary)
    progress(f"wrote {js}, {png}")
    return 0


def differences(res, reasons, etas, threshold, own, blocking, n_eval, eta_terms=None, forgotten_by=None) -> list[str]:
    b, a = res["before"], res["after"]
    notes = [
        f"{blocking} of {n_eval} evaluation draws have the rival on the learner's straight path to the ball "
        "(within the blocking corridor); the ball is visible beside the rival at the start (our scenario file), so the "
        "robot does try to reach it, as in the paper.",
        f"before: {b['collisions']['mean']:.2f} collisions per episode, {b['reached']}/{b['episodes']} reached; after: "
        f"{a['collisions']['mean']:.2f}, {a['reached']}/{a['episodes']} reached (paired change of collisions "
        f"{res['paired_collision_change']['mean']:+.2f} per draw).",
    ]
    if b["collisions"]["mean"] is not None and b["collisions"]["mean"] < 0.5:
        notes.append(
            "unlike the paper's robot, ours rarely runs straight into the rival before learning: the Fig. 9 "
            "demonstrations keep every rival off the straight path at the start, but the expert curves round rivals "
            "near the ball, so the casebase already holds scenes with a rival ahead and a detour as their answer.")
    if a["collisions"]["mean"] is not None and b["collisions"]["mean"] is not None and a["collisions"]["mean"] > b["collisions"]["mean"]:
        u = a.get("own_experience_retrieval_share", {})
        notes.append(
            "after learning the robot collides more often than before: retained own-experience cases are retrieved, as "
            "the nearest cases, in scenes unlike the ones they were judged in"
            + (f" (they answer {100 * u['mean']:.0f} % of the seek-ball retrievals after learning)." if u.get("n") else "."))
    judged = reasons.get("retained", 0) + reasons.get("low_eta", 0)
    if judged:
        e = stats_of(etas)
        terms = ""
        if eta_terms and eta_terms.get("frames"):
            small = next((b for b in eta_terms["by_ball_area"] if b["frames"]), None)
            big = next((b for b in reversed(eta_terms["by_ball_area"]) if b["frames"]), None)
            terms = (f" Over the learning frames the terms average smoothness {eta_terms['smoothness_mean']:.2f}, safety "
                     f"{eta_terms['safety_mean']:.2f}, directness {eta_terms['directness_mean']:.2f}; directness is "
                     f"{small['directness_mean']:.2f} for a ball of normalized area {small['ball_area'][0]}-{small['ball_area'][1]} "
                     f"and {big['directness_mean']:.2f} for {big['ball_area'][0]}-{big['ball_area'][1]}.")
        notes.append(
            f"learning by own experience retained {own} of {judged} judged candidates (eta > {threshold} and at least "
            f"the improvement margin above the eta of the retrieved case's own motion on the same frames; judged candidates' "
            f"eta mean {e['mean']:.2f}, max {e['max']:.2f}); {reasons.get('no_gain', 0)} gained nothing over their case, "
            f"{reasons.get('low_eta', 0)} stayed below the threshold, {reasons.get('collision', 0)} were abandoned by a collision, "
            f"and {reasons.get('forgotten', 0)} retained cases were forgotten again ({why_forgotten(forgotten_by or {})}). "
            "Eq. 4 is read with sizes as sqrt(area) and directness scaled by the walking speed (robot_agent/cbr/efficiency.py)."
            + terms + " The paper does not publish its threshold.")
    return notes


def why_forgotten(by: dict) -> str:
    """``{"collision": 3, "episode": 2}`` -> "3 retrieved shortly before a collision, 2 used in an episode that never reached the ball"."""
    what = {"collision": "retrieved shortly before a collision", "target_lost": "driving when the ball left the view",
            "episode": "used in an episode that never reached the ball"}
    parts = [f"{n} {what.get(k, k)}" for k, n in sorted(by.items(), key=lambda kv: -kv[1]) if n]
    return ", ".join(parts) or "none"


if __name__ == "__main__":  # pragma: no cover
    import sys

    ap = argparse.ArgumentParser(prog="python -m team_runtime.apps.experiments.fig11")
    add_arguments(ap)
    sys.exit(main(ap.parse_args()))
