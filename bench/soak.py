"""Soak benchmark: a long realtime 3 v 3 with authentication and access control on.

The field server hosts the secured router (generated per-team credentials,
the team access-control list of :mod:`team_runtime.security`); six agent
processes log in as their team; this process is one more client, logged in
as the read-only ``monitor`` user.  It prints:

* the resident set size (VmRSS) of every process shortly after start and
  near the end (target: flat within 10 %);
* commands lost: commands the agents say they sent (their ``--stats-out``)
  minus commands the monitor received; commands are published with
  congestion control BLOCK, so the target is 0 (the agents are stopped a few
  seconds before the field server, whose session is the router, so that no
  command is still in flight when the router goes);
* the perception → command round trip seen by the monitor, p50/p99 per
  wall-clock minute.

Not a test: ``.venv/bin/python bench/soak.py --minutes 10`` (default 10).
"""

from __future__ import annotations

import argparse
import json
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from team_runtime import codec  # noqa: E402
from team_runtime import messages as M  # noqa: E402
from team_runtime import security as S  # noqa: E402
from team_runtime.apps.launcher import AgentSpec, Launcher, MatchSpec  # noqa: E402
from team_runtime.bus import ZenohBus  # noqa: E402
from team_runtime.keys import Keys  # noqa: E402
from team_runtime.latency import percentile  # noqa: E402

FIELD = "soak"
RSS_START_S = 20.0  #: wall seconds after start-up for the first RSS sample (imports and connections done)
RSS_END_BEFORE_S = 5.0  #: the last RSS sample this many seconds before the match ends
RSS_FLAT = 0.10  #: target: RSS at the end within 10 % of the start
END_SLACK_S = 30.0  #: wall seconds allowed beyond the match for the processes to stop


def rss_kib(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


class Monitor:
    """The read-only client: perception and command arrivals, per-minute round trips."""

    def __init__(self, bus: ZenohBus, t0: float):
        self.bus, self.t0 = bus, t0
        self.lock = threading.Lock()
        self.perc: dict[tuple[str, int, int], float] = {}
        self.commands = 0
        self.rtt: dict[int, list[float]] = {}
        k = Keys(FIELD)
        bus.subscribe(k.all_perceptions(), self._on_perception)
        bus.subscribe(k.all_commands(), self._on_command)

    def _on_perception(self, key: str, payload: bytes) -> None:
        t = time.monotonic()
        p = codec.decode(payload, M.Perception)
        with self.lock:
            self.perc[(p.team, p.number, p.tick)] = t
            if len(self.perc) > 20_000:  # perceptions nobody answered (skipped stale ones)
                self.perc.clear()

    def _on_command(self, key: str, payload: bytes) -> None:
        t = time.monotonic()
        c = codec.decode(payload, M.Command)
        with self.lock:
            self.commands += 1
            t0 = self.perc.pop((c.team, c.number, c.tick), None)
            if t0 is not None:
                self.rtt.setdefault(int((t0 - self.t0) // 60), []).append(1e3 * (t - t0))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="wall minutes of realtime play (default 10)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--blue-mode", default="expert", choices=("expert", "learn", "play"), help="blue agents' mode (red are experts)")
    a = ap.parse_args(argv)
    if not a.minutes > 0:
        print("soak: --minutes must be > 0", file=sys.stderr)
        return 2
    run = Path(tempfile.mkdtemp(prefix="team-runtime-soak-"))
    try:
        creds = S.generate_credentials(run / "credentials")
        agents = []
        for team, mode in (("blue", a.blue_mode), ("red", "expert")):
            for n in (1, 2, 3):
                extra = {"stats_out": str(run / f"{team}-{n}.json")}
                cb = str(run / f"{team}-{n}.sqlite") if mode != "expert" else None
                agents.append(AgentSpec(team, n, "aibo-ers7", cb, mode, extra))
        duration = 60.0 * a.minutes
        spec = MatchSpec(field=FIELD, pitch="four-legged", scenario="match_3v3", mode="realtime", seed=a.seed, duration_s=duration,
                         port=0, agents=tuple(agents), field_extra={}, source=run / "soak.match")
        launcher = Launcher(spec, credentials=creds)
        t0 = time.monotonic()
        launcher.start()
        bus = ZenohBus(launcher.client_config("monitor"))
        mon = Monitor(bus, t0)
        print(f"soak: realtime 3 v 3 for {a.minutes:g} min, security on (users in {creds}), router tcp/127.0.0.1:{launcher.port}", flush=True)
        rss: dict[str, dict[str, int | None]] = {name: {} for name in launcher.procs}
        timer = threading.Timer(RSS_START_S, lambda: [rss[n].update(start=rss_kib(p.pid)) for n, p in launcher.procs.items()])
        timer.start()
        end_at = max(RSS_START_S + 1.0, duration - RSS_END_BEFORE_S)
        def at_end() -> None:
            for n, p in launcher.procs.items():
                rss[n].update(end=rss_kib(p.pid))
            for n, p in launcher.procs.items():  # the agents first, by their own pids, while the router still runs
                if n != "field server" and p.poll() is None:
                    p.send_signal(signal.SIGTERM)

        timer2 = threading.Timer(end_at, at_end)
        timer2.start()
        try:
            codes = launcher.wait(duration + RSS_START_S + END_SLACK_S)
        finally:
            timer.cancel()
            timer2.cancel()
            bus.close()
        sent = 0
        for ag in agents:
            f = Path(ag.extra["stats_out"])
            sent += json.loads(f.read_text())["commands"] if f.is_file() else 0
        print("\nprocess            RSS start MiB  RSS end MiB  change")
        flat = True
        for name, r in rss.items():
            s, e = r.get("start"), r.get("end")
            ch = (e - s) / s if s and e else None
            flat &= ch is not None and abs(ch) <= RSS_FLAT
            print(f"{name:<18} {s / 1024 if s else float('nan'):>13.1f}  {e / 1024 if e else float('nan'):>11.1f}  "
                  f"{'' if ch is None else f'{100 * ch:+.1f} %'}")
        lost = sent - mon.commands
        print(f"\ncommands sent by the agents {sent}, received by the monitor {mon.commands}: lost {lost}")
        print("\nminute  round trips  p50 ms  p99 ms")
        per_minute = {}
        for m in sorted(mon.rtt):
            v = sorted(mon.rtt[m])
            per_minute[m + 1] = {"n": len(v), "p50_ms": percentile(v, 50), "p99_ms": percentile(v, 99)}
            print(f"{m + 1:>6}  {len(v):>11}  {per_minute[m + 1]['p50_ms']:>6.2f}  {per_minute[m + 1]['p99_ms']:>6.2f}")
        ok = flat and lost == 0 and set(codes.values()) <= {0}
        print(json.dumps({"minutes": a.minutes, "rss_kib": rss, "rss_flat": flat, "commands_sent": sent,
                          "commands_received": mon.commands, "commands_lost": lost, "rtt_per_minute": per_minute,
                          "exit_codes": codes, "ok": ok}))
        return 0 if ok else 1
    finally:
        shutil.rmtree(run, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
