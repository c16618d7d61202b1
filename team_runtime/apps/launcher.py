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

    [security]                  # optional; authentication and access control are on by default
    enabled = true
    credentials = "creds"       # a folder made by `team-runtime credentials` (default: generated into the run folder)
    tls = "tls"                 # optional: a folder with ca.pem, router.pem, router.key (see deploy/README.md)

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
import shutil
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from field_server.scenario import ScenarioError, load_scenario
from team_runtime import config as _config
from team_runtime.config import IntRange, NonNegative, NonNegativeInt, Positive
from team_runtime import security as S
from team_runtime.bus import BusConfig, free_port, secure_config
from team_runtime.messages import MAX_ROBOT_NUMBER
from team_runtime.options import TEAMS, positive_float
from team_runtime.signing import new_key_file
from team_runtime.specs import SpecError, load_pitch, load_robot

from . import outdir
from .cli import CPU_ENV

GRACE_S = 3.0  #: wall seconds a process has to end after SIGTERM before SIGKILL (all end within 5 s)
RECORDER_FINISH_S = 1.5  #: wall seconds the recorder may take to finish its file after the field ended
POLL_S = 0.1  #: wall seconds between two looks at the processes
HASH_SEED = "0"  #: PYTHONHASHSEED of every process of a match: a seeded run does not depend on Python's hash randomization
PROGRESS_EVERY_S = 5.0  #: simulated seconds between two progress lines
PROGRESS_EVENTS = ("goal", "state", "out", "timeout", "scenario")  #: referee events printed as they happen
AGENTS_UP_S = 60.0  #: the field server starts without the agents that are not up after this many wall seconds
AGENT_MODES = ("learn", "demonstrate", "play", "expert")


class MatchFileError(_config.ConfigError):
    """A match file that cannot be used; names the file and the entry."""


# ---------------------------------------------------------------- file schema
# Every key a match file may hold.  Beyond the launcher's own keys, [match]
# may set field-server options and [[agent]] agent options (the command-line
# flags without the dashes, e.g. wait_timeout = 30.0 -> --wait-timeout 30.0).


RESTART_WHEN = ("never", "on-failure", "always")
Restart = Literal[RESTART_WHEN]  #: when an agent that ended is started again


class MatchTableFile(_config.Schema):
    scenario: str  #: shipped name or a TOML path (relative to the match file)
    duration_s: Positive  #: simulated seconds
    field: str = "match"  #: field name (key prefix)
    pitch: str = "four-legged"
    mode: Literal["lockstep", "realtime"] = "lockstep"
    seed: int = 0
    port: IntRange(0, 65535) = 0  #: router port on 127.0.0.1; 0 picks a free one
    # field-server options passed through
    robots: str | None = None
    config: str | None = None  #: field-server TOML over field_server/field.toml
    ticks: int | None = None
    deadline: float | None = None  #: s
    watchdog: float | None = None  #: s
    speed: float | None = None
    wait_agents: int | None = None
    wait_observers: int | None = None  #: recorders/monitors/observers the field waits for before tick 0
    wait_timeout: float | None = None  #: s
    # supervision of the agents (each [[agent]] may override)
    restart: Restart = "on-failure"
    max_restarts: NonNegativeInt = 3  #: restarts of one agent in a match at most
    restart_backoff_s: NonNegative = 0.5  #: wall seconds before the first restart; doubles with each further one


class AgentTableFile(_config.Schema):
    team: Literal[TEAMS]
    number: IntRange(1, MAX_ROBOT_NUMBER)
    model: str = "aibo-ers7"
    casebase: str | None = None  #: SQLite casebase (relative to the match file)
    mode: Literal[AGENT_MODES] = "play"
    # agent options passed through
    hierarchy: str | None = None
    discretization: str | None = None
    teleop: bool | None = None
    behaviour: str | None = None
    stats_out: str | None = None
    # supervision (default: the [match] values)
    restart: Restart | None = None
    max_restarts: NonNegativeInt | None = None
    restart_backoff_s: NonNegative | None = None


#: [match] keys passed to the field server as options, [[agent]] keys passed to the agent
FIELD_PASS_THROUGH = ("robots", "config", "ticks", "deadline", "watchdog", "speed", "wait_agents", "wait_observers", "wait_timeout")
AGENT_PASS_THROUGH = ("hierarchy", "discretization", "teleop", "behaviour", "stats_out")
#: what a launch writes into its output folder and replaces on the next run (recordings are never replaced)
LAUNCH_OWNED = ("agents", "summary.json", "credentials")
CREDENTIALS_DIR = "credentials"  #: generated Zenoh users of a secured launch (files 0600) inside its output folder


class SecurityTableFile(_config.Schema):
    enabled: bool = True  #: authentication and access control (default on)
    credentials: str | None = None  #: a folder made by `team-runtime credentials` (default: generated into the run folder)
    tls: str | None = None  #: a folder with ca.pem, router.pem, router.key


class MatchFile(_config.Schema):
    """A match file (``team_runtime/apps/matches/*.toml`` or a user's)."""

    match: MatchTableFile
    agent: list[AgentTableFile] = []
    security: SecurityTableFile | None = None

    def __post_init__(self) -> None:
        seen = set()
        for i, a in enumerate(self.agent):
            if (a.team, a.number) in seen:
                raise ValueError(f"[agent #{i + 1}]: robot {a.team}/{a.number} appears twice")
            seen.add((a.team, a.number))


@dataclass(frozen=True)
class RestartPolicy:
    """When a process that ended is started again (after dora-rs and systemd's ``Restart=``)."""

    when: str = "on-failure"  #: never | on-failure (a non-zero exit, a signal) | always (any exit before the match ends)
    max_restarts: int = 3
    backoff_s: float = 0.5  #: wall seconds before the first restart, doubling with each further one

    def wants(self, returncode: int, restarts: int) -> bool:
        if restarts >= self.max_restarts or self.when == "never":
            return False
        return self.when == "always" or returncode != 0

    def delay(self, restarts: int) -> float:
        return self.backoff_s * (2.0 ** restarts)


@dataclass(frozen=True)
class AgentSpec:
    team: str
    number: int
    model: str = "aibo-ers7"
    casebase: str | None = None
    mode: str = "play"
    extra: dict[str, Any] = field(default_factory=dict)
    restart: RestartPolicy = RestartPolicy()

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
    security: "SecuritySpec | None" = None


@dataclass(frozen=True)
class SecuritySpec:
    """The ``[security]`` table: ``enabled``, a ``credentials`` folder (else generated), a ``tls`` folder."""

    enabled: bool = True
    credentials: str | None = None
    tls: str | None = None


def load_security(p: Path, table: "SecurityTableFile | None") -> SecuritySpec:
    """The checked ``[security]`` table, its folders resolved against the match file and required to exist."""
    if table is None:
        return SecuritySpec()
    paths = {}
    for k in ("credentials", "tls"):
        v = getattr(table, k)
        if v is not None:
            v = str((p.parent / v).resolve())
            if not Path(v).is_dir():
                raise MatchFileError(f"{p}: [security].{k} folder {v} does not exist")
        paths[k] = v
    return SecuritySpec(table.enabled, paths["credentials"], paths["tls"])


def load_match(path: str | Path) -> MatchSpec:
    """Read and check a whole match file before anything starts.

    Every key is known and every value in range (the schema: teams, shirt
    numbers, modes, restart policies, no robot twice); here the robot models
    and the pitch (their spec files load) and the scenario (it loads).  The first problem
    found is raised as a :class:`MatchFileError` naming the file and entry.
    """
    p = Path(path)
    f = _config.load(p, MatchFile, error=MatchFileError)
    m = f.match
    agents = []
    models: dict[str, None] = {}
    for i, a in enumerate(f.agent):
        where = f"[agent #{i + 1}]"
        if a.model not in models:
            try:
                load_robot(a.model)
            except SpecError as exc:
                raise MatchFileError(f"{p}: {where}.model: {exc}") from None
            models[a.model] = None
        cb = a.casebase
        if cb is not None:
            cb = str((p.parent / cb).resolve()) if not os.path.isabs(cb) else cb
        policy = RestartPolicy(a.restart if a.restart is not None else m.restart,
                               a.max_restarts if a.max_restarts is not None else m.max_restarts,
                               a.restart_backoff_s if a.restart_backoff_s is not None else m.restart_backoff_s)
        extra = {k: getattr(a, k) for k in AGENT_PASS_THROUGH if getattr(a, k) is not None}
        agents.append(AgentSpec(a.team, a.number, a.model, cb, a.mode, extra, policy))
    try:
        load_pitch(m.pitch)
    except SpecError as exc:
        raise MatchFileError(f"{p}: [match].pitch: {exc}") from None
    scenario = m.scenario
    if scenario.endswith(".toml") and not os.path.isabs(scenario):
        scenario = str((p.parent / scenario).resolve())  # a scenario file next to the match file
    try:
        load_scenario(scenario)
    except (ScenarioError, OSError) as exc:
        raise MatchFileError(f"{p}: [match].scenario: {exc}") from None
    return MatchSpec(
        field=m.field,
        pitch=m.pitch,
        scenario=scenario,
        mode=m.mode,
        seed=m.seed,
        duration_s=float(m.duration_s),
        port=m.port,
        agents=tuple(agents),
        field_extra={k: getattr(m, k) for k in FIELD_PASS_THROUGH if getattr(m, k) is not None},
        source=p,
        security=load_security(p, f.security),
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
                 stats_dir: Path | None = None, log: Any = None, credentials: str | Path | None = None,
                 tls: str | Path | None = None, pin_cpus: bool = True):
        """``record``: MCAP file the match is recorded into (None: no recorder); ``stats_dir``: agents' stats files;
        ``credentials``: a folder of :func:`team_runtime.security.generate_credentials` (None: no security);
        ``pin_cpus``: each process runs on one CPU, the processes dealt round the CPUs this one may use in the
        order they start (:meth:`child_env`; a restarted agent keeps its CPU)."""
        self.spec = spec
        self.record = record
        self.stats_dir = stats_dir
        self.credentials = Path(credentials) if credentials else None
        self.tls = str(tls) if tls else None
        self.port = spec.port or free_port()
        self.log_level = log_level
        self.stdout = stdout
        self.procs: dict[str, subprocess.Popen] = {}
        self.commands: dict[str, list[str]] = {}
        self.policies: dict[str, RestartPolicy] = {}  #: supervised processes (the agents)
        self.restarts: dict[str, int] = {}  #: name -> restarts so far
        self.exits: dict[str, list[int]] = {}  #: name -> exit codes of the runs that were restarted
        self.failed: str | None = None  #: an agent that ended for good with a failure
        self._due: dict[str, float] = {}  #: name -> monotonic time of its pending restart
        self._pgid: int | None = None
        self._terminated: dict[int, float] = {}  #: pid -> monotonic time stop_all sent it SIGTERM
        self._stop = threading.Event()
        self.log = log or (lambda line: print(line, file=sys.stderr, flush=True))
        self.key_file: str | None = None  #: the run's signing key (team_runtime.signing), while the run lasts
        self._cpus = sorted(os.sched_getaffinity(0)) if pin_cpus and hasattr(os, "sched_getaffinity") else []
        self.cpu_of: dict[str, int] = {}  #: name -> the CPU its process runs on (pinned processes only)

    def child_env(self, name: str) -> dict[str, str]:
        """The environment of the process ``name``: it ends if we die (``TEAM_RUNTIME_PARENT``,
        :mod:`team_runtime.apps.cli`); string hashing is fixed, so that no iteration order over a set or dict
        of names differs between two runs of one seed (Python randomizes it per process otherwise); and,
        when pinning, its CPU (``TEAM_RUNTIME_CPU``): the next one round the allowed CPUs, or its own again.

        Pinning: a match's processes wake each other every tick, and a process that stays on one CPU keeps
        its caches; in lockstep on two cores the 3 v 3 ran about 10 % and the 5 v 5 about 14 % faster, the
        agents' brain step p99 fell from about 2 ms to 1.2 ms (docs/benchmarks.md "Pinned processes").
        """
        env = {**os.environ, "TEAM_RUNTIME_PARENT": str(os.getpid()), "PYTHONHASHSEED": HASH_SEED}
        env.pop(CPU_ENV, None)
        if self._cpus:
            cpu = self.cpu_of.get(name)
            if cpu is None:
                cpu = self.cpu_of[name] = self._cpus[len(self.cpu_of) % len(self._cpus)]
            env[CPU_ENV] = str(cpu)
        return env

    def _start(self, name: str, cmd: list[str]) -> subprocess.Popen:
        """Start a process in the match's own process group (the field server's, which it leads)."""
        group = 0 if self._pgid is None else self._pgid
        p = subprocess.Popen(cmd + ["--log-level", self.log_level], stdin=subprocess.DEVNULL, stdout=self.stdout,
                             process_group=group, env=self.child_env(name))
        if self._pgid is None:
            self._pgid = p.pid
        self.procs[name] = p
        self.commands[name] = cmd
        return p

    def security_args(self, user: str) -> list[str]:
        """Bus options of a process logging in as ``user`` (``field``: the router host admits every user)."""
        out = ["--tls", self.tls] if self.tls else []
        if self.credentials is None:
            return out
        if user == S.FIELD:
            return out + ["--credentials", str(self.credentials / S.USERS_FILE)]
        return out + ["--credentials", str(S.user_file(self.credentials, user))]

    def client_config(self, user: str) -> BusConfig:
        """A session of this process (``user``: operator, monitor...) to the match's router."""
        base = BusConfig.client_of(self.port, proto="tls" if self.tls else "tcp")
        cred = str(S.user_file(self.credentials, user)) if self.credentials else None
        return secure_config(base, credentials=cred, tls=self.tls)

    def start(self) -> None:
        key = self._key_args()
        # a recording starts with tick 0: the field waits for its recorder as for its agents
        observe = ["--wait-observers", "1"] if self.record is not None and "wait_observers" not in self.spec.field_extra else []
        self._start("field server", field_command(self.spec, self.port) + self.security_args(S.FIELD) + key + observe)
        if self.record is not None:
            self._start("recorder", [sys.executable, "-m", "team_runtime.apps.cli", "record", "--field", self.spec.field,
                                     "-o", str(self.record), "--port", str(self.port), "--pitch", self.spec.pitch]
                        + self.security_args("recorder"))
        for i, a in enumerate(self.spec.agents):
            cmd = agent_command(self.spec, a, self.port, self.spec.seed * 1000 + i + 1) + self.security_args(a.team) + key
            if self.stats_dir is not None and "stats_out" not in a.extra:
                cmd += ["--stats-out", str(self.stats_path(a))]
            self.policies[a.name] = a.restart
            self._start(a.name, cmd)

    def stats_path(self, a: AgentSpec) -> Path:
        if "stats_out" in a.extra:
            return Path(str(a.extra["stats_out"]))
        return Path(self.stats_dir or ".") / f"{a.team}-{a.number}.json"

    def _key_args(self) -> list[str]:
        """A new per-run signing key, in a 0600 file in a private (0700) folder, for ``--field-key``.

        Made from ``os.urandom``, not from the seed: it is not part of the simulation.
        """
        folder = tempfile.mkdtemp(prefix="team-runtime-run-")
        self.key_file = str(new_key_file(Path(folder) / "field.key"))
        return ["--field-key", self.key_file]

    def _remove_key(self) -> None:
        if self.key_file is not None:
            shutil.rmtree(Path(self.key_file).parent, ignore_errors=True)
            self.key_file = None

    def request_stop(self, *_: Any) -> None:
        self._stop.set()

    def _supervise(self, now: float) -> str | None:
        """Restart agents that ended as their policy says; the name of one that ended for good with a failure."""
        for name, p in list(self.procs.items()):
            code = p.poll()
            if code is None or name not in self.policies:
                continue
            due = self._due.get(name)
            if due is None:
                n = self.restarts.get(name, 0)
                if not self.policies[name].wants(code, n):
                    if code != 0:
                        return name
                    continue
                self._due[name] = now + self.policies[name].delay(n)
                self.log(f"launch: {name} ended (exit {code}); restart {n + 1} of at most "
                         f"{self.policies[name].max_restarts} in {self.policies[name].delay(n):.1f} s")
            elif now >= due:
                del self._due[name]
                self.restarts[name] = self.restarts.get(name, 0) + 1
                self.exits.setdefault(name, []).append(code)
                q = self._start(name, self.commands[name])
                self.log(f"launch: {name} restarted (pid {q.pid})")
        return None

    def wait(self, timeout_s: float | None = None) -> dict[str, int | None]:
        """Wait for the field server to end (or a stop request, or an agent that failed for good), then stop all."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        field = self.procs["field server"]
        while not self._stop.is_set():
            if field.poll() is not None:
                break
            now = time.monotonic()
            self.failed = self._supervise(now)
            if self.failed or (deadline and now > deadline):
                break
            self._stop.wait(POLL_S)
        return self.stop_all()

    def stop_all(self) -> dict[str, int | None]:
        """End every process of the match within :data:`GRACE_S` (SIGTERM, then SIGKILL to the whole group)."""
        # agents first (they close their casebases), then the recorder (it ends with the field
        # anyway), the field server (router) last
        order = [n for n in self.procs if n not in ("field server", "recorder")] + [n for n in ("recorder", "field server") if n in self.procs]
        rec = self.procs.get("recorder")
        if rec is not None and self.procs["field server"].poll() is not None:
            try:  # the field ended: the recorder finishes its file by itself
                rec.wait(RECORDER_FINISH_S)
            except subprocess.TimeoutExpired:
                pass
        # a process keeps the deadline of its first SIGTERM: a stop_all interrupted (Ctrl-C while
        # it waits) and called again does not give it another grace period
        for name in order:
            p = self.procs[name]
            if p.poll() is None and p.pid not in self._terminated:
                self._terminated[p.pid] = time.monotonic()
                try:
                    os.kill(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for name in order:
            p = self.procs[name]
            deadline = self._terminated.get(p.pid, time.monotonic()) + GRACE_S
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                try:
                    os.kill(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait()
        if self._pgid is not None:  # anything a process of the match started in its group
            try:
                os.killpg(self._pgid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        self._remove_key()
        return {name: p.returncode for name, p in self.procs.items()}


ENDED_BY_US = (0, -signal.SIGTERM, 128 + signal.SIGTERM, None)  #: exit codes of a process our SIGTERM ended


def failures(codes: dict[str, int | None]) -> list[str]:
    """Processes that failed: any non-zero exit other than our own SIGTERM (as a signal, or exit 143)."""
    return [f"{n} (exit {c})" for n, c in codes.items() if c not in ENDED_BY_US]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("match", help="match file (TOML), see team_runtime/launcher.py")
    p.add_argument("--timeout", type=positive_float, default=None, help="wall-clock limit in seconds (default: none)")
    p.add_argument("--child-log-level", default="WARNING", help="log level of the started processes")
    p.add_argument("--out", default=None, help="output folder (recording, agents' stats, summary.json; default <match dir>/out-<field>)")
    p.add_argument("--no-record", action="store_true", help="do not record the match into <out>/<field>.mcap")
    p.add_argument("--quiet", action="store_true", help="no progress lines while the match runs (the result is still printed)")
    p.add_argument("--insecure", action="store_true", help="no authentication or access control (overrides [security].enabled)")
    p.add_argument("--no-pin-cpus", action="store_true", help="let the system place the processes (default: each on one CPU, dealt round)")


def prepare_security(spec: MatchSpec, out: Path, insecure: bool) -> tuple[Path | None, str | None]:
    """``(credentials folder, tls folder)`` of a launch: the match file's, or users generated into ``out``."""
    sec = spec.security or SecuritySpec()
    if insecure or not sec.enabled:
        return None, sec.tls
    if sec.credentials:
        return Path(sec.credentials), sec.tls
    teams = tuple(sorted({a.team for a in spec.agents})) or S.DEFAULT_TEAMS
    return S.generate_credentials(out / CREDENTIALS_DIR, teams), sec.tls


def fresh_path(path: Path) -> Path:
    """``path``, or ``stem-2.ext``, ``stem-3.ext``... if it exists (a recording is never overwritten)."""
    n, p = 1, path
    while p.exists():
        n += 1
        p = path.with_name(f"{path.stem}-{n}{path.suffix}")
    return p


class Progress:
    """Prints the match's progress from the truth and referee keys (a client session of the launcher)."""

    def __init__(self, field: str, bus_config: BusConfig, out: Any = None, *, quiet: bool = False):
        """``bus_config``: a read-only session to the match's router; ``quiet``: follow the match for the result
        (score, time, events) without printing progress lines."""
        from team_runtime.node import Node

        self.out = out or sys.stdout
        self.quiet = quiet
        self.node = Node("launch", field=field, role="launcher", ids=(str(os.getpid()),), bus_config=bus_config, install_signals=False)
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
        if self.quiet:
            return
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
            "restarts": launcher.restarts.get(a.name, 0), "restarted_after_exit": launcher.exits.get(a.name, []),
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
             f"  {'robot':<8} {'mode':<12} {'cases':>6} {'retrievals':>10} {'retr. ms p50':>12} {'p99':>7} {'step ms p50':>11} {'p99':>7} {'restarts':>8}"]
    for x in r["robots"]:
        lines.append(f"  {x['robot']:<8} {x['mode']:<12} {_fmt(x['cases']):>6} {_fmt(x['retrievals']):>10} {_fmt(x['retrieval_ms_p50'], 3):>12} "
                     f"{_fmt(x['retrieval_ms_p99'], 3):>7} {_fmt(x['step_ms_p50'], 3):>11} {_fmt(x['step_ms_p99'], 3):>7} {x.get('restarts', 0):>8}")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    spec = load_match(args.match)  # a bad file ends as one line 'team-runtime launch: ...' (a ConfigError)
    out = outdir.prepare(args.out if args.out else spec.source.parent / f"out-{spec.field}", "launch", LAUNCH_OWNED)
    record = None if args.no_record else fresh_path(out / f"{spec.field}.mcap")
    creds, tls = prepare_security(spec, out, args.insecure)
    launcher = Launcher(spec, log_level=args.child_log_level, record=record, stats_dir=out / "agents", credentials=creds, tls=tls,
                        pin_cpus=not args.no_pin_cpus)
    signal.signal(signal.SIGTERM, launcher.request_stop)
    signal.signal(signal.SIGINT, launcher.request_stop)
    secured = f"users from {launcher.credentials}" if launcher.credentials else "no authentication"
    print(f"launch: {spec.source}: field {spec.field!r} on {spec.pitch}, scenario {spec.scenario}, {spec.mode}, {len(spec.agents)} agents, "
          f"router {'tls' if launcher.tls else 'tcp'}/127.0.0.1:{launcher.port} ({secured})", flush=True)
    launcher.start()
    for name, p in launcher.procs.items():
        print(f"  started {name}: pid {p.pid}", flush=True)
    progress = None
    try:
        progress = Progress(spec.field, launcher.client_config("monitor"), quiet=args.quiet).__enter__()
    except Exception as exc:  # no progress is no reason to stop the match
        print(f"team-runtime launch: no progress display: {exc}", file=sys.stderr)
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
        print(f"team-runtime launch: failed: {', '.join(bad)}", file=sys.stderr)
        return 1
    return 0
