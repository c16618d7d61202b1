"""``team-runtime launch match.toml``: a field server and every agent as separate processes.

A match file (TOML)::

    [match]
    field = "match1"            # the <field> segment of every key
    pitch = "four-legged"       # or "spl"
    scenario = "match_3v3"      # a field-server scenario name, or a TOML path relative to this file
    mode = "lockstep"           # or "realtime"
    seed = 1
    duration_s = 60.0           # simulated seconds; the field server ends then
    port = 0                    # router port on 127.0.0.1; 0 picks a free one

    [[agent]]
    team = "blue"
    number = 1
    model = "aibo-ers7"         # or "nao"
    casebase = "casebases/blue-1.sqlite"   # relative to the match file
    mode = "play"               # learn | demonstrate | play | expert
    # any further keys become --key value options of `team-runtime agent`

The launcher starts the field server first (it hosts the Zenoh router), then
a recorder (``team-runtime record`` into ``<out>/<field>.mcap``; ``--no-record``
skips it) and the agents, and waits for the field server to finish.  While
the match runs it prints its progress (simulated time, score, every goal and
game-state event) from its own client session; at the end it prints a result
table (score; per robot: casebase size, retrievals, decision latency, from
the agents' stats files ``<out>/agents/<team>-<n>.json``) and writes it as
``<out>/summary.json``.  On Ctrl-C, SIGTERM or
the end of the match it stops every process by its own pid (SIGTERM, then
SIGKILL after a grace period).  It exits non-zero when a process failed,
naming it.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from team_runtime import config as _config
from team_runtime.bus import free_port

GRACE_S = 10.0
PROGRESS_EVERY_S = 5.0  #: simulated seconds between two progress lines
PROGRESS_EVENTS = ("goal", "state", "out", "timeout", "scenario")  #: referee events printed as they happen
AGENTS_UP_S = 60.0  #: the field server starts without the agents that are not up after this many wall seconds  #: seconds a process has to end after SIGTERM before SIGKILL
AGENT_MODES = ("learn", "demonstrate", "play", "expert")


class MatchFileError(_config.ConfigError):
    """A match file that cannot be used; names the file and the entry."""


# ---------------------------------------------------------------- file schema
# Every key a match file may hold.  Beyond the launcher's own keys, [match]
# may set field-server options and [[agent]] agent options (the command-line
# flags without the dashes, e.g. wait_timeout = 30.0 -> --wait-timeout 30.0).


class MatchTableFile(_config.Schema):
    scenario: str  #: shipped name or a TOML path (relative to the match file)
    duration_s: float  #: simulated seconds, > 0
    field: str = "match"  #: field name (key prefix)
    pitch: str = "four-legged"
    mode: str = "lockstep"  #: lockstep or realtime
    seed: int = 0
    port: int = 0  #: router port on 127.0.0.1; 0 picks a free one
    # field-server options passed through
    robots: str | None = None
    config: str | None = None  #: field-server TOML over field_server/field.toml
    ticks: int | None = None
    deadline: float | None = None  #: s
    watchdog: float | None = None  #: s
    speed: float | None = None
    wait_agents: int | None = None
    wait_timeout: float | None = None  #: s


class AgentTableFile(_config.Schema):
    team: str
    number: int
    model: str = "aibo-ers7"
    casebase: str | None = None  #: SQLite casebase (relative to the match file)
    mode: str = "play"  #: learn, demonstrate, play or expert
    # agent options passed through
    hierarchy: str | None = None
    discretization: str | None = None
    teleop: bool | None = None
    behaviour: str | None = None
    stats_out: str | None = None


class MatchFile(_config.Schema):
    """A match file (``team_runtime/apps/matches/*.toml`` or a user's)."""

    match: MatchTableFile
    agent: list[AgentTableFile] = []


@dataclass(frozen=True)
class AgentSpec:
    team: str
    number: int
    model: str = "aibo-ers7"
    casebase: str | None = None
    mode: str = "play"
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return f"agent {self.team}/{self.number}"


@dataclass(frozen=True)
class MatchSpec:
    field: str
    pitch: str
    scenario: str
    mode: str
    seed: int
    duration_s: float
    port: int
    agents: tuple[AgentSpec, ...]
    field_extra: dict[str, Any]
    source: Path


def load_match(path: str | Path) -> MatchSpec:
    p = Path(path)
    data, _ = _config.read(p, error=MatchFileError)
    _config.check(data, MatchFile, str(p), error=MatchFileError)
    m = data.get("match")
    if not isinstance(m, dict):
        raise MatchFileError(f"{p}: missing [match] table")

    def need(table: dict, key: str, kind: type, where: str) -> Any:
        if key not in table:
            raise MatchFileError(f"{p}: {where} is missing {key!r}")
        v = table[key]
        if kind is float and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if not isinstance(v, kind) or (kind is int and isinstance(v, bool)):
            raise MatchFileError(f"{p}: {where}.{key} must be {kind.__name__}, got {type(v).__name__}")
        return v

    known = {"field", "pitch", "scenario", "mode", "seed", "duration_s", "port"}
    mode = m.get("mode", "lockstep")
    if mode not in ("lockstep", "realtime"):
        raise MatchFileError(f"{p}: [match].mode must be lockstep or realtime, got {mode!r}")
    agents = []
    seen = set()
    for i, a in enumerate(data.get("agent", [])):
        where = f"[[agent]] #{i + 1}"
        team, number = need(a, "team", str, where), need(a, "number", int, where)
        if (team, number) in seen:
            raise MatchFileError(f"{p}: {where}: robot {team}/{number} appears twice")
        seen.add((team, number))
        amode = a.get("mode", "play")
        if amode not in AGENT_MODES:
            raise MatchFileError(f"{p}: {where}.mode must be one of {', '.join(AGENT_MODES)}, got {amode!r}")
        cb = a.get("casebase")
        if cb is not None:
            cb = str((p.parent / cb).resolve()) if not os.path.isabs(cb) else cb
        extra = {k: v for k, v in a.items() if k not in ("team", "number", "model", "casebase", "mode")}
        agents.append(AgentSpec(team, number, a.get("model", "aibo-ers7"), cb, amode, extra))
    scenario = need(m, "scenario", str, "[match]")
    if scenario.endswith(".toml") and not os.path.isabs(scenario):
        scenario = str((p.parent / scenario).resolve())  # a scenario file next to the match file
    duration = need(m, "duration_s", float, "[match]")
    if duration <= 0:
        raise MatchFileError(f"{p}: [match].duration_s must be > 0")
    return MatchSpec(
        field=m.get("field", "match"),
        pitch=m.get("pitch", "four-legged"),
        scenario=scenario,
        mode=mode,
        seed=m.get("seed", 0),
        duration_s=duration,
        port=m.get("port", 0),
        agents=tuple(agents),
        field_extra={k: v for k, v in m.items() if k not in known},
        source=p,
    )


def _opts(extra: dict[str, Any]) -> list[str]:
    out = []
    for k, v in extra.items():
        flag = "--" + k.replace("_", "-")
        if isinstance(v, bool):
            if v:
                out.append(flag)
        else:
            out += [flag, str(v)]
    return out


def field_command(spec: MatchSpec, port: int) -> list[str]:
    return [
        sys.executable, "-m", "team_runtime.apps.cli", "field",
        "--field", spec.field, "--pitch", spec.pitch, "--scenario", spec.scenario,
        "--mode", spec.mode, "--seed", str(spec.seed), "--duration", str(spec.duration_s),
        "--port", str(port), *_opts(spec.field_extra),
    ] + ([] if "wait_agents" in spec.field_extra else ["--wait-agents", str(len(spec.agents)), "--wait-timeout", str(AGENTS_UP_S)])


def agent_command(spec: MatchSpec, a: AgentSpec, port: int, seed: int) -> list[str]:
    cmd = [
        sys.executable, "-m", "team_runtime.apps.cli", "agent",
        "--field", spec.field, "--team", a.team, "--number", str(a.number), "--model", a.model,
        "--mode", a.mode, "--port", str(port), "--seed", str(seed), "--pitch", spec.pitch,
    ]
    if a.casebase:
        cmd += ["--casebase", a.casebase]
    return cmd + _opts(a.extra)


class Launcher:
    """Runs one match: starts, watches and stops its processes by pid."""

    def __init__(self, spec: MatchSpec, *, log_level: str = "WARNING", stdout: Any = None, record: Path | None = None,
                 stats_dir: Path | None = None):
        """``record``: MCAP file the match is recorded into (None: no recorder); ``stats_dir``: agents' stats files."""
        self.spec = spec
        self.record = record
        self.stats_dir = stats_dir
        self.port = spec.port or free_port()
        self.log_level = log_level
        self.stdout = stdout
        self.procs: dict[str, subprocess.Popen] = {}
        self._stop = threading.Event()

    def _start(self, name: str, cmd: list[str]) -> subprocess.Popen:
        p = subprocess.Popen(cmd + ["--log-level", self.log_level], stdin=subprocess.DEVNULL, stdout=self.stdout, start_new_session=True)
        self.procs[name] = p
        return p

    def start(self) -> None:
        self._start("field server", field_command(self.spec, self.port))
        if self.record is not None:
            self._start("recorder", [sys.executable, "-m", "team_runtime.apps.cli", "record", "--field", self.spec.field,
                                     "-o", str(self.record), "--port", str(self.port), "--pitch", self.spec.pitch])
        for i, a in enumerate(self.spec.agents):
            cmd = agent_command(self.spec, a, self.port, self.spec.seed * 1000 + i + 1)
            if self.stats_dir is not None and "stats_out" not in a.extra:
                cmd += ["--stats-out", str(self.stats_path(a))]
            self._start(a.name, cmd)

    def stats_path(self, a: AgentSpec) -> Path:
        if "stats_out" in a.extra:
            return Path(str(a.extra["stats_out"]))
        return Path(self.stats_dir or ".") / f"{a.team}-{a.number}.json"

    def request_stop(self, *_: Any) -> None:
        self._stop.set()

    def wait(self, timeout_s: float | None = None) -> dict[str, int | None]:
        """Wait for the field server to end (or a stop request or a failed agent), then stop all."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        field = self.procs["field server"]
        failed: str | None = None
        while not self._stop.is_set():
            if field.poll() is not None:
                break
            for name, p in self.procs.items():
                if p.poll() not in (None, 0):
                    failed = name
            if failed or (deadline and time.monotonic() > deadline):
                break
            time.sleep(0.1)
        return self.stop_all()

    def stop_all(self) -> dict[str, int | None]:
        # agents first (they close their casebases), then the recorder (it ends with the field
        # anyway), the field server (router) last
        order = [n for n in self.procs if n not in ("field server", "recorder")] + [n for n in ("recorder", "field server") if n in self.procs]
        rec = self.procs.get("recorder")
        if rec is not None and self.procs["field server"].poll() is not None:
            try:  # the field ended: the recorder finishes its file by itself
                rec.wait(GRACE_S)
            except subprocess.TimeoutExpired:
                pass
        for name in order:
            p = self.procs[name]
            if p.poll() is None:
                try:
                    os.kill(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + GRACE_S
        for name in order:
            p = self.procs[name]
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.kill(p.pid, signal.SIGKILL)
                p.wait()
        return {name: p.returncode for name, p in self.procs.items()}


def failures(codes: dict[str, int | None]) -> list[str]:
    """Processes that failed: any non-zero exit other than our own SIGTERM."""
    return [f"{n} (exit {c})" for n, c in codes.items() if c not in (0, -signal.SIGTERM, None)]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("match", help="match file (TOML), see team_runtime/launcher.py")
    p.add_argument("--timeout", type=float, default=None, help="wall-clock limit in seconds (default: none)")
    p.add_argument("--child-log-level", default="WARNING", help="log level of the started processes")
    p.add_argument("--out", default=None, help="output folder (recording, agents' stats, summary.json; default <match dir>/out-<field>)")
    p.add_argument("--no-record", action="store_true", help="do not record the match into <out>/<field>.mcap")
    p.add_argument("--quiet", action="store_true", help="no progress lines while the match runs")


def fresh_path(path: Path) -> Path:
    """``path``, or ``stem-2.ext``, ``stem-3.ext``... if it exists (a recording is never overwritten)."""
    n, p = 1, path
    while p.exists():
        n += 1
        p = path.with_name(f"{path.stem}-{n}{path.suffix}")
    return p


class Progress:
    """Prints the match's progress from the truth and referee keys (a client session of the launcher)."""

    def __init__(self, field: str, port: int, out: Any = None):
        from team_runtime.bus import BusConfig
        from team_runtime.node import Node

        self.out = out or sys.stdout
        self.node = Node("launch", field=field, role="launcher", ids=(str(os.getpid()),), bus_config=BusConfig.client_of(port), install_signals=False)
        self.truth: Any = None
        self._next_t = 0.0
        self.events: list[dict[str, Any]] = []
        self._lock = threading.Lock()

    def __enter__(self) -> "Progress":
        self.node.open()
        k = self.node.keys
        self.node.bus.subscribe(k.truth(), self._on_truth)
        self.node.bus.subscribe(k.referee(), self._on_referee)
        return self

    def __exit__(self, *exc: Any) -> None:
        self.node.close()

    def _print(self, line: str) -> None:
        with self._lock:
            print(line, file=self.out, flush=True)

    def _on_truth(self, key: str, payload: bytes) -> None:  # Zenoh thread
        from team_runtime import codec
        from team_runtime import messages as M

        try:
            t = codec.decode(payload, M.Truth)
        except codec.DecodeError:
            return
        self.truth = t
        if t.sim_time + 1e-9 >= self._next_t:
            self._next_t = (t.sim_time // PROGRESS_EVERY_S + 1) * PROGRESS_EVERY_S
            self._print(f"  t {t.sim_time:6.1f} s   blue {t.score_blue} : {t.score_red} red   {t.state.value}")

    def _on_referee(self, key: str, payload: bytes) -> None:  # Zenoh thread
        from team_runtime import codec
        from team_runtime import messages as M

        try:
            e = codec.decode(payload, M.RefereeEvent)
        except codec.DecodeError:
            return
        if e.kind not in PROGRESS_EVENTS:
            return
        self.events.append({"tick": e.tick, "sim_time": e.sim_time, "kind": e.kind, "team": e.team, "detail": e.detail})
        who = f" {e.team}" if e.team else ""
        self._print(f"  t {e.sim_time:6.1f} s   {e.kind}{who}: {e.detail or e.state.value}   (blue {e.score_blue} : {e.score_red} red)")


def result(spec: MatchSpec, launcher: "Launcher", progress: Progress | None, codes: dict[str, int | None]) -> dict[str, Any]:
    """The match's result: score, per robot casebase size, retrievals and latency (from the agents' stats files)."""
    robots = []
    for a in spec.agents:
        path = launcher.stats_path(a)
        try:
            st = json.loads(path.read_text())
        except (OSError, ValueError):
            st = {}
        brain = st.get("brain", {})
        robots.append({
            "robot": f"{a.team}/{a.number}", "model": a.model, "mode": a.mode,
            "cases": sum(brain.get("casebase_sizes", {}).values()) if brain.get("casebase_sizes") else 0,
            "retrievals": brain.get("retrievals"),
            "retrieval_ms_p50": brain.get("retrieval_ms_p50"), "retrieval_ms_p99": brain.get("retrieval_ms_p99"),
            "step_ms_p50": st.get("step_ms_p50"), "step_ms_p99": st.get("step_ms_p99"),
            "commands": st.get("commands"), "stats_file": str(path) if st else None,
        })
    t = progress.truth if progress is not None else None
    return {
        "match": str(spec.source), "field": spec.field, "scenario": spec.scenario, "mode": spec.mode, "seed": spec.seed,
        "simulated_s": t.sim_time if t is not None else None,
        "score": {"blue": t.score_blue, "red": t.score_red} if t is not None else None,
        "events": progress.events if progress is not None else [],
        "robots": robots,
        "recording": str(launcher.record) if launcher.record is not None else None,
        "exit_codes": codes,
    }


def _fmt(v: Any, digits: int = 2) -> str:
    if v is None:
        return "-"
    return f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def result_table(r: dict[str, Any]) -> str:
    sc = r["score"]
    lines = [f"result: blue {sc['blue']} : {sc['red']} red after {r['simulated_s']:.1f} simulated s" if sc else "result: no truth received",
             f"  {'robot':<8} {'mode':<12} {'cases':>6} {'retrievals':>10} {'retr. ms p50':>12} {'p99':>7} {'step ms p50':>11} {'p99':>7}"]
    for x in r["robots"]:
        lines.append(f"  {x['robot']:<8} {x['mode']:<12} {_fmt(x['cases']):>6} {_fmt(x['retrievals']):>10} {_fmt(x['retrieval_ms_p50'], 3):>12} "
                     f"{_fmt(x['retrieval_ms_p99'], 3):>7} {_fmt(x['step_ms_p50'], 3):>11} {_fmt(x['step_ms_p99'], 3):>7}")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    try:
        spec = load_match(args.match)
    except MatchFileError as exc:
        print(f"launch: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else spec.source.parent / f"out-{spec.field}"
    out.mkdir(parents=True, exist_ok=True)
    record = None if args.no_record else fresh_path(out / f"{spec.field}.mcap")
    launcher = Launcher(spec, log_level=args.child_log_level, record=record, stats_dir=out / "agents")
    signal.signal(signal.SIGTERM, launcher.request_stop)
    signal.signal(signal.SIGINT, launcher.request_stop)
    print(f"launch: {spec.source}: field {spec.field!r} on {spec.pitch}, scenario {spec.scenario}, {spec.mode}, {len(spec.agents)} agents, router tcp/127.0.0.1:{launcher.port}", flush=True)
    launcher.start()
    for name, p in launcher.procs.items():
        print(f"  started {name}: pid {p.pid}", flush=True)
    progress = None
    if not args.quiet:
        try:
            progress = Progress(spec.field, launcher.port).__enter__()
        except Exception as exc:  # no progress is no reason to stop the match
            print(f"launch: no progress display: {exc}", file=sys.stderr)
    try:
        codes = launcher.wait(args.timeout)
    finally:
        if progress is not None:
            progress.__exit__()
    bad = failures(codes)
    for name, code in codes.items():
        print(f"  {name}: exit {code}")
    res = result(spec, launcher, progress, codes)
    (out / "summary.json").write_text(json.dumps(res, indent=2, default=str))
    print(result_table(res))
    print(f"launch: summary in {out / 'summary.json'}" + (f", recording {record}" if record else ""), flush=True)
    if bad:
        print(f"launch: failed: {', '.join(bad)}", file=sys.stderr)
        return 1
    return 0
