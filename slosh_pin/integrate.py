"""Explicit Runge-Kutta-Munthe-Kaas integration on Pinocchio's configuration Lie group.

A step from (q0, v0) solves, in the chart q = q0 (+) u (``pin.integrate``),

    du/dt = Jr(u)^-1 v,        dv/dt = a(q0 (+) u, v),

where Jr(u) = ``pin.dIntegrate(model, q0, u, ARG1)``. Each step uses a fresh chart, so quaternions stay
unit (no renormalisation) and the method keeps the full order of its Butcher tableau on the group.

Why not first order: a first-order scheme adds a spurious nutation growth of about w_n^2 dt / 2, larger
than the physical 1/tau. ``rk4`` is classical 4th order; ``rk8`` (the default) uses the 12-stage 8th-order tableau of
Dormand & Prince's DOP853 (as shipped with SciPy) at fixed step.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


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
    from scipy.integrate._ivp import dop853_coefficients as dc
    s = dc.N_STAGES
    return Tableau(np.array(dc.A[:s, :s]), np.array(dc.B), np.array(dc.C[:s]), 8)


TABLEAUS = {"rk4": _rk4, "rk8": _rk8}


def tableau(name: str) -> Tableau:
    if name not in TABLEAUS:
        raise ValueError(f"integrator {name!r}: choose one of {sorted(TABLEAUS)}")
    return TABLEAUS[name]()


def rkmk_step(model: pin.Model, accel, q: np.ndarray, v: np.ndarray, h: float,
              tab: Tableau) -> tuple[np.ndarray, np.ndarray]:
    """One RKMK step of size ``h`` s; ``accel(q, v)`` returns dv/dt."""
    s = len(tab.b)
    ku = np.empty((s, model.nv))
    kv = np.empty((s, model.nv))
    for i in range(s):
        if i == 0:
            u = None
            vi = v
            qi = q
        else:
            u = h * (tab.a[i, :i] @ ku[:i])
            vi = v + h * (tab.a[i, :i] @ kv[:i])
            qi = pin.integrate(model, q, u)
        kv[i] = accel(qi, vi)
        ku[i] = vi if u is None else np.linalg.solve(pin.dIntegrate(model, q, u, pin.ArgumentPosition.ARG1), vi)
    return pin.integrate(model, q, h * (tab.b @ ku)), v + h * (tab.b @ kv)
