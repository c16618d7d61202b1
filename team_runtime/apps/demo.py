"""``team-runtime demo``: the main job, on the embedded single-machine Zenoh, in lockstep.

Three phases, each a set of real processes (a field server hosting the Zenoh
router, robot agents as clients) driven by this process as one more client:
the lockstep *driver* ``demo`` of the field server (``--driver demo``).  It
watches ``rc/<field>/truth`` and ``rc/<field>/referee`` and answers every tick
on ``rc/<field>/driver/demo`` with step, reset (the next episode) or end, so
the field never steps past the tick at which this process decided; an episode
ends at a defined tick, never at one that depends on the wall clock:

1. **demonstration** — agent blue/1 in ``demonstrate`` mode: the scripted
   expert drives it through paper 1's training situations (Fig. 9: ball alone;
   ball + 1 rival; ball + 2 rivals; ball + 1 rival + 1 mate) for a bounded
   number of simulated seconds; cases are recorded at 4 Hz and
   majority-voted into its casebase when it stops.
2. **autonomous** — the same agent in ``learn`` mode plays episodes of the
   trained situations and of the untrained "ball behind a rival" (Fig. 11),
   learning by own experience; reached share, time to the ball and
   collisions per episode.
3. **match** — 3 v 3 on the four-legged field: blue 1–3 play with copies of
   the trained casebase and keep learning; red 1–3 are scripted experts.

It ends by itself, prints a summary table and writes a report folder:
``casebases/``, ``agents/*.json`` (each agent's statistics), ``trajectory.png``
(an episode's path like the paper's Fig. 10), ``episodes.png`` (every
autonomous episode), ``match.png`` (the paths of all robots and the ball in
the 3 v 3, from the match's recording), ``recordings/<phase>.mcap`` (each
phase recorded by ``team-runtime record``; ``--no-record`` skips them) and
``summary.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from team_runtime import messages as M
from team_runtime import security as S
from team_runtime.bus import BusConfig
from team_runtime.node import Node
from team_runtime.options import non_negative_int, positive_float, positive_int
from team_runtime.signing import load_key_file, signed

from . import outdir
from .launcher import AgentSpec, Launcher, MatchSpec, failures

TRAINED = ("p1_ball_alone", "p1_ball_rival", "p1_ball_two_rivals", "p1_ball_rival_mate")  #: paper 1 Fig. 9
UNTRAINED = ("p1_ball_behind_rival",)  #: paper 1 Fig. 11
LEARNER = ("blue", 1)
REACHED_M = 0.28  #: "ball reached": centre distance of learner and ball within Aibo half length 0.16 + ball radius 0.04 + kick reach 0.08, m
EPISODE_S = 15.0  #: simulated seconds before an episode counts as failed
FIELD_UP_S = 60.0  #: wall seconds to wait for the field server and agents
CREDENTIALS_DIR = "credentials"  #: the report folder's generated Zenoh users (mode 0600 files)
MATCH_SLACK_S = 5.0  #: simulated seconds the match's field server runs past the end of the match

#: the top-level entries a demo run writes into its report folder (replaced by the next run, nothing else is touched)
OWNED = ("casebases", "agents", "summary.json", "trajectory.png", "episodes.png", "match.png", "recordings",
         "credentials", "demonstration.match", "autonomous.match", "match.match")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="reports/demo", help="report folder (default reports/demo)")
    p.add_argument("--seed", type=non_negative_int, default=1, help="seed of every process (default 1)")
    p.add_argument("--train-s", type=positive_float, default=120.0, help="simulated seconds of demonstration (default 120)")
    p.add_argument("--episodes", type=positive_int, default=10, help="autonomous episodes (default 10)")
    p.add_argument("--match-s", type=positive_float, default=60.0, help="simulated seconds of the 3 v 3 match (default 60)")
    p.add_argument("--episode-s", type=positive_float, default=EPISODE_S, help=f"episode time limit, simulated s (default {EPISODE_S})")
    p.add_argument("--quick", action="store_true", help="a short run for the test suite")
    p.add_argument("--no-record", action="store_true", help="do not record the phases into <out>/recordings/*.mcap")
    p.add_argument("--insecure", action="store_true", help="no authentication or access control on the bus")
    p.add_argument("--no-pin-cpus", action="store_true", help="let the system place the processes (default: each on one CPU, dealt round)")


@dataclass
class Episode:
    phase: str
    scenario: str
    seed: int
    reached: bool = False
    time_s: float | None = None
    collisions: int = 0
    path: list[tuple[float, float]] = field(default_factory=list)
    ball: tuple[float, float] | None = None
    ball_path: list[tuple[float, float]] = field(default_factory=list)
    others: list[tuple[str, float, float]] = field(default_factory=list)


DRIVER_NAME = "demo"  #: this process's driver name at the field server (``--driver demo``)


class Driver:
    """This process's client node: the field's lockstep driver; watches truth and referee events.

    Every truth tick must be answered with :meth:`step`, :meth:`reset` or
    :meth:`end`: the field server waits for it (``field_server.process``).
    """

    def __init__(self, field_name: str, port: int, key_file: str | None = None, bus_config: BusConfig | None = None):
        self.signer = load_key_file(key_file) if key_file else None  #: the run's key: our answers are signed
        self.node = Node("demo", field=field_name, role="driver", ids=(DRIVER_NAME,),
                         bus_config=bus_config or BusConfig.client_of(port), install_signals=False)
        self.truth: M.Truth | None = None
        self.collisions = 0
        self.events: list[M.RefereeEvent] = []
        self.agents: set[str] = set()
        self.field_up = threading.Event()
        self._cond = threading.Condition()

    def __enter__(self) -> "Driver":
        self.node.open()
        k = self.node.keys
        # truth and referee through one subscriber: a tick's events (published before its truth) are
        # handled before the truth, so the collisions counted when a phase ends are those up to its tick
        truth_key, referee_key = k.truth(), k.referee()

        def on_field(key: str, payload: bytes) -> None:  # Zenoh thread
            if key == truth_key:
                self._on_truth(key, payload)
            elif key == referee_key:
                self._on_referee(key, payload)

        self.node.bus.subscribe(k.field_stream(), on_field)
        self.node.bus.watch_liveliness(k.all_alive(), self._on_alive)
        self._answer = signed(self.node.bus.publisher(k.driver(DRIVER_NAME), reliable=True), k.driver(DRIVER_NAME), self.signer)
        self.node.announce()  # after the subscriptions: the field waits for our answers from now on
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        """Close this process's Zenoh session (safe to call more than once)."""
        self.node.close()

    def _on_alive(self, key: str, alive: bool) -> None:
        parts = key.split("/")
        role = parts[3] if len(parts) > 3 else ""
        if role == "agent" and len(parts) >= 6:
            name = f"{parts[4]}/{parts[5]}"
            (self.agents.add if alive else self.agents.discard)(name)
        elif role == "field" and alive:
            self.field_up.set()

    def _on_truth(self, key: str, payload: bytes) -> None:
        t = self.node.decode(key, payload, M.Truth)
        if t is not None:
            with self._cond:
                self.truth = t
                self._cond.notify_all()

    def _on_referee(self, key: str, payload: bytes) -> None:
        ev = self.node.decode(key, payload, M.RefereeEvent)
        if ev is not None:
            self.events.append(ev)
            if ev.kind == "collision" and "blue/1" in ev.detail.split():
                self.collisions += 1

    def wait_ready(self, agents: int, timeout: float = FIELD_UP_S) -> None:
        deadline = time.monotonic() + timeout
        while not (self.field_up.is_set() and len(self.agents) >= agents):
            if time.monotonic() > deadline:
                raise RuntimeError(f"field server or agents did not come up within {timeout:.0f} s (agents up: {sorted(self.agents)})")
            time.sleep(0.05)

    def _send(self, tick: int, do: str, **extra: Any) -> None:
        self._answer.put(json.dumps({"tick": tick, "do": do, **extra}).encode())

    def _current(self) -> M.Truth:
        t = self.next_truth(-1, timeout=FIELD_UP_S)
        if t is None:
            raise RuntimeError("no truth from the field server: it is not waiting for this driver")
        return t

    def step(self, tick: int) -> None:
        """Let the field step tick ``tick`` (the truth of the next tick follows)."""
        self._send(tick, "step")

    def reset(self, scenario: str, seed: int) -> None:
        """Start ``scenario`` with ``seed`` at the current tick, instead of stepping it (tick 0 follows)."""
        t = self._current()
        with self._cond:
            self.truth = None  # before the answer: the new episode's tick 0 may come at once
        self._send(t.tick, "reset", scenario=scenario, seed=seed)

    def end(self) -> None:
        """End the field's run at the current tick (it is not stepped)."""
        self._send(self._current().tick, "end")

    def next_truth(self, after_tick: int, timeout: float = FIELD_UP_S) -> M.Truth | None:
        deadline = time.monotonic() + timeout
        with self._cond:
            while self.truth is None or self.truth.tick <= after_tick:
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)
            return self.truth

    def stats(self) -> dict[str, Any]:
        replies = self.node.bus.query(self.node.keys.ctl("stats"), None, timeout=5.0)
        for _, body in replies:
            try:
                return json.loads(body)
            except ValueError:
                continue
        return {}


def _robot(t: M.Truth, team: str, number: int) -> M.RobotTruth | None:
    return next((r for r in t.robots if r.team == team and r.number == number), None)


def run_episode(drv: Driver, phase: str, scenario: str, seed: int, limit_s: float) -> Episode:
    ep = Episode(phase, scenario, seed)
    c0 = drv.collisions
    drv.reset(scenario, seed)
    last = -1
    while True:
        t = drv.next_truth(last)
        if t is None:
            raise RuntimeError(f"no truth from the field server during {scenario} seed {seed}")
        last = t.tick
        me = _robot(t, *LEARNER)
        if me is None:
            continue
        ep.path.append((me.pose.x, me.pose.y))
        ep.ball_path.append((t.ball_x, t.ball_y))
        if ep.ball is None:
            ep.ball = (t.ball_x, t.ball_y)
            ep.others = [(r.team, r.pose.x, r.pose.y) for r in t.robots if (r.team, r.number) != LEARNER]
        if math.hypot(me.pose.x - t.ball_x, me.pose.y - t.ball_y) < REACHED_M:
            ep.reached, ep.time_s = True, t.sim_time
            break
        if t.sim_time >= limit_s or t.state is M.GameState.FINISHED:
            break
        drv.step(t.tick)
    ep.collisions = drv.collisions - c0
    return ep


def _phase(out: Path, name: str, field_name: str, scenario: str, seed: int, duration: float, agents: list[AgentSpec], log: Any,
           record: bool = True, pin_cpus: bool = True) -> tuple[Launcher, Driver]:
    spec = MatchSpec(field=field_name, pitch="four-legged", scenario=scenario, mode="lockstep", seed=seed, duration_s=duration,
                     port=0, agents=tuple(agents), field_extra={"driver": DRIVER_NAME}, source=out / f"{name}.match")
    rec = None
    if record:
        (out / "recordings").mkdir(parents=True, exist_ok=True)
        rec = out / "recordings" / f"{name}.mcap"
    creds = out / CREDENTIALS_DIR  # made by main unless --insecure
    launcher = Launcher(spec, log_level="WARNING", record=rec, credentials=creds if creds.is_dir() else None, pin_cpus=pin_cpus)
    launcher.start()
    drv = Driver(field_name, launcher.port, launcher.key_file, launcher.client_config(S.OPERATOR))
    try:  # a signal or an error while connecting or waiting stops what this phase started
        drv.__enter__()
        drv.wait_ready(len(agents))
    except BaseException:
        drv.__exit__()
        launcher.stop_all()
        raise
    print(f"[{name}] field server pid {launcher.procs['field server'].pid}, {len(agents)} agent process(es), router tcp/127.0.0.1:{launcher.port}", file=log, flush=True)
    return launcher, drv


def _finish(launcher: Launcher, drv: Driver, name: str) -> dict[str, Any]:
    stats = drv.stats()  # the field waits for our answer meanwhile: the statistics are of the tick we end at
    drv.end()
    launcher.procs["field server"].wait(FIELD_UP_S)  # it ends the run at once; the agents have answered every tick
    drv.__exit__()
    codes = launcher.stop_all()
    bad = failures(codes)
    if bad:
        raise RuntimeError(f"{name}: process(es) failed: {', '.join(bad)}")
    return stats


def _agent_stats(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def _draw_episode(ax: Any, ep: Episode, title: str, pitch_half: tuple[float, float], legend: bool = True) -> None:
    hx, hy = pitch_half
    ax.plot([-hx, hx, hx, -hx, -hx], [-hy, -hy, hy, hy, -hy], color="0.6", lw=1)
    xs, ys = zip(*ep.path) if ep.path else ((), ())
    ax.plot(xs, ys, color="tab:blue", lw=2, label="learner path (truth)")
    if ep.path:
        ax.plot(*ep.path[0], "o", color="tab:blue", label="start")
    if ep.ball:
        ax.plot(*ep.ball, "o", color="deeppink", ms=9, label="ball (start)")
    if len(ep.ball_path) > 1:
        bx, by = zip(*ep.ball_path)
        ax.plot(bx, by, color="deeppink", lw=1, ls="--", label="ball path")
    for team, x, y in ep.others:
        ax.plot(x, y, "s", color="tab:red" if team == "red" else "tab:cyan", ms=10, label=f"{'rival' if team == 'red' else 'mate'}")
    if legend:
        h, l = ax.get_legend_handles_labels()
        uniq = dict(zip(l, h))
        ax.legend(uniq.values(), uniq.keys(), loc="upper left", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9 if not legend else None)


def plot_episode(ep: Episode, path: Path, title: str, pitch_half: tuple[float, float] = (2.7, 2.0)) -> None:
    from .experiments.common import pyplot, save_figure

    fig, ax = pyplot().subplots(figsize=(6.4, 4.8))
    _draw_episode(ax, ep, title, pitch_half)
    save_figure(fig, path)


def plot_episodes(eps: list[Episode], path: Path, pitch_half: tuple[float, float] = (2.7, 2.0)) -> None:
    """Every autonomous episode, one panel each."""
    from .experiments.common import pyplot, save_figure

    cols = min(len(eps), 4)
    rows = math.ceil(len(eps) / cols)
    fig, axes = pyplot().subplots(rows, cols, figsize=(3.6 * cols, 2.9 * rows), squeeze=False)
    for i, ax in enumerate(axes.flat):
        if i >= len(eps):
            ax.axis("off")
            continue
        e = eps[i]
        _draw_episode(ax, e, f"{i + 1}: {e.scenario} ({'%.1f s' % e.time_s if e.reached else 'not reached'})", pitch_half, legend=i == 0)
    save_figure(fig, path)


def plot_match(truths: list[M.Truth], path: Path, title: str, pitch_half: tuple[float, float] = (2.7, 2.0)) -> None:
    """Paths of every robot (team colours) and the ball over a whole match, from its truth messages."""
    from .experiments.common import pyplot, save_figure

    fig, ax = pyplot().subplots(figsize=(7.2, 5.4))
    hx, hy = pitch_half
    ax.plot([-hx, hx, hx, -hx, -hx], [-hy, -hy, hy, hy, -hy], color="0.6", lw=1)
    ax.plot([0, 0], [-hy, hy], color="0.8", lw=1)
    paths: dict[tuple[str, int], list[tuple[float, float]]] = {}
    for t in truths:
        for r in t.robots:
            paths.setdefault((r.team, r.number), []).append((r.pose.x, r.pose.y))
    shades = {"blue": ("tab:blue", "royalblue", "navy"), "red": ("tab:red", "salmon", "darkred")}
    for (team, n), pts in sorted(paths.items()):
        c = shades.get(team, ("0.4",) * 3)[(n - 1) % 3]
        xs, ys = zip(*pts)
        ax.plot(xs, ys, color=c, lw=1.2, label=f"{team} {n}")
        ax.plot(xs[-1], ys[-1], "s", color=c, ms=7)
    if truths:
        ax.plot([t.ball_x for t in truths], [t.ball_y for t in truths], color="deeppink", lw=1, ls="--", label="ball")
        ax.plot(truths[-1].ball_x, truths[-1].ball_y, "o", color="deeppink", ms=8)
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    save_figure(fig, path)


def _match_truths(rec_path: Path, seen: list[M.Truth]) -> list[M.Truth]:
    """The match's truths: from its recording when there is one (every tick), else those the driver saw."""
    if rec_path.is_file():
        from .recording import Recording, RecordingError

        try:
            return [t for _, t in Recording(rec_path).truths()]
        except RecordingError as exc:
            print(f"team-runtime demo: {exc}; the match picture uses the truths seen live", file=sys.stderr)
    return seen


def main(args: argparse.Namespace) -> int:
    if args.quick:
        args.train_s, args.episodes, args.match_s, args.episode_s = min(args.train_s, 30.0), min(args.episodes, 3), min(args.match_s, 10.0), min(args.episode_s, 10.0)
    out = outdir.prepare(args.out, "demo", OWNED)
    (out / "casebases").mkdir()
    (out / "agents").mkdir()
    if not args.insecure:
        S.generate_credentials(out / CREDENTIALS_DIR)
    log = sys.stdout
    t_start = time.monotonic()
    cb1 = out / "casebases" / "blue-1.sqlite"
    print(f"demo: seed {args.seed}; report folder {out}", flush=True)

    # ---- phase 1: demonstration
    agent = AgentSpec("blue", 1, "aibo-ers7", str(cb1), "demonstrate", {"stats_out": str(out / "agents" / "demonstrate-blue-1.json")})
    launcher, drv = _phase(out, "demonstration", "demo-train", TRAINED[0], args.seed, 1e6, [agent], log, not args.no_record,
                           not args.no_pin_cpus)
    train_eps: list[Episode] = []
    sim_s = 0.0
    try:
        k = 0
        while sim_s < args.train_s:
            sc = TRAINED[k % len(TRAINED)]
            ep = run_episode(drv, "demonstration", sc, args.seed * 1000 + k, min(args.episode_s, args.train_s - sim_s + 1e-9))
            sim_s += ep.time_s if ep.reached else min(args.episode_s, args.train_s - sim_s)
            train_eps.append(ep)
            k += 1
            print(f"[demonstration] episode {k:2d} {sc:<22} {'reached in %5.1f s' % ep.time_s if ep.reached else 'not reached':<18} "
                  f"({sim_s:5.1f}/{args.train_s:.0f} simulated s)", flush=True)
        field_stats_train = _finish(launcher, drv, "demonstration")
    except BaseException:
        drv.close()
        launcher.stop_all()
        raise
    demo_stats = _agent_stats(out / "agents" / "demonstrate-blue-1.json")
    recorded = demo_stats.get("brain", {}).get("recorded", 0)
    after_vote = demo_stats.get("brain", {}).get("casebase_sizes", {}).get("seek_ball")
    print(f"[demonstration] recorded {recorded} cases at 4 Hz; {after_vote} after discretization and majority vote", flush=True)

    # ---- phase 2: autonomous episodes with learning by own experience
    agent = AgentSpec("blue", 1, "aibo-ers7", str(cb1), "learn", {"stats_out": str(out / "agents" / "learn-blue-1.json")})
    launcher, drv = _phase(out, "autonomous", "demo-play", TRAINED[0], args.seed + 1, 1e6, [agent], log, not args.no_record,
                           not args.no_pin_cpus)
    play_eps: list[Episode] = []
    try:
        scen = TRAINED + UNTRAINED
        for k in range(args.episodes):
            sc = scen[k % len(scen)]
            ep = run_episode(drv, "autonomous", sc, args.seed * 1000 + 500 + k, args.episode_s)
            play_eps.append(ep)
            print(f"[autonomous]    episode {k + 1:2d} {sc:<22} {'reached in %5.1f s' % ep.time_s if ep.reached else 'not reached':<18} "
                  f"collisions {ep.collisions}", flush=True)
        field_stats_play = _finish(launcher, drv, "autonomous")
    except BaseException:
        drv.close()
        launcher.stop_all()
        raise
    learn_stats = _agent_stats(out / "agents" / "learn-blue-1.json")

    # ---- phase 3: 3 v 3 match
    agents = []
    for n in (1, 2, 3):
        cb = out / "casebases" / f"blue-{n}.sqlite"
        if n != 1:
            shutil.copyfile(cb1, cb)
        agents.append(AgentSpec("blue", n, "aibo-ers7", str(cb), "learn", {"stats_out": str(out / "agents" / f"match-blue-{n}.json")}))
    for n in (1, 2, 3):
        agents.append(AgentSpec("red", n, "aibo-ers7", None, "expert", {"stats_out": str(out / "agents" / f"match-red-{n}.json")}))
    # the field server runs a little longer than the match so that its statistics can still be asked
    launcher, drv = _phase(out, "match", "demo-match", "match_3v3", args.seed + 2, args.match_s + MATCH_SLACK_S, agents, log, not args.no_record,
                           not args.no_pin_cpus)
    try:
        last, t = -1, None
        next_report = 10.0
        seen: list[M.Truth] = []
        while True:
            nt = drv.next_truth(last, timeout=15.0)
            if nt is None:
                break  # the field server ended the match
            t, last = nt, nt.tick
            seen.append(t)
            if t.sim_time >= next_report:
                print(f"[match]         {t.sim_time:5.1f}/{args.match_s:.0f} simulated s, score blue {t.score_blue} : {t.score_red} red", flush=True)
                next_report += 10.0
            if t.sim_time >= args.match_s - 1e-6 or t.state is M.GameState.FINISHED:
                break
            drv.step(t.tick)
        match_collisions = sum(1 for e in drv.events if e.kind == "collision")
        field_stats_match = _finish(launcher, drv, "match")
    except BaseException:
        drv.close()
        launcher.stop_all()
        raise
    score = (t.score_blue, t.score_red) if t is not None else (0, 0)
    match_stats = {f"{tm}-{n}": _agent_stats(out / "agents" / f"match-{tm}-{n}.json") for tm in ("blue", "red") for n in (1, 2, 3)}

    # ---- report
    reached = [e for e in play_eps if e.reached]
    retained = sum(learn_stats.get("brain", {}).get("retained_own_experience", {}).values())
    forgotten = sum(learn_stats.get("brain", {}).get("forgotten_own_experience", {}).values())
    retained_match = sum(sum(s.get("brain", {}).get("retained_own_experience", {}).values()) for s in match_stats.values())
    rtt = field_stats_play.get("command_rtt_ms", {}) or {}
    summary = {
        "seed": args.seed,
        "wall_s": round(time.monotonic() - t_start, 1),
        "demonstration": {"episodes": len(train_eps), "simulated_s": round(sim_s, 1), "cases_recorded": recorded, "cases_after_vote": after_vote},
        "autonomous": {
            "episodes": len(play_eps),
            "reached": len(reached),
            "reached_share": len(reached) / len(play_eps) if play_eps else None,
            "mean_time_s": (sum(e.time_s for e in reached) / len(reached)) if reached else None,
            "collisions": sum(e.collisions for e in play_eps),
            "cases_retained_own_experience": retained,
            "cases_forgotten_own_experience": forgotten,  # by credit assignment, after being retained
            "per_episode": [{"scenario": e.scenario, "seed": e.seed, "reached": e.reached, "time_s": e.time_s, "collisions": e.collisions} for e in play_eps],
        },
        "match": {"simulated_s": args.match_s, "score_blue": score[0], "score_red": score[1], "collisions": match_collisions,
                  "cases_retained_own_experience": retained_match},
        "latency": {
            "hierarchy_step_ms_p50": learn_stats.get("brain", {}).get("hierarchy_ms_p50"),
            "hierarchy_step_ms_p99": learn_stats.get("brain", {}).get("hierarchy_ms_p99"),
            "retrieval_ms_p50": learn_stats.get("brain", {}).get("retrieval_ms_p50"),
            "retrieval_ms_p99": learn_stats.get("brain", {}).get("retrieval_ms_p99"),
            "command_rtt_ms_p50": rtt.get("p50"),
            "command_rtt_ms_p99": rtt.get("p99"),
        },
        "field_stats": {"demonstration": field_stats_train, "autonomous": field_stats_play, "match": field_stats_match},
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    best = next((e for e in play_eps if e.reached and e.others), reached[0] if reached else (play_eps[0] if play_eps else None))
    if best is not None:
        plot_episode(best, out / "trajectory.png", f"autonomous episode: {best.scenario} (seed {best.seed})"
                     + (f", reached in {best.time_s:.1f} s" if best.reached else ", not reached"))
    if play_eps:
        plot_episodes(play_eps, out / "episodes.png")
    truths = [x for x in _match_truths(out / "recordings" / "match.mcap", seen) if x.sim_time <= args.match_s + 1e-6]
    plot_match(truths, out / "match.png", f"3 v 3 match, {args.match_s:.0f} simulated s: blue {score[0]} : {score[1]} red")
    _print_summary(summary)
    print(f"demo: report written to {out}/ (summary.json, trajectory.png, episodes.png, match.png, "
          + ("recordings/, " if not args.no_record else "") + "casebases/, agents/)")
    return 0


def _fmt(v: Any, unit: str = "", digits: int = 2) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{digits}f}{unit}"
    return f"{v}{unit}"


def _print_summary(s: dict[str, Any]) -> None:
    d, a, m, lat = s["demonstration"], s["autonomous"], s["match"], s["latency"]
    rows = [
        ("cases recorded by demonstration (4 Hz)", _fmt(d["cases_recorded"])),
        ("cases after discretization + majority vote", _fmt(d["cases_after_vote"])),
        ("cases retained by own experience (autonomous)",
         f"{_fmt(a['cases_retained_own_experience'])}, {_fmt(a.get('cases_forgotten_own_experience'))} forgotten again"),
        ("cases retained by own experience (match, blue)", _fmt(m["cases_retained_own_experience"])),
        ("ball reached (autonomous episodes)", f"{a['reached']}/{a['episodes']} ({_fmt(100 * a['reached_share'] if a['reached_share'] is not None else None, ' %', 0)})"),
        ("mean time to the ball", _fmt(a["mean_time_s"], " s", 1)),
        ("collisions (autonomous episodes)", _fmt(a["collisions"])),
        ("collisions (match, all robots)", _fmt(m["collisions"])),
        (f"goals in the {m['simulated_s']:.0f} s 3 v 3 match (blue : red)", f"{m['score_blue']} : {m['score_red']}"),
        ("hierarchy step (3 retrievals + 1) p50 / p99", f"{_fmt(lat['hierarchy_step_ms_p50'], ' ms', 3)} / {_fmt(lat['hierarchy_step_ms_p99'], ' ms', 3)}"),
        ("seek-ball retrieval p50 / p99", f"{_fmt(lat['retrieval_ms_p50'], ' ms', 3)} / {_fmt(lat['retrieval_ms_p99'], ' ms', 3)}"),
        ("perception -> command round trip p50 / p99", f"{_fmt(lat['command_rtt_ms_p50'], ' ms', 2)} / {_fmt(lat['command_rtt_ms_p99'], ' ms', 2)}"),
        ("wall time", _fmt(s["wall_s"], " s", 0)),
    ]
    w = max(len(r[0]) for r in rows)
    print("\n" + "summary".center(w + 20, "-"))
    for k, v in rows:
        print(f"  {k:<{w}}  {v}")
    print("-" * (w + 20))
