"""``team-runtime agent``: one robot as its own process (a thin adapter over the brain).

Subscribes to its perception, the clock and its mates' team-world messages;
runs the brain (tracker → world model → CBR hierarchy, see
:mod:`robot_agent.brain`); publishes its command (in lockstep exactly one per
perception tick) and, every few ticks, its own team-world message.  A
malformed message is dropped and counted; SIGTERM closes the casebase and the
session cleanly.  Only this module (and ``team_runtime``) touch Zenoh.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import deque
from pathlib import Path
from typing import Any

from team_runtime import codec
from team_runtime import messages as M
from team_runtime.bus import BusConfig, add_bus_arguments, config_from_args
from team_runtime.keys import parse
from team_runtime.latency import percentiles_ms
from team_runtime.lockstep import LockstepParticipant
from team_runtime.node import Node
from team_runtime.specs import SpecError, load_pitch, load_robot

from .brain import DEMO_BEHAVIOUR, AiboBrain
from .cbr.store import StoreError
from .errors import BrainConfigError
from .hierarchy import HierarchyConfigError
from .nao_brain import NaoBrain

MODES = ("learn", "demonstrate", "play", "expert")
TEAM_WORLD_EVERY = 3  #: publish the team-world message every this many ticks (10 Hz at 30 Hz frames)
IDLE_POLL_S = 0.05
LATENCY_WINDOW = 100_000  #: brain step times kept for the statistics (about 55 min at 30 Hz)
EPISODE_GUARD_S = 0.5  #: a scenario event this close to our newest perception time is the episode we are in  #: inbox wait when nothing arrives, s


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--field", required=True, help="field instance name (the <field> key segment)")
    p.add_argument("--team", required=True, help="team name (blue or red)")
    p.add_argument("--number", type=int, required=True, help="shirt number 1..11")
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
    p.add_argument("--seed", type=int, default=0, help="seed of the agent's random generator")
    p.add_argument("--stats-out", default=None, help="write the agent's statistics (JSON) here at exit")
    add_bus_arguments(p)


class AgentProcess:
    """The process shell around a brain: bus in, brain, bus out."""

    def __init__(self, args: argparse.Namespace, brain, bus_config: BusConfig):
        self.args = args
        self.brain = brain
        self.team, self.number = args.team, args.number
        self.node = Node(f"agent.{self.team}.{self.number}", field=args.field, role="agent", ids=(self.team, str(self.number)), bus_config=bus_config)
        self.part = LockstepParticipant()
        self.lockstep = True
        self.state = M.GameState.INITIAL
        self._last_sim_time: float | None = None
        self.stats = {"perceptions": 0, "commands": 0, "team_worlds_in": 0, "team_worlds_out": 0, "skipped_stale": 0, "step_s": deque(maxlen=LATENCY_WINDOW)}

    def run(self) -> int:
        with self.node as node:
            k = node.keys
            self._perception_key = k.perception(self.team, self.number)
            node.subscribe_inbox(self._perception_key)
            node.subscribe_inbox(k.clock())
            node.subscribe_inbox(k.team_worlds(self.team))
            node.subscribe_inbox(k.referee())
            self.cmd_pub = node.bus.publisher(k.command(self.team, self.number), reliable=True)
            self.world_pub = node.bus.publisher(k.team_world(self.team, self.number), reliable=False)
            node.info.update(model=self.args.model, mode=self.args.mode, team=self.team, number=self.number, tick=None)
            node.announce()  # after the subscriptions: the field waits for us from now on
            node.log.info("agent %s/%d up (%s, %s)", self.team, self.number, self.args.model, self.args.mode)
            keys = self._open_keyboard()
            try:
                while not node.stopping.is_set():
                    if keys is not None:
                        pressed = keys.read(0.0)
                        if pressed:
                            self.brain.demonstrator.press(pressed)
                            if self.brain.demonstrator.quit:
                                node.log.info("teleoperation: q pressed, stopping")
                                break
                    item = node.next(IDLE_POLL_S)
                    if item is None:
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
        for key, payload in items:
            if key == self._perception_key:
                p = self.node.decode(key, payload, M.Perception)
                if p is not None and (newest is None or p.tick > newest.tick):
                    if newest is not None:
                        self.stats["skipped_stale"] += 1
                    newest = p
            elif key.endswith("/referee"):
                ev = self.node.decode(key, payload, M.RefereeEvent)
                if ev is not None:
                    self._on_referee(ev)
            elif key.endswith("/clock"):
                c = self.node.decode(key, payload, M.Clock)
                if c is not None:
                    self.state, self.lockstep = c.state, c.lockstep
            else:
                try:
                    info = parse(key)
                except ValueError:
                    self.node.rejected[key] += 1
                    continue
                if info.kind == "world" and info.number != self.number:
                    tw = self.node.decode(key, payload, M.TeamWorld)
                    if tw is not None:
                        self.brain.receive(tw)
                        self.stats["team_worlds_in"] += 1
        if newest is not None:
            if self._last_sim_time is not None and newest.sim_time < self._last_sim_time:
                # the field restarted its clock (a scenario reset) before its referee event reached us
                self._new_episode()
            self._last_sim_time = newest.sim_time
            if self.part.on_tick(newest.tick):
                self._act(newest)

    def _open_keyboard(self):
        if not getattr(self.args, "teleop", False):
            return None
        from .demonstrate import HELP, KeyReader

        reader = KeyReader()  # raises NotATerminalError, naming the problem, without a terminal
        reader.__enter__()
        print(HELP, flush=True)
        return reader

    def _new_episode(self) -> None:
        """A new episode: the robot was placed anew and tick numbers restart at 0."""
        if self.part.last_answered is None:
            return  # nothing happened since the last reset
        self.brain.reset()
        self.part = LockstepParticipant()
        self._last_sim_time = None
        self.stats["episodes"] = self.stats.get("episodes", 0) + 1

    def _on_referee(self, ev: M.RefereeEvent) -> None:
        me = f"{self.team}/{self.number}"
        if ev.kind == "scenario":
            # unless the clock regress already told us (then our newest time is the new episode's)
            if self._last_sim_time is None or self._last_sim_time > ev.sim_time + EPISODE_GUARD_S:
                self._new_episode()
        elif ev.kind == "collision" and me in ev.detail.split():
            self.brain.collided(ev.sim_time)

    def _act(self, p: M.Perception) -> None:
        t0 = time.perf_counter()
        try:
            cmd = self.brain.step(p, self.state)
        except Exception:  # a bug or a bad input must not end the robot: stand still this tick
            self.stats["brain_errors"] = self.stats.get("brain_errors", 0) + 1
            if self.stats["brain_errors"] <= 5:
                self.node.log.exception("brain failed on tick %d; standing still", p.tick)
            cmd = M.Command(p.tick, p.team, p.number, 0.0, 0.0, 0.0, p.head_pan, p.head_nod, None)
        self.stats["step_s"].append(time.perf_counter() - t0)
        self.stats["perceptions"] += 1
        self.node.info["tick"] = p.tick  # last tick seen, for team-runtime status
        self.cmd_pub.put(codec.encode(cmd))
        self.stats["commands"] += 1
        if p.tick % TEAM_WORLD_EVERY == 0:
            tw = self.brain.team_world(p.tick)
            if tw is not None:
                self.world_pub.put(codec.encode(tw))
                self.stats["team_worlds_out"] += 1

    def _write_stats(self) -> None:
        if not self.args.stats_out:
            return
        lat = percentiles_ms(self.stats.pop("step_s"))
        out = dict(self.stats)
        out["step_ms_p50"], out["step_ms_p99"] = lat["p50"], lat["p99"]
        out["rejected"] = dict(self.node.rejected)
        out["brain"] = self.brain.stats()
        Path(self.args.stats_out).parent.mkdir(parents=True, exist_ok=True)
        Path(self.args.stats_out).write_text(json.dumps(out, indent=2, default=str))


def main(args: argparse.Namespace) -> int:
    if not 1 <= args.number <= M.MAX_ROBOT_NUMBER:
        print(f"agent: --number must be 1..{M.MAX_ROBOT_NUMBER}, got {args.number}", file=sys.stderr)
        return 2
    if args.teleop and (args.mode != "demonstrate" or not sys.stdin.isatty()):
        why = "needs --mode demonstrate" if args.mode != "demonstrate" else "needs an interactive terminal (stdin is not a TTY)"
        print(f"agent: --teleop {why}", file=sys.stderr)
        return 2
    try:
        brain = make_brain(args)
    except BrainConfigError as exc:
        print(f"agent: {exc}", file=sys.stderr)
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
