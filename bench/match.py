"""Whole-match benchmark: teams of Aibos with real CBR agent processes over Zenoh.

Issue 12 / docs/design.md "Targets", all measured in one run
(ratios against baselines of the same run): agent brain step p50 <= 0.4 ms and
p99 <= 1.5 ms in the 3 v 3; 3 v 3 lockstep >= 10 x real time and >= 0.4 of the
field-server-alone baseline; 5 v 5 lockstep >= 4 x real time; realtime
perception -> command round trip at the field server p50 <= 2 ms, p99 <= 10 ms
(3 v 3) with 0 stale perceptions skipped.  Each target is printed as met /
MISSED with its figure.  The brain step is reported twice: in wall time (the
target's figure) and in the agent thread's CPU time (``thread_time``), which
leaves out the time the step waited for one of the cores that the field
server, the router and the other agents share.

Phases (real processes started by :class:`team_runtime.apps.launcher.Launcher`,
each ended by its own pid; every message signed with the run's HMAC key):

0. a seek-ball casebase trained in-process by demonstration (the scripted
   expert in a few Fig. 9 situations, :mod:`team_runtime.apps.experiments.common`),
   copied for every agent;
1. **baseline**: the field server alone (no agents) in lockstep on the 3 v 3
   match: simulated seconds per wall second with its Zenoh publishing and
   nobody to wait for;
2. **lockstep**: the field server and six agent processes (``play`` mode:
   tracker, world model, the CBR hierarchy of three reactive modules and the
   play module; casebase read-only); its speed and its ratio to the baseline;
   then two floors of the same lockstep 3 v 3 (``bench/support/floor_agent.py``):
   six **echo** agents that answer every perception at once (transport and
   scheduling alone) and six agent **shells**, the real agent process around
   a brain that does nothing (decoding, lockstep delivery, team worlds);
3. **secured**: the same lockstep 3 v 3 with authentication and access
   control on (generated users, the launcher's default); every other phase
   runs without them (``--insecure``), as a speed measurement;
4. **realtime**: the 3 v 3 on the wall clock (per-robot camera phases); the
   round trip from a perception to the command answering it as the field
   server's stats report it (``command_rtt_ms``), and as a client subscribed
   to every perception and command sees it;
5. **5 v 5**: ten Aibos with the same CBR agents on the SPL pitch
   (:data:`PITCH_5V5`), in lockstep, next to the field server alone on it;
6. **scaling**: lockstep speed and realtime round trip against the number of
   agents (:data:`SCALING_AGENTS`, four-legged pitch; the 6-agent row is
   phases 2 and 4), printed as a table and drawn into ``<out>/scaling.png``;
7. **profile** of one tick: in-process timings of the field simulation, the
   codec and the ball tracker, plus the agents' own step, hierarchy and
   retrieval times and per-part brain costs (``brain.parts_ms``, "n/a"
   when the agents do not report it) from their ``--stats-out`` files, and a
   cProfile of the brain step in-process (:func:`brain_profile`).

Simulated time is measured from the ``rc/<field>/clock`` messages seen by a
client (after a warm-up), not from process start-up.  Prints tables and one
JSON line last (also written to ``<out>/result.json``).  Run:
``.venv/bin/python bench/match.py`` (several minutes; ``--quick`` for a short
smoke run with a reduced scaling set).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # this checkout's packages, not an installed copy
SEED = 20170213  #: one seed for the whole run (paper 1's online date)
SCENARIO = ROOT / "team_runtime" / "apps" / "experiments" / "scenarios" / "match_3v3_playing.toml"
MODEL = "aibo-ers7"  #: every agent's robot (the CBR brain; team_runtime/config/robots/aibo-ers7.toml)
PITCH = "four-legged"  #: the 3 v 3 and the scaling series
PITCH_5V5 = "spl"  #: the 5 v 5 phase: SPL pitch (team size 5), Aibos with the same CBR agents as the 3 v 3
FRAME_HZ = 30.0  #: control ticks per simulated second (Aibo camera, team_runtime/config/robots/aibo-ers7.toml)
SCALING_AGENTS = (2, 4, 6, 8, 10)  #: issue 12: x real time and round trip against the number of agents
SCALING_AGENTS_QUICK = (2, 6)  #: --quick: one extra count besides the 3 v 3 phases
# issue 12 "Targets" (this 2-core machine; ratios in the same run)
TARGET_STEP_P50_MS, TARGET_STEP_P99_MS = 0.4, 1.5  #: agent brain step in the 3 v 3
TARGET_X_REALTIME = 10.0  #: 3 v 3 lockstep, x real time
TARGET_OVER_BASELINE = 0.4  #: 3 v 3 lockstep / field server alone
TARGET_X_REALTIME_5V5 = 4.0  #: 5 v 5 lockstep, x real time
TARGET_RTT_P50_MS, TARGET_RTT_P99_MS = 2.0, 10.0  #: realtime perception -> command at the field server (3 v 3)
TARGET_STALE = 0  #: realtime 3 v 3: stale perceptions skipped by the agents
AGENT_STOP_S = 20.0  #: wall seconds the agents get to end after SIGTERM (stats file, casebase, session) on a loaded machine
WARMUP_SIM_S = 1.0  #: simulated seconds ignored at the start of each phase (connections, caches)
UP_TIMEOUT_S = 90.0  #: wall seconds for the processes to come up
TRAIN_SITUATIONS = [["p1_ball_alone", 3], ["p1_ball_rival", 5], ["p1_ball_two_rivals", 2], ["p1_ball_rival_mate", 2]]
ROBOTS = [(t, n) for t in ("blue", "red") for n in (1, 2, 3)]


def roster(agents: int) -> list[tuple[str, int]]:
    """``agents`` robots, half blue and half red, numbered from 1."""
    if agents < 2 or agents % 2:
        raise ValueError(f"agent count must be even and >= 2, got {agents}")
    return [(t, n) for t in ("blue", "red") for n in range(1, agents // 2 + 1)]


def scenario_file(folder: Path, per_team: int, pitch: str) -> Path:
    """A match scenario like :data:`SCENARIO` (already playing) with ``per_team`` Aibos a side on ``pitch``."""
    name = f"bench_{per_team}v{per_team}_{pitch.replace('-', '_')}_playing"
    path = folder / f"{name}.toml"
    path.write_text(
        f'name = "{name}"\n'
        f'description = "{per_team} v {per_team} Aibo ERS-7 match on the {pitch} pitch from kick-off, already playing (benchmark)"\n'
        'source = "bench/match.py"\n'
        f'pitch = "{pitch}"\nmode = "match"\nstart_state = "playing"\nkickoff_team = "blue"\n\n'
        f'[teams]\nblue = {{ count = {per_team}, model = "{MODEL}" }}\nred = {{ count = {per_team}, model = "{MODEL}" }}\n')
    return path


def pct(values: list[float], q: float) -> float | None:
    """Nearest-rank percentile (team_runtime.latency), None when there are no samples."""
    from team_runtime.latency import percentile

    return percentile(sorted(values), q) if values else None


class Probe:
    """A client node: clock arrivals (lockstep speed), optional perception/command arrivals (round trip), stats."""

    def __init__(self, field: str, bus_config: Any, round_trip: bool = False):
        from team_runtime.node import Node

        self.node = Node("bench", field=field, role="bench", bus_config=bus_config, install_signals=False)
        self.round_trip = round_trip
        self.clock: list[tuple[float, float, int]] = []  #: (monotonic s, sim_time s, tick)
        self.perc: dict[tuple[str, int, int], float] = {}
        self.rtt_ms: list[float] = []
        self.agents: set[str] = set()
        self.field_up = threading.Event()
        self._lock = threading.Lock()

    def __enter__(self) -> "Probe":
        from team_runtime import messages as M

        from team_runtime.bus import BusError

        self.M = M
        deadline = time.monotonic() + UP_TIMEOUT_S
        while True:  # the field server hosts the router: it may still be starting
            try:
                self.node.open()
                break
            except BusError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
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


def stop_agents(launcher: Any, grace_s: float = AGENT_STOP_S) -> None:
    """SIGTERM every agent (by its pid) and give them ``grace_s`` to write their stats and end, before ``stop_all``."""
    stop_procs([p for name, p in launcher.procs.items() if name.startswith("agent ")], grace_s)


def start_floor_agents(kind: str, field: str, port: int, key_file: str | None, robots=ROBOTS, env_of=None) -> list[subprocess.Popen]:
    """Stand-in agents of ``bench/support/floor_agent.py`` (``echo`` or ``shell``) for ``robots``, each its own process;
    ``env_of(name)``: each one's environment (the launcher's :meth:`child_env`, so they get CPUs as agents would)."""
    key = ["--field-key", key_file] if key_file else []
    return [subprocess.Popen([sys.executable, str(ROOT / "bench" / "support" / "floor_agent.py"), "--kind", kind, "--field", field,
                              "--team", t, "--number", str(n), "--port", str(port), *key], cwd=ROOT, stdin=subprocess.DEVNULL,
                             env=env_of(f"agent {t}/{n}") if env_of else None)
            for t, n in robots]


def stop_procs(procs: list[subprocess.Popen], grace_s: float = AGENT_STOP_S) -> None:
    """SIGTERM each process by its pid, then SIGKILL what is left after ``grace_s``."""
    for p in procs:
        if p.poll() is None:
            p.terminate()
    deadline = time.monotonic() + grace_s
    for p in procs:
        try:
            p.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def run_phase(name: str, mode: str, agents, sim_s: float | None, wall_s: float | None, seed: int, round_trip: bool = False,
              log=print, scenario: Path = SCENARIO, pitch: str = PITCH, credentials: Path | None = None,
              floor: str | None = None) -> dict[str, Any]:
    """One match: start the processes, measure from a client, stop them by pid.  ``credentials``: authentication + ACL.

    ``floor`` (``echo`` or ``shell``): instead of ``agents``, six stand-in agents of ``bench/support/floor_agent.py``.
    """
    from team_runtime.apps.launcher import Launcher, MatchSpec, failures

    field = f"bench-{name}"
    extra: dict[str, Any] = {"wait_agents": len(ROBOTS)} if floor else {} if agents else {"wait_agents": 0}
    spec = MatchSpec(field=field, pitch=pitch, scenario=str(scenario), mode=mode, seed=seed, duration_s=1e6, port=0,
                     agents=tuple(agents), field_extra=extra, source=Path(tempfile.gettempdir()) / f"{field}.match")
    launcher = Launcher(spec, log_level="WARNING", credentials=credentials)
    launcher.start()
    stand_ins = start_floor_agents(floor, field, launcher.port, getattr(launcher, "key_file", None), env_of=launcher.child_env) if floor else []
    try:
        with Probe(field, launcher.client_config("monitor"), round_trip) as probe:
            probe.wait_up(len(agents) or len(stand_ins))
            t_up = time.monotonic()
            log(f"[{name}] {mode}: field server + {len(agents)} agent process(es) up"
                + (" (authentication + ACL)" if credentials else ""), flush=True)
            next_log = t_up + 10.0
            while True:
                now = time.monotonic()
                if sim_s is not None and probe.sim_time() >= sim_s:
                    break
                if wall_s is not None and now - t_up >= wall_s:
                    break
                if now - t_up > 600:
                    raise RuntimeError(f"{name}: no progress (simulated {probe.sim_time():.1f} s)")
                for pname, p in [*launcher.procs.items(), *((f"stand-in {i}", q) for i, q in enumerate(stand_ins))]:
                    if p.poll() is not None:
                        raise RuntimeError(f"{name}: {pname} ended early (exit {p.returncode})")
                if now >= next_log:
                    log(f"[{name}] {probe.sim_time():6.1f} simulated s after {now - t_up:5.1f} wall s", flush=True)
                    next_log += 10.0
                time.sleep(0.05)
            field_stats = probe.stats()
            speed = probe.speed()
            rtt = list(probe.rtt_ms)
    finally:
        stop_procs(stand_ins)
        stop_agents(launcher)
        codes = launcher.stop_all()
    bad = failures(codes)
    if bad:
        raise RuntimeError(f"{name}: process(es) failed: {', '.join(bad)}")
    out = {"speed": speed, "field_stats": field_stats, "secured": credentials is not None}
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


def brain_profile(seed_db: Path, folder: Path, ticks: int, top: int = 12) -> dict[str, Any]:
    """cProfile of ``AiboBrain.step`` in-process: six brains (play mode, the bench's casebase) on the 3 v 3 for ``ticks``.

    Only the brains' steps are profiled (the field simulation runs outside it).
    Returns the step's direct callees (cumulative ms per step) and the ``top``
    functions by own time (ms per step), so a missed step target names what
    is left.  No mates' team-world messages (one process): a little less work
    than in the match.
    """
    import cProfile
    import pstats

    from field_server.sim import FieldSimulation
    from robot_agent.brain import AiboBrain
    from team_runtime.messages import GameState
    from team_runtime.specs import load_pitch, load_robot

    sim = FieldSimulation(scenario=str(SCENARIO), seed=SEED)
    robot, pitch = load_robot(MODEL), load_pitch(PITCH)
    brains = {}
    for t, n in sim.ids:
        cb = folder / f"profile-{t}-{n}.sqlite"
        shutil.copyfile(seed_db, cb)
        brains[(t, n)] = AiboBrain(robot, pitch, t, n, mode="play", casebase=str(cb))
    prof = cProfile.Profile()
    steps = 0
    t_steps = 0.0
    try:
        for _ in range(ticks):
            cmds = {}
            for rid, p in sim.perceptions().items():
                a = time.perf_counter()
                prof.enable()
                cmds[rid] = brains[rid].step(p, GameState.PLAYING)
                prof.disable()
                t_steps += time.perf_counter() - a
                steps += 1
            sim.step(cmds)
    finally:
        for b in brains.values():
            b.close()
    st = pstats.Stats(prof)

    def label(fn: tuple) -> str:
        path, line, name = fn
        return f"{Path(path).parent.name}/{Path(path).name}:{line}({name})" if line else name

    children, own = [], []
    # the brain's step times its parts around _step, which does the work: the callees of that one
    names = {fn[2] for fn in st.stats if fn[0].endswith("robot_agent/brain.py")}  # type: ignore[attr-defined]
    body = "_step" if "_step" in names else "step"

    def from_body(c: tuple) -> bool:
        return c[2] == body and c[0].endswith("robot_agent/brain.py")

    for fn, (cc, nc, tt, ct, callers) in st.stats.items():  # type: ignore[attr-defined]
        own.append((label(fn), 1e3 * tt / steps, nc / steps))
        if any(from_body(c) for c in callers):
            ct_from_step = sum(v[3] for c, v in callers.items() if from_body(c))
            children.append((label(fn), 1e3 * ct_from_step / steps))
    children.sort(key=lambda x: -x[1])
    own.sort(key=lambda x: -x[1])
    return {"steps": steps, "step_ms_mean_profiled": 1e3 * t_steps / steps,
            "callees_of_step_ms": {k: round(v, 4) for k, v in children},
            "top_own_time_ms": {k: round(v, 4) for k, v, _ in own[:top]},
            "top_own_calls_per_step": {k: round(c, 2) for k, _, c in own[:top]}}


def agent_stats(folder: Path, phase: str, robots=ROBOTS) -> dict[str, Any]:
    """Each agent's ``--stats-out`` file of ``phase`` (``{}`` when missing or unreadable)."""
    out = {}
    for t, n in robots:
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


def max_of(stats: dict[str, Any], key: str) -> float | None:
    vals = [float(s[key]) for s in stats.values() if isinstance(s.get(key), (int, float))]
    return max(vals) if vals else None


def parts_table(stats: dict[str, Any]) -> dict[str, dict[str, float | int]] | None:
    """Per-part brain costs from the agents' ``brain.parts_ms`` ({part: {"p50", "p99"}}): mean over the agents
    reporting the part, with the worst agent's p99; None when no agent reports them."""
    parts: dict[str, list[dict[str, Any]]] = {}
    for s in stats.values():
        pm = (s.get("brain") or {}).get("parts_ms")
        if not isinstance(pm, dict):
            continue
        for part, v in pm.items():
            if isinstance(v, dict) and isinstance(v.get("p50"), (int, float)) and isinstance(v.get("p99"), (int, float)):
                parts.setdefault(str(part), []).append(v)
    if not parts:
        return None
    return {part: {"p50": statistics.mean(float(v["p50"]) for v in vs), "p99": statistics.mean(float(v["p99"]) for v in vs),
                   "p99_max": max(float(v["p99"]) for v in vs), "agents": len(vs)} for part, vs in parts.items()}


def print_parts(title: str, parts: dict[str, dict[str, float | int]] | None, step: tuple[float | None, float | None]) -> None:
    print(f"per-part brain cost, {title} (agents' own stats, mean over agents):")
    print(f"  {'part':<32} {'p50 ms':>8} {'p99 ms':>8} {'worst p99':>10} {'agents':>7}")
    if parts is None:
        print(f"  {'n/a (the agents report no brain.parts_ms)':<32}")
    else:
        for part, v in sorted(parts.items(), key=lambda kv: -kv[1]["p50"]):
            print(f"  {part:<32} {v['p50']:8.3f} {v['p99']:8.3f} {v['p99_max']:10.3f} {v['agents']:7d}")
    print(f"  {'whole brain step':<32} {fmt(step[0], 3):>8} {fmt(step[1], 3):>8}")


def fmt(v: Any, digits: int = 2) -> str:
    return "n/a" if v is None else (f"{v:.{digits}f}" if isinstance(v, float) else str(v))


def rtt_of(phase: dict[str, Any]) -> tuple[dict[str, Any], str]:
    """The round trip at the field server (its stats), else the client probe's."""
    field_rtt = phase["field_stats"].get("command_rtt_ms")
    if isinstance(field_rtt, dict) and field_rtt.get("count"):
        return field_rtt, "field server stats (command_rtt_ms)"
    return phase["probe_rtt_ms"], "client probe on the same host (the field server reports no command_rtt_ms)"


def stale_of(stats: dict[str, Any]) -> int:
    return int(sum(s.get("skipped_stale", 0) for s in stats.values()))


def scaling_row(agents: int, lock: dict[str, Any], real: dict[str, Any], st_lock: dict[str, Any], st_real: dict[str, Any]) -> dict[str, Any]:
    rtt, _ = rtt_of(real)
    return {"agents": agents, "x_realtime": lock["speed"]["x_realtime"], "tick_ms": lock["speed"]["tick_ms"],
            "step_ms_p50": mean_of(st_lock, "step_ms_p50"), "rtt_ms_p50": rtt.get("p50"), "rtt_ms_p99": rtt.get("p99"),
            "rtt_count": rtt.get("count"), "skipped_stale": stale_of(st_real),
            "realtime_field_x_realtime": real["field_stats"].get("x_realtime")}


def plot_scaling(rows: list[dict[str, Any]], path: Path) -> str | None:
    """x real time (lockstep) and round trip p50/p99 (realtime) against the number of agents, as a PNG."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plot")
        return None
    xs = [r["agents"] for r in rows]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    a1.plot(xs, [r["x_realtime"] for r in rows], marker="o", label="lockstep, CBR agents")
    a1.axhline(TARGET_X_REALTIME, color="g", ls="--", lw=0.8, label=f"target 3 v 3: {TARGET_X_REALTIME:.0f} x")
    a1.axhline(TARGET_X_REALTIME_5V5, color="orange", ls="--", lw=0.8, label=f"target 5 v 5: {TARGET_X_REALTIME_5V5:.0f} x")
    a1.set_xlabel("agents (processes)")
    a1.set_ylabel("x real time")
    a1.set_title(f"lockstep speed ({PITCH} pitch, Aibos)")
    a1.set_xticks(xs)
    a1.grid(alpha=0.3)
    a1.legend(fontsize=8)
    a2.plot(xs, [r["rtt_ms_p50"] for r in rows], marker="o", label="p50")
    a2.plot(xs, [r["rtt_ms_p99"] for r in rows], marker="s", label="p99")
    a2.axhline(TARGET_RTT_P50_MS, color="g", ls="--", lw=0.8, label=f"target p50 {TARGET_RTT_P50_MS:.0f} ms")
    a2.axhline(TARGET_RTT_P99_MS, color="r", ls="--", lw=0.8, label=f"target p99 {TARGET_RTT_P99_MS:.0f} ms")
    a2.set_xlabel("agents (processes)")
    a2.set_ylabel("perception -> command (ms)")
    a2.set_title("realtime round trip at the field server")
    a2.set_xticks(xs)
    a2.grid(alpha=0.3)
    a2.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def target(value: float | int | None, limit: float, at_least: bool, what: str) -> dict[str, Any]:
    met = value is not None and (value >= limit if at_least else value <= limit)
    return {"value": value, "limit": limit, "sense": ">=" if at_least else "<=", "what": what, "met": bool(met)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lockstep-s", type=float, default=60.0, help="simulated seconds of the lockstep 3 v 3 match (default 60)")
    ap.add_argument("--baseline-s", type=float, default=120.0, help="simulated seconds of the field server alone (default 120)")
    ap.add_argument("--secured-s", type=float, default=30.0, help="simulated seconds of the secured lockstep 3 v 3 (default 30)")
    ap.add_argument("--realtime-s", type=float, default=15.0, help="wall seconds of the realtime 3 v 3 match (default 15)")
    ap.add_argument("--five-s", type=float, default=30.0, help="simulated seconds of the lockstep 5 v 5 match (default 30)")
    ap.add_argument("--scaling-lockstep-s", type=float, default=20.0, help="simulated seconds of each scaling lockstep run (default 20)")
    ap.add_argument("--scaling-realtime-s", type=float, default=8.0, help="wall seconds of each scaling realtime run (default 8)")
    ap.add_argument("--profile-ticks", type=int, default=600, help="ticks of the in-process profile (default 600)")
    ap.add_argument("--brain-profile-ticks", type=int, default=200, help="ticks of the in-process cProfile of six brains (default 200)")
    ap.add_argument("--quick", action="store_true", help=f"a short smoke run (scaling with {', '.join(map(str, SCALING_AGENTS_QUICK))} agents)")
    ap.add_argument("--out", default=str(ROOT / "results" / "bench-match"), help="results folder: scaling.png, result.json "
                    "(default results/bench-match)")
    ap.add_argument("--keep", default=None, help="keep the casebases and agent statistics in this folder")
    args = ap.parse_args(argv)
    counts = SCALING_AGENTS
    if args.quick:
        args.lockstep_s, args.baseline_s, args.secured_s, args.realtime_s, args.five_s = 5.0, 5.0, 3.0, 4.0, 3.0
        args.scaling_lockstep_s, args.scaling_realtime_s, args.profile_ticks, args.brain_profile_ticks = 3.0, 3.0, 60, 30
        counts = SCALING_AGENTS_QUICK
    t_start = time.monotonic()
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench-match-"))
    folder.mkdir(parents=True, exist_ok=True)
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    print(f"# match benchmark over Zenoh; seed {SEED}; {os.cpu_count()} CPUs, load average {load0:.2f} at start; "
          f"files in {folder}, results in {out_dir}", flush=True)
    from team_runtime import security as S
    from team_runtime.apps.launcher import AgentSpec

    seed_db = train(folder, SEED, print)

    def agents(phase: str, robots=ROBOTS) -> list:
        out = []
        for t, n in robots:
            cb = folder / f"{phase}-{t}-{n}.sqlite"
            shutil.copyfile(seed_db, cb)
            out.append(AgentSpec(t, n, MODEL, str(cb), "play", {"stats_out": str(folder / f"{phase}-{t}-{n}.json")}))
        return out

    base = run_phase("baseline", "lockstep", [], args.baseline_s, None, SEED)
    print(f"[baseline] field server alone, 3 v 3: {fmt(base['speed']['x_realtime'], 1)} x real time", flush=True)
    lock = run_phase("lockstep", "lockstep", agents("lockstep"), args.lockstep_s, None, SEED)
    print(f"[lockstep] 3 v 3 with six agents: {fmt(lock['speed']['x_realtime'], 1)} x real time", flush=True)
    echo = run_phase("floor-echo", "lockstep", [], args.lockstep_s, None, SEED, floor="echo")
    print(f"[floor-echo] 3 v 3 with six echo agents (no brain, no agent shell): {fmt(echo['speed']['x_realtime'], 1)} x real time", flush=True)
    shell_ = run_phase("floor-shell", "lockstep", [], args.lockstep_s, None, SEED, floor="shell")
    print(f"[floor-shell] 3 v 3 with six agent processes around a brain that does nothing: {fmt(shell_['speed']['x_realtime'], 1)} x real time",
          flush=True)
    creds = S.generate_credentials(folder / "credentials", ("blue", "red"))
    sec = run_phase("secured", "lockstep", agents("secured"), args.secured_s, None, SEED, credentials=creds)
    print(f"[secured] 3 v 3 with six agents, authentication + ACL: {fmt(sec['speed']['x_realtime'], 1)} x real time", flush=True)
    real = run_phase("realtime", "realtime", agents("realtime"), None, args.realtime_s, SEED, round_trip=True)
    sc5 = scenario_file(folder, 5, PITCH_5V5)
    r5 = roster(10)
    base5 = run_phase("baseline-5v5", "lockstep", [], args.baseline_s, None, SEED, scenario=sc5, pitch=PITCH_5V5)
    print(f"[baseline-5v5] field server alone, 5 v 5 {PITCH_5V5}: {fmt(base5['speed']['x_realtime'], 1)} x real time", flush=True)
    five = run_phase("lockstep-5v5", "lockstep", agents("lockstep-5v5", r5), args.five_s, None, SEED, scenario=sc5, pitch=PITCH_5V5)
    print(f"[lockstep-5v5] 5 v 5 with ten agents on the {PITCH_5V5} pitch: {fmt(five['speed']['x_realtime'], 1)} x real time", flush=True)

    st_lock = agent_stats(folder, "lockstep")
    st_real = agent_stats(folder, "realtime")
    st_five = agent_stats(folder, "lockstep-5v5", r5)
    rows = []
    for n in counts:
        if n == len(ROBOTS):
            rows.append(scaling_row(n, lock, real, st_lock, st_real))
            continue
        ro = roster(n)
        scn = scenario_file(folder, n // 2, PITCH)
        lk = run_phase(f"scale{n}-lockstep", "lockstep", agents(f"scale{n}-lockstep", ro), args.scaling_lockstep_s, None, SEED, scenario=scn)
        rt = run_phase(f"scale{n}-realtime", "realtime", agents(f"scale{n}-realtime", ro), None, args.scaling_realtime_s, SEED,
                       round_trip=True, scenario=scn)
        rows.append(scaling_row(n, lk, rt, agent_stats(folder, f"scale{n}-lockstep", ro), agent_stats(folder, f"scale{n}-realtime", ro)))
        print(f"[scale{n}] {n} agents: {fmt(rows[-1]['x_realtime'], 1)} x real time, round trip p50 {fmt(rows[-1]['rtt_ms_p50'])} ms", flush=True)
    prof = profile_in_process(args.profile_ticks)
    bprof = brain_profile(seed_db, folder, args.brain_profile_ticks)

    rtt, rtt_source = rtt_of(real)
    x_base, x_lock, x_sec = base["speed"]["x_realtime"], lock["speed"]["x_realtime"], sec["speed"]["x_realtime"]
    x_base5, x_five = base5["speed"]["x_realtime"], five["speed"]["x_realtime"]
    over = (x_lock / x_base) if x_base and x_lock else None
    tick_ms = lock["speed"]["tick_ms"]
    step = mean_of(st_lock, "step_ms_p50")
    step99 = mean_of(st_lock, "step_ms_p99")
    step_cpu, step99_cpu = mean_of(st_lock, "step_cpu_ms_p50"), mean_of(st_lock, "step_cpu_ms_p99")
    hier = mean_of(st_lock, "brain", "hierarchy_ms_p50")
    retr = mean_of(st_lock, "brain", "retrieval_ms_p50")
    stale = stale_of(st_real)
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
    parts3, parts5 = parts_table(st_lock), parts_table(st_five)
    print()
    print(f"{'lockstep tick (wall), 3 v 3 with six agents':<100} {fmt(tick_ms)} ms")
    for name, ms, src in profile:
        print(f"  {name:<98} {ms:8.3f} ms  ({src})" if ms is not None else f"  {name:<98}      n/a")
    print()
    print(f"brain step in-process under cProfile ({bprof['steps']} steps, {bprof['step_ms_mean_profiled']:.3f} ms a step with "
          f"the profiler on): the step's direct callees, cumulative ms per step")
    for k, v in list(bprof["callees_of_step_ms"].items())[:10]:
        print(f"  {k:<90} {v:8.3f}")
    print("  functions with the most own time, ms per step (calls per step)")
    for k, v in bprof["top_own_time_ms"].items():
        print(f"  {k:<90} {v:8.3f}  ({bprof['top_own_calls_per_step'][k]:g})")
    print()
    print_parts("3 v 3 lockstep", parts3, (step, step99))
    print_parts(f"5 v 5 lockstep ({PITCH_5V5})", parts5, (mean_of(st_five, "step_ms_p50"), mean_of(st_five, "step_ms_p99")))
    print()
    print(f"scaling ({PITCH} pitch, Aibos, CBR agents; the {len(ROBOTS)}-agent row is the 3 v 3 phases):")
    print(f"  {'agents':>6} {'lockstep x rt':>13} {'tick ms':>8} {'step p50 ms':>11} {'rtt p50 ms':>10} {'rtt p99 ms':>10} "
          f"{'commands':>8} {'stale':>6} {'realtime x rt':>13}")
    for r in rows:
        print(f"  {r['agents']:>6} {fmt(r['x_realtime'], 1):>13} {fmt(r['tick_ms']):>8} {fmt(r['step_ms_p50'], 3):>11} "
              f"{fmt(r['rtt_ms_p50']):>10} {fmt(r['rtt_ms_p99']):>10} {fmt(r['rtt_count']):>8} {r['skipped_stale']:>6} "
              f"{fmt(r['realtime_field_x_realtime']):>13}")
    plot = plot_scaling(rows, out_dir / "scaling.png")
    if plot:
        print(f"plot written to {plot}")

    targets = {
        "brain_step_p50_le_0.4ms": target(step, TARGET_STEP_P50_MS, False, "3 v 3 lockstep: agent brain step p50, ms (mean over the six agents)"),
        "brain_step_p99_le_1.5ms": target(step99, TARGET_STEP_P99_MS, False, "3 v 3 lockstep: agent brain step p99, ms (mean over the six agents)"),
        "brain_step_cpu_p50_le_0.4ms": target(step_cpu, TARGET_STEP_P50_MS, False,
                                              "3 v 3 lockstep: agent brain step p50 in the agent thread's CPU time, ms (the wall figure minus waiting for a core)"),
        "brain_step_cpu_p99_le_1.5ms": target(step99_cpu, TARGET_STEP_P99_MS, False,
                                              "3 v 3 lockstep: agent brain step p99 in the agent thread's CPU time, ms"),
        "lockstep_3v3_x_realtime_ge_10": target(x_lock, TARGET_X_REALTIME, True, "3 v 3 lockstep, x real time"),
        "lockstep_3v3_over_baseline_ge_0.4": target(over, TARGET_OVER_BASELINE, True, "3 v 3 lockstep / field server alone, same run"),
        "lockstep_5v5_x_realtime_ge_4": target(x_five, TARGET_X_REALTIME_5V5, True, f"5 v 5 lockstep ({PITCH_5V5} pitch, Aibos), x real time"),
        "rtt_p50_le_2ms": target(rtt.get("p50"), TARGET_RTT_P50_MS, False, "realtime 3 v 3: perception -> command p50 at the field server, ms"),
        "rtt_p99_le_10ms": target(rtt.get("p99"), TARGET_RTT_P99_MS, False, "realtime 3 v 3: perception -> command p99 at the field server, ms"),
        "stale_skipped_eq_0": target(stale, TARGET_STALE, False, "realtime 3 v 3: stale perceptions skipped by the agents"),
    }
    misses = sum((lock["field_stats"].get("misses") or {}).values())
    print()
    print(f"field server alone, lockstep 3 v 3   : {fmt(x_base, 1):>8} x real time (baseline)")
    print(f"3 v 3, six CBR agents, lockstep      : {fmt(x_lock, 1):>8} x real time = {fmt(over)} of the baseline; {misses} deadline misses")
    x_echo, x_shell = echo["speed"]["x_realtime"], shell_["speed"]["x_realtime"]
    print(f"  floor: six echo agents (answer at once): {fmt(x_echo, 1):>5} x real time (tick {fmt(echo['speed']['tick_ms'])} ms): "
          "transport and scheduling alone")
    print(f"  floor: six agent shells, null brain  : {fmt(x_shell, 1):>8} x real time (tick {fmt(shell_['speed']['tick_ms'])} ms): "
          "the agent process without a brain")
    print(f"  same, authentication + ACL (secured): {fmt(x_sec, 1):>8} x real time = "
          f"{fmt(x_sec / x_lock if x_sec and x_lock else None)} of the unsecured run (all other phases: no authentication/ACL; "
          f"every phase signs its messages)")
    print(f"field server alone, lockstep 5 v 5   : {fmt(x_base5, 1):>8} x real time ({PITCH_5V5} pitch)")
    print(f"5 v 5, ten CBR agents, lockstep      : {fmt(x_five, 1):>8} x real time = "
          f"{fmt(x_five / x_base5 if x_five and x_base5 else None)} of its baseline")
    print(f"realtime 3 v 3, perception -> command: p50 {fmt(rtt.get('p50'))} ms, p99 {fmt(rtt.get('p99'))} ms over {rtt.get('count')} "
          f"commands ({rtt_source}); client probe p50 {fmt(real['probe_rtt_ms']['p50'])} ms, p99 {fmt(real['probe_rtt_ms']['p99'])} ms")
    print(f"realtime field: {fmt(real['field_stats'].get('x_realtime'))} x real time, agents skipped {stale} stale perceptions")
    print()
    print("issue 12 targets:")
    for key, t in targets.items():
        print(f"  {'met   ' if t['met'] else 'MISSED'} {t['what']}: {fmt(t['value'], 3) if isinstance(t['value'], float) else t['value']} "
              f"(target {t['sense']} {t['limit']:g})")
    total = time.monotonic() - t_start
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"total {total:.0f} s; load average {load1:.2f} at the end")

    def speeds(ph: dict[str, Any]) -> dict[str, Any]:
        return {**ph["speed"], "secured": ph["secured"]}

    result = {
        "bench": "match",
        "seed": SEED,
        "scenario": str(SCENARIO),
        "model": MODEL,
        "pitch_3v3": PITCH,
        "pitch_5v5": PITCH_5V5,
        "cpus": os.cpu_count(),
        "load_average_start": load0,
        "load_average_end": load1,
        "baseline_field_alone_x_realtime": x_base,
        "lockstep_3v3_x_realtime": x_lock,
        "lockstep_over_baseline": over,
        "lockstep_tick_ms": tick_ms,
        "lockstep_deadline_misses": misses,
        "floor_echo_3v3_x_realtime": x_echo,
        "floor_shell_3v3_x_realtime": x_shell,
        "secured_3v3_x_realtime": x_sec,
        "secured_over_unsecured": (x_sec / x_lock) if x_sec and x_lock else None,
        "security": {"secured_phases": ["secured"], "signed_phases": "all",
                     "note": "authentication + ACL only in the secured phase; HMAC signing in every phase"},
        "baseline_5v5_field_alone_x_realtime": x_base5,
        "lockstep_5v5_x_realtime": x_five,
        "lockstep_5v5_over_baseline": (x_five / x_base5) if x_five and x_base5 else None,
        "realtime_rtt_ms": rtt,
        "realtime_rtt_source": rtt_source,
        "realtime_probe_rtt_ms": real["probe_rtt_ms"],
        "realtime_skipped_stale": stale,
        "agent_step_ms_p50": step,
        "agent_step_ms_p99": step99,
        "agent_step_ms_p99_worst": max_of(st_lock, "step_ms_p99"),
        "agent_step_cpu_ms_p50": step_cpu,
        "agent_step_cpu_ms_p99": step99_cpu,
        "hierarchy_ms_p50": hier,
        "retrieval_ms_p50": retr,
        "parts_ms_3v3": parts3,
        "parts_ms_5v5": parts5,
        "scaling": rows,
        "plot": plot,
        "profile_ms_per_tick": {name: ms for name, ms, _ in profile},
        "in_process": prof,
        "brain_profile": bprof,
        "targets": targets,
        "phases": {"baseline": speeds(base), "lockstep": speeds(lock), "floor_echo": speeds(echo), "floor_shell": speeds(shell_),
                   "secured": speeds(sec), "realtime": speeds(real),
                   "baseline_5v5": speeds(base5), "lockstep_5v5": speeds(five)},
        "total_s": round(total, 1),
        "files": str(folder),
    }
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)
    line = json.dumps(result, default=str)
    (out_dir / "result.json").write_text(line + "\n")
    print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
