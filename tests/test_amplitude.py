"""The finite-amplitude bias of a simulated time constant where slosh bodies swing far per nutation angle
(slosh_pin.amplitude): measured with a second run and extrapolated to zero amplitude, never allowed for.

The stack is an independent review's t15: three inverted pendulums (arms up) tipped 35-66 deg off the
axis by the spin at 90 rpm, Euler-angle springs just below the tipping stiffness. One light bob swings
about 15 times the nutation angle, and the growth rate follows r0 (1 + k theta^2) with k ~ 3e4 /rad^2
(session 7: fixed 60 s runs from 0.04 to 0.0025 deg), 300x the allowance of slosh_pin.fit.
"""
import json
import math

import numpy as np
import pytest

import slosh_pin as sp
from slosh_pin import amplitude
from slosh_pin.amplitude import GAIN_LIMIT, SECOND_START, extrapolate, slosh_gain
from slosh_pin.builder import Pendulum, core_for_totals, write_urdf
from slosh_pin.fit import AMPLITUDE_ALLOWANCE, Fit, fit_history
from slosh_pin.history import History
from slosh_pin.simulate import simulate
from slosh_pin.timeconst import nutation_frequency

RPM = 90.0


def _tipped_urdf(tmp_path) -> str:
    def pend(i, pivot, arm, mass, inertia, k, c):
        return Pendulum(f"p{i}_j", f"bob{i}", pivot, (0.0, 0.0, arm), mass, (inertia,) * 3, k, (c,) * 3)

    tanks = [pend(0, (0.02, 0.0, 0.386112738881), 0.0580991130094, 0.437144661407, 3.33873781164e-05,
                  (0.126987301247, 0.128157749047, 0.126987301247), 0.000222197871496),
             pend(1, (0.0, 0.0, 1.0928442569), 0.129980281993, 0.758095632639, 0.000346581738958,
                  (0.396544598629, 0.377548307148, 0.396544598629), 0.000779032772542),
             pend(2, (0.02, 0.0, 0.277572048138), 0.098218037308, 91.8586724547, 0.0444230974332,
                  (77.1321204669, 77.3333264298, 77.1321204669), 0.969246595965)]
    core = core_for_totals("core", 1500.0, (0.0, 0.0, 0.6), ((1100.0, 0, 0), (0, 1050.0, 0), (0, 0, 400.0)), tanks)
    text = write_urdf("tipped", core, tanks).replace("<slosh joint=", '<slosh spring="euler_xyz" joint=')
    path = tmp_path / "tipped.urdf"
    path.write_text(text)
    return str(path)


@pytest.fixture(scope="module")
def tipped(tmp_path_factory):
    sm = sp.load(_tipped_urdf(tmp_path_factory.mktemp("amp")))
    return sm, sp.time_constant(sm, RPM), sp.time_constant(sm, RPM, "simulate")


def _single(sm, nutation_deg, duration=60.0):
    """1/tau (1/s) and mean theta^2 (rad^2) of one run (no extrapolation): simulate, then the energy fit."""
    hist = simulate(sm, RPM, nutation_deg=nutation_deg, duration=duration, start="mode", rtol=1e-4)
    fit = fit_history(hist)
    sel = (hist.t >= fit.t_start) & (hist.t <= fit.t_end)
    return fit.rate_per_s, float(np.mean(hist.nutation[sel] ** 2)), fit


def test_a_far_swinging_slosh_body_is_extrapolated_to_the_linear_tau(tipped):
    sm, lin, sim = tipped
    a = sim.amplitude
    assert lin.detail.equilibrium.deflected and lin.tau_s > 0
    assert a is not None and a.slosh_gain > 3 * GAIN_LIMIT
    # the first run alone is off by far more than its own error bar (the allowance cannot cover it) ...
    first = abs(a.tau_s[0] - lin.tau_s) / a.tau_err_s[0]
    assert first > 4 and abs(a.tau_s[0] / lin.tau_s - 1) > 1e-3
    # ... the extrapolation to zero amplitude agrees with the linearisation within two standard errors
    assert abs(sim.tau_s - lin.tau_s) <= 2 * sim.tau_err_s and sim.warning == ""
    assert 2 * sim.tau_err_s / sim.tau_s <= 1e-3
    assert a.nutation_deg[1] == pytest.approx(SECOND_START * a.nutation_deg[0], rel=0.05)
    assert a.simulated_s[1] >= a.simulated_s[0]  # the second window is no shorter than the first


def test_a_fixed_step_run_is_extrapolated_too(tipped):
    """dt given (no step control, no rtol): the same two runs, and the same answer within its bar (an
    independent review found this path raised a TypeError)."""
    sm, lin, _ = tipped
    sim = sp.time_constant(sm, RPM, "simulate", dt=0.005, duration=20.0)
    assert sim.amplitude is not None and math.isnan(sim.rtol)
    assert abs(sim.tau_s - lin.tau_s) <= 2 * sim.tau_err_s


def _growing_urdf(tmp_path) -> str:
    """A review's t817: two pendulums tipped at 30 rpm, growing with tau = 327 s, whose second run, left
    to run on, grew past the first's amplitude (the lever inverted, 5 sigma off)."""
    tanks = [Pendulum("p0_j", "bob0", (0.02, 0.0, 0.427234168356), (0.0, 0.0, 0.178583816734), 70.6691232195,
                      (0.21807621222,) * 3, (21.6392355944, 17.3599490727, 0.0), (0.0551833184932,) * 3),
             Pendulum("p1_j", "bob1", (0.0, 0.0, 0.894285195342), (0.0, 0.0, -0.153375204421), 0.105388538379,
                      (0.000761372939283,) * 3, (0.0252208184149, 0.0299665188414, 0.0), (5.12654577269e-05,) * 3)]
    core = core_for_totals("core", 1500.0, (0.0, 0.0, 0.6), ((800.0, 0, 0), (0, 800.0, 0), (0, 0, 600.0)), tanks)
    path = tmp_path / "growing.urdf"
    path.write_text(write_urdf("growing", core, tanks))
    return str(path)


def test_a_growing_stacks_second_run_stays_below_the_first_amplitude(tmp_path):
    from slosh_pin.timeconst import LEVER_MAX, SECOND_LONGEST
    sm = sp.load(_growing_urdf(tmp_path))
    lin, sim = sp.time_constant(sm, 30.0), sp.time_constant(sm, 30.0, "simulate")
    a = sim.amplitude
    assert lin.tau_s > 0 and a is not None and a.slosh_gain > GAIN_LIMIT
    assert a.simulated_s[0] <= a.simulated_s[1] <= SECOND_LONGEST * a.simulated_s[0] + 1e-9
    assert a.nutation_deg[1] ** 2 <= LEVER_MAX * a.nutation_deg[0] ** 2
    assert abs(sim.tau_s - lin.tau_s) <= 2 * sim.tau_err_s


def test_the_measured_theta_squared_law_matches_independent_long_runs(tipped):
    """k from the default pair of runs against k from two fixed 60 s runs from 0.04 and 0.005 deg (a
    different pair of amplitudes and windows): the theta^2 law, not a fit artefact."""
    sm, lin, sim = tipped
    r1, a1, _ = _single(sm, 0.04)
    r2, a2, _ = _single(sm, 0.005)
    r0 = (r2 * a1 - r1 * a2) / (a1 - a2)
    k = (r1 - r2) / (r0 * (a1 - a2))
    assert k > 100 * AMPLITUDE_ALLOWANCE
    assert sim.amplitude.coefficient == pytest.approx(k, rel=0.15)
    assert 1 / r0 == pytest.approx(lin.tau_s, rel=2e-4)


def test_the_slosh_gain_is_a_small_amplitude_property(tipped):
    """The swing per nutation angle does not depend on the angle (linear motion), on a bundled model
    as on the tipped stack; the bundled models stay below the limit and take one run."""
    sm, _, _ = tipped
    triana = sp.models.load("triana_pendulum")
    for model, rpm in ((sm, RPM), (triana, 60.0)):
        gains = []
        for nut in (0.02, 0.005):
            hist = simulate(model, rpm, nutation_deg=nut, duration=30.0, start="mode", rtol=1e-4)
            gains.append(slosh_gain(hist, fit_history(hist), nutation_frequency(hist)))
        assert gains[1] == pytest.approx(gains[0], rel=0.02)
    assert gains[0] < GAIN_LIMIT
    assert sp.time_constant(triana, 60.0, "simulate").amplitude is None


def _fake(rate: float, theta: float, err: float) -> tuple[Fit, History]:
    t = np.linspace(0.0, 10.0, 11)
    z = np.zeros((11, 1, 3))
    hist = History(t, np.full(11, theta), t, t, np.zeros((11, 3)), np.zeros((11, 3)), z, z, np.zeros((11, 7)),
                   np.zeros((11, 6)), np.array([0, 0, 1.0]), ("j",), "m", "s", 1.0, 0.1, "etd4")
    allowance = AMPLITUDE_ALLOWANCE * theta ** 2 * rate
    fit = Fit(1 / rate, theta, 0.0, 10.0, 0.0, tau_err_s=math.hypot(err, allowance) / rate ** 2,
              rate_err_per_s=math.hypot(err, allowance), amplitude_allowance=allowance)
    return fit, hist


def test_the_extrapolation_is_exact_on_a_theta_squared_law_and_propagates_the_errors():
    """r(theta) = r0 (1 + k theta^2): the zero-amplitude rate and k come back exactly, and the error is
    the two fits' own (allowances left out) through r0 = (r2 th1 - r1 th2) / (th1 - th2), plus the next
    order's (r1 - r0)(r2 - r0) / r0."""
    r0, k, e = 1e-3, 3e4, 2e-8
    th1 = math.radians(0.02)
    th2 = SECOND_START * th1
    first, second = _fake(r0 * (1 + k * th1 ** 2), th1, e), _fake(r0 * (1 + k * th2 ** 2), th2, e)
    fit, info = extrapolate(first, second, 5.0)
    assert fit.rate_per_s == pytest.approx(r0, rel=1e-12)
    assert info.coefficient == pytest.approx(k, rel=1e-9)
    assert info.bias == pytest.approx(k * th1 ** 2, rel=1e-9)
    rho = SECOND_START ** 2
    own = e * math.sqrt(1 + rho ** 2) / (1 - rho)
    nxt = r0 * (k * th1 ** 2) * (k * th2 ** 2)
    assert fit.rate_err_per_s == pytest.approx(math.hypot(own, nxt), rel=1e-9)
    assert fit.amplitude_allowance == 0.0 and fit.small_amplitude_tau_s == fit.tau_s
    # the second run's precision leaves room for the first's error in the combination
    p2 = amplitude.second_precision(first[0], 1e-3)
    assert math.hypot(p2, rho * 2 * e / first[0].rate_per_s) <= (1 - rho) * 1e-3 + 1e-15


def test_the_cli_reports_the_extrapolation(tipped, capsys, tmp_path):
    from slosh_pin.cli import main
    path = _tipped_urdf(tmp_path)
    assert main(["timeconst", path, "--rpm", f"{RPM:g}", "--method", "simulate", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)["results"][0]
    ext = res["amplitude_extrapolation"]
    assert ext["slosh_gain"] > GAIN_LIMIT and len(ext["tau_s"]) == 2
    assert res["tau_s"] == pytest.approx(tipped[2].tau_s, rel=1e-9)
    assert main(["timeconst", path, "--rpm", f"{RPM:g}", "--method", "simulate"]) == 0
    assert "extrapolated to zero amplitude" in capsys.readouterr().out


def test_a_second_run_too_near_the_first_amplitude_is_not_used_and_says_so(tipped, monkeypatch):
    """The lever guard: a second run whose window's mean theta^2 is above LEVER_MAX of the first's (forced
    here by starting it from 0.9 of the first's nutation) would extrapolate on too short a lever; the
    first run stands, and the warning says its bar does not cover the finite-amplitude bias."""
    import importlib
    tc = importlib.import_module("slosh_pin.timeconst")
    monkeypatch.setattr(tc, "SECOND_START", 0.9)
    sm, lin, _ = tipped
    sim = sp.time_constant(sm, RPM, "simulate")
    assert sim.amplitude is None
    assert "second run meant to measure the finite-amplitude bias" in sim.warning
    # the first run's own answer, off as in the first test: the warning is what keeps it honest
    assert abs(sim.tau_s - lin.tau_s) > 3 * sim.tau_err_s


def test_the_second_run_reuses_the_first_runs_exponential_tables(tipped, monkeypatch):
    """The amplitude's second run has the same L and sample grid as the first, so etd4's phi-functions
    and step matrices come from the first run's tables (slosh_pin.steady.SteadySpin.exponential_tables):
    one phi-function evaluation of the grid for both runs instead of one each, and the same tau, bit
    for bit, as with a fresh table for every run."""
    from slosh_pin import expint
    from slosh_pin.steady import SteadySpin
    sm, _, shared = tipped
    assert shared.amplitude is not None  # two runs (the extrapolation)
    calls = []
    real = expint.phi_functions
    monkeypatch.setattr(expint, "phi_functions", lambda *a, **k: calls.append(1) or real(*a, **k))
    again = sp.time_constant(sm, RPM, "simulate")
    once = len(calls)
    monkeypatch.setattr(SteadySpin, "exponential_tables", lambda self, lin, grid: {})
    fresh = sp.time_constant(sm, RPM, "simulate")
    assert once >= 1 and len(calls) - once > once  # the fresh tables compute the grid's phi again
    assert again.tau_s == fresh.tau_s == shared.tau_s and again.tau_err_s == fresh.tau_err_s
