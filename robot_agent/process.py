"""``team-runtime agent``: one robot as its own process (a thin adapter over the brain).

Subscribes to its perception, its mates' team-world messages, the referee
and, until its perceptions carry their tick's clock (``Perception.clock``,
schema version 3, which the field server embeds), the clock;
runs the brain (tracker → world model → CBR hierarchy, see
:mod:`robot_agent.brain`); publishes, every few ticks, its own team-world
message and then its command (in lockstep exactly one per perception tick).

Delivery at a defined tick: a mate's team-world message and a referee
collision event of tick k are buffered and handed to the brain just before it
steps on the first perception with a tick > k, in the order (tick, team,
number) resp. (tick, arrival).  The team world goes out before the command,
reliably, so in lockstep it is under way to every mate before the field
publishes tick k + 1.  In lockstep an agent steps on the perception of tick
k + 1 once it also has the clock of tick k + 1 (its game state is the one the
brain gets; the perception's own, or the clock message of that tick from a
field server that does not embed it) and the tick-k messages of every mate
that the clock of tick k names among the tick's agents (``Clock.agents``).
Once a perception has brought its clock the agent closes its clock
subscription: one message less per tick to receive and wake up for (and
subscribes again if a perception comes without one).  A mate's message that came
too late for its tick, or from a robot that tick did not wait for, is dropped
and counted.  So what a mate published at tick k is seen at tick k + 1,
whatever the scheduling.  A malformed message is dropped and counted; SIGTERM
closes the casebase and the session cleanly.  Only this module (and
``team_runtime``) touch Zenoh.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from itertools import islice
from pathlib import Path
from typing import Any

from team_runtime import codec
from team_runtime import config as _config
from team_runtime import messages as M
from team_runtime.bus import BusConfig, add_bus_arguments, config_from_args
from team_runtime.keys import parse
from team_runtime.latency import percentile, percentiles_ms
from team_runtime.lockstep import LockstepParticipant
from team_runtime.node import Node
from team_runtime.options import (
    non_negative_float,
    non_negative_int,
    robot_number,
    team,
)
from team_runtime.signing import KeyFileError, add_key_argument, signed, signer_from_args
from team_runtime.specs import SpecError, load_pitch, load_robot

from .brain import DEMO_BEHAVIOUR, AiboBrain
from .cbr.store import StoreError
from .errors import BrainConfigError
from .hierarchy import HierarchyConfigError
from .nao_brain import NaoBrain
from .schemas import AgentFile

MODES = ("learn", "demonstrate", "play", "expert")
TEAM_WORLD_EVERY = 3  #: publish the team-world message every this many ticks (10 Hz at 30 Hz frames)
IDLE_POLL_S = 0.05
MATE_POLL_S = 0.002  #: inbox wait while a tick waits for a mate's message, s
MATE_WAIT_S = 2.0  #: lockstep: wall seconds a tick waits at most for its clock and its mates' messages (a mate that left)
CLOCKS_KEPT = 8  #: newest clock messages kept to find a perception's own clock by (tick, sim_time)
LATENCY_WINDOW = 100_000  #: brain step times kept for the statistics (about 55 min at 30 Hz)
#: A perception whose tick is more than this many ticks ahead of the field's clock (or, before any clock,
#: of the last accepted perception) is dropped and counted, never adopted: 30 ticks = 1 s at 30 Hz frames,
#: far more than the one tick a perception can legitimately run ahead of the clock message.
MAX_TICK_AHEAD = 30
EPISODE_GUARD_S = 0.5  #: a scenario event this close to our newest perception time is the episode we are in  #: inbox wait when nothing arrives, s


RESET_QUERY_TIMEOUT_S = 25.0  #: a teleop reset waits this long for the field server's reply (it answers between ticks)


@dataclass(frozen=True)
class AgentConfig:
    """``robot_agent/agent.toml``."""

    telemetry_hz: float  #: telemetry reports per simulated second at most, Hz (0: none)
    latency_window: int  #: newest brain step times whose median a report carries


def load_agent_config(path: str | Path | None = None) -> AgentConfig:
    f = (_config.load_resource("robot_agent", "agent.toml", AgentFile) if path is None else _config.load(path, AgentFile))
    return AgentConfig(telemetry_hz=f.telemetry.rate_hz, latency_window=f.telemetry.latency_window)


def telemetry_every(frame_rate_hz: float, telemetry_hz: float) -> int:
    """Ticks between two telemetry reports so that they come at most ``telemetry_hz`` per second (0: never)."""
    if telemetry_hz <= 0:
        return 0
    return max(1, math.ceil(frame_rate_hz / telemetry_hz - 1e-9))


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--field", required=True, help="field instance name (the <field> key segment)")
    p.add_argument("--team", required=True, type=team, help="team name (blue or red)")
    p.add_argument("--number", type=robot_number, required=True, help="shirt number 1..11")
    p.add_argument("--model", default="aibo-ers7", help="robot model: aibo-ers7 or nao (or a robot TOML path)")
    p.add_argument("--pitch", default="four-legged", help="pitch the robot plays on: four-legged or spl")
    p.add_argument("--casebase", default=None, help="casebase file (SQLite); created if missing")
    p.add_argument("--mode", choices=MODES, default="play",
                   help="learn: autonomous + learning by own experience; demonstrate: the scripted expert drives and "
                        "cases are recorded at 4 Hz; play: autonomous, casebase read-only; expert: scripted expert, no recording")
    p.add_argument("--hierarchy", default=None, help="hierarchy config TOML (default: the shipped Aibo hierarchy)")
    p.add_argument("--discretization", default="coarse", help="discretization preset for recorded cases (coarse or fine)")
    p.add_argument("--teleop", action="store_true", help="demonstrate mode: drive from this terminal's keyboard instead of the scripted expert")
    p.add_argument("--behaviour", default="seek_ball", help="demonstrate mode: the reactive behaviour whose casebase the demonstration trains")
    p.add_argument("--seed", type=non_negative_int, default=0, help="seed of the agent's random generator")
    p.add_argument("--stats-out", default=None, help="write the agent's statistics (JSON) here at exit")
    p.add_argument("--telemetry-hz", type=non_negative_float, default=None,
                   help="telemetry reports for monitors per simulated second, Hz (default: robot_agent/agent.toml; 0: none)")
    p.add_argument("--monitor-url", default=None, help="teleoperation: the monitor page to watch the pitch on (printed with the key help)")
    add_key_argument(p)
    add_bus_arguments(p)


class AgentProcess:
    """The process shell around a brain: bus in, brain, bus out."""

    def __init__(self, args: argparse.Namespace, brain, bus_config: BusConfig):
        self.args = args
        self.brain = brain
        self.team, self.number = args.team, args.number
        self.node = Node(f"agent.{self.team}.{self.number}", field=args.field, role="agent", ids=(self.team, str(self.number)), bus_config=bus_config)
        self.part = LockstepParticipant()
        self.signer = signer_from_args(args)  #: checks the field's messages and the mates', signs ours (None: off)
        self.lockstep = True
        self.state = M.GameState.INITIAL
        self._last_sim_time: float | None = None
        self._clock_tick: int | None = None  #: tick of the newest clock message (the field's own count)
        self._clocks: dict[tuple[int, float], M.Clock] = {}  #: the newest clocks by (tick, sim_time), oldest first
        self._clock_sub = None  #: the clock subscription while perceptions come without their clock (None: closed)
        self._ahead: int | None = None  #: tick of the last perception dropped as too far ahead (see _accept)
        self._acted_clock: M.Clock | None = None  #: the clock of the tick last stepped on (None: not known)
        self.field_watch = None  #: warns while the field server is not heard (team_runtime.node.FieldWatch)
        self._mate_last: dict[tuple[str, int], int] = {}  #: mate -> tick of its newest team-world message
        #: mates that a tick waited for in vain this episode: not waited for again until they publish
        self._silent: set[tuple[str, int]] = set()
        self._pending: M.Perception | None = None  #: a lockstep tick waiting for mates' messages of the tick before
        self._pending_since = 0.0
        self._pending_payload = b""  #: the wire bytes of the pending perception
        #: (perception payload, command payload) of the last tick answered: the field's resend of it gets the same answer
        self._answered: tuple[bytes, bytes] | None = None
        self._accepted_tick = 0  #: tick of the last accepted perception
        self.stats = {"dropped_foreign_robot": 0, "dropped_tick_ahead": 0, "perceptions": 0, "commands": 0, "team_worlds_in": 0, "team_worlds_out": 0,
                      "team_worlds_dropped": 0, "no_clock": 0, "clocks_in": 0, "dropped_clock_mismatch": 0, "repeated": 0, "skipped_stale": 0, "telemetry_out": 0, "step_s": deque(maxlen=LATENCY_WINDOW),
                      "step_cpu_s": deque(maxlen=LATENCY_WINDOW)}
        self.config = load_agent_config()
        hz = self.config.telemetry_hz if getattr(args, "telemetry_hz", None) is None else args.telemetry_hz
        robot = getattr(brain, "robot", None)
        frame_hz = robot.camera.frame_rate_hz if robot is not None else 30.0
        #: ticks between telemetry reports (0: none, or a brain without telemetry)
        self.telemetry_every = telemetry_every(frame_hz, hz) if hasattr(brain, "telemetry") else 0
        self._shown_cases: int | None = None
        #: mates' team-world messages and referee collisions not handed to the brain yet (see the module docstring)
        self._mates: list[M.TeamWorld] = []
        self._collisions: list[M.RefereeEvent] = []

    def declare(self, node: Node) -> None:
        """Subscribe to this robot's inputs and declare its publishers on ``node`` (open)."""
        k = node.keys
        self._perception_key, self._clock_key = k.perception(self.team, self.number), k.clock()
        for expr in (self._perception_key, k.team_worlds(self.team), k.referee()):
            node.subscribe_inbox(expr, self.signer)
        self._clock_sub = node.subscribe_inbox(self._clock_key, self.signer)
        ck, wk = k.command(self.team, self.number), k.team_world(self.team, self.number)
        self.cmd_pub = signed(node.bus.publisher(ck, reliable=True), ck, self.signer)
        self.world_pub = signed(node.bus.publisher(wk, reliable=True), wk, self.signer)
        self.telemetry_pub = node.bus.publisher(k.telemetry(self.team, self.number), reliable=False)

    def run(self) -> int:
        with self.node as node:
            self.declare(node)
            node.info.update(model=self.args.model, mode=self.args.mode, team=self.team, number=self.number, tick=None)
            node.announce()  # after the subscriptions: the field waits for us from now on
            node.log.info("agent %s/%d up (%s, %s)", self.team, self.number, self.args.model, self.args.mode)
            self.field_watch = node.expect_field()  # says so while no field server of this name is heard
            keys = self._open_keyboard()
            try:
                while not node.stopping.is_set():
                    if keys is not None:
                        pressed = keys.read(0.0)
                        if pressed:
                            self.brain.demonstrator.press(pressed)
                            if self.brain.demonstrator.quit:
                                self._show_teleop_status()  # the count of every case recorded, the last ones too
                                node.log.info("teleoperation: q pressed, stopping")
                                break
                            if self.brain.demonstrator.take_reset():
                                self._ask_reset()
                        self._show_teleop_status()
                    item = node.next(MATE_POLL_S if self._pending is not None else IDLE_POLL_S)
                    if item is None:
                        self._try_act()  # a tick waiting for mates' messages: act when they are in or the wait ends
                        continue
                    self._handle_batch([item] + node.drain())
            finally:
                if keys is not None:
                    keys.close()
                self.brain.close()
                self._write_stats()
        return 0

    def _handle_batch(self, items: list[tuple[str, bytes]]) -> None:
        newest: M.Perception | None = None
        newest_payload = b""
        if self.field_watch is not None and any(key in (self._perception_key, self._clock_key) for key, _ in items):
            self.field_watch.seen()  # the field server is there: its clock or our perception arrived
            self.field_watch = None
        for key, payload in items:
            if key == self._perception_key:
                if self._answered is not None and payload == self._answered[0]:
                    # the field sent the tick we answered again (our command was late or lost): the same answer,
                    # without a step, so the brain is not touched (nor reset, as for a new episode at the same tick)
                    self.cmd_pub.put(self._answered[1])
                    self.stats["repeated"] += 1
                    continue
                p = self._accept(self.node.decode(key, payload, M.Perception))
                if p is None:
                    continue
                last = self.part.last_answered
                held = self._pending
                if held is not None and p.tick == held.tick and p.sim_time == held.sim_time:
                    # the field sent the tick we hold (waiting for mates) again: nothing new, the wait goes on
                    self.stats["repeated"] += 1
                    continue
                if (last is not None and p.tick <= last) or (self._last_sim_time is not None and p.sim_time < self._last_sim_time):
                    # the field restarted its ticks (a scenario reset; a lockstep reset may come at tick 0, so the
                    # tick, not only the clock, tells): handled here, in arrival order, before its referee event
                    # reaches us, so that the messages after it belong to the new episode
                    self._new_episode()
                    newest = None
                self._last_sim_time = p.sim_time
                self._perception_clock(p)
                if newest is None or p.tick > newest.tick:
                    if newest is not None:
                        self.stats["skipped_stale"] += 1
                    newest, newest_payload = p, payload
            elif key.endswith("/referee"):
                ev = self.node.decode(key, payload, M.RefereeEvent)
                if ev is not None:
                    self._on_referee(ev)
            elif key.endswith("/clock"):
                c = self.node.decode(key, payload, M.Clock)
                if c is not None:
                    self.stats["clocks_in"] += 1  # clock messages taken: none once perceptions carry their clock
                    self._take_clock(c)
            else:
                try:
                    info = parse(key)
                except ValueError:
                    self.node.rejected[key] += 1
                    continue
                if info.kind == "world" and info.number != self.number:
                    tw = self.node.decode(key, payload, M.TeamWorld)
                    if tw is not None:
                        self._mates.append(tw)
                        key_ = (tw.team, tw.number)
                        self._mate_last[key_] = max(self._mate_last.get(key_, -1), tw.tick)
                        self._silent.discard(key_)
                        self.stats["team_worlds_in"] += 1
        if newest is not None:
            if self.part.on_tick(newest.tick):
                self._pending, self._pending_payload, self._pending_since = newest, newest_payload, time.monotonic()
        self._try_act()

    def _take_clock(self, c: M.Clock) -> None:
        """The field's clock of tick ``c.tick``, from a clock message or a perception."""
        self.state, self.lockstep = c.state, c.lockstep
        self._clock_tick = c.tick
        self._clocks[(c.tick, c.sim_time)] = c
        if len(self._clocks) > CLOCKS_KEPT:
            del self._clocks[next(iter(self._clocks))]

    def _perception_clock(self, p: M.Perception) -> None:
        """Take an accepted perception's own clock; without clock messages once perceptions bring theirs."""
        if p.clock is not None:
            self._take_clock(p.clock)
            if self._clock_sub is not None:
                self._clock_sub.close()
                self._clock_sub = None
                self.node.log.debug("perceptions carry their clock: clock subscription closed")
        elif self._clock_sub is None:  # a field server that does not embed the clock (restarted, another version)
            self._clock_sub = self.node.subscribe_inbox(self._clock_key, self.signer)
            self.node.log.info("a perception came without its clock: subscribed to the clock again")

    def _roster(self, k: int) -> set[tuple[str, int]] | None:
        """The mates whose commands the field waited for at tick ``k`` (from that tick's clock), None if not known."""
        c = self._acted_clock
        if c is None or c.tick != k or not c.lockstep or not c.agents:
            return None
        return {(r.team, r.number) for r in c.agents if r.team == self.team and r.number != self.number}

    def _mates_in(self, tick: int) -> bool:
        """Whether every mate expected to publish at ``tick - 1`` has done so.

        Mates publish before their command, so in lockstep their message of tick k is under way when
        the field publishes tick k + 1, but it may take another path (another mate's link) than our
        perception; waiting for it keeps what the brain hears at tick k + 1 the same on every run.
        Expected: the mates that the clock of tick k names (a field that names none: those that
        published at the publishing tick before), but for a mate already waited for in vain this
        episode (it publishes no team world: one wait, not one per publishing tick).
        """
        return not self._missing_mates(tick)

    def _missing_mates(self, tick: int) -> set[tuple[str, int]]:
        """The mates expected to have published at ``tick - 1`` whose message is not here (see :meth:`_mates_in`)."""
        k = tick - 1
        if k < 0 or k % TEAM_WORLD_EVERY:
            return set()
        expected = self._roster(k)
        if expected is None:
            expected = {m for m, last in self._mate_last.items() if last == k - TEAM_WORLD_EVERY}
        have = {(m.team, m.number) for m in self._mates if m.tick == k}
        return expected - have - self._silent

    def _clock_of(self, p: M.Perception) -> M.Clock | None:
        return p.clock if p.clock is not None else self._clocks.get((p.tick, p.sim_time))

    def _try_act(self) -> None:
        p = self._pending
        if p is None:
            return
        if self.lockstep and not (self._clock_of(p) is not None and self._mates_in(p.tick)):
            if time.monotonic() - self._pending_since < MATE_WAIT_S:
                return
            missing = self._missing_mates(p.tick)
            if missing:
                self._silent |= missing
                self.node.log.warning("tick %d: no team world of %s within %.1f s; not waiting for them again until they publish",
                                      p.tick, ", ".join(f"{t}/{n}" for t, n in sorted(missing)), MATE_WAIT_S)
        self._pending = None
        self._act(p)

    def _deliver_before(self, tick: int) -> None:
        """Hand the brain the buffered mates' messages and collisions of ticks < ``tick``, in a defined order.

        With the roster of tick ``tick - 1`` known (lockstep), only that tick's messages of the mates it
        names are handed over; the rest (late, or from a robot that tick did not wait for) are dropped.
        """
        if self._mates:
            due = sorted((m for m in self._mates if m.tick < tick), key=lambda m: (m.tick, m.team, m.number))
            if due:
                self._mates = [m for m in self._mates if m.tick >= tick]
                roster = self._roster(tick - 1)
                for m in due:
                    if roster is None or (m.tick == tick - 1 and (m.team, m.number) in roster):
                        self.brain.receive(m)
                    else:
                        self.stats["team_worlds_dropped"] += 1
        if self._collisions:
            due = [e for e in self._collisions if e.tick < tick]  # stable: the field's publishing order within a tick
            if due:
                self._collisions = [e for e in self._collisions if e.tick >= tick]
                for e in sorted(due, key=lambda e: e.tick):
                    self.brain.collided(e.sim_time)

    def _accept(self, p: M.Perception | None) -> M.Perception | None:
        """``p`` if it is for this robot and its tick is consistent with the field's clock, else None (counted).

        A perception naming another robot is never answered (the answer would
        name that robot on our command key), nor one whose embedded clock is
        not that of its own tick and time (``dropped_clock_mismatch``).  A tick more than
        :data:`MAX_TICK_AHEAD` ahead of the newest clock tick (before any
        clock: of the last accepted perception) is dropped, so that one forged
        tick cannot make the lockstep participant drop every real tick below it.
        Without clock messages (perceptions carry their clock) the newest clock
        is that of the last accepted perception, so a real gap in the field's
        perceptions (a link that was down) is adopted when the next perception
        confirms it: a tick at most :data:`MAX_TICK_AHEAD` after the one dropped.
        """
        if p is None:
            return None
        if p.team != self.team or p.number != self.number:
            self.stats["dropped_foreign_robot"] += 1
            return None
        if p.clock is not None and (p.clock.tick != p.tick or p.clock.sim_time != p.sim_time):
            self.stats["dropped_clock_mismatch"] += 1  # a perception must carry the clock of its own tick
            n = self.stats["dropped_clock_mismatch"]
            if n <= 5 or n % 100 == 0:
                self.node.log.warning("dropped a perception of tick %d (%.3f s) carrying the clock of tick %d (%.3f s) (%d so far)",
                                      p.tick, p.sim_time, p.clock.tick, p.clock.sim_time, n)
            return None
        ref = self._clock_tick if self._clock_tick is not None else self._accepted_tick
        if p.tick > ref + MAX_TICK_AHEAD:
            confirmed = self._clock_sub is None and self._ahead is not None and 0 < p.tick - self._ahead <= MAX_TICK_AHEAD
            if not confirmed:
                self._ahead = p.tick
                self.stats["dropped_tick_ahead"] += 1
                return None
        self._ahead = None
        self._accepted_tick = p.tick
        return p

    def _open_keyboard(self):
        if not getattr(self.args, "teleop", False):
            return None
        from .demonstrate import HELP, KeyReader

        reader = KeyReader()  # raises NotATerminalError, naming the problem, without a terminal
        reader.__enter__()
        if self.args.monitor_url:
            print(f"watch the pitch: {self.args.monitor_url}\r", flush=True)
        print(HELP + "\r", flush=True)
        return reader

    def _show_teleop_status(self) -> None:
        """Rewrite the live line under the key help when the case count changed."""
        from .demonstrate import status_line

        n = getattr(self.brain, "recorded", 0)
        if n != self._shown_cases:
            self._shown_cases = n
            sys.stdout.write("\r" + status_line(n, self.brain.demonstrator.state) + "\x1b[K")
            sys.stdout.flush()

    def _ask_reset(self) -> None:
        """Ask the field server's reset queryable, off the main loop (the field answers between ticks)."""
        key = self.node.keys.ctl("reset")

        def ask() -> None:
            try:
                replies = self.node.bus.query(key, b"{}", timeout=RESET_QUERY_TIMEOUT_S)
            except Exception as exc:  # the bus closed under us at exit
                self.node.log.warning("teleoperation: reset failed: %s", exc)
                return
            self.node.log.info("teleoperation: reset %s", "done" if replies else "not answered (is the field server up?)")

        threading.Thread(target=ask, name="teleop-reset", daemon=True).start()

    def _new_episode(self) -> None:
        """A new episode: the robot was placed anew and tick numbers restart at 0."""
        if self.part.last_answered is None:
            return  # nothing happened since the last reset
        self.brain.reset()
        self.part = LockstepParticipant()
        self._last_sim_time = None
        self._accepted_tick = 0
        self._collisions = []
        self._mate_last = {}
        self._silent = set()
        self._pending = None
        # the old episode's messages go; a mate's tick-0 message, or the clock, of the new episode may already be here
        self._mates = [m for m in self._mates if m.tick == 0]
        self._acted_clock = None
        newest = next(reversed(self._clocks.items()), None)
        self._clocks = dict([newest]) if newest is not None and newest[0][0] == 0 else {}
        self.stats["episodes"] = self.stats.get("episodes", 0) + 1

    def _on_referee(self, ev: M.RefereeEvent) -> None:
        me = f"{self.team}/{self.number}"
        if ev.kind == "scenario":
            # unless the clock regress already told us (then our newest time is the new episode's)
            if self._last_sim_time is None or self._last_sim_time > ev.sim_time + EPISODE_GUARD_S:
                self._new_episode()
        elif ev.kind == "collision" and me in ev.detail.split():
            self._collisions.append(ev)  # handed to the brain before the next tick's step

    def _act(self, p: M.Perception) -> None:
        clock = self._clock_of(p)
        if clock is None:
            self.stats["no_clock"] += 1  # realtime, or the clock of this tick lost: the newest state
        self._deliver_before(p.tick)
        self._acted_clock = clock
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            cmd = self.brain.step(p, clock.state if clock is not None else self.state)
        except Exception:  # a bug or a bad input must not end the robot: stand still this tick
            self.stats["brain_errors"] = self.stats.get("brain_errors", 0) + 1
            if self.stats["brain_errors"] <= 5:
                self.node.log.exception("brain failed on tick %d; standing still", p.tick)
            cmd = M.Command(p.tick, p.team, p.number, 0.0, 0.0, 0.0, p.head_pan, p.head_nod, None)
        self.stats["step_s"].append(time.perf_counter() - t0)  # wall: includes waiting for a core
        self.stats["step_cpu_s"].append(time.thread_time() - c0)  # what the step cost this thread
        self.stats["perceptions"] += 1
        self.node.info["tick"] = p.tick  # last tick seen, for team-runtime status
        if p.tick % TEAM_WORLD_EVERY == 0:  # before the command: mates must have it before tick + 1 is published
            tw = self.brain.team_world(p.tick)
            if tw is not None:
                self.world_pub.put(codec.encode(tw))
                self.stats["team_worlds_out"] += 1
        wire = codec.encode(cmd)
        self.cmd_pub.put(wire)
        self._answered = (self._pending_payload, wire)
        self.stats["commands"] += 1
        if self.telemetry_every and p.tick % self.telemetry_every == 0:
            self._publish_telemetry(p)

    def _publish_telemetry(self, p: M.Perception) -> None:
        recent = sorted(islice(reversed(self.stats["step_s"]), self.config.latency_window))
        p50_ms = 1000.0 * percentile(recent, 50) if recent else 0.0
        try:
            msg = self.brain.telemetry(p, p50_ms)
        except Exception:  # a report must never cost the robot its command
            self.stats["telemetry_errors"] = self.stats.get("telemetry_errors", 0) + 1
            if self.stats["telemetry_errors"] <= 5:
                self.node.log.exception("telemetry failed on tick %d", p.tick)
            return
        self.telemetry_pub.put(codec.encode(msg))
        self.stats["telemetry_out"] += 1

    def _write_stats(self) -> None:
        if not self.args.stats_out:
            return
        lat = percentiles_ms(self.stats.pop("step_s"))
        cpu = percentiles_ms(self.stats.pop("step_cpu_s"))
        out = dict(self.stats)
        out["step_ms_p50"], out["step_ms_p99"] = lat["p50"], lat["p99"]
        out["step_cpu_ms_p50"], out["step_cpu_ms_p99"] = cpu["p50"], cpu["p99"]
        out["rejected"] = dict(self.node.rejected)
        out["unsigned"] = dict(self.node.unsigned)
        out["brain"] = self.brain.stats()
        Path(self.args.stats_out).parent.mkdir(parents=True, exist_ok=True)
        Path(self.args.stats_out).write_text(json.dumps(out, indent=2, default=str))


def main(args: argparse.Namespace) -> int:
    if not 1 <= args.number <= M.MAX_ROBOT_NUMBER:
        print(f"team-runtime agent: --number must be 1..{M.MAX_ROBOT_NUMBER}, got {args.number}", file=sys.stderr)
        return 2
    if args.teleop and (args.mode != "demonstrate" or not sys.stdin.isatty()):
        why = "needs --mode demonstrate" if args.mode != "demonstrate" else "needs an interactive terminal (stdin is not a TTY)"
        print(f"team-runtime agent: --teleop {why}", file=sys.stderr)
        return 2
    try:
        signer_from_args(args)  # a bad key file fails here, before the brain is built
        brain = make_brain(args)
    except (BrainConfigError, KeyFileError) as exc:
        print(f"team-runtime agent: {exc}", file=sys.stderr)
        return 2
    return AgentProcess(args, brain, config_from_args(args)).run()


def make_brain(args: argparse.Namespace) -> Any:
    """The brain for ``team-runtime agent`` options (Aibo hierarchy, or the NAO controller)."""
    try:
        robot = load_robot(args.model)
        pitch = load_pitch(args.pitch)
    except SpecError as exc:
        raise BrainConfigError(str(exc)) from None
    if robot.name == "nao":
        return NaoBrain(robot, pitch, args.team, args.number, casebase=args.casebase, seed=args.seed, mode=args.mode)
    if args.casebase:
        try:
            Path(args.casebase).parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BrainConfigError(f"cannot create the folder of casebase {args.casebase}: {exc}") from None
    demonstrator = None
    if args.mode == "demonstrate" and getattr(args, "teleop", False):
        from .demonstrate import TeleopDemonstrator

        demonstrator = TeleopDemonstrator(robot, pitch)
    try:
        return AiboBrain(robot, pitch, args.team, args.number, mode=args.mode, casebase=args.casebase,
                         hierarchy=args.hierarchy, demo_behaviour=getattr(args, "behaviour", DEMO_BEHAVIOUR), demonstrator=demonstrator)
    except (HierarchyConfigError, StoreError) as exc:
        raise BrainConfigError(str(exc)) from None
