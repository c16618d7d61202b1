"""The pymunk world: ball, robot bodies, walls, goals (issue item 2).

* Fixed physics step ``1 / step_hz`` (100 Hz), split into ``substeps`` pymunk
  steps as the pymunk documentation advises for fast objects (a fixed time
  step, several smaller steps rather than one large one).
* **Ball**: a dynamic circle.  Rolling resistance is a constant deceleration
  ``a`` (B-Human ballSpecification.cfg, 0.35 m/s^2): before every physics step
  the speed ``s`` becomes ``max(0, s - a * dt)``, so ``v(t) = v0 - a t`` holds
  exactly at the step instants and the ball rolls ``v0^2 / 2a``.
* **Robots**: dynamic boxes (footprint length x width from the robot spec,
  mass from the spec, infinite moment so that contacts do not spin them).
  They are *velocity controlled*: the walk model sets each body's velocity
  before every step and the solver resolves contacts, so a robot pushes the
  ball (dribbling works by walking into it), two robots stop each other and
  walls and posts stop both.
* **Restitution**: pymunk multiplies the two shapes' elasticities.  The ball
  has elasticity 1 and every other shape carries the ball's coefficient
  against it (``restitution_wall``, ``_robot``, ``_post``, ``_net``); two
  robots therefore bounce with ``restitution_robot ** 2``.
* Contacts ball-robot record the last robot that touched the ball (for the
  referee's out-of-bounds rule and for kick outcomes); robot-robot contact
  beginnings are recorded for the referee's collision events.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pymunk

try:  # pymunk's own cffi bindings: ~5x cheaper than the Body property wrappers
    from pymunk._chipmunk_cffi import lib as _cp

    _FAST = all(
        hasattr(_cp, f) for f in ("cpBodySetVelocity", "cpBodySetAngularVelocity", "cpBodyGetPosition", "cpBodyGetAngle", "cpBodyGetVelocity", "cpSpaceStep")
    )
except ImportError:  # pragma: no cover - another pymunk layout
    _cp, _FAST = None, False

from team_runtime.specs import PitchSpec, RobotSpec

from .config import PhysicsConfig
from .pitch import FieldGeometry

BALL, ROBOT, STATIC = 1, 2, 3
_CAT_BALL, _CAT_ROBOT, _CAT_STATIC = 0b001, 0b010, 0b100
_ALL = 0b111
_NOTHING = pymunk.ShapeFilter(categories=0, mask=0)


class PhysicsWorld:
    """Ball, robots and static geometry in one pymunk space."""

    def __init__(self, pitch: PitchSpec, geometry: FieldGeometry, robots: Sequence[RobotSpec], cfg: PhysicsConfig):
        self.cfg = cfg
        self.pitch = pitch
        self.dt = 1.0 / cfg.step_hz
        self._sub_dt = self.dt / cfg.substeps
        self._substeps = range(cfg.substeps)
        space = pymunk.Space()
        space.iterations = cfg.iterations
        space.gravity = (0.0, 0.0)
        space.damping = 1.0
        space.collision_slop = cfg.collision_slop
        self.space = space
        wall_e = {"wall": cfg.restitution_wall, "net": cfg.restitution_net, "border": cfg.restitution_net}
        static = space.static_body
        for s in geometry.segments:
            seg = pymunk.Segment(static, s.a, s.b, cfg.wall_thickness / 2.0)
            seg.elasticity = wall_e[s.kind]
            seg.friction = cfg.robot_friction
            seg.collision_type = STATIC
            seg.filter = pymunk.ShapeFilter(categories=_CAT_STATIC, mask=_CAT_BALL | _CAT_ROBOT)
            space.add(seg)
        for p in geometry.posts:
            c = pymunk.Circle(static, p.radius, (p.x, p.y))
            c.elasticity = cfg.restitution_post
            c.friction = cfg.robot_friction
            c.collision_type = STATIC
            c.filter = pymunk.ShapeFilter(categories=_CAT_STATIC, mask=_CAT_BALL | _CAT_ROBOT)
            space.add(c)
        r = pitch.ball_radius
        ball = pymunk.Body(pitch.ball_mass, pymunk.moment_for_circle(pitch.ball_mass, 0.0, r))
        shape = pymunk.Circle(ball, r)
        shape.elasticity = 1.0
        shape.friction = cfg.ball_friction
        shape.collision_type = BALL
        shape.filter = pymunk.ShapeFilter(categories=_CAT_BALL, mask=_ALL)
        space.add(ball, shape)
        self.ball = ball
        self.bodies: list[pymunk.Body] = []
        self._shapes: list[pymunk.Shape] = []
        self._robot_filter = pymunk.ShapeFilter(categories=_CAT_ROBOT, mask=_ALL)
        self._index: dict[pymunk.Shape, int] = {}
        for i, spec in enumerate(robots):
            body = pymunk.Body(spec.body.mass, math.inf)
            box = pymunk.Poly.create_box(body, (spec.body.length, spec.body.width), cfg.robot_corner_radius)
            box.elasticity = cfg.restitution_robot
            box.friction = cfg.robot_friction
            box.collision_type = ROBOT
            box.filter = self._robot_filter
            space.add(body, box)
            self.bodies.append(body)
            self._shapes.append(box)
            self._index[box] = i
        self._ptrs = [b._body for b in self.bodies] if _FAST else []
        self._ball_ptr = ball._body if _FAST else None
        self._space_ptr = space._space if _FAST else None
        self.last_touch: int | None = None  #: index of the robot that last touched the ball
        self.touches: list[int] = []  #: robots touching the ball, in order, since :meth:`clear_records`
        self.robot_contacts: list[tuple[int, int]] = []  #: robot-robot contact beginnings
        space.on_collision(BALL, ROBOT, begin=self._ball_robot)
        space.on_collision(ROBOT, ROBOT, begin=self._robot_robot)
        self._max_speed = cfg.ball_max_speed
        self._decel_dt = cfg.ball_deceleration * self.dt
        self._stop = cfg.ball_stop_speed

    # ------------------------------------------------------------ contacts

    def _ball_robot(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        a, b = arbiter.shapes
        i = self._index.get(b if a.collision_type == BALL else a)
        if i is not None:
            self.last_touch = i
            self.touches.append(i)

    def _robot_robot(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        a, b = arbiter.shapes
        i, j = self._index[a], self._index[b]
        self.robot_contacts.append((min(i, j), max(i, j)))

    def clear_records(self) -> None:
        self.touches = []
        self.robot_contacts = []

    # ------------------------------------------------------------ state

    def set_robot_velocities(self, vx: list[float], vy: list[float], w: list[float]) -> None:
        """Field-frame linear (m/s) and angular (rad/s) velocity of every robot body."""
        if _FAST:
            sv, sw = _cp.cpBodySetVelocity, _cp.cpBodySetAngularVelocity
            for ptr, a, b, c in zip(self._ptrs, vx, vy, w):
                sv(ptr, (a, b))
                sw(ptr, c)
        else:
            for body, a, b, c in zip(self.bodies, vx, vy, w):
                body.velocity = (a, b)
                body.angular_velocity = c

    def advance(self, steps: int, on_step) -> None:
        """Run ``steps`` physics steps, calling ``on_step(k, ball_x, ball_y)`` after each (``k`` from 0)."""
        ball = self.ball
        for k in range(steps):
            self.step()
            if on_step is not None:
                if _FAST:
                    p = _cp.cpBodyGetPosition(self._ball_ptr)
                else:
                    p = ball.position
                on_step(k, p.x, p.y)

    def step(self) -> None:
        """One physics step of ``1 / step_hz`` s: ball rolling resistance, then the substeps."""
        if _FAST:
            v = _cp.cpBodyGetVelocity(self._ball_ptr)
            vx, vy = v.x, v.y
        else:
            vx, vy = self.ball.velocity
        s = math.hypot(vx, vy)
        if s > 0.0:
            ns = min(s - self._decel_dt, self._max_speed)
            k = 0.0 if ns <= self._stop else ns / s
            if _FAST:
                _cp.cpBodySetVelocity(self._ball_ptr, (vx * k, vy * k))
            else:
                self.ball.velocity = (vx * k, vy * k)
        if _FAST:
            _cp.cpBodySetAngularVelocity(self._ball_ptr, 0.0)  # spin about the vertical axis plays no role on a carpet
            # pymunk's Space.step wrapper only adds bookkeeping for bodies added or removed during a
            # step and for post-step callbacks; this world has neither, so call Chipmunk directly
            space, dt = self._space_ptr, self._sub_dt
            for _ in self._substeps:
                _cp.cpSpaceStep(space, dt)
        else:
            self.ball.angular_velocity = 0.0
            step, dt = self.space.step, self._sub_dt
            for _ in self._substeps:
                step(dt)

    def ball_state(self) -> tuple[float, float, float, float]:
        (x, y), (vx, vy) = self.ball.position, self.ball.velocity
        return x, y, vx, vy

    def robot_angles(self) -> np.ndarray:
        if _FAST:
            ga = _cp.cpBodyGetAngle
            return np.array([ga(p) for p in self._ptrs])
        return np.array([b.angle for b in self.bodies])

    def robot_poses(self) -> np.ndarray:
        """(N, 3) array of x, y, heading (heading not wrapped)."""
        if _FAST:
            gp, ga = _cp.cpBodyGetPosition, _cp.cpBodyGetAngle
            flat = []
            for p in self._ptrs:
                v = gp(p)
                flat += (v.x, v.y, ga(p))
            return np.array(flat).reshape(len(self._ptrs), 3)
        out = np.empty((len(self.bodies), 3))
        for i, b in enumerate(self.bodies):
            p = b.position
            out[i, 0], out[i, 1], out[i, 2] = p.x, p.y, b.angle
        return out

    def place_ball(self, x: float, y: float, vx: float = 0.0, vy: float = 0.0) -> None:
        self.ball.position = (x, y)
        self.ball.velocity = (vx, vy)
        self.ball.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(self.ball)

    def set_ball_velocity(self, vx: float, vy: float) -> None:
        self.ball.velocity = (vx, vy)

    def place_robot(self, i: int, x: float, y: float, theta: float) -> None:
        body = self.bodies[i]
        body.position = (x, y)
        body.angle = theta
        body.velocity = (0.0, 0.0)
        body.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(body)

    def set_robot_solid(self, i: int, solid: bool) -> None:
        """A penalized robot is taken off the pitch: it collides with nothing."""
        self._shapes[i].filter = self._robot_filter if solid else _NOTHING
