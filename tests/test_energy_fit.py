"""The energy fit of a simulated time constant (slosh_pin.fit, module doc): its observable obeys the
energy balance, ripples orders of magnitude less than the nutation angle, and the default
simulate-and-fit built on it agrees with the independent linear time constant, within its own error,
on generated stacks no other test contains; the finite-amplitude allowance covers the measured
O(theta^2) bias; and the run stays right when the exponential integrator is handed a wrong linear part
(simulate stays an independent check of linear)."""
import math

import numpy as np
import pytest

import slosh_pin as sp
import slosh_pin.simulate  # noqa: F401  (the module, for monkeypatching: sp.simulate is the function)
from slosh_pin.builder import Pendulum, Slug, core_for_totals, write_urdf
from slosh_pin.fit import AMPLITUDE_ALLOWANCE, STOP_SIGMAS, energy_deviation, fit_history
from slosh_pin.spin import initial_state
from slosh_pin.timeconst import PRECISION

SIM = __import__("sys").modules["slosh_pin.simulate"]


def _pendulum(name, angle_deg, r, z, mass, inertia, k, c, arm=0.12, drop=0.0):
    u = np.array([math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg)), 0.0])
    return Pendulum(f"{name}_pivot", name, tuple(r * u + [0, 0, z]), tuple(arm * u + [0, 0, -drop]), mass,
                    (inertia,) * 3, (k,) * 3, (c,) * 3)


def _stacks():
    """name: (URDF text, rpm). Own numbers: three unequal tanks at uneven angles on a core with
    products of inertia; an oblate core with two tanks (nutation decays); a slug 0.5 m off the spin
    axis beside a pendulum; two small bobs under heavy damping (c / I = 1500 1/s)."""
    z = 0.6
    three = [_pendulum("a", 10, 0.55, z, 45.0, 0.15, 8.0, 2.0), _pendulum("b", 140, 0.45, z + 0.2, 30.0, 0.1, 3.0, 1.2),
             _pendulum("c", 250, 0.6, z - 0.1, 25.0, 0.08, 12.0, 0.8, drop=0.04)]
    oblate = [_pendulum(n, a, 0.7, z, 70.0, 0.12, 15.0, 9.0) for n, a in (("a", 0), ("b", 180))]
    offaxis = [Slug("slug_pivot", "slug", (0.5, 0.1, z + 0.25), 70.0, 1.2, 6.0),
               _pendulum("p", 200, 0.4, z, 35.0, 0.1, 4.0, 2.5)]
    damped = [_pendulum(n, a, 0.5, z, 25.0, 0.04, 6.0, 60.0) for n, a in (("a", 30), ("b", 210))]
    cores = {"three_tanks_poi": (1300.0, ((1000.0, 35.0, -20.0), (35.0, 950.0, 25.0), (-20.0, 25.0, 380.0))),
             "oblate": (1100.0, (480.0, 500.0, 860.0)),
             "offaxis_slug": (1400.0, (1050.0, 1000.0, 390.0)),
             "damped_bobs": (1500.0, (1100.0, 1080.0, 400.0))}
    tanks = {"three_tanks_poi": three, "oblate": oblate, "offaxis_slug": offaxis, "damped_bobs": damped}
    rpm = {"three_tanks_poi": 50.0, "oblate": 28.0, "offaxis_slug": 55.0, "damped_bobs": 40.0}
    return {n: (write_urdf(n, core_for_totals("core", m, (0, 0, z), i, tanks[n]), tanks[n]), rpm[n])
            for n, (m, i) in cores.items()}


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    d = tmp_path_factory.mktemp("energy_fit")
    out = {}
    for name, (text, rpm) in _stacks().items():
        (d / f"{name}.urdf").write_text(text)
        out[name] = (sp.load(str(d / f"{name}.urdf")), rpm)
    return out


def test_energy_deviation_falls_by_the_dampers_dissipation(triana_pendulum):
    """dQ/dt = dE/dt = -sum c omega^2 (|H| is constant): Q's change over 20 s equals the integral of
    the dampers' power from the recorded joint rates (Simpson's rule on 64 samples per spin)."""
    h = sp.simulate(triana_pendulum, 60.0, duration=20.0, samples_per_spin=64, stop_growth=None)
    q = energy_deviation(h)
    c = np.array(triana_pendulum.joint("tank_pivot").damping)
    power = np.einsum("nj k,k,nj k->n".replace(" ", ""), h.joint_rates, c, h.joint_rates)
    n = (len(h.t) - 1) // 2 * 2  # an even number of intervals
    dt = h.t[1] - h.t[0]
    lost = dt / 3 * (power[0] + power[n] + 4 * power[1:n:2].sum() + 2 * power[2:n - 1:2].sum())
    assert q[n] - q[0] == pytest.approx(-lost, rel=1e-4)
    assert q[n] < q[0] < 0  # prolate: the nutation's Q is negative and grows in size as energy is lost


def test_energy_ripple_orders_below_the_angle_ripple(generated):
    """On elliptical coning (products of inertia, three unequal tanks) the nutation angle's log ripples
    by a percent; Q, conserved by the undamped motion, by 100x less: the fits agree within errors."""
    sm, rpm = generated["three_tanks_poi"]
    h = sp.simulate(sm, rpm, nutation_deg=0.1, duration=120.0, stop_growth=None)
    energy, angle = fit_history(h), fit_history(h, observable="angle")
    assert energy.observable == "energy" and angle.observable == "angle"
    assert angle.ripple > 100 * energy.ripple, (angle.ripple, energy.ripple)
    assert abs(energy.tau_s - angle.tau_s) <= 2 * math.hypot(energy.tau_err_s, angle.tau_err_s)
    assert energy.tau_err_s < angle.tau_err_s / 10


@pytest.mark.parametrize("name", ["three_tanks_poi", "oblate", "offaxis_slug", "damped_bobs"])
def test_default_simulate_agrees_with_linear_on_generated_stacks(generated, name):
    """The default simulate-and-fit (0.1 deg, etd4, stopped by its precision rule) on each generated
    kind: within two of its standard errors of linear (and so within PRECISION), its error within
    the stopping rule's, after under 2 minutes of simulated time."""
    sm, rpm = generated[name]
    lin = sp.time_constant(sm, rpm)
    sim = sp.time_constant(sm, rpm, "simulate")
    fit, hist = sim.detail
    assert fit.observable == "energy" and sim.warning == ""
    assert abs(sim.tau_s - lin.tau_s) <= 2 * sim.tau_err_s, (sim.tau_s, sim.tau_err_s, lin.tau_s)
    assert STOP_SIGMAS * sim.tau_err_s <= PRECISION * abs(sim.tau_s) * 1.0001
    assert abs(sim.tau_s / lin.tau_s - 1) < PRECISION
    assert hist.t[-1] < 120.0
    if name == "oblate":
        assert lin.tau_s < 0 and sim.tau_s < 0


@pytest.mark.parametrize("name", ["triana_pendulum", "oblate"])
def test_finite_amplitude_bias_is_theta_squared_and_allowed_for(generated, name):
    """The growth rate at a finite nutation moves from the linear one as theta^2 (1 deg: 4x the
    0.5 deg shift); its coefficient is within AMPLITUDE_ALLOWANCE, the error's allowance for it."""
    sm, rpm = (sp.load(name), 60.0) if name in sp.models.names() else generated[name]
    lin = sp.linearize(sm, rpm)
    shift = {}
    for deg in (1.0, 0.5):
        h = sp.simulate(sm, rpm, nutation_deg=deg, duration=60.0, stop_growth=None, rtol=1e-7)
        rate = 1.0 / fit_history(h, t_start=20.0).tau_s
        shift[deg] = (rate * lin.tau_s - 1.0, float(np.mean(h.nutation[h.t >= 20.0] ** 2)))
    assert shift[1.0][0] / shift[0.5][0] == pytest.approx(4.0, rel=0.2), shift
    coeff = abs(shift[1.0][0]) / shift[1.0][1]
    assert 0.05 < coeff < AMPLITUDE_ALLOWANCE, coeff


def test_a_wrong_linear_part_costs_steps_not_accuracy(triana_pendulum, monkeypatch):
    """etd4 is exact for its linear part L: handed an L 20% off (every entry scaled), its error
    control still brings the run's tau within its error of the linear one (the remainder F - L z
    carries the difference), so the simulated tau checks linear instead of echoing it."""
    lin = sp.time_constant(triana_pendulum, 60.0)
    right = sp.time_constant(triana_pendulum, 60.0, "simulate", integrator="etd4")
    real = SIM.deviation_matrix
    monkeypatch.setattr(SIM, "deviation_matrix", lambda a, xi: 0.8 * real(a, xi))
    wrong = sp.time_constant(triana_pendulum, 60.0, "simulate", integrator="etd4")
    assert wrong.detail[1].integrator == "etd4"
    assert abs(wrong.tau_s - lin.tau_s) <= 2 * wrong.tau_err_s, (wrong.tau_s, wrong.tau_err_s)
    assert abs(wrong.tau_s - right.tau_s) <= 2 * math.hypot(wrong.tau_err_s, right.tau_err_s)


def test_a_run_from_a_given_state_is_fitted_by_its_angle(triana_slug):
    """A run from the user's own (q0, v0) has no steady spin to measure Q from: the paper's fit of the
    angle serves, and still matches linear."""
    q0, v0 = initial_state(triana_slug, w=2 * math.pi, nutation_deg=1.0)
    h = sp.simulate(triana_slug, 60.0, duration=120.0, q0=q0, v0=v0)
    assert energy_deviation(h) is None
    fit = fit_history(h)
    assert fit.observable == "angle"
    assert abs(fit.tau_s - sp.linearize(triana_slug, 60.0).tau_s) <= 2 * fit.tau_err_s


def _light_slosh_oblate():
    """An oblate core (nutation decays, tau ~ -7000 s) with a well damped tank and a second tank whose
    damping (0.001 N m s/rad) lets its slosh mode decay only ~8x faster than the nutation."""
    z = 0.4
    tanks = [_pendulum("a", 0, 0.5, z - 0.1, 12.0, 0.03, 30.0, 7.0, arm=0.15),
             _pendulum("b", 125, 0.6, z, 10.0, 0.02, 20.0, 0.001, arm=0.2)]
    return write_urdf("light_slosh", core_for_totals("core", 800.0, (0, 0, z), (430.0, 445.0, 610.0), tanks), tanks)


def test_a_slow_slosh_transient_is_in_the_error(tmp_path):
    """(Found by review.) A start-up slosh transient decaying ~8x faster than an oblate stack's nutation
    barely bends log Q within a window: block scatter and the convergence term both miss it, and the
    fit alone is 0.25-0.5% off with an error bar 3-50x smaller (measured). The transient term (the
    history's own transient share, decaying at the slowest damped mode's rate) keeps the error honest,
    and the run says it fell short of the precision instead of stopping early."""
    path = tmp_path / "light_slosh.urdf"
    path.write_text(_light_slosh_oblate())
    sm = sp.load(str(path))
    lin = sp.linearize(sm, 30.0)
    assert lin.tau_s < 0 and lin.slowest_decay < 20 * abs(1 / lin.tau_s)
    sim = sp.time_constant(sm, 30.0, "simulate", start="rate")  # the paper's start rings the slosh
    fit, hist = sim.detail
    assert abs(sim.tau_s - lin.tau_s) <= 2 * sim.tau_err_s, (sim.tau_s, sim.tau_err_s, lin.tau_s)
    assert sim.warning and "two standard errors" in sim.warning
    blind = fit_history(hist, t_end=hist.t[len(hist.t) // 8])  # an early window without the term
    assert abs(blind.tau_s - lin.tau_s) > 2 * blind.tau_err_s, (blind.tau_s, blind.tau_err_s)
    # the default start, on the nutation mode, rings no slosh: the same stack is right, and says so
    default = sp.time_constant(sm, 30.0, "simulate")
    assert default.warning == "" and abs(default.tau_s / lin.tau_s - 1) < PRECISION
    assert abs(default.tau_s - lin.tau_s) <= 2 * default.tau_err_s


def test_the_mode_start_rings_no_slosh(generated):
    """Three unequal tanks: from the paper's start (a transverse rate on the rigid stack) the slosh
    modes ring and a 15 s run's fit is 5e-4 off; started on the nutation mode the same run is 20x
    closer. Both starts agree within their errors over a longer run: the run measures the dynamics,
    the start only decides how long it must wait."""
    sm, rpm = generated["three_tanks_poi"]
    lin = sp.linearize(sm, rpm)
    short, long = {}, {}
    for start in ("rate", "mode"):
        h = sp.simulate(sm, rpm, nutation_deg=0.05, duration=60.0, stop_growth=None, integrator="etd4",
                        start=start)
        short[start] = abs(fit_history(h, t_end=15.0).tau_s / lin.tau_s - 1)
        long[start] = fit_history(h)
    assert short["mode"] < short["rate"] / 5 and short["mode"] < 1e-4, short
    a, b = long["rate"], long["mode"]
    assert abs(a.tau_s - b.tau_s) <= 2 * math.hypot(a.tau_err_s, b.tau_err_s)


def test_a_history_file_keeps_the_reference_and_an_old_one_loads(triana_slug, tmp_path):
    """The steady-spin reference travels with a saved history (the energy fit of the file equals the
    run's); a file written before it existed loads with NaN and is fitted by its angle."""
    from slosh_pin.history import History
    h = sp.simulate(triana_slug, 60.0, nutation_deg=0.05, duration=30.0)
    h.save(tmp_path / "run.npz")
    back = History.load(tmp_path / "run.npz")
    assert back.steady_energy == h.steady_energy and fit_history(back).tau_s == fit_history(h).tau_s
    with np.load(tmp_path / "run.npz") as f:
        old = {k: f[k] for k in f.files if not k.startswith("steady_")}
    np.savez_compressed(tmp_path / "old.npz", **old)
    legacy = History.load(tmp_path / "old.npz")
    assert math.isnan(legacy.steady_energy) and fit_history(legacy).observable == "angle"


@pytest.mark.parametrize("start", ["mode", "rate"])
def test_a_nutation_that_is_not_a_number_is_one_line(triana_slug, start):
    with pytest.raises(sp.SloshModelError, match=r"nutation_deg='x': must be in"):
        sp.time_constant(triana_slug, 60.0, "simulate", nutation_deg="x", start=start)


def test_a_mode_start_that_moves_the_momentum_is_not_taken(triana_pendulum):
    """(Found by review.) The nutation mode moves |H| by theta^2 / 2 of itself (second order); a start
    vector with content along a neutral direction (here 3% of a spin-rate change) moves it at first
    order and would leave a permanent offset in Q: such a start is refused for the paper's."""
    from slosh_pin.steady import SteadySpin
    spin = SteadySpin.from_rpm(triana_pendulum, 60.0)
    q, v = spin.mode_state(0.05)
    h0 = np.linalg.norm(spin.dynamics.momentum(spin.equilibrium.q, spin.equilibrium.v)[1])
    h = np.linalg.norm(spin.dynamics.momentum(q, v)[1])
    assert abs(h / h0 - 1) == pytest.approx(0.5 * math.radians(0.05) ** 2, rel=0.02)
    lin = spin.linearize(refuse_unstable=False)
    x = lin.eigenvectors[:, lin.mode]
    nv = triana_pendulum.model.nv
    x[:nv] += 0.03 * np.linalg.norm(x) * spin.equilibrium.v / np.linalg.norm(spin.equilibrium.v)
    q_bad, v_bad = spin.mode_state(0.05)
    q_rate, v_rate = spin.initial_state(0.05)
    assert np.array_equal(q_bad, q_rate) and np.array_equal(v_bad, v_rate)


def test_ripple_tone_is_found_and_removed():
    """fit.ripple_tone on a synthetic log Q (a line, a 2e-4 tone at an off-grid frequency, 1e-7 noise):
    the frequency to 1e-5, the amplitude to 1e-3, and the slope with it removed 50x closer than the
    straight line's; on a line with noise alone, removing the 'tone' found moves the slope by less
    than the slope's own block error."""
    from slosh_pin.fit import _line, block_error, ripple_tone
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 12.0, 0.125)
    omega, rate = 7.9137, 2.9e-3
    base = 0.3 + rate * t + 1e-7 * rng.standard_normal(len(t))
    y = base + 2e-4 * np.cos(omega * t + 0.4)
    w, c, s = ripple_tone(t, y)
    assert w == pytest.approx(omega, rel=1e-5) and math.hypot(c, s) == pytest.approx(2e-4, rel=1e-3)
    removed = _line(t, y - c * np.cos(w * t) - s * np.sin(w * t))[1]
    assert abs(removed - rate) < abs(_line(t, y)[1] - rate) / 50  # measured 100x: the noise floor
    w0, c0, s0 = ripple_tone(t, base)
    plain = _line(t, base)[1]
    assert abs(_line(t, base - c0 * np.cos(w0 * t) - s0 * np.sin(w0 * t))[1] - plain) < block_error(t, t, base, False)[0]


@pytest.mark.parametrize("name", ["three_tanks_poi", "offaxis_slug"])
def test_the_coning_ripple_is_fitted_from_the_history(generated, name):
    """Elliptical coning: the energy fit's removed tone is at twice the nutation frequency (found from
    the history alone: 1e-3 of the linear frequency), and so 8 s of simulation give tau within two
    standard errors of linear and an error 10x below the straight line's block error alone."""
    from slosh_pin.fit import ENERGY_SKIP, block_error
    sm, rpm = generated[name]
    lin = sp.linearize(sm, rpm)
    h = sp.simulate(sm, rpm, nutation_deg=0.05, duration=8.0, rtol=1e-4, start="mode", stop_growth=None)
    fit = fit_history(h, slowest_decay=lin.slowest_decay)
    assert fit.tone_rad_s == pytest.approx(2 * lin.frequency_rad_s, rel=1e-3)
    assert abs(fit.tau_s - lin.tau_s) <= 2 * fit.tau_err_s
    sel = h.t >= ENERGY_SKIP * h.t[-1]
    ys = 0.5 * np.log(np.abs(energy_deviation(h)[sel]))
    line_only = block_error(h.t[sel], h.t[sel], ys, False)[0] * lin.tau_s
    assert fit.relative_error < line_only / 10, (fit.relative_error, line_only)


def test_a_mode_that_outlasts_a_decaying_nutation_leaves_a_finite_error(tmp_path):
    """(Found by review: "+/- inf" and a 300 s run, while the estimate was right to 1e-5.) An oblate
    stack whose lightly damped slug decays more slowly than its nutation (slowest_decay < |1/tau|): the
    transient's share of Q grows, and its bound is taken at the window's end, finite. The run stops on
    its precision rule within 30 s, without a warning, within two standard errors of linear."""
    tanks = [Slug("s0", "slug0", (0.47, -0.6, 1.0), 86.0, 1.4, 0.032, 18.0),
             Pendulum("p1", "bob1", (-0.17, 0.75, 0.87), (-0.03, 0.12, 0.06), 58.0, (0.04,) * 3, (1.0,) * 3,
                      (18.0,) * 3)]
    core = core_for_totals("core", 1500.0, (0.0, 0.0, 0.6), (640.0, 610.0, 1000.0), tanks)
    path = tmp_path / "outlasting.urdf"
    path.write_text(write_urdf("outlasting", core, tanks))
    sm = sp.load(str(path))
    for rpm in (90.0, 120.0):
        lin = sp.time_constant(sm, rpm)
        assert lin.tau_s < 0 and lin.detail.slowest_decay < 1 / abs(lin.tau_s) / 3
        run = sp.time_constant(sm, rpm, "simulate")
        assert run.warning == "" and run.detail[1].t[-1] < 30.0
        assert abs(run.tau_s - lin.tau_s) <= 2 * run.tau_err_s < PRECISION * abs(lin.tau_s)


def test_a_target_the_amplitude_allowance_rules_out_stops_early_and_says_why(triana_pendulum):
    """(Found by review: from 0.3 deg slow stacks ran the whole 600 s for +/- 0.55%.) At 0.3 deg the
    allowance alone (100 theta^2 of 1/tau) exceeds 0.1%; where tau (1.1e5 s at 20 rpm) is too slow for
    theta^2 to change 1.5x within 600 s, the run stops at its first check and the warning names the
    cause and the cure, the answer within its error; at 60 rpm (tau 1634 s) the amplitude term can be
    fitted in time, so the run goes on and meets the target."""
    lin = sp.time_constant(triana_pendulum, 20.0)
    slow = sp.time_constant(triana_pendulum, 20.0, "simulate", nutation_deg=0.3)
    assert slow.detail[1].t[-1] < 30.0 and abs(slow.tau_s - lin.tau_s) <= 2 * slow.tau_err_s
    assert "finite-amplitude bias" in slow.warning and "smaller nutation" in slow.warning
    fast = sp.time_constant(triana_pendulum, 60.0, "simulate", nutation_deg=0.3)
    assert fast.warning == "" and fast.detail[1].t[-1] > 100.0
    assert abs(fast.tau_s / sp.time_constant(triana_pendulum, 60.0).tau_s - 1) < PRECISION


def _very_slow_stack(tmp_path):
    """One lightly damped pendulum on a core spun at 130 rpm, nearly spherical in inertia with small
    products of inertia: tau = 7e5 s (1/tau = 1.4e-6 1/s), where etd4's spurious growth at the default
    rtol is 5e-4 of 1/tau (an independent survey's random stack 213, rebuilt here)."""
    from slosh_pin.builder import RigidPart
    core = RigidPart("core", 1093.15933306, (0.0373171532978, 0.0235709929852, 0.604628544934),
                     ((881.347481074, 7.16922320022, 1.1697104765), (7.16922320022, 767.562634184, 2.71218362321),
                      (1.1697104765, 2.71218362321, 524.473598134)))
    bob = Pendulum("p0", "bob0", (-0.133240923481, -0.464421841937, 0.517170972956),
                   (-0.0606220132031, -0.0480396847973, 0.0), 61.0865209192, (0.186009919951,) * 3,
                   (12.7183955226,) * 3, (0.00370026675549,) * 3)
    path = tmp_path / "very_slow.urdf"
    path.write_text(write_urdf("very_slow", core, [bob]))
    return sp.load(path), 130.14201594030953


def test_a_run_the_integrator_limits_is_run_again_at_a_tighter_rtol(tmp_path):
    """When the integrator's own measured drift alone exceeds the precision (fit.integration_limited:
    running longer cannot help), the default run stops at once and runs again at rtol / 8; the answer
    is then within 0.1% of linear with no warning, in under a tenth of the duration limit. With the
    user's rtol it is neither stopped nor re-run: it runs to the limit, and the warning names the
    drift and says to pass a smaller rtol."""
    from slosh_pin.fit import integration_limited
    from slosh_pin.simulate import DEFAULT_RTOL
    from slosh_pin.timeconst import RTOL_TIGHTEN
    sm, rpm = _very_slow_stack(tmp_path)
    lin = sp.time_constant(sm, rpm)
    assert lin.tau_s > 1e5
    given = sp.time_constant(sm, rpm, "simulate", rtol=DEFAULT_RTOL)
    fit = given.detail[0]
    from slosh_pin.timeconst import SIM_DURATION
    assert integration_limited(fit, PRECISION) and given.detail[1].t[-1] >= 0.99 * SIM_DURATION
    assert given.rtol == DEFAULT_RTOL and "the integrator's own error" in given.warning
    assert "pass a smaller rtol" in given.warning
    default = sp.time_constant(sm, rpm, "simulate")
    assert default.rtol <= DEFAULT_RTOL / RTOL_TIGHTEN and default.warning == ""
    assert default.detail[1].t[-1] < 0.1 * SIM_DURATION
    assert abs(default.tau_s / lin.tau_s - 1) <= PRECISION
    assert abs(default.tau_s - lin.tau_s) <= STOP_SIGMAS * default.tau_err_s
    assert STOP_SIGMAS * default.detail[0].integration_error <= PRECISION * abs(default.detail[0].rate_per_s)


def test_a_drift_that_tightening_does_not_cut_runs_to_the_limit(tmp_path):
    """An oblate stack with a nearly neutral nutation (tau = -2.9e9 s, 1/tau = 3.5e-10 1/s) reads a
    drift far above 1/tau in a short window that a tighter rtol does not cut (it is the window's
    scatter and rounding, not the integrator: it shrinks as the run goes on). After one tightening that
    did not help, the last try goes back to the default rtol and runs to the duration limit instead of
    stopping early with a +/- 200% answer (found by the survey that motivated integration_limited),
    and its error bar still covers linear."""
    from slosh_pin.builder import RigidPart
    from slosh_pin.timeconst import SIM_DURATION
    core = RigidPart("core", 967.12078169, (0.0266686000807, 0.0097890292378, 0.601123181099),
                     ((400.267383226, -0.888976322288, -0.321917819386), (-0.888976322288, 453.400801333, 0.310257078782),
                      (-0.321917819386, 0.310257078782, 780.700714503)))
    bob = Pendulum("p0", "bob0", (0.268670232729, -0.229418761147, 0.49769330119),
                   (0.054354906959, -0.0464139078234, 0.0), 10.6176017316, (0.0195093481915,) * 3,
                   (21.3222553366,) * 3, (0.0010482486781,) * 3)
    path = tmp_path / "neutral.urdf"
    path.write_text(write_urdf("neutral", core, [bob]))
    sm, rpm = sp.load(path), 13.55416973304319
    lin = sp.time_constant(sm, rpm)
    assert abs(lin.tau_s) > 1e9
    tc = sp.time_constant(sm, rpm, "simulate")
    assert tc.detail[1].t[-1] >= 0.99 * SIM_DURATION and "600" in tc.warning
    # the last try went back to the default tolerance, and the warning does not ask for a smaller one
    from slosh_pin.simulate import DEFAULT_RTOL
    assert tc.rtol == DEFAULT_RTOL and "did not cut it" in tc.warning and "pass a smaller" not in tc.warning
    assert abs(tc.tau_s - lin.tau_s) <= STOP_SIGMAS * tc.tau_err_s
    assert abs(tc.tau_err_s / tc.tau_s) < 0.1


def test_the_json_reports_the_tolerance_the_answer_used(tmp_path):
    """`timeconst --json` on the very slow stack: options.rtol is the tightened tolerance of the re-run
    (not the default it started from), and the tau is the API's own."""
    import json
    import subprocess
    import sys
    from slosh_pin.simulate import DEFAULT_RTOL
    sm, rpm = _very_slow_stack(tmp_path)
    r = subprocess.run([sys.executable, "-m", "slosh_pin.cli", "timeconst", str(tmp_path / "very_slow.urdf"),
                        "--rpm", repr(rpm), "--method", "simulate", "--json", "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    api = sp.time_constant(sm, rpm, "simulate")
    assert out["options"]["rtol"] == api.rtol < DEFAULT_RTOL
    assert out["results"][0]["tau_s"] == pytest.approx(api.tau_s, rel=1e-12)


def test_the_transient_bound_covers_any_phase_and_is_tight_when_it_dies_early():
    """fit.transient_error with the window's sample times is never looser than without them, and where it
    is tighter it is the transient's envelope: a start-up transient of share eps0 e^(-g (t - t0))
    cos(W t + phi) in Q (log sqrt|Q| bent by half of it; eps0 its envelope at t0, decaying at g)
    leaves a least-squares slope within the bound without its safety factor, whatever W and phi. Where the share dies early in the window (g T = 5.6
    and 11, the latter the benchmark's oblate stack) that is 2-4x below the eps / T without the times;
    where it outlasts the window (g T = 0.45) the bound is as before (the window-half convergence term
    sees a slow oscillation there: test above)."""
    from slosh_pin.fit import TRANSIENT_SAFETY, transient_error
    eps0 = 1.4e-3
    y0 = 0.5 * math.log1p(eps0)
    for g, t_end in ((0.5, 33.5), (0.25, 33.5), (0.02, 33.5), (-0.05, 60.0)):
        t_start = t_end / 3
        ts = np.linspace(t_start, t_end, 90)
        bound = transient_error(0.0, y0, t_start, t_end, 0.0, 0.0, g / 2, ts) / TRANSIENT_SAFETY
        before = transient_error(0.0, y0, t_start, t_end, 0.0, 0.0, g / 2) / TRANSIENT_SAFETY
        assert bound <= before
        if g * (t_end - t_start) > 5:
            assert bound < before / 2
        if bound == before:
            assert 0 < g * (t_end - t_start) < 1
            continue
        worst = max(abs(np.polyfit(ts, 0.5 * eps0 * np.exp(-g * ts) * np.cos(w * ts + phi), 1)[0])
                    for w in (0.0, 0.05, 0.2, 1.0, 3.0) for phi in np.linspace(0, np.pi, 7))
        assert 0.3 * bound < worst <= bound * (1 + 1e-9)


def test_the_tone_search_is_brents_minimum_in_fewer_evaluations():
    """fit.minimize_on (Brent's method, which ripple_tone's search uses): on smooth one-bin minima
    like the tone's it finds the minimum to its tolerance in about a third of the golden-section
    evaluations it replaced (26 for 1e-5 of the interval), stays inside the interval, returns an end
    when f is monotonic, and stops on a function that is not a number."""
    from slosh_pin.fit import minimize_on
    for x0, curvature in ((0.31234567, 1.0), (0.05, 30.0), (0.93, 1e-3)):
        calls = []

        def f(x):
            calls.append(x)
            return curvature * (x - x0) ** 2 * (1.0 + 0.3 * math.sin(3 * x)) + 2.0
        x = minimize_on(f, 0.0, 1.0, 1e-5)
        assert abs(x - x0) < 1e-5 and all(0.0 <= c <= 1.0 for c in calls) and len(calls) <= 14
    assert minimize_on(lambda x: -x, 0.0, 1.0, 1e-6) > 1 - 1e-5
    assert minimize_on(lambda x: x, 2.0, 3.0, 1e-6) < 2 + 1e-5
    assert 0.0 <= minimize_on(lambda x: math.nan, 0.0, 1.0, 1e-6) <= 1.0


def test_the_line_and_tone_fit_in_closed_form_is_the_least_squares_one():
    """fit._with_tone (line + tone at a given frequency, by Frisch-Waugh on the line's residual) against
    np.linalg.lstsq on the four columns, refined in extended precision: the same coefficients, with the
    slope 100x closer to the exact one than lstsq's, also far from t = 0 (y centred before its product
    with t: uncentred, the slope was off by 3e-9 at t = 1000 s)."""
    from slosh_pin.fit import _with_tone
    rng = np.random.default_rng(11)
    worst, worst_lstsq = 0.0, 0.0
    for _ in range(200):
        n = int(rng.integers(16, 200))
        t = np.arange(n) * 0.125 + rng.choice([0.0, 3.0, 100.0, 1000.0])
        omega = rng.uniform(3 * 2 * math.pi / (t[-1] - t[0]), 0.9 * math.pi / 0.125)
        y = (-20 + 3e-3 * t + rng.uniform(1e-6, 1e-2) * np.cos(omega * t + 1)
             + rng.standard_normal(n) * 10 ** rng.uniform(-9, -4))
        rss, beta = _with_tone(t, y, omega)
        x = np.column_stack((np.ones_like(t), t - t.mean(), np.cos(omega * t), np.sin(omega * t)))
        ref = np.linalg.lstsq(x, y, rcond=None)[0]
        xl, yl, exact = x.astype(np.longdouble), y.astype(np.longdouble), ref.astype(np.longdouble)
        for _ in range(3):  # iterative refinement with extended-precision residuals
            fix = np.linalg.solve((xl.T @ xl).astype(float), (xl.T @ (yl - xl @ exact)).astype(float))
            exact = exact + fix.astype(np.longdouble)
        exact = exact.astype(float)
        r = y - x @ exact
        assert rss == pytest.approx(float(r @ r), rel=1e-6, abs=1e-14 * n)
        np.testing.assert_allclose(beta[[0, 2, 3]], exact[[0, 2, 3]], rtol=0, atol=1e-12)
        worst = max(worst, abs(beta[1] - exact[1]) / 3e-3)
        worst_lstsq = max(worst_lstsq, abs(ref[1] - exact[1]) / 3e-3)
    assert worst < 1e-12 and worst < worst_lstsq / 10


def test_the_fits_means_and_block_edges_are_numpys_bit_for_bit():
    """fit._mean and block_error's edges are written out to skip numpy's Python wrappers: the same
    numbers as ndarray.mean and np.linspace, to the last bit."""
    from slosh_pin.fit import _mean, block_error
    rng = np.random.default_rng(5)
    for n in (1, 2, 7, 27, 40, 129, 1000):
        x = rng.standard_normal(n) * 10.0 ** rng.uniform(-6, 6)
        assert _mean(x) == float(x.mean())
    for _ in range(200):
        n, t0 = int(rng.integers(24, 400)), rng.uniform(-50, 500)
        t = t0 + np.arange(n) * rng.uniform(1e-3, 1.0)
        y = rng.standard_normal(n)
        nb = min(20, n // 4)
        edges = np.linspace(t[0], t[-1], nb + 1)
        idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, nb - 1)
        count = np.bincount(idx, minlength=nb)
        tb, yb = (np.bincount(idx, a, nb) / count for a in (t, y))
        dt = tb - tb.mean()
        r = yb - yb.mean() - (dt @ (yb - yb.mean())) / (dt @ dt) * dt
        assert block_error(t, t, y, False)[0] == pytest.approx(math.sqrt(r @ r / (nb - 2) / (dt @ dt)), rel=1e-12)


def test_the_tone_is_found_to_its_tolerance_on_long_windows():
    """ripple_tone's frequency against an 80-step golden-section reference on the same residual, for
    windows of 64 to 6,000 samples (omega up to thousands of padded bins): within fit.TONE_XTOL of a
    bin (an independent review: with fminbound's sqrt(eps) relative floor, 6e-5 of a bin on long
    windows)."""
    from slosh_pin.fit import TONE_PADDING, TONE_XTOL, _ToneSearch, ripple_tone
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(60):
        dt, n = 0.125, int(rng.integers(64, 6000))
        t = rng.choice([0.0, 50.0, 1000.0, 5000.0]) + np.arange(n) * dt
        omega = rng.uniform(3 * 2 * math.pi / (n * dt) * 1.5, 0.9 * math.pi / dt)
        y = 1 + 1e-3 * t + 1e-4 * np.cos(omega * t + 1) + 1e-7 * rng.standard_normal(n)
        found = ripple_tone(t, y)[0]
        rss, bin_width = _ToneSearch(t, y).rss, 2 * math.pi / (TONE_PADDING * n * dt)
        g = 0.5 * (math.sqrt(5) - 1)
        lo, hi = found - bin_width, found + bin_width
        m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
        f1, f2 = rss(m1), rss(m2)
        for _ in range(80):
            if f1 < f2:
                hi, m2, f2 = m2, m1, f1
                m1 = hi - g * (hi - lo)
                f1 = rss(m1)
            else:
                lo, m1, f1 = m1, m2, f2
                m2 = lo + g * (hi - lo)
                f2 = rss(m2)
        worst = max(worst, abs(found - 0.5 * (lo + hi)) / bin_width)
    assert worst < TONE_XTOL


# An independent review's stack (its seed 7268): a near-oblate core with products of inertia, two
# heavily damped slugs, 21.2 rpm; the nutation decays with tau = -37,796 s and its body-frame frequency
# is 0.167 rad/s, so the coning ripple (at twice it) has a 19 s period.
SLOW_RIPPLE_URDF = """<?xml version="1.0"?>
<robot name="rev7268">
  <link name="core">
    <inertial>
      <origin xyz="-0.00317795150097 -0.00886995486314 0.118661270005" rpy="0 0 0"/>
      <mass value="2253.0447465"/>
      <inertia ixx="678.796787204" ixy="-0.0150109625321" ixz="2.0047620003" iyy="678.720860342" iyz="-0.381959798784" izz="729.729951698"/>
    </inertial>
  </link>
  <link name="slug0">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="49.3154700347"/>
      <inertia ixx="0.176733674338" ixy="0" ixz="0" iyy="0.176733674338" iyz="0" izz="0.176733674338"/>
    </inertial>
  </link>
  <joint name="s0" type="floating">
    <parent link="core"/>
    <child link="slug0"/>
    <origin xyz="-0.000521277148944 -0.000589474710201 0.100182546418" rpy="0 0 0"/>
  </joint>
  <slosh joint="s0" model="slug" stiffness="0" damping="118.731504051"/>
  <link name="slug1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="7.24259705233"/>
      <inertia ixx="0.219323215592" ixy="0" ixz="0" iyy="0.219323215592" iyz="0" izz="0.219323215592"/>
    </inertial>
  </link>
  <joint name="s1" type="floating">
    <parent link="core"/>
    <child link="slug1"/>
    <origin xyz="-0.0232665628038 0.245558325878 0.000983333344874" rpy="0 0 0"/>
  </joint>
  <slosh joint="s1" model="slug" stiffness="0" damping="0.415031788408"/>
</robot>
"""
SLOW_RIPPLE_RPM = 21.201367044896127


def test_a_ripple_slower_than_the_window_is_allowed_for(tmp_path):
    """The default run used to stop at its first look (40 samples, a 9.2 s window holding 0.49 periods
    of the ripple) 0.34% off linear at 6.8 standard errors, with no warning: a part of one cycle reads
    as slope. With fit.unresolved_ripple in the error the run goes on until the ripple is resolved,
    and lands within two standard errors and 0.1% of linear."""
    from slosh_pin.fit import UNRESOLVED_PERIODS, nutation_frequency
    path = tmp_path / "slow_ripple.urdf"
    path.write_text(SLOW_RIPPLE_URDF)
    sm = sp.load(str(path))
    lin = sp.time_constant(sm, SLOW_RIPPLE_RPM)
    sim = sp.time_constant(sm, SLOW_RIPPLE_RPM, "simulate")
    fit, hist = sim.detail
    assert abs(sim.tau_s - lin.tau_s) < 2 * sim.tau_err_s and abs(sim.tau_s / lin.tau_s - 1) < 1e-3
    assert not sim.warning
    periods = 2 * nutation_frequency(hist) * (fit.t_end - fit.t_start) / (2 * np.pi)
    assert nutation_frequency(hist) == pytest.approx(lin.frequency_rad_s, rel=0.02)
    assert periods >= UNRESOLVED_PERIODS


def test_the_unresolved_ripple_bounds_the_slope_of_a_part_cycle():
    """fit.unresolved_ripple on a synthetic log Q = 2 r t + B sin(W t + phi) over less than one period,
    P = -dQ/dt exactly: the least-squares slope of log sqrt|Q| is off r by at most the term, at every
    phase; and the term is far below r where there is no ripple."""
    from slosh_pin.fit import _line, unresolved_ripple
    r, b, w = 2e-5, 1e-5, 0.3
    t = np.linspace(0.0, 10.0, 81)  # 0.48 periods
    worst = 0.0
    for phi in np.linspace(0, 2 * np.pi, 24, endpoint=False):
        q = -np.exp(2 * r * t + b * np.sin(w * t + phi))  # (a decaying stack's Q < 0: the sign is kept)
        p = -q * (2 * r + b * w * np.cos(w * t + phi))  # P = -dQ/dt
        slope = _line(t, 0.5 * np.log(np.abs(q)))[1]
        term = unresolved_ripple(t, q, p)
        assert abs(slope - r) <= term
        worst = max(worst, abs(slope - r) / term)
    assert worst > 0.2  # the term is not loose by orders of magnitude
    q = -np.exp(2 * r * t)
    assert unresolved_ripple(t, q, -q * 2 * r) < 1e-12 * r
