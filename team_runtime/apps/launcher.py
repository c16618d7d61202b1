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
the agents, and waits for the field server to finish.  On Ctrl-C, SIGTERM or
the end of the match it stops every process by its own pid (SIGTERM, then
SIGKILL after a grace period).  It exits non-zero when a process failed,
naming it.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import shutil
import tempfile
import threading
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from team_runtime.bus import free_port
from team_runtime.signing import new_key_file

GRACE_S = 10.0
AGENTS_UP_S = 60.0  #: the field server starts without the agents that are not up after this many wall seconds  #: seconds a process has to end after SIGTERM before SIGKILL
AGENT_MODES = ("learn", "demonstrate", "play", "expert")


class MatchFileError(ValueError):
    """A match file that cannot be used; names the file and the entry."""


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
    if not p.is_file():
        raise MatchFileError(f"match file {p} does not exist")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise MatchFileError(f"{p}: not valid TOML: {exc}") from None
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

    def __init__(self, spec: MatchSpec, *, log_level: str = "WARNING", stdout: Any = None):
        self.spec = spec
        self.port = spec.port or free_port()
        self.log_level = log_level
        self.stdout = stdout
        self.procs: dict[str, subprocess.Popen] = {}
        self._stop = threading.Event()
        self.key_file: str | None = None  #: the run's signing key (team_runtime.signing), while the run lasts

    def _start(self, name: str, cmd: list[str]) -> subprocess.Popen:
        p = subprocess.Popen(cmd + ["--log-level", self.log_level], stdin=subprocess.DEVNULL, stdout=self.stdout, start_new_session=True)
        self.procs[name] = p
        return p

    def start(self) -> None:
        key = self._key_args()
        self._start("field server", field_command(self.spec, self.port) + key)
        for i, a in enumerate(self.spec.agents):
            self._start(a.name, agent_command(self.spec, a, self.port, self.spec.seed * 1000 + i + 1) + key)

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
        # agents first (they close their casebases), the field server (router) last
        order = [n for n in self.procs if n != "field server"] + ["field server"]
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
        self._remove_key()
        return {name: p.returncode for name, p in self.procs.items()}


def failures(codes: dict[str, int | None]) -> list[str]:
    """Processes that failed: any non-zero exit other than our own SIGTERM."""
    return [f"{n} (exit {c})" for n, c in codes.items() if c not in (0, -signal.SIGTERM, None)]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("match", help="match file (TOML), see team_runtime/launcher.py")
    p.add_argument("--timeout", type=float, default=None, help="wall-clock limit in seconds (default: none)")
    p.add_argument("--child-log-level", default="WARNING", help="log level of the started processes")


def main(args: argparse.Namespace) -> int:
    try:
        spec = load_match(args.match)
    except MatchFileError as exc:
        print(f"launch: {exc}", file=sys.stderr)
        return 2
    launcher = Launcher(spec, log_level=args.child_log_level)
    signal.signal(signal.SIGTERM, launcher.request_stop)
    signal.signal(signal.SIGINT, launcher.request_stop)
    print(f"launch: {spec.source}: field {spec.field!r} on {spec.pitch}, scenario {spec.scenario}, {spec.mode}, {len(spec.agents)} agents, router tcp/127.0.0.1:{launcher.port}")
    launcher.start()
    for name, p in launcher.procs.items():
        print(f"  started {name}: pid {p.pid}")
    codes = launcher.wait(args.timeout)
    bad = failures(codes)
    for name, code in codes.items():
        print(f"  {name}: exit {code}")
    if bad:
        print(f"launch: failed: {', '.join(bad)}", file=sys.stderr)
        return 1
    return 0
