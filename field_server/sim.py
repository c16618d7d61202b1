"""The field simulation facade: the pure core that the process and experiments drive.

In-process use (no Zenoh)::

    from field_server.sim import FieldSimulation
    from team_runtime.messages import Command

    sim = FieldSimulation(scenario="p1_ball_rival", seed=7)       # roster and pitch from the scenario
    # or: FieldSimulation(load_pitch("spl"), robots=[("blue", 1, nao), ("red", 1, nao)], seed=7)  # nao = load_robot("nao")
    for _ in range(300):
        p = sim.perceptions()[("blue", 1)]                          # Perception for tick sim.tick
        sim.step({("blue", 1): Command(sim.tick, "blue", 1, 0.2, 0.0, 0.0, 0.0, 0.3)})
    print(sim.truth(), sim.events())
    sim.reset(seed=8)                                               # a new random start of the same scenario

Timing (docs/design.md "Time model"): one control tick is one camera frame
(``frame_rate_hz`` of the robot specs, 30 Hz); physics runs fixed steps of
``1 / step_hz`` (100 Hz); tick ``k`` covers physics steps
``round(k * step_hz / frame_rate) .. round((k + 1) * step_hz / frame_rate) - 1``,
so ticks last 3 or 4 steps and the schedule is deterministic.  After
:meth:`reset` the simulation is at tick 0; :meth:`perceptions` and
:meth:`truth` describe the current tick; :meth:`step` applies commands for
the current tick and advances to the next.

Commands: a robot that gets no command in a :meth:`step` keeps walking with
its last command (head target included) — the lockstep deadline and the
realtime watchdog of the process decide when a silent robot is stopped (see
:meth:`stop`) — but a kick acts only in the tick whose command names it, and
only when the ball is within reach in front of the robot: its centre between
the robot's front edge and ``kick_reach + ball radius`` beyond it, and within
``kick_lateral_reach`` of its axis (``model.<name>`` in ``field.toml``).  A
kick sets the ball's velocity to the primitive's speed along the robot's
heading plus the primitive's angle (with Gaussian direction and speed noise)
and keeps the robot standing for ``kick_duration``.

Randomness: one seed.  ``numpy.random.default_rng(seed).spawn(5)`` gives
independent streams for scenario draws, execution (walk noise and kicks),
sensing (odometry, head encoders, localization), the cameras, and spare.
The truth trace depends only on the first two, so whether and how often
perceptions are computed never changes what happens on the pitch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from team_runtime.messages import (
    CameraObject,
    Clock,
    Command,
    GameState,
    Kick,
    Perception,
    Pose2D,
    RefereeEvent,
    RobotRef,
    RobotTruth,
    Truth,
    MAX_OBJECTS,
)
from team_runtime.geometry import wrap_angle
from team_runtime.specs import PitchSpec, RobotSpec

from ._fast import maker
from .camera import CameraRig, Frame
from .config import FieldConfig, load_config
from .physics import PhysicsWorld
from .pitch import FieldGeometry
from .referee import Action, Referee, Rules
from .robots import RobotArray, RobotEntry, RobotId
from .scenario import Scenario, ScenarioError, draw_start, load_scenario

_CAMOBJ, _PERCEPTION, _POSE = maker(CameraObject), maker(Perception), maker(Pose2D)
_ROBOTTRUTH, _TRUTH = maker(RobotTruth), maker(Truth)
_TEAMS = ("blue", "red")
PARKING_MARGIN_M = 1.0  #: penalized robots wait this far beyond the carpet's side edge, m (outside the world)
PARKING_SPACING_M = 0.5  #: and this far apart, m
MAX_TOUCH_RECORDS = 64  #: ball touches kept for play_kick's report
#: A robot walking at v sends the ball off at most (1 + e) v (restitution e <= 1); this factor on
#: the fastest walk also covers execution noise and robots pushed by robots.
BALL_PUSH_FACTOR = 4.0
LINE_CHECK_MARGIN_M = 0.05  #: extra distance at which the per-step goal/out checks switch on, m


class CommandError(ValueError):
    """A command that cannot be applied (unknown robot, wrong type, non-finite value)."""


@dataclass(frozen=True)
class KickOutcome:
    """What became of one kick played out by :meth:`FieldSimulation.play_kick`."""

    kicked: bool  #: the ball was within reach and the kick acted
    scored: str  #: team that scored ("" if none)
    out: bool  #: the ball left the field (SPL)
    first_touch: RobotId | None  #: first robot to touch the ball after the kick
    touched_by: tuple[RobotId, ...]  #: every robot that touched it after the kick, in order
    ball: tuple[float, float]  #: ball position at the end, m
    ball_speed: float  #: ball speed at the end, m/s
    ticks: int  #: ticks played (the kick tick included)
    state: GameState


class FieldSimulation:
    """Pitch, robots, ball, cameras and referee, advanced one control tick at a time.

    ``pitch`` and the free-play ``robots`` models are specs
    (:func:`team_runtime.specs.load_pitch`, :func:`~team_runtime.specs.load_robot`
    resolve names at the edge); a ``scenario`` resolves the names it holds
    (:meth:`Scenario.pitch_spec`, :meth:`Scenario.robot_specs`).
    """

    def __init__(
        self,
        pitch: PitchSpec | None = None,
        robots: Sequence[tuple[str, int, RobotSpec]] | None = None,
        config: FieldConfig | str | Path | None = None,
        seed: int = 0,
        scenario: str | Path | Scenario | None = None,
    ):
        self.cfg = config if isinstance(config, FieldConfig) else load_config(config)
        sc = self._scenario_of(scenario) if scenario is not None else None
        if pitch is None:
            pitch = sc.pitch_spec() if sc is not None else None
            if pitch is None:
                raise ValueError("give a pitch (a PitchSpec: team_runtime.specs.load_pitch) or a scenario that names one")
        if not isinstance(pitch, PitchSpec):
            raise TypeError(f"pitch must be a PitchSpec (resolve names with team_runtime.specs.load_pitch), got {pitch!r}")
        self.pitch = pitch
        self.geometry = FieldGeometry(self.pitch)
        self.scenario: Scenario | None = None
        self._free_roster = list(robots) if robots is not None else None
        if (robots is None) == (sc is None):
            raise ValueError("give either robots=[(team, number, model), ...] (free play) or a scenario (its roster), not both")
        self._seed(seed)
        self._roster: list[tuple[str, int, str]] | None = None  # (team, number, model name) of the built roster
        self.reset(scenario=sc, seed=None)

    # ------------------------------------------------------------ setup

    def _scenario_of(self, scenario: str | Path | Scenario) -> Scenario:
        return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)

    def _seed(self, seed: int) -> None:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        self.seed = int(seed)
        streams = np.random.default_rng(self.seed).spawn(5)
        self._rng_scenario, self._rng_exec, self._rng_sense, self._rng_camera, _ = streams

    def _build(self, roster: list[tuple[str, int, RobotSpec]]) -> None:
        if not roster:
            raise ValueError("a simulation needs at least one robot")
        seen = set()
        slots = len(self.cfg.referee.formation_x)
        for team in _TEAMS:
            if sum(1 for e in roster if e[0] == team) > slots:
                raise ValueError(f"team {team} has more robots than the {slots} kick-off formation slots (referee.formation)")
        for entry in roster:
            if len(entry) != 3:
                raise ValueError(f"robot entry {entry!r} is not (team, number, model)")
            team, number, model = entry
            if not isinstance(model, RobotSpec):
                raise TypeError(f"robot {team}/{number}: the model must be a RobotSpec (team_runtime.specs.load_robot), got {model!r}")
            if team not in _TEAMS:
                raise ValueError(f"robot {entry!r}: team must be blue or red")
            if isinstance(number, bool) or not isinstance(number, int) or not 1 <= number <= 11:
                raise ValueError(f"robot {entry!r}: number must be 1..11")
            if (team, number) in seen:
                raise ValueError(f"robot {team}/{number} appears twice")
            seen.add((team, number))
        entries = [
            RobotEntry(t, n, spec.name, spec, self.cfg.model(spec.name)) for t, n, spec in roster
        ]
        rates = {e.spec.camera.frame_rate_hz for e in entries}
        if len(rates) != 1:
            raise ValueError(f"all robots must share one camera frame rate (the control tick); got {sorted(rates)} Hz")
        self.frame_rate = rates.pop()
        self.entries = tuple(entries)
        self.ids: tuple[RobotId, ...] = tuple(e.rid for e in entries)
        self.index: dict[RobotId, int] = {rid: i for i, rid in enumerate(self.ids)}
        self.robots = RobotArray(entries, self.cfg)
        self.world = PhysicsWorld(self.pitch, self.geometry, [e.spec for e in entries], self.cfg.physics)
        self.rig = CameraRig(entries, self.geometry.landmarks, self.pitch.ball_radius, self.cfg.camera)
        self.footprint = {e.rid: 0.5 * math.hypot(e.spec.body.length, e.spec.body.width) for e in entries}
        self._push_speed = BALL_PUSH_FACTOR * max(
            max(e.spec.walk.forward_max, e.spec.walk.backward_max, e.spec.walk.strafe_max) for e in entries
        )
        self._roster = [(t, n, spec.name) for t, n, spec in roster]

    # ------------------------------------------------------------ reset

    def reset(self, scenario: str | Path | Scenario | None = None, seed: int | None = None) -> None:
        """Start again at tick 0: a new draw of the current scenario, or ``scenario``.

        ``seed`` re-seeds every stream (same seed, same scenario => same run);
        without it the streams continue, so repeated resets give new episodes.
        """
        if seed is not None:
            self._seed(seed)
        if scenario is not None:
            sc = self._scenario_of(scenario)
            sc_pitch = sc.pitch_spec()
            if sc_pitch is not None and sc_pitch.name != self.pitch.name:
                raise ScenarioError(f"scenario {sc.name} is for pitch {sc.pitch!r}, this simulation has {self.pitch.name!r}")
            self.scenario = sc
        sc = self.scenario
        if sc is not None:
            if sc.roster != self._roster:
                self._build(sc.robot_specs())
                self._roster = sc.roster
        elif self._roster is None:
            self._build(self._free_roster)
        if sc is not None:
            rules = sc.rules
            full_time = sc.mode == "match"
        else:
            rules = Rules(GameState.PLAYING, "kickoff", "place", None, False, self.cfg.referee.kickoff_team)
            full_time = False
        self.full_time = full_time
        self.referee = Referee(self.geometry, self.cfg.referee, list(self.ids), rules, full_time=full_time)
        self.robots.reset_state()
        self.penalized = np.zeros(len(self.ids), dtype=bool)
        for i in range(len(self.ids)):
            self.world.set_robot_solid(i, True)
        # per-robot bias: config overrides were applied by RobotArray; scenario ones on top
        if sc is not None:
            for r in sc.robots:
                i = self.index[r.rid]
                if r.bias_strafe_frac is not None:
                    self.robots.bias[i, 0] = r.bias_strafe_frac
                if r.bias_turn_per_m is not None:
                    self.robots.bias[i, 1] = r.bias_turn_per_m
        self.tick = 0
        self._steps = 0
        self.world.last_touch = None
        self.world.clear_records()
        if sc is not None and sc.mode == "scenario":
            start = draw_start(
                sc,
                self._rng_scenario,
                half_length=self.pitch.half_length,
                half_width=self.pitch.half_width,
                ball_radius=self.pitch.ball_radius,
                footprints=self.footprint,
                min_separation=self.cfg.referee.min_placement_distance,
                attempts=self.cfg.referee.placement_attempts,
            )
            self.world.place_ball(*start.ball)
            for rid, pose in start.poses.items():
                self.world.place_robot(self.index[rid], *pose)
            for rid, (pan, nod) in start.heads.items():
                i = self.index[rid]
                self.robots.head_target[i] = np.clip((pan, nod), self.robots.head_lo[i], self.robots.head_hi[i])
                self.robots.head[i] = self.robots.head_target[i]
        else:
            self._place_kickoff(rules.kickoff_team)
        self.robots.head_meas = self.robots.head.copy()
        self.robots.init_localization(self._rng_sense)
        self._invalidate()
        self.referee.events.append(
            RefereeEvent(0, 0.0, "scenario", self.referee.state, "", f"{sc.name if sc else 'free'} seed={self.seed}", 0, 0)
        )
        self.stats = {"kicks": 0, "kicks_missed": 0, "collisions": 0}

    def _invalidate(self) -> None:
        self._perc: dict[RobotId, Perception] | None = None
        self._truth: Truth | None = None
        self._poses: np.ndarray | None = None

    def _robot_poses(self) -> np.ndarray:
        """True (N, 3) poses of the current tick, heading not wrapped (cached; do not modify)."""
        if self._poses is None:
            self._poses = self.world.robot_poses()
        return self._poses

    # ------------------------------------------------------------ timing

    @property
    def step_hz(self) -> float:
        return self.cfg.physics.step_hz

    @property
    def sim_time(self) -> float:
        """Simulated seconds since the reset (at the start of the current tick)."""
        return self._steps / self.step_hz

    def tick_end_step(self, k: int) -> int:
        """Physics step at which tick ``k`` ends: ``round((k + 1) * step_hz / frame_rate)``."""
        return int(math.floor((k + 1) * self.step_hz / self.frame_rate + 0.5))

    @property
    def state(self) -> GameState:
        return self.referee.state

    @property
    def score(self) -> tuple[int, int]:
        """(blue, red) goals."""
        return self.referee.score["blue"], self.referee.score["red"]

    # ------------------------------------------------------------ commands

    def validate_command(self, key: RobotId | None, cmd: object) -> str | None:
        """Why ``cmd`` (for robot ``key``) cannot be applied, or ``None`` if it can."""
        if type(cmd) is not Command:
            return f"expected a Command, got {type(cmd).__name__}"
        rid = (cmd.team, cmd.number)
        if key is not None and tuple(key) != rid:
            return f"command for {cmd.team}/{cmd.number} given for robot {key[0]}/{key[1]}"
        if rid not in self.index:
            return f"unknown robot {cmd.team}/{cmd.number} (on the pitch: {', '.join(f'{t}/{n}' for t, n in self.ids)})"
        values = (cmd.forward, cmd.strafe, cmd.turn, cmd.head_pan, cmd.head_nod)
        try:
            if all(map(math.isfinite, values)):
                if cmd.kick is None or type(cmd.kick) is Kick:
                    return None
                return f"kick {cmd.kick!r} is not one of {[k.value for k in Kick]}"
        except TypeError:
            pass
        names = ("forward", "strafe", "turn", "head_pan", "head_nod")
        bad = next(n for n, v in zip(names, values) if not isinstance(v, (int, float)) or not math.isfinite(v))
        return f"{bad} = {getattr(cmd, bad)!r} is not a finite number"

    def _apply(self, commands: Mapping[RobotId, Command]) -> None:
        idx, vals = [], []
        index = self.index
        for key, cmd in commands.items():
            rid = (cmd.team, cmd.number) if type(cmd) is Command else None
            i = index.get(rid)
            if i is None or key != rid or (cmd.kick is not None and type(cmd.kick) is not Kick):
                raise CommandError(self.validate_command(key, cmd) or f"bad command for {key!r}")
            idx.append(i)
            vals.append((cmd.forward, cmd.strafe, cmd.turn, cmd.head_pan, cmd.head_nod))
        try:
            v = np.array(vals, dtype=float)
            finite = bool(np.isfinite(v).all())
        except (TypeError, ValueError):
            finite = False
        if not finite:
            for key, cmd in commands.items():
                why = self.validate_command(key, cmd)
                if why:
                    raise CommandError(why)
        self.robots.set_commands(idx, v)
        if self.state is not GameState.PLAYING:
            return
        t = self.sim_time
        for i, cmd in zip(idx, commands.values()):
            if cmd.kick is not None and not self.penalized[i] and self.robots.busy_until[i] <= t:
                if self._kick(i, cmd.kick):
                    self.stats["kicks"] += 1
                else:
                    self.stats["kicks_missed"] += 1

    def stop(self, rid: RobotId) -> None:
        """Make robot ``rid`` stand still until its next command (watchdog, missed deadlines)."""
        self.robots.stop(self.index[tuple(rid)])

    def ball_in_reach(self, rid: RobotId) -> bool:
        """Whether robot ``rid`` could kick the ball now (see the module docstring for the reach)."""
        return self._reach(self.index[tuple(rid)]) is not None

    def _reach(self, i: int) -> tuple[float, float] | None:
        body = self.world.bodies[i]
        (x, y), th = body.position, body.angle
        bx, by, _, _ = self.world.ball_state()
        c, s = math.cos(th), math.sin(th)
        rx = c * (bx - x) + s * (by - y)
        ry = -s * (bx - x) + c * (by - y)
        e = self.entries[i]
        front = e.spec.body.length / 2.0
        if front <= rx <= front + e.params.kick_reach + self.pitch.ball_radius and abs(ry) <= e.params.kick_lateral_reach:
            return rx, ry
        return None

    def _kick(self, i: int, kick: Kick) -> bool:
        if self._reach(i) is None:
            return False
        e = self.entries[i]
        prim = e.params.kicks[kick]
        kc = self.cfg.kick
        z = self._rng_exec.standard_normal(2)
        ang = self.world.bodies[i].angle + prim.angle + kc.direction_noise * z[0]
        speed = max(0.0, prim.speed * (1.0 + kc.speed_noise_frac * z[1]))
        self.world.set_ball_velocity(speed * math.cos(ang), speed * math.sin(ang))
        self.world.last_touch = i
        self.world.touches.append(i)
        self.robots.busy_until[i] = self.sim_time + e.params.kick_duration
        return True

    # ------------------------------------------------------------ stepping

    def step(self, commands: Mapping[RobotId, Command] | None = None) -> None:
        """Apply ``commands`` for the current tick and simulate to the next tick."""
        if commands:
            self._apply(commands)
        ref, robots, world = self.referee, self.robots, self.world
        robots.frozen = self.penalized | (not ref.may_walk)
        robots.draw_tick_noise(self._rng_exec)
        start = self._steps
        end = self.tick_end_step(self.tick)
        dt = 1.0 / self.step_hz
        dt_tick = (end - start) * dt
        vx, vy, w = robots.plan_tick(world.robot_angles(), dt_tick, start * dt)
        world.set_robot_velocities(vx, vy, w)
        tick = self.tick

        def on_step(k: int, bx: float, by: float) -> None:
            # referee decisions on the ball act at once; on the robots from the next tick
            if ref.state is GameState.PLAYING:
                acts = ref.on_step(tick, (start + k + 1) * dt, bx, by, world.last_touch)
                if acts:
                    self._do(acts)

        # the goal and out checks after every physics step are only needed when the ball
        # could reach a line during this tick: its speed, or a robot's push, bounds its travel
        bx, by, bvx, bvy = world.ball_state()
        reach = (math.hypot(bvx, bvy) + self._push_speed) * dt_tick + LINE_CHECK_MARGIN_M + self.pitch.ball_radius
        near_line = self.pitch.half_length - abs(bx) <= reach or self.pitch.half_width - abs(by) <= reach
        world.advance(end - start, on_step if near_line and ref.state is GameState.PLAYING else None)
        self._steps = end
        robots.head_step(dt_tick)
        self.tick += 1
        if world.robot_contacts:
            for i, j in sorted(set(world.robot_contacts)):
                (ta, na), (tb, nb) = self.ids[i], self.ids[j]
                ref._event(self.tick, self.sim_time, "collision", "", f"{ta}/{na} {tb}/{nb}")
                self.stats["collisions"] += 1
            world.robot_contacts = []
        if len(world.touches) > MAX_TOUCH_RECORDS:
            world.touches = world.touches[-MAX_TOUCH_RECORDS:]
        self._poses = None
        xy = self._robot_poses()[:, :2]
        acts = ref.on_tick(self.tick, self.sim_time, dt_tick, xy, self.penalized)
        robots.finish_tick(self._rng_sense, dt_tick)
        poses = self._poses
        self._invalidate()
        if acts:
            self._do(acts)  # may move robots: their poses are read again
        else:
            self._poses = poses

    def run(self, ticks: int, commands: Mapping[RobotId, Command] | None = None) -> None:
        """Step ``ticks`` times, repeating ``commands`` (their kicks only on the first tick)."""
        for k in range(ticks):
            self.step(commands if k == 0 else None)

    # ------------------------------------------------------------ referee actions

    def _do(self, actions: Iterable[Action]) -> None:
        for a in actions:
            if a.kind == "kickoff_placement":
                self._place_kickoff(a.team)
            elif a.kind == "place_ball":
                self.world.place_ball(a.x, a.y)
                self.world.last_touch = None
            elif a.kind == "penalize":
                self._penalize(a.robot)
            elif a.kind == "unpenalize":
                self._unpenalize(a.robot)
            else:  # pragma: no cover - a referee bug
                raise RuntimeError(f"unknown referee action {a.kind!r}")

    def kickoff_poses(self, kicking_team: str) -> dict[RobotId, tuple[float, float, float]]:
        """Kick-off formation: ``referee.formation`` fractions, mirrored for red; the
        kicking team's highest number stands ``kickoff_distance`` behind the ball."""
        rc = self.cfg.referee
        L2, W2 = self.pitch.half_length, self.pitch.half_width
        out: dict[RobotId, tuple[float, float, float]] = {}
        for team in _TEAMS:
            nums = sorted(n for t, n in self.ids if t == team)
            s = 1.0 if team == "blue" else -1.0
            heading = 0.0 if team == "blue" else math.pi
            for p, n in enumerate(nums):
                if team == kicking_team and p == len(nums) - 1:
                    x, y = -rc.kickoff_distance, 0.0
                else:
                    x, y = rc.formation_x[p] * L2, rc.formation_y[p] * W2
                out[(team, n)] = (s * x, s * y, heading)
        return out

    def _place_kickoff(self, team: str) -> None:
        self.world.place_ball(0.0, 0.0)
        self.world.last_touch = None
        for rid, pose in self.kickoff_poses(team).items():
            i = self.index[rid]
            if not self.penalized[i]:
                self.world.place_robot(i, *pose)
        self.robots.walk[:] = 0.0

    def _penalize(self, i: int) -> None:
        self.penalized[i] = True
        self.world.set_robot_solid(i, False)
        # parked off the carpet, one spot each: penalized robots are out of the game (SPL rules);
        # they collide with nothing, so the spot only has to be outside everything
        self.world.place_robot(i, 0.0, self.pitch.carpet_width / 2.0 + PARKING_MARGIN_M + PARKING_SPACING_M * i, 0.0)
        self.robots.walk[i] = 0.0

    def _unpenalize(self, i: int) -> None:
        self.penalized[i] = False
        team = self.ids[i][0]
        s = 1.0 if team == "blue" else -1.0
        by = self.world.ball.position.y
        side = -1.0 if by > 0 else 1.0  # the touch line farther from the ball
        x = -s * self.cfg.referee.penalty_reentry_x
        self.world.set_robot_solid(i, True)
        self.world.place_robot(i, x, side * self.pitch.half_width, -side * math.pi / 2.0)

    # ------------------------------------------------------------ direct placement

    def place(
        self,
        ball: tuple[float, ...] | None = None,
        robots: Mapping[RobotId, tuple[float, float, float]] | None = None,
        heads: Mapping[RobotId, tuple[float, float]] | None = None,
    ) -> None:
        """Teleport the ball ``(x, y[, vx, vy])`` and robots ``{id: (x, y, theta)}``; set head angles.

        The tick does not change; walk states of moved robots are zeroed.  For
        oracles and tests ("place the attacker, goalie and ball like this").
        """
        if ball is not None:
            if len(ball) not in (2, 4) or not all(math.isfinite(v) for v in ball):
                raise ValueError(f"ball must be (x, y) or (x, y, vx, vy) of finite numbers, got {ball!r}")
            self.world.place_ball(*[float(v) for v in ball])
            self.world.last_touch = None
        for rid, pose in (robots or {}).items():
            rid = tuple(rid)
            if rid not in self.index:
                raise ValueError(f"unknown robot {rid!r}")
            if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
                raise ValueError(f"pose of {rid} must be (x, y, theta) of finite numbers, got {pose!r}")
            i = self.index[rid]
            self.world.place_robot(i, *[float(v) for v in pose])
            self.robots.walk[i] = 0.0
        for rid, (pan, nod) in (heads or {}).items():
            i = self.index[tuple(rid)]
            hv = np.clip((pan, nod), self.robots.head_lo[i], self.robots.head_hi[i])
            self.robots.head[i] = hv
            self.robots.head_target[i] = hv
            self.robots.head_meas[i] = hv
        self._invalidate()

    def set_bias(self, rid: RobotId, strafe_frac: float | None = None, turn_per_m: float | None = None) -> None:
        """Systematic walk bias of one robot (paper 1's limping robot); ``turn_per_m`` in rad/m."""
        i = self.index[tuple(rid)]
        if strafe_frac is not None:
            self.robots.bias[i, 0] = float(strafe_frac)
        if turn_per_m is not None:
            self.robots.bias[i, 1] = float(turn_per_m)

    def play_kick(
        self,
        kicker: RobotId,
        kick: Kick,
        horizon_s: float = 6.0,
        commands: Mapping[RobotId, Command] | None = None,
    ) -> KickOutcome:
        """Kick now and play on until the ball rests, a goal, an out, or ``horizon_s``.

        Other robots keep their commands (``commands`` sets some for the kick
        tick; the kicker's walk part is ignored).  Usage for an oracle::

            sim.reset("p2_goal_score", seed=1)
            sim.place(ball=(3.3, 0.2), robots={("blue", 1): (3.05, 0.2, 0.0), ("red", 1): (4.2, 0.0, math.pi)})
            out = sim.play_kick(("blue", 1), Kick.FAR_LEFT)
            out.scored == "blue", out.first_touch
        """
        kicker = tuple(kicker)
        i = self.index[kicker]
        cmds = dict(commands or {})
        h = self.robots.head_target[i]
        cmds[kicker] = Command(self.tick, kicker[0], kicker[1], 0.0, 0.0, 0.0, float(h[0]), float(h[1]), kick)
        self.stop(kicker)
        before_kicks = self.stats["kicks"]
        score0 = dict(self.referee.score)
        self.world.touches = []
        ticks = 0
        limit = max(1, int(math.ceil(horizon_s * self.frame_rate)))
        outs = 0
        self.step(cmds)
        ticks += 1
        kicked = self.stats["kicks"] > before_kicks
        if kicked:
            self.world.touches = []
        while ticks < limit:
            ev = [e for e in self.referee.events if e.kind in ("goal", "out") and not e.detail.startswith("penalty")]
            outs = sum(1 for e in ev if e.kind == "out")
            if any(e.kind == "goal" for e in ev) or outs or self.state is not GameState.PLAYING:
                break
            _, _, vx, vy = self.world.ball_state()
            if math.hypot(vx, vy) == 0.0:
                break
            self.step()
            ticks += 1
        ev = [e for e in self.referee.events if e.kind in ("goal", "out") and not e.detail.startswith("penalty")]
        scored = next((t for t in _TEAMS if self.referee.score[t] > score0[t]), "")
        touched = tuple(self.ids[j] for j in self.world.touches)
        bx, by, vx, vy = self.world.ball_state()
        return KickOutcome(
            kicked=kicked,
            scored=scored,
            out=any(e.kind == "out" for e in ev),
            first_touch=touched[0] if touched else None,
            touched_by=touched,
            ball=(bx, by),
            ball_speed=math.hypot(vx, vy),
            ticks=ticks,
            state=self.state,
        )

    # ------------------------------------------------------------ outputs

    def clock(self, lockstep: bool = True, agents: tuple[RobotRef, ...] = ()) -> Clock:
        """The clock of the current tick; ``agents``: the robots whose commands a lockstep tick waits for."""
        return Clock(self.tick, self.sim_time, self.state, lockstep, agents)

    def events(self) -> list[RefereeEvent]:
        """Referee events since the last call."""
        return self.referee.drain()

    def truth(self) -> Truth:
        """Ground truth at the current tick."""
        if self._truth is None:
            bx, by, vx, vy = self.world.ball_state()
            head = self.robots.head
            poses = self._robot_poses().copy()
            poses[:, 2] = wrap_angle(poses[:, 2])
            pl, hl, pen = poses.tolist(), head.tolist(), self.penalized.tolist()
            rts = [
                _ROBOTTRUTH(team, n, _POSE(p[0], p[1], p[2]), h[0], h[1], q)
                for (team, n), p, h, q in zip(self.ids, pl, hl, pen)
            ]
            self._truth = _TRUTH(
                self.tick, self.sim_time, tuple(rts), bx, by, vx, vy, self.referee.score["blue"], self.referee.score["red"], self.state
            )
        return self._truth

    def true_poses(self) -> np.ndarray:
        """(N, 3) true poses (x, y, heading wrapped) in roster order (see :attr:`ids`)."""
        p = self.world.robot_poses()
        p[:, 2] = wrap_angle(p[:, 2])
        return p

    def camera_frame(self, noise: bool = True) -> Frame:
        """Raw camera detections of the current tick (a :class:`field_server.camera.Frame`).

        With ``noise=False`` the projection is exact and draws nothing from the
        camera stream (for tests and oracles).
        """
        poses = self._robot_poses()
        bx, by, _, _ = self.world.ball_state()
        return self.rig.frame(poses, self.robots.head, (bx, by), ~self.penalized, self._rng_camera if noise else None)

    def perceptions(self) -> dict[RobotId, Perception]:
        """One :class:`Perception` per robot for the current tick (computed once per tick)."""
        if self._perc is None:
            poses = self._robot_poses()
            bx, by, _, _ = self.world.ball_state()
            fr = self.rig.frame(poses, self.robots.head, (bx, by), ~self.penalized, self._rng_camera)
            rb = self.robots
            est = poses + rb.loc_err
            est[:, 2] = wrap_angle(est[:, 2])
            t = self.sim_time
            obj = list(map(_CAMOBJ, fr.kind_enum, fr.u, fr.v, fr.area, fr.clipped, fr.tag))
            st = fr.starts
            odom = rb.odom.tolist()
            hm = rb.head_meas.tolist()
            el = est.tolist()
            out: dict[RobotId, Perception] = {}
            tick = self.tick
            for i, (team, n) in enumerate(self.ids):
                o, h, e = odom[i], hm[i], el[i]
                out[(team, n)] = _PERCEPTION(
                    tick, t, team, n, h[0], h[1], o[0], o[1], o[2], _POSE(e[0], e[1], e[2]),
                    tuple(obj[st[i] : min(st[i + 1], st[i] + MAX_OBJECTS)]),
                )
            self._perc = out
        return self._perc
