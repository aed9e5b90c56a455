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
(:meth:`ETD4.phi_multiple`); the step controller (:mod:`slosh_pin.stepcontrol`) moves on a ladder of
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
            powers.append(powers[-1] @ b)
        # the blocks sum_r c_(i+r) B^r of all i at once, term by term (the same sums in the same order
        # as one block at a time: bit-equal)
        blocks = coef[:, 0, None, None] * powers[0]
        for r in range(1, TAYLOR_BLOCK):
            blocks += coef[:, r, None, None] * powers[r]
        acc = blocks[-1]
        for block in reversed(blocks[:-1]):
            acc = acc @ powers[TAYLOR_BLOCK] + block
        phis = [acc]
        for k in range(kmax - 1, -1, -1):
            phis.insert(0, b @ phis[0] + inv[k] * ident)
        for _ in range(s):
            e = phis[0]
            doubled = [e @ e]
            for k in range(1, kmax + 1):
                acc = e @ phis[k]
                for j in range(1, k + 1):
                    acc += inv[k - j] * phis[j]
                doubled.append(acc * 0.5 ** k)
            phis = doubled
    return phis


class _Coefficients:
    """The matrices of one ETDRK4 step of size h (computed once per size); ``phi(tau)`` returns the
    cached [phi_0..phi_3](tau L)."""

    def __init__(self, phi, h: float):
        p0, p1, p2, p3 = phi(h)
        q0, q1 = phi(0.5 * h)[:2]
        self.e2, self.q = q0, 0.5 * h * q1
        p3x4 = 4 * p3
        self.ferr = h * (p2 - p3x4)
        # z1 = e z0 + f1 N0 + f2 (Na + Nb) + f3 Nc, as one product with (z0, N0, Na + Nb, Nc): the blocks
        # written in place (h (p1 - 3 p2 + 4 p3), 2 h (p2 - 2 p3), h (4 p3 - p2): the same operations)
        n = len(p0)
        final = self.final = np.empty((n, 4 * n))
        final[:, :n] = p0
        np.multiply(h, p1 - 3 * p2 + p3x4, out=final[:, n:2 * n])
        np.multiply(2 * h, p2 - 2 * p3, out=final[:, 2 * n:3 * n])
        np.multiply(h, p3x4 - p2, out=final[:, 3 * n:])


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
    (q, v, ratio) with ratio = norm(err, z0, z1) of the embedded error estimate err (units of z); the
    estimate is O(h^3) (the controller's exponent)."""

    order = 3

    def __init__(self, model: pin.Model, accel, q_eq: np.ndarray, v_eq: np.ndarray, lin: np.ndarray,
                 grid: float = 0.0):
        self.model, self.accel = model, accel
        self.grid = float(grid)  # s: phi at multiples of it come from phi(grid) (phi_multiple)
        self._psi: dict = {}  # m -> psi_k(m grid L), k = 0..3 (phi_multiple)
        self.q_eq, self.v_eq = np.asarray(q_eq, float), np.asarray(v_eq, float)
        self.xi = self.v_eq[:6].copy()
        self.xi_motion = pin.Motion(self.xi)
        self.nv = model.nv
        self.lin = np.asarray(lin, float)
        if self.lin.shape != (2 * self.nv, 2 * self.nv):
            raise ValueError(f"L must be {2 * self.nv} x {2 * self.nv}, got {self.lin.shape}")
        self.chart = LieChart(model)
        self._dq = np.zeros(self.nv)  # the joints' chart step from q_eq (its base entries stay zero)
        self._cache: dict[float, _Coefficients] = {}
        self._phi: dict[float, list[np.ndarray]] = {}
        self.evaluations = 0
        self._last = None  # (q, h, z0, N0, Na + Nb, Nc) of the last step, for dense output
        self._dense: dict[float, np.ndarray] = {}  # d -> the dense output's march matrix M(d)
        self._march = None
        self._drift: dict[float, np.ndarray] = {}  # h -> the steady-spin drift (h xi, 0) of state()
        # z = (v - v_eq, u_j, u_b) -> the tangent (u_b, u_j) of pin.integrate, as one gather
        n = 2 * self.nv
        self._tangent = np.r_[n - 6:n, self.nv:n - 6]

    def _multiple(self, tau: float) -> int:
        """m when tau is m >= 1 times ``grid`` to rounding, else 0."""
        m = round(tau / self.grid) if self.grid > 0 else 0
        return m if m >= 1 and abs(tau - m * self.grid) <= 1e-12 * tau else 0

    def phi(self, tau: float) -> list[np.ndarray]:
        """[phi_0, .., phi_3](tau L), cached. Steps and dense-output offsets are multiples m of ``grid``
        (half the sample interval: the ladder's rungs, their half steps and the samples inside a step),
        so those come from one :func:`phi_functions` (of grid L) by :meth:`phi_multiple`; any other tau
        (a step below the sample interval) from its own."""
        p = self._phi.get(tau)
        if p is None:
            m = self._multiple(tau)
            p = self._phi[tau] = self.phi_multiple(m) if m else phi_functions(tau * self.lin, 3)
        return p

    def phi_multiple(self, m: int) -> list[np.ndarray]:
        """[phi_0, .., phi_3](m grid L) from phi(grid L) by the addition rule of psi_k(t) = t^k phi_k(tL)
        (split the integral psi_k(t) = int_0^t e^((t - s) L) s^(k-1) / (k-1)! ds at s = b):

            psi_k(a + b) = psi_0(a) psi_k(b) + sum_{i=1..k} b^(k-i) / (k-i)! psi_i(a),

        four small matrix products per use instead of a new exponential (tested against SciPy's
        exponential of the block matrix to 1e-12). A run needs the powers of two (its steps and half steps), so an even m is doubled
        from m / 2 (a = b); an odd one adds the grid to m - 1."""
        psi = self._psi
        if 1 not in psi:
            p = phi_functions(self.grid * self.lin, 3)
            psi[1] = [p[0], self.grid * p[1], self.grid ** 2 * p[2], self.grid ** 3 * p[3]]
        chain = [m]
        while chain[-1] not in psi:
            k = chain[-1]
            chain.append(k // 2 if k % 2 == 0 else k - 1)
        with _one_blas_thread(len(self.lin)):
            for k in reversed(chain[:-1]):
                left, right = (k // 2, k // 2) if k % 2 == 0 else (1, k - 1)
                pa, pb, b = psi[left], psi[right], right * self.grid
                e = pa[0]
                psi[k] = [e @ pb[0], e @ pb[1] + pa[1], e @ pb[2] + b * pa[1] + pa[2],
                          e @ pb[3] + 0.5 * b * b * pa[1] + b * pa[2] + pa[3]]
        got, t = psi[m], m * self.grid
        return [got[0], got[1] / t, got[2] / t ** 2, got[3] / t ** 3]

    def coefficients(self, h: float) -> _Coefficients:
        c = self._cache.get(h)
        if c is None:
            c = self._cache[h] = _Coefficients(self.phi, h)
        return c

    def rhs(self, z: np.ndarray) -> np.ndarray:
        """F(z) = dz/dt (module doc): (dv/dt, Jr(u_j)^-1 v_j, Jr(u_b)^-1 (v_b - exp(u_b)^-1 xi))."""
        nv = self.nv
        self.evaluations += 1
        v = self.v_eq + z[:nv]
        dq = self._dq
        dq[6:] = z[nv:2 * nv - 6]
        q = pin.integrate(self.model, self.q_eq, dq)
        base = pin.exp6(z[2 * nv - 6:])  # one exponential serves the drift and the base's chart
        out = np.empty(2 * nv)
        out[:nv] = self.accel(q, v)
        self.chart.joints(dq[6:], v[6:], out[nv:2 * nv - 6])
        out[2 * nv - 6:] = pin.Jlog6(base).dot(v[:6] - base.actInv(self.xi_motion).vector)
        return out

    def remainder(self, z: np.ndarray) -> np.ndarray:
        """N(z) = F(z) - L z."""
        out = self.rhs(z)
        out -= self.lin @ z
        return out

    def deviation(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """z of the state (q, v) (u_b = 0: the chart is reset at every step)."""
        nv = self.nv
        z = np.zeros(2 * nv)
        z[:nv] = v - self.v_eq
        z[nv:2 * nv - 6] = pin.difference(self.model, self.q_eq, q)[6:]
        return z

    def state(self, q: np.ndarray, z: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) of z at the end of a step of h s that started at base pose q[:7]."""
        nv = self.nv
        drift = self._drift.get(h)
        if drift is None:
            drift = self._drift[h] = np.zeros(nv)
            drift[:6] = h * self.xi
        ref = pin.integrate(self.model, np.concatenate((q[:7], self.q_eq[7:])), drift)
        return pin.integrate(self.model, ref, z[self._tangent]), self.v_eq + z[:nv]

    def step(self, q: np.ndarray, v: np.ndarray, h: float, norm=None) -> tuple[np.ndarray, np.ndarray, float]:
        """One ETDRK4 step of h s from (q, v): (q, v, norm(err, z0, z1)); without norm the ratio is
        the 2-norm of err."""
        c = self.coefficients(h)
        z0 = self.deviation(q, v)
        n0 = self.remainder(z0)
        e2z = c.e2 @ z0
        a = e2z + c.q @ n0
        na = self.remainder(a)
        b = e2z + c.q @ na
        nb = self.remainder(b)
        cc = c.e2 @ a + c.q @ (2 * nb - n0)
        nc = self.remainder(cc)
        nm2 = na + nb
        z1 = c.final @ np.concatenate((z0, n0, nm2, nc))
        err = c.ferr @ (nm2 - n0 - nc)
        q1, v1 = self.state(q, z1, h)
        # nm2: twice the midpoint value of the quadratic through the stages (d1, d2: on a dense call)
        self._last = (q, h, z0, n0, nm2, nc)
        self._march = None  # the dense output's last (tau, w) in this step
        return q1, v1, (float(np.linalg.norm(err)) if norm is None else norm(err, z0, z1))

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
        q, h = self._last[:2]
        if self._march is not None and self._march[0] < tau:
            s, w = self._march
        else:  # from the step's start: w = (z, N, N', d2) at s = 0
            z0, n0, nm2, nc = self._last[2:]
            s, w = 0.0, np.concatenate((z0, n0, (-3 * n0 + 2 * nm2 - nc) / h, 2 * (n0 - nm2 + nc) / (h * h)))
        d = tau - s
        m = self._multiple(d)
        d = m * self.grid if m else d  # one cache entry per multiple, whatever the rounding of tau - s
        march = self._dense.get(d)
        if march is None:  # w(s + d) = M(d) w(s): the quadrature's row, then N's Taylor rows (exact)
            n = len(self.lin)
            p0, p1, p2, p3 = self.phi(d)
            march = np.zeros((4 * n, 4 * n))
            march[:n] = np.hstack((p0, d * p1, d * d * p2, 2 * d ** 3 * p3))
            ident = np.eye(n)
            march[n:2 * n, n:] = np.hstack((ident, d * ident, d * d * ident))
            march[2 * n:3 * n, 2 * n:] = np.hstack((ident, 2 * d * ident))
            march[3 * n:, 3 * n:] = ident
            self._dense[d] = march
        w = march @ w
        self._march = (tau, w)
        z = w[:len(self.lin)]
        return self.state(q, z, tau)
