"""Whole-match benchmark: 3 v 3 Aibos with real CBR agent processes over Zenoh.

docs/design.md "Targets": the whole match over Zenoh, 3 v 3, real CBR agents, in
lockstep at >= 10 x real time on 2 cores; in realtime mode the perception →
command round trip at the field server p50 <= 2 ms, p99 <= 10 ms.

Phases, all in one run (real processes started by :class:`team_runtime.apps.launcher.Launcher`,
each ended by its own pid):

0. a seek-ball casebase trained in-process by demonstration (the scripted
   expert in a few Fig. 9 situations, :mod:`team_runtime.apps.experiments.common`),
   copied for every agent;
1. **baseline**: the field server alone (no agents) in lockstep on the 3 v 3
   match: simulated seconds per wall second of the field server with its
   Zenoh publishing and nobody to wait for;
2. **lockstep**: the field server and six agent processes (``play`` mode:
   tracker, world model, the CBR hierarchy of three reactive modules and the
   play module; casebase read-only); the same ratio, and its ratio to the
   baseline;
3. **realtime**: the same processes with the field on the wall clock; the
   round trip from a perception to the command answering it, as the field
   server's stats report it (``command_rtt_ms``) or, when the field server
   does not report it, measured by a client that subscribes to every
   perception and command (arrival of perception tick k → arrival of the
   command for tick k, both at that client, on the same host);
4. **profile** of one tick: in-process timings of the field simulation, the
   codec and the ball tracker, plus the agents' own step, hierarchy and
   retrieval times from their ``--stats-out`` files.

Simulated time is measured from the ``rc/<field>/clock`` messages seen by a
client (after a warm-up), not from process start-up.  Prints a table and
one JSON line last.  Run: ``.venv/bin/python bench/match.py`` (about 3
minutes; ``--quick`` for a short smoke run).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

SEED = 20170213  #: one seed for the whole run (paper 1's online date)
SCENARIO = Path(__file__).resolve().parent.parent / "team_runtime" / "apps" / "experiments" / "scenarios" / "match_3v3_playing.toml"
FRAME_HZ = 30.0  #: control ticks per simulated second (Aibo camera, team_runtime/config/robots/aibo-ers7.toml)
TARGET_X_REALTIME = 10.0  #: docs/design.md "Targets": whole match over Zenoh, 3 v 3, lockstep
TARGET_RTT_P50_MS, TARGET_RTT_P99_MS = 2.0, 10.0  #: docs/design.md "Targets": perception -> command at the field server, realtime
WARMUP_SIM_S = 1.0  #: simulated seconds ignored at the start of each phase (connections, caches)
UP_TIMEOUT_S = 90.0  #: wall seconds for the processes to come up
TRAIN_SITUATIONS = [["p1_ball_alone", 3], ["p1_ball_rival", 5], ["p1_ball_two_rivals", 2], ["p1_ball_rival_mate", 2]]
ROBOTS = [(t, n) for t in ("blue", "red") for n in (1, 2, 3)]


def pct(values: list[float], q: float) -> float | None:
    """Nearest-rank percentile (team_runtime.latency), None when there are no samples."""
    from team_runtime.latency import percentile

    return percentile(sorted(values), q) if values else None


class Probe:
    """A client node: clock arrivals (lockstep speed), optional perception/command arrivals (round trip), stats."""

    def __init__(self, field: str, port: int, round_trip: bool = False):
        from team_runtime.bus import BusConfig
        from team_runtime.node import Node

        self.node = Node("bench", field=field, role="bench", bus_config=BusConfig.client_of(port), install_signals=False)
        self.round_trip = round_trip
        self.clock: list[tuple[float, float, int]] = []  #: (monotonic s, sim_time s, tick)
        self.perc: dict[tuple[str, int, int], float] = {}
        self.rtt_ms: list[float] = []
        self.agents: set[str] = set()
        self.field_up = threading.Event()
        self._lock = threading.Lock()

    def __enter__(self) -> "Probe":
        from team_runtime import messages as M

        self.M = M
        self.node.open()
        k = self.node.keys
        self.node.bus.subscribe(k.clock(), self._on_clock)
        self.node.bus.watch_liveliness(k.all_alive(), self._on_alive)
        if self.round_trip:
            self.node.bus.subscribe(k.all_perceptions(), self._on_perception)
            self.node.bus.subscribe(k.all_commands(), self._on_command)
        return self

    def __exit__(self, *exc: Any) -> None:
        self.node.close()

    def _on_alive(self, key: str, alive: bool) -> None:
        parts = key.split("/")
        if len(parts) > 3 and parts[3] == "field" and alive:
            self.field_up.set()
        elif len(parts) >= 6 and parts[3] == "agent":
            (self.agents.add if alive else self.agents.discard)(f"{parts[4]}/{parts[5]}")

    def _on_clock(self, key: str, payload: bytes) -> None:
        c = self.node.decode(key, payload, self.M.Clock)
        if c is not None:
            with self._lock:
                self.clock.append((time.monotonic(), c.sim_time, c.tick))

    def _on_perception(self, key: str, payload: bytes) -> None:
        t = time.monotonic()
        p = self.node.decode(key, payload, self.M.Perception)
        if p is not None:
            with self._lock:
                self.perc[(p.team, p.number, p.tick)] = t

    def _on_command(self, key: str, payload: bytes) -> None:
        t = time.monotonic()
        c = self.node.decode(key, payload, self.M.Command)
        if c is not None:
            with self._lock:
                t0 = self.perc.pop((c.team, c.number, c.tick), None)
                if t0 is not None:
                    self.rtt_ms.append(1e3 * (t - t0))
                if len(self.perc) > 10_000:  # perceptions nobody answered (skipped stale ones)
                    self.perc.clear()

    def wait_up(self, agents: int) -> None:
        deadline = time.monotonic() + UP_TIMEOUT_S
        while not (self.field_up.is_set() and len(self.agents) >= agents):
            if time.monotonic() > deadline:
                raise RuntimeError(f"field server or agents not up in {UP_TIMEOUT_S:.0f} s (agents: {sorted(self.agents)})")
            time.sleep(0.05)

    def sim_time(self) -> float:
        with self._lock:
            return self.clock[-1][1] if self.clock else 0.0

    def speed(self, warmup: float = WARMUP_SIM_S) -> dict[str, float | None]:
        """Simulated s per wall s between the first clock after ``warmup`` and the last one."""
        with self._lock:
            pts = [c for c in self.clock if c[1] >= warmup]
        if len(pts) < 2 or pts[-1][0] <= pts[0][0]:
            return {"x_realtime": None, "ticks": len(pts), "wall_s": None, "tick_ms": None}
        wall = pts[-1][0] - pts[0][0]
        sim = pts[-1][1] - pts[0][1]
        ticks = pts[-1][2] - pts[0][2]
        return {"x_realtime": sim / wall, "ticks": ticks, "wall_s": wall, "tick_ms": 1e3 * wall / ticks if ticks else None}

    def stats(self) -> dict[str, Any]:
        for _ in range(3):
            for _, body in self.node.bus.query(self.node.keys.ctl("stats"), None, timeout=5.0):
                try:
                    return json.loads(body)
                except ValueError:
                    continue
            time.sleep(0.2)
        return {}


def run_phase(name: str, mode: str, agents, sim_s: float | None, wall_s: float | None, seed: int, round_trip: bool = False,
              log=print) -> dict[str, Any]:
    from team_runtime.apps.launcher import Launcher, MatchSpec, failures

    field = f"bench-{name}"
    extra: dict[str, Any] = {} if agents else {"wait_agents": 0}
    spec = MatchSpec(field=field, pitch="four-legged", scenario=str(SCENARIO), mode=mode, seed=seed, duration_s=1e6, port=0,
                     agents=tuple(agents), field_extra=extra, source=Path(tempfile.gettempdir()) / f"{field}.match")
    launcher = Launcher(spec, log_level="WARNING")
    launcher.start()
    try:
        with Probe(field, launcher.port, round_trip) as probe:
            probe.wait_up(len(agents))
            t_up = time.monotonic()
            log(f"[{name}] {mode}: field server + {len(agents)} agent process(es) up")
            next_log = t_up + 10.0
            while True:
                now = time.monotonic()
                if sim_s is not None and probe.sim_time() >= sim_s:
                    break
                if wall_s is not None and now - t_up >= wall_s:
                    break
                if now - t_up > 600:
                    raise RuntimeError(f"{name}: no progress (simulated {probe.sim_time():.1f} s)")
                for pname, p in launcher.procs.items():
                    if p.poll() is not None:
                        raise RuntimeError(f"{name}: {pname} ended early (exit {p.returncode})")
                if now >= next_log:
                    log(f"[{name}] {probe.sim_time():6.1f} simulated s after {now - t_up:5.1f} wall s")
                    next_log += 10.0
                time.sleep(0.05)
            field_stats = probe.stats()
            speed = probe.speed()
            rtt = list(probe.rtt_ms)
    finally:
        codes = launcher.stop_all()
    bad = failures(codes)
    if bad:
        raise RuntimeError(f"{name}: process(es) failed: {', '.join(bad)}")
    out = {"speed": speed, "field_stats": field_stats}
    if round_trip:
        out["probe_rtt_ms"] = {"p50": pct(rtt, 50), "p99": pct(rtt, 99), "count": len(rtt)}
    return out


def train(folder: Path, seed: int, log) -> Path:
    """A small seek-ball casebase by demonstration, in-process (experiments' helpers)."""
    import numpy as np

    from team_runtime.apps.experiments.common import Progress, make_sim, train_by_demonstration, training_starts

    db = folder / "seed.sqlite"
    rng = np.random.default_rng(seed)
    sim = make_sim("p1_ball_rival", 0)
    learner = ("blue", 1)
    starts, _ = training_starts(sim, TRAIN_SITUATIONS, rng, learner, 0.35)
    tr = train_by_demonstration(db, sim, starts, 1, rng, learner=learner, reach_m=0.28, max_s=15.0, progress=Progress("train", sys.stdout))
    log(f"[train] casebase: {tr.recorded} demonstrated cases -> {tr.after_vote} after the vote")
    return db


def profile_in_process(ticks: int) -> dict[str, float]:
    """ms per tick of the field simulation, the codec (both sides) and the ball tracker (six robots)."""
    from field_server.sim import FieldSimulation
    from robot_agent.tracking import BallTracker
    from team_runtime import codec
    from team_runtime.messages import Command, ObjectKind, Perception
    from team_runtime.specs import load_pitch, load_robot

    sim = FieldSimulation(scenario=str(SCENARIO), seed=SEED)
    robot, pitch = load_robot("aibo-ers7"), load_pitch("four-legged")
    trackers = {rid: BallTracker.for_robot(robot, ball_radius=pitch.ball_radius) for rid in sim.ids}
    clock = time.perf_counter
    t_sim = t_enc = t_dec = t_trk = 0.0
    for k in range(ticks):
        a = clock()
        perc = sim.perceptions()
        truth = sim.truth()
        b = clock()
        blobs = [codec.encode(sim.clock())] + [codec.encode(p) for p in perc.values()] + [codec.encode(truth)]
        c = clock()
        got = [codec.decode(x, expect=Perception) for x in blobs[1:-1]]
        cmds = {(p.team, p.number): Command(p.tick, p.team, p.number, 0.15, 0.0, 0.3 * (1 if p.number % 2 else -1), 0.0, 0.3) for p in got}
        cmd_blobs = [codec.encode(cm) for cm in cmds.values()]
        back = {(x.team, x.number): x for x in (codec.decode(bb, expect=Command) for bb in cmd_blobs)}
        d = clock()
        for p in got:
            tr = trackers[(p.team, p.number)]
            balls = [o for o in p.objects if o.kind is ObjectKind.BALL]
            obs = None
            if balls:
                o = max(balls, key=lambda x: x.area)
                try:
                    obs = tr.observe(o.u, o.v, p.head_pan, p.head_nod)
                except Exception:
                    obs = None
            tr.advance(1.0 / FRAME_HZ, (p.odom_dx, p.odom_dy, p.odom_dtheta), obs)
        e = clock()
        sim.step(back)
        f = clock()
        t_sim += (b - a) + (f - e)
        t_enc += (c - b)
        t_dec += (d - c)
        t_trk += (e - d)
    n = float(ticks)
    return {"field_sim_ms": 1e3 * t_sim / n, "codec_field_and_agents_ms": 1e3 * (t_enc + t_dec) / n, "tracker_6_robots_ms": 1e3 * t_trk / n}


def agent_stats(folder: Path, phase: str) -> dict[str, Any]:
    out = {}
    for t, n in ROBOTS:
        p = folder / f"{phase}-{t}-{n}.json"
        try:
            out[f"{t}/{n}"] = json.loads(p.read_text())
        except (OSError, ValueError):
            out[f"{t}/{n}"] = {}
    return out


def mean_of(stats: dict[str, Any], *path: str) -> float | None:
    vals = []
    for s in stats.values():
        v: Any = s
        for k in path:
            v = v.get(k) if isinstance(v, dict) else None
        if isinstance(v, (int, float)):
            vals.append(float(v))
    return statistics.mean(vals) if vals else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lockstep-s", type=float, default=60.0, help="simulated seconds of the lockstep 3 v 3 match (default 60)")
    ap.add_argument("--baseline-s", type=float, default=180.0, help="simulated seconds of the field server alone (default 180)")
    ap.add_argument("--realtime-s", type=float, default=15.0, help="wall seconds of the realtime 3 v 3 match (default 15)")
    ap.add_argument("--profile-ticks", type=int, default=600, help="ticks of the in-process profile (default 600)")
    ap.add_argument("--quick", action="store_true", help="a short smoke run")
    ap.add_argument("--keep", default=None, help="keep the casebases and agent statistics in this folder")
    args = ap.parse_args(argv)
    if args.quick:
        args.lockstep_s, args.baseline_s, args.realtime_s, args.profile_ticks = 5.0, 5.0, 4.0, 60
    t_start = time.monotonic()
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench-match-"))
    folder.mkdir(parents=True, exist_ok=True)
    print(f"# 3 v 3 match benchmark over Zenoh; seed {SEED}; {os.cpu_count()} CPUs, load average {load0:.2f} at start; files in {folder}")
    from team_runtime.apps.launcher import AgentSpec

    seed_db = train(folder, SEED, print)

    def agents(phase: str) -> list:
        out = []
        for t, n in ROBOTS:
            cb = folder / f"{phase}-{t}-{n}.sqlite"
            shutil.copyfile(seed_db, cb)
            out.append(AgentSpec(t, n, "aibo-ers7", str(cb), "play", {"stats_out": str(folder / f"{phase}-{t}-{n}.json")}))
        return out

    base = run_phase("baseline", "lockstep", [], args.baseline_s, None, SEED)
    print(f"[baseline] field server alone: {base['speed']['x_realtime']:.1f} x real time", flush=True)
    lock = run_phase("lockstep", "lockstep", agents("lockstep"), args.lockstep_s, None, SEED)
    print(f"[lockstep] 3 v 3 with six agents: {lock['speed']['x_realtime']:.1f} x real time", flush=True)
    real = run_phase("realtime", "realtime", agents("realtime"), None, args.realtime_s, SEED, round_trip=True)
    prof = profile_in_process(args.profile_ticks)
    st_lock = agent_stats(folder, "lockstep")
    st_real = agent_stats(folder, "realtime")

    field_rtt = real["field_stats"].get("command_rtt_ms")
    if isinstance(field_rtt, dict) and field_rtt.get("count"):
        rtt, rtt_source = field_rtt, "field server stats (command_rtt_ms)"
    else:
        rtt, rtt_source = real["probe_rtt_ms"], "client probe on the same host (the field server reports no command_rtt_ms)"
    x_base, x_lock = base["speed"]["x_realtime"], lock["speed"]["x_realtime"]
    tick_ms = lock["speed"]["tick_ms"]
    step = mean_of(st_lock, "step_ms_p50")
    hier = mean_of(st_lock, "brain", "hierarchy_ms_p50")
    retr = mean_of(st_lock, "brain", "retrieval_ms_p50")
    cores = os.cpu_count() or 1
    agents_ms = 6 * step if step is not None else None
    field_ms = prof["field_sim_ms"]
    codec_ms = prof["codec_field_and_agents_ms"]
    attributed = field_ms + codec_ms + (agents_ms or 0.0) / min(cores, 6)
    profile = [
        ("field simulation (physics, cameras, referee)", field_ms, "in-process, this run"),
        ("codec: encode clock, 6 perceptions, truth; decode 6 perceptions; 6 commands both ways", codec_ms, "in-process"),
        ("agents: brain step, 6 robots (sum of p50)", agents_ms, "agents' --stats-out"),
        ("  of which CBR hierarchy (3 reactive + play module)", 6 * hier if hier is not None else None, "agents' stats"),
        ("  of which seek-ball retrieval", 6 * retr if retr is not None else None, "agents' stats"),
        ("  of which ball tracker (EKF)", prof["tracker_6_robots_ms"], "in-process"),
        (f"Zenoh transport, scheduling, waiting (remainder: tick - field - codec - agents / {min(cores, 6)} cores)",
         (tick_ms - attributed) if tick_ms is not None else None, "estimate"),
    ]
    print()
    print(f"{'lockstep tick (wall), 3 v 3 with six agents':<100} {tick_ms:8.2f} ms" if tick_ms else "lockstep tick: n/a")
    for name, ms, src in profile:
        print(f"  {name:<98} {ms:8.3f} ms  ({src})" if ms is not None else f"  {name:<98}      n/a")
    targets = {
        "lockstep_x_realtime_ge_10": bool(x_lock is not None and x_lock >= TARGET_X_REALTIME),
        "rtt_p50_le_2ms": bool(rtt.get("p50") is not None and rtt["p50"] <= TARGET_RTT_P50_MS),
        "rtt_p99_le_10ms": bool(rtt.get("p99") is not None and rtt["p99"] <= TARGET_RTT_P99_MS),
    }
    misses = sum((lock["field_stats"].get("misses") or {}).values())
    print()
    print(f"field server alone, lockstep         : {x_base:8.1f} x real time (baseline)")
    print(f"3 v 3, six CBR agents, lockstep      : {x_lock:8.1f} x real time = {x_lock / x_base:.2f} of the baseline "
          f"(target >= {TARGET_X_REALTIME:.0f} x: {'met' if targets['lockstep_x_realtime_ge_10'] else 'MISSED'}); {misses} deadline misses")
    print(f"realtime, perception -> command      : p50 {rtt.get('p50') or float('nan'):.2f} ms, p99 {rtt.get('p99') or float('nan'):.2f} ms "
          f"over {rtt.get('count')} commands ({rtt_source}); targets p50 <= 2 ms: "
          f"{'met' if targets['rtt_p50_le_2ms'] else 'MISSED'}, p99 <= 10 ms: {'met' if targets['rtt_p99_le_10ms'] else 'MISSED'}")
    print(f"realtime field: {real['field_stats'].get('x_realtime', float('nan')):.2f} x real time, "
          f"agents skipped {sum(s.get('skipped_stale', 0) for s in st_real.values())} stale perceptions")
    total = time.monotonic() - t_start
    print(f"total {total:.0f} s")
    result = {
        "bench": "match",
        "seed": SEED,
        "scenario": str(SCENARIO),
        "cpus": os.cpu_count(),
        "load_average_start": load0,
        "baseline_field_alone_x_realtime": x_base,
        "lockstep_3v3_x_realtime": x_lock,
        "lockstep_over_baseline": (x_lock / x_base) if x_base and x_lock else None,
        "lockstep_tick_ms": tick_ms,
        "lockstep_deadline_misses": misses,
        "realtime_rtt_ms": rtt,
        "realtime_rtt_source": rtt_source,
        "realtime_probe_rtt_ms": real["probe_rtt_ms"],
        "agent_step_ms_p50": step,
        "agent_step_ms_p99": mean_of(st_lock, "step_ms_p99"),
        "hierarchy_ms_p50": hier,
        "retrieval_ms_p50": retr,
        "profile_ms_per_tick": {name: ms for name, ms, _ in profile},
        "in_process": prof,
        "targets": targets,
        "phases": {"baseline": base["speed"], "lockstep": lock["speed"], "realtime": real["speed"]},
        "total_s": round(total, 1),
        "files": str(folder),
    }
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)
    print(json.dumps(result, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
