"""Scripted expert demonstrator: a potential-field ball seeker on perceived data only.

Paper 1 §4.2 trains ball seeking by joystick: "Trained trajectories followed
no analytical rule.  They were simply paths that a person used to reach the
ball from the different locations in Fig. 9 while avoiding obstacles in the
way", and §4.2 (Fig. 10a): "the robot was trained to approximate the ball from
the right to protect it from its rival (black robot) and head into free space".
For reproducible training the issue asks for a scripted stand-in with its own
potential-field planner (paper 1 cites [40] for potential fields) that

* approaches the ball from the side away from the nearest rival, and
* steers around robots,

reading only what the robot perceives: the perception's camera objects, its
head angles and odometry, and its own pose estimate — never ground truth.

Planner (robot frame, x forward, y left; this project's design):

1. Perceived objects: the ball from the ground-plane inverse projection of its
   centroid at the plane z = ball radius; robots from
   :func:`robot_agent.vision.robot_from_image`.  A short memory, moved with the
   odometry, keeps objects that left the image (the head follows the ball, so
   a robot being passed soon leaves the field of view).  A remembered ball
   that a robot seen in front of it hides stays remembered (object permanence).
2. Approach side: let b be the ball and r the rival nearest to the ball
   (within ``rival_consider_m``).  With n the left normal of b̂, the side is
   s = −sign(b̂ × r); a rival within ``side_hysteresis_m`` of the line keeps
   the side chosen before (at the start: the side towards the middle of the
   pitch, where there is room), so that noise does not flip the side from
   frame to frame; a side whose offset point (below) lies too near a wall is
   swapped for the other.  The attraction
   point is a = b + s·min(offset_max, gain·|b|)·n, which slides onto the ball
   as the robot closes in: the robot curves round the side away from the rival.
3. Field: F = â + Σ_o w_o·m_o·(−ô + s_o·f_t·rot90(ô)), with the bounded
   repulsion m_o = k·((g0 − g)/g0)² for a surface gap g = |o| − 2r < g0, a
   tangential part that slides past the obstacle on the side s_o away from the
   target line (the approach side s when the obstacle is near that line), and
   w_o = 0 for robots farther than the ball (we stop at the ball) or behind
   us.  The walls and goal boxes (from the pitch description and the own pose
   estimate) repel the same way from their nearest points, with the gap
   measured from ``wall_clearance_m``.  Then, for each obstacle with a gap below g0, the component of F towards
   it is removed with a weight rising from 0 at g0 to 1 at ``block_gap_m``:
   close to a robot the field can only slide along it, never into it.
4. Command: heading error α = atan2(F_y, F_x); turn = clamp(k_turn·α);
   forward = v·max(0, cos α)·clamp(|b|/slow_radius, min_fraction, 1),
   strafe = clamp(k_strafe·strafe_max·sin α).  Beyond ``turn_in_place`` the
   robot instead walks along the field (forward v·cos α down to
   ``back_fraction`` of the backward limit, strafe v·sin α) while turning to
   face the target, so that a field pointing sideways or back never makes it
   spin on the spot and lose the ball from view.
   The head follows the ball (:class:`robot_agent.vision.ActiveVision`),
   its pan shifted towards the direction of travel α as far as the ball stays
   ``look_ahead_margin_deg`` inside the image (so that robots on the way are
   seen); with
   no ball in view or memory the robot runs the search motion, except that
   with a robot right ahead when the ball goes missing (the ball may be
   hidden behind it) it first steps sideways for up to ``peek_max_s``,
   looking past that robot ("peek"), then searches; when a whole turn on the
   spot did not find the ball (``relocate_after_s``), it walks towards the
   centre spot by its own pose estimate while the head keeps sweeping
   ("relocate"): from there most of the pitch is in view.

Reaching the ball (centre within ``reach_m``, bearing within
``reach_bearing_deg``) ends the approach: the expert stops and keeps facing
the ball (``behaviour == "reached"``) rather than pushing it on.

The expert is deterministic: the same perception sequence gives the same commands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from team_runtime import config as _config
from team_runtime.geometry import angle_distance, to_field, to_robot
from team_runtime.messages import Command, ObjectKind, Perception, Pose2D
from team_runtime.specs import PitchSpec, RobotSpec

from ..errors import require_spec
from ..vision import (
    ActiveVision,
    VisionConfig,
    image_to_plane,
    load_vision_config,
    point_to_image,
    range_from_area,
    robot_from_image,
)
from .config import load_demonstrate_file

__all__ = ["ExpertConfig", "load_expert_config", "ScriptedExpert", "Percept"]


@dataclass(frozen=True)
class ExpertConfig:
    """``[expert]`` of ``demonstrate.toml``; m, rad, s, fractions of walk limits."""

    speed_fraction: float
    min_forward_fraction: float
    slow_radius: float
    reach: float
    reach_bearing: float
    turn_gain: float
    turn_in_place: float
    back_fraction: float
    strafe_gain: float
    side_offset_max: float
    side_offset_gain: float
    rival_consider: float
    side_hysteresis: float
    repulse_influence: float
    repulse_gain: float
    block_gap: float
    wall_clearance: float
    tangential_fraction: float
    robot_radius: float
    memory: float
    max_robot_range: float
    associate: float
    occlusion_margin: float
    visible_margin: float
    look_ahead_margin: float
    peek_bearing: float
    peek_range: float
    peek_strafe_fraction: float
    peek_beyond: float
    peek_max: float
    relocate_after: float
    relocate_radius: float


def load_expert_config(path: str | Path | None = None) -> ExpertConfig:
    """``[expert]`` of ``demonstrate.toml`` (the shipped one when ``path`` is None); ranges are :class:`~robot_agent.schemas.ExpertFile`'s."""
    return _config.build(ExpertConfig, load_demonstrate_file(path).expert)


@dataclass(frozen=True)
class Percept:
    """A remembered perceived object in the current robot frame (m); ``seen`` its sim time, s."""

    kind: ObjectKind
    x: float
    y: float
    seen: float


def _clamp(v: float, lim: float) -> float:
    return min(max(v, -lim), lim)


class ScriptedExpert:
    """The scripted ball-seeking demonstrator (see the module docstring).

    Requires: each :class:`~team_runtime.messages.Perception` of its robot, in
    order.  Provides: :meth:`step` → :class:`~team_runtime.messages.Command`
    within the robot's walk limits, head pan/nod from the head tracker.
    """

    REQUIRES: tuple[str, ...] = ("Perception",)
    PROVIDES: tuple[str, ...] = ("Command",)

    def __init__(
        self,
        robot: RobotSpec,
        pitch: PitchSpec,
        cfg: ExpertConfig | None = None,
        vision_cfg: VisionConfig | None = None,
    ):
        self.robot = require_spec(robot, RobotSpec, "robot")
        self.pitch = require_spec(pitch, PitchSpec, "pitch")
        self.cfg = cfg or load_expert_config()
        self.vision_cfg = vision_cfg or load_vision_config()
        self.vision = ActiveVision(self.robot, self.vision_cfg, self.pitch.ball_radius)
        self.memory: list[Percept] = []
        self.behaviour = "seek_ball"  #: what the expert is doing: seek_ball, search, reached
        self.side = -1.0  #: approach side of the last command (+1 left, −1 right)
        self._peek_at: tuple[float, float] | None = None
        self._peek_side = -1.0
        self._peek_until = -math.inf  # sim time until which the expert peeks, s
        self._lost_since: float | None = None  # sim time the ball went missing, s
        self._alpha: float | None = None  # direction the field points to this frame, rad
        self._walls: list[tuple[float, float]] = []  # nearest wall points this frame, robot frame
        self._pose: Pose2D | None = None  # own pose estimate of this frame
        self._centre = (0.0, 0.0)  # the centre spot in the robot frame this frame
        self._side_set = False  # whether an approach side has been chosen this episode
        self._segments = self.pitch.barriers()
        self._last_time: float | None = None

    def reset(self) -> None:
        """Forget the memory (a new episode)."""
        self.memory.clear()
        self.vision.search.stop()
        self.side = -1.0
        self._side_set = False
        self._peek_at = None
        self._peek_until = -math.inf
        self._lost_since = None
        self._last_time = None

    # ------------------------------------------------------------------ perception

    def _ball_from(self, p: Perception) -> tuple[float, float] | None:
        balls = [o for o in p.objects if o.kind is ObjectKind.BALL]
        if not balls:
            return None
        o = max(balls, key=lambda b: b.area)
        cam = self.robot.camera
        r = self.pitch.ball_radius
        fwd = self.vision.camera_forward
        xy = image_to_plane(o.u, o.v, p.head_pan, p.head_nod, cam, r, fwd)
        if xy is None or math.hypot(xy[0] - fwd, xy[1]) > self.vision_cfg.max_plane_range:
            d = range_from_area(o.area, math.sqrt(math.pi) * r, math.sqrt(math.pi) * r, cam)
            if d is None:
                return None
            pan = p.head_pan + math.atan((0.5 - o.u) * 2.0 * math.tan(cam.hfov / 2.0))
            xy = (fwd + d * math.cos(pan), d * math.sin(pan))
        return xy

    def _in_view(self, x: float, y: float, z: float, p: Perception) -> bool:
        uv = point_to_image(x, y, z, p.head_pan, p.head_nod, self.robot.camera, self.vision.camera_forward)
        m = self.cfg.visible_margin
        return uv is not None and m <= uv[0] <= 1.0 - m and m <= uv[1] <= 1.0 - m

    def _hidden(self, target: Percept, robots: list[Percept]) -> bool:
        """True when one of ``robots`` (seen now) stands in front of ``target`` as the camera sees it."""
        fwd = self.vision.camera_forward
        dt = math.hypot(target.x - fwd, target.y)
        bt = math.atan2(target.y, target.x - fwd)
        for r in robots:
            if r.kind is ObjectKind.BALL:
                continue
            dr = math.hypot(r.x - fwd, r.y)
            if dr >= dt or dr < 1e-6:
                continue
            half = math.atan2(self.cfg.robot_radius + self.cfg.occlusion_margin, dr)
            if angle_distance(bt, math.atan2(r.y, r.x - fwd)) < half:
                return True
        return False

    def perceive(self, p: Perception) -> None:
        """Move the memory with the odometry, then fold in this frame's objects."""
        if self._last_time is not None and p.sim_time < self._last_time:
            raise ValueError(f"perception sim_time went backwards ({p.sim_time} s after {self._last_time} s): call reset()")
        self._last_time = p.sim_time
        c, s = math.cos(p.odom_dtheta), math.sin(p.odom_dtheta)
        moved = []
        for m in self.memory:
            dx, dy = m.x - p.odom_dx, m.y - p.odom_dy
            moved.append(Percept(m.kind, c * dx + s * dy, -s * dx + c * dy, m.seen))
        zr = self.vision_cfg.robot_centroid_height_fraction * self.robot.body.height
        fresh: list[Percept] = []
        ball = self._ball_from(p)
        if ball is not None:
            fresh.append(Percept(ObjectKind.BALL, ball[0], ball[1], p.sim_time))
        for o in p.objects:
            if o.kind in (ObjectKind.MATE, ObjectKind.RIVAL):
                xy = robot_from_image(o, p.head_pan, p.head_nod, self.robot, self.vision_cfg)
                if xy is not None and math.hypot(*xy) <= self.cfg.max_robot_range:
                    fresh.append(Percept(o.kind, xy[0], xy[1], p.sim_time))
        keep = []
        for m in moved:
            if p.sim_time - m.seen > self.cfg.memory:
                continue
            if m.kind is ObjectKind.BALL:
                # the ball is unique: a fresh sighting replaces it; an unseen ball that a
                # robot seen in front of it hides is still there (object permanence)
                if ball is not None:
                    continue
                if self._hidden(m, fresh):
                    m = Percept(m.kind, m.x, m.y, p.sim_time)
            else:
                if self._in_view(m.x, m.y, zr, p):
                    continue  # in view but not re-seen (or re-seen: fresh replaces it)
                if any(f.kind is m.kind and math.hypot(f.x - m.x, f.y - m.y) < self.cfg.associate for f in fresh):
                    continue
            keep.append(m)
        self.memory = keep + fresh

    # ------------------------------------------------------------------ planning

    def _field(self, ball: Percept) -> tuple[float, float]:
        """The potential-field vector (robot frame, unit attraction plus repulsion)."""
        c = self.cfg
        bx, by = ball.x, ball.y
        db = math.hypot(bx, by)
        ux, uy = (bx / db, by / db) if db > 1e-9 else (1.0, 0.0)
        nx, ny = -uy, ux  # left normal of the robot-ball line
        robots = [m for m in self.memory if m.kind is not ObjectKind.BALL]
        rivals = [m for m in robots if m.kind is ObjectKind.RIVAL and math.hypot(m.x - bx, m.y - by) < c.rival_consider]
        # default side: towards the middle of the pitch, where there is room
        cx, cy = self._centre
        free_side = 1.0 if ux * cy - uy * cx >= 0.0 else -1.0
        side = self.side if self._side_set else free_side
        offset = 0.0
        if rivals:
            r = min(rivals, key=lambda m: (math.hypot(m.x - bx, m.y - by), m.x, m.y))
            lateral = ux * r.y - uy * r.x  # rival's offset left (+) of the robot-ball line, m
            if abs(lateral) >= c.side_hysteresis:  # near the line: keep the side chosen before
                side = -1.0 if lateral > 0.0 else 1.0
            offset = min(c.side_offset_max, c.side_offset_gain * db)
            if (
                offset > 0.0
                and not self._inside(bx + side * offset * nx, by + side * offset * ny)
                and self._inside(bx - side * offset * nx, by - side * offset * ny)
            ):
                side = -side  # no room between the ball and the wall on that side, but on the other
            self._side_set = True
        self.side = side
        ax, ay = bx + side * offset * nx, by + side * offset * ny
        da = math.hypot(ax, ay)
        fx, fy = (ax / da, ay / da) if da > 1e-9 else (ux, uy)
        near: list[tuple[float, float, float]] = []
        obstacles = [(o.x, o.y, 2.0 * c.robot_radius) for o in robots]
        obstacles += [(x, y, c.wall_clearance) for x, y in self._walls]
        for o_x, o_y, contact in obstacles:
            do = math.hypot(o_x, o_y)
            if do < 1e-9 or do > db or o_x < -c.robot_radius:
                continue  # beyond the ball or behind us: not in the way
            gap = max(do - contact, 0.0)
            if gap >= c.repulse_influence:
                continue
            m = c.repulse_gain * ((c.repulse_influence - gap) / c.repulse_influence) ** 2
            ox, oy = o_x / do, o_y / do
            lateral = (fx * o_y - fy * o_x) / math.hypot(fx, fy)  # left (+) of the target direction, m
            s_o = side if abs(lateral) < c.side_hysteresis else (-1.0 if lateral > 0.0 else 1.0)
            tx, ty = s_o * -oy, s_o * ox  # rot90(ô) times the side
            fx += m * (-ox + c.tangential_fraction * tx)
            fy += m * (-oy + c.tangential_fraction * ty)
            near.append((ox, oy, min(max((c.repulse_influence - gap) / (c.repulse_influence - c.block_gap), 0.0), 1.0)))
        # sliding: close to a robot, the part of the motion towards it is removed
        for ox, oy, w_o in near:
            towards = fx * ox + fy * oy
            if towards > 0.0:
                fx -= w_o * towards * ox
                fy -= w_o * towards * oy
        return fx, fy

    def _ahead(self, max_bearing: float) -> Percept | None:
        """The nearest remembered robot within ``max_bearing`` of straight ahead and ``peek_range``."""
        c = self.cfg
        ahead = [
            m
            for m in self.memory
            if m.kind is not ObjectKind.BALL
            and m.x > 0.0
            and abs(math.atan2(m.y, m.x)) < max_bearing
            and math.hypot(m.x, m.y) < c.peek_range
        ]
        return min(ahead, key=lambda m: (math.hypot(m.x, m.y), m.x, m.y)) if ahead else None

    def _lost(self, p: Perception) -> tuple[float, float, float]:
        """No ball in view or memory: peek past a robot ahead for up to ``peek_max_s``, else search."""
        c, w = self.cfg, self.robot.walk
        if self._lost_since is None:
            self._lost_since = p.sim_time
            o = self._ahead(c.peek_bearing)
            if o is not None:
                self._peek_until = p.sim_time + c.peek_max
                self._peek_side = 1.0 if o.y < 0.0 else -1.0  # away from its bearing; ties to the right
        if p.sim_time < self._peek_until:
            self.behaviour = "peek"
            o = self._ahead(2.0 * c.peek_bearing)
            if o is not None:
                d = math.hypot(o.x, o.y)
                beyond = (d + c.peek_beyond) / d  # look where a hidden ball would reappear
                self._peek_at = (o.x * beyond, o.y * beyond)
            return 0.0, self._peek_side * c.peek_strafe_fraction * w.strafe_max, 0.0
        self.behaviour = "search"
        if p.sim_time - self._lost_since >= c.relocate_after:
            # a whole turn on the spot did not find it: walk towards the centre spot
            # (own pose estimate) while the head keeps sweeping
            rx, ry = to_robot(p.pose, 0.0, 0.0)
            if math.hypot(rx, ry) > c.relocate_radius:
                self.behaviour = "relocate"
                return self._drive_to(Percept(ObjectKind.BALL, rx, ry, p.sim_time))
        return 0.0, 0.0, 0.0

    def _inside(self, x: float, y: float) -> bool:
        """Whether robot-frame point (x, y) lies on the pitch with room for a robot (own pose estimate)."""
        if self._pose is None:
            return True
        fx, fy = to_field(self._pose, x, y)
        m = self.cfg.wall_clearance
        return abs(fx) <= self.pitch.half_length - m and abs(fy) <= self.pitch.half_width - m

    def _wall_points(self, pose: Pose2D) -> list[tuple[float, float]]:
        """Nearest points (robot frame) of the walls and goal boxes within reach, by the pose estimate."""
        out = []
        lim = self.cfg.wall_clearance + self.cfg.repulse_influence
        if abs(pose.x) < self.pitch.half_length - lim and abs(pose.y) < self.pitch.half_width - lim:
            return out  # well inside the pitch: no wall or goal box within reach
        for (x0, y0), (x1, y1) in self._segments:
            dx, dy = x1 - x0, y1 - y0
            t = ((pose.x - x0) * dx + (pose.y - y0) * dy) / (dx * dx + dy * dy)
            t = min(max(t, 0.0), 1.0)
            qx, qy = x0 + t * dx, y0 + t * dy
            if math.hypot(qx - pose.x, qy - pose.y) < lim:
                out.append(to_robot(pose, qx, qy))
        return out

    def plan(self, p: Perception) -> tuple[float, float, float]:
        """(forward m/s, strafe m/s, turn rad/s) for the current memory; sets :attr:`behaviour`."""
        c, w = self.cfg, self.robot.walk
        self._walls = self._wall_points(p.pose)
        self._pose = p.pose
        self._centre = to_robot(p.pose, 0.0, 0.0)
        balls = [m for m in self.memory if m.kind is ObjectKind.BALL]
        if not balls:
            return self._lost(p)
        self._lost_since = None
        self._peek_until = -math.inf
        ball = balls[-1]
        if math.hypot(ball.x, ball.y) <= c.reach and abs(math.atan2(ball.y, ball.x)) <= c.reach_bearing:
            # the ball is at our feet, in front: stop pushing it, keep facing it
            self.behaviour = "reached"
            return 0.0, 0.0, _clamp(c.turn_gain * math.atan2(ball.y, ball.x), w.turn_max)
        self.behaviour = "seek_ball"
        return self._drive_to(ball)

    def _drive_to(self, target: Percept) -> tuple[float, float, float]:
        """Follow the potential field towards ``target`` (the ball, or a place to search from)."""
        c, w = self.cfg, self.robot.walk
        db = math.hypot(target.x, target.y)
        fx, fy = self._field(target)
        alpha = math.atan2(fy, fx)
        self._alpha = alpha
        cruise = c.speed_fraction * w.forward_max
        slow = min(max(db / c.slow_radius, c.min_forward_fraction), 1.0)
        if abs(alpha) > c.turn_in_place:
            # the field points sideways or back: walk along it (the Aibo walks in any
            # direction) while turning to face the target, so that it stays in view
            speed = cruise * slow
            forward = min(max(speed * math.cos(alpha), -c.back_fraction * w.backward_max), w.forward_max)
            strafe = _clamp(speed * math.sin(alpha), w.strafe_max)
            turn = _clamp(c.turn_gain * math.atan2(target.y, target.x), w.turn_max)
            return forward, strafe, turn
        turn = _clamp(c.turn_gain * alpha, w.turn_max)
        forward = min(cruise * max(0.0, math.cos(alpha)) * slow, w.forward_max)
        strafe = _clamp(c.strafe_gain * w.strafe_max * math.sin(alpha), w.strafe_max)
        return forward, strafe, turn

    def step(self, p: Perception) -> Command:
        """The expert's command answering perception ``p`` (same tick, team, number)."""
        self.perceive(p)
        self._alpha = None
        forward, strafe, turn = self.plan(p)
        balls = [m for m in self.memory if m.kind is ObjectKind.BALL]
        est = (balls[-1].x, balls[-1].y) if balls else None
        if est is None and self.behaviour == "peek":
            head = self.vision.step(p, ObjectKind.BALL, self._peek_at)
        else:
            head = self.vision.step(p, ObjectKind.BALL, est, lost=est is None)
        pan = head.pan
        if head.mode in ("image", "estimate") and self._alpha is not None:
            # look ahead: turn the view towards where we are going, as far as the
            # ball stays in the image (robots there are what we may run into)
            lim = max(self.robot.camera.hfov / 2.0 - self.cfg.look_ahead_margin, 0.0)
            pan = head.pan + min(max(self._alpha - head.pan, -lim), lim)
            pan = min(max(pan, self.robot.head.pan_min), self.robot.head.pan_max)
        if head.turn is not None and est is None and self.behaviour == "search":
            turn = head.turn
        return Command(
            p.tick, p.team, p.number, float(forward), float(strafe), float(turn), float(pan), float(head.nod), None
        )

    __call__ = step
