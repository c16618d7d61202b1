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


def test_lockstep_waits_for_the_deadline_counts_misses_and_the_robot_keeps_its_last_command():
    net = FakeNetwork()
    keys = Keys("fk")
    agent = FakeBus(net)
    answered = []

    def on_perception(key, payload):
        p = codec.decode(payload, M.Perception)
        if p.tick == 0:  # answer tick 0 only, then fall silent
            answered.append(p.tick)
            agent.publisher(keys.command("blue", 1), reliable=True).put(codec.encode(M.Command(0, "blue", 1, 0.25, 0.0, 0.0, 0.0, 0.0)))

    agent.subscribe(keys.perception("blue", 1), on_perception)
    truths = []
    agent.subscribe(keys.truth(), lambda k, p: truths.append(codec.decode(p, M.Truth)))
    args = make_args("--field", "fk", "--pitch", "spl", "--robots", "blue/1:nao", "--deadline", "0.03", "--ticks", "20", "--wait-agents", "1")
    proc, th = start(args, net)
    th.start()
    token = agent.declare_token(keys.agent_alive("blue", 1))
    th.join(30)
    assert not th.is_alive()
    token.close()
    st = proc.stats()
    assert answered == [0]
    assert st["total_ticks"] == 20 and st["misses"] == {"blue/1": 19}
    assert st["commands"] == 1
    x0, x1 = truths[0].robots[0].pose.x, truths[-1].robots[0].pose.x
    # the last command (walk at 0.25 m/s) went on for all 20 ticks: ramp at 0.5 m/s^2 then 0.25 m/s
    assert x1 - x0 > 0.05
    assert [t.tick for t in truths] == list(range(21))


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
