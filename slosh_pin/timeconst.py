"""Nutation time constant of a stack at a spin rate, by linearisation and/or by simulation.

``method="linear"``: eigenvalue of the nutation mode of the linearisation about steady spin
(:mod:`slosh_pin.linear`), milliseconds. ``method="simulate"``: the paper's way, simulate and fit
log(nutation) vs time (:mod:`slosh_pin.simulate`, :mod:`slosh_pin.fit`). tau is the time for the
nutation angle to grow by e; negative tau means the nutation decays (oblate stack).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, replace

import numpy as np

from .amplitude import SECOND_START, extrapolate, mean_square, needs_second_run, second_precision, slosh_gain
from .errors import SloshModelError
from .fit import STOP_SIGMAS, fit_history, integration_limited, nutation_frequency, out_of_reach, precise_enough
from .history import History
from .simulate import DEFAULT_RTOL, simulate_spin
from .spin import check_stable_spin
from .steady import SteadySpin
from .urdf import SloshModel

METHODS = ("linear", "simulate")

#: Longest simulated time (s) of a default method="simulate" run: it stops as soon as its own fit has
#: reached PRECISION (tens to a few hundred seconds on the bundled models and generated stacks), or
#: once the nutation has grown 10x; an explicit duration runs in full.
SIM_DURATION = 600.0
#: Default precision of a simulated time constant: a run stops once STOP_SIGMAS (2) standard errors of
#: 1/tau are within this fraction of |1/tau| (:attr:`slosh_pin.fit.Fit.relative_error`: block scatter,
#: start-up transient and finite amplitude).
PRECISION = 1e-3
#: Default initial nutation (deg) of a method="simulate" time constant. tau is a small-amplitude
#: property: the growth rate at a finite angle differs from it by O(theta^2), up to 64 theta^2 (rad) of
#: 1/tau on the stacks measured (2 % at 1 deg on a generated oblate stack, 0.04 % on the bundled models;
#: slosh_pin.fit.AMPLITUDE_ALLOWANCE), 2500x less at 0.02 deg. The energy fit's precision does not
#: suffer from a small start (its ripple is relative), and etd4's steps grow as the start shrinks: its
#: remainder N(z) is quadratic, so the step error relative to the deviation scales with the angle
#: (measured from 0.05 to 0.02 deg: 2.5x fewer steps on most of 15 stacks, 1.4-2.5x less time on the
#: slow ones; 0.82x the CPU at the median of 239 random stacks; taus within their error bars either
#: way). Below ~0.01 deg the tolerance's absolute floor (slosh_pin.simulate.ATOL_FRACTION) starts to
#: loosen the steps instead; on very slow stacks (tau > ~1e8 s) rounding in the energy Q, whose share
#: scales as 1 / theta^2, keeps a run from 0.1% (it warns).
NUTATION_DEG = 0.02
#: How a default time-constant run starts: "mode", on the linearisation's nutation mode (the slosh modes
#: not rung, so no start-up transient to wait out: a lightly damped tank's would last minutes), or
#: "rate", the paper's transverse rate on the rigid stack (:data:`slosh_pin.simulate.STARTS`).
START = "mode"
#: Fewest samples per spin a simulated time constant takes (Nyquist for the ripple of log Q, at twice
#: the body-frame nutation frequency, which is below twice the spin rate; an independent review found
#: the integration check aliased to a 200% error at 1.2 samples per spin).
MIN_SAMPLES_PER_SPIN = 4.0
#: A default run whose integrator's own measured drift alone exceeds the precision (a very slow stack:
#: :func:`slosh_pin.fit.integration_limited`) stops and is run again at rtol / RTOL_TIGHTEN, up to
#: RTOL_RETRIES times (etd4's local error is O(h^5): an 8x tighter tolerance halves the step, 16-32x
#: less drift; at rtol / 64, below slosh_pin.simulate.ETD_TIGHTEST_RTOL, "auto" runs rk8, order 8, its
#: steps within a sample interval). The last try runs as any other, to its precision or the duration
#: limit; after a tightening that did not cut the drift DRIFT_CUT-fold (then it is not the
#: integrator's: rounding on a stack with tau ~ 1e7 s), it goes back to the tolerance before it. A run
#: with an explicit rtol, dt or duration is not re-run.
RTOL_TIGHTEN = 8.0
RTOL_RETRIES = 2
DRIFT_CUT = 4.0
#: Options only method="simulate" reads (a linear time constant refuses them rather than ignore them).
SIMULATE_ONLY = ("nutation_deg", "duration", "precision", "dt", "integrator", "rtol", "samples_per_spin",
                 "stop_growth", "q0", "v0", "start")


@dataclass(frozen=True)
class TimeConstant:
    """tau_s (s, negative = decaying) and the body-frame nutation frequency (rad/s) by one method.

    tau_err_s: its standard error (s): for "linear" the eigenvalue's rounding error bound, for
    "simulate" the fit's (:class:`slosh_pin.fit.Fit`); ripple: for "simulate", the peak-to-peak residual
    of log(nutation) about the fitted line (0 for "linear"); rtol: for "simulate", the step tolerance
    the run used (NaN: a fixed dt, or "linear"); amplitude: for "simulate", the
    :class:`~slosh_pin.amplitude.Extrapolation` when the slosh bodies swing so far per nutation angle
    that tau comes from two runs extrapolated to zero amplitude (None: one run; detail then has the
    first run's history and the extrapolated fit)."""
    method: str
    rpm: float
    tau_s: float
    frequency_rad_s: float
    detail: object = None
    tau_err_s: float = math.nan
    ripple: float = 0.0
    warning: str = ""
    rtol: float = math.nan
    amplitude: object = None

    def disagrees_with(self, other: "TimeConstant", k: float = 2.0) -> bool:
        """True when the two time constants differ by more than k times their combined standard error."""
        err = math.hypot(self.tau_err_s, other.tau_err_s)
        return not abs(self.tau_s - other.tau_s) <= k * err


class NoGrowthToFit(SloshModelError):
    """method="simulate" refused because the linear nutation growth rate is zero to rounding
    (:func:`no_growth`); ``reason``: the message without the model's source."""

    def __init__(self, source: str, reason: str):
        super().__init__(f"{source}: {reason}")
        self.source, self.reason = source, reason

    def __reduce__(self):  # (a study's worker process sends it back pickled)
        return NoGrowthToFit, (self.source, self.reason)


def no_growth(lin) -> bool:
    """True when a linearisation's nutation growth rate 1/tau is zero within its rounding bound: tau
    infinite, or its error bar as large as it. Then nothing dissipates energy along the nutation: no
    damper at all (energy is conserved exactly), or dampers only on axes the nutation does not move. Not
    the same as "no damping": a stack spun about its minor axis can grow without any (an undamped slosh
    mode coupled to the nutation, a conservative instability; an independent review found 3 of 175
    random undamped stacks so), and then the linear tau is finite and a simulation runs."""
    return not math.isfinite(lin.tau_s) or not (lin.tau_err_s < abs(lin.tau_s))


def time_constant(sm: SloshModel, rpm: float = 60.0, method: str = "linear", **sim_options) -> TimeConstant:
    """Nutation time constant at ``rpm`` by ``method`` ("linear" or "simulate").

    For "simulate": ``nutation_deg`` initial nutation (default :data:`NUTATION_DEG`), ``duration`` s
    (default: stop once the fit has two standard errors of 1/tau within ``precision`` of it, default
    :data:`PRECISION`, within :data:`SIM_DURATION`), other options passed to
    :func:`slosh_pin.simulate.simulate` (dt, integrator: "auto" picks etd4 for these small-amplitude,
    error-controlled runs unless rtol <= 1e-5, rk8 otherwise, rtol, stop_growth, progress, start:
    default :data:`START`); the fit is the energy fit of
    :func:`slosh_pin.fit.fit_history`. "linear" refuses those options (:data:`SIMULATE_ONLY`).

    Both methods work about the relative equilibrium :func:`slosh_pin.linear.linearize` settles on
    (docs/stability.md) and both refuse, with a SloshModelError, what has no nutation time
    constant: spin about the intermediate axis, a stack with no nutation, or steady spin that a slosh
    mode makes unstable (:meth:`slosh_pin.steady.SteadySpin.check_time_constant`). (``simulate``
    itself runs such stacks: it only shows what happens.) "simulate" also refuses (:class:`NoGrowthToFit`)
    a stack whose linear growth rate is zero to rounding (:func:`no_growth`): there is nothing to fit.
    """
    return time_constant_at(SteadySpin.from_rpm(sm, rpm), method, **sim_options)


def _linear(spin: SteadySpin, lin) -> TimeConstant:
    return TimeConstant("linear", spin.rpm, lin.tau_s, lin.frequency_rad_s, lin, lin.tau_err_s)


def time_constant_at(spin: SteadySpin, method: str = "linear", nutation_deg: float | None = None,
                     duration: float | None = None, precision: float | None = None,
                     **sim_options) -> TimeConstant:
    """:func:`time_constant` of a :class:`~slosh_pin.steady.SteadySpin`: its linearisation is made once
    and serves both the answer ("linear") and the check before a run ("simulate")."""
    check_stable_spin(spin.sm, spin.axes)
    if method not in METHODS:
        raise SloshModelError(f"method={method!r}: choose one of {', '.join(METHODS)}")
    lin = spin.check_time_constant()  # refuses what has no time constant, before any run
    if method == "simulate" and no_growth(lin):
        # (the fit would chase a rate of zero through rounding for SIM_DURATION s, then suggest a longer run)
        raise NoGrowthToFit(
            spin.sm.source, f"method='simulate' at {spin.rpm:g} rpm: the linearisation's nutation growth rate "
            f"is zero within its rounding bound (tau = {lin.tau_s:.3g} +/- {lin.tau_err_s:.3g} s): no damper "
            "acts on the nutation (none in the stack, or none on an axis it moves), so there is no growth to fit "
            "(method='linear' reports it)")
    if method == "linear":
        # progress is display only: harmless to a linear time constant
        given = [k for k, v in (("nutation_deg", nutation_deg), ("duration", duration),
                                ("precision", precision), *sim_options.items())
                 if v is not None and k != "progress"]
        if given:
            raise SloshModelError(f"{spin.sm.source}: {', '.join(given)}: only method='simulate' uses "
                                  f"{'it' if len(given) == 1 else 'them'} (the linear time constant has no run)")
        return _linear(spin, lin)
    spins = sim_options.get("samples_per_spin")
    if spins is not None and not (isinstance(spins, numbers.Real) and not isinstance(spins, bool)
                                  and spins >= MIN_SAMPLES_PER_SPIN):
        raise SloshModelError(
            f"{spin.sm.source}: samples_per_spin={spins!r}: a simulated time constant needs at least "
            f"{MIN_SAMPLES_PER_SPIN:g} (the fitted ripple is at twice the body-frame nutation frequency, "
            "up to twice the spin rate: fewer samples fold it into the fitted slope and its error)")
    if precision is not None and not 0 < precision < 1:
        raise SloshModelError(f"{spin.sm.source}: precision={precision!r}: must be in (0, 1)")
    target = precision or PRECISION
    nutation = NUTATION_DEG if nutation_deg is None else nutation_deg
    sim_options.setdefault("start", START)
    chosen = sim_options.get("dt") is None and sim_options.get("rtol") is None
    if chosen:
        # error-controlled steps (etd4 from a small start or on a stiff stack, adaptive rk8 elsewhere)
        sim_options["rtol"] = DEFAULT_RTOL
    fit, hist, ran = _fitted_run(spin, lin, nutation, duration, target, chosen, dict(sim_options))
    rtol = ran[-1]  # the first run's last
    frequency = nutation_frequency(hist)
    gain = slosh_gain(hist, fit, frequency)
    amplitude, unmeasured = None, ""
    if needs_second_run(fit, gain):
        # the allowance for the finite-amplitude bias is not to be trusted at this swing: measure it,
        # over a window no shorter than the first (a second run left to stop on its own rule stopped at
        # 6.3 s where the first took 41 s, on a slow beat neither window could see: docs/performance.md)
        # and no longer than SECOND_LONGEST times it; a growing stack's second run can outgrow the first's
        # amplitude (an independent review: 443 s against 19 s, the lever inverted, 5 sigma off): it
        # serves only while its amplitude stays well below the first's (LEVER_MAX)
        first_s = float(hist.t[-1])
        options = dict(sim_options, rtol=rtol) if chosen else dict(sim_options)
        second = _fitted_run(spin, lin, SECOND_START * nutation,
                             duration, second_precision(fit, target), chosen, options, not_before=first_s,
                             longest=min(SIM_DURATION, SECOND_LONGEST * first_s))
        fit2, hist2, ran2 = second
        ran += ran2
        second_ms = mean_square(hist2, fit2)  # rad^2
        if second_ms <= LEVER_MAX * mean_square(hist, fit):
            fit, amplitude = extrapolate((fit, hist), (fit2, hist2), gain)
        else:
            unmeasured = (f"the slosh bodies swing {gain:.3g} times the nutation angle, and the second run "
                          f"meant to measure the finite-amplitude bias (from {SECOND_START * nutation:.3g} deg) "
                          f"grew to {math.degrees(math.sqrt(second_ms)):.3g} deg, too near the "
                          "first's: this tau's error bar allows for that bias only as near neutral, where "
                          "the swing is smaller")
    # the re-runs' tightest rtol (each re-run changes it; a second run starts at the first's last)
    rtols = [r for r in ran if r is not None]  # (None: a fixed step)
    tightest = min(rtols) if len(set(rtols)) > 1 else None
    short = (precision_shortfall(fit, hist, target, tightest, sim_options.get("dt") is not None, amplitude)
             if duration is None else "")
    short = "; ".join(filter(None, (short, unmeasured)))
    return TimeConstant("simulate", spin.rpm, fit.tau_s, frequency, (fit, hist), fit.tau_err_s, fit.ripple,
                        short, math.nan if rtol is None else float(rtol), amplitude)


#: The second run of an amplitude extrapolation (slosh_pin.amplitude) stops by this many times the
#: first's length at the latest ...
SECOND_LONGEST = 8.0
#: ... and serves only while its window's mean theta^2 is at most this fraction of the first's (a
#: quarter on a stack that neither grows nor decays much in the window); else the first run stands.
LEVER_MAX = 0.5


def _fitted_run(spin: SteadySpin, lin, nutation: float, duration: float | None, target: float, chosen: bool,
                sim_options: dict, not_before: float = 0.0, longest: float = SIM_DURATION):
    """(fit, history, rtols run) of one simulated time constant from ``nutation`` deg: the stop rule at
    ``target`` (not before ``not_before`` s, within ``longest`` s) unless a ``duration`` is given, and
    with ``chosen``
    (the default step control) the re-runs at a tighter rtol (RTOL_TIGHTEN) while the integrator's
    own drift is what limits the fit. sim_options: simulate's (its rtol is changed in place)."""
    retry, drift, last, ran = 0, math.inf, not chosen, []
    while True:
        ran.append(sim_options.get("rtol"))
        stop = (precise_enough(target, lin.slowest_decay, longest, integration=not last, not_before=not_before)
                if duration is None else None)
        hist = simulate_spin(spin, nutation_deg=nutation, duration=longest if duration is None else duration,
                             stop=stop, **sim_options)
        done, fit = stop.last if stop is not None else (0, None)
        if done != len(hist.t):  # the run did not end on a check (the duration limit, a given duration)
            fit = fit_history(hist, slowest_decay=lin.slowest_decay)
        if last or stop is None or not integration_limited(fit, target):
            return fit, hist, ran
        # the integrator's drift, not the window, stopped this run: tighten; when the last tightening did
        # not cut the drift, it is not the integrator's (rounding, a transient's quadrature): the last
        # try goes back to the tolerance before it, which did as well for less
        helped = fit.integration_error * DRIFT_CUT <= drift
        retry, drift = retry + 1, fit.integration_error
        sim_options["rtol"] *= (1.0 / RTOL_TIGHTEN) if helped else RTOL_TIGHTEN
        last = retry >= RTOL_RETRIES or not helped


def precision_shortfall(fit, hist: History, precision: float, tightest: float | None = None,
                        dt_given: bool = False, amplitude=None) -> str:
    """"" when the fit's relative standard error is within ``precision``; else what the run reached and
    why it stopped (the duration limit, or the nutation's growth), so a number never hides its trust.
    tightest: the tightest rtol the default run already tried (it does not then suggest a smaller one);
    dt_given: the run had a fixed step (a smaller one is then what to pass, not rtol); amplitude: the
    :class:`~slosh_pin.amplitude.Extrapolation` the fit comes from, if any."""
    rel = abs(fit.tau_err_s / fit.tau_s) if fit.tau_s and math.isfinite(fit.tau_s) else math.inf
    if STOP_SIGMAS * rel <= precision:
        return ""
    change = hist.nutation[-1] / hist.nutation[0] if hist.nutation[0] > 0 else math.nan
    reached = (f"the fit reached +/- {100 * STOP_SIGMAS * rel:.3g}% of tau (two standard errors), not the "
               f"requested {100 * precision:.2g}%, in {hist.t[-1]:.4g} s of simulation (nutation changed "
               f"{change:.3g}x)")
    if amplitude is not None:
        a = amplitude
        reached += (f", extrapolated to zero amplitude from a second run from {a.nutation_deg[1]:.3g} deg "
                    f"({a.simulated_s[1]:.4g} s)")
        if a.residual > 0.5 * fit.rate_err_per_s or abs(a.bias) > 0.1:
            return (f"{reached}: the slosh bodies swing {a.slosh_gain:.3g} times the nutation angle, the "
                    f"finite-amplitude bias is {100 * a.bias:.2g}% of 1/tau at {a.nutation_deg[0]:.3g} deg and its "
                    "next order is most of the error: start from a smaller nutation for a tighter answer")
    if integration_limited(fit, precision):
        drift = (f"{reached}: the energy balance drifts by "
                 f"{100 * fit.integration_error / abs(fit.rate_per_s):.3g}% of 1/tau")
        if tightest is not None:
            return (f"{drift}, and step tolerances down to rtol = {tightest:.3g} did not cut it: it is not "
                    "the steps' error (at so slow a tau, rounding in the energy or the sampling of the "
                    "dissipation), so this tau is as good as its error bar")
        smaller = "dt" if dt_given else "rtol"
        return (f"{drift}, the integrator's own error (a longer run does not reduce it): pass a smaller "
                f"{smaller}")
    if out_of_reach(fit, precision, SIM_DURATION):
        return (f"{reached}: at {math.degrees(float(np.sqrt(np.mean(hist.nutation ** 2)))):.3g} deg the "
                f"allowance for the finite-amplitude bias (AMPLITUDE_ALLOWANCE theta^2 of 1/tau) alone "
                f"exceeds it, and this tau is too slow to fit that bias within {SIM_DURATION:g} s: start "
                f"from a smaller nutation (the default {NUTATION_DEG:g} deg) for a tighter answer")
    if amplitude is not None:
        # a longer run is not the cure here: the second run is capped (SECOND_LONGEST), and on a growing
        # stack a longer one climbs towards the first's amplitude and weakens the extrapolation's lever
        return (f"{reached}: the error is mostly the two runs' own (the slosh bodies swing "
                f"{amplitude.slosh_gain:.3g} times the nutation angle, so tau is extrapolated to zero amplitude "
                "from two runs, the second no more than SECOND_LONGEST times the first): compare with "
                "method='linear' (--method both) before relying on it")
    return f"{reached}: pass a longer duration for a tighter answer"


def time_constants(sm: SloshModel, rpm: float = 60.0, method: str = "both", **options) -> list[TimeConstant]:
    """:func:`time_constant` for "linear", "simulate" or "both" (a list, linear first), about one
    :class:`~slosh_pin.steady.SteadySpin`; with "both" the simulation's options go to it alone, and where
    the simulation is refused for want of growth (:class:`NoGrowthToFit`) the list holds the linear
    answer alone, that reason its warning."""
    spin = SteadySpin.from_rpm(sm, rpm)
    if method != "both":
        return [time_constant_at(spin, method, **options)]
    lin = time_constant_at(spin, "linear")
    try:
        return [lin, time_constant_at(spin, "simulate", **options)]
    except NoGrowthToFit as e:  # the linear answer stands, and says why there is no simulated one
        return [replace(lin, warning=e.reason)]
