"""Extended Kalman ball tracker on filterpy (paper 2 §3.1).

Paper 2 §3.1, as we read the garbled extraction:

* **State model** (per axis): ``[x_t, xdot_t] = [x_{t-1} + xdot_{t-1} dt, xdot_{t-1}] + eps_t``,
  a constant-velocity model; the same for y.  "we have developed EKF models for
  X and Y axis separately".
* **Measurement model** (per axis): ``z_t = [1 0] x_t + delta_t``.
* **Prediction model** (odometry compensation), printed as a 4x4 homogeneous
  matrix whose last two rows/columns came out as zeros and ones:
  ``[x_t, y_t] = R(-dtheta) [x_{t-1}, y_{t-1}] - [dx, dy]``: rotate the ball by
  minus the robot's rotation, translate by minus its translation.  The paper's
  matrix subtracts the translation after the rotation, i.e. with ``(dx, dy)``
  in the *new* robot frame.  Our :class:`team_runtime.messages.Perception`
  gives odometry in the frame of the *previous* perception, so we subtract
  first and rotate after, ``p_t = R(-dtheta) (p_{t-1} - d)``; the two are the
  same transform written in the two frames (``d_new = R(-dtheta) d_old``).
  The velocity, a ground velocity expressed in robot axes, rotates with the
  frame: ``v_t = R(-dtheta) v_{t-1}``.
* "The update cycle of EKF is performed every 30 Frame": we read this as
  "at 30 frames per second", one predict/update per camera frame (the NAO
  camera runs at 30 Hz); a frame without the ball predicts only.
* "When the ball is not seen by the robot then the robot executes the search
  for ball behavior": the tracker reports ``lost`` after ``lost_timeout`` of
  frames in which the predicted ball was in view but not seen (or after
  ``max_age`` without any sighting).

Two filters implement this:

* :class:`PerAxisFilter`: the paper's two independent 2-state filters
  ``[x, vx]`` and ``[y, vy]``, each a filterpy ``ExtendedKalmanFilter`` with
  the linear ``h(x) = x[0]`` (for a linear ``h`` the EKF equations are exactly
  the Kalman filter's).  The measurement is the inverse-projected Cartesian
  point; its variance per axis is the diagonal of the polar noise mapped to
  Cartesian (the cross term is dropped: the axes are independent by
  construction).  The odometry rotation couples the axes; the per-axis filters
  rotate their means exactly and their covariances with the cross-covariance
  dropped (``P_x' = c^2 P_x + s^2 P_y``).
* :class:`JointPolarEKF`: one 4-state filter ``[x, y, vx, vy]`` whose
  measurement is polar, ``z = (range, bearing) = (sqrt(x^2 + y^2),
  atan2(y, x))``, with range and bearing noise independent; this non-linear
  ``h`` is what makes it an *extended* Kalman filter.  The range noise follows
  from the elevation-angle noise by the ground-plane geometry
  (:func:`robot_agent.tracking.projection.range_sigma`), so near balls are
  measured well and far balls poorly in range but well in bearing, which the
  per-axis filters cannot express.

Process noise: white-noise acceleration ``accel_sigma`` per axis (discrete
``Q = sigma^2 [[dt^4/4, dt^3/2], [dt^3/2, dt^2]]``) plus odometry noise on the
position, proportional to the distance travelled and to the angle turned times
the ball's range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from team_runtime.geometry import wrap_angle
from team_runtime.messages import BallEstimate, ObjectKind, Perception, Pose2D
from team_runtime.specs import CameraSpec, RobotSpec

from .config import TrackerConfig, load_tracker_config
from .projection import ProjectionError, ground_point, image_point, polar_to_cartesian_cov, range_sigma


class TrackerError(ValueError):
    """Bad input to the tracker; names the quantity."""


def _rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True, slots=True)
class BallObservation:
    """One ball measurement in the robot frame, Cartesian and polar, with its noise.

    ``x, y`` are relative to the body centre; ``range`` and ``bearing`` are
    the sensor's own polar coordinates, seen from the lens at
    ``(sensor_x, 0)``.
    """

    x: float  #: m
    y: float  #: m
    range: float  #: m, from the lens
    bearing: float  #: rad, from the lens
    sigma_range: float  #: m
    sigma_bearing: float  #: rad
    sensor_x: float = 0.0  #: m, lens ahead of the body centre

    def cartesian_cov(self) -> np.ndarray:
        """2x2 covariance of (x, y), m^2."""
        return polar_to_cartesian_cov(self.range, self.bearing, self.sigma_range, self.sigma_bearing)


@dataclass(frozen=True, slots=True)
class TrackedBall:
    """A frozen ball estimate in the robot frame (x forward, y left).

    ``cov`` is the 4x4 covariance of ``(x, y, vx, vy)`` as nested tuples (m^2,
    m^2/s, m^2/s^2).  ``age`` is the time since the ball was last measured, s;
    ``lost`` is True once the ball has been missed for ``lost_timeout`` while
    it should have been in view, or after ``max_age`` without a sighting;
    ``seen`` is True when the step that produced this estimate used a
    measurement.
    """

    x: float
    y: float
    vx: float
    vy: float
    cov: tuple[tuple[float, float, float, float], ...]
    age: float
    lost: bool
    seen: bool

    @property
    def range(self) -> float:
        return math.hypot(self.x, self.y)

    @property
    def bearing(self) -> float:
        return math.atan2(self.y, self.x)

    def position_cov(self) -> np.ndarray:
        c = self.cov
        return np.array([[c[0][0], c[0][1]], [c[1][0], c[1][1]]])

    def to_field(self, pose: Pose2D) -> BallEstimate:
        """The estimate in the field frame given the robot's field pose."""
        return to_field(self, pose)


def to_field(ball: TrackedBall, pose: Pose2D) -> BallEstimate:
    """Rotate and translate a robot-frame estimate into the field frame (covariance rotated too)."""
    rot = _rot(pose.theta)
    p = rot @ np.array([ball.x, ball.y]) + np.array([pose.x, pose.y])
    v = rot @ np.array([ball.vx, ball.vy])
    c = rot @ ball.position_cov() @ rot.T
    return BallEstimate(
        x=float(p[0]),
        y=float(p[1]),
        vx=float(v[0]),
        vy=float(v[1]),
        cov_xx=max(0.0, float(c[0, 0])),
        cov_xy=float(c[0, 1]),
        cov_yy=max(0.0, float(c[1, 1])),
        age=float(ball.age),
    )


def _q_axis(dt: float, sigma_a: float) -> np.ndarray:
    return sigma_a**2 * np.array([[dt**4 / 4.0, dt**3 / 2.0], [dt**3 / 2.0, dt**2]])


class BallFilter(Protocol):
    """What the tracker needs from a filter: init, predict, gate, update, state."""

    def initialize(self, obs: BallObservation) -> None: ...

    def predict(self, dt: float, dx: float, dy: float, dtheta: float) -> None: ...

    def nis(self, obs: BallObservation) -> float: ...

    def update(self, obs: BallObservation) -> None: ...

    def inflate(self, pos_var: float, vel_var: float) -> None: ...

    def state(self) -> tuple[np.ndarray, np.ndarray]: ...

    def position(self) -> tuple[float, float]: ...  #: the mean's (x, y), without copying the state


class _FilterBase:
    def __init__(self, config: TrackerConfig):
        self.config = config

    def _odom_pos_var(self, dx: float, dy: float, dtheta: float, rng: float) -> float:
        c = self.config
        return (c.odom_trans_sigma_frac * math.hypot(dx, dy)) ** 2 + (c.odom_rot_sigma_frac * abs(dtheta) * rng) ** 2


class JointPolarEKF(_FilterBase):
    """One 4-state EKF ``[x, y, vx, vy]`` with a polar measurement (range, bearing).

    See the module docstring for the model.  State order ``x, y, vx, vy``
    (body-centre frame); the measurement is seen from the lens at
    ``(sensor_x, 0)``: ``h(x) = (hypot(x - sensor_x, y), atan2(y, x - sensor_x))``.
    """

    def __init__(self, config: TrackerConfig):
        super().__init__(config)
        self.ekf = ExtendedKalmanFilter(dim_x=4, dim_z=2)
        # the model matrices, filled in place each predict (filterpy reads them only inside predict)
        self._F, self._B, self._Q, self._u = np.zeros((4, 4)), np.zeros((4, 2)), np.zeros((4, 4)), np.zeros(2)
        self.ekf.F, self.ekf.B, self.ekf.Q = self._F, self._B, self._Q
        self._s2 = config.accel_sigma**2
        # the update's measurement, its noise, Jacobian and predicted measurement, filled in place each update:
        # filterpy copies z (deepcopy) and uses the others only inside update, so no frame allocates them anew
        self._zb, self._rb, self._hb, self._hxb = np.zeros(2), np.zeros((2, 2)), np.zeros((2, 4)), np.zeros(2)

    @staticmethod
    def hx(x: np.ndarray, sensor_x: float = 0.0) -> np.ndarray:
        px, py = float(x[0]) - sensor_x, float(x[1])
        return np.array([math.hypot(px, py), math.atan2(py, px)])

    @staticmethod
    def h_jacobian(x: np.ndarray, sensor_x: float = 0.0) -> np.ndarray:
        px, py = float(x[0]) - sensor_x, float(x[1])
        r2 = max(px * px + py * py, 1e-6)
        r = math.sqrt(r2)
        return np.array([[px / r, py / r, 0.0, 0.0], [-py / r2, px / r2, 0.0, 0.0]])

    @staticmethod
    def residual(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d = np.asarray(a, float) - np.asarray(b, float)
        d[1] = wrap_angle(float(d[1]))
        return d

    @staticmethod
    def _z(obs: BallObservation) -> tuple[np.ndarray, np.ndarray]:
        return np.array([obs.range, obs.bearing]), np.diag([obs.sigma_range**2, obs.sigma_bearing**2])

    def initialize(self, obs: BallObservation) -> None:
        self.ekf.x = np.array([obs.x, obs.y, 0.0, 0.0])
        p = np.zeros((4, 4))
        p[:2, :2] = obs.cartesian_cov()
        p[2, 2] = p[3, 3] = self.config.init_velocity_sigma**2
        self.ekf.P = p

    def predict(self, dt: float, dx: float, dy: float, dtheta: float) -> None:
        """F = [[R, R dt], [0, R]], B = [[-R], [0]] with R = rot(-dθ); Q the white-acceleration
        ``_q_axis`` per axis plus the odometry variance on the positions (module docstring).
        Written into the filter's own matrices in place: the same values as building them anew."""
        c, s = math.cos(-dtheta), math.sin(-dtheta)
        f, b, q, u = self._F, self._B, self._Q, self._u
        f[0, 0] = f[1, 1] = f[2, 2] = f[3, 3] = c
        f[0, 1] = f[2, 3] = -s
        f[1, 0] = f[3, 2] = s
        f[0, 2] = f[1, 3] = c * dt
        f[0, 3] = -s * dt
        f[1, 2] = s * dt
        b[0, 0] = b[1, 1] = -c
        b[0, 1] = s
        b[1, 0] = -s
        s2 = self._s2
        q00, q01, q11 = s2 * (dt**4 / 4.0), s2 * (dt**3 / 2.0), s2 * dt**2
        x = self.ekf.x
        rng = math.hypot(float(x[0]), float(x[1]))  # from the body centre (the turn axis)
        odom = self._odom_pos_var(dx, dy, dtheta, rng)
        q[0, 0] = q[1, 1] = q00 + odom
        q[0, 2] = q[2, 0] = q[1, 3] = q[3, 1] = q01
        q[2, 2] = q[3, 3] = q11
        u[0], u[1] = dx, dy
        self.ekf.predict(u=u)

    def nis(self, obs: BallObservation) -> float:
        """The normalized innovation squared ``yᵀ S⁻¹ y`` with ``S = H P Hᵀ + R`` of the update ``obs`` would make.

        Written out for the 2 x 2 ``S``: ``H`` (:meth:`h_jacobian`) has zero
        velocity columns, so only the position block of ``P`` enters; the
        same quantity as ``y @ solve(S, y)`` to rounding, at a tenth of its
        cost (it only decides the gate).
        """
        x, p = self.ekf.x, self.ekf.P
        px, py = float(x[0]) - obs.sensor_x, float(x[1])
        r2 = max(px * px + py * py, 1e-6)
        r = math.sqrt(r2)
        a0, a1, b0, b1 = px / r, py / r, -py / r2, px / r2  # the rows of H
        p00, p01, p10, p11 = float(p[0, 0]), float(p[0, 1]), float(p[1, 0]), float(p[1, 1])
        pa0, pa1 = p00 * a0 + p01 * a1, p10 * a0 + p11 * a1  # P a
        pb0, pb1 = p00 * b0 + p01 * b1, p10 * b0 + p11 * b1  # P b
        s00 = a0 * pa0 + a1 * pa1 + obs.sigma_range**2
        s01 = a0 * pb0 + a1 * pb1
        s10 = b0 * pa0 + b1 * pa1
        s11 = b0 * pb0 + b1 * pb1 + obs.sigma_bearing**2
        y0 = obs.range - math.hypot(px, py)
        y1 = wrap_angle(obs.bearing - math.atan2(py, px))
        return (s11 * y0 * y0 - (s01 + s10) * y0 * y1 + s00 * y1 * y1) / (s00 * s11 - s01 * s10)

    def update(self, obs: BallObservation) -> None:
        """filterpy's EKF update with ``obs``: the values of :meth:`_z`, :meth:`h_jacobian`, :meth:`hx` and
        :meth:`residual`, written into the buffers of ``__init__`` instead of new arrays."""
        z, rm = self._zb, self._rb
        z[0], z[1] = obs.range, obs.bearing
        rm[0, 0], rm[1, 1] = obs.sigma_range**2, obs.sigma_bearing**2
        self.ekf.update(z, self._h_into, self._hx_into, R=rm, args=(obs.sensor_x,), hx_args=(obs.sensor_x,),
                        residual=self._residual)

    def _h_into(self, x: np.ndarray, sensor_x: float) -> np.ndarray:
        px, py = float(x[0]) - sensor_x, float(x[1])
        r2 = max(px * px + py * py, 1e-6)
        r = math.sqrt(r2)
        h = self._hb  # its velocity columns stay 0
        h[0, 0], h[0, 1], h[1, 0], h[1, 1] = px / r, py / r, -py / r2, px / r2
        return h

    def _hx_into(self, x: np.ndarray, sensor_x: float) -> np.ndarray:
        px, py = float(x[0]) - sensor_x, float(x[1])
        hx = self._hxb
        hx[0], hx[1] = math.hypot(px, py), math.atan2(py, px)
        return hx

    @staticmethod
    def _residual(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d = a - b  # a new array: filterpy keeps it as the innovation y
        d[1] = wrap_angle(float(d[1]))
        return d

    def inflate(self, pos_var: float, vel_var: float) -> None:
        self.ekf.P = self.ekf.P + np.diag([pos_var, pos_var, vel_var, vel_var])

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self.ekf.x, float).reshape(4), np.array(self.ekf.P, float)

    def position(self) -> tuple[float, float]:
        x = self.ekf.x
        return float(x[0]), float(x[1])


class PerAxisFilter(_FilterBase):
    """Paper 2's two separate 2-state filters ``[x, vx]`` and ``[y, vy]`` (§3.1).

    Each is a filterpy ``ExtendedKalmanFilter`` with ``h(x) = [1 0] x``.
    """

    H = np.array([[1.0, 0.0]])

    def __init__(self, config: TrackerConfig):
        super().__init__(config)
        self.fx = ExtendedKalmanFilter(dim_x=2, dim_z=1)
        self.fy = ExtendedKalmanFilter(dim_x=2, dim_z=1)

    @staticmethod
    def hx(x: np.ndarray) -> np.ndarray:
        return np.array([float(x[0])])

    @classmethod
    def h_jacobian(cls, x: np.ndarray) -> np.ndarray:
        return cls.H

    def initialize(self, obs: BallObservation) -> None:
        c = obs.cartesian_cov()
        vs = self.config.init_velocity_sigma**2
        self.fx.x = np.array([obs.x, 0.0])
        self.fy.x = np.array([obs.y, 0.0])
        self.fx.P = np.diag([c[0, 0], vs])
        self.fy.P = np.diag([c[1, 1], vs])

    def predict(self, dt: float, dx: float, dy: float, dtheta: float) -> None:
        f = np.array([[1.0, dt], [0.0, 1.0]])
        q = _q_axis(dt, self.config.accel_sigma)
        for flt in (self.fx, self.fy):
            flt.F, flt.Q = f, q
            flt.predict()
        # Odometry compensation (paper 2 prediction model), applied to both
        # axes' means exactly and to their covariances without cross terms.
        r = _rot(-dtheta)
        c, s = r[0, 0], r[1, 0]
        pos = r @ np.array([self.fx.x[0] - dx, self.fy.x[0] - dy])
        vel = r @ np.array([self.fx.x[1], self.fy.x[1]])
        px, py = self.fx.P.copy(), self.fy.P.copy()
        odom = self._odom_pos_var(dx, dy, dtheta, float(math.hypot(pos[0], pos[1])))
        self.fx.P = c * c * px + s * s * py
        self.fy.P = s * s * px + c * c * py
        self.fx.P[0, 0] += odom
        self.fy.P[0, 0] += odom
        self.fx.x = np.array([pos[0], vel[0]])
        self.fy.x = np.array([pos[1], vel[1]])

    def _rs(self, obs: BallObservation) -> tuple[float, float]:
        c = obs.cartesian_cov()
        return float(c[0, 0]), float(c[1, 1])

    def nis(self, obs: BallObservation) -> float:
        rx, ry = self._rs(obs)
        sx = self.fx.P[0, 0] + rx
        sy = self.fy.P[0, 0] + ry
        return float((obs.x - self.fx.x[0]) ** 2 / sx + (obs.y - self.fy.x[0]) ** 2 / sy)

    def update(self, obs: BallObservation) -> None:
        rx, ry = self._rs(obs)
        self.fx.update(np.array([obs.x]), self.h_jacobian, self.hx, R=np.array([[rx]]))
        self.fy.update(np.array([obs.y]), self.h_jacobian, self.hx, R=np.array([[ry]]))

    def inflate(self, pos_var: float, vel_var: float) -> None:
        for flt in (self.fx, self.fy):
            flt.P = flt.P + np.diag([pos_var, vel_var])

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        mean = np.array([self.fx.x[0], self.fy.x[0], self.fx.x[1], self.fy.x[1]], float)
        cov = np.zeros((4, 4))
        cov[np.ix_([0, 2], [0, 2])] = self.fx.P
        cov[np.ix_([1, 3], [1, 3])] = self.fy.P
        return mean, cov

    def position(self) -> tuple[float, float]:
        return float(self.fx.x[0]), float(self.fy.x[0])


def make_filter(mode: str, config: TrackerConfig) -> BallFilter:
    if mode == "joint":
        return JointPolarEKF(config)
    if mode == "per_axis":
        return PerAxisFilter(config)
    raise TrackerError(f"tracker mode must be 'joint' or 'per_axis', got {mode!r}")


class BallTracker:
    """Typed ball tracker: percepts and odometry in, frozen :class:`TrackedBall` out.

    Hides filterpy's mutable matrices.  One :meth:`step` per camera frame
    (the agent's per-frame verb): from the :class:`Perception` it takes the
    elapsed time, the odometry and the ball percept and calls :meth:`advance`,
    which predicts with the elapsed time and the odometry, then updates with
    the observation if the ball was seen (predict only otherwise).
    """

    REQUIRES: tuple[str, ...] = ("Perception",)  #: optional: the caller's occlusion test ``hidden(x, y)``
    PROVIDES: tuple[str, ...] = ("TrackedBall",)

    def __init__(
        self,
        camera: CameraSpec,
        *,
        ball_radius: float,
        config: TrackerConfig | None = None,
        mode: str | None = None,
        camera_forward: float | None = None,
    ):
        camera_forward = camera.forward if camera_forward is None else camera_forward
        if not (math.isfinite(camera_forward) and abs(camera_forward) <= 1.0):
            raise TrackerError(f"camera_forward must be a finite offset within 1 m, got {camera_forward!r}")
        if not (math.isfinite(ball_radius) and 0.0 <= ball_radius < camera.height):
            raise TrackerError(f"ball_radius must lie in [0, camera height {camera.height} m), got {ball_radius!r}")
        self.camera = camera
        self.camera_forward = float(camera_forward)
        self.ball_radius = float(ball_radius)
        self.config = config if config is not None else load_tracker_config()
        self.mode = mode if mode is not None else self.config.mode
        self._azimuth_sigma, self._elevation_sigma = self.config.angular_sigmas(camera)
        self._filter = make_filter(self.mode, self.config)
        self._initialized = False
        self._age = 0.0
        self._missed = 0.0
        self._gated = 0
        self._last_time: float | None = None
        self._estimate: TrackedBall | None = None
        #: the measurement that the last :meth:`step` used (None if it had none)
        self.last_observation: BallObservation | None = None
        #: ball percepts that did not inverse-project (skipped), since construction
        self.bad_percepts = 0

    @classmethod
    def for_robot(
        cls, robot: RobotSpec, *, ball_radius: float, config: TrackerConfig | None = None, mode: str | None = None
    ) -> "BallTracker":
        """A tracker for robot model ``robot`` (its camera with the lens offset ``camera.forward``)."""
        return cls(robot.camera, ball_radius=ball_radius, config=config, mode=mode)

    # -- observations -------------------------------------------------------
    def observation_from_point(self, x: float, y: float) -> BallObservation:
        """A measurement at robot-frame ``(x, y)`` with the configured polar noise."""
        if not (math.isfinite(x) and math.isfinite(y)):
            raise TrackerError(f"observation point must be finite, got ({x!r}, {y!r})")
        c = self.camera_forward
        rng = math.hypot(x - c, y)
        drop = self.camera.height - self.ball_radius
        return BallObservation(
            float(x),
            float(y),
            rng,
            math.atan2(y, x - c),
            range_sigma(rng, drop, self._elevation_sigma, self.config.range_sigma_floor),
            self._azimuth_sigma,
            c,
        )

    def observe(self, u: float, v: float, head_pan: float, head_nod: float) -> BallObservation | None:
        """Inverse-project a ball centroid ``(u, v)`` to a measurement, or None if it misses the ground."""
        try:
            gp = ground_point(
                u, v, head_pan, head_nod, self.camera, target_height=self.ball_radius,
                max_range=self.config.max_range, camera_forward=self.camera_forward,
            )
        except ProjectionError as exc:
            raise TrackerError(str(exc)) from None
        if gp is None:
            return None
        return self.observation_from_point(gp.x, gp.y)

    # -- filtering ----------------------------------------------------------
    def reset(self) -> None:
        self._filter = make_filter(self.mode, self.config)
        self._initialized = False
        self._age = 0.0
        self._missed = 0.0
        self._gated = 0
        self._last_time = None
        self._estimate = None
        self.last_observation = None

    @property
    def estimate(self) -> TrackedBall | None:
        """The latest estimate, or None before the ball was ever seen."""
        return self._estimate

    def advance(
        self,
        dt: float,
        odometry: tuple[float, float, float] = (0.0, 0.0, 0.0),
        observation: BallObservation | None = None,
        *,
        visible: Callable[[float, float], bool] | None = None,
    ) -> TrackedBall | None:
        """Advance by ``dt`` seconds with odometry ``(dx, dy, dtheta)`` (previous robot frame).

        The filter underneath :meth:`step`, for callers that hold the elapsed
        time, odometry and measurement themselves (tests, benchmarks).

        ``visible(x, y)`` tells whether a ball at robot-frame ``(x, y)`` would
        be in view now; a frame without the ball counts towards ``lost`` only
        when the predicted ball is in view (a ball at the feet of a NAO, below
        its camera, is not lost, it is just not seen).  Without it every frame
        counts.  The ball is lost after ``lost_timeout`` of such frames, or
        after ``max_age`` without any sighting.

        Returns the new estimate (None while the ball has never been seen).
        """
        if not math.isfinite(dt) or dt < 0:
            raise TrackerError(f"dt must be a finite time >= 0 s, got {dt!r}")
        if len(odometry) != 3 or not all(math.isfinite(o) for o in odometry):
            raise TrackerError(f"odometry must be three finite numbers (dx, dy, dtheta), got {odometry!r}")
        dx, dy, dth = (float(o) for o in odometry)
        seen = False
        if self._initialized:
            if dt > 0 or dx or dy or dth:
                self._filter.predict(dt, dx, dy, dth)
            self._age += dt
            if observation is None:
                if visible is None or visible(*self._filter.position()):
                    self._missed += dt
            lost = self._is_lost()
            if observation is not None:
                if lost:
                    self._filter.initialize(observation)
                    self._gated = 0
                    seen = True
                elif self._filter.nis(observation) > self.config.gate_chi2:
                    self._gated += 1
                    self._missed += dt
                    if self._gated >= self.config.reinit_after:
                        self._filter.initialize(observation)
                        self._gated = 0
                        seen = True
                else:
                    self._filter.update(observation)
                    self._gated = 0
                    seen = True
        elif observation is not None:
            self._filter.initialize(observation)
            self._initialized = True
            seen = True
        if not self._initialized:
            return None
        if seen:
            self._age = 0.0
            self._missed = 0.0
        elif self._age > 0.0:
            self._widen(self._age - dt, self._age)
        mean, cov = self._filter.state()
        cov = 0.5 * (cov + cov.T)
        mx, my, mvx, mvy = mean.tolist()
        self._estimate = TrackedBall(
            x=mx,
            y=my,
            vx=mvx,
            vy=mvy,
            cov=tuple(map(tuple, cov.tolist())),  # type: ignore[arg-type]
            age=self._age,
            lost=self._is_lost(),
            seen=seen,
        )
        return self._estimate

    def _widen(self, t0: float, t1: float) -> None:
        """Grow the covariance for the time out of sight from ``t0`` to ``t1`` s since the last measurement.

        The per-frame white-noise acceleration ``Q`` treats the acceleration as
        independent from frame to frame, so over a gap of ``T`` seconds at
        frame time ``dt`` the velocity variance grows only by
        ``sigma^2 dt T``: after 3 s at 30 Hz the filter still trusts its
        constant-velocity guess to a few centimetres per second and its
        chi-square gate rejects the re-sightings of a ball that decelerated.
        Out of sight the unmodelled acceleration of a rolling ball (its
        rolling resistance) is one unknown acceleration over the whole gap;
        its variance ``sigma^2`` gives the state the added variances
        ``sigma^2 T^4 / 4`` (position) and ``sigma^2 T^2`` (velocity), the
        diagonal of the one-step ``Q`` of length ``T``.  They are added
        frame by frame as the differences between ``t0`` and ``t1`` (no cap),
        so they grow with the real time out of sight whatever the frame rate.
        """
        s2 = self.config.accel_sigma**2
        t0 = max(0.0, t0)
        self._filter.inflate(s2 * (t1**4 - t0**4) / 4.0, s2 * (t1**2 - t0**2))

    def _is_lost(self) -> bool:
        return self._missed > self.config.lost_timeout or self._age > self.config.max_age

    def in_view(self, x: float, y: float, head_pan: float, head_nod: float) -> bool:
        """Whether a ball at robot-frame ``(x, y)`` projects inside the image (and within range)."""
        if math.hypot(x - self.camera_forward, y) > self.config.max_range:
            return False
        uv = image_point(x, y, self.ball_radius, head_pan, head_nod, self.camera, camera_forward=self.camera_forward)
        return uv is not None and 0.0 <= uv[0] <= 1.0 and 0.0 <= uv[1] <= 1.0

    def ball_observation(self, perception: Perception) -> BallObservation | None:
        """The measurement of the biggest usable ball percept of ``perception`` (None if none).

        Clipped percepts are skipped unless ``accept_clipped``: their centroid
        is that of the visible part only.  A percept that does not
        inverse-project (a bad centroid) raises :class:`TrackerError`.
        """
        balls = [
            o for o in perception.objects
            if o.kind == ObjectKind.BALL and (self.config.accept_clipped or not o.clipped)
        ]
        if not balls:
            return None
        best = max(balls, key=lambda o: o.area)
        return self.observe(best.u, best.v, perception.head_pan, perception.head_nod)

    def step(
        self, perception: Perception, *, hidden: Callable[[float, float], bool] | None = None
    ) -> TrackedBall | None:
        """One step from a :class:`Perception`: the one per-frame path of both robots' agents.

        The rules, the same for the Aibo and the NAO:

        * **elapsed time**: the difference of ``sim_time`` to the previous
          perception; 0 for the first perception after construction or
          :meth:`reset` (nothing is tracked yet, so nothing is predicted).
        * **time going backwards** is bad input: :class:`TrackerError`
          (the agent process resets the brain, and with it the tracker, when
          the field restarts its clock, so a correct caller never sends it).
        * **percept selection**: the biggest ball percept, clipped ones
          skipped unless ``accept_clipped`` (tracker.toml); a percept that does
          not inverse-project is counted in :attr:`bad_percepts` and the frame
          is predicted only.
        * **visibility**: a frame without the ball counts towards ``lost`` only
          while the predicted ball should be seen: :meth:`in_view` (inside the
          image and within range) and not ``hidden(x, y)`` (occlusion: the
          caller's test whether a nearer object it sees hides a ball at
          robot-frame ``(x, y)``; None when nothing hides it).
        * **out of sight** the covariance widens with the real time since the
          last measurement (:meth:`_widen`), so the first re-sightings after a
          gap pass the chi-square gate.
        """
        if self._last_time is None:
            dt = 0.0
        else:
            dt = perception.sim_time - self._last_time
            if not dt >= 0:
                raise TrackerError(
                    f"perception sim_time went backwards ({perception.sim_time} s < {self._last_time} s)"
                )
        self._last_time = perception.sim_time
        try:
            self.last_observation = self.ball_observation(perception)
        except TrackerError:
            self.last_observation = None
            self.bad_percepts += 1
        pan, nod = perception.head_pan, perception.head_nod

        def visible(x: float, y: float) -> bool:
            return self.in_view(x, y, pan, nod) and not (hidden is not None and hidden(x, y))

        return self.advance(
            dt,
            (perception.odom_dx, perception.odom_dy, perception.odom_dtheta),
            self.last_observation,
            visible=visible,
        )
