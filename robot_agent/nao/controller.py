"""The NAO controller of the agent process: tracker -> hierarchical CBR-neural adaptation -> command.

Paper 2 Fig. 4 as a control loop, one call of :meth:`NaoController.step` per
perception:

1. the EKF ball tracker (paper 2 §3.1) updates from the percept, the head
   angles and the odometry;
2. the case features are built in the canonical frame of a robot that
   attacks +x (a red robot's view is rotated by pi): its own pose from
   ``perception.pose``, the ball from the tracker, the goalie from the rival
   it sees nearest the goalie's line (running estimate; its assumed spot when
   never seen);
3. the hierarchy adapts Role -> Skill -> Behaviors -> Primitives top-down
   (:class:`~robot_agent.nao.hierarchy.HierarchicalAdapter`; MLPs at the
   levels that have them when the memory carries weights, else rules);
4. the behaviour and primitive become a command (the "Robot_Reactive level"
   that sets the values of the primitive behaviours): face the ball (turn),
   approach it (walk), align behind it towards the goal (circle), kick (fine
   positioning, then the kick primitive under goal_score, or a walk push in
   the primitive's direction under dribble); search the ball (turn and sweep
   the head) when the tracker has lost it.  The head tracks the ball and now
   and then glances at the opponent goal to see the goalie (active vision).

This module never imports torch (unless the memory has MLP weights and the
MLP path is used), zenoh or field_server.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from team_runtime.geometry import HEAD_MIN_RANGE, head_angles, to_robot, wrap_angle
from team_runtime.messages import BallEstimate, Command, Kick, Perception, Pose2D
from team_runtime.specs import PitchSpec, RobotSpec

from ..errors import require_spec
from ..tracking import BallTracker, TrackedBall, load_tracker_config, to_field
from .config import NaoConfig, NaoConfigError, load_nao_config
from .features import Geometry, Situation, canonical, canonical_heading
from .hierarchy import Decision, HierarchicalAdapter
from .perception import GoalieSensing, goalie_position
from .rules import load_rules
from .store import load_memory


@dataclass(frozen=True)
class ControllerParams:
    """``nao.toml`` [controller] (units in the names)."""

    memory: str
    turn_gain: float
    walk_gain: float
    approach_slow_m: float
    kick_margin_m: float
    kick_heading_tolerance_deg: float
    push_s: float
    search_turn_rad_s: float
    search_back_m_s: float
    search_back_within_m: float
    search_period_s: float
    search_pan_frac: float
    search_far_nod_deg: float
    glance_every_s: float
    glance_s: float
    goalie_offset_m: float
    goalie_memory: float
    defender_distance_m: float
    keeper_line_m: float
    keeper_max_y_m: float

    @classmethod
    def from_config(cls, cfg: NaoConfig) -> "ControllerParams":
        """From ``cfg.controller``, checked by :class:`~robot_agent.nao.config.ControllerFile` when the file was read."""
        if not cfg.controller:
            raise NaoConfigError(f"{cfg.source}: missing table [controller]")
        return cls(**dict(cfg.controller))


def default_memory_path(cfg: NaoConfig | None = None) -> Path:
    """The case memory shipped with the package (``nao.toml`` controller.memory)."""
    params = ControllerParams.from_config(cfg or load_nao_config())
    return Path(str(resources.files("robot_agent.nao") / params.memory))


def _clamp(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


class NaoController:
    """One NAO's controller: ``step(perception) -> Command``, ``ball_estimate()`` for the team world.

    ``memory_path`` is a file written by :func:`robot_agent.nao.store.save_memory`
    (None: the shipped one).  ``adaptation`` is ``"mlp"``, ``"rules"`` or
    ``"retrieval"``; by default ``"mlp"`` when the memory has weights, else
    ``"rules"``.  ``seed`` is accepted for the agent interface; the
    controller itself draws no random numbers.
    """

    #: its tracker (:attr:`tracker`) runs first in each :meth:`step`; then paper 2's
    #: Situation, the Role/Skill/Behaviors/Primitives adaptation (a query of
    #: :class:`HierarchicalAdapter`) and the command
    REQUIRES: tuple[str, ...] = ("Perception", "TrackedBall")
    PROVIDES: tuple[str, ...] = ("Command",)

    def __init__(
        self,
        robot: RobotSpec,
        pitch: PitchSpec,
        team: str,
        number: int,
        memory_path: str | Path | None = None,
        seed: int = 0,
        *,
        adaptation: str | None = None,
        config: NaoConfig | None = None,
    ):
        self.robot = require_spec(robot, RobotSpec, "robot")
        self.pitch = require_spec(pitch, PitchSpec, "pitch")
        if team not in ("blue", "red"):
            raise NaoConfigError(f"team must be 'blue' or 'red', got {team!r}")
        if isinstance(number, bool) or not isinstance(number, int) or number < 1:
            raise NaoConfigError(f"number must be a positive shirt number, got {number!r}")
        self.team, self.number, self.seed = team, number, int(seed)
        self.cfg = config or load_nao_config()
        self.params = ControllerParams.from_config(self.cfg)
        self.geo = Geometry(self.pitch.half_length, self.pitch.half_length, 0.0)
        path = Path(memory_path) if memory_path is not None else default_memory_path(self.cfg)
        want_mlp = adaptation in (None, "mlp")
        loaded = load_memory(path, self.cfg, with_mlps=want_mlp)
        self.memory_info = loaded.info
        if adaptation is None:
            adaptation = "mlp" if loaded.mlps else "rules"
        if adaptation == "mlp" and not loaded.mlps:
            raise NaoConfigError(f"{path} has no MLP weights; use adaptation='rules'")
        self.adaptation = adaptation
        self.adapter = HierarchicalAdapter(loaded.memory, self.cfg, self.geo, load_rules(self.cfg), loaded.mlps)
        tcfg = load_tracker_config()
        self.camera_forward = self.robot.camera.forward
        self.tracker = BallTracker(
            self.robot.camera, ball_radius=self.pitch.ball_radius, config=tcfg, camera_forward=self.camera_forward
        )
        self.kick_x = self.robot.body.length / 2.0 + self.cfg.kick.reach / 2.0 + self.pitch.ball_radius
        self.sensing = GoalieSensing.from_config(self.cfg, self.robot.camera)
        self.goalie: tuple[float, float] | None = None  # canonical frame
        self.last_decision: Decision | None = None
        self.last_situation: Situation | None = None  #: the situation of ``last_decision``
        self.behaviour = "search_ball"
        self._t0: float | None = None
        self._push_until = -1.0
        self._push: tuple[float, float] = (0.0, 0.0)
        self._pose: Pose2D | None = None
        self._ball: TrackedBall | None = None

    # ------------------------------------------------------------ outputs
    def ball_estimate(self) -> BallEstimate | None:
        """The tracker's ball in the field frame (for the team-world message), or None."""
        if self._ball is None or self._pose is None:
            return None
        return to_field(self._ball, self._pose)

    def ball_seen_estimate(self) -> BallEstimate | None:
        """The tracker's ball in the field frame while it is tracked (None once lost): the monitor's estimate."""
        if self._ball is None or self._ball.lost:
            return None
        return self.ball_estimate()

    # ------------------------------------------------------------ helpers
    def _cmd(self, p: Perception, fwd: float, strafe: float, turn: float, head: tuple[float, float], kick: Kick | None = None) -> Command:
        w, h = self.robot.walk, self.robot.head
        return Command(
            tick=p.tick, team=self.team, number=self.number,
            forward=_clamp(fwd, -w.backward_max, w.forward_max),
            strafe=_clamp(strafe, -w.strafe_max, w.strafe_max),
            turn=_clamp(turn, -w.turn_max, w.turn_max),
            head_pan=_clamp(head[0], h.pan_min, h.pan_max),
            head_nod=_clamp(head[1], h.nod_min, h.nod_max),
            kick=kick,
        )

    def _head_at(self, x: float, y: float, z: float = 0.0) -> tuple[float, float]:
        z = z if z else self.pitch.ball_radius
        return head_angles(x, y, z, self.robot.camera, self.camera_forward, min_range=HEAD_MIN_RANGE)

    def _sweep(self, t: float) -> tuple[float, float]:
        pr, h = self.params, self.robot.head
        pan = pr.search_pan_frac * h.pan_max * math.sin(2.0 * math.pi * t / pr.search_period_s)
        near = int(t / pr.search_period_s) % 2 == 0
        return pan, (h.nod_max if near else math.radians(pr.search_far_nod_deg))

    # ------------------------------------------------------------ the loop
    def step(self, perception: Perception) -> Command:
        """One control step: the command answering ``perception`` (same tick)."""
        p = perception
        if (p.team, p.number) != (self.team, self.number):
            raise NaoConfigError(f"perception of {p.team}/{p.number} given to the controller of {self.team}/{self.number}")
        if self._t0 is None:
            self._t0 = p.sim_time
        t = p.sim_time - self._t0
        est = self.tracker.step(p)
        self._pose, self._ball = p.pose, est
        px, py = canonical(self.team, p.pose.x, p.pose.y)
        pose_c = Pose2D(px, py, canonical_heading(self.team, p.pose.theta))
        pr = self.params
        fix = goalie_position(
            p, pose_c, self.robot.camera, camera_forward=self.camera_forward, body=self.robot.body,
            sensing=self.sensing, goal_x=self.geo.goal_x, goalie_offset=pr.goalie_offset_m,
            max_lateral=self.pitch.half_width,
        )
        if fix is not None:
            g = (fix.x, fix.y)
            a = pr.goalie_memory if self.goalie is not None else 1.0
            self.goalie = g if self.goalie is None else (
                (1 - a) * self.goalie[0] + a * g[0], (1 - a) * self.goalie[1] + a * g[1])
        gx, gy = self.goalie if self.goalie is not None else (self.geo.goal_x - pr.goalie_offset_m, 0.0)

        if t < self._push_until:  # a dribble push in progress
            return self._cmd(p, *self._push, 0.0, self._head_at(0.25, 0.0))
        if est is None or est.lost:
            self.behaviour = "search_ball"
            self.last_decision = None
            return self._search(p, est, t)

        bf = to_field(est, p.pose)
        bx, by = canonical(self.team, bf.x, bf.y)
        s = Situation(pose_c.x, pose_c.y, pose_c.theta, gx, gy, bx, by)
        d = self.adapter.decide(s, self.adaptation)
        self.last_decision, self.last_situation = d, s
        role = d.role or "attacker"
        head = self._head_at(est.x, est.y)
        dist = math.hypot(est.x, est.y)
        glance = (t % pr.glance_every_s) < pr.glance_s and dist > 0.6 and est.seen
        if glance:
            head = self._head_at(*to_robot(pose_c, gx, gy), z=self.robot.body.height / 2.0)
        if role != "attacker":
            self.behaviour = role
            return self._positional(p, pose_c, est, bx, by, role, head)
        behavior = d.behavior or "approach_ball"
        self.behaviour = behavior
        bearing = math.atan2(est.y, est.x)
        if behavior == "search_ball":
            return self._search(p, est, t)
        if behavior == "face_ball":
            return self._cmd(p, 0.0, 0.0, pr.turn_gain * bearing, head)
        # the goal direction from the ball, in the robot frame
        to_goal_c = math.atan2(self.geo.goal_y - by, self.geo.goal_x - bx)
        goal_dir = wrap_angle(to_goal_c - pose_c.theta)
        ux, uy = math.cos(goal_dir), math.sin(goal_dir)
        if behavior == "approach_ball":
            slow = _clamp((dist - self.kick_x) / pr.approach_slow_m, 0.0, 1.0)
            fwd = self.robot.walk.forward_max * slow * max(0.0, math.cos(bearing))
            return self._cmd(p, fwd, 0.0, pr.turn_gain * bearing, head)
        if behavior == "align_to_target":
            # walk to the spot behind the ball on the ball->goal line, facing the ball
            tx, ty = est.x - self.kick_x * ux, est.y - self.kick_x * uy
            return self._cmd(p, pr.walk_gain * tx, pr.walk_gain * ty, pr.turn_gain * bearing, head)
        # kick_ball: fine positioning, then the primitive
        prim = d.primitive or "straight"
        ex, ey = est.x - self.kick_x, est.y
        heading_err = goal_dir
        front = self.robot.body.length / 2.0
        m = pr.kick_margin_m
        ready = (
            front + m <= est.x <= front + self.cfg.kick.reach + self.pitch.ball_radius - m
            and abs(ey) <= self.cfg.kick.lateral_reach - m
            and abs(heading_err) <= math.radians(pr.kick_heading_tolerance_deg)
        )
        if not ready:
            return self._cmd(p, pr.walk_gain * ex, pr.walk_gain * ey, pr.turn_gain * heading_err, head)
        if d.skill == "dribble":
            phi = self.cfg.kick.angle(prim)
            w = self.robot.walk
            c, sn = math.cos(phi), math.sin(phi)
            scale = min(w.forward_max / max(abs(c), 1e-9), w.strafe_max / max(abs(sn), 1e-9))
            self._push = (scale * c, scale * sn)
            self._push_until = t + pr.push_s
            self.behaviour = f"dribble_{prim}"
            return self._cmd(p, *self._push, 0.0, head)
        self.behaviour = f"kick_{prim}"
        return self._cmd(p, 0.0, 0.0, 0.0, head, kick=Kick(prim))

    def _search(self, p: Perception, est: TrackedBall | None, t: float) -> Command:
        """Search-ball motion: turn and sweep the head; step back first when the ball was last at the feet."""
        pr = self.params
        if est is not None and math.hypot(est.x, est.y) < pr.search_back_within_m:
            return self._cmd(p, -pr.search_back_m_s, 0.0, 0.0, self._sweep(t))
        return self._cmd(p, 0.0, 0.0, pr.search_turn_rad_s, self._sweep(t))

    def _positional(self, p: Perception, pose_c: Pose2D, est: TrackedBall, bx: float, by: float, role: str, head) -> Command:
        """Defender and goalie: positional play outside the CBR levels (paper 2 §5: future work)."""
        pr = self.params
        own_x = -self.geo.goal_x
        if role == "goalie":
            tx, ty = own_x + pr.keeper_line_m, _clamp(by, -pr.keeper_max_y_m, pr.keeper_max_y_m)
        else:
            dx, dy = own_x - bx, -by
            n = math.hypot(dx, dy) or 1.0
            tx, ty = bx + pr.defender_distance_m * dx / n, by + pr.defender_distance_m * dy / n
        rx, ry = to_robot(pose_c, tx, ty)
        return self._cmd(p, pr.walk_gain * rx, pr.walk_gain * ry, pr.turn_gain * math.atan2(est.y, est.x), head)
