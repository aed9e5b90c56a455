"""Nutation time constant from a history: a least-squares line through log(nutation) vs time (the
paper's method), with an honest standard error and the start-up transient left out.

Two measures of the nutation are fitted. The paper's is the nutation angle (:func:`fit_time_constant`).
The default for a simulated history is the **energy nutation** (:func:`fit_energy`), whose log follows
its line far more closely: Q = E - w |H| - (E_s - w |H_s|) (J), the energy of the state less that of
the steady spin (E_s, |H_s|) at the same angular momentum, to first order in |H| - |H_s|. E - w |H| is
stationary at the relative equilibrium (the energy-momentum method: Simo, Lewis & Marsden 1991), so Q
is a quadratic form of the deviation from steady spin; |H| is constant along a run, so dQ/dt = dE/dt =
-(the dampers' dissipation), exactly. On the nutation mode Q is proportional to theta^2 and grows as
exp(2 t / tau), like the paper's angle squared; but where the angle of an elliptical coning (products of
inertia, an off-axis slug, several tanks) ripples by 1-6 % at twice the nutation frequency, Q is
conserved by the undamped motion and ripples only by O(damping / frequency): 1e-5 to 1e-3 on the
bundled models and generated stacks, so a few nutation periods fix the slope where the angle needed
hundreds of seconds. Its error has five parts: the block scatter (below), how far the slope over the
window's second half differs from the whole window's (a decaying start-up transient biases the earlier
part more), a bound on a transient too slow for that to see (:func:`transient_error`), the
finite-amplitude bias (fitted when the run's amplitude grew enough to tell, else allowed for), and the
integrator's own share of the rate, from the exact energy balance (:func:`integration_error`, when
the history records the dissipation).
What ripple log Q has is one tone: on the nutation mode Q = exp(2 t / tau) (A + B cos(2 w_n t + phi)),
so in log Q a sinusoid at twice the nutation frequency of constant amplitude B / A (measured: the
residual's spectrum is one peak at 2 w_n on every generated stack, 1e-4 to 3e-4 rms, nothing else
above 1e-6). The fit solves for it (:func:`ripple_tone`: its frequency from the history, never from
the linearisation) with the line; the block scatter then measures what is left, and a few nutation
periods fix the slope to 1e-5.

The residual of log(nutation) about its line is not white noise: it is a deterministic ripple at the
nutation and spin frequencies plus the slosh transients. An ordinary least-squares standard error
treats its thousands of correlated samples as independent and is too small by orders of magnitude. The
error reported here comes from BLOCKS equal blocks of the fit window instead: each block's mean of
log(nutation) averages the ripple over many of its periods, the block means are fitted by a line, and
their scatter about it gives the standard error of the slope (blocks far longer than the ripple's
periods are nearly independent). Finite amplitude biases the straight line too (the growth rate
depends on the nutation angle: d log(theta)/dt = 1/tau_0 + k theta^2 + ...): the fit also solves for
that (:func:`amplitude_integral`) and counts the difference between the plain and the
small-amplitude rate as a systematic error. tau_err_s combines both (root sum of squares).
tests/test_fit.py checks that it brackets the linear time constant on the bundled models and
generated stacks, and that it shrinks as a small-amplitude run lengthens.

The start-up transient: a run starts with the slosh bodies at rest, so the initial condition excites the
slosh modes; the fit starts once the slosh joints' rate relative to the nutation has settled (measured
from the history, :func:`settled_time`), and never before FIT_SKIP of the run.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import numpy.fft  # noqa: F401  (the tone search; numpy imports it lazily, 2 ms on a first fit)

from .errors import SloshModelError
from .so3 import cross3


@dataclass(frozen=True)
class Fit:
    """log(theta) = log(theta_0) + t / tau over [t_start, t_end] s (the paper's straight line); tau_s < 0
    means decaying.

    tau_err_s: its standard error (s), and rate_err_per_s that of 1/tau (1/s): the block-mean scatter
    and the finite-amplitude bias combined (module doc; inf when the window has too few samples for
    BLOCKS blocks); small_amplitude_tau_s: the fit of d log(theta)/dt = 1/tau + amplitude_rate theta^2
    (the limit the linearisation describes); rms_residual and ripple: rms and peak-to-peak of
    log(nutation) about the straight line (how well a line fits); blocks: their number; observable:
    the nutation measure fitted, "angle" (the paper's) or "energy" (:func:`fit_energy`); tone_rad_s: the
    frequency of the ripple the energy fit removed (:func:`ripple_tone`; NaN: none);
    amplitude_allowance: the part of rate_err_per_s (1/s) allowed for the finite-amplitude bias when the
    window could not fit it (AMPLITUDE_ALLOWANCE theta^2 of 1/tau; 0 when it was fitted);
    integration_error: the part (1/s) that is the integrator's own spurious growth, read from the
    energy balance (:func:`integration_error`; 0 without the check), and integration_noise its
    standard error (1/s: how much of it a short window's scatter can be)."""
    tau_s: float
    theta0: float
    t_start: float
    t_end: float
    rms_residual: float
    tau_err_s: float = math.inf
    rate_err_per_s: float = math.inf
    ripple: float = math.nan
    blocks: int = 0
    amplitude_rate: float = 0.0
    small_amplitude_tau_s: float = math.nan
    observable: str = "angle"
    tone_rad_s: float = math.nan
    amplitude_allowance: float = 0.0
    integration_error: float = 0.0
    integration_noise: float = 0.0

    @property
    def rate_per_s(self) -> float:
        return 0.0 if math.isinf(self.tau_s) else 1.0 / self.tau_s

    @property
    def relative_error(self) -> float:
        """Standard error of 1/tau over |1/tau| (the stopping rule's measure)."""
        rate = abs(self.rate_per_s)
        return self.rate_err_per_s / rate if rate > 0 else math.inf


#: The fit never starts before this fraction of the run (the bundled models' slosh modes decay in
#: seconds: their damping times are < 1 s, 13 s at the lowest damping of the Fig. 5 sweep).
FIT_SKIP = 0.1
#: ... nor after this fraction (a transient that has not settled by then is reported, not hidden)
FIT_SKIP_MAX = 0.5
#: blocks of the standard error, and the fewest samples a block may have
BLOCKS = 20
MIN_BLOCK_SAMPLES = 4
#: the transient has settled when every later block's slosh-rate-to-nutation ratio is within
#: SETTLED_RTOL of the final quarter's median
SETTLED_BLOCKS = 40
SETTLED_RTOL = 0.05


def _mean(x: np.ndarray) -> float:
    """x.mean() of a 1-D float array, bit for bit (the same pairwise sum, over n): without ndarray.mean's
    Python wrapper, ~6 us a call here, and the fit takes a dozen means at every stop-rule check."""
    return float(np.add.reduce(x)) / len(x)


def _median(x: np.ndarray) -> float:
    """The median of a 1-D array (np.median's first call imports numpy.ma: 8 ms); a NaN sorts last, so
    unlike np.median it does not propagate (the callers' arrays are finite)."""
    s = np.sort(x)
    n = len(s)
    return float(0.5 * (s[(n - 1) // 2] + s[n // 2]))


def settled_time(t: np.ndarray, nutation: np.ndarray, slosh_rates: np.ndarray) -> float:
    """When the start-up transient has died out (s): the first time from which the rms slosh-joint rate
    over the nutation angle stays within SETTLED_RTOL of its value over the last quarter of the run
    (block rms over SETTLED_BLOCKS blocks). A run without slosh joints settles at once."""
    rates = np.asarray(slosh_rates, float).reshape(len(t), -1)
    if rates.shape[1] == 0 or len(t) < 4 * SETTLED_BLOCKS:
        return float(t[0])
    ratio = np.sqrt(np.mean(rates * rates, axis=1)) / np.maximum(nutation, 1e-300)
    edges = np.linspace(t[0], t[-1], SETTLED_BLOCKS + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, SETTLED_BLOCKS - 1)
    count = np.maximum(np.bincount(idx, minlength=SETTLED_BLOCKS), 1)
    rms = np.sqrt(np.bincount(idx, ratio * ratio, SETTLED_BLOCKS) / count)
    final = _median(rms[-SETTLED_BLOCKS // 4:])
    off = np.abs(rms / final - 1.0) > SETTLED_RTOL if final > 0 else np.zeros(SETTLED_BLOCKS, bool)
    last_off = int(np.flatnonzero(off).max()) if off.any() else -1
    return float(edges[last_off + 1])


def amplitude_integral(t: np.ndarray, nutation: np.ndarray) -> np.ndarray:
    """S(t) = integral of theta^2 dt from t[0] (rad^2 s, trapezoids)."""
    th2 = nutation * nutation
    return np.concatenate(([0.0], np.cumsum(0.5 * (th2[1:] + th2[:-1]) * np.diff(t))))


def _regress(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least squares y = x beta: (beta, residuals)."""
    beta = np.linalg.lstsq(x, y, rcond=None)[0]
    return beta, y - x.dot(beta)


def _design(t: np.ndarray, s: np.ndarray, amplitude: bool) -> np.ndarray:
    cols = [np.ones_like(t), t - _mean(t)] + ([s - _mean(s)] if amplitude else [])
    return np.column_stack(cols)


def block_error(t: np.ndarray, s: np.ndarray, y: np.ndarray, amplitude: bool,
                blocks: int = BLOCKS) -> tuple[float, int]:
    """(standard error of the rate coefficient, blocks used) from the same regression on ``blocks``
    block means (module doc); inf when there are too few samples for blocks of MIN_BLOCK_SAMPLES."""
    nb = min(blocks, len(t) // MIN_BLOCK_SAMPLES)
    p = 3 if amplitude else 2
    if nb < p + 4:
        return math.inf, nb
    # np.linspace(t[0], t[-1], nb + 1) by its own arithmetic (its wrapper costs more than the arithmetic)
    edges = np.arange(nb + 1.0) * ((float(t[-1]) - float(t[0])) / nb) + float(t[0])
    edges[-1] = t[-1]
    idx = np.searchsorted(edges, t, side="right") - 1  # >= 0: t[0] is the first edge
    np.minimum(idx, nb - 1, out=idx)  # the last sample, on the last edge, ends the last block
    count = np.bincount(idx, minlength=nb)
    if np.any(count == 0):
        return math.inf, nb
    tb, yb = (np.bincount(idx, a, nb) / count for a in (t, y))
    if not amplitude:  # the straight line: its slope's standard error in closed form
        _, _, r = _line(tb, yb)
        dt = tb - _mean(tb)
        return math.sqrt(float(r.dot(r)) / (nb - p) / float(dt.dot(dt))), nb
    x = _design(tb, np.bincount(idx, s, nb) / count, amplitude)
    _, r = _regress(x, yb)
    try:
        cov = float(r @ r) / (nb - p) * np.linalg.inv(x.T @ x)
    except np.linalg.LinAlgError:
        return math.inf, nb
    return math.sqrt(max(float(cov[1, 1]), 0.0)), nb


def fit_time_constant(t: np.ndarray, nutation: np.ndarray, t_start: float | None = None,
                      t_end: float | None = None, slosh_rates: np.ndarray | None = None) -> Fit:
    """Fit log(nutation) over [t_start, t_end] and return the small-amplitude time constant with its
    standard error (module doc). Default t_start: FIT_SKIP of the run, or later when ``slosh_rates``
    (the history's joint rates) show the start-up transient lasting longer (:func:`settled_time`, at
    most FIT_SKIP_MAX of the run)."""
    t = np.asarray(t, float)
    nut = np.asarray(nutation, float)
    t_end = t[-1] if t_end is None else t_end
    if t_start is None:
        t_start = t[0] + FIT_SKIP * (t_end - t[0])
        if slosh_rates is not None and np.all(nut > 0):
            settled = settled_time(t, nut, slosh_rates)
            t_start = min(max(t_start, settled), t[0] + FIT_SKIP_MAX * (t_end - t[0]))
    sel = (t >= t_start) & (t <= t_end)
    if sel.sum() < 10 or np.any(nut[sel] <= 0):
        raise SloshModelError(f"cannot fit a time constant: {sel.sum()} usable samples in "
                              f"[{t_start:.6g}, {t_end:.6g}] s")
    ts, ys = t[sel], np.log(nut[sel])
    s = amplitude_integral(ts, nut[sel])
    (a0, rate), resid = _regress(_design(ts, s, False), ys)
    err_line, nb = block_error(ts, s, ys, False)
    beta, _ = _regress(_design(ts, s, True), ys)
    err_amp, _ = block_error(ts, s, ys, True)
    small = float(beta[1])
    # the straight line's error: its own scatter, and how far finite amplitude has moved it
    err = math.sqrt(err_line ** 2 + err_amp ** 2 + (rate - small) ** 2)
    tau = math.inf if rate == 0 else 1.0 / rate
    return Fit(float(tau), float(math.exp(a0 - rate * ts.mean())), float(t_start), float(t_end),
               float(np.sqrt(np.mean(resid**2))), float(err / rate**2) if rate else math.inf, float(err),
               float(resid.max() - resid.min()), nb, float(beta[2]),
               math.inf if small == 0 else 1.0 / small)


#: The energy fit starts this fraction of the way into the run (the start-up transient; what it leaves
#: is measured by the convergence term).
ENERGY_SKIP = 1.0 / 3.0
#: ... and needs this many samples in its window to give a finite error (6 blocks of 4: the fewest
#: block_error takes)
ENERGY_MIN_SAMPLES = 24
#: The stopping rule takes a first look at a run at this many samples (5 spins at 8 samples per spin;
#: the window from ENERGY_SKIP then has 27 samples, 6 blocks), if they span STOP_MIN_SPINS spins (40
#: samples at the default 8 per spin span 4.875): fewer leave the convergence term too few samples to
#: see a transient by. Its next look is at GIVE_UP_MIN_SAMPLES and on from there as before this first
#: look existed (slosh_pin.simulate.CHECK_GROWTH). On 238 random stacks at the defaults, 93 stop at
#: the first look (0.62x the simulated time): CPU 0.88-0.93x at the median in two paired runs (with the
#: chord search of slosh_pin.equilibrium), all within 2 standard errors (largest 1.15).
STOP_MIN_SAMPLES = 40
STOP_MIN_SPINS = 4.5
#: From this many samples on (the first check before the early look existed) the rule judges a run
#: whatever its sample rate, and may give up on it (out of reach, or its integrator's drift:
#: :func:`precise_enough`). An independent review of a first version, which could give up at 40 and
#: checked 1.2x on from there, found a 40-sample window's scatter read as drift (a stack with tau =
#: 7.9e5 s retried and ran 600 s where 64 samples had given a clean 20 s), a 0.3 deg rate start's
#: give-up with an error bar 30x too small, and runs going on 2-3x past where 64 had stopped them.
GIVE_UP_MIN_SAMPLES = 64
#: The finite-amplitude term is fitted when theta^2 changed by at least this factor over the window
#: (with less, its regressor is collinear with t: the bias is then below what the window can resolve).
AMPLITUDE_LEVER = 1.5
#: When the window cannot resolve the finite-amplitude bias (theta^2 changed by less than
#: AMPLITUDE_LEVER), the error allows for it: AMPLITUDE_ALLOWANCE theta^2 of 1/tau (theta in rad, the
#: window's rms). Measured |d ln(1/tau) / d theta^2| (tests/test_energy_fit.py): 0.7 /rad^2 on the Triana
#: pendulum, 1-14 /rad^2 on the bundled models and 8 generated stacks, 64 /rad^2 on a generated oblate
#: stack; 100 covers them all. At the default 0.02 deg that is 1.2e-5 of 1/tau; at 1 deg, 3 %. Where
#: the slosh bodies swing far more than the nutation angle (far from neutral: k up to 2e6) no allowance
#: holds: a default time constant then measures the bias with a second run (slosh_pin.amplitude).
AMPLITUDE_ALLOWANCE = 100.0
#: |Q| below this fraction of |E| is rounding, not nutation: the energy fit then declines (angle fit).
ENERGY_FLOOR = 1e-11
#: Safety factor of :func:`transient_error` (measured: the bound without it is 0.9-1.0x the actual bias
#: on oblate stacks whose light slosh damping outlasts the window, tests/test_energy_fit.py).
TRANSIENT_SAFETY = 2.0


def energy_deviation(history) -> np.ndarray | None:
    """Q(t) (J): the energy of each sample less that of the steady spin at its angular momentum (module
    doc), or None for a history without the steady reference (started from a given state, or an old
    file)."""
    e_s, h_s = getattr(history, "steady_energy", math.nan), getattr(history, "steady_momentum", math.nan)
    if not (math.isfinite(e_s) and math.isfinite(h_s)):
        return None
    hn = np.sqrt(np.einsum("ij,ij->i", history.momentum, history.momentum))
    return history.energy - history.w * hn - (e_s - history.w * h_s)


def _line(t: np.ndarray, y: np.ndarray) -> tuple[float, float, np.ndarray]:
    """y = intercept + rate t by least squares (centred for conditioning; closed form: the stopping
    rule fits at every check): (intercept at t = 0, rate, residuals)."""
    tm, ym = _mean(t), _mean(y)
    dt = t - tm
    sxx = float(dt.dot(dt))
    rate = float(dt.dot(y - ym)) / sxx if sxx > 0 else 0.0
    return ym - rate * tm, rate, y - ym - rate * dt


def slow_transient_gain(slowest_decay: float, rate: float, lag: float) -> float:
    """How much larger than the window-half difference the bias of a transient decaying at the
    slowest damped mode's rate can be (>= 1).

    A transient's share of Q changes relative to the nutation at -g, g = 2 (slowest_decay + rate); its
    slope bias scales by exp(-g lag) from the whole window to its second half, ``lag`` s later, so the
    whole window's bias is the measured difference over |1 - exp(-g lag)|: about 1 for transients of a
    few seconds, 1 / (|g| lag) for one that barely changes share in the window (a lightly damped tank,
    or on a decaying stack a mode that decays about as slowly as the nutation). When g < 0 the share
    grows (the mode outlasts a decaying nutation) and the same ratio holds; inf only at g = 0, where no
    window can separate the two."""
    if not math.isfinite(slowest_decay):
        return 1.0
    g = 2.0 * (slowest_decay + rate)
    change = abs(math.expm1(-g * lag))
    return max(1.0, 1.0 / change) if change > 0 else math.inf


def transient_error(t0: float, y0: float, t_start: float, t_end: float, rate: float,
                    intercept: float, slowest_decay: float, times: np.ndarray | None = None) -> float:
    """Bound (1/s) on the slope error a start-up transient still decaying in the window leaves.

    The transient's share of Q at the first sample (t0 s, y0 = log sqrt|Q(t0)|), eps0 =
    |Q(t0) / Q_line(t0) - 1| (the fitted line extrapolated back: from the history), decays relative
    to the nutation at g = 2 (slowest_decay + rate), slowest_decay the slowest damped mode's rate (1/s, the linearisation's
    :attr:`~slosh_pin.linear.LinearResult.slowest_decay`: like the step and the scheme, it only says
    how long the run must wait, never what tau is). Its largest share in the window, eps = eps0
    exp(-g (t_start - t0)) at the window's start (g > 0), or eps0 exp(|g| (t_end - t0)) at its end when
    g < 0 (on a decaying stack, a mode that outlasts the nutation: its share grows), bends log Q by eps
    / 2, so the window's slope is off by up to TRANSIENT_SAFETY eps min(|g| / 2, 1 / (t_end -
    t_start)). (An independent review found the earlier inf for g < 0 on decaying stacks whose
    estimate was right to 1e-5: runs went to the 10x decay limit and said "+/- inf".) The convergence
    term alone misses a slow transient: within a window much shorter than 1 / |g| its share barely
    changes, and the line stays straight.

    With the window's sample ``times``, the bound is also taken no larger than TRANSIENT_SAFETY
    sum_i |w_i| eps0 / 2 exp(-g (t_i - t0)), w_i = (t_i - mean t) / sum (t - mean t)^2 the
    least-squares slope's weights: the most a share inside that envelope (eps0 at t0, decaying at g)
    can move the fitted slope, whatever its phase inside it. Where the transient dies early in the
    window (g (t_end - t_start) >> 1) that is 3 eps / (g T^2) against the eps / T above, which is then
    the looser of the two by g T / 3: 3.7x on the benchmark's oblate stack, whose run stopped on this
    term alone. Both forms share two assumptions an independent review pointed out: eps0 is the
    share's value at t0, not its amplitude (a share crossing zero there reads small), and a cross term
    of the nutation with a slosh mode decays at g / 2, not g; on its 257 transient-prone stacks (2/3
    started on the transverse rate, which rings the slosh modes) the window-half and block terms still
    covered both: no run beyond 3 sigma, before or after."""
    if not math.isfinite(slowest_decay):
        return 0.0
    g = 2.0 * (slowest_decay + rate)
    eps0 = abs(math.expm1(2.0 * (y0 - (intercept + rate * t0))))
    eps = eps0 * math.exp(-g * ((t_start if g > 0 else t_end) - t0))
    bound = eps * min(0.5 * abs(g), 1.0 / max(t_end - t_start, 1e-300))
    if times is not None and len(times) > 2:
        dt = times - _mean(times)
        weights = np.abs(dt) / float(dt @ dt)
        envelope = 0.5 * eps0 * np.exp(-g * (times - t0))
        bound = min(bound, float(weights @ envelope))
    return TRANSIENT_SAFETY * bound


def integration_error(t: np.ndarray, q_dev: np.ndarray, power: np.ndarray, tone: float = math.nan,
                      with_noise: bool = False):
    """The integrator's own share of the fitted slope of log sqrt|Q| (1/s), read from the history;
    with_noise: (share, its standard error from the block means of the residual), the second saying
    how much of the first a short window's scatter can be.

    The dampers are the only sink, so dQ/dt = -P exactly (P = sum c omega^2, the recorded
    dissipation): d ln|Q| / dt = -P / Q, and r(t) = ln|Q(t)| - ln|Q(t0)| + integral of P / Q dt
    (trapezoids) is zero for an exact integration. Its fitted slope is the spurious growth the
    integrator adds to 2 / tau, independently of the fit: an error the block scatter cannot see (a
    smooth drift of Q, e.g. a slowly growing stack whose log Q changes by 1e-3 over the run, where a
    Q error of 1e-6 from the steps is 0.1% of the rate). The quadrature's own error oscillates with
    the nutation ripple (P / Q ripples at the same tone as log Q: ``tone``, rad/s, fitted out with the
    slope when given); it does not add a secular slope."""
    flux = -power / q_dev
    balance = np.concatenate(([0.0], np.cumsum(0.5 * (flux[1:] + flux[:-1]) * np.diff(t))))
    r = np.log(np.abs(q_dev / q_dev[0])) - balance
    if math.isfinite(tone):
        beta = _with_tone(t, r, tone)[1]
        slope = beta[1]
        r = r - beta[2] * np.cos(tone * t) - beta[3] * np.sin(tone * t)
    else:
        slope = _line(t, r)[1]
    share = 0.5 * abs(float(slope))
    if not with_noise:
        return share
    return share, 0.5 * block_error(t, t, r, False)[0]


#: The energy fit removes a tone only when the window holds at least this many of its periods (a slower
#: one is too close to the line itself to tell apart).
TONE_MIN_PERIODS = 3.0
#: Zero padding of the residual's spectrum that finds the tone (then refined by least squares).
TONE_PADDING = 4


def _with_tone(t: np.ndarray, y: np.ndarray, omega: float) -> tuple[float, np.ndarray]:
    """(residual sum of squares, coefficients (a, rate, c, s)) of y = a + rate (t - mean t) +
    c cos(omega t) + s sin(omega t) by least squares (:meth:`_ToneSearch.fit`)."""
    return _ToneSearch(t, y).fit(omega)


class _ToneSearch:
    """The residual sum of squares of line + tone as a function of omega, in closed form: the line is
    projected out of y once, and for the two tone columns only their Gram matrix and their products
    with the residual are needed (P the projection off the line, P r = r: c^T P c = c.c - (sum c)^2 / n
    - (tc.c)^2 / sxx, c^T P r = c.r), leaving a 2 x 2 solve (the search evaluates it ~10 times per
    fit; the stopping rule fits at every check)."""

    def __init__(self, t: np.ndarray, y: np.ndarray):
        self.t, self.y = t, y
        self.tm, self.ym = _mean(t), _mean(y)
        tc = t - self.tm
        self.sxx = float(tc.dot(tc))
        yc = y - self.ym  # centred first: tc.y would carry the mean times the rounding of sum(tc)
        self.ty = float(tc.dot(yc))
        self.r = yc - (self.ty / self.sxx) * tc
        self.rr = float(self.r.dot(self.r))
        self.n = len(t)
        self.basis = np.array((np.ones_like(t), tc, self.r)).T  # (1, t - mean t, residual) as columns
        self.cs = np.empty((2, len(t)))  # the tone's (cos, sin) columns at the omega evaluated
        # the views and buffer every evaluation writes and reads, made once
        self.phase, self.cos, self.sin, self.cs_t = np.empty(len(t)), self.cs[0], self.cs[1], self.cs.T

    def _gram(self, omega: float):
        """(c.1, c.tc, c.r, s.1, s.tc, s.r, and the projected Gram matrix g11, g12, g22, its det)."""
        phase, cs = np.multiply(omega, self.t, out=self.phase), self.cs
        np.cos(phase, out=self.cos)
        np.sin(phase, out=self.sin)
        (c1, ct, cr), (s1, st, sr) = cs.dot(self.basis).tolist()
        (cc, csd), (_, ss) = cs.dot(self.cs_t).tolist()
        n, sxx = self.n, self.sxx
        g11 = cc - c1 * c1 / n - ct * ct / sxx
        g12 = csd - c1 * s1 / n - ct * st / sxx
        g22 = ss - s1 * s1 / n - st * st / sxx
        return c1, ct, cr, s1, st, sr, g11, g12, g22, g11 * g22 - g12 * g12

    def rss(self, omega: float) -> float:
        _, _, cr, _, _, sr, g11, g12, g22, det = self._gram(omega)
        if det <= 1e-12 * g11 * g22:
            return self.rr
        return self.rr - (g22 * cr * cr - 2 * g12 * cr * sr + g11 * sr * sr) / det

    def fit(self, omega: float) -> tuple[float, np.ndarray]:
        """(rss, (a, rate, c, s)) of the least-squares line + tone at omega: the tone's coefficients from
        the 2 x 2 system on the line's residual, then the line of what they leave (Frisch-Waugh: the
        same solution as the four-column least squares, to rounding; tested against np.linalg.lstsq)."""
        c1, ct, cr, s1, st, sr, g11, g12, g22, det = self._gram(omega)
        if det <= 1e-12 * g11 * g22:  # the tone is the line's own shape: the minimum-norm solution
            x = np.column_stack((np.ones_like(self.t), self.t - self.tm, self.cos, self.sin))
            beta = np.linalg.lstsq(x, self.y, rcond=None)[0]
            r = self.y - x.dot(beta)
            return float(r.dot(r)), beta
        c, s = (g22 * cr - g12 * sr) / det, (g11 * sr - g12 * cr) / det
        rate = (self.ty - c * ct - s * st) / self.sxx
        a = self.ym - (c * c1 + s * s1) / self.n
        return max(self.rr - (c * cr + s * sr), 0.0), np.array((a, rate, c, s))


#: The tone's frequency search (:func:`minimize_on`) stops when it has the minimum to this fraction of a
#: padded bin (the golden-section search before it ran 24 steps: 1e-5 of a bin, in 26 evaluations;
#: Brent's parabolic steps reach the same in about 10 on these smooth, one-bin-wide minima).
TONE_XTOL = 1e-5
#: :func:`minimize_on`'s relative floor on its step (a few ulps of x, so that two trial points stay
#: distinct): fminbound's sqrt(eps) stopped the tone at 6e-5 of a bin on long windows, where omega is
#: thousands of bins (an independent review; the tone's residual resolves far finer steps than that).
MINIMIZE_RELATIVE = 1e-15
#: :func:`minimize_on` returns its best point after this many steps at the latest (never reached on a
#: smooth function: 60 golden-section steps alone shrink the interval by 1e-12).
MINIMIZE_MAXITER = 100


def minimize_on(f, lo: float, hi: float, xatol: float) -> float:
    """x in [lo, hi] minimising f, to xatol: Brent's method, golden-section steps with parabolic ones
    where they are safe (R. P. Brent, Algorithms for Minimization without Derivatives, 1973, ch. 5; the
    form of SciPy's ``fminbound``, whose import alone costs ~1 s of start-up here), with its relative
    term at MINIMIZE_RELATIVE instead of sqrt(eps)."""
    golden = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = lo, hi
    x = w = v = a + golden * (b - a)
    fx = fw = fv = f(x)
    d = e = 0.0
    for _ in range(MINIMIZE_MAXITER):
        xm = 0.5 * (a + b)
        tol1 = MINIMIZE_RELATIVE * abs(x) + xatol / 3.0
        tol2 = 2.0 * tol1
        if abs(x - xm) <= tol2 - 0.5 * (b - a):
            return x
        parabolic = False
        if abs(e) > tol1:  # a parabola through x, w, v
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            e_before, e = e, d
            if abs(p) < abs(0.5 * q * e_before) and q * (a - x) < p < q * (b - x):
                d = p / q
                parabolic = True
                u = x + d
                if u - a < tol2 or b - u < tol2:
                    d = tol1 if xm >= x else -tol1
        if not parabolic:  # a golden-section step into the larger part
            e = (a - x) if x >= xm else (b - x)
            d = golden * e
        u = x + (d if abs(d) >= tol1 else (tol1 if d >= 0 else -tol1))
        fu = f(u)
        if fu <= fx:
            if u >= x:
                a = x
            else:
                b = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v == x or v == w:
                v, fv = u, fu
    return x


@functools.lru_cache(maxsize=64)
def _hann(n: int) -> np.ndarray:
    """np.hanning(n), kept (read-only): the stopping rule fits windows of the same few lengths."""
    w = np.hanning(n)
    w.flags.writeable = False
    return w


def ripple_tone(t: np.ndarray, y: np.ndarray) -> tuple[float, float, float] | None:
    """(omega rad/s, c, s): the sinusoid c cos(omega t) + s sin(omega t) that, fitted together with a
    line, leaves y's smallest residual, among frequencies the window holds TONE_MIN_PERIODS periods of
    and the samples resolve (below Nyquist); None for too short a window. Found as the peak of the
    line residual's zero-padded, Hann-windowed spectrum, refined by Brent's search (:func:`minimize_on`)
    over one padded bin either side. t must be evenly spaced (a run's samples)."""
    n = len(t)
    span = float(t[-1] - t[0])
    if n < 16 or span <= 0:
        return None
    dt = span / (n - 1)
    search = _ToneSearch(t, y)
    m = TONE_PADDING * n
    spec = np.abs(np.fft.rfft(search.r * _hann(n), m))
    freqs = 2 * np.pi * np.fft.rfftfreq(m, dt)
    lowest = TONE_MIN_PERIODS * 2 * np.pi / span
    band = (freqs >= lowest) & (freqs < 0.95 * np.pi / dt)
    if not band.any():
        return None
    k = int(np.flatnonzero(band)[np.argmax(spec[band])])
    # Python floats for the search's scalar arithmetic (the same IEEE doubles as numpy's scalars, faster)
    peak, bin_width = float(freqs[k]), float(freqs[1])
    omega = minimize_on(search.rss, max(peak - bin_width, lowest), peak + bin_width, TONE_XTOL * bin_width)
    beta = search.fit(omega)[1]
    return omega, float(beta[2]), float(beta[3])


def nutation_frequency(history) -> float:
    """Body-frame nutation frequency (rad/s) of a :class:`~slosh_pin.history.History`: the rate of its
    transverse angular velocity's phase (from the history alone)."""
    ax = np.asarray(history.spin_axis, float)
    e1 = np.array(cross3(ax, np.array([1.0, 0, 0]) if abs(ax[0]) < 0.9 else np.array([0, 1.0, 0])))
    e1 /= np.linalg.norm(e1)
    e2 = np.array(cross3(ax, e1))
    om = history.v[:, 3:6]
    phase = np.unwrap(np.arctan2(om.dot(e2), om.dot(e1)))
    n0 = len(phase) // 10
    t = history.t[n0:] - history.t[n0:].mean()
    return float(abs(t.dot(phase[n0:])) / t.dot(t))  # the least-squares slope (np.polyfit: 0.1 ms more)


#: The coning ripple of log Q is at twice the body-frame nutation frequency. A window that holds less
#: than this many of its periods sees only part of one cycle, which a line takes for slope: neither the
#: tone (it needs TONE_MIN_PERIODS) nor the block scatter or the window halves (the arc is smooth) can
#: tell. The fit then allows for it (:func:`fit_energy`, ``nutation_rad_s``). An independent review's
#: oblate stack (tau = -37,796 s, w_n = 0.167 rad/s, 0.49 periods in its 9.2 s window) stopped 0.34%
#: off linear at 6.8 standard errors, with no warning; 36 of its 9,552 default runs had under one period.
UNRESOLVED_PERIODS = 1.0


def unresolved_ripple(ts: np.ndarray, qs: np.ndarray, ps: np.ndarray) -> float:
    """What part of a cycle of the ripple can move the fitted rate (1/s) by, where the window holds less
    than UNRESOLVED_PERIODS of it: the range of the instantaneous rate d(log sqrt|Q|)/dt = -P / (2 Q)
    over the window's samples (dQ/dt = -P exactly). The line's slope is an average of that rate with
    positive weights (the least-squares kernel), so it lies within the range, and a partial cycle
    leaves the window's average anywhere in it."""
    g = -0.5 * ps / qs
    return float(g.max() - g.min())


def fit_energy(t: np.ndarray, q_dev: np.ndarray, nutation: np.ndarray, t_start: float | None = None,
               t_end: float | None = None, energy_scale: float = 1.0,
               slowest_decay: float = math.inf, power: np.ndarray | None = None,
               nutation_rad_s: float = math.nan) -> Fit | None:
    """Fit log of the energy nutation sqrt(|Q|) (module doc) over [t_start, t_end] s (default: from
    ENERGY_SKIP of the run). nutation (rad) only scales the reported theta0 and the amplitude term to
    the nutation angle; slowest_decay (1/s): see :func:`transient_error` (inf: no such term). None when
    Q cannot serve: it changes sign or falls to rounding (``energy_scale``, J, times ENERGY_FLOOR) in the
    window (:func:`fit_history` then fits the angle). power (W): the recorded dissipation, for the
    integration check (:func:`integration_error`, part of the error); None: no such check. nutation_rad_s: the
    body-frame nutation frequency measured from the history (:func:`nutation_frequency`; NaN: not known):
    where the window holds less than UNRESOLVED_PERIODS of the ripple at twice it, with ``power`` the
    error allows for the part of a cycle it sees (:func:`unresolved_ripple`)."""
    t, q, nut = (np.asarray(a, float) for a in (t, q_dev, nutation))
    t_end = t[-1] if t_end is None else t_end
    t_start = t[0] + ENERGY_SKIP * (t_end - t[0]) if t_start is None else t_start
    sel = (t >= t_start) & (t <= t_end)
    if sel.sum() < 10:
        return None
    qs = q[sel]
    if not (np.all(qs > 0) or np.all(qs < 0)) or np.min(np.abs(qs)) <= ENERGY_FLOOR * abs(energy_scale):
        return None
    ts, raw = t[sel], 0.5 * np.log(np.abs(qs))
    kappa = _median(np.exp(2 * raw) / np.maximum(nut[sel], 1e-300) ** 2)  # |Q| per rad^2
    theta = np.exp(raw) / math.sqrt(kappa) if kappa > 0 else np.exp(raw)
    resid = _line(ts, raw)[2]  # how well a straight line alone fits (ripple, rms_residual)
    tone = ripple_tone(ts, raw)
    ys = raw - (tone[1] * np.cos(tone[0] * ts) + tone[2] * np.sin(tone[0] * ts)) if tone else raw
    intercept, rate, _ = _line(ts, ys)
    err_block, nb = block_error(ts, ts, ys, False) if sel.sum() >= ENERGY_MIN_SAMPLES else (math.inf, 0)
    late = ts >= 0.5 * (ts[0] + ts[-1])
    conv = abs(rate - _line(ts[late], ys[late])[1]) if late.sum() >= 5 else math.inf
    conv *= slow_transient_gain(slowest_decay, rate, 0.5 * (ts[-1] - ts[0]))
    y0 = 0.5 * math.log(max(abs(float(q[0])), 1e-300))
    if tone:
        y0 -= tone[1] * math.cos(tone[0] * float(t[0])) + tone[2] * math.sin(tone[0] * float(t[0]))
    parts = [err_block, conv, transient_error(float(t[0]), y0, float(t_start), float(t_end), rate, intercept,
                                              slowest_decay, ts)]
    integration = integration_noise = 0.0
    if power is not None:
        integration, integration_noise = integration_error(ts, qs, np.asarray(power, float)[sel],
                                                           tone[0] if tone else math.nan, with_noise=True)
        parts.append(integration)
        periods = nutation_rad_s * (float(t_end) - float(t_start)) / math.pi  # of 2 w_n in the window
        if periods < UNRESOLVED_PERIODS:
            parts.append(unresolved_ripple(ts, qs, np.asarray(power, float)[sel]))
    small, amp = rate, 0.0
    lever = (theta[-1] / theta[0]) ** 2
    if max(lever, 1.0 / lever) >= AMPLITUDE_LEVER:
        s = amplitude_integral(ts, theta)
        beta, _ = _regress(_design(ts, s, True), ys)
        small, amp = float(beta[1]), float(beta[2])
        parts += [block_error(ts, s, ys, True)[0], rate - small]
        allowance = 0.0
    else:
        allowance = abs(AMPLITUDE_ALLOWANCE * _mean(nut[sel] ** 2) * rate)
        parts.append(allowance)
    err = math.sqrt(sum(p * p for p in parts))
    a0 = _mean(np.log(theta)) - rate * _mean(ts)
    return Fit(math.inf if rate == 0 else 1.0 / rate, math.exp(a0), float(t_start), float(t_end),
               math.sqrt(_mean(resid ** 2)), float(err / rate ** 2) if rate else math.inf, float(err),
               float(resid.max() - resid.min()), nb, amp, math.inf if small == 0 else 1.0 / small, "energy",
               tone[0] if tone else math.nan, allowance, integration, integration_noise)


def fit_history(history, t_start: float | None = None, t_end: float | None = None,
                observable: str = "auto", slowest_decay: float = math.inf) -> Fit:
    """The time constant of a :class:`~slosh_pin.history.History`: the energy fit (:func:`fit_energy`)
    when the history has its steady reference and Q keeps one sign (``observable="auto"``, the default,
    or "energy"), else the paper's fit of the nutation angle (:func:`fit_time_constant`, whose start-up
    transient is timed from the joint rates; ``observable="angle"`` forces it). slowest_decay (1/s):
    the slowest damped mode's rate, for the energy fit's transient term (:func:`transient_error`;
    :func:`slosh_pin.timeconst.time_constant` passes the linearisation's)."""
    if observable not in ("auto", "energy", "angle"):
        raise SloshModelError(f"observable={observable!r}: choose auto, energy or angle")
    if observable != "angle":
        q = energy_deviation(history)
        power = getattr(history, "dissipation", None)
        fit = None if q is None else fit_energy(history.t, q, history.nutation, t_start, t_end,
                                                float(np.max(np.abs(history.energy))), slowest_decay, power,
                                                nutation_frequency(history) if power is not None else math.nan)
        if fit is not None:
            return fit
        if observable == "energy":
            raise SloshModelError(f"{history.source}: no energy fit: the history has no steady-spin "
                                  "reference, or Q changes sign or vanishes in the window")
    return fit_time_constant(history.t, history.nutation, t_start, t_end, history.joint_rates)


#: The stopping rule's confidence: a run stops when this many standard errors of 1/tau are within the
#: requested precision (2: the answer is within it at about 95 %, not at one standard error, ~68 %).
STOP_SIGMAS = 2.0


def out_of_reach(fit: Fit, rel_error: float, max_duration: float) -> bool:
    """True when no run of up to ``max_duration`` s can give ``rel_error``: the finite-amplitude allowance
    alone (STOP_SIGMAS of it) exceeds it, and at the fitted rate theta^2 cannot change AMPLITUDE_LEVER
    times across a window (the last 1 - ENERGY_SKIP of a run) within max_duration, which is what lets
    the fit solve for the amplitude term instead (an independent review: from 0.3 deg, 22 of 48 random
    stacks ran the whole 600 s for +/- 0.55%, their actual error 1e-5)."""
    rate = abs(fit.rate_per_s)
    if not (fit.amplitude_allowance > 0 and rate > 0):
        return False
    if STOP_SIGMAS * fit.amplitude_allowance <= rel_error * rate:
        return False
    needed = math.log(AMPLITUDE_LEVER) / (2.0 * rate * (1.0 - ENERGY_SKIP))
    return needed > max_duration


def integration_limited(fit: Fit, rel_error: float) -> bool:
    """True when the integrator's own measured drift alone (STOP_SIGMAS of it) exceeds ``rel_error``
    of 1/tau: a longer run at the same step tolerance cannot fix that (the drift is a slope, it does
    not average out), a tighter tolerance can (:func:`slosh_pin.timeconst.time_constant` then runs
    again at rtol / RTOL_TIGHTEN). An independent survey of 238 random stacks found it on a very slow
    stack (tau = 7e5 s, 1/tau = 1.4e-6 1/s): the integrator's 5e-4 of 1/tau sent the run to 600 s."""
    rate = abs(fit.rate_per_s)
    # what the drift is at least (STOP_SIGMAS of its own scatter below it): a short window's scatter on
    # a very slow stack (tau ~ 1e7 s) can read as a drift far above 1/tau; it shrinks as the run goes on
    drift = fit.integration_error - STOP_SIGMAS * fit.integration_noise
    return rate > 0 and STOP_SIGMAS * drift > rel_error * rate


def precise_enough(rel_error: float = 1e-3, slowest_decay: float = math.inf, max_duration: float = math.inf,
                   integration: bool = False, not_before: float = 0.0):
    """The stopping rule of a simulate-and-fit run, for ``simulate(stop=...)``: True once the fit of the
    samples so far (:func:`fit_history`, with ``slowest_decay``) has STOP_SIGMAS standard errors of
    1/tau within ``rel_error`` of 1/tau, or once that is out of reach of a run of ``max_duration`` s
    (:func:`out_of_reach`, or with ``integration`` :func:`integration_limited`: running on would not
    tighten it; judged from GIVE_UP_MIN_SAMPLES on). It judges nothing before STOP_MIN_SAMPLES
    samples, nor before GIVE_UP_MIN_SAMPLES unless they span STOP_MIN_SPINS spins, nor before
    ``not_before`` s of simulated time. ``stop.last``:
    (samples, fit) of its last fit, so the caller need not fit the same history again."""
    def stop(history) -> bool:
        n = len(history.t)
        early = n < GIVE_UP_MIN_SAMPLES
        spins = (history.t[-1] - history.t[0]) * history.w / (2 * math.pi) if n else 0.0
        if (n < STOP_MIN_SAMPLES or (early and 0 < spins < STOP_MIN_SPINS) or history.t[-1] < not_before
                or not np.all(history.nutation > 0)):
            return False
        try:
            fit = fit_history(history, slowest_decay=slowest_decay)
        except SloshModelError:  # too few usable samples yet
            return False
        stop.last = (n, fit)
        if STOP_SIGMAS * fit.relative_error <= rel_error:
            return True
        return not early and (out_of_reach(fit, rel_error, max_duration)
                              or (integration and integration_limited(fit, rel_error)))
    stop.last = (0, None)
    stop.min_samples, stop.give_up_samples = STOP_MIN_SAMPLES, GIVE_UP_MIN_SAMPLES
    return stop
