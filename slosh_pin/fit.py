"""Nutation time constant from a history: least-squares line through log(nutation) vs time (paper)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SloshModelError


@dataclass(frozen=True)
class Fit:
    """log(theta) = log(theta_0) + t / tau over [t_start, t_end] s; tau_s < 0 means decaying."""
    tau_s: float
    theta0: float
    t_start: float
    t_end: float
    rms_residual: float


#: Fraction of the run skipped before fitting: the initial condition (rigid-body nutation with the slosh
#: bodies at rest) excites the slosh modes, which decay in seconds for the bundled models (their damping
#: times are < 1 s, 13 s at the lowest damping of the Fig. 5 sweep); the first 10% is ample.
FIT_SKIP = 0.1


def fit_time_constant(t: np.ndarray, nutation: np.ndarray, t_start: float | None = None,
                      t_end: float | None = None) -> Fit:
    """Fit log(nutation) = a + t / tau over [t_start, t_end] (default: skip the first FIT_SKIP of the run)."""
    t = np.asarray(t, float)
    nut = np.asarray(nutation, float)
    t_end = t[-1] if t_end is None else t_end
    t_start = t[0] + FIT_SKIP * (t_end - t[0]) if t_start is None else t_start
    sel = (t >= t_start) & (t <= t_end)
    if sel.sum() < 10 or np.any(nut[sel] <= 0):
        raise SloshModelError(f"cannot fit a time constant: {sel.sum()} usable samples in "
                              f"[{t_start:.6g}, {t_end:.6g}] s")
    coef = np.polyfit(t[sel], np.log(nut[sel]), 1)
    resid = np.log(nut[sel]) - np.polyval(coef, t[sel])
    slope = coef[0]
    tau = np.inf if slope == 0 else 1.0 / slope
    return Fit(float(tau), float(np.exp(coef[1])), float(t_start), float(t_end),
               float(np.sqrt(np.mean(resid**2))))
