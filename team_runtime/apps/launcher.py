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
import threading
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from team_runtime import security as S
from team_runtime.bus import BusConfig, free_port, secure_config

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
    security: "SecuritySpec | None" = None


@dataclass(frozen=True)
class SecuritySpec:
    """The ``[security]`` table: ``enabled``, a ``credentials`` folder (else generated), a ``tls`` folder."""

    enabled: bool = True
    credentials: str | None = None
    tls: str | None = None


def load_security(p: Path, table: Any) -> SecuritySpec:
    if table is None:
        return SecuritySpec()
    if not isinstance(table, dict):
        raise MatchFileError(f"{p}: [security] must be a table")
    unknown = set(table) - {"enabled", "credentials", "tls"}
    if unknown:
        raise MatchFileError(f"{p}: [security] has unknown key(s) {', '.join(sorted(unknown))} (known: enabled, credentials, tls)")
    enabled = table.get("enabled", True)
    if not isinstance(enabled, bool):
        raise MatchFileError(f"{p}: [security].enabled must be true or false")
    paths = {}
    for k in ("credentials", "tls"):
        v = table.get(k)
        if v is not None:
            if not isinstance(v, str):
                raise MatchFileError(f"{p}: [security].{k} must be a folder path")
            v = str((p.parent / v).resolve())
            if not Path(v).is_dir():
                raise MatchFileError(f"{p}: [security].{k} folder {v} does not exist")
        paths[k] = v
    return SecuritySpec(enabled, paths["credentials"], paths["tls"])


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
        security=load_security(p, data.get("security")),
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

    def __init__(self, spec: MatchSpec, *, log_level: str = "WARNING", stdout: Any = None,
                 credentials: str | Path | None = None, tls: str | Path | None = None):
        """``credentials``: a folder of :func:`team_runtime.security.generate_credentials` (None: no security)."""
        self.spec = spec
        self.credentials = Path(credentials) if credentials else None
        self.tls = str(tls) if tls else None
        self.port = spec.port or free_port()
        self.log_level = log_level
        self.stdout = stdout
        self.procs: dict[str, subprocess.Popen] = {}
        self._stop = threading.Event()

    def _start(self, name: str, cmd: list[str]) -> subprocess.Popen:
        p = subprocess.Popen(cmd + ["--log-level", self.log_level], stdin=subprocess.DEVNULL, stdout=self.stdout, start_new_session=True)
        self.procs[name] = p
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
        self._start("field server", field_command(self.spec, self.port) + self.security_args(S.FIELD))
        for i, a in enumerate(self.spec.agents):
            self._start(a.name, agent_command(self.spec, a, self.port, self.spec.seed * 1000 + i + 1) + self.security_args(a.team))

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
        return {name: p.returncode for name, p in self.procs.items()}


def failures(codes: dict[str, int | None]) -> list[str]:
    """Processes that failed: any non-zero exit other than our own SIGTERM."""
    return [f"{n} (exit {c})" for n, c in codes.items() if c not in (0, -signal.SIGTERM, None)]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("match", help="match file (TOML), see team_runtime/launcher.py")
    p.add_argument("--timeout", type=float, default=None, help="wall-clock limit in seconds (default: none)")
    p.add_argument("--child-log-level", default="WARNING", help="log level of the started processes")
    p.add_argument("--run-dir", default=None, help="folder for the run's generated credentials (default: a private temporary folder, removed at the end)")
    p.add_argument("--insecure", action="store_true", help="no authentication or access control (overrides [security].enabled)")


def prepare_security(spec: MatchSpec, run_dir: str | None, insecure: bool) -> tuple[Path | None, str | None, str | None]:
    """``(credentials folder, tls folder, temporary folder to remove)`` of a launch."""
    sec = spec.security or SecuritySpec()
    if insecure or not sec.enabled:
        return None, sec.tls, None
    if sec.credentials:
        return Path(sec.credentials), sec.tls, None
    import tempfile

    tmp = None if run_dir else tempfile.mkdtemp(prefix="team-runtime-")
    folder = S.generate_credentials(Path(run_dir or tmp) / "credentials", tuple(sorted({a.team for a in spec.agents})) or S.DEFAULT_TEAMS)
    return folder, sec.tls, tmp


def main(args: argparse.Namespace) -> int:
    try:
        spec = load_match(args.match)
    except MatchFileError as exc:
        print(f"launch: {exc}", file=sys.stderr)
        return 2
    creds, tls, tmp = prepare_security(spec, args.run_dir, args.insecure)
    try:
        return _run(args, spec, Launcher(spec, log_level=args.child_log_level, credentials=creds, tls=tls))
    finally:
        if tmp:
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)  # only the temporary folder this launch made


def _run(args: argparse.Namespace, spec: MatchSpec, launcher: Launcher) -> int:
    signal.signal(signal.SIGTERM, launcher.request_stop)
    signal.signal(signal.SIGINT, launcher.request_stop)
    secured = f"users from {launcher.credentials}" if launcher.credentials else "no authentication"
    print(f"launch: {spec.source}: field {spec.field!r} on {spec.pitch}, scenario {spec.scenario}, {spec.mode}, {len(spec.agents)} agents, "
          f"router {'tls' if launcher.tls else 'tcp'}/127.0.0.1:{launcher.port} ({secured})")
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
