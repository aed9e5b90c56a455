"""The simulate-and-fit time constant's own uncertainty (issue 11): honest (it brackets the independent
linear time constant), shrinking as a run lengthens, and the default run stops on it."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import slosh_pin as sp
from slosh_pin.fit import (STOP_MIN_SAMPLES, block_error, fit_history, fit_time_constant, precise_enough,
                           settled_time)
from slosh_pin.history import History
from slosh_pin.timeconst import PRECISION, SIM_DURATION


def test_error_brackets_linear_on_the_bundled_models(bundled_time_constants):
    """Every bundled model's default simulate-and-fit (stopped by its own precision rule) is within two
    standard errors of the linear time constant, the error is at most PRECISION of tau, and the run
    stopped long before SIM_DURATION."""
    for name, res in bundled_time_constants.items():
        lin, sim = res["linear"], res["simulate"]
        fit, hist = sim.detail
        assert abs(sim.tau_s - lin.tau_s) <= 2 * sim.tau_err_s, (name, sim.tau_s, sim.tau_err_s, lin.tau_s)
        assert sim.tau_err_s <= PRECISION * abs(sim.tau_s) * 1.0001, name
        assert hist.t[-1] < SIM_DURATION / 5, name
        assert not sim.disagrees_with(lin)


def test_naive_ols_error_is_far_too_small(triana_slug):
    """Why blocks: the residual is a deterministic ripple, so the white-noise standard error of the slope
    over every sample is several times smaller than the block one and would not bracket the linear tau."""
    h = sp.simulate(triana_slug, 60, duration=60.0)
    fit = fit_history(h)
    sel = h.t >= fit.t_start
    t, y = h.t[sel], np.log(h.nutation[sel])
    resid = y - np.polyval(np.polyfit(t, y, 1), t)
    naive = math.sqrt(resid @ resid / (len(t) - 2) / ((t - t.mean()) @ (t - t.mean())))
    lin = sp.linearize(triana_slug, 60)
    assert abs(1 / fit.tau_s - 1 / lin.tau_s) > 3 * naive
    assert block_error(t, np.zeros_like(t), y, False)[0] > 3 * naive


def test_error_shrinks_as_a_small_amplitude_run_lengthens():
    """At 0.3 deg of nutation: the error falls ~10x from a 30 s to a 60 s run (the block scatter and the
    amplitude fit settle), then grows only slowly with the amplitude the nutation reaches (the
    finite-amplitude bias the error includes); every length brackets the linear tau."""
    sm = sp.load("fuse_burnout")
    lin = sp.linearize(sm, 60)
    h = sp.simulate(sm, 60, nutation_deg=0.3, duration=240.0, stop_growth=None)
    errs = []
    for t_end in (30.0, 60.0, 120.0, 240.0):
        m = h.t <= t_end
        f = fit_time_constant(h.t[m], h.nutation[m], slosh_rates=h.joint_rates[m])
        assert abs(f.tau_s - lin.tau_s) <= 2 * f.tau_err_s, (t_end, f.tau_s, f.tau_err_s)
        errs.append(f.tau_err_s)
    assert errs[1] < errs[0] / 10 and max(errs[1:]) < 2 * errs[1], errs


def test_settled_time_finds_the_transient():
    """A synthetic history whose slosh rate carries a start-up transient decaying as exp(-t / 5 s):
    settled once it is below 5% of the steady response, about 5 ln 10 = 11.5 s."""
    t = np.linspace(0, 200, 1601)
    nut = 0.02 * np.exp(t / 800)
    rates = (nut * (1 + 0.5 * np.exp(-t / 5)))[:, None] * np.array([[1.0, 0.5, 0.2]])
    assert 9.0 <= settled_time(t, nut, rates) <= 16.0  # blocks of 5 s
    assert fit_time_constant(t, nut, slosh_rates=rates).t_start == pytest.approx(20.0)  # FIT_SKIP wins
    slow = (nut * (1 + 0.5 * np.exp(-t / 15)))[:, None] * np.ones((1, 3))
    assert fit_time_constant(t, nut, slosh_rates=slow).t_start > 30.0


def _synthetic(t, nut, q=None):
    """A History of only what the fits read: angle nutation, and an energy deviation q (J) if given."""
    n = len(t)
    e = np.zeros(n) if q is None else np.asarray(q, float)  # w = 0: Q = E - E_s
    return History(t=t, nutation=nut, spin_rate=np.zeros(n), energy=e, momentum=np.ones((n, 3)),
                   linear_momentum=np.zeros((n, 3)), joint_angles=np.zeros((n, 0, 3)),
                   joint_rates=np.zeros((n, 0, 3)), q=np.zeros((n, 7)), v=np.zeros((n, 6)),
                   spin_axis=np.array([0, 0, 1.0]), joint_names=(), model="synthetic", source="synthetic",
                   w=0.0, dt=t[1] - t[0], integrator="none", steady_energy=math.nan if q is None else 0.0,
                   steady_momentum=math.nan if q is None else math.sqrt(3))


def test_exact_exponential_fits_exactly_and_stops():
    t = np.linspace(0, 400, 3201)
    nut = 0.01 * np.exp(t / 1000.0)
    f = fit_time_constant(t, nut)
    assert f.tau_s == pytest.approx(1000.0, rel=1e-9) and f.tau_err_s < 1e-6
    assert precise_enough(1e-3)(_synthetic(t, nut))
    few = STOP_MIN_SAMPLES - 1  # too few samples to judge, however clean
    assert not precise_enough(1e-3)(_synthetic(t[:few], nut[:few]))
    assert precise_enough(1e-3)(_synthetic(t[:few + 1], nut[:few + 1]))
    # the energy fit of the same growth: Q ~ -theta^2, with a 1 % ripple of the angle left out of Q
    q = -3.0 * nut ** 2
    f = fit_history(_synthetic(t, nut * (1 + 0.01 * np.sin(9.0 * t)), q))
    assert f.observable == "energy" and f.tau_s == pytest.approx(1000.0, rel=1e-9)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "slosh_pin.cli", "timeconst", *args],
                          capture_output=True, text=True)


def test_cli_reports_error_and_warns_on_disagreement():
    """A 5 s run (40 samples) is within its error bar of linear (the energy fit: 0.006% off); a 2 s run
    is too short for any error estimate: a warning on stderr and in the JSON."""
    r = _cli("triana_slug", "--method", "both", "--duration", "5", "--json", "--quiet")
    out = json.loads(r.stdout)
    sim = out["results"][1]
    assert sim["method"] == "simulate" and abs(sim["tau_s"] - 116.368) < 2 * sim["tau_err_s"] < 1.0
    assert "warning" not in out or not out["warning"]
    r = _cli("triana_slug", "--method", "both", "--duration", "2", "--json", "--quiet")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert "warning" in r.stderr and "too short" in out["warning"] and out["results"][1]["tau_err_s"] is None
    r = _cli("triana_slug", "--method", "simulate", "--quiet")
    assert r.returncode == 0 and " +/- " in r.stdout and "log(energy nutation)" in r.stdout
    tau, err = (float(x) for x in r.stdout.split("tau = ")[1].split(" s ")[0].split(" +/- "))
    assert abs(tau - 116.368) < 2 * err < 1e-3 * tau


def test_cli_refuses_what_linear_ignores():
    r = _cli("triana_slug", "--duration", "5")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "--duration only applies to --method simulate" in r.stderr
    with pytest.raises(sp.SloshModelError, match="only method='simulate'"):
        sp.time_constant(sp.load("triana_slug"), 60, "linear", duration=5.0)


def test_a_precision_the_run_cannot_reach_is_said(triana_slug):
    """The default run reaches 0.1% and says nothing more; a precision of 1e-7 is beyond what the slug's
    run reaches before its nutation has grown 10x, and the result says what it did reach instead of
    passing off a looser number as the requested one (CLI: stderr and the JSON's warning)."""
    ok = sp.time_constant(triana_slug, rpm=60, method="simulate")
    assert ok.warning == "" and 2 * abs(ok.tau_err_s / ok.tau_s) <= 1e-3
    short = sp.time_constant(triana_slug, rpm=60, method="simulate", precision=1e-7)
    rel = abs(short.tau_err_s / short.tau_s)
    assert 2 * rel > 1e-7 and f"+/- {200 * rel:.3g}% of tau (two standard errors)" in short.warning
    assert "requested 1e-05%" in short.warning
    r = _cli("triana_slug", "--method", "simulate", "--precision", "1e-7", "--json", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "requested 1e-05%" in json.loads(r.stdout)["warning"] and "requested" in r.stderr


def test_the_first_look_needs_its_spins_and_cannot_give_up():
    """The rule's first look (STOP_MIN_SAMPLES = 40 samples) judges only a window that spans
    STOP_MIN_SPINS spins, and only says "done": giving up (here: out of reach, the finite-amplitude
    allowance of a 1.15 deg run, 100 theta^2 = 4% of 1/tau, which theta cannot outgrow within 600 s at
    tau = 1e4 s) waits for GIVE_UP_MIN_SAMPLES = 64, where the first check used to be."""
    import dataclasses
    from slosh_pin.fit import GIVE_UP_MIN_SAMPLES, STOP_MIN_SPINS, out_of_reach
    t = np.arange(200) * 0.125  # 8 samples per spin at w = 2 pi rad/s
    clean = 0.0003 * np.exp(t / 300.0)
    big = 0.02 * np.exp(t / 1e4)

    def history(nut, n, w):
        return dataclasses.replace(_synthetic(t[:n], nut[:n], -3.0 * nut[:n] ** 2), w=w)
    w = 2 * math.pi
    assert (STOP_MIN_SAMPLES - 1) * 0.125 * w / (2 * math.pi) >= STOP_MIN_SPINS
    assert precise_enough(1e-3)(history(clean, STOP_MIN_SAMPLES, w))  # done at the first look
    slow = w * 0.7 * STOP_MIN_SPINS / ((STOP_MIN_SAMPLES - 1) * 0.125 * w / (2 * math.pi))
    assert not precise_enough(1e-3)(history(clean, STOP_MIN_SAMPLES, slow))  # 40 samples span 3.15 spins
    assert precise_enough(1e-3)(history(clean, GIVE_UP_MIN_SAMPLES, slow))  # at 64, as before
    stop = precise_enough(1e-3, max_duration=SIM_DURATION)
    assert not stop(history(big, GIVE_UP_MIN_SAMPLES - 1, w))
    assert out_of_reach(stop.last[1], 1e-3, SIM_DURATION)  # it would have given up, but not yet
    assert stop(history(big, GIVE_UP_MIN_SAMPLES, w))


def test_checks_after_the_first_look_are_where_they_were(triana_slug):
    """The run's checks: the first look at 40 samples, then 64 and on at CHECK_GROWTH (1.2x), the
    schedule before the first look existed: a run stops no later than it did."""
    from slosh_pin.simulate import CHECK_GROWTH
    seen = []

    def never(history):
        seen.append(len(history.t))
        return False
    never.min_samples, never.give_up_samples = 40, 64
    sp.simulate(triana_slug, 60, nutation_deg=0.02, duration=15.0, stop=never, stop_growth=None)
    expected = [40, 64]
    while int(expected[-1] * CHECK_GROWTH) + 1 <= 121:
        expected.append(int(expected[-1] * CHECK_GROWTH) + 1)
    assert seen == expected == [40, 64, 77, 93, 112]
