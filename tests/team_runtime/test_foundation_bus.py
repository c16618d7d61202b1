"""Keys, the fake bus, the lockstep protocol (fake clock, fake bus, real Zenoh), the CLI."""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import signal
import time

import pytest

from team_runtime import codec, keys
from team_runtime import messages as M
from team_runtime.bus import BusConfig, BusError, FakeBus, FakeNetwork, ZenohBus, keyexpr_matches
from team_runtime.apps.cli import SUBCOMMANDS
from team_runtime.lockstep import Answer, LockstepCoordinator, LockstepParticipant, Watchdog


def test_keys_build_and_parse_round_trip():
    k = keys.Keys("pitch1")
    assert k.perception("blue", 3) == "rc/pitch1/robot/blue/3/perception"
    assert k.command("red", 1) == "rc/pitch1/robot/red/1/cmd"
    assert k.team_world("blue", 2) == "rc/pitch1/team/blue/2/world"
    assert k.clock() == "rc/pitch1/clock"
    assert k.ctl("reset") == "rc/pitch1/ctl/reset"
    assert k.agent_alive("blue", 4) == "rc/pitch1/alive/agent/blue/4"
    info = keys.parse(k.command("red", 1))
    assert (info.field, info.kind, info.team, info.number) == ("pitch1", "cmd", "red", 1)
    info = keys.parse(k.agent_alive("blue", 4))
    assert (info.kind, info.team, info.number) == ("alive", "blue", 4)
    assert keyexpr_matches(k.all_commands(), k.command("red", 1))
    assert not keyexpr_matches(k.all_commands(), k.perception("red", 1))
    assert keyexpr_matches(k.all_alive(), k.agent_alive("blue", 4))


@pytest.mark.parametrize("bad", ["rc", "xx/f/clock", "rc/f/robot/blue/x/cmd", "rc/f/robot/blue/1/kick", "rc/f/what"])
def test_parse_rejects_foreign_keys(bad):
    with pytest.raises(keys.KeyExprError):
        keys.parse(bad)


def test_keys_reject_bad_segments():
    with pytest.raises(keys.KeyExprError, match="team"):
        keys.Keys("f").command("Blue/1", 1)
    with pytest.raises(keys.KeyExprError, match="number"):
        keys.Keys("f").command("blue", 0)
    with pytest.raises(keys.KeyExprError, match="field"):
        keys.Keys("a/b")


def test_fake_bus_records_delivers_and_injects():
    net = FakeNetwork()
    a, b = FakeBus(net), FakeBus(net)
    got = []
    b.subscribe("rc/f/robot/*/*/cmd", lambda k, p: got.append((k, p)))
    a.publisher("rc/f/robot/blue/1/cmd", reliable=True).put(b"x")
    a.publisher("rc/f/truth", reliable=False).put(b"t")
    assert got == [("rc/f/robot/blue/1/cmd", b"x")]
    assert a.published == [("rc/f/robot/blue/1/cmd", b"x"), ("rc/f/truth", b"t")]
    assert a.reliability == {"rc/f/robot/blue/1/cmd": True, "rc/f/truth": False}
    b.inject("rc/f/robot/red/2/cmd", b"y")  # scripted input
    assert got[-1] == ("rc/f/robot/red/2/cmd", b"y")
    b.queryable("rc/f/ctl/stats", lambda k, p: b"{}")
    assert a.query("rc/f/ctl/stats") == [("rc/f/ctl/stats", b"{}")]
    seen = []
    a.watch_liveliness("rc/f/alive/**", lambda k, alive: seen.append((k, alive)))
    tok = b.declare_token("rc/f/alive/agent/blue/1")
    tok.close()
    assert seen == [("rc/f/alive/agent/blue/1", True), ("rc/f/alive/agent/blue/1", False)]
    b.close()
    with pytest.raises(BusError):
        b.publisher("rc/f/x", reliable=True)


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_lockstep_participant_that_never_answers_costs_a_miss_per_tick():
    clock = FakeClock()
    co = LockstepCoordinator(deadline_s=0.05, clock=clock)
    co.register("good")
    co.register("silent")
    for k in range(3):
        co.begin(k)
        assert co.answer("good", k) is Answer.ON_TIME
        assert not co.complete()
        clock.t += 0.06
        assert co.time_left() == 0.0
        rep = co.finish()
        assert rep.missed == {"silent"} and rep.answered == {"good"} and rep.timed_out
    assert co.misses == {"silent": 3}


def test_lockstep_late_answer_counted_not_applied():
    clock = FakeClock()
    co = LockstepCoordinator(deadline_s=0.05, clock=clock)
    co.register("slow")
    co.begin(0)
    clock.t += 0.1
    assert co.finish().missed == {"slow"}
    co.begin(1)
    assert co.answer("slow", 0) is Answer.LATE  # the answer to tick 0 arrives during tick 1
    assert not co.complete()
    assert co.answer("slow", 1) is Answer.ON_TIME
    assert co.answer("slow", 1) is Answer.DUPLICATE
    assert co.answer("stranger", 1) is Answer.UNKNOWN
    assert co.complete() and not co.finish().timed_out
    assert co.counts[Answer.LATE] == 1 and co.misses == {"slow": 1}


def test_lockstep_ticks_must_increase_and_deadline_positive():
    co = LockstepCoordinator(0.1)
    co.begin(5)
    with pytest.raises(ValueError):
        co.begin(5)
    with pytest.raises(ValueError):
        LockstepCoordinator(0)


def test_participant_answers_once_and_skips_stale_ticks():
    p = LockstepParticipant()
    assert p.on_tick(0)
    assert not p.on_tick(0)
    assert not p.on_tick(1, newest_seen=2)
    assert p.on_tick(2, newest_seen=2)
    assert p.skipped == 1


def test_watchdog_expires_silent_robots():
    clock = FakeClock()
    w = Watchdog(0.5, clock=clock)
    w.feed("a")
    w.feed("b")
    clock.t = 0.4
    w.feed("a")
    clock.t = 0.8
    assert w.expired() == {"b"}
    assert w.expired(among=["a", "c"]) == {"c"}


def _run_field_side(bus, keyset, deadline, ticks, participants):
    """A minimal field loop over any Bus: publish tick k, wait for commands."""
    inbox: queue.Queue = queue.Queue()
    bus.subscribe(keyset.all_commands(), lambda k, p: inbox.put((k, p)))
    co = LockstepCoordinator(deadline)
    for p in participants:
        co.register(p)
    clock_pub = bus.publisher(keyset.clock(), reliable=True)
    reports = []

    def on_item(item):
        key, payload = item
        cmd = codec.decode(payload, M.Command)
        co.answer((cmd.team, cmd.number), cmd.tick)

    def next_item(timeout):
        try:
            return inbox.get(timeout=timeout)
        except queue.Empty:
            return None

    for k in range(ticks):
        co.begin(k)
        clock_pub.put(codec.encode(M.Clock(tick=k, sim_time=k / 30, state=M.GameState.PLAYING, lockstep=True)))
        reports.append(co.wait(next_item, on_item))
    return co, reports


def _participant(bus, keyset, team, number, delay_s=0.0):
    pub = bus.publisher(keyset.command(team, number), reliable=True)
    part = LockstepParticipant()

    def on_clock(key, payload):
        clk = codec.decode(payload, M.Clock)
        if part.on_tick(clk.tick):
            if delay_s:
                time.sleep(delay_s)
            pub.put(codec.encode(M.Command(tick=clk.tick, team=team, number=number, forward=0.1, strafe=0.0, turn=0.0, head_pan=0.0, head_nod=0.0)))

    bus.subscribe(keyset.clock(), on_clock)


def test_lockstep_over_fake_bus():
    net = FakeNetwork()
    field, agent = FakeBus(net), FakeBus(net)
    ks = keys.Keys("f")
    _participant(agent, ks, "blue", 1)
    co, reports = _run_field_side(field, ks, 0.05, 5, [("blue", 1), ("red", 1)])
    assert all(r.answered == {("blue", 1)} for r in reports)
    assert co.misses == {("red", 1): 5}


def test_lockstep_over_real_zenoh(free_port):
    ks = keys.Keys("lz")
    field = ZenohBus(BusConfig.embedded_router(free_port))
    agent = ZenohBus(BusConfig.client_of(free_port))
    try:
        _participant(agent, ks, "blue", 1)
        _participant(agent, ks, "blue", 2, delay_s=0.3)  # answers after the deadline
        time.sleep(0.5)
        co, reports = _run_field_side(field, ks, 0.15, 4, [("blue", 1), ("blue", 2)])
        assert all(("blue", 1) in r.answered for r in reports)
        assert co.misses[("blue", 2)] >= 3
        assert co.misses[("blue", 1)] == 0
    finally:
        agent.close()
        field.close()


def test_two_process_ping_over_zenoh_on_loopback(procs, free_port):
    p = procs.cli("ping", "--count", "50", "--port", str(free_port), "--log-level", "WARNING")
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    result = json.loads(out.strip().splitlines()[-1])
    assert result["answered"] == 50 and result["lost"] == 0
    assert result["echo_exit"] == 0  # the echo process ended cleanly on SIGTERM
    assert 0 < result["rtt_p50_us"] <= result["rtt_p99_us"]


def test_client_to_missing_router_fails_with_clear_error(free_port, monkeypatch):
    import team_runtime.bus as busmod

    monkeypatch.setattr(busmod, "CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(BusError, match=f"127.0.0.1:{free_port}"):
        ZenohBus(BusConfig.client_of(free_port))


def test_bus_config_validation(tmp_path):
    with pytest.raises(BusError, match="mode"):
        BusConfig(mode="hub")
    with pytest.raises(BusError, match="does not exist"):
        BusConfig.from_file(tmp_path / "nope.json5")


def test_cli_help_lists_subcommands_and_each_has_help():
    root = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "--help"], capture_output=True, text=True, timeout=60)
    assert root.returncode == 0
    for name in SUBCOMMANDS:
        assert name in root.stdout
    for name in SUBCOMMANDS:
        sub = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", name, "--help"], capture_output=True, text=True, timeout=120)
        assert sub.returncode == 0, f"{name}: {sub.stderr}"
        assert f"team-runtime {name}" in sub.stdout


def test_coordinator_names_who_has_not_answered():
    from team_runtime.lockstep import LockstepCoordinator

    c = LockstepCoordinator(5.0)
    for rid in (("blue", 1), ("red", 1)):
        c.register(rid)
    c.begin(7)
    assert c.unanswered() == {("blue", 1), ("red", 1)}
    c.answer(("blue", 1), 7)
    assert c.unanswered() == {("red", 1)} and not c.complete()


_THREADS_PROBE = """
import os, sys, time
from team_runtime.bus import BusConfig, ZenohBus
bus = ZenohBus(BusConfig.embedded_router(int(sys.argv[1])))
got = []
bus.subscribe("probe/x", lambda key, payload: got.append(payload))
pub = bus.publisher("probe/x", reliable=True)
deadline = time.monotonic() + 10.0
while not got and time.monotonic() < deadline:
    pub.put(b"ping")
    time.sleep(0.05)
print(os.environ["ZENOH_RUNTIME"], len(os.listdir("/proc/self/task")), len(got) > 0, sep="|")
bus.close()
"""


def test_zenoh_runs_on_one_thread_unless_the_user_says_otherwise(procs, free_port):
    """A Zenoh bus hands Zenoh's runtimes to one worker (ZENOH_RUNTIME), which runs fewer threads
    than Zenoh's own defaults ("()"); a ZENOH_RUNTIME of the user's own is kept."""
    from team_runtime.bus import ZENOH_RUNTIME

    threads = {}
    for user_value in (None, "()"):
        env = {k: v for k, v in os.environ.items() if k != "ZENOH_RUNTIME"}
        if user_value is not None:
            env["ZENOH_RUNTIME"] = user_value
        p = procs.start("-c", _THREADS_PROBE, str(free_port), env=env)
        out, err = p.communicate(timeout=60)
        assert p.returncode == 0, err
        value, n, delivered = out.strip().splitlines()[-1].split("|")
        assert delivered == "True"  # the Zenoh session works
        assert value == (ZENOH_RUNTIME if user_value is None else user_value)
        threads[value] = int(n)
    assert threads[ZENOH_RUNTIME] < threads["()"], threads


def test_a_signal_during_a_query_is_handled_at_once_not_after_the_query(free_port):
    """Ctrl-C or SIGTERM while a command waits for replies: the process acts on it within a poll, not at the time-out."""
    field = ZenohBus(BusConfig.embedded_router(free_port))
    agent = ZenohBus(BusConfig.client_of(free_port))

    def slow(key: str, payload: bytes | None) -> bytes:
        time.sleep(1.0)  # a replier that takes its time
        return b"late"

    class Interrupted(Exception):
        pass

    def on_alarm(signum, frame):
        raise Interrupted

    field.queryable("q/slow", slow)
    old = signal.signal(signal.SIGALRM, on_alarm)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.3)
        t0 = time.monotonic()
        with pytest.raises(Interrupted):
            agent.query("q/slow", timeout=5.0)
        assert time.monotonic() - t0 < 0.8
        assert agent.query("q/slow", timeout=5.0) == [("q/slow", b"late")]  # and a query that is let be gets its reply
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)
        agent.close()
        field.close()


def test_a_signal_while_a_session_opens_is_handled_at_once(monkeypatch, free_port):
    """Zenoh's open blocks in native code for as long as the router takes to admit the session; a Ctrl-C then acts at once."""
    import zenoh

    def slow_open(conf):
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})  # like native code: no handler runs in it
        try:
            time.sleep(1.5)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        raise RuntimeError("no router")

    class Interrupted(BaseException):  # as KeyboardInterrupt: not one of the errors a retry absorbs
        pass

    def on_alarm(signum, frame):
        raise Interrupted

    monkeypatch.setattr(zenoh, "open", slow_open)
    old = signal.signal(signal.SIGALRM, on_alarm)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.3)
        t0 = time.monotonic()
        with pytest.raises(Interrupted):
            ZenohBus(BusConfig.client_of(free_port))
        assert time.monotonic() - t0 < 0.8
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)
