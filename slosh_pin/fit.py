"""Nutation time constant from a history: a least-squares line through log(nutation) vs time (the
paper's method), with an honest standard error and the start-up transient left out.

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

import math
from dataclasses import dataclass

import numpy as np

from .errors import SloshModelError


@dataclass(frozen=True)
class Fit:
    """log(theta) = log(theta_0) + t / tau over [t_start, t_end] s (the paper's straight line); tau_s < 0
    means decaying.

    tau_err_s: its standard error (s), and rate_err_per_s that of 1/tau (1/s): the block-mean scatter
    and the finite-amplitude bias combined (module doc; inf when the window has too few samples for
    BLOCKS blocks); small_amplitude_tau_s: the fit of d log(theta)/dt = 1/tau + amplitude_rate theta^2
    (the limit the linearisation describes); rms_residual and ripple: rms and peak-to-peak of
    log(nutation) about the straight line (how well a line fits); blocks: their number."""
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
    final = float(np.median(rms[-SETTLED_BLOCKS // 4:]))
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
    return beta, y - x @ beta


def _design(t: np.ndarray, s: np.ndarray, amplitude: bool) -> np.ndarray:
    cols = [np.ones_like(t), t - t.mean()] + ([s - s.mean()] if amplitude else [])
    return np.column_stack(cols)


def block_error(t: np.ndarray, s: np.ndarray, y: np.ndarray, amplitude: bool,
                blocks: int = BLOCKS) -> tuple[float, int]:
    """(standard error of the rate coefficient, blocks used) from the same regression on ``blocks``
    block means (module doc); inf when there are too few samples for blocks of MIN_BLOCK_SAMPLES."""
    nb = min(blocks, len(t) // MIN_BLOCK_SAMPLES)
    p = 3 if amplitude else 2
    if nb < p + 4:
        return math.inf, nb
    edges = np.linspace(t[0], t[-1], nb + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, nb - 1)
    count = np.bincount(idx, minlength=nb)
    if np.any(count == 0):
        return math.inf, nb
    tb, sb, yb = (np.bincount(idx, a, nb) / count for a in (t, s, y))
    x = _design(tb, sb, amplitude)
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


def fit_history(history, t_start: float | None = None, t_end: float | None = None) -> Fit:
    """:func:`fit_time_constant` of a :class:`~slosh_pin.history.History` (its joint rates time the
    start-up transient)."""
    return fit_time_constant(history.t, history.nutation, t_start, t_end, history.joint_rates)


def precise_enough(rel_error: float = 1e-3):
    """The stopping rule of a simulate-and-fit run, for ``simulate(stop=...)``: True once the fit of the
    samples so far has a standard error of 1/tau of at most ``rel_error`` of 1/tau."""
    def stop(t: np.ndarray, nutation: np.ndarray, slosh_rates: np.ndarray) -> bool:
        if len(t) < 4 * BLOCKS * MIN_BLOCK_SAMPLES or not np.all(nutation > 0):
            return False
        return fit_time_constant(t, nutation, slosh_rates=slosh_rates).relative_error <= rel_error
    return stop
