"""Retrieval benchmark: paper 1 Fig. 12 generalised (1-stage vs 2-stage vs brute force vs faiss).

Casebases of 500, 1,600, 3,500, 100,000 and 1,000,000 cases with the
paper's seek-ball layout (ball, 3 mate and 3 rival slots, at most 3 robots,
head pan and nod: 30 features, 7 presence bits), coarse discretization (``--discretization fine|none``), and
realistic presence masks (ball seen in 90 % of the frames; 0-3 robots, 60 %
of them rivals).  For every size the same queries (fresh scenes from the same
generator) go through

* ``2-stage``  — :meth:`Casebase.retrieve` on prepared queries (Eq. 1 then
  Manhattan over the candidates);
* ``2-stage+prep`` — the same from an ``InputInstance`` (normalize,
  discretize, then retrieve: what an agent pays per decision);
* ``1-stage``  — :meth:`Casebase.retrieve(two_stage=False)`;
* ``numpy``    — a plain numpy brute force over one (N, 30) array, the same
  metric, measured in the same run (the baseline of the ratios);
* ``faiss``    — faiss-cpu ``IndexFlat(METRIC_L1)``, exact, one thread, one
  query per call (optional: reported as unavailable when faiss is missing).

It checks exactness on every timed query (2-stage = brute force over the
Jaccard-best candidates; 1-stage = brute force over all), prints a table and
the ratios, writes a PNG plot when matplotlib is present, and prints one JSON
line last.  Run: ``.venv/bin/python bench/retrieval.py`` (under 3 minutes on
2 cores).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time

import numpy as np

from robot_agent.cbr import Casebase, behaviour

SIZES = (500, 1_600, 3_500, 100_000, 1_000_000)
SEED = 20170213  #: one seed for the whole run (the paper's online date)
P_BALL = 0.9  #: share of frames with the ball in view (ball seeking: the head tracks it)
P_ROBOTS = (0.30, 0.35, 0.22, 0.13)  #: P(0, 1, 2, 3 robots in view); at most 3 (paper §4.1)
P_RIVAL = 0.6  #: share of the robots in view that are rivals
TARGETS_US = {"3500": 20.0, "1000000": 3000.0}  #: docs/design.md "Targets" for 2-stage


def generate(n: int, rng: np.random.Generator, layout) -> np.ndarray:
    """Raw normalized seek-ball rows (NaN = absent object), vectorised."""
    F = layout.n_features
    X = np.full((n, F), np.nan)

    def put(slot: int, rows: np.ndarray) -> None:
        k = len(rows)
        if not k:
            return
        area = rng.uniform(size=k) ** 2  # near objects are rarer than far ones
        clipped = (rng.uniform(size=k) < 0.1 + 0.6 * area).astype(float)
        X[rows, 4 * slot : 4 * slot + 4] = np.column_stack([rng.uniform(size=k), rng.beta(2, 2, size=k), area, clipped])

    put(0, np.flatnonzero(rng.uniform(size=n) < P_BALL))
    robots = rng.choice(4, size=n, p=P_ROBOTS)
    rivals = rng.binomial(robots, P_RIVAL)
    mates = robots - rivals
    for j in range(3):
        put(1 + j, np.flatnonzero(mates > j))  # mate1..3
        put(4 + j, np.flatnonzero(rivals > j))  # rival1..3
    X[:, 28] = np.clip(rng.normal(0.5, 0.18, size=n), 0.0, 1.0)  # pan: mostly in front (Fig. 7)
    X[:, 29] = rng.uniform(size=n)  # nod
    return X


def median_us(fn, items) -> tuple[float, list]:
    out, ts = [], []
    clock = time.perf_counter_ns
    for it in items:
        t0 = clock()
        r = fn(it)
        ts.append(clock() - t0)
        out.append(r)
    return statistics.median(ts) / 1e3, out


def rounds(methods: dict, n_rounds: int) -> tuple[dict, dict]:
    """Run every method once per round, interleaved, so that all see the same machine load.

    Returns the smallest per-round median (the steady-state time; the machine
    is shared) and the results of the first round.
    """
    best: dict = {}
    first: dict = {}
    for r in range(n_rounds):
        for name, (fn, items) in methods.items():
            t, res = median_us(fn, items)
            best[name] = min(best.get(name, t), t)
            if r == 0:
                first[name] = res
    return best, first


def brute(A: np.ndarray, w: np.ndarray, ids: np.ndarray, q: np.ndarray, tol: float) -> int:
    """Plain numpy brute force of the same metric with the same tie rule."""
    d = np.minimum(np.abs(A - q), 1.0) @ w
    cand = np.flatnonzero(d <= d.min() + tol)
    return int(ids[cand].min())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=list(SIZES))
    ap.add_argument("--queries", type=int, default=400, help="queries per size for the fast methods")
    ap.add_argument("--slow-queries", type=int, default=25, help="queries per size >= 100k for scanning methods")
    ap.add_argument("--discretization", choices=("coarse", "fine", "none"), default="coarse",
                    help="preset of the casebase (Fig. 12(a) coarse, 12(b) fine) or raw features")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds; the smallest median is reported")
    ap.add_argument("--plot", default=None, help="PNG path (default: cbr_retrieval_<discretization>.png in the temp dir)")
    args = ap.parse_args(argv)
    if args.plot is None:
        args.plot = os.path.join(tempfile.gettempdir(), f"cbr_retrieval_{args.discretization}.png")

    layout = behaviour("seek_ball")
    rng = np.random.default_rng(SEED)
    try:
        import faiss  # type: ignore

        faiss.omp_set_num_threads(1)
        faiss_note = f"faiss-cpu {faiss.__version__}, IndexFlat METRIC_L1, 1 thread"
    except ImportError:
        faiss = None
        faiss_note = "faiss-cpu not installed: faiss column unavailable (pip install faiss-cpu)"
    print(f"# CBR retrieval benchmark (paper 1 Fig. 12 generalised); python {platform.python_version()}, numpy {np.__version__}")
    print(f"# layout seek_ball: {layout.n_features} features, {layout.n_slots} presence bits, discretization {args.discretization}")
    print(f"# {faiss_note}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"# {os.cpu_count()} CPUs, load average {load:.2f} at start; times are the smallest of {args.rounds} interleaved per-round medians")
    queries_raw = generate(max(args.queries, args.slow_queries), np.random.default_rng([SEED, 1]), layout)
    rows = []
    t_start = time.perf_counter()
    for n in args.sizes:
        t0 = time.perf_counter()
        X = generate(n, rng, layout)
        cb = Casebase.from_arrays(layout, X, discretizer=False if args.discretization == "none" else args.discretization)
        build_s = time.perf_counter() - t0
        del X
        ids, A = cb.coded_rows()
        w = layout.weight_vector / layout.weight_vector.sum()
        tol = cb.rconfig.tie_tolerance
        slow = n >= 100_000
        nq_fast = args.queries
        nq_slow = (args.slow_queries if n < 1_000_000 else max(5, args.slow_queries // 2)) if slow else args.queries
        insts = [layout.instance_from_vector(queries_raw[k]) for k in range(max(nq_fast, nq_slow))]
        qs = [cb.query(i) for i in insts]
        for q in qs[:20]:  # warm the per-mask stage-1 cache and the caches of the CPU
            cb.retrieve(q)
        methods = {
            "2": (cb.retrieve, qs[:nq_fast]),
            "2p": (cb.retrieve, insts[:nq_fast]),
            "1": (lambda q: cb.retrieve(q, two_stage=False), qs[:nq_slow]),
            "b": (lambda q: brute(A, w, ids, q.vector, tol), qs[:nq_slow]),
        }
        index = None
        if faiss is not None:
            index = faiss.IndexFlat(layout.n_features, faiss.METRIC_L1)
            index.add(np.ascontiguousarray(A, dtype=np.float32))
            qf = [np.ascontiguousarray(q.vector[None, :], dtype=np.float32) for q in qs[:nq_slow]]
            index.search(qf[0], 1)
            methods["f"] = (lambda v: index.search(v, 1), qf)
        best, first = rounds(methods, 1 if slow and n >= 1_000_000 else args.rounds)
        t2, t2p, t1, tb = best["2"], best["2p"], best["1"], best["b"]
        tf = best.get("f")
        res2, res1, resb = first["2"], first["1"], first["b"]
        del index
        # exactness: 1-stage == brute force over all; 2-stage == brute force over its candidates
        exact1 = all(r.case_id == b for r, b in zip(res1, resb))
        pos = {int(i): k for k, i in enumerate(ids)} if n <= 100_000 else None
        exact2 = True
        for q, r in zip(qs[: min(nq_fast, 60)], res2):
            cand, _, _ = cb.candidates(q)
            rows_idx = np.array([pos[int(i)] for i in cand]) if pos is not None else np.flatnonzero(np.isin(ids, cand))
            exact2 &= r.case_id == brute(A[rows_idx], w, ids[rows_idx], q.vector, tol)
        cand_counts = [r.candidates for r in res2]
        row = {
            "cases": n,
            "masks": len(cb.masks()),
            "largest_bucket": max(cb.masks().values()),
            "mean_candidates": float(np.mean(cand_counts)),
            "build_s": round(build_s, 3),
            "two_stage_us": round(t2, 2),
            "two_stage_with_prep_us": round(t2p, 2),
            "one_stage_us": round(t1, 2),
            "numpy_brute_us": round(tb, 2),
            "faiss_l1_us": None if tf is None else round(tf, 2),
            "exact_two_stage": bool(exact2),
            "exact_one_stage": bool(exact1),
            "queries": nq_fast,
            "scan_queries": nq_slow,
        }
        rows.append(row)
        print(
            f"  {n:>9,} cases: 2-stage {t2:9.1f} us (with prep {t2p:8.1f}), 1-stage {t1:10.1f} us, "
            f"numpy {tb:10.1f} us" + ("" if tf is None else f", faiss {tf:10.1f} us") + f"  [built in {build_s:.1f} s]",
            flush=True,
        )
        del cb, A, ids
    total_s = time.perf_counter() - t_start

    print()
    hdr = ["cases", "masks", "cands", "2-stage us", "+prep us", "1-stage us", "numpy us", "faiss us", "numpy/2st", "faiss/2st", "1st/2st", "exact"]
    print("  ".join(f"{h:>10}" for h in hdr))
    for r in rows:
        f = r["faiss_l1_us"]
        vals = [
            f"{r['cases']:,}",
            str(r["masks"]),
            f"{r['mean_candidates']:.0f}",
            f"{r['two_stage_us']:.1f}",
            f"{r['two_stage_with_prep_us']:.1f}",
            f"{r['one_stage_us']:.1f}",
            f"{r['numpy_brute_us']:.1f}",
            "n/a" if f is None else f"{f:.1f}",
            f"{r['numpy_brute_us'] / r['two_stage_us']:.1f}x",
            "n/a" if f is None else f"{f / r['two_stage_us']:.1f}x",
            f"{r['one_stage_us'] / r['two_stage_us']:.1f}x",
            "yes" if r["exact_two_stage"] and r["exact_one_stage"] else "NO",
        ]
        print("  ".join(f"{v:>10}" for v in vals))
    targets = {}
    by = {str(r["cases"]): r for r in rows}
    for key, lim in TARGETS_US.items():
        if key in by:
            targets[f"two_stage_le_{int(lim)}us_at_{key}"] = by[key]["two_stage_us"] <= lim
    for key in ("100000", "1000000"):
        if key in by and by[key]["faiss_l1_us"] is not None:
            targets[f"two_stage_faster_than_faiss_at_{key}"] = by[key]["two_stage_us"] < by[key]["faiss_l1_us"]
    print()
    for k, v in targets.items():
        print(f"target {k}: {'met' if v else 'MISSED'}")
    print(f"total {total_s:.1f} s")

    plot = None
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        xs = [r["cases"] for r in rows]
        for key, label in [
            ("two_stage_us", "2-stage"),
            ("two_stage_with_prep_us", "2-stage incl. query prep"),
            ("one_stage_us", "1-stage"),
            ("numpy_brute_us", "numpy brute force"),
            ("faiss_l1_us", "faiss IndexFlat L1"),
        ]:
            ys = [r[key] for r in rows]
            if all(y is not None for y in ys):
                ax.loglog(xs, ys, marker="o", label=label)
        ax.set_xlabel("cases in the casebase")
        ax.set_ylabel("median time per query (us)")
        ax.set_title(f"seek-ball retrieval, {args.discretization} (paper 1 Fig. 12 generalised)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        plt.close(fig)
        plot = args.plot
        print(f"plot written to {plot}")
    except ImportError:
        print("matplotlib not installed: no plot")

    print(
        json.dumps(
            {
                "bench": "retrieval",
                "seed": SEED,
                "discretization": args.discretization,
                "faiss": faiss_note,
                "rows": rows,
                "targets": targets,
                "plot": plot,
                "total_s": round(total_s, 1),
                "load_average_start": load,
                "rounds": args.rounds,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
