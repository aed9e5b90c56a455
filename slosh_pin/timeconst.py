"""Nutation time constant of a stack at a spin rate, by linearisation and/or by simulation.

``method="linear"``: eigenvalue of the nutation mode of the linearisation about steady spin
(:mod:`slosh_pin.linear`), milliseconds. ``method="simulate"``: the paper's way, simulate and fit
log(nutation) vs time (:mod:`slosh_pin.simulate`, :mod:`slosh_pin.fit`). tau is the time for the
nutation angle to grow by e; negative tau means the nutation decays (oblate stack).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SloshModelError
from .fit import fit_time_constant
from .history import History
from .simulate import simulate_spin
from .spin import check_stable_spin
from .steady import SteadySpin
from .urdf import SloshModel

METHODS = ("linear", "simulate")

#: Default simulated time (s) for method="simulate": long enough for a fit to 0.1% on the bundled
#: models (the log-nutation ripple is < 1e-3 rad); runs stop earlier once nutation grows 10x.
SIM_DURATION = 600.0


@dataclass(frozen=True)
class TimeConstant:
    """tau_s (s, negative = decaying) and the body-frame nutation frequency (rad/s) by one method."""
    method: str
    rpm: float
    tau_s: float
    frequency_rad_s: float
    detail: object = None


def nutation_frequency(history: History) -> float:
    """Body-frame nutation frequency (rad/s): rate of the transverse angular velocity's phase."""
    ax = history.spin_axis
    e1 = np.cross(ax, [1.0, 0, 0]) if abs(ax[0]) < 0.9 else np.cross(ax, [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(ax, e1)
    om = history.v[:, 3:6]
    phase = np.unwrap(np.arctan2(om @ e2, om @ e1))
    n0 = len(phase) // 10
    return float(abs(np.polyfit(history.t[n0:], phase[n0:], 1)[0]))


def time_constant(sm: SloshModel, rpm: float = 60.0, method: str = "linear", nutation_deg: float = 1.0,
                  duration: float = SIM_DURATION, **sim_options) -> TimeConstant:
    """Nutation time constant at ``rpm`` by ``method`` ("linear" or "simulate").

    For "simulate": ``nutation_deg`` initial nutation, ``duration`` s, other options passed to
    :func:`slosh_pin.simulate.simulate` (dt, integrator, stop_growth, progress); the fit skips the first
    10% of the run (:data:`slosh_pin.fit.FIT_SKIP`).

    Both methods work about the relative equilibrium :func:`slosh_pin.linear.linearize` settles on
    (docs/stability.md) and both refuse, with a SloshModelError, what has no nutation time
    constant: spin about the intermediate axis, a stack with no nutation, or steady spin that a slosh
    mode makes unstable (:meth:`slosh_pin.steady.SteadySpin.check_time_constant`). (``simulate``
    itself runs such stacks: it only shows what happens.)
    """
    return time_constant_at(SteadySpin.from_rpm(sm, rpm), method, nutation_deg, duration, **sim_options)


def time_constant_at(spin: SteadySpin, method: str = "linear", nutation_deg: float = 1.0,
                     duration: float = SIM_DURATION, **sim_options) -> TimeConstant:
    """:func:`time_constant` of a :class:`~slosh_pin.steady.SteadySpin`: its linearisation is made once
    and serves both the answer ("linear") and the check before a run ("simulate")."""
    check_stable_spin(spin.sm, spin.axes)
    if method not in METHODS:
        raise SloshModelError(f"method={method!r}: choose one of {', '.join(METHODS)}")
    lin = spin.check_time_constant()  # refuses what has no time constant, before any run
    if method == "linear":
        return TimeConstant("linear", spin.rpm, lin.tau_s, lin.frequency_rad_s, lin)
    hist = simulate_spin(spin, nutation_deg=nutation_deg, duration=duration, **sim_options)
    fit = fit_time_constant(hist.t, hist.nutation)
    return TimeConstant("simulate", spin.rpm, fit.tau_s, nutation_frequency(hist), (fit, hist))


def time_constants(sm: SloshModel, rpm: float = 60.0, method: str = "both", **options) -> list[TimeConstant]:
    """:func:`time_constant` for "linear", "simulate" or "both" (a list, linear first), about one
    :class:`~slosh_pin.steady.SteadySpin`."""
    spin = SteadySpin.from_rpm(sm, rpm)
    methods = METHODS if method == "both" else (method,)
    return [time_constant_at(spin, m, **options) for m in methods]
