"""A tiny kinematic pitch for exercising demonstrators without the field server.

Not the project's simulator (that is ``field_server``, with pymunk physics):
this is a few dozen lines of kinematics so that the demonstrators and the
world model can be tested in-process against the same camera model
(:mod:`robot_agent.vision`), with seeded noise.

* Robots are discs of radius ``robot_radius``; commands are clamped to the
  walk limits and integrated at ``dt`` (the camera period) with the walk's
  acceleration limits; the head moves to its targets at its maximum speed.
  Overlapping robots are pushed apart and the overlap counted as a collision
  (once per contact).
* The ball is pushed out of a robot it overlaps and rolls with a constant
  deceleration (docs/design.md "Robot and field numbers": about 0.35 m/s², B-Human ballSpecification.cfg),
  bouncing off the walls.
* Perception: pinhole projection (:func:`robot_agent.vision.point_to_image`)
  of the ball centre (not seen outside the image); each robot is an upright
  box (apparent width (length + width) / 2) cut to the frame, reporting the
  visible centroid and area, like the field server's camera.  An object is
  ``clipped`` when its extent crosses an image edge or a nearer robot covers
  part of it (a fully covered object is not seen).  Self-localization and odometry get
  Gaussian noise from the one seeded generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from team_runtime.geometry import angle_distance, wrap_angle
from team_runtime.messages import CameraObject, Command, ObjectKind, Perception, Pose2D
from team_runtime.specs import PitchSpec, RobotSpec

from ..vision import VisionConfig, load_vision_config, point_to_image, robot_blob

__all__ = ["KinNoise", "KinRobot", "KinSim"]

BALL_DECEL_M_S2 = 0.35  #: rolling deceleration, docs/design.md "Robot and field numbers" (B-Human ballSpecification.cfg)


@dataclass(frozen=True)
class KinNoise:
    """Noise of the kinematic pitch (one standard deviation each)."""

    pose_xy: float = 0.05  #: m, self-localization
    pose_theta: float = 0.05  #: rad
    odom_fraction: float = 0.05  #: of each odometry step
    image: float = 0.004  #: normalized image units, centroid
    area_fraction: float = 0.05  #: of the area


@dataclass
class KinRobot:
    team: str
    number: int
    x: float
    y: float
    theta: float
    pan: float = 0.0
    nod: float = 0.2
    forward: float = 0.0
    strafe: float = 0.0
    turn: float = 0.0
    cmd: Command | None = None
    last_pose: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))


class KinSim:
    """Kinematic pitch with robots of one model and a ball (see the module docstring)."""

    def __init__(
        self,
        robot: RobotSpec,
        pitch: PitchSpec,
        rng: np.random.Generator,
        noise: KinNoise = KinNoise(),
        robot_radius: float | None = None,
        camera_forward: float = 0.0,
        vision_cfg: VisionConfig | None = None,
    ):
        self.spec, self.pitch, self.rng, self.noise = robot, pitch, rng, noise
        self.dt = 1.0 / robot.camera.frame_rate_hz
        self.radius = robot.body.length / 2.0 if robot_radius is None else robot_radius
        self.camera_forward = camera_forward  #: lens ahead of the body centre, m
        # the robot blob model (box width) of robot_agent.vision, with this pitch's lens offset
        base = vision_cfg or load_vision_config()
        self.vision_cfg = replace(base, camera_forward={robot.name: camera_forward})
        self.robots: list[KinRobot] = []
        self.ball = np.zeros(2)
        self.ball_v = np.zeros(2)
        self.tick = 0
        self.time = 0.0
        self.collisions = 0
        self._contacts: set[tuple[int, int]] = set()

    def add_robot(self, team: str, number: int, x: float, y: float, theta: float) -> KinRobot:
        r = KinRobot(team, number, x, y, theta)
        r.last_pose = (x, y, theta)
        self.robots.append(r)
        return r

    def place_ball(self, x: float, y: float) -> None:
        self.ball[:] = (x, y)
        self.ball_v[:] = 0.0

    def robot(self, team: str, number: int) -> KinRobot:
        for r in self.robots:
            if r.team == team and r.number == number:
                return r
        raise KeyError(f"no robot {team}/{number}")

    # ------------------------------------------------------------ perception

    def _objects(self, me: KinRobot) -> tuple[CameraObject, ...]:
        cam, n = self.spec.camera, self.noise
        span = 4.0 * math.tan(cam.hfov / 2.0) * math.tan(cam.vfov / 2.0)
        c, s = math.cos(me.theta), math.sin(me.theta)

        def rel(x: float, y: float) -> tuple[float, float]:
            dx, dy = x - me.x, y - me.y
            return c * dx + s * dy, -s * dx + c * dy

        items = []  # (distance, kind, rx, ry, z, half width, half height, area at unit scale)
        rb = self.pitch.ball_radius
        bx, by = rel(*self.ball)
        f = self.camera_forward
        items.append((math.hypot(bx - f, by), ObjectKind.BALL, bx, by, rb, rb, rb, math.pi * rb * rb))
        body = self.spec.body
        w_app = (body.length + body.width) / 2.0
        for o in self.robots:
            if o is me:
                continue
            ox, oy = rel(o.x, o.y)
            kind = ObjectKind.MATE if o.team == me.team else ObjectKind.RIVAL
            items.append((math.hypot(ox - f, oy), kind, ox, oy, body.height / 2.0, w_app / 2.0, body.height / 2.0, w_app * body.height))
        items.sort(key=lambda t: t[0])
        out = []
        shadows: list[tuple[float, float, float]] = []  # (bearing, half angular width, distance) of nearer robots
        for d, kind, rx, ry, z, hw, hh, a_unit in items:
            if d < 1e-6:
                continue
            uv = point_to_image(rx, ry, z, me.pan, me.nod, cam, self.camera_forward)
            bearing = math.atan2(ry, rx - f)
            ang = math.atan2(hw, d)
            covered = 0.0
            for b2, a2, _ in shadows:
                gap = angle_distance(bearing, b2)
                overlap = (a2 + ang - gap) / (2 * ang)
                covered = max(covered, min(max(overlap, 0.0), 1.0))
            if kind is not ObjectKind.BALL:
                shadows.append((bearing, ang, d))
            if covered >= 1.0:
                continue
            if kind is ObjectKind.BALL:
                if uv is None:
                    continue
                u, v = uv
                du = hw / d / (2.0 * math.tan(cam.hfov / 2.0))
                dv = hh / d / (2.0 * math.tan(cam.vfov / 2.0))
                if not (0.0 <= u <= 1.0 and 0.0 <= v <= 1.0):
                    continue
                clipped = covered > 0.0 or u - du < 0.0 or u + du > 1.0 or v - dv < 0.0 or v + dv > 1.0
                area = a_unit / (d * d * span) * (1.0 - covered)
            else:
                # the robot's upright box, cut to the frame: visible centroid and area
                blob = robot_blob(rx, ry, me.pan, me.nod, self.spec, self.vision_cfg, kind)
                if blob is None:
                    continue
                u, v = blob.u, blob.v
                clipped = covered > 0.0 or blob.clipped
                area = blob.area * (1.0 - covered)
            u = min(max(u + self.rng.normal(0.0, n.image), 0.0), 1.0)
            v = min(max(v + self.rng.normal(0.0, n.image), 0.0), 1.0)
            area = min(max(area * (1.0 + self.rng.normal(0.0, n.area_fraction)), 1e-6), 1.0)
            out.append(CameraObject(kind, float(u), float(v), float(area), bool(clipped)))
        return tuple(out)

    def perceive(self, team: str, number: int) -> Perception:
        """The perception of robot ``team``/``number`` for the current tick."""
        me = self.robot(team, number)
        n = self.noise
        lx, ly, lth = me.last_pose
        c, s = math.cos(lth), math.sin(lth)
        dx, dy = me.x - lx, me.y - ly
        odx, ody = c * dx + s * dy, -s * dx + c * dy
        odth = wrap_angle(me.theta - lth)
        k = n.odom_fraction
        odx += self.rng.normal(0.0, k * abs(odx) + 1e-6)
        ody += self.rng.normal(0.0, k * abs(ody) + 1e-6)
        odth += self.rng.normal(0.0, k * abs(odth) + 1e-6)
        me.last_pose = (me.x, me.y, me.theta)
        pose = Pose2D(
            float(me.x + self.rng.normal(0.0, n.pose_xy)),
            float(me.y + self.rng.normal(0.0, n.pose_xy)),
            float(wrap_angle(me.theta + self.rng.normal(0.0, n.pose_theta))),
        )
        return Perception(
            self.tick, float(self.time), team, number, float(me.pan), float(me.nod),
            float(odx), float(ody), float(odth), pose, self._objects(me),
        )

    # ------------------------------------------------------------ dynamics

    def command(self, cmd: Command) -> None:
        self.robot(cmd.team, cmd.number).cmd = cmd

    @staticmethod
    def _approach(v: float, target: float, step: float) -> float:
        return v + min(max(target - v, -step), step)

    def step(self) -> None:
        """Advance one camera period."""
        w, h, dt = self.spec.walk, self.spec.head, self.dt
        for r in self.robots:
            cmd = r.cmd
            f, s, t = (cmd.forward, cmd.strafe, cmd.turn) if cmd else (0.0, 0.0, 0.0)
            f = min(max(f, -w.backward_max), w.forward_max)
            s = min(max(s, -w.strafe_max), w.strafe_max)
            t = min(max(t, -w.turn_max), w.turn_max)
            r.forward = self._approach(r.forward, f, w.linear_accel * dt)
            r.strafe = self._approach(r.strafe, s, w.linear_accel * dt)
            r.turn = self._approach(r.turn, t, w.turn_accel * dt)
            c, sn = math.cos(r.theta), math.sin(r.theta)
            r.x += (c * r.forward - sn * r.strafe) * dt
            r.y += (sn * r.forward + c * r.strafe) * dt
            r.theta = wrap_angle(r.theta + r.turn * dt)
            if cmd is not None:
                hs = h.max_speed * dt
                r.pan = self._approach(r.pan, min(max(cmd.head_pan, h.pan_min), h.pan_max), hs)
                r.nod = self._approach(r.nod, min(max(cmd.head_nod, h.nod_min), h.nod_max), hs)
            hl, hw = self.pitch.half_length - self.radius, self.pitch.half_width - self.radius
            r.x, r.y = min(max(r.x, -hl), hl), min(max(r.y, -hw), hw)
        # robot-robot contacts
        for i, a in enumerate(self.robots):
            for j in range(i + 1, len(self.robots)):
                b = self.robots[j]
                dx, dy = b.x - a.x, b.y - a.y
                d = math.hypot(dx, dy)
                key = (i, j)
                if d < 2 * self.radius:
                    if key not in self._contacts:
                        self.collisions += 1
                        self._contacts.add(key)
                    push = (2 * self.radius - d) / 2.0
                    ux, uy = (dx / d, dy / d) if d > 1e-9 else (1.0, 0.0)
                    a.x, a.y = a.x - push * ux, a.y - push * uy
                    b.x, b.y = b.x + push * ux, b.y + push * uy
                else:
                    self._contacts.discard(key)
        # ball
        rb = self.pitch.ball_radius
        for r in self.robots:
            d_vec = self.ball - (r.x, r.y)
            d = float(np.hypot(*d_vec))
            if d < self.radius + rb:
                u = d_vec / d if d > 1e-9 else np.array([math.cos(r.theta), math.sin(r.theta)])
                self.ball = np.array([r.x, r.y]) + u * (self.radius + rb)
                speed = max(r.forward, 0.0)
                self.ball_v = u * speed
        sp = float(np.hypot(*self.ball_v))
        if sp > 0.0:
            new = max(sp - BALL_DECEL_M_S2 * dt, 0.0)
            self.ball_v *= new / sp
        self.ball += self.ball_v * dt
        lim = np.array([self.pitch.half_length - rb, self.pitch.half_width - rb])
        for k in range(2):
            if abs(self.ball[k]) > lim[k]:
                self.ball[k] = math.copysign(lim[k], self.ball[k])
                self.ball_v[k] = -self.ball_v[k]
        self.tick += 1
        self.time = self.tick * self.dt

    def distance_to_ball(self, team: str, number: int) -> float:
        r = self.robot(team, number)
        return float(math.hypot(self.ball[0] - r.x, self.ball[1] - r.y))
