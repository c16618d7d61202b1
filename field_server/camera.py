"""Pinhole camera projection of object geometry, vectorised (issue item 4).

No image is rendered.  Every frame, every robot's camera projects the
geometry of every object (ball, the other robots, the two goals, the beacons)
at once with numpy, as (viewers x objects) arrays.

Camera pose (paper 1 §3.1 uses the head's PAN and NOD; our messages' nod is
the camera pitch, down positive): the lens sits ``camera.forward_m`` (robot spec) ahead of
the body centre along the body axis, at the model's camera height, looking
along yaw ``theta + pan`` and pitched down by ``nod``.  With ``a`` forward,
``b`` left and ``dz`` up relative to the lens in the yawed frame::

    depth X = a cos(nod) - dz sin(nod)      up Z = a sin(nod) + dz cos(nod)
    u = 1/2 - (b / X) / (2 tan(hfov / 2))   v = 1/2 - (Z / X) / (2 tan(vfov / 2))

so ``u`` grows to the right and ``v`` downwards, both in [0, 1] inside the
frame (the convention of :class:`team_runtime.messages.CameraObject`).

Object silhouettes:

* **ball** (sphere of radius r, resting on the ground): centre projected as
  above, image radius ``rho = r / sqrt(X^2 - r^2)`` in tangent units, the
  exact pinhole image of a sphere on the optical axis (``tan(asin(r / d))``)
  and a close approximation off it.  Its area is the ellipse
  ``pi * (rho kx) * (rho ky)``; on the axis that is
  ``pi r^2 / (d^2 - r^2) / (4 tan(hfov/2) tan(vfov/2))`` of the image.
* **robots, goals** (boxes) and **beacons** (vertical cylinders): the two
  silhouette edges perpendicular to the line of sight (half-width
  ``(L |sin b| + W |cos b|) / 2`` for a box seen at angle ``b`` to its axis,
  the tangent half-width ``r d / sqrt(d^2 - r^2)`` for a cylinder) at the
  bottom and top heights give four image points; their bounding box is the
  object's image (fill 1; the ball's bounding box has fill pi/4).

Visible part and flags: the bounding box is cut to the frame; an object with
nothing left, behind the lens, or smaller than ``min_area_px`` is omitted.
Occlusion: objects of the ``occluders`` classes that are nearer (horizontal
distance of the centres) hide the overlapping part of farther objects' boxes;
the visible area and centroid are the exact area and centroid of the box
minus the union of the overlapping boxes (see :meth:`CameraRig._occlude`).  A wholly hidden object is omitted; ``clipped`` is
set when part of the object is outside the frame or hidden.  ``(u, v)`` is
the centroid of the visible part, ``area`` its fraction of the image.  Then
Gaussian pixel noise on the centroid, relative noise on the area and a
per-object miss probability.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from team_runtime.geometry import focal_lengths, image_from_tangent, nod_rotate
from team_runtime.messages import ObjectKind

from .config import CameraConfig
from .pitch import Landmark
from .robots import RobotEntry

try:  # the compiled frame (field_server/kernels/_camera.c, built by ``pip install -e .``)
    from .kernels._camera import detect as _detect
    from .kernels._camera import finish as _finish
except ImportError:  # pragma: no cover - a checkout used without installing it
    _detect = _finish = None
    logging.getLogger(__name__).warning(
        "field_server.kernels._camera is not built (run `pip install -e .` in the checkout): "
        "camera frames use the numpy reference, about 5-10x slower"
    )

#: Whether the compiled camera frame is available (``CameraRig.frame`` falls back to the numpy reference).
HAVE_KERNEL = _detect is not None

# object classes (columns of the object table) and output kinds
C_BALL, C_ROBOT, C_GOAL, C_BEACON = 0, 1, 2, 3
K_BALL, K_MATE, K_RIVAL, K_GOAL, K_BEACON = 0, 1, 2, 3, 4  #: sort order of perception objects
KIND_NAMES = ("ball", "mate", "rival", "goal", "beacon")
_CLASS_NAMES = {"ball": C_BALL, "robot": C_ROBOT, "goal": C_GOAL, "beacon": C_BEACON}
_TINY = 1e-12
_SG = np.array([1.0, 1.0, -1.0, -1.0])[:, None, None]  #: left/right silhouette edge of the four points
_MAX_BITS = 62  #: cells per axis that fit the bits of an int64 in the occlusion union
_POW2 = np.left_shift(np.int64(1), np.arange(_MAX_BITS, dtype=np.int64))


class Seen(NamedTuple):
    """One detected object of one frame (before it becomes a CameraObject)."""

    kind: int  #: K_* code
    u: float
    v: float
    area: float
    clipped: bool
    tag: str
    distance: float  #: horizontal distance from the lens, m
    index: int  #: object column: 0 ball, 1..N robots, then landmarks


@dataclass(frozen=True)
class Frame:
    """All detections of one frame, sorted by viewer, kind, distance, object; as parallel lists.

    Viewer ``i``'s detections are rows ``starts[i] .. starts[i + 1] - 1``.
    """

    starts: list[int]
    kind: list[int]
    u: list[float]
    v: list[float]
    area: list[float]
    clipped: list[bool]
    tag: list[str]
    distance: list[float]
    index: list[int]
    kind_enum: list = ()  #: the kinds as :class:`ObjectKind` members, for building messages

    def of(self, i: int) -> list[Seen]:
        a, b = self.starts[i], self.starts[i + 1]
        return [
            Seen(self.kind[r], self.u[r], self.v[r], self.area[r], self.clipped[r], self.tag[r], self.distance[r], self.index[r])
            for r in range(a, b)
        ]


class CameraRig:
    """All robots' cameras over one pitch's objects.

    ``entries`` are the robots (viewers and robot objects, same order);
    ``landmarks`` the static objects; ``ball_radius`` the pitch's ball.
    Object columns: 0 the ball, 1..N the robots, then the landmarks.
    """

    def __init__(self, entries: Sequence[RobotEntry], landmarks: Sequence[Landmark], ball_radius: float, cfg: CameraConfig):
        n, k = len(entries), len(landmarks)
        self.n, self.k, self.m = n, k, 1 + n + k
        self.cfg = cfg
        cams = [e.spec.camera for e in entries]
        self.ku, self.kv = (np.array(k) for k in zip(*[focal_lengths(c) for c in cams]))  # team_runtime.geometry
        self.wpx = np.array([float(c.width_px) for c in cams])
        self.hpx = np.array([float(c.height_px) for c in cams])
        self.min_area = np.maximum(cfg.min_area_px, _TINY) / (self.wpx * self.hpx)  #: per viewer, image fraction
        self.cam_h = np.array([c.height for c in cams])
        self.cam_fwd = np.array([c.forward for c in cams])  # lens ahead of the body centre (robot spec camera.forward_m)
        self.team = np.array([0 if e.team == "blue" else 1 for e in entries])
        self.attack_side = np.where(self.team == 0, 1, -1)
        self.r_ball = float(ball_radius)
        self.cls = np.array([C_BALL] + [C_ROBOT] * n + [C_GOAL if l.kind == "goal" else C_BEACON for l in landmarks])
        self.obj_team = np.array([-1] + list(self.team) + [-1] * k)
        self.side = np.array([0] * (1 + n) + [l.side for l in landmarks])
        # tag table: 0 "", landmark tags, then the two goal tags relative to the viewer
        self._tag_names = [""] + [l.tag for l in landmarks] + ["goal_opponent", "goal_own"]
        self._tag_of = np.array([0] * (1 + n) + list(range(1, 1 + k)))
        self._t_opp, self._t_own = 1 + k, 2 + k
        is_box = np.array([False] + [True] * n + [l.shape == "box" for l in landmarks])
        self.half_length = 0.5 * np.array([0.0] + [e.spec.body.length for e in entries] + [l.length if l.shape == "box" else 0.0 for l in landmarks])
        self.half_width = 0.5 * np.array([0.0] + [e.spec.body.width for e in entries] + [l.width if l.shape == "box" else 0.0 for l in landmarks])
        self.cyl = np.nonzero(~is_box)[0][1:]  # cylinder columns (not the ball)
        self.cyl_r = np.array([landmarks[c - 1 - n].radius for c in self.cyl])
        r = self.r_ball
        z0 = np.array([r] + [0.0] * n + [l.z0 for l in landmarks])
        z1 = np.array([r] + [e.spec.body.height for e in entries] + [l.z1 for l in landmarks])
        self.zq = np.stack((z0, z1, z0, z1))  #: heights of the four silhouette points (4, M)
        self.zmid = 0.5 * (z0 + z1)
        self._DZ = self.zq[:, None, :] - self.cam_h[None, :, None]  #: heights of the points above the lens (4, N, M)
        self._ox = np.zeros(self.m)
        self._oy = np.zeros(self.m)
        self._ox[1 + n :] = [l.x for l in landmarks]
        self._oy[1 + n :] = [l.y for l in landmarks]
        self._hx = np.ones(self.m)  # headings of the objects (landmarks: along x)
        self._hy = np.zeros(self.m)
        self.occluder = np.isin(self.cls, np.array([_CLASS_NAMES[c] for c in sorted(cfg.occluders)], dtype=int))
        # per (viewer, object): the kind it is seen as, the tag it carries (flat, viewer-major)
        kt = np.empty((n, self.m), dtype=int)
        kt[:, 0] = K_BALL
        kt[:, 1 : 1 + n] = np.where(self.team[:, None] == self.team[None, :], K_MATE, K_RIVAL)
        kt[:, 1 + n :] = np.where(self.cls[1 + n :] == C_GOAL, K_GOAL, K_BEACON)[None, :]
        self._kind_tab = kt.ravel()
        self._kind_obj_tab = np.array([ObjectKind(KIND_NAMES[k]) for k in range(len(KIND_NAMES))], dtype=object)[self._kind_tab]
        tt = np.repeat(self._tag_of[None, :], n, axis=0)
        goal_cols = np.nonzero(self.cls == C_GOAL)[0]
        tt[:, goal_cols] = np.where(self.side[goal_cols][None, :] == self.attack_side[:, None], self._t_opp, self._t_own)
        self._tag_tab = tt.ravel()
        self._tag_obj_tab = np.array(self._tag_names, dtype=object)[self._tag_tab]
        self._noise_u = cfg.pixel_noise_px / self.wpx
        self._noise_v = cfg.pixel_noise_px / self.hpx
        self._viewers1 = np.arange(n + 1)
        # tangent-plane constants: frame half-extents tan(fov/2), image-area factor, detection threshold
        self._half4 = np.stack([0.5 / self.ku, 0.5 / self.ku, 0.5 / self.kv, 0.5 / self.kv])[:, :, None]
        self._kuv = self.ku * self.kv  # image fraction per unit tangent-plane area (du = ku dQu, dv = kv dQv)
        self._min_area_q = (self.min_area / self._kuv)[:, None]
        self._self_mask = np.zeros((n, self.m), dtype=bool)
        self._self_mask[np.arange(n), 1 + np.arange(n)] = True
        self.compiled = HAVE_KERNEL  #: frame() runs the compiled kernel (False: the numpy reference)
        # the compiled kernel's tables (field_server/kernels/_camera.c: the V_* and O_* columns) and buffers
        self._vc = np.ascontiguousarray(np.stack([
            self.ku, self.kv, self.cam_fwd, self.cam_h, self._half4[0, :, 0], self._half4[2, :, 0],
            self._min_area_q[:, 0], self._kuv, self._noise_u, self._noise_v,
        ], axis=1), dtype=float)
        cyl = np.zeros(self.m)
        cyl_r = np.zeros(self.m)
        cyl[self.cyl] = 1.0
        cyl_r[self.cyl] = self.cyl_r
        self._oc = np.ascontiguousarray(np.stack([
            self.half_length, self.half_width, z0, z1, self._ox, self._oy, cyl, cyl_r, self.occluder.astype(float),
        ], axis=1), dtype=float)
        self._kind_tab64 = np.ascontiguousarray(self._kind_tab, dtype=np.int64)
        nm = n * self.m
        self._bf = np.empty(nm, dtype=np.int64)
        self._bu, self._bv, self._ba, self._bd = (np.empty(nm) for _ in range(4))
        self._bclip = np.empty(nm, dtype=np.uint8)
        self._border = np.empty(nm, dtype=np.int64)
        self._bstarts = np.empty(n + 1, dtype=np.int64)
        self._ang = np.empty((3, n))

    # ------------------------------------------------------------ geometry

    def project(self, poses: np.ndarray, head: np.ndarray, ball_xy: tuple[float, float], active: np.ndarray) -> dict[str, np.ndarray]:
        """Noise-free projection of every object in every camera.

        ``poses`` (N, 3) true body poses, ``head`` (N, 2) true pan, nod,
        ``active`` (N,) robots on the pitch (penalized robots neither see nor
        are seen).  Returns ``box`` (4, N, M): the full image bounding box in
        the tangent plane of each camera (``Qu`` = left / depth, ``Qv`` = up /
        depth: min Qu, max Qu, min Qv, max Qv; the frame is
        ``|Qu| <= tan(hfov/2)``, ``|Qv| <= tan(vfov/2)``, and
        ``u = 1/2 - Qu / (2 tan(hfov/2))``, ``v = 1/2 - Qv / (2 tan(vfov/2))``),
        ``valid`` (N, M): in front of the lens, not oneself, both active;
        ``dist`` (N, M): horizontal distance lens - object centre, m.
        """
        n = self.n
        near = self.cfg.near_plane
        ang = np.empty((3, n))
        ang[0] = poses[:, 2]  # body heading
        np.add(poses[:, 2], head[:, 0], out=ang[1])  # camera yaw
        ang[2] = head[:, 1]  # camera pitch, down positive
        cos, sin = np.cos(ang), np.sin(ang)
        cth, sth = cos[0], sin[0]
        cx = poses[:, 0] + self.cam_fwd * cth
        cy = poses[:, 1] + self.cam_fwd * sth
        cyaw, syaw = cos[1][:, None], sin[1][:, None]
        cph, sph = cos[2][:, None], sin[2][:, None]
        ox, oy, hx, hy = self._ox, self._oy, self._hx, self._hy
        ox[0], oy[0] = ball_xy
        ox[1 : 1 + n] = poses[:, 0]
        oy[1 : 1 + n] = poses[:, 1]
        hx[1 : 1 + n] = cth
        hy[1 : 1 + n] = sth
        dx = ox - cx[:, None]
        dy = oy - cy[:, None]
        d2 = dx * dx + dy * dy
        dist = np.sqrt(d2)
        inv = 1.0 / np.maximum(dist, _TINY)
        # half-width perpendicular to the line of sight: boxes (L |sin b| + W |cos b|) / 2
        w = (self.half_length * np.abs(dx * hy - dy * hx) + self.half_width * np.abs(dx * hx + dy * hy)) * inv
        if len(self.cyl):  # cylinders: tangent half-width r d / sqrt(d^2 - r^2)
            c, r = self.cyl, self.cyl_r
            w[:, c] = r * dist[:, c] / np.sqrt(np.maximum(d2[:, c] - r * r, _TINY))
        # lens frame yawed: a forward, b left; the silhouette edges lie at +-w along the
        # left-perpendicular of the line of sight, (-b, a) / d
        a_c = cyaw * dx + syaw * dy
        b_c = cyaw * dy - syaw * dx
        wi = w * inv
        A = a_c - _SG * (wi * b_c)
        Bq = b_c + _SG * (wi * a_c)
        DZ = self._DZ
        Xr, Zr = nod_rotate(A, DZ, cph, sph)  # depth and up in the pitched camera (team_runtime.geometry)
        X = np.maximum(Xr, near)
        Qu = Bq / X  # tangent-plane coordinates: left positive, up positive
        Qv = Zr / X
        box = np.empty((4, n, self.m))
        Qu.min(axis=0, out=box[0])
        Qu.max(axis=0, out=box[1])
        Qv.min(axis=0, out=box[2])
        Qv.max(axis=0, out=box[3])
        # the ball: exact sphere image radius rho = r / sqrt(X^2 - r^2) about its centre
        rb = self.r_ball
        bx_ = Xr[0, :, 0]
        rho = rb / np.sqrt(np.maximum(bx_ * bx_ - rb * rb, near * near))
        qu, qv = Qu[0, :, 0], Qv[0, :, 0]
        box[0, :, 0] = qu - rho
        box[1, :, 0] = qu + rho
        box[2, :, 0] = qv - rho
        box[3, :, 0] = qv + rho
        xc = 0.5 * (Xr[0] + Xr[3])  # depth of the centre: the mean of opposite corners
        valid = (xc > near) & ~self._self_mask
        if not active.all():
            valid[:, 1 : 1 + n] &= active[None, :]
            valid &= active[:, None]
        return {"box": box, "valid": valid, "dist": dist}

    # ------------------------------------------------------------ frame

    def frame(
        self,
        poses: np.ndarray,
        head: np.ndarray,
        ball_xy: tuple[float, float],
        active: np.ndarray,
        rng: np.random.Generator | None,
    ) -> Frame:
        """Detections of every viewer, sorted by kind then distance (then object column).

        The compiled kernel when it is built (:attr:`compiled`), else
        :meth:`frame_numpy`; the two give bit-identical frames (the tests
        check it over random rigs and matches).
        """
        if self.compiled and self.n:
            return self._frame_compiled(poses, head, ball_xy, active, rng)
        return self.frame_numpy(poses, head, ball_xy, active, rng)

    def _frame_compiled(
        self, poses: np.ndarray, head: np.ndarray, ball_xy: tuple[float, float], active: np.ndarray, rng: np.random.Generator | None
    ) -> Frame:
        """:meth:`frame_numpy` in C (field_server/kernels/_camera.c), the random draws as it makes them."""
        cfg, n, m = self.cfg, self.n, self.m
        ang = self._ang
        ang[0] = poses[:, 2]
        np.add(poses[:, 2], head[:, 0], out=ang[1])
        ang[2] = head[:, 1]
        cos, sin = np.cos(ang), np.sin(ang)  # numpy's trigonometry, as the reference's
        act = np.ascontiguousarray(active, dtype=np.uint8)
        bf, bu, bv, ba, bd, bclip = self._bf, self._bu, self._bv, self._ba, self._bd, self._bclip
        cnt = _detect(
            n, m, cfg.near_plane, self.r_ball, float(ball_xy[0]), float(ball_xy[1]), self._vc, self._oc,
            cos, sin, np.ascontiguousarray(poses, dtype=float), act, bool(active.all()), bf, bu, bv, ba, bd, bclip,
        )
        z = keep = None
        if rng is not None and cnt:
            z = rng.standard_normal((3, cnt))
            if cfg.miss_rate > 0.0:
                keep = (rng.random(cnt) >= cfg.miss_rate).astype(np.uint8)
        kept = _finish(
            cnt, m, n, self._vc, self._kind_tab64, z, keep, cfg.area_noise_frac, bf, bu, bv, ba, bd, bclip,
            self._border, self._bstarts,
        )
        order = self._border[:kept]
        f = bf[order]
        return Frame(
            self._bstarts.tolist(),
            self._kind_tab[f].tolist(),
            bu[order].tolist(),
            bv[order].tolist(),
            ba[order].tolist(),
            bclip[order].astype(bool).tolist(),
            self._tag_obj_tab[f].tolist(),
            bd[order].tolist(),
            (f % m).tolist(),
            self._kind_obj_tab[f].tolist(),
        )

    def frame_numpy(
        self,
        poses: np.ndarray,
        head: np.ndarray,
        ball_xy: tuple[float, float],
        active: np.ndarray,
        rng: np.random.Generator | None,
    ) -> Frame:
        """The reference frame in numpy: the formulas of the module docstring, as the compiled kernel reproduces them."""
        cfg, m = self.cfg, self.m
        P = self.project(poses, head, ball_xy, active)
        box, dist = P["box"], P["dist"]  # in the tangent plane (u = 1/2 - ku Qu, v = 1/2 - kv Qv)
        cb = np.minimum(np.maximum(box, -self._half4), self._half4)  # cut to the frame
        ext = cb[1::2] - cb[0::2]  # (2, N, M): visible width, height
        vis = P["valid"] & (ext[0] > 0.0) & (ext[1] > 0.0)
        box_area = ext[0] * ext[1]
        clipped = (ext[0] < box[1] - box[0]) | (ext[1] < box[3] - box[2])  # partly outside the frame
        cu = 0.5 * (cb[0] + cb[1])
        cv = 0.5 * (cb[2] + cb[3])
        vis_area = box_area

        # ---- occlusion: (viewer i, target j, nearer occluder k) triples whose boxes overlap
        pair = vis[:, :, None] & (vis & self.occluder)[:, None, :] & (dist[:, None, :] < dist[:, :, None])
        ii, jj, kk = np.nonzero(pair)
        if len(ii):
            cbf = cb.reshape(4, -1)
            t = ii * m
            o = cbf[:, t + kk]
            t += jj
            tb = cbf[:, t]
            lo = np.maximum(tb[0::2], o[0::2])
            hi = np.minimum(tb[1::2], o[1::2])
            hit = (hi[0] > lo[0]) & (hi[1] > lo[1])
            if hit.any():
                t = t[hit]
                vis_area = box_area.copy()
                self._occlude(t, lo[:, hit], hi[:, hit], cb, vis_area, cu, cv)
                clipped.ravel()[t] = True
        area = vis_area  # (box_area is not needed any more: scaling in place is safe)
        area[:, 0] *= math.pi / 4.0  # the ball's image is the ellipse inside its box
        det = vis & (area >= self._min_area_q)  # min_area > 0: wholly hidden objects drop out too

        # ---- gather, noise, miss, sort (flat indices f = viewer * M + object)
        f = np.flatnonzero(det)
        ii = f // m
        kind = self._kind_tab[f]
        U, V = image_from_tangent(cu.ravel()[f], cv.ravel()[f], self.ku[ii], self.kv[ii])
        A = self._kuv[ii] * area.ravel()[f]
        D = dist.ravel()[f]
        if rng is not None and len(f):
            z = rng.standard_normal((3, len(f)))
            U = U + self._noise_u[ii] * z[0]
            V = V + self._noise_v[ii] * z[1]
            A = A * np.maximum(0.0, 1.0 + cfg.area_noise_frac * z[2])
            if cfg.miss_rate > 0.0:
                keep = rng.random(len(f)) >= cfg.miss_rate
                f, ii, kind, U, V, A, D = f[keep], ii[keep], kind[keep], U[keep], V[keep], A[keep], D[keep]
        order = np.lexsort((f, D, kind, ii))
        f = f[order]
        return Frame(
            np.searchsorted(ii[order], self._viewers1).tolist(),
            kind[order].tolist(),
            np.minimum(np.maximum(U[order], 0.0), 1.0).tolist(),
            np.minimum(np.maximum(V[order], 0.0), 1.0).tolist(),
            np.minimum(A[order], 1.0).tolist(),
            clipped.ravel()[f].tolist(),
            self._tag_obj_tab[f].tolist(),
            D[order].tolist(),
            (f % m).tolist(),
            self._kind_obj_tab[f].tolist(),
        )

    @staticmethod
    def _occlude(t, lo, hi, cb, vis_area, cu, cv) -> None:
        """Exact visible area and centroid of targets behind overlapping occluders (in place).

        ``t`` are the flat (viewer, target) indices of the overlapping pairs,
        sorted; ``lo``/``hi`` (2, R) the overlap rectangles (inside the
        target's box).  Per target, the box is cut along every rectangle edge
        (coordinate compression, at most 2R + 2 cuts per axis); a cell is
        hidden when any rectangle covers its centre.  All targets at once,
        padded to the largest number of occluders.
        """
        R = len(t)
        new = np.empty(R, dtype=bool)
        new[0] = True
        np.not_equal(t[1:], t[:-1], out=new[1:])
        first = np.flatnonzero(new)
        q = np.cumsum(new)
        q -= 1  # target of each rectangle
        qt = t[first]
        pos = np.arange(R)
        pos -= first[q]  # rank of the rectangle among its target's
        K = 2 * int(pos.max()) + 4
        bb = cb.reshape(4, -1)[:, qt]  # (4, Q) target boxes
        E = np.empty((2, len(qt), K))  # cut positions along u and v, padded with the box's far edge
        E[0] = bb[1][:, None]
        E[1] = bb[3][:, None]
        E[0, :, 0] = bb[0]
        E[1, :, 0] = bb[2]
        c1 = 1 + 2 * pos
        E[:, q, c1] = lo
        E[:, q, c1 + 1] = hi
        E.sort(axis=2)
        w = E[:, :, 1:] - E[:, :, :-1]  # (2, Q, K-1) cell sizes
        mid = E[:, :, 1:] + E[:, :, :-1]
        mid *= 0.5
        mq = mid[:, q]  # (2, R, K-1) cell centres seen by each rectangle
        inside = (mq > lo[:, :, None]) & (mq < hi[:, :, None])
        if K - 1 <= _MAX_BITS:
            # each rectangle's v-cells as the bits of one integer; a u-cell's covered v-cells are the
            # OR over the target's rectangles that span that u-cell (no (R, K, K) arrays)
            bits = _POW2[: K - 1]
            vbits = inside[1] @ bits
            cover = np.bitwise_or.reduceat(np.where(inside[0], vbits[:, None], 0), first, axis=0)  # (Q, K-1)
            cov = (cover[:, :, None] & bits) != 0  # (Q, K-1, K-1)
        else:  # pragma: no cover - more than 30 occluders on one object
            cov = np.logical_or.reduceat(inside[0][:, :, None] & inside[1][:, None, :], first, axis=0)
        cell = w[0][:, :, None] * w[1][:, None, :]
        cell[cov] = 0.0  # free area per cell
        fu = cell.sum(axis=2)
        fv = cell.sum(axis=1)
        free = fu.sum(axis=1)
        vis_area.ravel()[qt] = free
        ok = free > 0.0
        safe = free + ~ok  # wholly hidden targets keep their (unused) centroid
        pu = (fu * mid[0]).sum(axis=1) / safe
        pv = (fv * mid[1]).sum(axis=1) / safe
        if not ok.all():
            qt, pu, pv = qt[ok], pu[ok], pv[ok]
        cu.ravel()[qt] = pu
        cv.ravel()[qt] = pv
