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

/* one row (iq, iv, kx, ky, kz, cx, cy, cz, sprung) of pivot_torque's table into out; -1 with Python's
   error set */
static int torque_row(const double *q, const double *v, const double *row, double *out)
{
    Py_ssize_t iq = (Py_ssize_t)row[0], iv = (Py_ssize_t)row[1];
    const double *w = v + iv;
    if (row[8] != 0.0) {
        double t[3], s[3];
        if (quaternion_log3(q[iq], q[iq + 1], q[iq + 2], q[iq + 3], t) < 0
            || jr_inv_apply3(t, row[2] * t[0], row[3] * t[1], row[4] * t[2], -0.5, s) < 0)
            return -1;
        out[iv] = -s[0] - row[5] * w[0];
        out[iv + 1] = -s[1] - row[6] * w[1];
        out[iv + 2] = -s[2] - row[7] * w[2];
    } else {
        out[iv] = -row[5] * w[0];
        out[iv + 1] = -row[6] * w[1];
        out[iv + 2] = -row[7] * w[2];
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
        if (torque_row(q, v, row, out) < 0) { failed = 1; break; }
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


/* ---- etd4's stage: the remainder N(z) = F(z) - L z of slosh_pin.expint.ETD4 in one call ----

   What ETD4.remainder does in Python, with Pinocchio still doing Pinocchio's part: the chart
   q = q_eq (+) (0, u_j) is pin.integrate, the accelerations pin.aba, the base's SE(3) pieces
   pin.exp6, SE3.actInv and pin.Jlog6, all called through the Python objects handed to the
   constructor. What moves to C is the glue between them (about 3 us of numpy's per-call cost on
   18-vectors): v = z_v + v_eq, the chart step, the pivot torques and the joints' rows (the kernels
   above), the base row's 6 x 6 product and N = F - L z. The sums run in another order than BLAS's,
   so the result equals the Python path to rounding, not bit for bit (tests/test_kernels.py). */

static int get_strided(PyObject *obj, Py_buffer *view, int ndim, const char *name)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_STRIDES | PyBUF_FORMAT) < 0) return -1;
    if (view->itemsize != 8 || view->format == NULL || strcmp(view->format, "d") != 0 || view->ndim != ndim) {
        PyBuffer_Release(view);
        PyErr_Format(PyExc_TypeError, "%s: a float64 array of %d dimension(s) is needed", name, ndim);
        return -1;
    }
    return 0;
}

typedef struct {
    PyObject_HEAD
    /* Pinocchio's objects and callables, and the arrays this object writes (made by the caller) */
    PyObject *model, *data, *q_eq, *dq, *vbuf, *tau, *ub, *xi, *integrate, *aba, *exp6, *jlog6;
    PyObject *v_eq, *lin, *table, *name_actinv, *name_vector;
    Py_buffer b_dq, b_vbuf, b_tau, b_ub, b_veq, b_lin, b_table;
    int held;  /* how many of the buffers above are held (released in that order) */
    int busy;  /* inside into: its Pinocchio callbacks may run Python, which must not re-enter */
    Py_ssize_t nv, nq, n, rows;
    double *lin_t, *acc;  /* L transposed (column c of L at c n) and L z: the product as independent rows */
} Remainder;

static void remainder_release(Remainder *self)
{
    Py_buffer *views[] = {&self->b_dq, &self->b_vbuf, &self->b_tau, &self->b_ub, &self->b_veq, &self->b_lin,
                          &self->b_table};
    for (int i = 0; i < self->held; i++) PyBuffer_Release(views[i]);
    self->held = 0;
    PyMem_Free(self->lin_t);
    self->lin_t = self->acc = NULL;
}

static void remainder_dealloc(Remainder *self)
{
    remainder_release(self);
    Py_XDECREF(self->model); Py_XDECREF(self->data); Py_XDECREF(self->q_eq); Py_XDECREF(self->dq);
    Py_XDECREF(self->vbuf); Py_XDECREF(self->tau); Py_XDECREF(self->ub); Py_XDECREF(self->xi);
    Py_XDECREF(self->integrate); Py_XDECREF(self->aba); Py_XDECREF(self->exp6); Py_XDECREF(self->jlog6);
    Py_XDECREF(self->v_eq); Py_XDECREF(self->lin); Py_XDECREF(self->table);
    Py_XDECREF(self->name_actinv); Py_XDECREF(self->name_vector);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* Remainder(model, data, q_eq, v_eq, xi, lin, table, dq, vbuf, tau, ub, integrate, aba, exp6, Jlog6):
   v_eq (nv,), lin (n, n) with n = 2 nv, table as pivot_torque's; dq, vbuf, tau (nv,) and ub (6,) the
   scratch arrays it writes (dq's and tau's first six entries must be, and stay, zero); xi the
   steady-spin twist pin.Motion(v_eq[:6]). All contiguous float64, checked here. */
static int remainder_init(Remainder *self, PyObject *args, PyObject *kwds)
{
    PyObject *model, *data, *q_eq, *v_eq, *xi, *lin, *table, *dq, *vbuf, *tau, *ub, *integrate, *aba, *exp6, *jlog6;
    if (self->busy) {  /* a callback re-initialising the object under into would free what into reads */
        PyErr_SetString(PyExc_RuntimeError, "Remainder: __init__ inside its own into");
        return -1;
    }
    if (kwds != NULL && PyDict_GET_SIZE(kwds) != 0) {
        PyErr_SetString(PyExc_TypeError, "Remainder takes no keyword arguments");
        return -1;
    }
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOOOOOO", &model, &data, &q_eq, &v_eq, &xi, &lin, &table, &dq, &vbuf,
                          &tau, &ub, &integrate, &aba, &exp6, &jlog6))
        return -1;
    remainder_release(self);
    PyObject *objs[] = {dq, vbuf, tau, ub, v_eq, lin, table};
    Py_buffer *views[] = {&self->b_dq, &self->b_vbuf, &self->b_tau, &self->b_ub, &self->b_veq, &self->b_lin,
                          &self->b_table};
    const char *names[] = {"dq", "vbuf", "tau", "ub", "v_eq", "lin", "table"};
    for (int i = 0; i < 7; i++) {
        if (get(objs[i], views[i], i < 4, names[i]) < 0) { remainder_release(self); return -1; }
        self->held = i + 1;
    }
    Py_ssize_t nv = self->b_veq.len / 8;
    self->nv = nv;
    self->n = 2 * nv;
    self->rows = self->b_table.len / (8 * 9);
    Py_buffer bq;
    if (get(q_eq, &bq, 0, "q_eq") < 0) { remainder_release(self); return -1; }
    self->nq = bq.len / 8;
    PyBuffer_Release(&bq);
    int bad = nv < 6 || self->b_dq.len != 8 * nv || self->b_vbuf.len != 8 * nv || self->b_tau.len != 8 * nv
              || self->b_ub.len != 48 || self->b_lin.len != 8 * self->n * self->n
              || (self->b_table.len % (8 * 9)) != 0 || (nv - 6) % 3 != 0;
    for (int i = 0; i < 6 && !bad; i++)  /* the chart step and the torques leave the base's entries at zero */
        bad = ((double *)self->b_dq.buf)[i] != 0.0 || ((double *)self->b_tau.buf)[i] != 0.0;
    const double *tab = self->b_table.buf;
    for (Py_ssize_t r = 0; r < self->rows && !bad; r++) {
        Py_ssize_t iq = (Py_ssize_t)tab[9 * r], iv = (Py_ssize_t)tab[9 * r + 1];
        bad = iq < 0 || iq + 4 > self->nq || iv < 6 || iv + 3 > nv;
    }
    if (bad) {
        remainder_release(self);
        PyErr_SetString(PyExc_ValueError, "Remainder: the arrays' sizes do not fit one model (nv >= 6, n = 2 nv; dq, tau zero in 0..5)");
        return -1;
    }
    Py_ssize_t n = self->n;
    self->lin_t = PyMem_Malloc(sizeof(double) * (n * n + n));
    if (self->lin_t == NULL) { remainder_release(self); PyErr_NoMemory(); return -1; }
    self->acc = self->lin_t + n * n;
    const double *lin_rows = self->b_lin.buf;
    for (Py_ssize_t r = 0; r < n; r++)
        for (Py_ssize_t c = 0; c < n; c++) self->lin_t[c * n + r] = lin_rows[r * n + c];
    PyObject *keep[] = {model, data, q_eq, dq, vbuf, tau, ub, xi, integrate, aba, exp6, jlog6, v_eq, lin, table};
    PyObject **slots[] = {&self->model, &self->data, &self->q_eq, &self->dq, &self->vbuf, &self->tau, &self->ub,
                          &self->xi, &self->integrate, &self->aba, &self->exp6, &self->jlog6, &self->v_eq,
                          &self->lin, &self->table};
    for (int i = 0; i < 15; i++) { Py_INCREF(keep[i]); Py_XSETREF(*slots[i], keep[i]); }
    if (self->name_actinv == NULL) self->name_actinv = PyUnicode_InternFromString("actInv");
    if (self->name_vector == NULL) self->name_vector = PyUnicode_InternFromString("vector");
    return (self->name_actinv && self->name_vector) ? 0 : -1;
}

/* rem.into(z, out): out = F(z) - L z (n,) for the deviation z = (v - v_eq, u_j, u_b) (n,). */
static PyObject *remainder_into(Remainder *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "into(z, out) takes two arrays");
        return NULL;
    }
    if (self->held != 7) {
        PyErr_SetString(PyExc_ValueError, "Remainder was not initialised");
        return NULL;
    }
    if (self->busy) {  /* its scratch arrays are in use */
        PyErr_SetString(PyExc_RuntimeError, "Remainder.into called inside its own into");
        return NULL;
    }
    Py_buffer bz, bo;
    if (get(args[0], &bz, 0, "z") < 0) return NULL;
    if (get(args[1], &bo, 1, "out") < 0) { PyBuffer_Release(&bz); return NULL; }
    PyObject *q = NULL, *acc = NULL, *pose = NULL, *moved = NULL, *vec = NULL, *jac = NULL;
    PyObject *result = NULL;
    const Py_ssize_t nv = self->nv, n = self->n, nj = n - 6;
    self->busy = 1;
    if (bz.len != 8 * n || bo.len != 8 * n) {
        PyErr_SetString(PyExc_ValueError, "into: z and out must have 2 nv entries");
        goto done;
    }
    const double *z = bz.buf, *veq = self->b_veq.buf, *tab = self->b_table.buf;
    double *out = bo.buf, *v = self->b_vbuf.buf, *dq = self->b_dq.buf, *tau = self->b_tau.buf;
    for (Py_ssize_t i = 0; i < nv; i++) v[i] = z[i] + veq[i];
    for (Py_ssize_t i = 6; i < nv; i++) dq[i] = z[nv + i - 6];
    PyObject *a3[3] = {self->model, self->q_eq, self->dq};
    q = PyObject_Vectorcall(self->integrate, a3, 3, NULL);
    if (q == NULL) goto done;
    Py_buffer bq;
    if (get(q, &bq, 0, "integrate's q") < 0) goto done;
    int failed = bq.len != 8 * self->nq;
    if (failed) PyErr_SetString(PyExc_ValueError, "into: pin.integrate returned a q of another size");
    for (Py_ssize_t r = 0; r < self->rows && !failed; r++)
        failed = torque_row(bq.buf, v, tab + 9 * r, tau) < 0;
    PyBuffer_Release(&bq);
    if (failed) goto done;
    PyObject *a5[5] = {self->model, self->data, q, self->vbuf, self->tau};
    acc = PyObject_Vectorcall(self->aba, a5, 5, NULL);
    if (acc == NULL) goto done;
    Py_buffer ba;
    if (get_strided(acc, &ba, 1, "aba's result") < 0) goto done;
    if (ba.shape[0] != nv) {
        PyBuffer_Release(&ba);
        PyErr_SetString(PyExc_ValueError, "into: pin.aba returned another size");
        goto done;
    }
    for (Py_ssize_t i = 0; i < nv; i++) out[i] = *(const double *)((const char *)ba.buf + i * ba.strides[0]);
    PyBuffer_Release(&ba);
    for (Py_ssize_t i = nv; i < nj && !failed; i += 3)
        failed = jr_inv_apply3(dq + 6 + (i - nv), v[6 + i - nv], v[7 + i - nv], v[8 + i - nv], 0.5, out + i) < 0;
    if (failed) goto done;
    /* the base: Jr(u_b)^-1 (v_b - exp(u_b)^-1 xi), from Pinocchio's exp6, actInv and Jlog6 */
    double *ub = self->b_ub.buf, w[6];
    int still = 1;
    for (int i = 0; i < 6; i++) { ub[i] = z[nj + i]; still = still && ub[i] == 0.0; }
    if (still) {  /* a step's start (u_b = 0): exp6 = I, Jlog6 = I, actInv(xi) = xi exactly, so the same
                     bits for a finite v (an infinite one: inf here, NaN there; both NaN after - L z) */
        for (int i = 0; i < 6; i++) out[nj + i] = v[i] - veq[i];
        goto linear;
    }
    PyObject *a1[1] = {self->ub};
    pose = PyObject_Vectorcall(self->exp6, a1, 1, NULL);
    if (pose == NULL) goto done;
    PyObject *m2[2] = {pose, self->xi};
    moved = PyObject_VectorcallMethod(self->name_actinv, m2, 2 | PY_VECTORCALL_ARGUMENTS_OFFSET, NULL);
    if (moved == NULL) goto done;
    vec = PyObject_GetAttr(moved, self->name_vector);
    if (vec == NULL) goto done;
    PyObject *a1p[1] = {pose};
    jac = PyObject_Vectorcall(self->jlog6, a1p, 1, NULL);
    if (jac == NULL) goto done;
    Py_buffer bv, bj;
    if (get_strided(vec, &bv, 1, "actInv's vector") < 0) goto done;
    if (bv.shape[0] != 6) { PyBuffer_Release(&bv); PyErr_SetString(PyExc_ValueError, "into: a twist of 6"); goto done; }
    for (int i = 0; i < 6; i++) w[i] = v[i] - *(const double *)((const char *)bv.buf + i * bv.strides[0]);
    PyBuffer_Release(&bv);
    if (get_strided(jac, &bj, 2, "Jlog6") < 0) goto done;
    if (bj.shape[0] != 6 || bj.shape[1] != 6) {
        PyBuffer_Release(&bj); PyErr_SetString(PyExc_ValueError, "into: Jlog6 of 6 x 6"); goto done;
    }
    for (int r = 0; r < 6; r++) {
        double s = 0.0;
        for (int c = 0; c < 6; c++)
            s += *(const double *)((const char *)bj.buf + r * bj.strides[0] + c * bj.strides[1]) * w[c];
        out[nj + r] = s;
    }
    PyBuffer_Release(&bj);
linear:
    {  /* N = F - L z, as sum_c z_c L[:, c]: every row its own sum (a latency chain per row was 5x slower at n = 42) */
        double *sum = self->acc;
        const double *lt = self->lin_t;
        for (Py_ssize_t r = 0; r < n; r++) sum[r] = 0.0;
        for (Py_ssize_t c = 0; c < n; c++) {
            const double zc = z[c], *col = lt + c * n;
            for (Py_ssize_t r = 0; r < n; r++) sum[r] += col[r] * zc;
        }
        for (Py_ssize_t r = 0; r < n; r++) out[r] -= sum[r];
    }
    Py_INCREF(Py_None);
    result = Py_None;
done:
    self->busy = 0;
    Py_XDECREF(q); Py_XDECREF(acc); Py_XDECREF(pose); Py_XDECREF(moved); Py_XDECREF(vec); Py_XDECREF(jac);
    PyBuffer_Release(&bz); PyBuffer_Release(&bo);
    return result;
}

static PyMethodDef remainder_methods[] = {
    {"into", (PyCFunction)(void (*)(void))remainder_into, METH_FASTCALL,
     "into(z, out): out = F(z) - L z, etd4's remainder at the deviation z."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject RemainderType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "slosh_pin._kernels.Remainder",
    .tp_basicsize = sizeof(Remainder),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "etd4's remainder N(z) = F(z) - L z for one model and linearisation (slosh_pin.expint).",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)remainder_init,
    .tp_dealloc = (destructor)remainder_dealloc,
    .tp_methods = remainder_methods,
};

static PyMethodDef methods[] = {
    {"pivot_torque", pivot_torque, METH_VARARGS, "pivot_torque(q, v, table, out): joints' spring and damper torques into out."},
    {"jr_inv_rows", jr_inv_rows, METH_VARARGS, "jr_inv_rows(u, v, out): Jr(u_i)^-1 v_i for each 3-row."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels", NULL, -1, methods};

PyMODINIT_FUNC PyInit__kernels(void)
{
    if (PyType_Ready(&RemainderType) < 0) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    Py_INCREF(&RemainderType);
    if (PyModule_AddObject(m, "Remainder", (PyObject *)&RemainderType) < 0) {
        Py_DECREF(&RemainderType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
