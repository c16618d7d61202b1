/*
 * The camera frame of field_server/camera.py, compiled: the same arithmetic,
 * operation by operation, so that every detection is bit-identical to the
 * numpy formulas in CameraRig (which stay the reference, see its docstring).
 *
 * What "the same" takes (docs/benchmarks.md, "Field cameras"):
 *   - no floating-point contraction (setup.py compiles with -ffp-contract=off),
 *     and every expression in numpy's order of evaluation;
 *   - the trigonometry is numpy's: the caller passes cos and sin of the angles;
 *   - sums as numpy reduces them: over a contiguous last axis numpy's pairwise
 *     sum (pairwise_sum below), over another axis one element after the other;
 *   - the occlusion grid padded to the frame's largest rectangle count, as the
 *     numpy code pads it (the padding changes the pairwise grouping).
 *
 * Two entry points, with the random draws in between in Python (the one
 * generator of the camera stream draws as the numpy code does):
 *   detect(...)  -> number of detections, in viewer-major object order;
 *   finish(...)  -> noise, misses, the sort by (viewer, kind, distance, object).
 *
 * Plain C and the buffer protocol: no numpy headers are needed to build it.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define TINY 1e-12
#ifndef M_PI
#define M_PI 3.14159265358979323846 /* Python's math.pi */
#endif
#define PW_BLOCKSIZE 128

/* Viewer constants: columns of the (N, NV) table built by CameraRig. */
enum { V_KU, V_KV, V_FWD, V_CAMH, V_HALF_U, V_HALF_V, V_MIN_AREA_Q, V_KUV, V_NOISE_U, V_NOISE_V, NV };
/* Object constants: columns of the (M, NO) table (robots' x, y, heading are per frame). */
enum { O_HL, O_HW, O_Z0, O_Z1, O_X, O_Y, O_CYL, O_CYL_R, O_OCCLUDER, NO };

static inline double np_max(double a, double b) { return (a >= b || a != a) ? a : b; }
static inline double np_min(double a, double b) { return (a <= b || a != a) ? a : b; }

/* numpy's pairwise summation of n doubles (umath loops, pairwise_sum_DOUBLE), from 0. */
static double pairwise_sum(const double *a, Py_ssize_t n, Py_ssize_t stride)
{
    if (n < 8) {
        double res = 0.0;
        for (Py_ssize_t i = 0; i < n; i++) res += a[i * stride];
        return res;
    }
    if (n <= PW_BLOCKSIZE) {
        double r[8];
        Py_ssize_t i;
        for (int j = 0; j < 8; j++) r[j] = a[j * stride];
        for (i = 8; i < n - (n % 8); i += 8)
            for (int j = 0; j < 8; j++) r[j] += a[(i + j) * stride];
        double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++) res += a[i * stride];
        return res;
    }
    Py_ssize_t n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise_sum(a, n2, stride) + pairwise_sum(a + n2 * stride, n - n2, stride);
}

static int cmp_double(const void *x, const void *y)
{
    double a = *(const double *)x, b = *(const double *)y;
    return (a > b) - (a < b);
}

typedef struct {
    Py_buffer b;
    int held;
} Buf;

/* The buffer of ``o``, C-contiguous, of elements of ``kind`` ('d' double, 'q' int64, 'B' uint8) and at least
 * ``min_bytes`` long; else a ValueError naming the buffer. */
static int take(PyObject *o, Buf *buf, int writable, char kind, Py_ssize_t min_bytes, const char *name)
{
    if (PyObject_GetBuffer(o, &buf->b, (writable ? PyBUF_WRITABLE : 0) | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return -1;
    buf->held = 1;
    const char *f = buf->b.format ? buf->b.format : "B";
    if (*f == '<' || *f == '=' || *f == '@') f++;
    const int ok = kind == 'd' ? (f[0] == 'd' && f[1] == 0)
                 : kind == 'q' ? ((f[0] == 'q' || f[0] == 'l') && f[1] == 0 && buf->b.itemsize == 8)
                 : ((f[0] == 'B' || f[0] == '?') && f[1] == 0);
    if (!ok) {
        PyErr_Format(PyExc_ValueError, "_camera: buffer %s has elements of format '%s', needs %s", name, buf->b.format,
                     kind == 'd' ? "float64" : kind == 'q' ? "int64" : "uint8");
        return -1;
    }
    if (buf->b.len < min_bytes) {
        PyErr_Format(PyExc_ValueError, "_camera: buffer %s has %zd bytes, needs %zd", name, buf->b.len, min_bytes);
        return -1;
    }
    return 0;
}

static void release(Buf *bufs, int n)
{
    for (int i = 0; i < n; i++)
        if (bufs[i].held) PyBuffer_Release(&bufs[i].b);
}

/*
 * detect(n, m, near, r_ball, ball_x, ball_y, vc, oc, cosang, sinang, poses, active, all_active,
 *        out_f, out_u, out_v, out_a, out_d, out_clip) -> count
 *
 * vc (N, NV), oc (M, NO) doubles; cosang, sinang (3, N): body heading, camera
 * yaw, camera pitch; poses (N, 3); active (N,) uint8; out_* of N*M entries
 * (out_f int64, out_clip uint8, the rest doubles): flat index f = i*M + j,
 * tangent-plane centroid (cu, cv), visible area (tangent units), distance and
 * clipped flag of each detection, before the image transform and the noise.
 */
static PyObject *detect(PyObject *self, PyObject *args)
{
    Py_ssize_t n, m;
    double near, rb, bxy[2];
    int all_active;
    PyObject *o_vc, *o_oc, *o_cos, *o_sin, *o_poses, *o_active, *o_f, *o_u, *o_v, *o_a, *o_d, *o_clip;
    if (!PyArg_ParseTuple(args, "nnddddOOOOOOpOOOOOO", &n, &m, &near, &rb, &bxy[0], &bxy[1], &o_vc, &o_oc, &o_cos,
                          &o_sin, &o_poses, &o_active, &all_active, &o_f, &o_u, &o_v, &o_a, &o_d, &o_clip))
        return NULL;
    if (n < 1 || m < 1 + n) return PyErr_Format(PyExc_ValueError, "_camera.detect: n=%zd, m=%zd", n, m);
    Buf b[12];
    memset(b, 0, sizeof b);
    const Py_ssize_t nm = n * m, D = (Py_ssize_t)sizeof(double);
    if (take(o_vc, &b[0], 0, 'd', n * NV * D, "vc") || take(o_oc, &b[1], 0, 'd', m * NO * D, "oc") ||
        take(o_cos, &b[2], 0, 'd', 3 * n * D, "cos") || take(o_sin, &b[3], 0, 'd', 3 * n * D, "sin") ||
        take(o_poses, &b[4], 0, 'd', 3 * n * D, "poses") || take(o_active, &b[5], 0, 'B', n, "active") ||
        take(o_f, &b[6], 1, 'q', nm * 8, "f") || take(o_u, &b[7], 1, 'd', nm * D, "u") || take(o_v, &b[8], 1, 'd', nm * D, "v") ||
        take(o_a, &b[9], 1, 'd', nm * D, "a") || take(o_d, &b[10], 1, 'd', nm * D, "d") || take(o_clip, &b[11], 1, 'B', nm, "clip")) {
        release(b, 12);
        return NULL;
    }
    const double *vc = b[0].b.buf, *oc = b[1].b.buf, *cs = b[2].b.buf, *sn = b[3].b.buf, *poses = b[4].b.buf;
    const uint8_t *active = b[5].b.buf;
    int64_t *out_f = b[6].b.buf;
    double *out_u = b[7].b.buf, *out_v = b[8].b.buf, *out_a = b[9].b.buf, *out_d = b[10].b.buf;
    uint8_t *out_clip = b[11].b.buf;

    /* work arrays: object x, y, heading; per (viewer, object): cut box, dist, flags, centroid, area */
    double *ox = malloc(sizeof(double) * 4 * m);
    double *cb = malloc(sizeof(double) * 4 * nm);
    double *dist = malloc(sizeof(double) * nm);
    double *cu = malloc(sizeof(double) * nm), *cv = malloc(sizeof(double) * nm), *area = malloc(sizeof(double) * nm);
    uint8_t *vis = malloc(nm), *clipped = malloc(nm);
    Py_ssize_t *tri_t = NULL;
    double *tri_lo = NULL;
    double *E = NULL, *grid = NULL;
    PyObject *result = NULL;
    if (!ox || !cb || !dist || !cu || !cv || !area || !vis || !clipped) goto nomem;
    double *oy = ox + m, *hx = ox + 2 * m, *hy = ox + 3 * m;
    for (Py_ssize_t j = 0; j < m; j++) {
        ox[j] = oc[j * NO + O_X];
        oy[j] = oc[j * NO + O_Y];
        hx[j] = 1.0;
        hy[j] = 0.0;
    }
    ox[0] = bxy[0];
    oy[0] = bxy[1];
    for (Py_ssize_t k = 0; k < n; k++) {
        ox[1 + k] = poses[3 * k];
        oy[1 + k] = poses[3 * k + 1];
        hx[1 + k] = cs[k];
        hy[1 + k] = sn[k];
    }

    /* ---- projection (CameraRig.project) and the cut to the frame (CameraRig.frame) */
    static const double SG[4] = {1.0, 1.0, -1.0, -1.0};
    for (Py_ssize_t i = 0; i < n; i++) {
        const double *v = vc + i * NV;
        const double cth = cs[i], sth = sn[i], cyaw = cs[n + i], syaw = sn[n + i], cph = cs[2 * n + i], sph = sn[2 * n + i];
        const double cx = poses[3 * i] + v[V_FWD] * cth, cy = poses[3 * i + 1] + v[V_FWD] * sth;
        const double half[4] = {v[V_HALF_U], v[V_HALF_U], v[V_HALF_V], v[V_HALF_V]};
        for (Py_ssize_t j = 0; j < m; j++) {
            const double *o = oc + j * NO;
            const Py_ssize_t ij = i * m + j;
            const double dx = ox[j] - cx, dy = oy[j] - cy;
            const double d2 = dx * dx + dy * dy;
            const double d = sqrt(d2);
            const double inv = 1.0 / np_max(d, TINY);
            double w = (o[O_HL] * fabs(dx * hy[j] - dy * hx[j]) + o[O_HW] * fabs(dx * hx[j] + dy * hy[j])) * inv;
            if (o[O_CYL] != 0.0) {
                const double r = o[O_CYL_R];
                w = r * d / sqrt(np_max(d2 - r * r, TINY));
            }
            const double a_c = cyaw * dx + syaw * dy, b_c = cyaw * dy - syaw * dx;
            const double wi = w * inv;
            double box[4], Xr[4], Qu[4], Qv[4];
            for (int p = 0; p < 4; p++) {
                const double A = a_c - SG[p] * (wi * b_c);
                const double Bq = b_c + SG[p] * (wi * a_c);
                const double dz = ((p & 1) ? o[O_Z1] : o[O_Z0]) - v[V_CAMH];
                Xr[p] = A * cph - dz * sph;
                const double Zr = A * sph + dz * cph;
                const double X = np_max(Xr[p], near);
                Qu[p] = Bq / X;
                Qv[p] = Zr / X;
            }
            box[0] = np_min(np_min(np_min(Qu[0], Qu[1]), Qu[2]), Qu[3]);
            box[1] = np_max(np_max(np_max(Qu[0], Qu[1]), Qu[2]), Qu[3]);
            box[2] = np_min(np_min(np_min(Qv[0], Qv[1]), Qv[2]), Qv[3]);
            box[3] = np_max(np_max(np_max(Qv[0], Qv[1]), Qv[2]), Qv[3]);
            if (j == 0) { /* the ball: the sphere's image radius about its centre */
                const double bx_ = Xr[0];
                const double rho = rb / sqrt(np_max(bx_ * bx_ - rb * rb, near * near));
                box[0] = Qu[0] - rho;
                box[1] = Qu[0] + rho;
                box[2] = Qv[0] - rho;
                box[3] = Qv[0] + rho;
            }
            const double xc = 0.5 * (Xr[0] + Xr[3]);
            int valid = xc > near && j != 1 + i;
            if (!all_active) {
                if (j >= 1 && j < 1 + n && !active[j - 1]) valid = 0;
                if (!active[i]) valid = 0;
            }
            double c[4];
            for (int q = 0; q < 4; q++) c[q] = np_min(np_max(box[q], -half[q]), half[q]);
            const double e0 = c[1] - c[0], e1 = c[3] - c[2];
            vis[ij] = valid && e0 > 0.0 && e1 > 0.0;
            area[ij] = e0 * e1;
            clipped[ij] = (e0 < box[1] - box[0]) || (e1 < box[3] - box[2]);
            cu[ij] = 0.5 * (c[0] + c[1]);
            cv[ij] = 0.5 * (c[2] + c[3]);
            for (int q = 0; q < 4; q++) cb[q * nm + ij] = c[q];
            dist[ij] = d;
        }
    }

    /* ---- occlusion: (viewer i, target j, nearer occluder k) with overlapping boxes, in (i, j, k) order */
    Py_ssize_t R = 0, cap = 0;
    for (Py_ssize_t i = 0; i < n; i++)
        for (Py_ssize_t j = 0; j < m; j++) {
            const Py_ssize_t ij = i * m + j;
            if (!vis[ij]) continue;
            for (Py_ssize_t k = 0; k < m; k++) {
                const Py_ssize_t ik = i * m + k;
                if (!vis[ik] || oc[k * NO + O_OCCLUDER] == 0.0 || !(dist[ik] < dist[ij])) continue;
                const double lou = np_max(cb[ij], cb[ik]), lov = np_max(cb[2 * nm + ij], cb[2 * nm + ik]);
                const double hiu = np_min(cb[nm + ij], cb[nm + ik]), hiv = np_min(cb[3 * nm + ij], cb[3 * nm + ik]);
                if (!(hiu > lou && hiv > lov)) continue;
                if (R == cap) {
                    cap = cap ? 2 * cap : 64;
                    Py_ssize_t *nt = realloc(tri_t, sizeof(Py_ssize_t) * cap);
                    if (!nt) goto nomem;
                    tri_t = nt;
                    double *nl = realloc(tri_lo, sizeof(double) * 4 * cap);
                    if (!nl) goto nomem;
                    tri_lo = nl;
                }
                tri_t[R] = ij;
                tri_lo[4 * R] = lou;
                tri_lo[4 * R + 1] = lov;
                tri_lo[4 * R + 2] = hiu;
                tri_lo[4 * R + 3] = hiv;
                R++;
            }
        }
    if (R) { /* CameraRig._occlude: all targets on one grid padded to the largest rectangle count */
        Py_ssize_t maxpos = 0, Q = 0;
        for (Py_ssize_t r = 0, s = 0; r < R; r++) {
            if (r == 0 || tri_t[r] != tri_t[r - 1]) {
                s = r;
                Q++;
            }
            if (r - s > maxpos) maxpos = r - s;
        }
        const Py_ssize_t K = 2 * maxpos + 4, K1 = K - 1;
        E = malloc(sizeof(double) * 2 * K);
        grid = malloc(sizeof(double) * (K1 * K1 + 7 * K1) + K1 * K1);
        if (!E || !grid) goto nomem;
        double *cell = grid, *fu = grid + K1 * K1, *fv = fu + K1, *w0 = fv + K1, *w1 = w0 + K1;
        double *mid0 = w1 + K1, *mid1 = mid0 + K1, *tmp = mid1 + K1;
        uint8_t *cov = (uint8_t *)(tmp + K1);
        for (Py_ssize_t r0 = 0; r0 < R;) {
            Py_ssize_t r1 = r0 + 1;
            while (r1 < R && tri_t[r1] == tri_t[r0]) r1++;
            const Py_ssize_t t = tri_t[r0];
            double *Eu = E, *Ev = E + K;
            for (Py_ssize_t c = 0; c < K; c++) {
                Eu[c] = cb[nm + t];
                Ev[c] = cb[3 * nm + t];
            }
            Eu[0] = cb[t];
            Ev[0] = cb[2 * nm + t];
            for (Py_ssize_t r = r0; r < r1; r++) {
                const Py_ssize_t c1 = 1 + 2 * (r - r0);
                Eu[c1] = tri_lo[4 * r];
                Ev[c1] = tri_lo[4 * r + 1];
                Eu[c1 + 1] = tri_lo[4 * r + 2];
                Ev[c1 + 1] = tri_lo[4 * r + 3];
            }
            qsort(Eu, K, sizeof(double), cmp_double);
            qsort(Ev, K, sizeof(double), cmp_double);
            for (Py_ssize_t c = 0; c < K1; c++) {
                w0[c] = Eu[c + 1] - Eu[c];
                w1[c] = Ev[c + 1] - Ev[c];
                mid0[c] = Eu[c + 1] + Eu[c];
                mid0[c] *= 0.5;
                mid1[c] = Ev[c + 1] + Ev[c];
                mid1[c] *= 0.5;
            }
            memset(cov, 0, K1 * K1);
            for (Py_ssize_t r = r0; r < r1; r++) {
                const double *lh = tri_lo + 4 * r;
                for (Py_ssize_t a = 0; a < K1; a++) {
                    if (!(mid0[a] > lh[0] && mid0[a] < lh[2])) continue;
                    for (Py_ssize_t c = 0; c < K1; c++)
                        if (mid1[c] > lh[1] && mid1[c] < lh[3]) cov[a * K1 + c] = 1;
                }
            }
            for (Py_ssize_t a = 0; a < K1; a++)
                for (Py_ssize_t c = 0; c < K1; c++) cell[a * K1 + c] = cov[a * K1 + c] ? 0.0 : w0[a] * w1[c];
            for (Py_ssize_t a = 0; a < K1; a++) fu[a] = pairwise_sum(cell + a * K1, K1, 1);
            for (Py_ssize_t c = 0; c < K1; c++) fv[c] = cell[c];
            for (Py_ssize_t a = 1; a < K1; a++)
                for (Py_ssize_t c = 0; c < K1; c++) fv[c] += cell[a * K1 + c];
            const double free_ = pairwise_sum(fu, K1, 1);
            area[t] = free_;
            if (free_ > 0.0) {
                const double safe = free_ + 0.0;
                for (Py_ssize_t a = 0; a < K1; a++) tmp[a] = fu[a] * mid0[a];
                cu[t] = pairwise_sum(tmp, K1, 1) / safe;
                for (Py_ssize_t c = 0; c < K1; c++) tmp[c] = fv[c] * mid1[c];
                cv[t] = pairwise_sum(tmp, K1, 1) / safe;
            }
            clipped[t] = 1;
            r0 = r1;
        }
    }

    /* ---- detection and gather (flat order) */
    Py_ssize_t cnt = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        const double *v = vc + i * NV;
        for (Py_ssize_t j = 0; j < m; j++) {
            const Py_ssize_t ij = i * m + j;
            double a = area[ij];
            if (j == 0) a *= M_PI / 4.0;
            if (!vis[ij] || !(a >= v[V_MIN_AREA_Q])) continue;
            out_f[cnt] = ij;
            out_u[cnt] = 0.5 - v[V_KU] * cu[ij];
            out_v[cnt] = 0.5 - v[V_KV] * cv[ij];
            out_a[cnt] = v[V_KUV] * a;
            out_d[cnt] = dist[ij];
            out_clip[cnt] = clipped[ij];
            cnt++;
        }
    }
    result = PyLong_FromSsize_t(cnt);
    goto done;
nomem:
    PyErr_NoMemory();
done:
    free(ox);
    free(cb);
    free(dist);
    free(cu);
    free(cv);
    free(area);
    free(vis);
    free(clipped);
    free(tri_t);
    free(tri_lo);
    free(E);
    free(grid);
    release(b, 12);
    return result;
}

typedef struct {
    int64_t f;
    int64_t key_i, key_kind;
    double d;
    Py_ssize_t row;
} SortKey;

static int cmp_key(const void *x, const void *y)
{
    const SortKey *a = x, *b = y;
    if (a->key_i != b->key_i) return a->key_i < b->key_i ? -1 : 1;
    if (a->key_kind != b->key_kind) return a->key_kind < b->key_kind ? -1 : 1;
    if (a->d < b->d) return -1;
    if (a->d > b->d) return 1;
    return (a->f > b->f) - (a->f < b->f);
}

/*
 * finish(cnt, m, n, vc, kind_tab, z, keep, area_noise_frac, f, u, v, a, d, clip, order_out, starts_out) -> kept
 *
 * z (3, cnt) standard normals or None (no noise), keep (cnt,) uint8 or None;
 * applies the noise of CameraRig.frame in place on the first cnt detections,
 * drops the missed ones, and writes in order_out the rows sorted by (viewer,
 * kind, distance, object), in starts_out (N + 1) each viewer's first row; u,
 * v and a are clamped to [0, 1] as the Frame holds them.
 */
static PyObject *finish(PyObject *self, PyObject *args)
{
    Py_ssize_t cnt, m, n;
    double frac;
    PyObject *o_vc, *o_kind, *o_z, *o_keep, *o_f, *o_u, *o_v, *o_a, *o_d, *o_clip, *o_order, *o_starts;
    if (!PyArg_ParseTuple(args, "nnnOOOOdOOOOOOOO", &cnt, &m, &n, &o_vc, &o_kind, &o_z, &o_keep, &frac, &o_f, &o_u, &o_v,
                          &o_a, &o_d, &o_clip, &o_order, &o_starts))
        return NULL;
    Buf b[12];
    memset(b, 0, sizeof b);
    const Py_ssize_t D = (Py_ssize_t)sizeof(double);
    if (take(o_vc, &b[0], 0, 'd', n * NV * D, "vc") || take(o_kind, &b[1], 0, 'q', n * m * 8, "kind_tab") ||
        (o_z != Py_None && take(o_z, &b[2], 0, 'd', 3 * cnt * D, "z")) ||
        (o_keep != Py_None && take(o_keep, &b[3], 0, 'B', cnt, "keep")) || take(o_f, &b[4], 1, 'q', cnt * 8, "f") ||
        take(o_u, &b[5], 1, 'd', cnt * D, "u") || take(o_v, &b[6], 1, 'd', cnt * D, "v") || take(o_a, &b[7], 1, 'd', cnt * D, "a") ||
        take(o_d, &b[8], 1, 'd', cnt * D, "d") || take(o_clip, &b[9], 1, 'B', cnt, "clip") ||
        take(o_order, &b[10], 1, 'q', cnt * 8, "order") || take(o_starts, &b[11], 1, 'q', (n + 1) * 8, "starts")) {
        release(b, 12);
        return NULL;
    }
    const double *vc = b[0].b.buf, *z = o_z != Py_None ? b[2].b.buf : NULL;
    const int64_t *kind_tab = b[1].b.buf;
    const uint8_t *keep = o_keep != Py_None ? b[3].b.buf : NULL;
    int64_t *f = b[4].b.buf, *order = b[10].b.buf, *starts = b[11].b.buf;
    double *u = b[5].b.buf, *v = b[6].b.buf, *a = b[7].b.buf, *d = b[8].b.buf;
    SortKey *keys = malloc(sizeof(SortKey) * (cnt > 0 ? cnt : 1));
    if (!keys) {
        release(b, 12);
        return PyErr_NoMemory();
    }
    Py_ssize_t kept = 0;
    for (Py_ssize_t r = 0; r < cnt; r++) {
        const Py_ssize_t i = f[r] / m;
        if (z != NULL) {
            const double *vi = vc + i * NV;
            u[r] = u[r] + vi[V_NOISE_U] * z[r];
            v[r] = v[r] + vi[V_NOISE_V] * z[cnt + r];
            a[r] = a[r] * np_max(0.0, 1.0 + frac * z[2 * cnt + r]);
        }
        if (keep != NULL && !keep[r]) continue;
        keys[kept].f = f[r];
        keys[kept].key_i = i;
        keys[kept].key_kind = kind_tab[f[r]];
        keys[kept].d = d[r];
        keys[kept].row = r;
        kept++;
    }
    qsort(keys, kept, sizeof(SortKey), cmp_key);
    Py_ssize_t s = 0;
    for (Py_ssize_t i = 0; i <= n; i++) {
        while (s < kept && keys[s].key_i < i) s++;
        starts[i] = s;
    }
    for (Py_ssize_t r = 0; r < kept; r++) order[r] = keys[r].row;
    for (Py_ssize_t r = 0; r < cnt; r++) {
        u[r] = np_min(np_max(u[r], 0.0), 1.0);
        v[r] = np_min(np_max(v[r], 0.0), 1.0);
        a[r] = np_min(a[r], 1.0);
    }
    free(keys);
    release(b, 12);
    return PyLong_FromSsize_t(kept);
}

static PyMethodDef methods[] = {
    {"detect", detect, METH_VARARGS, "The frame's detections before noise (see the source's header)."},
    {"finish", finish, METH_VARARGS, "Noise, misses and the sort of a frame's detections (see the source's header)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_camera", "Compiled camera frame (field_server/camera.py).", -1, methods};

PyMODINIT_FUNC PyInit__camera(void) { return PyModule_Create(&module); }
