"""``team-runtime experiment limp``: paper 1's limping robot, systematic walk errors absorbed by demonstration.

Paper 1 (Herrero-Reder et al. 2017) claims, without an experiment, that
learning at the reactive level absorbs a robot's own errors: §2 "a
reactive obstacle avoidance behavior can benefit from learning to e.g.
unsupervisedly adapt to the robot kinematic and dynamic properties and to
absorb systematic sensor errors.  For example, a limping robot could [learn
how much it has to steer to correct its trajectory]"; §3.3 "a supervisor
guiding a limping legged robot would naturally compensate any associated
route deviation to achieve a straight trajectory, so the robot would learn
that it has to steer slightly in a given direction to reach a goal in front
of it"; §5 (iii) "supervised training at low level implicitly acquires
knowledge on robot kinematics and dynamics, plus on systematic actuator and
sensor errors".  This experiment tests that claim.

What this runs (constants in ``experiments.toml`` ``[limp]``):

1. The limp: the learner's walk turns by ``bias_turn_deg_per_m`` per metre
   walked forward (and drifts sideways by ``bias_strafe_frac``), the
   systematic bias of the field's walk model (:mod:`field_server.robots`,
   set with :meth:`field_server.sim.FieldSimulation.set_bias`).  The robot's
   odometry does not know it.  A straight-walk probe (the same straight
   command on both bodies, same noise) shows how much it curves the walk.
2. Two casebases from the same training starts (drawn like the Fig. 9
   set: never a robot on the straight path to the ball) and the same noise
   seeds: demonstrated on the limping body and on the sound body by the
   same kind of trainer, a scripted expert that steers by what it sees plus
   what a supervisor learns by driving a robot: its drift per metre, from
   the robot's self-localization against the commands
   (:class:`robot_agent.demonstrate.trainer.DriftCompensatingTrainer`; one
   fresh trainer per body, so on the sound body it learns about nothing).
   Its recorded commands are the ones that worked on *that* body.
3. Held-out evaluation draws, each with one noise seed shared by every
   condition (paired):  (a) the limping robot with its own casebase,
   (b) the limping robot with the casebase demonstrated on the sound robot,
   (c) the sound robot with its own casebase; the brain in ``play`` mode
   (autonomous, casebase read-only).  The scripted expert on the limping
   body is shown as a reference.
4. Per draw: ball reached, time to the ball (the time limit when not
   reached: a censored, lower-bound time, so every draw is paired), path
   length, collisions, and the commanded turn per metre commanded forward
   (what the robot does about the limp: about minus the bias when it
   compensates, 0 when it does not).  Paired differences (a - c) and
   (b - a) with their mean and 95 % t interval.

Writes ``limp.json`` and ``limp.png`` (the straight-walk probe; the paths
of two evaluation draws, the one with the longest approach and the one where
(b) lost most time against (a); time to the ball per draw) into ``--out``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from field_server.sim import FieldSimulation
from robot_agent.demonstrate.expert import ScriptedExpert
from robot_agent.demonstrate.trainer import DriftCompensatingTrainer
from team_runtime.messages import Command
from team_runtime.options import UsageError
from team_runtime.specs import load_pitch, load_robot

from .. import outdir
from .common import (
    Episode,
    ExperimentError,
    Progress,
    Start,
    add_common_arguments,
    blocks_path,
    draw_scene,
    draw_seeds,
    draw_start,
    load_config,
    make_brain,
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

NAME = "limp"
DEFAULT_SEED = 7
COMMAND = "experiment limp"  #: the command named in the output folder's marker
OWNED = ("casebases", "limp.json", "limp.png")  #: what this experiment writes into --out
CONDITIONS = ("a", "b", "c")
LABELS = {
    "a": "(a) limping robot, own casebase",
    "b": "(b) limping robot, casebase of the sound robot",
    "c": "(c) sound robot, own casebase",
    "expert": "scripted expert on the limping robot",
}
COLORS = {"a": "tab:blue", "b": "tab:red", "c": "tab:green", "expert": "0.45"}
PAPER = {
    "claim": "demonstration absorbs systematic actuator and sensor errors (a limping robot learns to steer "
             "against its limp); §2, §3.3, §5 (iii)",
    "numbers": "none given",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_common_arguments(p, NAME, DEFAULT_SEED)
    p.add_argument("--eval-draws", type=int, default=None, help="held-out evaluation draws, each run in (a), (b), (c) (default from the config)")
    p.add_argument("--bias-turn-deg-per-m", type=float, default=None,
                   help="the limp: heading drift per metre walked forward, deg/m, counter-clockwise positive (default from the config)")
    p.add_argument("--seeds", default=None, help="comma-separated seeds: one run each into OUT/seed-<s>/, then the paired "
                                                 "statistics over all of them (OUT/limp_seeds.json, .png)")


class LimpingSimulation(FieldSimulation):
    """A field simulation whose robots keep a systematic walk bias across resets.

    ``limp`` maps a robot id to ``(strafe_frac, turn_per_m)`` (m/s per m/s,
    rad per metre walked forward; :mod:`field_server.robots`).  A reset to a
    scenario with another roster rebuilds the robots (and their biases from
    the field config), so the bias is set again after every reset.
    """

    def __init__(self, *args: Any, limp: dict[tuple[str, int], tuple[float, float]] | None = None, **kw: Any):
        self.limp = dict(limp or {})
        super().__init__(*args, **kw)

    def reset(self, scenario=None, seed=None) -> None:
        super().reset(scenario, seed)
        for rid, (strafe, turn) in self.limp.items():
            if rid in self.index:
                self.set_bias(rid, strafe, turn)


def make_body(scenario: str, learner: tuple[str, int], bias: tuple[float, float] | None) -> LimpingSimulation:
    """The simulation of one body: the learner limping with ``bias`` (strafe frac, rad/m), or sound (None)."""
    return LimpingSimulation(scenario=scenario, seed=0, limp={learner: bias} if bias is not None else None)


def straight_walk(sim: FieldSimulation, learner: tuple[str, int], forward_m_s: float, duration_s: float,
                  noise_seed: int) -> dict[str, Any]:
    """Command ``forward_m_s`` straight ahead for ``duration_s`` from (-2.2, -1.2) facing +x; the true path.

    Returns the path, the distance walked (m), the heading change (deg) and
    the lateral offset from the start line (m, left positive).
    """
    sim.reset(seed=noise_seed)
    x0, y0 = -2.2, -1.2
    sim.place(ball=(2.4, 1.8), robots={learner: (x0, y0, 0.0)}, heads={learner: (0.0, 0.0)})
    sim.events()
    cmd = Command(0, learner[0], learner[1], forward_m_s, 0.0, 0.0, 0.0, 0.0)
    path = [(x0, y0)]
    walked = 0.0
    for _ in range(int(round(duration_s * sim.frame_rate))):
        sim.step({learner: cmd})
        r = next(r for r in sim.truth().robots if (r.team, r.number) == learner)
        walked += math.hypot(r.pose.x - path[-1][0], r.pose.y - path[-1][1])
        path.append((r.pose.x, r.pose.y))
    r = next(r for r in sim.truth().robots if (r.team, r.number) == learner)
    return {"path": path, "walked_m": walked, "heading_change_deg": math.degrees(r.pose.theta),
            "lateral_m": r.pose.y - y0, "forward_m_s": forward_m_s, "duration_s": duration_s}


class TurnMeter:
    """Commanded turn per metre commanded forward over an episode (deg/m): what the robot steers against its limp."""

    def __init__(self, frame_rate: float):
        self.dt = 1.0 / frame_rate
        self.turn_rad = 0.0
        self.forward_m = 0.0

    def __call__(self, brain, cmd: Command) -> None:
        if cmd.forward > 0.0:
            self.turn_rad += cmd.turn * self.dt
            self.forward_m += cmd.forward * self.dt

    def deg_per_m(self) -> float | None:
        return math.degrees(self.turn_rad / self.forward_m) if self.forward_m > 0.05 else None


def path_length(path: Sequence[tuple[float, float]]) -> float:
    return float(sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(path, path[1:])))


def evaluation_starts(sim, scenarios: Sequence[str], n: int, exclude: Sequence[Start], rng: np.random.Generator,
                      learner: tuple[str, int], corridor: float, attempts: int = 1000) -> list[Start]:
    """``n`` held-out starts, round robin over ``scenarios``: none on a training start, no robot on the straight path."""
    seen = {(s.scenario, s.seed) for s in exclude}
    out: list[Start] = []
    for k in range(n):
        sc = scenario_path(scenarios[k % len(scenarios)])
        for _ in range(attempts):
            st = draw_start(sim, sc, draw_seeds(rng, 1)[0])
            if (st.scenario, st.seed) not in seen and not blocks_path(st, learner, corridor):
                seen.add((st.scenario, st.seed))
                out.append(st)
                break
        else:
            raise ExperimentError(f"no held-out start of {sc} without a robot on the straight path in {attempts} draws")
    return out


def outcome(eps: list[Episode], turns: list[float | None], episode_s: float) -> dict[str, Any]:
    return {
        "episodes": len(eps),
        "reached": sum(e.reached for e in eps),
        "reached_share": sum(e.reached for e in eps) / len(eps) if eps else None,
        "time_to_ball_s": mean_ci95(e.time_s for e in eps if e.reached),
        # an episode that did not reach the ball counts with the time limit (a lower bound)
        "time_to_ball_censored_s": mean_ci95(censored(eps, episode_s)),
        "path_length_m": mean_ci95(path_length(e.path) for e in eps if e.reached),
        "collisions": stats_of(e.collisions for e in eps),
        "commanded_turn_deg_per_m": mean_ci95(turns),
        "per_episode": [{**e.summary(), "path_length_m": path_length(e.path), "commanded_turn_deg_per_m": t}
                        for e, t in zip(eps, turns)],
    }


def censored(eps: Sequence[Episode], episode_s: float) -> list[float]:
    return [e.time_s if e.reached else episode_s for e in eps]


def sign_test(diffs: Sequence[float], tie_s: float) -> dict[str, Any]:
    """Draws where the difference is above / below ``tie_s`` in size, and the exact two-sided sign-test p-value."""
    up = sum(d > tie_s for d in diffs)
    down = sum(d < -tie_s for d in diffs)
    n = up + down
    k = min(up, down)
    p = min(1.0, 2.0 * sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n) if n else 1.0
    return {"longer": up, "shorter": down, "ties": len(diffs) - n, "tie_s": tie_s, "p_two_sided": p}


def compare(first: list[Episode], second: list[Episode], episode_s: float, tie_s: float) -> dict[str, Any]:
    """Paired differences ``second - first`` over the same draws: reached (0/1) and censored time.

    Beside the mean and its 95 % t interval, the median and a sign test of
    the time differences (one long failed episode dominates the mean).
    """
    return compare_times([float(e.reached) for e in first], censored(first, episode_s),
                         [float(e.reached) for e in second], censored(second, episode_s), tie_s)


def compare_times(r1: Sequence[float], t1: Sequence[float], r2: Sequence[float], t2: Sequence[float],
                  tie_s: float) -> dict[str, Any]:
    """:func:`compare` of paired draws given as reached (0/1) and censored times: second - first."""
    diffs = [b - a for a, b in zip(t1, t2)]
    return {"reached": paired(r1, r2), "time_censored_s": paired(t1, t2), "time_sign_test": sign_test(diffs, tie_s)}


def targets(res: dict[str, Any], within: float) -> dict[str, Any]:
    """The issue's targets: (a) within ``within`` of (c) in reached share and time; (b) measurably worse than (a)."""
    a, c = res["a"], res["c"]
    ta, tc = a["time_to_ball_censored_s"]["mean"], c["time_to_ball_censored_s"]["mean"]
    ra, rc = a["reached_share"], c["reached_share"]
    ba = res["paired"]["b_minus_a"]
    ci_t, ci_r = ba["time_censored_s"]["ci95"], ba["reached"]["ci95"]
    worse_time = ci_t is not None and ci_t[0] > 0.0
    worse_reach = ci_r is not None and ci_r[1] < 0.0
    return {
        "within_frac": within,
        "a_reached_share_within_of_c": rc is not None and ra is not None and abs(ra - rc) <= within * max(rc, 1e-9),
        "a_time_within_of_c": ta is not None and tc is not None and abs(ta - tc) <= within * tc,
        "b_worse_than_a_time": worse_time,
        "b_worse_than_a_reached": worse_reach,
        "b_measurably_worse_than_a": worse_time or worse_reach,
    }


def plot(out: Path, probe: dict[str, Any], evals: list[Start], eps: dict[str, list[Episode]], res: dict[str, Any],
         episode_s: float, bias_deg: float, learner) -> Path:
    plt = pyplot()
    n_paths = min(2, len(evals))
    fig, grid = plt.subplots(2, 2, figsize=(12.0, 10.0))
    axes = [grid[0, 0], grid[0, 1], grid[1, 0], grid[1, 1]]
    ax = axes[0]
    pitch_axes(ax)
    for key, color, label in (("sound", COLORS["c"], "sound robot"), ("limping", COLORS["b"], f"limping robot ({bias_deg:g} deg/m)")):
        pr = probe[key]
        xs, ys = zip(*pr["path"])
        ax.plot(xs, ys, color=color, lw=2, label=f"{label}: {pr['heading_change_deg']:+.0f} deg, {pr['lateral_m']:+.2f} m")
    ax.plot(*probe["sound"]["path"][0], "o", color="tab:blue", ms=6)
    ax.set_xlim(-2.8, 0.6)
    ax.set_ylim(-2.1, 1.3)
    ax.set_title(f"straight-walk probe: {probe['sound']['forward_m_s']:g} m/s straight ahead for "
                 f"{probe['sound']['duration_s']:g} s", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    far = max(range(len(evals)), key=lambda i: math.dist(evals[i].ball, evals[i].poses[learner][:2]))
    gap = [(e["time_s"] or episode_s) - (f["time_s"] or episode_s) for e, f in zip(res["b"]["per_episode"], res["a"]["per_episode"])]
    worst = max((i for i in range(len(evals)) if i != far), key=lambda i: gap[i])
    shown_draws = [(far, "the longest approach"), (worst, "the largest (b)-(a) time")][:n_paths]
    for j, (k, why) in enumerate(shown_draws):
        ax = axes[1 + j]
        pitch_axes(ax)
        st = evals[k]
        shown = []
        for cond in ("expert",) + CONDITIONS:
            ep = eps[cond][k]
            xs, ys = zip(*ep.path)
            t = f"{ep.time_s:.1f} s" if ep.reached else f"not reached in {episode_s:g} s"
            ax.plot(xs, ys, color=COLORS[cond], lw=1.4 if cond == "expert" else 2.0, ls="--" if cond == "expert" else "-",
                    label=f"{LABELS[cond]}: {t}")
            shown.append(ep.path)
        draw_scene(ax, st, learner)
        zoom(ax, shown, st)
        ax.set_title(f"evaluation draw {k} ({Path(st.scenario).stem}, {why}; truth paths)", fontsize=10)
        ax.legend(fontsize=6.5, loc="best")
    for ax in axes[1 + n_paths:-1]:
        ax.axis("off")
    ax = axes[-1]
    idx = np.arange(len(evals))
    for cond, dx in zip(CONDITIONS, (-0.2, 0.0, 0.2)):
        per = res[cond]["per_episode"]
        hit = [(i, e["time_s"]) for i, e in enumerate(per) if e["reached"]]
        miss = [i for i, e in enumerate(per) if not e["reached"]]
        if hit:
            ax.plot([i + dx for i, _ in hit], [t for _, t in hit], "o", color=COLORS[cond], label=LABELS[cond])
        if miss:
            ax.plot([i + dx for i in miss], [episode_s] * len(miss), "x", color=COLORS[cond], ms=8)
    ax.set_ylim(0, episode_s * 1.08)
    ax.set_xticks(idx[:: max(1, len(idx) // 12)])
    ax.set_xlabel("evaluation draw (x = not reached)")
    ax.set_ylabel("time to the ball (s)")
    pa, pb = res["paired"]["a_minus_c"]["time_censored_s"], res["paired"]["b_minus_a"]["time_censored_s"]
    ax.set_title(f"time to the ball per draw\npaired (a)-(c) {pa['mean']:+.1f} s, (b)-(a) {pb['mean']:+.1f} s", fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.suptitle("paper 1 §2/§3.3: a limping robot trained by demonstration on its own body", fontsize=11)
    return save_figure(fig, out / "limp.png")


def fmt_ci(s: dict[str, Any], unit: str = "", pct: bool = False) -> str:
    if not s.get("n"):
        return "n/a"
    k = 100.0 if pct else 1.0
    u = " %" if pct else unit
    ci = s.get("ci95")
    tail = f" [{k * ci[0]:+.2f}, {k * ci[1]:+.2f}]" if ci else ""
    return f"{k * s['mean']:+.2f}{u}{tail}" if pct or unit == " s" else f"{k * s['mean']:.2f}{u}{tail}"


def main(args: argparse.Namespace) -> int:
    try:
        seeds = parse_seeds(getattr(args, "seeds", None))
        if seeds is not None:
            return over_seeds(args, seeds)
        cfg = load_config(NAME, args.config)
        rng = seed_stream(args.seed)
        q = args.quick
        n_eval = args.eval_draws if args.eval_draws is not None else int(pick(cfg, "eval_draws", q))
        if n_eval < 2:
            raise ExperimentError("--eval-draws must be >= 2 (a paired interval needs two draws)")
        out = outdir.prepare(args.out, COMMAND, OWNED)
    except (ExperimentError, UsageError) as exc:
        print(f"experiment limp: {exc}")
        return 2
    learner = parse_rid(cfg["learner"])
    reach, corridor = float(cfg["reach_m"]), float(cfg["blocking_corridor_m"])
    bias_deg = float(cfg["bias_turn_deg_per_m"] if args.bias_turn_deg_per_m is None else args.bias_turn_deg_per_m)
    bias = (float(cfg["bias_strafe_frac"]), math.radians(bias_deg))
    situations, repeats = pick(cfg, "situations", q), int(pick(cfg, "repeats", q))
    episode_s = float(pick(cfg, "episode_s", q))
    test_scenarios = [str(s) for s in pick(cfg, "test_scenarios", q)]
    (out / "casebases").mkdir()
    db = {"limping": out / "casebases" / "limping.sqlite", "sound": out / "casebases" / "sound.sqlite"}
    progress = Progress(NAME)
    progress(f"seed {args.seed}; results into {out}/" + (" (quick)" if q else ""))
    first = scenario_path(str(situations[0][0]))
    bodies = {"limping": make_body(first, learner, bias), "sound": make_body(first, learner, None)}

    # 1. the limp, seen open loop
    probe_seed = draw_seeds(rng, 1)[0]
    fwd, dur = float(cfg["probe_forward_m_s"]), float(cfg["probe_s"])
    probe = {k: straight_walk(s, learner, fwd, dur, probe_seed) for k, s in bodies.items()}
    progress(f"straight-walk probe, {fwd:g} m/s for {dur:g} s: limping robot turned {probe['limping']['heading_change_deg']:+.0f} deg "
             f"and drifted {probe['limping']['lateral_m']:+.2f} m over {probe['limping']['walked_m']:.2f} m "
             f"(sound robot {probe['sound']['heading_change_deg']:+.0f} deg, {probe['sound']['lateral_m']:+.2f} m)")

    # 2. one training set, demonstrated on both bodies with the same noise seeds
    starts, skipped = training_starts(bodies["sound"], situations, rng, learner, corridor)
    demo_seed = draw_seeds(rng, 1)[0]
    training, trainers = {}, {}
    robot = load_robot("aibo-ers7")
    for body in ("limping", "sound"):
        progress(f"demonstrating {len(starts)} starts x {repeats} on the {body} robot")
        trainers[body] = DriftCompensatingTrainer(ScriptedExpert(robot, load_pitch("four-legged")), robot, float(cfg["trainer_min_forward_m"]))
        tr = train_by_demonstration(db[body], bodies[body], starts, repeats, np.random.default_rng(demo_seed), learner=learner,
                                    reach_m=reach, max_s=episode_s, progress=progress, demonstrator=trainers[body])
        training[body] = tr
        progress(f"casebase of the {body} robot: {tr.recorded} cases recorded, {tr.after_vote} after the vote; "
                 f"demonstrations reached {sum(e.reached for e in tr.episodes)}/{len(tr.episodes)}; "
                 f"the trainer's drift estimate {math.degrees(trainers[body].drift_per_m()):+.1f} deg/m "
                 f"over {trainers[body].forward_m:.1f} m")

    # 3. held-out draws, one noise seed per draw shared by every condition
    evals = evaluation_starts(bodies["sound"], test_scenarios, n_eval, starts, rng, learner, corridor)
    noise = draw_seeds(rng, n_eval)
    setups = {"expert": ("limping", None), "a": ("limping", "limping"), "b": ("limping", "sound"), "c": ("sound", "sound")}
    eps: dict[str, list[Episode]] = {}
    turns: dict[str, list[float | None]] = {}
    for cond, (body, cb) in setups.items():
        brain = make_brain("expert" if cb is None else "play", db[cb] if cb else None, learner)
        sim = bodies[body]
        eps[cond], turns[cond] = [], []
        try:
            for st, ns in zip(evals, noise):
                meter = TurnMeter(sim.frame_rate)
                eps[cond].append(run_episode(sim, brain, st, ns, learner=learner, reach_m=reach, max_s=episode_s, observer=meter))
                turns[cond].append(meter.deg_per_m())
        finally:
            brain.close()
        e = eps[cond]
        t = mean_ci95(censored(e, episode_s))
        progress(f"{LABELS[cond]}: reached {sum(x.reached for x in e)}/{len(e)}, time to the ball (censored) "
                 f"{t['mean']:.1f} s, commanded turn {mean_ci95(turns[cond])['mean'] or 0:+.1f} deg/m")

    res: dict[str, Any] = {c: outcome(eps[c], turns[c], episode_s) for c in setups}
    tie = 0.5 / bodies["sound"].frame_rate  # under half a control tick (the resolution of a time to the ball): a tie
    res["paired"] = {"a_minus_c": compare(eps["c"], eps["a"], episode_s, tie), "b_minus_a": compare(eps["a"], eps["b"], episode_s, tie)}
    tg = targets(res, float(cfg["within_frac"]))
    png = plot(out, probe, evals, eps, res, episode_s, bias_deg, learner)

    rows = [["limp (walk bias)", "'limping robot'", f"{bias_deg:g} deg/m turn, {bias[0]:g} m/m sideways", ""]]
    rows.append(["straight-walk probe: heading change", "'route deviation'",
                 f"{probe['limping']['heading_change_deg']:+.0f} deg over {probe['limping']['walked_m']:.1f} m",
                 f"sound: {probe['sound']['heading_change_deg']:+.0f} deg"])
    for cond in ("expert",) + CONDITIONS:
        r = res[cond]
        claim = {"expert": "(reference: reacts to the image only)", "a": "learns to steer against the limp", "b": "not tested", "c": "-"}[cond]
        rows.append([f"{LABELS[cond]}: reached", claim, f"{r['reached']}/{r['episodes']}",
                     f"time {fmt_ci(r['time_to_ball_censored_s'], ' s').lstrip('+')}"])
        rows.append([f"{LABELS[cond]}: commanded turn", "", f"{fmt_ci(r['commanded_turn_deg_per_m'], ' deg/m')}", ""])
    for key, label, claim in (("a_minus_c", "paired (a) - (c)", "about 0 (as well as a sound robot)"),
                              ("b_minus_a", "paired (b) - (a)", "> 0 (not tested)")):
        p = res["paired"][key]
        rows.append([f"{label}: time to the ball (censored)", claim, fmt_ci(p["time_censored_s"], " s"), "mean [95 % interval]"])
        sg = p["time_sign_test"]
        rows.append([f"{label}: draws longer / shorter / tied", "", f"{sg['longer']} / {sg['shorter']} / {sg['ties']}",
                     f"sign test p = {sg['p_two_sided']:.3g}, median {p['time_censored_s']['median']:+.2f} s"])
        rows.append([f"{label}: reached", "", fmt_ci(p["reached"], pct=True), "mean [95 % interval], points"])
    print()
    print(table(rows, ["quantity", "paper 1 (claim, no numbers)", f"ours (seed {args.seed}, {n_eval} draws)", ""]))
    trained = {body: {"drift_deg_per_m": math.degrees(t.drift_per_m())} for body, t in trainers.items()}
    notes = differences(res, tg, probe, bias_deg, trained, n_eval)
    print()
    for n in notes:
        print(f"- {n}")
    summary = {
        "experiment": NAME,
        "reference": "Herrero-Reder et al. 2017, §2, §3.3, §5 (iii) (a claim without an experiment)",
        "seed": args.seed,
        "quick": q,
        "config": {"bias_turn_deg_per_m": bias_deg, "bias_strafe_frac": bias[0], "situations": situations, "repeats": repeats,
                   "test_scenarios": test_scenarios, "eval_draws": n_eval, "episode_s": episode_s, "reach_m": reach,
                   "blocking_corridor_m": corridor, "within_frac": float(cfg["within_frac"]),
                   "trainer_min_forward_m": float(cfg["trainer_min_forward_m"]), "source": cfg["_source"]},
        "probe": {k: {kk: v for kk, v in p.items() if kk != "path"} for k, p in probe.items()},
        "training": {body: {"starts": len(starts), "demonstrations": len(tr.episodes), "skipped_blocking_draws": skipped,
                            "cases_recorded": tr.recorded, "cases_after_vote": tr.after_vote,
                            "demonstrations_reached": sum(e.reached for e in tr.episodes),
                            "trainer_drift_estimate_deg_per_m": math.degrees(trainers[body].drift_per_m()),
                            "trainer_forward_m": trainers[body].forward_m} for body, tr in training.items()},
        "evaluation": {"draws": [s.to_dict() for s in evals], "noise_seeds": noise},
        "paper": PAPER,
        "results": res,
        "targets": tg,
        "differences": notes,
        "plots": [str(png)],
        "casebases": {k: str(v) for k, v in db.items()},
        "wall_s": round(progress.elapsed, 1),
    }
    js = write_json(out / "limp.json", summary)
    progress(f"wrote {js}, {png}")
    return 0


def pooled_results(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The per-episode results of several seeds' runs taken together, in the shape of one run's ``results``.

    Each draw stays paired across the conditions of its own run (the same
    start and noise seed); a draw that did not reach the ball counts with its
    run's time limit.  ``tie_s`` of the sign test is the runs' own.
    """
    tie = runs[0]["results"]["paired"]["b_minus_a"]["time_sign_test"]["tie_s"]
    reached: dict[str, list[float]] = {c: [] for c in ("expert",) + CONDITIONS}
    times: dict[str, list[float]] = {c: [] for c in reached}
    for r in runs:
        limit = float(r["config"]["episode_s"])
        for c, got in reached.items():
            for e in r["results"][c]["per_episode"]:
                got.append(1.0 if e["reached"] else 0.0)
                times[c].append(float(e["time_s"]) if e["reached"] else limit)
    res: dict[str, Any] = {}
    for c, got in reached.items():
        n = len(got)
        res[c] = {"episodes": n, "reached": int(sum(got)), "reached_share": sum(got) / n if n else None,
                  "time_to_ball_censored_s": mean_ci95(times[c])}

    res["paired"] = {key: compare_times(reached[first], times[first], reached[second], times[second], tie)
                     for key, (first, second) in (("a_minus_c", ("c", "a")), ("b_minus_a", ("a", "b")))}
    return res


def over_seeds(args: argparse.Namespace, seeds: list[int]) -> int:
    """One run per seed, then the paired differences (a) - (c) and (b) - (a) over all the seeds' draws, beside each
    seed's own and the interval over the seeds' means; the targets judged on the pooled draws."""
    try:
        cfg = load_config(NAME, args.config)
        out = outdir.prepare(args.out, COMMAND, [f"seed-{sd}" for sd in seeds] + ["limp_seeds.json", "limp_seeds.png"])
    except (ExperimentError, UsageError) as exc:
        print(f"experiment limp: {exc}")
        return 2
    runs = seed_runs(main, args, seeds, "limp.json")
    if isinstance(runs, int):
        return runs
    pooled = pooled_results(runs)
    within = float(cfg["within_frac"])
    tg = targets(pooled, within)
    per_seed = {key: [r["results"]["paired"][key] for r in runs] for key in ("a_minus_c", "b_minus_a")}
    seed_means = {key: mean_ci95(p["time_censored_s"]["mean"] for p in ps) for key, ps in per_seed.items()}
    rows = []
    for key, label in (("a_minus_c", "(a) - (c)"), ("b_minus_a", "(b) - (a)")):
        for sd, p in zip(seeds, per_seed[key]):
            sg = p["time_sign_test"]
            rows.append([f"{label}, seed {sd}", fmt_ci(p["time_censored_s"], " s"),
                         f"{sg['longer']} / {sg['shorter']} / {sg['ties']}, p = {sg['p_two_sided']:.2g}"])
        pp = pooled["paired"][key]
        sg = pp["time_sign_test"]
        rows.append([f"{label}, all {pp['time_censored_s']['n']} draws", fmt_ci(pp["time_censored_s"], " s"),
                     f"{sg['longer']} / {sg['shorter']} / {sg['ties']}, p = {sg['p_two_sided']:.2g}"])
        rows.append([f"{label}, mean of the {len(seeds)} seeds' means", fmt_ci(seed_means[key], " s"), ""])
    for c in CONDITIONS:
        o = pooled[c]
        rows.append([f"{LABELS[c]}: reached, time", f"{o['reached']}/{o['episodes']}",
                     fmt_ci(o["time_to_ball_censored_s"], " s").lstrip("+")])
    header = [f"over seeds {', '.join(map(str, seeds))}", "time to the ball (censored), mean [95 % interval]",
              "draws longer / shorter / tied, sign test"]
    print()
    print(table(rows, header))
    ok_a = tg["a_reached_share_within_of_c"] and tg["a_time_within_of_c"]
    notes = [
        f"targets over the seeds' {pooled['a']['episodes']} draws: (a) within {100 * within:.0f} % of (c) in reached share "
        f"and time: {'met' if ok_a else 'not met'}; (b) measurably worse than (a) (95 % interval of the paired difference "
        f"excludes 0): {'met' if tg['b_measurably_worse_than_a'] else 'not met'}.",
        "the draws of one seed share that seed's two casebases, so the interval over all draws treats them as independent "
        "although they come from one training set per seed; the interval over the seeds' means is the cautious one "
        f"({len(seeds)} values).",
    ]
    for n in notes:
        print(f"- {n}")
    png = plot_seeds(out, seeds, per_seed, pooled, seed_means)
    summary = {"experiment": NAME, "seeds": seeds, "paper": PAPER, "pooled": pooled, "per_seed": per_seed,
               "over_seed_means": seed_means, "targets": tg, "differences": notes, "plots": [str(png)],
               "runs": [str(out / f"seed-{sd}" / "limp.json") for sd in seeds]}
    js = write_json(out / "limp_seeds.json", summary)
    print(f"[limp] wrote {js}, {png}")
    return 0


def plot_seeds(out: Path, seeds: list[int], per_seed: dict[str, list[dict[str, Any]]], pooled: dict[str, Any],
               seed_means: dict[str, Any]) -> Path:
    """The paired time differences of each seed, of all draws and of the seeds' means, with their 95 % intervals."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 3.8), sharey=True)
    labels = [f"seed {sd}" for sd in seeds] + ["all draws", "seeds' means"]
    for ax, (key, title) in zip(axes, (("a_minus_c", "(a) - (c): limping robot, own cases vs sound robot"),
                                       ("b_minus_a", "(b) - (a): sound robot's cases vs own, limping robot"))):
        stats = [p["time_censored_s"] for p in per_seed[key]] + [pooled["paired"][key]["time_censored_s"], seed_means[key]]
        for y, st in enumerate(stats):
            color = "k" if y >= len(seeds) else "tab:blue"
            ci = st.get("ci95")
            if ci:
                ax.plot(ci, [y, y], color=color, lw=2)
            ax.plot([st["mean"]], [y], "o", color=color)
        ax.axvline(0.0, color="0.5", lw=1, ls="--")
        ax.set_yticks(range(len(labels)))
        ax.set_yticklabels(labels, fontsize=8)
        ax.set_xlabel("paired difference of the time to the ball, s (mean, 95 % interval)", fontsize=8)
        ax.set_title(title, fontsize=9)
        ax.grid(True, axis="x", alpha=0.3)
    fig.suptitle(f"limping robot over seeds {', '.join(map(str, seeds))} (paper 1: a claim without numbers)", fontsize=10)
    return save_figure(fig, out / "limp_seeds.png")


def differences(res: dict[str, Any], tg: dict[str, Any], probe, bias_deg: float, trainers: dict[str, dict[str, float]],
                n_eval: int) -> list[str]:
    """What our figures say about the paper's claim (printed and stored)."""
    a, b, c = res["a"], res["b"], res["c"]
    ac, ba = res["paired"]["a_minus_c"], res["paired"]["b_minus_a"]
    turn = {k: res[k]["commanded_turn_deg_per_m"]["mean"] for k in ("expert", "a", "b", "c")}
    notes = [
        f"the limp: {bias_deg:g} deg per metre walked; a straight command turned the limping robot by "
        f"{probe['limping']['heading_change_deg']:+.0f} deg over {probe['limping']['walked_m']:.1f} m. The robot's odometry "
        "does not know the limp.",
        "the paper gives no numbers for this claim; the trainer is a scripted expert that steers by what it sees plus the "
        "drift it has learnt from the robot's self-localization (trainer estimate: limping robot "
        f"{trainers['limping']['drift_deg_per_m']:+.1f} deg/m, sound robot {trainers['sound']['drift_deg_per_m']:+.1f} deg/m), "
        "not a person.",
    ]
    if all(v is not None for v in turn.values()):
        notes.append(
            f"commanded turn per metre forward: expert on the limping robot {turn['expert']:+.1f} deg/m, (a) {turn['a']:+.1f}, "
            f"(b) {turn['b']:+.1f}, (c) {turn['c']:+.1f}: the casebase of the limping robot carries the compensation "
            "(about minus the limp) in the cases themselves; with the sound robot's casebase the limping robot only "
            "corrects once the ball has moved off in the image.")
    notes.append(
        f"(a) reached {a['reached']}/{a['episodes']}, (c) {c['reached']}/{c['episodes']}, (b) {b['reached']}/{b['episodes']}; "
        f"paired time to the ball (censored) (a)-(c) {ac['time_censored_s']['mean']:+.2f} s, (b)-(a) "
        f"{ba['time_censored_s']['mean']:+.2f} s over {n_eval} draws.")
    sg = ba["time_sign_test"]
    notes.append(
        f"(b) took longer than (a) on {sg['longer']} draws and less long on {sg['shorter']} ({sg['ties']} tied; sign test "
        f"p = {sg['p_two_sided']:.2g}), median {ba['time_censored_s']['median']:+.2f} s. The limping robot's cases hold the "
        "counter-steer with the ball ahead, the sound robot's do not; but the casebase is consulted every frame, so with the "
        "sound robot's cases the limping robot corrects the drift by feedback one frame after the ball moves in the image, "
        "which costs little time unless the ball is lost.")
    ok_a = tg["a_reached_share_within_of_c"] and tg["a_time_within_of_c"]
    notes.append(
        f"targets: (a) within {100 * tg['within_frac']:.0f} % of (c) in reached share and time: "
        f"{'met' if ok_a else 'not met'}; (b) measurably worse than (a) (95 % interval of the paired difference "
        f"excludes 0): {'met' if tg['b_measurably_worse_than_a'] else 'not met'}.")
    return notes


if __name__ == "__main__":  # pragma: no cover
    import sys

    ap = argparse.ArgumentParser(prog="python -m team_runtime.apps.experiments.limp")
    add_arguments(ap)
    sys.exit(main(ap.parse_args()))
