/* slosh_pin._kernels: the per-stage SO(3) arithmetic of the few-joint hot path, in C.

   The same formulas, in the same order of operations, as slosh_pin.so3.quaternion_log3,
   slosh_pin.so3.jr_inv_apply3 and slosh_pin.pivot.joint_torque3, and the same errors where a
   diverged state makes Python raise (tests/test_kernels.py checks them bit for bit against it).
   Python's per-float overhead (about 8 us per Dynamics.acceleration call on a two-joint stack,
   against 3 us for pin.aba) is what this removes; Pinocchio's own work stays in Pinocchio.

   Optional: setup.py builds it when a C compiler is there; without one slosh_pin runs the Python
   path (slosh_pin.kernels.COMPILED says which).
*/
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

/* Python's float semantics where a diverged state reaches them: x / 0 raises ZeroDivisionError and
   math.cos / math.sin of an infinity raise ValueError ("math domain error"), where C would return
   inf or NaN; the kernels raise the same (and return -1), so a failing run reports what the Python
   path reports. */
static int zero_division(void)
{
    PyErr_SetString(PyExc_ZeroDivisionError, "float division by zero");
    return -1;
}

static int quaternion_log3(double x, double y, double z, double w, double *t)
{
    double n = sqrt(x * x + y * y + z * z + w * w);
    if (w < 0) n = -n;
    if (n == 0.0) return zero_division();
    x /= n; y /= n; z /= n; w /= n;
    double s = sqrt(x * x + y * y + z * z), f;
    if (s < 1e-8) {
        if (w == 0.0) return zero_division();
        f = 2.0 / w;
    } else {
        f = 2.0 * atan2(s, w) / s;
    }
    t[0] = f * x; t[1] = f * y; t[2] = f * z;
    return 0;
}

static int jr_inv_apply3(const double *t, double y0, double y1, double y2, double half, double *out)
{
    double t0 = t[0], t1 = t[1], t2 = t[2];
    double tt = t0 * t0 + t1 * t1 + t2 * t2, c;
    if (tt < 1e-8) {
        c = 1.0 / 12.0 + tt / 720.0;
    } else {
        double a = sqrt(tt);
        if (isinf(a)) {
            PyErr_SetString(PyExc_ValueError, "math domain error");
            return -1;
        }
        double d = 2.0 * a * sin(a);
        if (d == 0.0) return zero_division();
        c = 1.0 / tt - (1.0 + cos(a)) / d;
    }
    double x0 = t1 * y2 - t2 * y1, x1 = t2 * y0 - t0 * y2, x2 = t0 * y1 - t1 * y0;
    double z0 = t1 * x2 - t2 * x1, z1 = t2 * x0 - t0 * x2, z2 = t0 * x1 - t1 * x0;
    out[0] = y0 + half * x0 + c * z0;
    out[1] = y1 + half * x1 + c * z1;
    out[2] = y2 + half * x2 + c * z2;
    return 0;
}

static int get(PyObject *obj, Py_buffer *view, int writable, const char *name)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0)) < 0)
        return -1;
    if (view->itemsize != 8 || view->format == NULL || strcmp(view->format, "d") != 0) {
        PyBuffer_Release(view);
        PyErr_Format(PyExc_TypeError, "%s: a contiguous float64 array is needed", name);
        return -1;
    }
    return 0;
}

/* pivot_torque(q, v, table, out): for each row (iq, iv, kx, ky, kz, cx, cy, cz, sprung) of table,
   out[iv:iv+3] = -Jr^-T(theta) K theta - C omega (sprung) or -C omega (a slug), theta the rotation
   vector of q[iq:iq+4] (x, y, z, w), omega = v[iv:iv+3]. */
static PyObject *pivot_torque(PyObject *self, PyObject *args)
{
    PyObject *oq, *ov, *ot, *oo;
    if (!PyArg_ParseTuple(args, "OOOO", &oq, &ov, &ot, &oo)) return NULL;
    Py_buffer bq, bv, bt, bo;
    if (get(oq, &bq, 0, "q") < 0) return NULL;
    if (get(ov, &bv, 0, "v") < 0) { PyBuffer_Release(&bq); return NULL; }
    if (get(ot, &bt, 0, "table") < 0) { PyBuffer_Release(&bq); PyBuffer_Release(&bv); return NULL; }
    if (get(oo, &bo, 1, "out") < 0) {
        PyBuffer_Release(&bq); PyBuffer_Release(&bv); PyBuffer_Release(&bt); return NULL;
    }
    const double *q = bq.buf, *v = bv.buf, *tab = bt.buf;
    double *out = bo.buf;
    Py_ssize_t nq = bq.len / 8, nv = bv.len / 8, no = bo.len / 8, rows = bt.len / (8 * 9);
    int bad = (bt.len % (8 * 9)) != 0 || no != nv, failed = 0;
    for (Py_ssize_t r = 0; r < rows && !bad && !failed; r++) {
        const double *row = tab + 9 * r;
        Py_ssize_t iq = (Py_ssize_t)row[0], iv = (Py_ssize_t)row[1];
        if (iq < 0 || iq + 4 > nq || iv < 0 || iv + 3 > nv) { bad = 1; break; }
        const double *w = v + iv;
        if (row[8] != 0.0) {
            double t[3], s[3];
            if (quaternion_log3(q[iq], q[iq + 1], q[iq + 2], q[iq + 3], t) < 0
                || jr_inv_apply3(t, row[2] * t[0], row[3] * t[1], row[4] * t[2], -0.5, s) < 0) {
                failed = 1;
                break;
            }
            out[iv] = -s[0] - row[5] * w[0];
            out[iv + 1] = -s[1] - row[6] * w[1];
            out[iv + 2] = -s[2] - row[7] * w[2];
        } else {
            out[iv] = -row[5] * w[0];
            out[iv + 1] = -row[6] * w[1];
            out[iv + 2] = -row[7] * w[2];
        }
    }
    PyBuffer_Release(&bq); PyBuffer_Release(&bv); PyBuffer_Release(&bt); PyBuffer_Release(&bo);
    if (failed) return NULL;
    if (bad) {
        PyErr_SetString(PyExc_ValueError, "pivot_torque: table rows (iq, iv, k[3], c[3], sprung) out of range");
        return NULL;
    }
    Py_RETURN_NONE;
}

/* jr_inv_rows(u, v, out): out[3i:3i+3] = Jr(u_i)^-1 v_i for every 3-row i (the joints' Lie chart). */
static PyObject *jr_inv_rows(PyObject *self, PyObject *args)
{
    PyObject *ou, *ov, *oo;
    if (!PyArg_ParseTuple(args, "OOO", &ou, &ov, &oo)) return NULL;
    Py_buffer bu, bv, bo;
    if (get(ou, &bu, 0, "u") < 0) return NULL;
    if (get(ov, &bv, 0, "v") < 0) { PyBuffer_Release(&bu); return NULL; }
    if (get(oo, &bo, 1, "out") < 0) { PyBuffer_Release(&bu); PyBuffer_Release(&bv); return NULL; }
    int bad = bu.len != bv.len || bu.len != bo.len || (bu.len % 24) != 0, failed = 0;
    if (!bad) {
        const double *u = bu.buf, *v = bv.buf;
        double *out = bo.buf;
        for (Py_ssize_t i = 0; i < bu.len / 8 && !failed; i += 3)
            failed = jr_inv_apply3(u + i, v[i], v[i + 1], v[i + 2], 0.5, out + i) < 0;
    }
    PyBuffer_Release(&bu); PyBuffer_Release(&bv); PyBuffer_Release(&bo);
    if (failed) return NULL;
    if (bad) {
        PyErr_SetString(PyExc_ValueError, "jr_inv_rows: u, v, out must be equal lengths, a multiple of 3");
        return NULL;
    }
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"pivot_torque", pivot_torque, METH_VARARGS, "pivot_torque(q, v, table, out): joints' spring and damper torques into out."},
    {"jr_inv_rows", jr_inv_rows, METH_VARARGS, "jr_inv_rows(u, v, out): Jr(u_i)^-1 v_i for each 3-row."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels", NULL, -1, methods};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
