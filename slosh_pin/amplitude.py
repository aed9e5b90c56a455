"""The finite-amplitude bias of a simulated time constant, measured by a second run where the fit's
allowance for it is not to be trusted.

A run from a finite nutation theta grows at r(theta) = r0 (1 + k theta^2 + ...), where r0 = 1/tau is
the small-amplitude rate that the linearisation describes. When a run's amplitude changes too little
to fit k (slosh_pin.fit.AMPLITUDE_LEVER), the fit allows AMPLITUDE_ALLOWANCE theta^2 of r0 for it
(|k| <= 100 /rad^2, measured on the bundled models and generated stacks, where a slosh body swings
by about the nutation angle or less). A slosh body held far from neutral (pulled or tipped to a
deflected pose, near a resonance) can swing 3 to 180 times the nutation angle, and there k reaches
1e4-1e6 /rad^2 (measured over 16x in amplitude: a clean theta^2 law, docs/performance.md). At the
default 0.02 deg that is 0.1-30 % of 1/tau, found 4-20 standard errors off with the allowance.

So the swing is measured from the run itself (:func:`slosh_gain`), and above GAIN_LIMIT the time
constant comes from two runs, from theta_1 and theta_2 = SECOND_START theta_1, extrapolated to zero
amplitude along the theta^2 law (:func:`extrapolate`):

    r0 = (r2 th1 - r1 th2) / (th1 - th2),      th_i: the mean theta^2 over run i's fit window,

with the standard error of that combination of the two fits' own (their allowances left out), and
the next order's term added: k2 theta1^2 theta2^2 with k2 ~ k^2, i.e. |(r1 - r0)(r2 - r0) / r0|. Only
the simulated histories enter (never the linearisation): simulate stays the independent check.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .fit import STOP_SIGMAS, Fit

#: Above this slosh gain (:func:`slosh_gain`) a default simulated time constant measures its
#: finite-amplitude bias with a second run instead of allowing for it. Measured: 0.08-0.71 on the
#: bundled models and the benchmark's kinds, above 2 on 5 % of 216 random stacks (above 3 on 1 %); every
#: miss beyond 3 standard errors among 1,123 stacks pulled or tipped far from neutral had a gain of
#: 3.3 or more, and stacks of gain 2-3 had k up to 3e3 /rad^2.
GAIN_LIMIT = 2.0
#: The second run starts from this fraction of the first's nutation (its theta^2: a quarter): far
#: enough to tell the theta^2 term, near enough that the energy Q (which scales as theta^2) stays well
#: above rounding on slow stacks.
SECOND_START = 0.5


def slosh_gain(history, fit: Fit, frequency_rad_s: float) -> float:
    """How far the slosh bodies swing per radian of nutation over the fit window: the rms of the slosh
    joints' rates (rad/s, the largest joint's) over the body-frame nutation frequency times the rms
    nutation angle. A joint swinging sinusoidally by a per nutation theta reads a / (sqrt(2) theta).
    The rates vanish at the relative equilibrium, so no pose needs subtracting. 0 for a stack without
    slosh joints; NaN when the frequency is not a positive number."""
    if not (frequency_rad_s > 0 and math.isfinite(frequency_rad_s)):
        return math.nan
    rates = np.asarray(history.joint_rates)[_window(history, fit)]
    if rates.size == 0:
        return 0.0
    theta = math.sqrt(mean_square(history, fit))
    if not theta > 0:
        return math.nan
    swing = np.sqrt(np.mean(np.sum(rates * rates, axis=2), axis=0))  # per joint, rad/s
    return float(swing.max()) / (frequency_rad_s * theta)


def needs_second_run(fit: Fit, gain: float) -> bool:
    """True when the fit only allowed for its finite-amplitude bias (it could not fit it) and the slosh
    gain is above GAIN_LIMIT, where that allowance is not to be trusted."""
    return fit.amplitude_allowance > 0 and gain > GAIN_LIMIT


def own_error(fit: Fit) -> float:
    """The fit's standard error of 1/tau (1/s) without its finite-amplitude allowance."""
    return math.sqrt(max(fit.rate_err_per_s ** 2 - fit.amplitude_allowance ** 2, 0.0))


def _window(history, fit: Fit) -> np.ndarray:
    """The samples of ``history`` in the fit window [t_start, t_end] (a boolean mask)."""
    t = np.asarray(history.t)
    return (t >= fit.t_start) & (t <= fit.t_end)


def mean_square(history, fit: Fit) -> float:
    """The mean nutation angle squared (rad^2) over the fit window."""
    return float(np.mean(np.asarray(history.nutation)[_window(history, fit)] ** 2))


def second_precision(fit: Fit, precision: float) -> float:
    """The precision (STOP_SIGMAS standard errors over |1/tau|) the second run stops at so that the
    extrapolation meets ``precision``, given the first run's own error: with rho = SECOND_START^2 the
    extrapolated error is sqrt(e2^2 + rho^2 e1^2) / (1 - rho). Never below half of ``precision``."""
    rho = SECOND_START ** 2
    rate = abs(fit.rate_per_s)
    e1 = STOP_SIGMAS * own_error(fit) / rate if rate > 0 else math.inf
    room = ((1 - rho) * precision) ** 2 - (rho * e1) ** 2
    return max(math.sqrt(room) if room > 0 else 0.0, 0.5 * precision)


@dataclass(frozen=True)
class Extrapolation:
    """A time constant extrapolated to zero amplitude from two runs (module doc).

    nutation_deg: the rms nutation (deg) over each run's fit window; tau_s, tau_err_s: each run's
    time constant and standard error (s, the allowance left out); slosh_gain: the first run's
    (:func:`slosh_gain`); coefficient: k (1/rad^2), d ln(1/tau) / d theta^2 as measured; residual:
    the next order's term (1/s) in the extrapolated error; simulated_s: each run's length (s)."""
    nutation_deg: tuple
    tau_s: tuple
    tau_err_s: tuple
    slosh_gain: float
    coefficient: float
    residual: float
    simulated_s: tuple

    @property
    def bias(self) -> float:
        """The first run's finite-amplitude bias as a fraction of 1/tau: k theta_1^2."""
        return self.coefficient * math.radians(self.nutation_deg[0]) ** 2


def extrapolate(first: tuple, second: tuple, gain: float) -> tuple[Fit, Extrapolation]:
    """(Fit of the zero-amplitude rate, Extrapolation) from two runs' (Fit, History) (module doc). The
    Fit is the first's with its time constant, errors and amplitude terms replaced: tau_s and
    small_amplitude_tau_s the extrapolated one, amplitude_rate = r0 k, no allowance, and integration
    error and noise combined as the rates are."""
    (f1, h1), (f2, h2) = first, second
    r1, r2 = f1.rate_per_s, f2.rate_per_s
    a1, a2 = mean_square(h1, f1), mean_square(h2, f2)
    span = a1 - a2
    r0 = (r2 * a1 - r1 * a2) / span

    def combined(x1: float, x2: float) -> float:
        return math.hypot(a1 * x2, a2 * x1) / abs(span)

    residual = abs((r1 - r0) * (r2 - r0) / r0) if r0 else math.inf
    err = math.hypot(combined(own_error(f1), own_error(f2)), residual)
    k = (r1 - r2) / (r0 * span) if r0 else math.nan
    tau = math.inf if r0 == 0 else 1.0 / r0
    fit = replace(f1, tau_s=tau, small_amplitude_tau_s=tau, rate_err_per_s=err,
                  tau_err_s=err * tau * tau if r0 else math.inf, amplitude_rate=r0 * k, amplitude_allowance=0.0,
                  integration_error=combined(f1.integration_error, f2.integration_error),
                  integration_noise=combined(f1.integration_noise, f2.integration_noise))
    info = Extrapolation(
        nutation_deg=(math.degrees(math.sqrt(a1)), math.degrees(math.sqrt(a2))), tau_s=(f1.tau_s, f2.tau_s),
        tau_err_s=tuple(own_error(f) * f.tau_s ** 2 for f in (f1, f2)), slosh_gain=gain, coefficient=k,
        residual=residual, simulated_s=(float(h1.t[-1]), float(h2.t[-1])))
    return fit, info
