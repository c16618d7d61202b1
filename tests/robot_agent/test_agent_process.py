"""Agents as processes over real Zenoh on loopback with the field-server process.

* a trained agent reaches the ball, and the agents read each other's
  team-world messages;
* an agent killed with SIGKILL leaves a readable casebase holding every case
  it had retained;
* a malformed perception is dropped and counted, the agent keeps answering.
"""

from __future__ import annotations

import json
import math
import signal
import threading
import time

from field_server.sim import FieldSimulation
from robot_agent.brain import AiboBrain
from robot_agent.cbr import Casebase, Provenance
from team_runtime import codec
from team_runtime import messages as M
from team_runtime.bus import BusConfig, ZenohBus
from team_runtime.keys import Keys
from team_runtime.specs import load_pitch, load_robot

from conftest import wait_for

ROBOT = load_robot("aibo-ers7")
PITCH = load_pitch("four-legged")


def train_casebase(path, seeds=range(1, 9)) -> int:
    """Demonstrate ball seeking in-process (fast), return the number of cases after the vote."""
    brain = AiboBrain(ROBOT, PITCH, "blue", 1, mode="demonstrate", casebase=path)
    for scenario in ("p1_ball_alone", "p1_ball_rival_mate"):
        for seed in seeds:
            sim = FieldSimulation(scenario=scenario, seed=seed)
            brain.reset()
            for _ in range(10 * 30):
                p = sim.perceptions()[("blue", 1)]
                sim.step({("blue", 1): brain.step(p, sim.state)})
    brain.close()
    cb = Casebase.open(path, "seek_ball")
    n = len(cb)
    cb.close()
    return n


class Watcher:
    """A client session of the test that watches truth and team-world messages."""

    def __init__(self, field: str, port: int):
        self.bus = ZenohBus(BusConfig.client_of(port))
        self.keys = Keys(field)
        self.truth: M.Truth | None = None
        self.worlds: dict[int, M.TeamWorld] = {}
        self.bus.subscribe(self.keys.truth(), self._truth)
        self.bus.subscribe(self.keys.team_worlds("blue"), self._world)

    def _truth(self, key, payload):
        self.truth = codec.decode(payload, M.Truth)

    def _world(self, key, payload):
        tw = codec.decode(payload, M.TeamWorld)
        self.worlds[tw.number] = tw

    def distance(self, team="blue", number=1) -> float:
        t = self.truth
        if t is None:
            return math.inf
        r = next(x for x in t.robots if (x.team, x.number) == (team, number))
        return math.hypot(r.pose.x - t.ball_x, r.pose.y - t.ball_y)

    def close(self):
        self.bus.close()


def _field(procs, port, field, scenario, seed, agents, *extra):
    return procs.cli("field", "--field", field, "--scenario", scenario, "--mode", "lockstep", "--seed", str(seed),
                     "--port", str(port), "--wait-agents", str(agents), "--log-level", "WARNING", *extra)


def _agent(procs, port, field, number, mode, casebase=None, stats=None, team="blue"):
    args = ["agent", "--field", field, "--team", team, "--number", str(number), "--mode", mode, "--port", str(port), "--log-level", "WARNING"]
    if casebase:
        args += ["--casebase", str(casebase)]
    if stats:
        args += ["--stats-out", str(stats)]
    return procs.cli(*args)


def test_trained_agent_reaches_the_ball_and_mates_share_their_world(procs, free_port, tmp_path):
    cb1 = tmp_path / "blue-1.sqlite"
    assert train_casebase(cb1) > 20
    field = "t-reach"
    fp = _field(procs, free_port, field, "p1_ball_rival_mate", 11, 2)
    a1 = _agent(procs, free_port, field, 1, "play", cb1, tmp_path / "a1.json")
    a2 = _agent(procs, free_port, field, 2, "expert", None, tmp_path / "a2.json")
    w = Watcher(field, free_port)
    try:
        assert wait_for(lambda: w.distance() < 0.28, timeout=120), f"blue/1 did not reach the ball: {w.distance():.2f} m, truth {w.truth}"
        assert w.truth.sim_time < 30.0
        assert wait_for(lambda: {1, 2} <= set(w.worlds), timeout=30)
        me = w.worlds[1]
        tr = next(r for r in w.truth.robots if (r.team, r.number) == ("blue", 1))
        assert math.hypot(me.pose.x - tr.pose.x, me.pose.y - tr.pose.y) < 0.5  # its own pose estimate is sane
        stats = json.loads(w.bus.query(w.keys.ctl("stats"), None, timeout=10)[0][1])
        rtt = stats["command_rtt_ms"]  # perception published -> its command back, at the field server
        assert rtt["count"] > 0 and 0 < rtt["p50"] <= rtt["p99"]
        assert stats["rejected_total"] == 0
    finally:
        w.close()
    for a in (a1, a2):
        assert procs.stop(a) == 0  # SIGTERM: clean exit
    assert procs.stop(fp) == 0
    s1, s2 = (json.loads((tmp_path / f"a{i}.json").read_text()) for i in (1, 2))
    assert s1["team_worlds_in"] > 0 and s2["team_worlds_in"] > 0
    # the perceptions carry their tick's clock: the clock subscription closed after the first of them
    for s in (s1, s2):  # without it an agent takes one clock message per command
        assert s["commands"] >= 30 and 10 * s["clocks_in"] < s["commands"], (s["commands"], s["clocks_in"])
    assert s1["brain"]["counts"].get("mate_messages", 0) > 0  # the world model accepted the mate's messages
    assert s1["commands"] > 0 and s1["rejected"] == {}


def test_sigkill_leaves_every_retained_case(procs, free_port, tmp_path):
    """An agent SIGKILLed while it retains cases (a demonstration: one committed case every 0.25 s) keeps them all."""
    cb = tmp_path / "taught.sqlite"
    field = "t-kill"
    fp = _field(procs, free_port, field, "p1_ball_rival", 5, 1, "--duration", "600", "--mode", "realtime")
    ag = _agent(procs, free_port, field, 1, "demonstrate", cb)

    def case_ids() -> set[int]:
        if not cb.exists():
            return set()
        try:
            c = Casebase.open(cb, "seek_ball")  # a reader beside the writer: safe (one connection per process)
        except Exception:
            return set()
        try:
            return {x.id for x in c}
        finally:
            c.close()

    assert wait_for(lambda: len(case_ids()) >= 20, 120), "the demonstration retained fewer than 20 cases in 120 s"
    before = case_ids()
    procs.stop(ag, sig=signal.SIGKILL)
    after = Casebase.open(cb, "seek_ball")
    try:
        kept = {c.id for c in after}
        assert before <= kept  # every case committed before the kill is there
        assert all(c.provenance is Provenance.DEMONSTRATION for c in after)
    finally:
        after.close()
    procs.stop(fp)


def test_agent_drops_malformed_perceptions_and_keeps_answering(procs, free_port, tmp_path):
    field = "t-bad"
    router = ZenohBus(BusConfig.embedded_router(free_port))
    stats = tmp_path / "a.json"
    ag = _agent(procs, free_port, field, 1, "play", None, stats)
    k = Keys(field)
    got: list[M.Command] = []
    router.subscribe(k.command("blue", 1), lambda key, p: got.append(codec.decode(p, M.Command)))
    up = threading.Event()
    router.watch_liveliness(k.agent_alive("blue", 1), lambda key, alive: alive and up.set())
    try:
        assert up.wait(60)
        pub = router.publisher(k.perception("blue", 1), reliable=True)
        good = M.Perception(tick=0, sim_time=0.0, team="blue", number=1, head_pan=0.0, head_nod=0.3, odom_dx=0.0, odom_dy=0.0,
                            odom_dtheta=0.0, pose=M.Pose2D(0.0, 0.0, 0.0), objects=(M.CameraObject(M.ObjectKind.BALL, 0.5, 0.6, 0.02),))
        pub.put(b"\x01\x02garbage")
        pub.put(codec.encode(good)[:-3])
        for tick in range(5):
            pub.put(codec.encode(M.Perception(**{**{f: getattr(good, f) for f in good.__slots__}, "tick": tick, "sim_time": tick / 30})))
            assert wait_for(lambda: len(got) > tick, timeout=20)
        assert [c.tick for c in got] == [0, 1, 2, 3, 4]  # exactly one command per tick
    finally:
        procs.stop(ag)
        router.close()
    s = json.loads(stats.read_text())
    assert sum(s["rejected"].values()) == 2


def test_agent_drops_a_forged_far_ahead_tick_and_perceptions_of_another_robot(procs, free_port, tmp_path):
    """A perception of tick 2**53 is dropped, never adopted (the agent keeps answering); one naming blue/2 is not answered."""
    field = "t-forged"
    router = ZenohBus(BusConfig.embedded_router(free_port))
    stats = tmp_path / "a.json"
    ag = _agent(procs, free_port, field, 1, "play", None, stats)
    k = Keys(field)
    got: list[M.Command] = []
    router.subscribe(k.command("blue", 1), lambda key, p: got.append(codec.decode(p, M.Command)))
    up = threading.Event()
    router.watch_liveliness(k.agent_alive("blue", 1), lambda key, alive: alive and up.set())
    try:
        assert up.wait(60)
        clock = router.publisher(k.clock(), reliable=True)
        pub = router.publisher(k.perception("blue", 1), reliable=True)
        base = M.Perception(tick=0, sim_time=0.0, team="blue", number=1, head_pan=0.0, head_nod=0.3, odom_dx=0.0, odom_dy=0.0,
                            odom_dtheta=0.0, pose=M.Pose2D(0.0, 0.0, 0.0), objects=(M.CameraObject(M.ObjectKind.BALL, 0.5, 0.6, 0.02),))

        def perception(**kw):
            return codec.encode(M.Perception(**{**{f: getattr(base, f) for f in base.__slots__}, **kw}))

        for tick in range(6):
            clock.put(codec.encode(M.Clock(tick=tick, sim_time=tick / 30, state=M.GameState.PLAYING, lockstep=True)))
            if tick == 2:
                pub.put(perception(tick=2**53, sim_time=tick / 30))  # forged: far ahead of the clock
                pub.put(perception(tick=tick, sim_time=tick / 30, number=2))  # names another robot
            pub.put(perception(tick=tick, sim_time=tick / 30))
            assert wait_for(lambda: len(got) > tick, timeout=20), [c.tick for c in got]
        time.sleep(0.3)
        assert [c.tick for c in got] == [0, 1, 2, 3, 4, 5]  # every real tick answered, nothing else
        assert all((c.team, c.number) == ("blue", 1) for c in got)
    finally:
        procs.stop(ag)
        router.close()
    s = json.loads(stats.read_text())
    assert s["dropped_tick_ahead"] == 1 and s["dropped_foreign_robot"] == 1


def test_with_a_field_key_unsigned_or_badly_signed_perceptions_are_dropped_and_counted(procs, free_port, tmp_path):
    """A forged perception (valid encoding, no tag / a tag of another run's key) is dropped; real ones are answered."""
    from team_runtime.signing import Signer, load_key_file, new_key_file

    field = "t-signed"
    key_file = new_key_file(tmp_path / "field.key")
    signer = load_key_file(key_file)
    other = Signer(bytes(range(32)))  # another session's key
    router = ZenohBus(BusConfig.embedded_router(free_port))
    stats = tmp_path / "a.json"
    ag = procs.cli("agent", "--field", field, "--team", "blue", "--number", "1", "--mode", "play", "--port", str(free_port),
                   "--log-level", "WARNING", "--stats-out", str(stats), "--field-key", str(key_file))
    k = Keys(field)
    got: list[M.Command] = []
    tags: list[bool] = []

    def on_cmd(key, payload, att):
        got.append(codec.decode(payload, M.Command))
        tags.append(signer.check(key, payload, att))

    router.subscribe(k.command("blue", 1), on_cmd, with_attachment=True)
    up = threading.Event()
    router.watch_liveliness(k.agent_alive("blue", 1), lambda key, alive: alive and up.set())
    try:
        assert up.wait(60)
        pk = k.perception("blue", 1)
        pub = router.publisher(pk, reliable=True)
        base = M.Perception(tick=0, sim_time=0.0, team="blue", number=1, head_pan=0.0, head_nod=0.3, odom_dx=0.0, odom_dy=0.0,
                            odom_dtheta=0.0, pose=M.Pose2D(0.0, 0.0, 0.0), objects=(M.CameraObject(M.ObjectKind.BALL, 0.5, 0.6, 0.02),))
        for tick in range(5):
            body = codec.encode(M.Perception(**{**{f: getattr(base, f) for f in base.__slots__}, "tick": tick, "sim_time": tick / 30}))
            if tick == 2:
                ahead = codec.encode(M.Perception(**{**{f: getattr(base, f) for f in base.__slots__}, "tick": 3, "sim_time": 0.1}))
                pub.put(ahead)  # no signature
                pub.put(ahead, attachment=other.tag(pk, ahead))  # signed by another run
                pub.put(ahead, attachment=signer.tag(k.perception("blue", 2), ahead))  # our key, another robot's key expression
            pub.put(body, attachment=signer.tag(pk, body))
            assert wait_for(lambda: len(got) > tick, timeout=20), [c.tick for c in got]
        time.sleep(0.3)
        assert [c.tick for c in got] == [0, 1, 2, 3, 4]  # every real tick answered once, the forged tick 3 never
        assert all(tags)  # and the agent's commands are signed with the run's key
    finally:
        procs.stop(ag)
        router.close()
    s = json.loads(stats.read_text())
    assert s["unsigned"] == {k.perception("blue", 1): 3}
