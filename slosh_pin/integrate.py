"""Explicit Runge-Kutta-Munthe-Kaas integration on Pinocchio's configuration Lie group.

A step from (q0, v0) solves, in the chart q = q0 (+) u (``pin.integrate``),

    du/dt = Jr(u)^-1 v,        dv/dt = a(q0 (+) u, v),

where Jr(u) = ``pin.dIntegrate(model, q0, u, ARG1)``. Each step uses a fresh chart, so quaternions stay
unit (no renormalisation) and the method keeps the full order of its Butcher tableau on the group.

Why not first order: a first-order scheme adds a spurious nutation growth of about w_n^2 dt / 2, larger
than the physical 1/tau. ``rk4`` is classical 4th order; ``rk8`` uses the 12-stage 8th-order tableau of Dormand & Prince's
DOP853 (:mod:`slosh_pin.dop853`), at a fixed step (:class:`RKMK`) or error-controlled with DOP853's own
embedded estimators (:class:`AdaptiveRKMK`). The stiff-proof scheme is :mod:`slosh_pin.expint`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from . import dop853
from .kernels import native
from .so3 import VECTORISE_FROM, jr_inv_apply, jr_inv_apply3


@dataclass(frozen=True)
class Tableau:
    """Explicit Butcher tableau: A (s x s, strictly lower), b (s,), c (s,) and its order."""
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    order: int


def _rk4() -> Tableau:
    a = np.zeros((4, 4))
    a[1, 0], a[2, 1], a[3, 2] = 0.5, 0.5, 1.0
    return Tableau(a, np.array([1, 2, 2, 1]) / 6.0, np.array([0, 0.5, 0.5, 1.0]), 4)


def _rk8() -> Tableau:
    return Tableau(dop853.A.copy(), dop853.B.copy(), dop853.C.copy(), 8)


TABLEAUS = {"rk4": _rk4, "rk8": _rk8}


def tableau(name: str) -> Tableau:
    if name not in TABLEAUS:
        raise ValueError(f"integrator {name!r}: choose one of {sorted(TABLEAUS)}")
    return TABLEAUS[name]()


def dexp_inverse_generic(model: pin.Model, q: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Jr(u)^-1 v with Jr = ``pin.dIntegrate(model, q, u, ARG1)``: any joint types (reference path)."""
    return np.linalg.solve(pin.dIntegrate(model, q, u, pin.ArgumentPosition.ARG1), v)


class LieChart:
    """Jr(u)^-1 v block by block for a free-flyer root with spherical joints (the slosh_pin models):
    ``pin.Jlog6(pin.exp6(u_base))`` for the base and one vectorised SO(3) formula for all joints,
    instead of a dense solve. Equal to :func:`dexp_inverse_generic` to round-off (tested)."""

    def __init__(self, model: pin.Model):
        kinds = [model.joints[i].shortname() for i in range(1, model.njoints)]
        if not kinds or kinds[0] != "JointModelFreeFlyer" or any(k != "JointModelSpherical" for k in kinds[1:]):
            raise ValueError(f"LieChart needs a free-flyer root and spherical joints, got {kinds}")
        self.n = len(kinds) - 1

    def __call__(self, model: pin.Model, q: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        out = np.empty_like(v)
        out[:6] = pin.Jlog6(pin.exp6(u[:6])).dot(v[:6])
        self.joints(u[6:], v[6:], out[6:])
        return out

    def joints_kernel(self):
        """:meth:`joints` as one callable ``f(u, v, out)`` for a hot loop that owns its arrays (contiguous
        float64): the C kernel itself when :meth:`joints` would call it (bit-equal, without its dispatch),
        else :meth:`joints`. Bound when asked for: switching ``native`` off afterwards does not reach it."""
        if native is not None and self.n:
            return native.jr_inv_rows
        return self.joints

    def joints(self, u: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
        """The joints' block: out = Jr(u_j)^-1 v_j for every spherical joint (u, v, out: 3 per joint)."""
        if native is not None and self.n:
            try:  # jr_inv_apply3 per joint in C (slosh_pin.kernels), any joint count: bit-equal to the plain floats
                native.jr_inv_rows(u, v, out)
                return
            except (BufferError, TypeError, ValueError):  # not contiguous float64: the Python path
                pass
        if self.n >= VECTORISE_FROM:
            out[:] = jr_inv_apply(u.reshape(-1, 3), v.reshape(-1, 3)).ravel()
        elif self.n:
            us, vs = u.tolist(), v.tolist()
            rows = []
            for i in range(0, len(vs), 3):
                rows += jr_inv_apply3(*us[i:i + 3], *vs[i:i + 3])
            out[:] = rows


class RKMK:
    """RKMK steps of fixed size ``h`` s: ``accel(q, v)`` returns dv/dt, ``dexpinv(model, q, u, v)``
    returns Jr(u)^-1 v (default: the dense, any-joint form; :class:`LieChart` for the slosh_pin models).
    h A and h b are formed once and the stage array allocated once, for the whole run."""

    def __init__(self, model: pin.Model, accel, h: float, tab: Tableau, dexpinv=dexp_inverse_generic):
        self.model, self.accel, self.dexpinv, self.h = model, accel, dexpinv, h
        s = len(tab.b)
        self.rows = [np.ascontiguousarray(h * tab.a[i, :i]) for i in range(s)]
        self.hb = h * tab.b
        self.k = np.empty((s, 2 * model.nv))

    def step(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) after one step of h s from (q, v)."""
        model, accel, dexpinv, k, nv = self.model, self.accel, self.dexpinv, self.k, self.model.nv
        k[0, :nv] = v
        k[0, nv:] = accel(q, v)
        for i in range(1, len(self.rows)):
            du_dv = self.rows[i].dot(k[:i])
            u = du_dv[:nv]
            vi = v + du_dv[nv:]
            k[i, :nv] = dexpinv(model, q, u, vi)
            k[i, nv:] = accel(pin.integrate(model, q, u), vi)
        step = self.hb.dot(k)
        return pin.integrate(model, q, step[:nv]), v + step[nv:]


def rkmk_step(model: pin.Model, accel, q: np.ndarray, v: np.ndarray, h: float,
              tab: Tableau, dexpinv=dexp_inverse_generic) -> tuple[np.ndarray, np.ndarray]:
    """One RKMK step of size ``h`` s; ``accel(q, v)`` returns dv/dt; ``dexpinv(model, q, u, v)``
    returns Jr(u)^-1 v (default: the dense, any-joint form). A run of many steps keeps one
    :class:`RKMK` instead."""
    return RKMK(model, accel, h, tab, dexpinv).step(q, v)


class AdaptiveRKMK:
    """DOP853 RKMK steps of any size with the pair's embedded error estimate: ``step(q, v, h, norm)``
    returns (q, v, ratio), ratio = err5^2 / sqrt(err5^2 + 0.01 err3^2) of dop853.f with err5, err3 the
    ``norm`` (error / tolerance) of the 5th- and 3rd-order differences in the chart (u, v); of order 8
    in h, so a controller moves h by ratio^(-1/8)."""

    order = 8

    def __init__(self, model: pin.Model, accel, dexpinv=dexp_inverse_generic):
        self.model, self.accel, self.dexpinv = model, accel, dexpinv
        self.a = [np.ascontiguousarray(dop853.A[i, :i]) for i in range(dop853.N_STAGES)]
        self.k = np.empty((dop853.N_STAGES, 2 * model.nv))

    def step(self, q: np.ndarray, v: np.ndarray, h: float, norm) -> tuple[np.ndarray, np.ndarray, float]:
        model, accel, dexpinv, k, nv = self.model, self.accel, self.dexpinv, self.k, self.model.nv
        k[0, :nv] = v
        k[0, nv:] = accel(q, v)
        for i in range(1, dop853.N_STAGES):
            du_dv = h * self.a[i].dot(k[:i])
            u = du_dv[:nv]
            vi = v + du_dv[nv:]
            k[i, :nv] = dexpinv(model, q, u, vi)
            k[i, nv:] = accel(pin.integrate(model, q, u), vi)
        step = h * dop853.B.dot(k)
        r5, r3 = norm(h * dop853.E5.dot(k)), norm(h * dop853.E3.dot(k))
        den = r5 * r5 + 0.01 * r3 * r3
        ratio = r5 * r5 / np.sqrt(den) if den > 0 else 0.0
        return pin.integrate(model, q, step[:nv]), v + step[nv:], float(ratio)
