"""Exponential integration about steady spin ("etd4"): a step size that no stiff pivot mode limits.

The state is written as a deviation z from the relative equilibrium (q_eq, v_eq) of steady spin:

    z = (v - v_eq, u_j, u_b)      joints  q_j = q_eq,j (+) u_j   (one chart about q_eq for the run)
                                  base    q_b(t) = q_b(t0) exp((t - t0) xi) exp(u_b)   (reset each step)

xi = v_eq[:6] is the steady-spin twist. With zero gravity the accelerations do not depend on the base
pose, so z' = F(z) is autonomous, and F(0) = 0: steady spin is a fixed point. Split F(z) = L z + N(z)
with L = dF/dz at z = 0 (the steady-spin linearisation, :func:`slosh_pin.linear.state_matrix`, plus the
base rows u_b' = v_b - v_eq,b - ad_xi u_b); N is the remainder, quadratic in z.

The step is ETDRK4 of Cox & Matthews (J. Comput. Phys. 176 (2002) 430-455) in the phi-function form of
Hochbruck & Ostermann ("Exponential integrators", Acta Numerica 19 (2010) 209-286, section 2.3): exact on
the linear part, so the stiff pivot modes (c / I up to 1e4 1/s) are integrated exactly, L-stably, at
any step; classical order 4 for fixed L (tests/test_integrator.py measures it). L only has to be near
dF/dz for the steps to be large: a wrong L still converges (tested), so as the step (or rtol) goes
to zero the simulation is an independent check of the linear time constant. At a finite rtol what a
wrong L costs is an integration error, and the energy fit measures that from the history
(slosh_pin.fit.integration_error, in the error bar): L perturbed entry by entry by 0.1% and 1% leaves
the default simulated tau within two standard errors of linear (tests/test_long_steps.py; an earlier
review moved a stiff stack's tau by 6% that way, before the check existed). With the true L the
spurious growth is < 0.05% of 1/tau (tests/test_stiff.py). Steps longer than a sample interval record
the samples inside them from :meth:`ETD4.dense`. Error estimate: the embedded order-2 weights
(phi1 - 2 phi2, phi2, phi2, 0) on the same stages (sum b = phi1, sum b c = phi2), so
err = h (phi2 - 4 phi3)(N_a + N_b - N_0 - N_c), O(h^3): the error of the lower-order solution, a
safe bound on the 4th-order one. (An order-3 companion with a fifth stage at the new point exists, but
near steady spin N is nearly linear there and it underestimated the error by 100x: measured.)

phi_k(hL) of the ladder's half sample interval come from one scaling and modified squaring
(:func:`phi_functions`), and every multiple of it (steps, half steps, sample offsets) from an addition rule
(:meth:`ETD4.psi_multiple`); the step controller (:mod:`slosh_pin.stepcontrol`) moves on a ladder of
sizes. The estimate is not monotonic in h at long steps (docs/performance.md): the ladder climbs from
below.
"""
from __future__ import annotations

import contextlib
import functools
import math

import numpy as np
import pinocchio as pin

from .integrate import LieChart
from .kernels import native
from .pivot import native_torque

#: phi-functions by scaling, a Taylor polynomial and modified squaring (Skaflestad & Wright, "The
#: scaling and modified squaring method for matrix functions related to the exponential", Appl.
#: Numer. Math. 59 (2009) 783-799): Z / 2^s has 1-norm <= SCALED_NORM, where a Taylor polynomial of
#: degree TAYLOR_TERMS leaves 2^29 / 29! ~ 6e-23; evaluated by Paterson-Stockmeyer in blocks of
#: TAYLOR_BLOCK powers.
SCALED_NORM = 2.0
TAYLOR_TERMS = 28
TAYLOR_BLOCK = 6
#: OpenBLAS runs a product on one thread up to about this size (measured: 64 x 64 one thread, 80 x 80
#: threaded); above it the phi-functions' products are run on one thread explicitly (_one_blas_thread).
BLAS_ONE_THREAD_UP_TO = 64


_BLAS = []  # the process's ThreadpoolController, made on first use (it inspects the loaded libraries: 2-3 ms)


def _one_blas_thread(n: int):
    """A context running BLAS on one thread for products of n x n matrices (a no-op at n <=
    BLAS_ONE_THREAD_UP_TO, which OpenBLAS keeps on one thread itself). On a loaded 2-core machine
    multithreaded OpenBLAS made the phi-functions' products 2-10x slower (an independent review
    measured 96-614 ms per run against 55 ms on one thread)."""
    if n <= BLAS_ONE_THREAD_UP_TO:
        return contextlib.nullcontext()
    if not _BLAS:
        from threadpoolctl import ThreadpoolController
        _BLAS.append(ThreadpoolController())
    return _BLAS[0].limit(limits=1, user_api="blas")


@functools.lru_cache(maxsize=None)
def _taylor(kmax: int) -> tuple[list[float], np.ndarray]:
    """(1/j! for j = 0 .. kmax + TAYLOR_TERMS, the Paterson-Stockmeyer blocks' coefficients
    1/(kmax + i + r)! as rows i / TAYLOR_BLOCK, columns r; 0 past TAYLOR_TERMS) of phi_functions."""
    inv = [1.0 / math.factorial(j) for j in range(kmax + TAYLOR_TERMS + 1)]
    coef = np.array([[inv[kmax + i + r] if i + r <= TAYLOR_TERMS else 0.0 for r in range(TAYLOR_BLOCK)]
                     for i in range(0, TAYLOR_TERMS + 1, TAYLOR_BLOCK)])
    coef.flags.writeable = False
    return inv, coef


@functools.lru_cache(maxsize=None)
def _doubling(kmax: int) -> tuple[np.ndarray, np.ndarray]:
    """(1/(k - j)! for j <= k, k, j = 1..kmax; 2^-k for k = 0..kmax as (kmax + 1, 1, 1)) of the doubling
    phi_k(2B) = 2^-k (phi_0(B) phi_k(B) + sum_{j=1..k} phi_j(B) / (k - j)!), read-only."""
    tri = np.array([[1.0 / math.factorial(k - j) if j <= k else 0.0 for j in range(1, kmax + 1)]
                    for k in range(1, kmax + 1)])
    halves = (0.5 ** np.arange(kmax + 1.0))[:, None, None]
    tri.flags.writeable = halves.flags.writeable = False
    return tri, halves


def phi_functions(z: np.ndarray, kmax: int) -> list[np.ndarray]:
    """[phi_0(Z), ..., phi_kmax(Z)] for a square matrix Z: phi_0 = exp, phi_{k+1}(Z) = Z^-1 (phi_k - 1/k!).

    B = Z / 2^s with ||B||_1 <= SCALED_NORM; phi_kmax(B) = sum_j B^j / (j + kmax)! (TAYLOR_TERMS
    terms), phi_k(B) = B phi_{k+1}(B) + I / k!; then s doublings
    phi_k(2B) = 2^-k (phi_0(B) phi_k(B) + sum_{j=1..k} phi_j(B) / (k - j)!). Only n x n products
    (tests/test_stiff.py: against SciPy's expm of the block matrix [[Z, I, 0..], [0, 0, I, ..], ..],
    whose first block row is [phi_0 .. phi_kmax], to 1e-12 on the stiff stacks)."""
    n = len(z)
    norm = float(np.abs(z).sum(axis=0).max())
    s = max(0, int(math.ceil(math.log2(norm / SCALED_NORM)))) if norm > SCALED_NORM else 0
    b = z / 2.0 ** s
    ident = np.eye(n)
    inv, coef = _taylor(kmax)
    with _one_blas_thread(n):
        powers = [ident, b]
        for _ in range(TAYLOR_BLOCK - 1):
            powers.append(powers[-1].dot(b))
        # the blocks sum_r c_(i+r) B^r of all i at once (one product of the coefficients with the stacked
        # powers: the per-call cost of numpy, not the arithmetic, is what these sizes pay)
        blocks = coef.dot(np.array(powers[:TAYLOR_BLOCK]).reshape(TAYLOR_BLOCK, -1)).reshape(-1, n, n)
        acc = blocks[-1]
        for block in reversed(blocks[:-1]):
            acc = acc.dot(powers[TAYLOR_BLOCK]) + block
        phis = [acc]
        for k in range(kmax - 1, -1, -1):
            phis.insert(0, b.dot(phis[0]) + inv[k] * ident)
        phis = np.array(phis)
        tri, halves = _doubling(kmax)
        for _ in range(s):  # the doubling of all k at once: phi_0 times the stack, plus the triangular sums
            doubled = np.matmul(phis[0], phis)
            doubled[1:] += tri.dot(phis[1:].reshape(kmax, -1)).reshape(kmax, n, n)
            doubled *= halves
            phis = doubled
    return list(phis)


def _scaled(phis: list[np.ndarray], t: float) -> np.ndarray:
    """psi_k = t^k phi_k stacked (k, n, n) from [phi_0, .., phi_k]."""
    return np.array(phis) * (float(t) ** np.arange(float(len(phis))))[:, None, None]


class _Coefficients:
    """The matrices of one ETDRK4 step of size h (computed once per size), from psi(h) and psi(h / 2),
    psi_k(t) = t^k phi_k(t L) stacked (4, n, n) (:meth:`ETD4.psi`)."""

    def __init__(self, psi_h: np.ndarray, psi_half: np.ndarray, h: float):
        n = psi_h.shape[1]
        self.e2, self.q = psi_half[0], psi_half[1]  # phi_0(hL/2), (h/2) phi_1(hL/2)
        # the third stage's e2 a + q (2 Nb - N0) as one product with (a, Nb, N0): exact scalings of q
        stage_c = self.stage_c = np.empty((n, 3 * n))
        stage_c[:, :n] = self.e2
        np.multiply(2.0, self.q, out=stage_c[:, n:2 * n])
        np.negative(self.q, out=stage_c[:, 2 * n:])
        # (err, z1) as one product with (z0, N0, Na, Nb, Nc): err = ferr (Na + Nb - N0 - Nc) and
        # z1 = p0 z0 + f1 N0 + f2 (Na + Nb) + f3 Nc, with (p_k = phi_k(hL) = psi_k / h^k)
        # ferr = h (p2 - 4 p3), f1 = h (p1 - 3 p2 + 4 p3), f2 = 2 h (p2 - 2 p3), f3 = h (4 p3 - p2):
        # the ten blocks as one product of scalars with the psi stack (where twenty numpy calls cost
        # ~70 us a size), laid out as the (2n, 5n) matrix
        a, b = 1.0 / h, 1.0 / (h * h)
        scalars = np.array((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -a, 4 * b, 0.0, 0.0, a, -4 * b, 0.0, 0.0, a, -4 * b,
                            0.0, 0.0, -a, 4 * b,  # the err rows: 0, -ferr, ferr, ferr, -ferr
                            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, -3 * a, 4 * b, 0.0, 0.0, 2 * a, -4 * b,
                            0.0, 0.0, 2 * a, -4 * b, 0.0, 0.0, -a, 4 * b)).reshape(10, 4)  # p0, f1, f2, f2, f3
        blocks = scalars.dot(psi_h.reshape(4, -1))  # (10, n n)
        self.final = blocks.reshape(2, 5, n, n).transpose(0, 2, 1, 3).reshape(2 * n, 5 * n)


def base_rows(xi: np.ndarray, n_v: int) -> np.ndarray:
    """The rows of L for u_b (6 x (n_v + 6)): d u_b' / d v_b = I, d u_b' / d u_b = -ad_xi."""
    rows = np.zeros((6, n_v + 6))
    rows[:, :6] = np.eye(6)
    rows[:, n_v:] = -pin.Motion(xi).action
    return rows


def deviation_matrix(a: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """L = dF/dz at steady spin from A of x = (v, u_j) (:func:`slosh_pin.linear.state_matrix`)."""
    n = len(a)
    out = np.zeros((n + 6, n + 6))
    out[:n, :n] = a
    out[n:, :] = base_rows(xi, n)
    return out


class ETD4:
    """ETDRK4 steps about the relative equilibrium (q_eq, v_eq) with linear part ``lin`` (the matrix L of
    the module doc; :func:`deviation_matrix`). accel(q, v) -> dv/dt. ``step(q, v, h, norm)`` returns
    (q, v, ratio) with ratio = norm(rows), rows = (z0, err, z1) stacked (3, n), err the embedded error
    estimate (units of z); the estimate is O(h^3) (the controller's exponent)."""

    order = 3

    def __init__(self, model: pin.Model, accel, q_eq: np.ndarray, v_eq: np.ndarray, lin: np.ndarray,
                 grid: float = 0.0, tables: dict | None = None, dynamics=None):
        self.model, self.accel = model, accel
        self.grid = float(grid)  # s: phi at multiples of it come from phi(grid) (psi_multiple)
        # the matrices made of phi(t L) alone, kept in ``tables`` when given (one dict per (L, grid):
        # slosh_pin.steady.SteadySpin.exponential_tables), so that later runs with the same L reuse them
        tables = {} if tables is None else tables
        self._psi: dict = tables.setdefault("psi_multiple", {})  # m -> psi_k(m grid), k = 0..3, stacked
        self.q_eq, self.v_eq = np.asarray(q_eq, float), np.asarray(v_eq, float)
        self.xi = self.v_eq[:6].copy()
        self.xi_motion = pin.Motion(self.xi)
        self.nv = model.nv
        self.lin = np.asarray(lin, float)
        if self.lin.shape != (2 * self.nv, 2 * self.nv):
            raise ValueError(f"L must be {2 * self.nv} x {2 * self.nv}, got {self.lin.shape}")
        self.chart = LieChart(model)
        self._joints = self.chart.joints_kernel()
        self._dq = np.zeros(self.nv)  # the joints' chart step from q_eq (its base entries stay zero)
        self._dq_joints = self._dq[6:]
        self._cache: dict[float, _Coefficients] = tables.setdefault("coefficients", {})
        self._phi: dict[float, np.ndarray] = tables.setdefault("psi", {})  # tau -> psi(tau)
        self._last = None  # (q, h, z0, N0, Na, Nb, Nc) of the last step, for dense output
        self._dense: dict[float, np.ndarray] = tables.setdefault("march", {})  # d -> the dense output's M(d)
        self._march = None
        self._drift: dict[float, np.ndarray] = {}  # h -> the steady-spin drift (h xi, 0) of state()
        # z = (v - v_eq, u_j, u_b) -> the tangent (u_b, u_j) of pin.integrate, as one gather
        n = 2 * self.nv
        self._tangent = np.r_[n - 6:n, self.nv:n - 6]
        # the stage: the C kernel (slosh_pin.kernels) when ``dynamics`` is what accel computes with the
        # C pivot torques, else the Python remainder
        self._stage = self._native_stage(dynamics) or self.remainder
        self._base = self.q_eq.copy()  # _start_pose's buffer
        self._blank = np.zeros(5 * n)  # step's stages: z0's u_b is zero (the chart is reset at every step)

    def _native_stage(self, dynamics):
        """``into(z, out)`` of the C Remainder for this step's model and L, or None where it does not
        apply: no ``dynamics`` (a ``slosh_pin.dynamics.Dynamics`` whose acceleration is ``accel``), or
        torques that :func:`slosh_pin.pivot.pivot_torque` would not compute in C (no compiled kernels,
        a joint whose spring law has no C form: :func:`slosh_pin.pivot.native_torque`); any number of
        joints."""
        if dynamics is None or self.accel != dynamics.acceleration or native_torque(dynamics.pivots) is None:
            return None
        nv = self.nv
        scratch = (np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(6))  # its dq, v, tau and u_b (it keeps them)
        return native.Remainder(self.model, dynamics.data, np.ascontiguousarray(self.q_eq, float),
                                np.ascontiguousarray(self.v_eq, float), self.xi_motion,
                                np.ascontiguousarray(self.lin, float), dynamics.pivots.table, *scratch,
                                pin.integrate, pin.aba, pin.exp6, pin.Jlog6).into

    def _multiple(self, tau: float) -> int:
        """m when tau is m >= 1 times ``grid`` to rounding, else 0."""
        m = round(tau / self.grid) if self.grid > 0 else 0
        return m if m >= 1 and abs(tau - m * self.grid) <= 1e-12 * tau else 0

    def psi(self, tau: float) -> np.ndarray:
        """psi_k(tau) = tau^k phi_k(tau L), k = 0..3, stacked (4, n, n), cached: what the step's and the dense
        output's matrices are made of. Steps and dense-output offsets are multiples m of ``grid`` (half
        the sample interval: the ladder's rungs, their half steps and the samples inside a step), so those
        come from one :func:`phi_functions` (of grid L) by :meth:`psi_multiple`; any other tau (a step
        below the sample interval) from its own."""
        p = self._phi.get(tau)
        if p is None:
            m = self._multiple(tau)
            p = self._phi[tau] = self.psi_multiple(m) if m else _scaled(phi_functions(tau * self.lin, 3), tau)
        return p

    def phi(self, tau: float) -> list[np.ndarray]:
        """[phi_0, .., phi_3](tau L) (from :meth:`psi`)."""
        return list(self.psi(tau) * (float(tau) ** -np.arange(4.0))[:, None, None])

    def psi_multiple(self, m: int) -> np.ndarray:
        """psi_k(m grid) = (m grid)^k phi_k(m grid L), k = 0..3, from phi(grid L) by the addition rule
        (split the integral psi_k(t) = int_0^t e^((t - s) L) s^(k-1) / (k-1)! ds at s = b):

            psi_k(a + b) = psi_0(a) psi_k(b) + sum_{i=1..k} b^(k-i) / (k-i)! psi_i(a),

        four small matrix products per use instead of a new exponential (tested against SciPy's
        exponential of the block matrix to 1e-12). A run needs the powers of two (its steps and half
        steps), so an even m is doubled from m / 2 (a = b); an odd one adds the grid to m - 1."""
        psi = self._psi
        if 1 not in psi:
            psi[1] = _scaled(phi_functions(self.grid * self.lin, 3), self.grid)
        chain = [m]
        while chain[-1] not in psi:
            k = chain[-1]
            chain.append(k // 2 if k % 2 == 0 else k - 1)
        with _one_blas_thread(len(self.lin)):
            for k in reversed(chain[:-1]):
                left, right = (k // 2, k // 2) if k % 2 == 0 else (1, k - 1)
                pa, pb, b = psi[left], psi[right], right * self.grid
                # psi_0(a) times all of psi(b) in one call, plus sum_i b^(k-i)/(k-i)! psi_i(a)
                new = np.matmul(pa[0], pb)
                tri = np.array([[1.0, 0.0, 0.0], [b, 1.0, 0.0], [0.5 * b * b, b, 1.0]])
                new[1:] += tri.dot(pa[1:].reshape(3, -1)).reshape(pa[1:].shape)
                psi[k] = new
        return psi[m]

    def coefficients(self, h: float) -> _Coefficients:
        c = self._cache.get(h)
        if c is None:
            c = self._cache[h] = _Coefficients(self.psi(h), self.psi(0.5 * h), h)
        return c

    def rhs(self, z: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """F(z) = dz/dt (module doc): (dv/dt, Jr(u_j)^-1 v_j, Jr(u_b)^-1 (v_b - exp(u_b)^-1 xi)), into
        ``out`` (2 nv,) when given."""
        nv, nj = self.nv, 2 * self.nv - 6
        v = z[:nv] + self.v_eq
        dq = self._dq_joints
        dq[:] = z[nv:nj]
        q = pin.integrate(self.model, self.q_eq, self._dq)
        base = pin.exp6(z[nj:])  # one exponential serves the drift and the base's chart
        if out is None:
            out = np.empty(2 * nv)
        out[:nv] = self.accel(q, v)
        self._joints(dq, v[6:], out[nv:nj])
        out[nj:] = pin.Jlog6(base).dot(v[:6] - base.actInv(self.xi_motion).vector)
        return out

    def remainder(self, z: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """N(z) = F(z) - L z, into ``out`` when given."""
        out = self.rhs(z, out)
        out -= self.lin.dot(z)
        return out

    def deviation(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """z of the state (q, v) (u_b = 0: the chart is reset at every step)."""
        return self._deviation_into(q, v, np.empty(2 * self.nv))

    def _deviation_into(self, q: np.ndarray, v: np.ndarray, z: np.ndarray, base_zero: bool = False) -> np.ndarray:
        """z of (q, v) written into ``z``; base_zero: its u_b entries are zero already."""
        nv = self.nv
        np.subtract(v, self.v_eq, out=z[:nv])
        z[nv:2 * nv - 6] = pin.difference(self.model, self.q_eq, q)[6:]
        if not base_zero:
            z[2 * nv - 6:] = 0.0
        return z

    def state(self, q: np.ndarray, z: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) of z at the end of a step of h s that started at base pose q[:7]."""
        return self._state_from(self._start_pose(q), z, h)

    def _start_pose(self, q: np.ndarray) -> np.ndarray:
        """q's base pose with the joints at q_eq, in one buffer that this object rewrites (Pinocchio
        returns new arrays, never it)."""
        base = self._base
        base[:7] = q[:7]
        return base

    def _state_from(self, base: np.ndarray, z: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) of z at h s into a step whose start pose is ``base`` (its joints at q_eq)."""
        ref = pin.integrate(self.model, base, self._drift_of(h))
        return pin.integrate(self.model, ref, z[self._tangent]), self.v_eq + z[:self.nv]

    def step(self, q: np.ndarray, v: np.ndarray, h: float, norm=None) -> tuple[np.ndarray, np.ndarray, float]:
        """One ETDRK4 step of h s from (q, v): (q, v, norm(rows)) with rows = (z0, err, z1) stacked
        (3, n); without norm the ratio is the 2-norm of err."""
        c = self.coefficients(h)
        n = len(self.lin)
        # the stages (z0, N0, Na, Nb, Nc) side by side in one new array (of zeros: z0's u_b is 0): the
        # final product reads them as one vector, and dense output keeps them (a new array a step: a
        # rejected step's stages never overwrite the last accepted step's)
        stages = self._blank.copy()
        z0, n0, na, nb, nc = stages[:n], stages[n:2 * n], stages[2 * n:3 * n], stages[3 * n:4 * n], stages[4 * n:]
        self._deviation_into(q, v, z0, base_zero=True)
        remainder = self._stage
        remainder(z0, n0)
        e2z = c.e2.dot(z0)
        a = e2z + c.q.dot(n0)
        remainder(a, na)
        remainder(e2z + c.q.dot(na), nb)
        remainder(c.stage_c.dot(np.concatenate((a, nb, n0))), nc)
        rows = np.empty(3 * n)  # (z0, err, z1), the norm's rows
        rows[:n] = z0
        np.dot(c.final, stages, out=rows[n:])
        z1 = rows[2 * n:]
        q1, v1 = self.state(q, z1, h)
        self._last = (q, h, z0, n0, na, nb, nc)  # (d1, d2 of the stages' quadratic: on a dense call)
        self._march = None  # the dense output's last (tau, w) in this step
        return q1, v1, (float(np.linalg.norm(rows[n:2 * n])) if norm is None else norm(rows.reshape(3, n)))

    def dense_many(self, taus) -> list[tuple[np.ndarray, np.ndarray]]:
        """:meth:`dense` at every offset of ``taus`` (s) into the last step, in one loop when they are d,
        2 d, .. with d a multiple of ``grid`` (the samples inside a step:
        slosh_pin.stepcontrol.StepLadder.inside): the same march w <- M(d) w from the step's start
        (not from an earlier :meth:`dense` call in the step), with the step's start pose and M(d)
        looked up once (the same arithmetic as :meth:`dense` called at each from the step's start, so
        the same numbers: tests/test_long_steps.py). Other offsets: :meth:`dense` at each. (Stacking
        the rows of M(d)^i into one product per step costs O(count n^3) per step size: slower on the
        stacks measured.)"""
        taus = tuple(taus)
        d = taus[0] if taus else 0.0
        m = self._multiple(d) if taus else 0
        # (d a multiple of the grid: dense snaps each of its marches to the same M(m grid))
        if not m or any(abs(t - (i + 1) * d) > 1e-12 * t for i, t in enumerate(taus)):
            return [self.dense(t) for t in taus]
        q, w = self._last[0], self._march_start()
        march = self._march_matrix(m * self.grid)
        base = self._start_pose(q)
        n, out = len(self.lin), []
        for tau in taus:
            w = march.dot(w)
            out.append(self._state_from(base, w[:n], tau))
        self._march = (taus[-1], w)
        return out

    def _march_start(self) -> np.ndarray:
        """w = (z, N, N', d2) of the last step at its start (s = 0), from its stages (:meth:`dense`)."""
        h, z0, n0, na, nb, nc = self._last[1:]
        nm2 = na + nb  # twice the quadratic's value at the midpoint
        return np.concatenate((z0, n0, (-3 * n0 + 2 * nm2 - nc) / h, 2 * (n0 - nm2 + nc) / (h * h)))

    def _drift_of(self, h: float) -> np.ndarray:
        """The tangent (h xi, 0) of steady spin's drift over h s (cached)."""
        drift = self._drift.get(h)
        if drift is None:
            drift = self._drift[h] = np.zeros(self.nv)
            drift[:6] = h * self.xi
        return drift

    def _march_matrix(self, d: float) -> np.ndarray:
        """M(d): w(s + d) = M(d) w(s), w = (z, N, N', d2) (:meth:`dense`), cached per d."""
        march = self._dense.get(d)
        if march is None:  # the quadrature's row, then N's Taylor rows (exact)
            n = len(self.lin)
            p0, p1, p2, p3 = self.psi(d)  # psi_k(d) = d^k phi_k(dL)
            march = np.zeros((4 * n, 4 * n))
            march[:n] = np.hstack((p0, p1, p2, 2 * p3))
            ident = np.eye(n)
            march[n:2 * n, n:] = np.hstack((ident, d * ident, d * d * ident))
            march[2 * n:3 * n, 2 * n:] = np.hstack((ident, 2 * d * ident))
            march[3 * n:, 3 * n:] = ident
            self._dense[d] = march
        return march

    def dense(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) at tau s into the last step (0 < tau <= h): the step's own quadrature at tau,

            z(tau) = phi_0 z0 + tau phi_1 N0 + tau^2 phi_2 d1 + 2 tau^3 phi_3 d2,   phi_k = phi_k(tau L),

        with N(s) = N0 + s d1 + s^2 d2 the quadratic through N0, (N_a + N_b) / 2 and N_c at s = 0,
        h/2, h (at tau = h this is the ETDRK4 step itself: Hochbruck & Ostermann 2010, section 2.3). The
        linear part is exact at any tau; the remainder's quadrature is of order 3 inside the step.
        No new evaluation of F. Calls at increasing tau march from the previous one, s -> s + d: the
        same formula with z(s), N(s) and N'(s) = d1 + 2 s d2 in place of z0, N0 and d1 (exact for
        the quadratic N), as one product w(s + d) = M(d) w(s) of w = (z, N, N', d2), so that a
        step's samples need only phi(d L) of the sample interval d."""
        q = self._last[0]
        if self._march is not None and self._march[0] < tau:
            s, w = self._march
        else:  # from the step's start
            s, w = 0.0, self._march_start()
        d = tau - s
        m = self._multiple(d)
        d = m * self.grid if m else d  # one cache entry per multiple, whatever the rounding of tau - s
        w = self._march_matrix(d).dot(w)
        self._march = (tau, w)
        z = w[:len(self.lin)]
        return self.state(q, z, tau)
