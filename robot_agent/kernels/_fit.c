/*
 * The robot fit of robot_agent/vision.py (robot_from_image), compiled: the
 * same arithmetic, operation by operation, so that every fit is
 * bit-identical to the numpy reference (vision._fit_grid_numpy and
 * vision._fit_robot_numpy, which stay the readable formulas).
 *
 * What "the same" takes: no floating-point contraction (setup.py compiles
 * with -ffp-contract=off), every expression in numpy's order of evaluation,
 * and numpy's logarithm (it differs from the C library's in the last bit for
 * some arguments): the kernel fills a numpy array with the arguments and calls
 * the ufunc it is given (numpy.log) on it in place.  Cosines and sines come
 * from the caller (Python's math module, as in the reference).
 *
 *   grid(a, tab, H, h, w2, cn, sn, ku, kv, log)
 *       the blob-independent rows for one head nod, into the numpy table tab (NROW, G);
 *   fit(tab, u, v, log_a, clipped, sv, sa, side_eps, log, scratch, cost) -> (k, uc) or None
 *       the best candidate of the three hypotheses for one blob (scratch and
 *       cost: numpy work arrays of 2 G doubles, scratch's first half the log's).
 *
 * Plain C and the buffer protocol: no numpy headers are needed to build it.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

/* rows of the grid table */
enum { ROW_OK, ROW_VIS_H, ROW_XM, ROW_HW, ROW_MID_V, ROW_OK_WIDE, ROW_OK_INSIDE, ROW_LOG_VIS0, NROW };

static inline double np_max(double a, double b) { return (a >= b || a != a) ? a : b; }
static inline double np_min(double a, double b) { return (a <= b || a != a) ? a : b; }

/* A C-contiguous buffer of float64 (``writable`` or not) of ``o``, else a ValueError naming it. */
static int take_doubles(PyObject *o, Py_buffer *b, int writable, const char *name)
{
    if (PyObject_GetBuffer(o, b, (writable ? PyBUF_WRITABLE : 0) | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return -1;
    const char *f = b->format ? b->format : "B";
    if (*f == '<' || *f == '=' || *f == '@') f++;
    if (!(f[0] == 'd' && f[1] == 0)) {
        PyErr_Format(PyExc_ValueError, "_fit: buffer %s has elements of format '%s', needs float64", name, b->format);
        PyBuffer_Release(b);
        return -1;
    }
    return 0;
}

/* log(x) in place on the numpy array ``arr``, by numpy's own ufunc ``log``. */
static int np_log_inplace(PyObject *log, PyObject *arr)
{
    PyObject *r = PyObject_CallFunctionObjArgs(log, arr, arr, NULL);
    if (r == NULL) return -1;
    Py_DECREF(r);
    return 0;
}

static PyObject *grid(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *o_a, *o_tab, *log;
    double H, h, w2, cn, sn, ku, kv;
    if (!PyArg_ParseTuple(args, "OOdddddddO", &o_a, &o_tab, &H, &h, &w2, &cn, &sn, &ku, &kv, &log)) return NULL;
    Py_buffer ba, bt;
    if (take_doubles(o_a, &ba, 0, "a") < 0) return NULL;
    if (take_doubles(o_tab, &bt, 1, "tab") < 0) {
        PyBuffer_Release(&ba);
        return NULL;
    }
    const Py_ssize_t G = ba.len / (Py_ssize_t)sizeof(double);
    if (bt.len < NROW * G * (Py_ssize_t)sizeof(double)) {
        PyBuffer_Release(&ba);
        PyBuffer_Release(&bt);
        return PyErr_Format(PyExc_ValueError, "_fit.grid: buffer tab has %zd bytes, needs %zd", bt.len,
                            NROW * G * (Py_ssize_t)sizeof(double));
    }
    const double *a = ba.buf;
    double *t = bt.buf;
    const double kw = ku * w2;
    for (Py_ssize_t g = 0; g < G; g++) {
        const double acn = a[g] * cn, asn = a[g] * sn;
        double X0 = acn - (-H) * sn, Z0 = asn + (-H) * cn;
        double X1 = acn - (h - H) * sn, Z1 = asn + (h - H) * cn;
        int ok = np_min(X0, X1) > 1e-3;
        X0 = np_max(X0, 1e-3);
        X1 = np_max(X1, 1e-3);
        const double vb = 0.5 - kv * Z0 / X0, vt = 0.5 - kv * Z1 / X1;
        const double v0 = np_min(vb, vt), v1 = np_max(vb, vt);
        const double cv0 = np_max(v0, 0.0), cv1 = np_min(v1, 1.0);
        const double vis_h = cv1 - cv0;
        ok = ok && vis_h > 0.0;
        const double xm = 0.5 * (X0 + X1);
        const double hw = kw / xm;
        const double width = 2.0 * hw;
        const int inside_v = v0 >= 0.0 && v1 <= 1.0;
        t[ROW_OK * G + g] = ok;
        t[ROW_VIS_H * G + g] = vis_h;
        t[ROW_XM * G + g] = xm;
        t[ROW_HW * G + g] = hw;
        t[ROW_MID_V * G + g] = 0.5 * (cv0 + cv1);
        t[ROW_OK_WIDE * G + g] = ok && width > 1.0;
        t[ROW_OK_INSIDE * G + g] = ok && inside_v;
        t[ROW_LOG_VIS0 * G + g] = np_max(np_min(width, 1.0) * vis_h, 1e-12); /* log taken below */
    }
    PyBuffer_Release(&ba);
    PyBuffer_Release(&bt);
    /* numpy's log over the last row, in place: the row of the caller's numpy table */
    PyObject *rowv = PySequence_GetItem(o_tab, ROW_LOG_VIS0);
    if (rowv == NULL) return NULL;
    int bad = np_log_inplace(log, rowv);
    Py_DECREF(rowv);
    if (bad) return NULL;
    Py_RETURN_NONE;
}

/* numpy's argmin: the first minimum, or the first NaN */
static Py_ssize_t np_argmin(const double *c, Py_ssize_t n)
{
    Py_ssize_t k = 0;
    if (c[0] != c[0]) return 0;
    for (Py_ssize_t g = 1; g < n; g++) {
        if (c[g] != c[g]) return g;
        if (c[g] < c[k]) k = g;
    }
    return k;
}

static PyObject *fit(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *o_tab, *log, *o_scratch, *o_cost;
    double u, v, log_a, sv, sa, side_eps;
    int clipped;
    if (!PyArg_ParseTuple(args, "OdddpdddOOO", &o_tab, &u, &v, &log_a, &clipped, &sv, &sa, &side_eps, &log, &o_scratch,
                          &o_cost))
        return NULL;
    Py_buffer bt, bs, bc;
    if (take_doubles(o_tab, &bt, 0, "tab") < 0) return NULL;
    const Py_ssize_t G = bt.len / (Py_ssize_t)sizeof(double) / NROW;
    if (take_doubles(o_scratch, &bs, 1, "scratch") < 0) {
        PyBuffer_Release(&bt);
        return NULL;
    }
    if (take_doubles(o_cost, &bc, 1, "cost") < 0) {
        PyBuffer_Release(&bt);
        PyBuffer_Release(&bs);
        return NULL;
    }
    PyObject *result = NULL;
    if (G < 1 || bs.len < 2 * G * (Py_ssize_t)sizeof(double) || bc.len < 2 * G * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "_fit.fit: grid of %zd candidates, scratch %zd and cost %zd bytes (need 2 x %zd doubles)",
                     G, bs.len, bc.len, G);
        goto done;
    }
    const double *t = bt.buf;
    const double *ok = t + ROW_OK * G, *vis_h = t + ROW_VIS_H * G, *hw = t + ROW_HW * G, *mid_v = t + ROW_MID_V * G;
    const double *ok_wide = t + ROW_OK_WIDE * G, *ok_inside = t + ROW_OK_INSIDE * G, *log_vis0 = t + ROW_LOG_VIS0 * G;
    double *arg = bs.buf, *ucs = (double *)bs.buf + G; /* scratch: log arguments, then the hypothesis' columns */
    double *cost = bc.buf, *row = (double *)bc.buf + G;
    for (Py_ssize_t g = 0; g < G; g++) {
        const double q = (mid_v[g] - v) / sv;
        row[g] = q * q;
    }
    double best = INFINITY, best_uc = 0.0;
    Py_ssize_t best_k = 0;
    for (int hyp = 0; hyp < 3; hyp++) {
        double uc_scalar = u;
        if (hyp == 0) {
            const double m = (1.0 - u < u) ? 1.0 - u : u; /* Python's min(u, 1.0 - u) */
            for (Py_ssize_t g = 0; g < G; g++) {
                const int inside = hw[g] <= m;
                const int good = clipped ? ((inside && ok[g] != 0.0) || ok_wide[g] != 0.0) : (inside && ok_inside[g] != 0.0);
                const double d = (log_vis0[g] - log_a) / sa;
                const double c = row[g] + d * d;
                cost[g] = good ? c : INFINITY;
            }
        } else if (!clipped) {
            break;
        } else if ((hyp == 1 && u < 0.5 - side_eps) || (hyp == 2 && u > 0.5 + side_eps)) {
            continue;
        } else {
            const double base = hyp == 1 ? 2.0 * u - 1.0 : 2.0 * u;
            for (Py_ssize_t g = 0; g < G; g++) {
                const double uc = hyp == 1 ? base + hw[g] : base - hw[g];
                const double vis_w = hyp == 1 ? 1.0 - uc + hw[g] : uc + hw[g];
                ucs[g] = uc;
                arg[g] = np_max(vis_w * vis_h[g], 1e-12);
            }
            /* numpy's log of the arguments, in place: the scratch's first half is a numpy array view */
            PyObject *view = PySequence_GetSlice(o_scratch, 0, G);
            if (view == NULL) goto done;
            int bad = np_log_inplace(log, view);
            Py_DECREF(view);
            if (bad) goto done;
            for (Py_ssize_t g = 0; g < G; g++) {
                const double uc = ucs[g];
                const int good = hyp == 1 ? (uc + hw[g] > 1.0 && uc >= hw[g] && ok[g] != 0.0)
                                          : (uc < hw[g] && uc + hw[g] <= 1.0 && ok[g] != 0.0);
                const double d = (arg[g] - log_a) / sa;
                const double c = row[g] + d * d;
                cost[g] = good ? c : INFINITY;
            }
        }
        const Py_ssize_t k = np_argmin(cost, G);
        if (cost[k] < best) {
            best = cost[k];
            best_k = k;
            best_uc = hyp == 0 ? uc_scalar : ucs[k];
        }
    }
    if (!isfinite(best)) {
        Py_INCREF(Py_None);
        result = Py_None;
    } else {
        result = Py_BuildValue("(nd)", best_k, best_uc);
    }
done:
    PyBuffer_Release(&bt);
    PyBuffer_Release(&bs);
    PyBuffer_Release(&bc);
    return result;
}

static PyMethodDef methods[] = {
    {"grid", grid, METH_VARARGS, "The robot fit's rows for one head nod (see the source's header)."},
    {"fit", fit, METH_VARARGS, "The robot fit of one blob (see the source's header)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_fit", "Compiled robot fit (robot_agent/vision.py).", -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__fit(void) { return PyModule_Create(&module); }
