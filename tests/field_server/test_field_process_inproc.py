"""The field-server loop on an in-process FakeBus: lockstep deadline and misses, realtime watchdog."""

from __future__ import annotations

import argparse
import threading

from field_server import process
from team_runtime import codec
from team_runtime import messages as M
from team_runtime.bus import FakeBus, FakeNetwork
from team_runtime.keys import Keys


def make_args(*argv: str) -> argparse.Namespace:
    ap = argparse.ArgumentParser()
    ap.add_argument("--log-level", default="WARNING")
    process.add_arguments(ap)
    return ap.parse_args(list(argv))


def start(args, net):
    proc = process.FieldProcess(args, bus=FakeBus(net))
    th = threading.Thread(target=proc.run, daemon=True)
    return proc, th


def test_lockstep_never_steps_without_an_agent_a_missed_deadline_ends_the_run_with_an_error_naming_it(caplog):
    net = FakeNetwork()
    keys = Keys("fk")
    agent = FakeBus(net)
    answered = []

    def on_perception(key, payload):
        p = codec.decode(payload, M.Perception)
        if p.tick <= 2:  # answer ticks 0..2, then fall silent
            answered.append(p.tick)
            agent.publisher(keys.command("blue", 1), reliable=True).put(codec.encode(M.Command(p.tick, "blue", 1, 0.25, 0.0, 0.0, 0.0, 0.0)))

    agent.subscribe(keys.perception("blue", 1), on_perception)
    truths = []
    agent.subscribe(keys.truth(), lambda k, p: truths.append(codec.decode(p, M.Truth)))
    args = make_args("--field", "fk", "--pitch", "spl", "--robots", "blue/1:nao", "--deadline", "0.05", "--ticks", "20", "--wait-agents", "1")
    proc, th = start(args, net)
    rc = []
    th = threading.Thread(target=lambda: rc.append(proc.run()), daemon=True)
    th.start()
    token = agent.declare_token(keys.agent_alive("blue", 1))
    th.join(30)
    assert not th.is_alive()
    token.close()
    st = proc.stats()
    assert answered == [0, 1, 2]
    assert rc == [process.EXIT_MISSED]
    assert st["total_ticks"] == 3 and st["misses"] == {"blue/1": 1} and st["commands"] == 3
    assert "blue/1" in st["failure"] and "tick 3" in st["failure"]
    assert any(r.levelname == "ERROR" and "blue/1" in r.getMessage() for r in caplog.records)
    assert [t.tick for t in truths] == [0, 1, 2, 3]  # tick 3 was published, never stepped


def test_a_run_of_n_ticks_publishes_exactly_the_n_ticks_it_steps():
    net = FakeNetwork()
    keys = Keys("fk")
    agent = FakeBus(net)
    pub = agent.publisher(keys.command("blue", 1), reliable=True)
    seen = []

    def on_perception(key, payload):
        p = codec.decode(payload, M.Perception)
        seen.append(p.tick)
        pub.put(codec.encode(M.Command(p.tick, "blue", 1, 0.0, 0.0, 0.0, 0.0, 0.0)))

    agent.subscribe(keys.perception("blue", 1), on_perception)
    proc, th = start(make_args("--field", "fk", "--pitch", "spl", "--robots", "blue/1:nao", "--ticks", "7", "--wait-agents", "1"), net)
    th.start()
    token = agent.declare_token(keys.agent_alive("blue", 1))
    th.join(30)
    token.close()
    assert seen == list(range(7)) and proc.stats()["total_ticks"] == 7


def test_every_perception_carries_the_clock_its_tick_published():
    net = FakeNetwork()
    keys = Keys("fk")
    agent = FakeBus(net)
    pubs = {n: agent.publisher(keys.command("blue", n), reliable=True) for n in (1, 2)}
    clocks, perceptions = {}, []

    def on_perception(key, payload):
        p = codec.decode(payload, M.Perception)
        perceptions.append(p)
        pubs[p.number].put(codec.encode(M.Command(p.tick, "blue", p.number, 0.1, 0.0, 0.0, 0.0, 0.0)))

    def on_clock(key, payload):
        c = codec.decode(payload, M.Clock)
        clocks[c.tick] = c

    agent.subscribe(keys.clock(), on_clock)
    for n in (1, 2):
        agent.subscribe(keys.perception("blue", n), on_perception)
    proc, th = start(make_args("--field", "fk", "--pitch", "spl", "--robots", "blue/1:nao", "blue/2:nao", "--ticks", "5", "--wait-agents", "2"), net)
    th.start()
    tokens = [agent.declare_token(keys.agent_alive("blue", n)) for n in (1, 2)]
    th.join(30)
    for t in tokens:
        t.close()
    assert proc.stats()["total_ticks"] == 5
    assert sorted((p.tick, p.number) for p in perceptions) == [(t, n) for t in range(5) for n in (1, 2)]
    for p in perceptions:
        assert p.clock == clocks[p.tick] and p.clock.sim_time == p.sim_time
        assert p.clock.lockstep and [(r.team, r.number) for r in p.clock.agents] == [("blue", 1), ("blue", 2)]


def test_a_driver_answers_every_tick_and_resets_or_ends_the_run_at_the_tick_it_chose():
    import json

    net = FakeNetwork()
    keys = Keys("fd")
    agent, drv = FakeBus(net), FakeBus(net)
    pub = agent.publisher(keys.command("blue", 1), reliable=True)
    agent.subscribe(keys.perception("blue", 1),
                    lambda k, p: pub.put(codec.encode(M.Command(codec.decode(p, M.Perception).tick, "blue", 1, 0.0, 0.0, 0.0, 0.0, 0.0))))
    answer = drv.publisher(keys.driver("test"), reliable=True)
    seen = []

    def on_truth(key, payload):  # a driver: step to tick 4, reset there, step to tick 2 of the new episode, end
        t = codec.decode(payload, M.Truth)
        seen.append(t.tick)
        if len(seen) == 5:
            answer.put(json.dumps({"tick": t.tick, "do": "reset", "scenario": None, "seed": 9}).encode())
        elif len(seen) == 8:
            answer.put(json.dumps({"tick": t.tick, "do": "end"}).encode())
        else:
            answer.put(json.dumps({"tick": t.tick, "do": "step"}).encode())

    drv.subscribe(keys.truth(), on_truth)
    proc, _ = start(make_args("--field", "fd", "--pitch", "spl", "--robots", "blue/1:nao", "--wait-agents", "1", "--driver", "test", "--deadline", "5"), net)
    rc = []
    th = threading.Thread(target=lambda: rc.append(proc.run()), daemon=True)
    th.start()
    token = agent.declare_token(keys.agent_alive("blue", 1))
    assert not seen  # the field waits for the driver before tick 0
    dtoken = drv.declare_token(keys.alive("driver", "test"))
    th.join(30)
    token.close()
    dtoken.close()
    assert rc == [0]
    assert seen == [0, 1, 2, 3, 4, 0, 1, 2]
    st = proc.stats()
    assert st["total_ticks"] == 6 and st["episode"] == 2 and st["seed"] == 9 and st["misses"] == {}


def test_realtime_halts_a_robot_whose_commands_stop():
    net = FakeNetwork()
    keys = Keys("rt")
    agent = FakeBus(net)
    truths = []
    agent.subscribe(keys.truth(), lambda k, p: truths.append(codec.decode(p, M.Truth)))
    args = make_args("--field", "rt", "--pitch", "spl", "--robots", "blue/1:nao", "--mode", "realtime", "--speed", "4",
                     "--watchdog", "0.25", "--ticks", "240")
    proc, th = start(args, net)
    token = agent.declare_token(keys.agent_alive("blue", 1))
    th.start()
    agent.publisher(keys.command("blue", 1), reliable=True).put(codec.encode(M.Command(0, "blue", 1, 0.25, 0.0, 0.0, 0.0, 0.0)))
    th.join(60)
    assert not th.is_alive()
    token.close()
    xs = [t.robots[0].pose.x for t in truths]
    walked = xs[-1] - xs[0]
    # 240 ticks = 8 simulated s: walking all the way would cover about 1.9 m
    assert 0.02 < walked < 1.0
    assert xs[-1] == xs[-30]  # standing at the end
    assert proc.stats()["mode"] == "realtime"


def test_commands_naming_another_robot_or_a_tick_ahead_of_the_field_are_dropped_and_counted():
    net = FakeNetwork()
    keys = Keys("fk")
    agent = FakeBus(net)
    pub = agent.publisher(keys.command("blue", 1), reliable=True)
    seen = []

    def on_perception(key, payload):
        p = codec.decode(payload, M.Perception)
        seen.append(p.tick)
        pub.put(codec.encode(M.Command(2**53, "blue", 1, 1.0, 0.0, 0.0, 0.0, 0.0)))  # far ahead: dropped
        pub.put(codec.encode(M.Command(p.tick, "blue", 2, 1.0, 0.0, 0.0, 0.0, 0.0)))  # another robot on our key
        pub.put(codec.encode(M.Command(p.tick, "blue", 1, 0.0, 0.0, 0.0, 0.0, 0.0)))  # the real answer

    agent.subscribe(keys.perception("blue", 1), on_perception)
    args = make_args("--field", "fk", "--pitch", "spl", "--robots", "blue/1:nao", "blue/2:nao", "--deadline", "1.0", "--ticks", "5", "--wait-agents", "1")
    proc, th = start(args, net)
    th.start()
    token = agent.declare_token(keys.agent_alive("blue", 1))
    th.join(30)
    assert not th.is_alive()
    token.close()
    st = proc.stats()
    assert st["total_ticks"] == 5 and st["misses"] == {}
    n = st["total_ticks"]  # the commands of each stepped tick were handled (the final tick's may not be)
    assert proc.counts["dropped_tick_ahead"] == n and proc.counts["on_time"] == n and st["early"] == 0
    assert st["rejected"] == {keys.command("blue", 1): n}


def _perception_log(agent, keys, robots):
    """Subscribe to the clock and the robots' perceptions; log (what, tick, monotonic time) in arrival order."""
    import time

    log = []
    agent.subscribe(keys.clock(), lambda k, p: log.append(("clock", codec.decode(p, M.Clock).tick, time.monotonic())))
    agent.subscribe(keys.truth(), lambda k, p: log.append(("truth", codec.decode(p, M.Truth).tick, time.monotonic())))
    for team, n in robots:
        agent.subscribe(keys.perception(team, n),
                        lambda k, p, rid=(team, n): log.append((rid, codec.decode(p, M.Perception).tick, time.monotonic())))
    return log


def test_camera_phases_follow_the_roster_slot_within_the_period():
    ids = [("blue", 1), ("blue", 2), ("red", 1), ("red", 2)]
    assert process.camera_phases(ids, 1.0) == {("blue", 1): 0.0, ("blue", 2): 0.25, ("red", 1): 0.5, ("red", 2): 0.75}
    assert set(process.camera_phases(ids, 0.0).values()) == {0.0}
    try:
        process.camera_phases(ids, 1.5)
    except ValueError as exc:
        assert "phase spread" in str(exc)
    else:
        raise AssertionError("a spread above one period was accepted")


def test_realtime_publishes_each_robots_perception_at_its_camera_phase():
    import statistics

    net = FakeNetwork()
    keys = Keys("ph")
    agent = FakeBus(net)
    robots = [("blue", 1), ("blue", 2), ("red", 1), ("red", 2)]
    log = _perception_log(agent, keys, robots)
    # speed 0.5: a frame period of 66.7 ms, phases 0, 16.7, 33.3, 50 ms (field.toml spread 1.0)
    args = make_args("--field", "ph", "--pitch", "spl", "--robots", *(f"{t}/{n}:nao" for t, n in robots),
                     "--mode", "realtime", "--speed", "0.5", "--ticks", "24")
    proc, th = start(args, net)
    th.start()
    th.join(60)
    assert not th.is_alive()
    period = 1.0 / (30.0 * 0.5)
    clock_at = {tick: t for what, tick, t in log if what == "clock"}
    offsets = {rid: [] for rid in robots}
    for what, tick, t in log:
        if what in offsets and tick < 24:  # tick 24 is announced, then the run ends
            offsets[what].append(t - clock_at[tick])
    for slot, rid in enumerate(robots):
        assert len(offsets[rid]) == 24, rid  # every tick's perception went out, tick k after clock k
        phase = slot / len(robots) * period
        med = statistics.median(offsets[rid])
        assert phase - 0.002 <= med <= phase + 0.012, (rid, med, phase)
    # within each tick the perceptions arrive in slot order, the later slots after the tick's truth
    for tick in range(24):
        order = [what for what, k, _ in log if k == tick and what != "clock"]
        assert order == [robots[0], "truth", *robots[1:]], (tick, order)


def test_lockstep_publishes_every_perception_of_a_tick_at_once():
    net = FakeNetwork()
    keys = Keys("pl")
    agent = FakeBus(net)
    robots = [("blue", 1), ("blue", 2), ("red", 1), ("red", 2)]
    log = _perception_log(agent, keys, robots)
    args = make_args("--field", "pl", "--pitch", "spl", "--robots", *(f"{t}/{n}:nao" for t, n in robots),
                     "--deadline", "0.02", "--ticks", "6", "--wait-agents", "0")
    proc, th = start(args, net)
    th.start()
    th.join(60)
    assert not th.is_alive()
    for tick in range(6):
        order = [what for what, k, _ in log if k == tick]
        assert order == ["clock", *robots, "truth"], (tick, order)
