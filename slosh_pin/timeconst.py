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
from .linear import linearize
from .simulate import simulate
from .spin import check_rpm, stack_axes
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


def check_stable_spin(sm: SloshModel, axes) -> None:
    """Spin about the intermediate principal axis is unstable without any slosh: refuse it."""
    i1, i2 = axes.i_transverse
    if min(i1, i2) < axes.i_spin < max(i1, i2):
        raise SloshModelError(
            f"{sm.source}: spin axis (principal moment {axes.i_spin:.6g} kg m^2) is the intermediate "
            f"axis (others {i1:.6g}, {i2:.6g}): spin is unstable even without slosh, no slosh time "
            "constant exists")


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
    (README, "Spin stability") and both refuse, with a SloshModelError, what has no nutation time
    constant: spin about the intermediate axis, a stack with no nutation, or steady spin that a slosh
    mode makes unstable. (``simulate`` itself runs such stacks: it only shows what happens.)
    """
    w = check_rpm(rpm, f"{sm.source}: ")
    axes = stack_axes(sm)
    check_stable_spin(sm, axes)
    if method == "linear":
        lin = linearize(sm, w, axes)
        return TimeConstant("linear", float(rpm), lin.tau_s, lin.frequency_rad_s, lin)
    if method == "simulate":
        linearize(sm, w, axes)  # refuses steady spin a slosh mode makes unstable: no time constant to fit
        hist = simulate(sm, rpm, nutation_deg=nutation_deg, duration=duration, **sim_options)
        fit = fit_time_constant(hist.t, hist.nutation)
        return TimeConstant("simulate", float(rpm), fit.tau_s, nutation_frequency(hist), (fit, hist))
    raise SloshModelError(f"method={method!r}: choose one of {', '.join(METHODS)}")


def time_constants(sm: SloshModel, rpm: float = 60.0, method: str = "both", **options) -> list[TimeConstant]:
    """:func:`time_constant` for "linear", "simulate" or "both" (a list, linear first)."""
    methods = METHODS if method == "both" else (method,)
    return [time_constant(sm, rpm, m, **options) for m in methods]
