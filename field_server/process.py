"""``team-runtime field``: the field-server process (issue item 7).

A thin edge around :class:`field_server.sim.FieldSimulation`: the only module
of ``field_server`` that touches Zenoh (through ``team_runtime.node``/``bus``).
Its session hosts the embedded Zenoh router (``tcp/127.0.0.1:<port>``) unless
``--bus-config`` names another topology.

Every tick ``k`` it publishes, in this order::

    rc/<field>/clock                         Clock(tick=k, agents)        reliable
    rc/<field>/robot/<team>/<n>/perception   one per robot (tick=k, with   reliable in lockstep, drop in realtime
                                             the tick's clock)
    rc/<field>/truth                         Truth(tick=k)                reliable in lockstep, drop in realtime
    rc/<field>/referee                       the referee events since k-1 reliable

then takes commands on ``rc/<field>/robot/*/*/cmd``:

* **lockstep** (default): every live agent (liveliness token
  ``rc/<field>/alive/agent/<team>/<n>`` of a robot on the pitch) must send its
  Command with ``tick = k``; the server steps when all have.  It never steps
  without one: an agent silent for the whole deadline (``lockstep.deadline_s``,
  ``--deadline``, long by design) is a miss, logged as an error naming the
  robot and counted, and the run ENDS with exit code :data:`EXIT_MISSED`.
  Late, early and duplicate answers are counted, not applied.
  An agent that appears during tick ``k`` is waited for from tick ``k + 1``.
  Before tick 0 the server waits for ``--wait-agents`` agents (default 1 in
  lockstep), so that a run does not race ahead of agents still starting.
  With ``--driver NAME`` a driver (``team-runtime demo``) is one more
  participant: before tick 0 the server waits for its token
  ``rc/<field>/alive/driver/NAME``, and every tick it waits for the driver's
  JSON answer on ``rc/<field>/driver/NAME``: ``{"tick": k, "do": "step"}``,
  ``{"tick": k, "do": "reset", "scenario": ..., "seed": ...}`` (a new episode
  instead of stepping tick k) or ``{"tick": k, "do": "end"}`` (the run ends
  before stepping tick k).  So episodes end at a defined tick, never at one
  that depends on the wall clock.
* **realtime**: ticks follow the wall clock (``--speed`` times real time); the
  newest command of each robot applies; a robot whose commands stop for longer
  than the watchdog (``realtime.watchdog_s``, ``--watchdog``) is halted.
  Robots' cameras are not synchronized: the perception of the robot in roster
  slot ``i`` of ``N`` (computed at the tick start, ``tick = k``) is published
  ``i / N * realtime.camera_phase_spread_frac`` of a frame period after the
  tick start (:func:`camera_phases`); slot 0 goes out with the clock, the
  others after the truth and referee messages of the tick.  Lockstep publishes
  all perceptions at once, in the order above.

A robot whose command is missing keeps its last command (a real walk engine
keeps walking); a kick acts only in the tick whose command names it; a robot
that never got a command stands still.

Malformed payloads (codec errors), commands on a key that does not match
their content, unknown robots and non-finite values are rejected with a log
line naming the problem and counted per key; the server keeps running.

Queryables: ``rc/<field>/ctl/reset`` (payload JSON ``{"scenario": name or
path or null, "seed": int or null}``; starts that scenario, or a new draw of
the current one, at tick 0; replies JSON) and ``rc/<field>/ctl/stats``
(replies JSON: tick, tick rate, misses, rejected messages per key, ...).
``rc/<field>/ctl/pause`` stops the clock (no ticks, no physics; the tick
under way is finished first) and replies ``{"ok": true, "paused": true,
"tick": k}`` once paused; ``rc/<field>/ctl/step`` (only while paused)
announces and plays exactly one tick, in lockstep waiting for the agents as
usual, and replies with the new tick; ``rc/<field>/ctl/resume`` lets the
clock run again (in realtime from the wall time of the resume).

The run ends after ``--ticks`` ticks or ``--duration`` simulated seconds in
total (over all episodes), or on SIGINT/SIGTERM; the session is closed.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import queue
import sys
import threading
import time
from collections import Counter, deque
from typing import Any

from msgspec.structs import replace as replace_struct

from team_runtime import codec
from team_runtime import messages as M
from team_runtime.bus import add_bus_arguments, config_from_args
from team_runtime.keys import KeyExprError, every_agent_alive, parse
from team_runtime.latency import percentiles_ms
from team_runtime.lockstep import Answer, LockstepCoordinator, Watchdog
from team_runtime.node import Node
from team_runtime.options import (
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
)
from team_runtime.signing import KeyFileError, add_key_argument, signed, signer_from_args
from team_runtime.specs import load_pitch, load_robot

from .config import load_config
from .scenario import ScenarioError, load_scenario
from .sim import FieldSimulation

log = logging.getLogger("team_runtime.field")

EXIT_MISSED = 3  #: exit code of a lockstep run ended because a participant missed its deadline
DRIVER_ACTIONS = ("step", "reset", "end")

_ALIVE, _CTL = "__alive__", "__ctl__"
RESET_REPLY_TIMEOUT_S = 20.0  #: how long a reset query waits for the main loop
POLL_S = 0.05  #: inbox poll while idle, s
RATE_WINDOW_TICKS = 300  #: the tick rate in the stats is measured over this many recent ticks
LOG_FIRST_REJECTIONS = 5  #: log every rejection on a key up to this many, then every 100th
OBSERVER_ROLES = ("recorder", "monitor", "observer")  #: liveliness roles --wait-observers counts
RESEND_S = 1.0  #: lockstep: wall seconds of waiting after which a tick's perception is sent again to who has not answered


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--field", default="field", help="field instance name: the <field> segment of every key (default 'field')")
    p.add_argument("--pitch", default=None, help="pitch geometry: four-legged, spl or a pitch TOML (default: the scenario's)")
    p.add_argument("--scenario", default=None, help="scenario name (field_server/scenarios) or TOML path; default: free play with --robots")
    p.add_argument("--robots", nargs="+", default=None, metavar="TEAM/N:MODEL",
                   help="free play roster without a scenario, e.g. blue/1:nao red/1:nao (model default aibo-ers7)")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--seed", type=non_negative_int, default=0, help="seed of the simulation's random generator (default 0)")
    p.add_argument("--config", default=None, help="field-server TOML overriding field_server/field.toml")
    p.add_argument("--ticks", type=positive_int, default=None, help="end after this many ticks in total")
    p.add_argument("--duration", type=positive_float, default=None, help="end after this many simulated seconds in total")
    p.add_argument("--deadline", type=positive_float, default=None, help="lockstep: wall seconds to wait for commands per tick (default from config)")
    p.add_argument("--watchdog", type=positive_float, default=None, help="realtime: halt a robot silent for this many wall seconds (default from config)")
    p.add_argument("--speed", type=positive_float, default=1.0, help="realtime: simulated seconds per wall second (default 1)")
    p.add_argument("--wait-agents", type=non_negative_int, default=None,
                   help="wait for this many live agents before tick 0 (default 1 in lockstep, 0 in realtime)")
    p.add_argument("--driver", default=None, metavar="NAME",
                   help="lockstep: wait every tick for the step/reset/end answer of driver NAME (team-runtime demo); see the module docstring")
    p.add_argument("--wait-observers", type=non_negative_int, default=0,
                   help="also wait for this many recorders, monitors or observers (their liveliness) before tick 0, so they see every tick")
    p.add_argument("--wait-timeout", type=non_negative_float, default=0.0, help="give up waiting for agents after this many wall seconds and start (0: wait forever)")
    add_key_argument(p)
    add_bus_arguments(p, default_mode="router")


def parse_robots(specs: list[str]) -> list[tuple[str, int, str]]:
    """``["blue/1:nao", "red/2"]`` -> ``[("blue", 1, "nao"), ("red", 2, "aibo-ers7")]``."""
    out = []
    for s in specs:
        rid, _, model = s.partition(":")
        team, sep, num = rid.partition("/")
        if not sep or team not in ("blue", "red") or not num.isdigit():
            raise ValueError(f"--robots entry {s!r} is not TEAM/N[:MODEL] (e.g. blue/1:nao)")
        out.append((team, int(num), model or "aibo-ers7"))
    return out


RTT_WINDOW = 20_000  #: round trips kept for the statistics (the newest)


def camera_phases(ids, spread: float) -> dict[tuple[str, int], float]:
    """Camera phase of each robot as a fraction of the frame period: slot ``i`` of ``N`` fires at ``i / N * spread``.

    ``ids`` in roster order (the slot is the position); ``spread`` in [0, 1]
    (``realtime.camera_phase_spread_frac``), so every phase lies in ``[0, 1)``
    of the period and the schedule is the same in every run.
    """
    if not 0.0 <= spread <= 1.0:
        raise ValueError(f"camera phase spread must be a fraction of the frame period in [0, 1], got {spread!r}")
    ids = list(ids)
    return {rid: i / len(ids) * spread for i, rid in enumerate(ids)}


class FieldProcess:
    """The field server's main loop; see the module docstring."""

    def __init__(self, args: argparse.Namespace, bus: Any = None):
        """``bus``: an already open :class:`team_runtime.bus.Bus` (tests pass a ``FakeBus``); default a Zenoh session."""
        self.args = args
        cfg = load_config(args.config)
        if (args.scenario is None) == (not args.robots):
            raise ValueError("give either --scenario (its roster) or --robots (free play), not both")
        pitch = args.pitch
        sc = load_scenario(args.scenario) if args.scenario else None
        if pitch is None:
            pitch = sc.pitch if sc is not None and sc.pitch else "four-legged"
        # names become specs here, at the edge, once
        robots = None
        if args.robots:
            named = parse_robots(args.robots)
            models = {m: load_robot(m) for m in dict.fromkeys(m for _, _, m in named)}
            robots = [(t, n, models[m]) for t, n, m in named]
        self.sim = FieldSimulation(load_pitch(pitch), robots=robots, config=cfg, seed=args.seed, scenario=sc)
        self.lockstep = args.mode == "lockstep"
        self.signer = signer_from_args(args)  #: signs what we publish, checks commands (None: no signatures)
        self.deadline = args.deadline if args.deadline is not None else cfg.lockstep_deadline_s
        self.watchdog_s = args.watchdog if args.watchdog is not None else cfg.watchdog_s
        self.phase_spread = 0.0 if self.lockstep else cfg.camera_phase_spread  #: realtime camera phases
        #: realtime: perceptions of the announced tick still to publish, (wall time due, team, number, Perception), by time
        self._due: list[tuple[float, str, int, M.Perception]] = []
        if not self.deadline > 0 or not self.watchdog_s > 0 or not args.speed > 0:
            raise ValueError("--deadline, --watchdog and --speed must be > 0")
        self.wait_agents = args.wait_agents if args.wait_agents is not None else (1 if self.lockstep else 0)
        self.node = Node(
            "field", field=args.field, role="field", ids=("server",),
            bus_config=None if bus is not None else config_from_args(args, host_router=True), bus=bus,
        )
        self.keys = self.node.keys
        self.live: set[tuple[str, int]] = set()  #: robots with a live agent token
        self.coord = LockstepCoordinator(self.deadline)
        self.watchdog = Watchdog(self.watchdog_s)
        self.halted: set[tuple[str, int]] = set()
        self.pending: dict[tuple[str, int], M.Command] = {}
        self.ctl: queue.Queue = queue.Queue()
        self.paused = False
        self.steps = 0  #: ticks still to play while paused (ctl/step)
        self._pause_waiters: list[tuple[threading.Event, dict]] = []  #: replied at the next pause point
        self.counts: Counter = Counter()  #: commands applied, answers by kind, ...
        self.misses: Counter = Counter()
        self.total_ticks = 0
        self.episodes = 1
        self._rate: list[float] = []
        self._pubs: dict[str, Any] = {}
        self._t0 = time.monotonic()
        #: per robot: (tick, wall time) of the perception last published, for the round trip
        self._sent: dict[tuple[str, int], tuple[int, float]] = {}
        self.observers: set[str] = set()  #: liveliness keys of the recorders, monitors and observers of this field
        self._tick_perceptions: dict[tuple[str, int], M.Perception] = {}  #: the current tick's, for resends
        self.rtt_s: deque = deque(maxlen=RTT_WINDOW)  #: perception published -> its command received, s
        self.driver = getattr(args, "driver", None)
        if self.driver is not None and not self.lockstep:
            raise ValueError("--driver needs --mode lockstep")
        self._driver_id = ("driver", self.driver) if self.driver else None
        self._driver_live = False
        self._driver_do: dict[str, Any] | None = None  #: the driver's answer for the current tick
        self.failure: str | None = None  #: why a lockstep run ended early (a missed deadline, the driver gone)

    # ------------------------------------------------------------ bus edges

    def _pub(self, key: str, reliable: bool):
        p = self._pubs.get(key)
        if p is None:
            p = self._pubs[key] = signed(self.node.bus.publisher(key, reliable=reliable), key, self.signer)
        return p

    def _on_alive(self, key: str, alive: bool) -> None:  # Zenoh thread
        self.node.inbox.put((_ALIVE, key, alive))

    def _on_observer(self, key: str, alive: bool) -> None:  # Zenoh thread: a recorder, monitor or test observer
        (self.observers.add if alive else self.observers.discard)(key)

    def _on_foreign_agent(self, key: str, alive: bool) -> None:  # Zenoh thread
        try:
            info = parse(key)
        except ValueError:
            return
        if alive and info.field != self.keys.field:
            log.warning("agent %s/%s announced itself on field %r, not on this field %r (a mistyped --field?)",
                        info.team, info.number, info.field, self.keys.field)

    def _reject(self, key: str, why: str) -> None:
        self.node.rejected[key] += 1
        n = self.node.rejected[key]
        if n <= LOG_FIRST_REJECTIONS or n % 100 == 0:
            log.warning("rejected command on %s (%d so far): %s", key, n, why)

    def _q_stats(self, key: str, payload: bytes | None) -> bytes:  # Zenoh thread
        return json.dumps(self.stats()).encode()

    def _q_clock(self, key: str, payload: bytes | None) -> bytes:  # Zenoh thread: pause, resume, step
        what = key.rsplit("/", 1)[-1]
        done = threading.Event()
        box: dict[str, Any] = {}
        self.ctl.put((what, done, box))
        self.node.inbox.put((_CTL, what, None))
        if not done.wait(RESET_REPLY_TIMEOUT_S):
            raise TimeoutError(f"the field server did not get to the {what} in time")
        if "error" in box:
            raise ValueError(box["error"])
        return json.dumps(box).encode()

    def _q_reset(self, key: str, payload: bytes | None) -> bytes:  # Zenoh thread
        try:
            req = json.loads(payload.decode()) if payload else {}
        except (ValueError, UnicodeDecodeError) as exc:
            raise ValueError(f"reset payload is not JSON: {exc}") from None
        if not isinstance(req, dict) or set(req) - {"scenario", "seed"}:
            raise ValueError('reset payload must be {"scenario": name or null, "seed": int or null}')
        scenario, seed = req.get("scenario"), req.get("seed")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if scenario is not None:
            if not isinstance(scenario, str):
                raise ValueError("scenario must be a name or a path")
            load_scenario(scenario)  # fail here, with the reason, on an unknown scenario
        done = threading.Event()
        box: dict[str, Any] = {}
        self.ctl.put(("reset", scenario, seed, done, box))
        self.node.inbox.put((_CTL, "reset", None))
        if not done.wait(RESET_REPLY_TIMEOUT_S):
            raise TimeoutError("the field server did not get to the reset in time")
        if "error" in box:
            raise ValueError(box["error"])
        return json.dumps(box).encode()

    # ------------------------------------------------------------ stats

    def stats(self) -> dict[str, Any]:
        sim = self.sim
        for _ in range(3):  # counters may change size under us (main thread); retry
            try:
                rejected = dict(self.node.rejected)
                misses = {f"{t}/{n}": c for (t, n), c in dict(self.misses).items()}
                counts = dict(self.counts)
                break
            except RuntimeError:
                continue
        rate = self._rate
        tick_rate = (len(rate) - 1) / (rate[-1] - rate[0]) if len(rate) > 1 and rate[-1] > rate[0] else 0.0
        return {
            "field": self.keys.field,
            "mode": self.args.mode,
            "scenario": sim.scenario.name if sim.scenario else "free",
            "seed": sim.seed,
            "episode": self.episodes,
            "tick": sim.tick,
            "sim_time": sim.sim_time,
            "total_ticks": self.total_ticks,
            "tick_rate_hz": tick_rate,
            "x_realtime": tick_rate / sim.frame_rate,
            "state": sim.state.value,
            "paused": self.paused,
            "pitch": sim.pitch.name,
            "score": {"blue": sim.score[0], "red": sim.score[1]},
            "robots": [f"{t}/{n}" for t, n in sim.ids],
            "agents": sorted(f"{t}/{n}" for t, n in self.live),
            "misses": misses,
            "failure": self.failure,
            "late": counts.get(Answer.LATE.value, 0),
            "early": counts.get(Answer.EARLY.value, 0),
            "duplicate": counts.get(Answer.DUPLICATE.value, 0),
            "commands": counts.get("applied", 0),
            "rejected": rejected,
            "rejected_total": sum(rejected.values()),
            "unsigned": dict(self.node.unsigned),
            "kicks": sim.stats["kicks"],
            "wall_s": time.monotonic() - self._t0,
            "command_rtt_ms": percentiles_ms(self.rtt_s),
        }

    # ------------------------------------------------------------ inbox

    def _handle(self, item: tuple) -> None:
        if item[0] == _ALIVE:
            _, key, alive = item
            try:
                info = parse(key)
            except KeyExprError:
                return
            if self._driver_id is not None and info.rest == ("driver", self.driver):
                self._on_driver_alive(alive)
                return
            if info.team is None or info.number is None:
                return
            rid = (info.team, info.number)
            if alive:
                if rid not in self.live:
                    log.info("agent %s/%d is live", *rid)
                self.live.add(rid)
                self._joining.add(rid)
            else:
                log.info("agent %s/%d left", *rid)
                self.live.discard(rid)
                self._joining.discard(rid)
                self.coord.unregister(rid)
                self.watchdog.forget(rid)
            return
        if item[0] == _CTL:
            self._abort_wait = True
            return
        key, payload = item
        try:
            info = parse(key)
        except KeyExprError as exc:
            self._reject(key, str(exc))
            return
        if info.kind == "driver" and self._driver_id is not None and info.rest == (self.driver,):
            self._on_driver_answer(key, payload)
            return
        if info.kind != "cmd":
            return
        cmd = self.node.decode(key, payload, M.Command)  # logs and counts malformed payloads
        if cmd is None:
            return
        why = self.sim.validate_command((info.team, info.number), cmd)
        if why:
            self._reject(key, why)
            return
        if cmd.tick > self.sim.tick:
            # no perception of that tick was published yet: forged or from an earlier episode; never adopted
            self.counts["dropped_tick_ahead"] += 1
            return
        rid = (cmd.team, cmd.number)
        sent = self._sent.get(rid)
        if sent is not None and sent[0] == cmd.tick:
            self.rtt_s.append(time.perf_counter() - sent[1])
            del self._sent[rid]  # one round trip per perception
        if self.lockstep:
            ans = self.coord.answer(rid, cmd.tick)
            self.counts[ans.value] += 1
            if ans is Answer.ON_TIME or (ans is Answer.UNKNOWN and cmd.tick == self.sim.tick):
                self.pending[rid] = cmd
        else:
            self.pending[rid] = cmd
            self.watchdog.feed(rid)
            self.halted.discard(rid)

    def _on_driver_alive(self, alive: bool) -> None:
        if alive:
            log.info("driver %s is live", self.driver)
            self._driver_live = True
            self.coord.register(self._driver_id)
        elif self._driver_live:
            self._driver_live = False
            self._fail(f"driver {self.driver} left; a driven lockstep run cannot go on without it")

    def _on_driver_answer(self, key: str, payload: bytes) -> None:
        try:
            ans = json.loads(payload.decode())
            tick, do = ans["tick"], ans["do"]
            if isinstance(tick, bool) or not isinstance(tick, int) or do not in DRIVER_ACTIONS:
                raise ValueError(f"tick must be an integer and do one of {DRIVER_ACTIONS}")
            if do == "reset":
                seed = ans.get("seed")
                if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
                    raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
                if ans.get("scenario") is not None and not isinstance(ans["scenario"], str):
                    raise ValueError("scenario must be a name or a path")
        except (ValueError, KeyError, TypeError, UnicodeDecodeError, AttributeError) as exc:
            self._reject(key, f"driver answer is not {{'tick': int, 'do': step|reset|end, ...}}: {exc}")
            return
        kind = self.coord.answer(self._driver_id, tick)
        self.counts["driver_" + kind.value] += 1
        if kind is Answer.ON_TIME:
            self._driver_do = ans

    def _fail(self, why: str) -> None:
        """End a lockstep run with an error (it never steps without a participant)."""
        log.error("%s: ending the run", why)
        if self.failure is None:
            self.failure = why
        self.node.stopping.set()

    def _driver_reset(self, ans: dict[str, Any]) -> None:
        """The driver asked for a new episode instead of stepping: like the reset queryable, at this tick."""
        try:
            self.sim.reset(scenario=ans.get("scenario"), seed=ans.get("seed"))
        except (ScenarioError, ValueError) as exc:
            self._fail(f"driver {self.driver} asked for a reset the field cannot do: {exc}")
            return
        self.episodes += 1
        self.coord = LockstepCoordinator(self.deadline)
        self._joining |= self.live
        if self._driver_live:
            self.coord.register(self._driver_id)
        self.pending.clear()
        self.halted.clear()
        log.info("driver reset: %s seed %d", self.sim.scenario.name if self.sim.scenario else "free", self.sim.seed)

    def _drain(self) -> None:
        for item in self.node.drain():
            self._handle(item)

    # ------------------------------------------------------------ ticks

    def _publish(self, tick_start: float = 0.0, tick_s: float = 0.0) -> None:
        """Announce the current tick; in realtime, perceptions with a later camera phase are queued in ``_due``.

        ``tick_start`` is the tick's scheduled wall time (``time.monotonic``), ``tick_s`` its wall length.
        """
        sim, k = self.sim, self.keys
        agents = tuple(M.RobotRef(t, n) for t, n in sorted(r for r in self.coord.participants if r in sim.index)) if self.lockstep else ()
        clock = sim.clock(self.lockstep, agents)
        self._pub(k.clock(), True).put(codec.encode(clock))
        phases = camera_phases(sim.ids, self.phase_spread)
        self._due = []
        # each perception carries its tick's clock: an agent needs no clock message (docs/design.md "Time model")
        self._tick_perceptions = {rid: replace_struct(p, clock=clock) for rid, p in sim.perceptions().items()}
        for (team, n), p in self._tick_perceptions.items():
            f = phases[(team, n)]
            if f > 0.0:
                self._due.append((tick_start + f * tick_s, team, n, p))
            else:
                self._put_perception(team, n, p)
        self._due.sort(key=lambda d: d[0])
        # the referee's events of this tick go out before its truth (both reliable, one link: in order),
        # so a client that has the truth of tick k has every event up to tick k (the demo counts them)
        ref = self._pub(k.referee(), True)
        for e in sim.events():
            ref.put(codec.encode(e))
        self._pub(k.truth(), self.lockstep).put(codec.encode(sim.truth()))

    def _put_perception(self, team: str, n: int, p: M.Perception) -> None:
        self._pub(self.keys.perception(team, n), self.lockstep).put(codec.encode(p))
        self._sent[(team, n)] = (p.tick, time.perf_counter())

    def _publish_due(self, now: float, everything: bool = False) -> None:
        """Publish the queued perceptions whose camera phase has come (all of them with ``everything``)."""
        due = self._due
        while due and (everything or due[0][0] <= now):
            _, team, n, p = due.pop(0)
            self._put_perception(team, n, p)

    def _register_joining(self) -> None:
        for rid in list(self._joining):
            if rid in self.sim.index:
                self.coord.register(rid)
            self._joining.discard(rid)

    def _do_ctl(self) -> bool:
        """Carry out queued control requests; True if the simulation was reset."""
        did = False
        while True:
            try:
                req = self.ctl.get_nowait()
            except queue.Empty:
                return did
            if req[0] != "reset":
                self._clock_request(*req)
                continue
            _, scenario, seed, done, box = req
            try:
                self.sim.reset(scenario=scenario, seed=seed)
            except (ScenarioError, ValueError) as exc:
                box["error"] = str(exc)
                log.warning("reset refused: %s", exc)
            else:
                did = True
                self.episodes += 1
                self.coord = LockstepCoordinator(self.deadline)
                self._joining |= self.live
                if self._driver_live:
                    self.coord.register(self._driver_id)
                self.pending.clear()
                self.halted.clear()
                sc = self.sim.scenario
                box.update(ok=True, scenario=sc.name if sc else "free", seed=self.sim.seed, tick=0, robots=[f"{t}/{n}" for t, n in self.sim.ids])
                log.info("reset: %s seed %d", box["scenario"], self.sim.seed)
            done.set()

    def _clock_request(self, what: str, done: threading.Event, box: dict) -> None:
        """pause / resume / step (main thread); pause and step reply at the next pause point."""
        if what == "pause":
            self.paused = True
            self._pause_waiters.append((done, box))
        elif what == "resume":
            was = self.paused
            self.paused, self.steps = False, 0
            box.update(ok=True, paused=False, was_paused=was, tick=self.sim.tick)
            log.info("resumed at tick %d", self.sim.tick)
            done.set()
        elif what == "step":
            if not self.paused:
                box["error"] = "step needs a paused field: send pause first"
                done.set()
                return
            self.steps += 1
            self._pause_waiters.append((done, box))
        else:  # pragma: no cover - only the three queryables above put requests
            box["error"] = f"unknown control request {what!r}"
            done.set()

    def _hold(self) -> bool:
        """At the pause point: True while paused with no step to play (answers the waiters)."""
        if not self.paused or self.steps > 0:
            return False
        if self._pause_waiters:
            for done, box in self._pause_waiters:
                box.update(ok=True, paused=True, tick=self.sim.tick, total_ticks=self.total_ticks)
                done.set()
            self._pause_waiters.clear()
            log.info("paused at tick %d", self.sim.tick)
        return True

    def _wait_lockstep(self) -> bool:
        """Collect this tick's commands; False if a control request interrupted the tick."""
        coord = self.coord
        self._abort_wait = False
        resend_at = time.monotonic() + RESEND_S
        while not coord.complete() and not self._abort_wait and not self.node.stopping.is_set():
            left = coord.time_left()
            if left <= 0.0:
                break
            if time.monotonic() >= resend_at:  # a participant that joined as the tick began may have missed it
                self._resend_unanswered()
                resend_at = time.monotonic() + RESEND_S
            item = self.node.next(min(left, POLL_S))
            if item is not None:
                self._handle(item)
                if not self._abort_wait:
                    self._drain()
        if self._abort_wait:
            return False
        if self.node.stopping.is_set():
            return True  # stopped (a signal, or the driver left): not a miss
        rep = coord.finish()
        for rid in rep.missed:
            self.misses[rid] += 1
        if rep.missed:
            who = ", ".join(f"{a}/{b}" for a, b in sorted(rep.missed))
            self._fail(f"lockstep tick {rep.tick}: no answer from {who} within the {self.deadline:.1f} s deadline")
        return True

    def _resend_unanswered(self) -> None:
        """Publish this tick's perception again to the participants that have not answered it.

        An agent that (re)starts announces itself after its subscriptions, but Zenoh may match the
        field's publisher to its subscriber a moment later than the token arrives, so the tick's
        perception can pass it by.  An agent answers a tick once and drops a repeat, so a resend
        changes nothing for the others; the simulation never sees it.
        """
        for rid in self.coord.unanswered():
            p = self._tick_perceptions.get(rid)
            if p is not None:
                self._put_perception(rid[0], rid[1], p)
                self.counts["resent_perceptions"] += 1

    def _wait_realtime(self, until: float) -> bool:
        self._abort_wait = False
        while not self.node.stopping.is_set():
            now = time.monotonic()
            self._publish_due(now)
            left = until - now
            if left <= 0.0:
                break
            if self._due:
                left = min(left, self._due[0][0] - now)
            item = self.node.next(max(0.0, min(left, POLL_S)))
            if item is not None:
                self._handle(item)
                self._drain()
            if self._abort_wait:
                return False
        if self.node.stopping.is_set():
            return True
        self._publish_due(0.0, everything=True)  # every camera phase lies inside the period: none is left normally
        for rid in self.watchdog.expired(among=self.live & set(self.sim.index)) - self.halted:
            self.sim.stop(rid)
            self.halted.add(rid)
            log.warning("watchdog: %s/%d silent for more than %.2f s, halted", rid[0], rid[1], self.watchdog_s)
        return True

    def _done(self) -> bool:
        a = self.args
        if a.ticks is not None and self.total_ticks >= a.ticks:
            return True
        if a.duration is not None and self.total_ticks / self.sim.frame_rate >= a.duration - 1e-9:
            return True
        return self.node.stopping.is_set()

    def _wait_for_agents(self) -> None:
        want_obs = getattr(self.args, "wait_observers", 0) or 0
        if self.wait_agents <= 0 and self._driver_id is None and want_obs <= 0:
            return
        log.info("waiting for %d agent(s)%s", self.wait_agents, f" and {want_obs} observer(s)" if want_obs else "")
        t_end = time.monotonic() + self.args.wait_timeout if self.args.wait_timeout > 0 else math.inf
        while (len(self.live & set(self.sim.index)) < self.wait_agents or (self._driver_id is not None and not self._driver_live)
               or len(self.observers) < want_obs) and not self.node.stopping.is_set():
            if time.monotonic() > t_end:
                log.warning("only %d of %d agents after %.1f s; starting", len(self.live), self.wait_agents, self.args.wait_timeout)
                break
            item = self.node.next(POLL_S)
            if item is not None:
                self._handle(item)
            self._do_ctl()

    def run(self) -> int:
        self._joining: set[tuple[str, int]] = set()
        self._abort_wait = False
        with self.node as node:
            k = self.keys
            node.subscribe_inbox(k.all_commands(), self.signer)
            node.bus.watch_liveliness(k.all_alive("agent"), self._on_alive)
            for role in OBSERVER_ROLES:
                node.bus.watch_liveliness(k.all_alive(role), self._on_observer)
            try:  # agents started with another field name wait for a field that is not there: say so
                node.bus.watch_liveliness(every_agent_alive(), self._on_foreign_agent)
            except Exception:  # an access-control list may keep other fields from us
                pass
            if self.driver is not None:
                node.subscribe_inbox(k.driver(self.driver), self.signer)
                node.bus.watch_liveliness(k.alive("driver", self.driver), self._on_alive)
            node.bus.queryable(k.ctl("reset"), self._q_reset)
            node.bus.queryable(k.ctl("stats"), self._q_stats)
            for what in ("pause", "resume", "step"):
                node.bus.queryable(k.ctl(what), self._q_clock)
            node.info.update(mode=self.args.mode, pitch=self.sim.pitch.name, tick=self.sim.tick)
            node.announce()
            sim = self.sim
            log.info(
                "field %s up: %s on %s, %d robots, %s, seed %d, router %s",
                k.field, sim.scenario.name if sim.scenario else "free play", sim.pitch.name, len(sim.ids), self.args.mode, sim.seed,
                ", ".join(node._bus_config.listen) or node._bus_config.file or "in-process",
            )
            self._wait_for_agents()
            tick_s = 1.0 / (sim.frame_rate * self.args.speed)
            next_wall = time.monotonic()
            begun = False  # tick sim.tick has been announced (clock, perceptions, truth published)
            while True:
                if self._do_ctl():
                    begun = False  # a new episode: announce its tick 0 at once
                if not begun and self._hold():  # paused: no ticks, no physics
                    item = node.next(POLL_S)
                    if item is not None:
                        self._handle(item)
                    if node.stopping.is_set():
                        break
                    next_wall = time.monotonic()  # realtime resumes from the wall time of the resume
                    continue
                if not begun:
                    if self._done():
                        break  # a tick that will not be stepped is not published: nobody acts on it
                    self._register_joining()
                    if self.lockstep:
                        self.coord.begin(sim.tick)
                    self._driver_do = None
                    self._publish(next_wall, tick_s)
                    begun = True
                    next_wall += tick_s
                    self._rate.append(time.monotonic())
                    if len(self._rate) > RATE_WINDOW_TICKS:
                        del self._rate[0]
                ok = self._wait_lockstep() if self.lockstep else self._wait_realtime(next_wall)
                if not ok:
                    continue  # a control request arrived during the tick: serve it, then go on
                if node.stopping.is_set():
                    break
                do = self._driver_do["do"] if self._driver_do else "step"
                if do == "end":
                    log.info("driver %s ended the run at tick %d", self.driver, sim.tick)
                    break
                if do == "reset":
                    self._driver_reset(self._driver_do)
                    begun = False
                    continue
                # in robot order, not arrival order: kicks in one tick act (and draw noise) in the order given
                cmds, self.pending = dict(sorted(self.pending.items())), {}
                sim.step(cmds)
                self.counts["applied"] += len(cmds)
                self.total_ticks += 1
                node.info["tick"] = sim.tick
                if self.paused and self.steps > 0:
                    self.steps -= 1
                begun = False
            for done, box in self._pause_waiters:  # the run ended before the pause point
                box["error"] = "the field server's run ended"
                done.set()
            st = self.stats()
            log.info(
                "field %s done: %d ticks (%.1f simulated s) in %.1f wall s, %d misses, %d rejected",
                k.field, self.total_ticks, self.total_ticks / sim.frame_rate, st["wall_s"], sum(self.misses.values()), st["rejected_total"],
            )
        if self.failure is not None:
            log.error("field %s failed: %s", k.field, self.failure)
            return EXIT_MISSED
        return 0


def main(args: argparse.Namespace) -> int:
    try:
        proc = FieldProcess(args)
    except (ValueError, ScenarioError, FileNotFoundError, KeyFileError) as exc:
        print(f"team-runtime field: {exc}", file=sys.stderr, flush=True)
        return 2
    return proc.run()


if __name__ == "__main__":  # pragma: no cover - the CLI is the usual entry (team-runtime field)
    import sys

    from team_runtime.node import setup_logging

    ap = argparse.ArgumentParser(prog="field_server.process")
    ap.add_argument("--log-level", default="INFO")
    add_arguments(ap)
    a = ap.parse_args()
    setup_logging(a.log_level)
    sys.exit(main(a))
