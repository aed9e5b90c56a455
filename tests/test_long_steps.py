"""Steps longer than the sample interval (slosh_pin.expint's dense output and phi multiples, the step
ladder's hysteresis), the small-amplitude choice of etd4, and the energy fit's integration check
(slosh_pin.fit.integration_error): the integrator's own share of a fitted growth rate, measured from
the history by the exact energy balance dQ/dt = -(damper power)."""
import importlib
import math

import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
from slosh_pin.dynamics import Dynamics
from slosh_pin.expint import ETD4, deviation_matrix
from slosh_pin.fit import ENERGY_SKIP, energy_deviation, fit_history, integration_error
from slosh_pin.simulate import ETD_SMALL_DEG, choose_integrator, nutation_growth
from slosh_pin.stepcontrol import StepLadder
from slosh_pin.steady import SteadySpin

SIM = importlib.import_module("slosh_pin.simulate")


def _etd(sm, rpm, grid=0.0):
    lin = sp.linearize(sm, rpm)
    eq = lin.equilibrium
    return ETD4(sm.model, Dynamics(sm).acceleration, eq.q, eq.v, deviation_matrix(lin.a, eq.v[:6]), grid), eq


def _distance(sm, a, b):
    return float(np.linalg.norm(np.concatenate([pin.difference(sm.model, a[0], b[0]), a[1] - b[1]])))


def test_phi_of_multiples_equals_its_own_exponential(triana_pendulum):
    """phi_k(m grid L) by doubling and the addition rule from phi(grid L) against SciPy's exponential of
    the block matrix at m grid (an independent route: phi_functions at m grid would repeat the same
    doublings), for every multiple 1..16 (a run uses the powers of two: its half steps up to the top
    rung), and a run computes one phi_functions (the grid's)."""
    from test_stiff import _block_phi
    etd, _ = _etd(triana_pendulum, 60.0, grid=0.0625)
    for m in range(1, 17):
        got, ref = etd.phi(m * 0.0625), _block_phi(m * 0.0625 * etd.lin, 3)
        for g, r in zip(got, ref):
            assert np.abs(g - r).max() <= 1e-12 * np.abs(r).max(), m
    import slosh_pin.expint as expint
    calls = []
    real = expint.phi_functions
    expint.phi_functions = lambda z, k: calls.append(1) or real(z, k)
    try:
        fresh, _ = _etd(triana_pendulum, 60.0, grid=0.0625)
        for m in (1, 2, 4, 8, 16, 3, 5):
            fresh.phi(m * 0.0625)
    finally:
        expint.phi_functions = real
    assert len(calls) == 1


def test_the_fused_step_is_the_etdrk4_formula(offaxis_like):
    """ETD4.step folds the third stage, the new point and the error estimate into single products of
    precomputed blocks; written out from phi_k(hL) and phi_k(hL/2) (Hochbruck & Ostermann 2010, section
    2.3: a = e2 z0 + q N0, b = e2 z0 + q Na, c = e2 a + q (2 Nb - N0); z1 = p0 z0 + f1 N0 + f2 (Na + Nb) +
    f3 Nc; err = h (p2 - 4 p3)(Na + Nb - N0 - Nc)) the same step to rounding, and the error ratio is
    the weighted norm of that err against the larger end deviation."""
    from slosh_pin.stepcontrol import Tolerance
    sm, rpm = offaxis_like
    spin = SteadySpin.from_rpm(sm, rpm)
    lin, eq = spin.check_time_constant(), spin.equilibrium
    q, v, _ = spin.mode_start(2.0)
    etd = ETD4(sm.model, spin.dynamics.acceleration, eq.q, eq.v, deviation_matrix(lin.a, eq.v[:6]), grid=0.0625)
    tol = Tolerance(1e-6, sm.model.nv, spin.w, float(np.linalg.norm(eq.v)))
    for h in (0.125, 0.5, 2.0, 0.03):
        p0, p1, p2, p3 = etd.phi(h)
        e2, q1 = etd.phi(h / 2)[:2]
        qh = 0.5 * h * q1
        z0 = etd.deviation(q, v)
        n0 = etd.remainder(z0)
        a = e2 @ z0 + qh @ n0
        na = etd.remainder(a)
        nb = etd.remainder(e2 @ z0 + qh @ na)
        nc = etd.remainder(e2 @ a + qh @ (2 * nb - n0))
        z1 = p0 @ z0 + h * (p1 - 3 * p2 + 4 * p3) @ n0 + 2 * h * (p2 - 2 * p3) @ (na + nb) + h * (4 * p3 - p2) @ nc
        err = h * (p2 - 4 * p3) @ (na + nb - n0 - nc)
        q1_, v1_ = etd.state(q, z1, h)
        got_q, got_v, ratio = etd.step(q, v, h, tol.of_deviations)
        scale = np.abs(z1).max()
        assert _distance(sm, (got_q, got_v), (q1_, v1_)) <= 1e-13 * max(scale, 1.0)
        # err is a difference of nearly equal stage products: its rounding, relative to itself, is the
        # stages' (1e-16) times that cancellation (measured 1e-11 here)
        size = [tol.size(x) for x in (err, z0, z1)]
        assert ratio == pytest.approx(size[0] / (tol.rtol * max(size[1:]) + tol.floor), rel=1e-8)
        assert etd.step(q, v, h)[2] == pytest.approx(float(np.linalg.norm(err)), rel=1e-8)


@pytest.fixture(scope="module")
def offaxis_like(tmp_path_factory):
    """A slug off the spin axis beside a damped pendulum (a deflected equilibrium: every block of L)."""
    from slosh_pin.builder import Pendulum, Slug, core_for_totals, write_urdf
    tanks = [Slug("slug_pivot", "slug", (0.55, 0.05, 0.9), 60.0, 1.0, 5.0),
             Pendulum("p_pivot", "p", (-0.4, 0.1, 0.6), (-0.1, 0.0, -0.03), 30.0, (0.1,) * 3, (4.0,) * 3, (2.0,) * 3)]
    path = tmp_path_factory.mktemp("fused") / "offaxis.urdf"
    path.write_text(write_urdf("offaxis", core_for_totals("core", 1400.0, (0, 0, 0.7), (1050.0, 1000.0, 390.0), tanks),
                               tanks))
    return sp.load(str(path)), 60.0


def test_dense_output_is_as_accurate_as_the_step(triana_pendulum):
    """ETD4.dense: at tau = h it is the step's end to round-off; inside the step its error (against
    a 1 ms reference) is within 3x the step's own local error (measured 0.9x at h = 0.2 s, 2.2x at
    0.1 s: order 3 inside, 4 at the end) and falls with h. From a 5 deg nutation with a pendulum
    kicked (a strongly nonlinear remainder; at the time-constant runs' 0.05 deg it is 1e4x smaller)."""
    sm = triana_pendulum
    etd, eq = _etd(sm, 60.0)
    q0, v0 = eq.initial_state(sm, 5.0)
    v0 = v0.copy()
    v0[6:9] += [0.3, -0.2, 0.5]

    def reference(t):
        q, v = q0, v0
        n = int(round(t / 1e-3))
        for _ in range(n):
            q, v, _ = etd.step(q, v, t / n)
        return q, v

    worst = {}
    for h in (0.2, 0.1):
        end = etd.step(q0, v0, h)[:2]
        inside = {th: etd.dense(th * h) for th in (0.25, 0.5, 0.75)}
        assert _distance(sm, etd.dense(h), end) < 1e-14
        step_error = _distance(sm, end, reference(h))
        worst[h] = max(_distance(sm, inside[th], reference(th * h)) for th in inside)
        assert worst[h] <= 3 * step_error, (h, worst[h], step_error)
    assert worst[0.2] / worst[0.1] > 4  # local error of order >= 2 in h (measured ~5.5)


def _kicked_step(sm):
    """An ETD4 (grid: half of 1/16 s) after one 1 s step from a 5 deg state with its pendulum kicked."""
    etd, eq = _etd(sm, 60.0, grid=0.0625 / 2)
    q0, v0 = eq.initial_state(sm, 5.0)
    v0 = v0.copy()
    v0[6:9] += [0.3, -0.2, 0.5]
    etd.step(q0, v0, 1.0)
    return etd


def test_dense_output_marches_as_it_evaluates(triana_pendulum):
    """Samples taken in order march from the previous one (phi of the sample interval only): they
    equal the quadrature evaluated afresh at each offset (calls in decreasing order start from the
    step's start) to round-off, from a kicked 5 deg state over a 16-sample step."""
    sm = triana_pendulum
    etd = _kicked_step(sm)
    taus = [0.0625 * k for k in range(1, 17)]
    marched = [etd.dense(t) for t in taus]
    afresh = [etd.dense(t) for t in reversed(taus)][::-1]
    assert max(_distance(sm, a, b) for a, b in zip(marched, afresh)) < 1e-13
    assert _distance(sm, afresh[0], marched[0]) == 0.0


def test_samples_inside_long_steps_match_short_steps():
    """A default error-controlled etd4 run of the Triana pendulum at 0.05 deg takes steps of four
    sample intervals; its samples agree with a run whose steps stop at every sample to 1e-5 of the
    deviation from steady spin, and so does the fitted tau (to 1e-6)."""
    sm = sp.load("triana_pendulum")
    spin = SteadySpin.from_rpm(sm, 60.0)
    opts = dict(nutation_deg=0.05, duration=30.0, rtol=1e-4, start="mode", stop_growth=None)
    long = SIM.simulate_spin(spin, **opts)
    assert long.integrator == "etd4" and long.dt >= 4 * (2 * math.pi / spin.w / 8) - 1e-12
    real = SIM.ETD_HIGHEST
    try:
        SIM.ETD_HIGHEST = 0
        short = SIM.simulate_spin(spin, **opts)
    finally:
        SIM.ETD_HIGHEST = real
    assert short.dt <= 2 * math.pi / spin.w / 8 + 1e-12 and np.array_equal(long.t, short.t)
    deviation = np.abs(short.v - spin.equilibrium.v).max()
    assert np.abs(long.v - short.v).max() < 1e-5 * deviation  # measured 2.2e-6 (rtol 1e-4)
    assert fit_history(long).tau_s == pytest.approx(fit_history(short).tau_s, rel=1e-6)


def test_the_ladder_keeps_an_accepted_rung():
    """An accepted step near its tolerance keeps its rung (the error estimate swings with the
    nutation's phase); a small ratio climbs one rung; a rejected step drops at least one."""
    lad = StepLadder(0.125, 100.0, 3, highest=3)
    lad.start(0.25)
    assert lad.level == 1
    assert lad.judge(1, 0.9) and lad.level == 1
    assert lad.judge(1, 1e-3) and lad.level == 2
    assert not lad.judge(2, 2.0) and lad.level <= 1
    lad.n = 8 * lad.ticks_per_sample  # a step of 4 samples just ended at t = 1 s
    assert lad.inside(0.5) == ((0.125, 0.625), (0.25, 0.75), (0.375, 0.875))
    assert lad.inside(0.125) == () and lad.inside(0.0625) == ()


def test_auto_takes_etd4_for_small_error_controlled_runs(triana_pendulum):
    """etd4 on a non-stiff stack only for an error-controlled run from within ETD_SMALL_DEG at a
    tolerance looser than ETD_TIGHTEST_RTOL; rk8 for larger nutation, a fixed step, no or a tight
    tolerance, or a run from a given state."""
    lin = sp.linearize(triana_pendulum, 60.0)
    w = 2 * math.pi
    assert choose_integrator("auto", lin, w, None, 1e-4, 0.05) == "etd4"
    assert choose_integrator("auto", lin, w, None, 1e-4, ETD_SMALL_DEG * 2) == "rk8"
    assert choose_integrator("auto", lin, w, None, None, 0.05) == "rk8"
    assert choose_integrator("auto", lin, w, None, 1e-6, 0.05) == "rk8"  # (review: tight rtol, etd4 slower)
    assert choose_integrator("auto", lin, w, 0.01, 1e-4, 0.05) == "rk8"
    # a run whose nutation can grow out of the small-angle regime etd4 is sized for gets rk8 (session
    # 13: 10,000 s of this stack from 0.01 deg, unbounded, grew to 4.4 deg and drifted its momentum)
    assert choose_integrator("auto", lin, w, None, 1e-4, 0.05, growth=100.0) == "rk8"
    assert choose_integrator("auto", lin, w, None, None, math.inf, growth=math.inf) == "rk8"  # not stiff
    assert nutation_growth(lin, 10000.0, None) == pytest.approx(math.exp(10000.0 / lin.tau_s))
    assert nutation_growth(lin, 30.0, None) < 1.1 and nutation_growth(lin, 1e5, 10.0) == 10.0
    # and that run itself, asked for rtol = 1e-4: rk8, healthy (etd4 raised the momentum drift at 9,750 s)
    h = sp.simulate(triana_pendulum, 60, nutation_deg=0.01, duration=10000.0, rtol=1e-4, stop_growth=None)
    assert h.integrator == "rk8" and 4.0 < h.nutation_deg[-1] < 5.0
    assert choose_integrator("auto", lin, w, None, 1e-4) == "rk8"  # from a given state
    assert sp.time_constant(triana_pendulum, 60.0, "simulate").detail[1].integrator == "etd4"


def _integration_share(hist):
    q = energy_deviation(hist)
    sel = hist.t >= hist.t[0] + ENERGY_SKIP * (hist.t[-1] - hist.t[0])
    return integration_error(hist.t[sel], q[sel], hist.dissipation[sel])


@pytest.mark.parametrize("name, dt", [("triana_pendulum", 0.05), ("triana_slug", 0.1)])
def test_the_integration_check_measures_a_coarse_integrator(name, dt):
    """At 20 rpm the Triana stack grows so slowly (tau = 1e5 s) that over 40 s log Q moves by 7e-4:
    classical rk4 at a fixed, stable but coarse step drifts Q and moves the fitted 1/tau by 0.2% and
    0.04%, which the block scatter cannot see. The integration check measures that shift to 10%
    (measured: 1%), and with it in the error bar the answer is within two standard errors of linear;
    at the default (error-controlled) step the check is below 1e-4 of 1/tau."""
    spin = SteadySpin.from_rpm(sp.load(name), 20.0)
    lin = spin.linearize()
    opts = dict(nutation_deg=0.05, duration=40.125, start="mode", stop_growth=None)
    coarse = SIM.simulate_spin(spin, dt=dt, integrator="rk4", **opts)
    fit = fit_history(coarse, slowest_decay=lin.slowest_decay)
    shift = 1 / fit.tau_s - 1 / lin.tau_s
    assert abs(shift) * lin.tau_s > 3e-4  # a real integrator error
    assert _integration_share(coarse) == pytest.approx(abs(shift), rel=0.1)
    assert abs(fit.tau_s - lin.tau_s) <= 2 * fit.tau_err_s
    fine = SIM.simulate_spin(spin, rtol=1e-4, **opts)
    assert _integration_share(fine) * lin.tau_s < 1e-4


def test_a_randomly_wrong_linear_part_stays_inside_the_error():
    """(Review: etd4 at the default rtol moved with errors in L.) L perturbed entry by entry by 0.1%
    and 1% at random on the generated damped stack and the Triana pendulum (both now run by etd4 at
    the default): every tau stays within two standard errors of linear, and the integration check
    sees what the perturbation costs."""
    from slosh_pin.builder import Pendulum, core_for_totals, write_urdf
    import tempfile
    tanks = []
    for i in range(2):
        u = np.array([math.cos(math.pi * i + 0.3), math.sin(math.pi * i + 0.3), 0.0])
        tanks.append(Pendulum(f"p{i}", f"bob{i}", tuple(0.45 * u + [0, 0, 0.6]), tuple(0.12 * u), 28.0,
                              (0.04,) * 3, (4.0,) * 3, (50.0,) * 3))
    core = core_for_totals("core", 1400.0, (0, 0, 0.6), (1000.0, 1050.0, 380.0), tanks)
    with tempfile.TemporaryDirectory() as d:
        path = f"{d}/damped.urdf"
        open(path, "w").write(write_urdf("damped", core, tanks))
        stacks = [(sp.load(path), 40.0), (sp.load("triana_pendulum"), 60.0)]
    real = SIM.deviation_matrix
    try:
        for sm, rpm in stacks:
            lin = sp.time_constant(sm, rpm)
            for eps, seed in ((1e-3, 1), (1e-2, 2)):
                rng = np.random.default_rng(seed)
                SIM.deviation_matrix = (lambda a, xi, eps=eps, rng=rng:
                                        real(a, xi) * (1 + eps * rng.standard_normal((len(a) + 6,) * 2)))
                run = sp.time_constant(sm, rpm, "simulate")
                assert run.detail[1].integrator == "etd4"
                assert abs(run.tau_s - lin.tau_s) <= 2 * run.tau_err_s, (sm.name, eps, run.tau_s, lin.tau_s)
    finally:
        SIM.deviation_matrix = real


def test_the_history_carries_the_dissipation(triana_slug, tmp_path):
    """The dampers' power is recorded per sample (sum c omega^2 from the joint rates), saved and loaded;
    a file without it loads, and its energy fit skips the integration check."""
    from slosh_pin.history import History
    h = sp.simulate(triana_slug, 60.0, nutation_deg=0.05, duration=20.0)
    c = np.array([j.damping for j in triana_slug.slosh]).reshape(-1, 3)
    assert h.dissipation == pytest.approx(np.einsum("njk,jk,njk->n", h.joint_rates, c, h.joint_rates), rel=1e-12)
    h.save(tmp_path / "run.npz")
    back = History.load(tmp_path / "run.npz")
    assert np.array_equal(back.dissipation, h.dissipation) and fit_history(back).tau_s == fit_history(h).tau_s
    with np.load(tmp_path / "run.npz") as f:
        old = {k: f[k] for k in f.files if k != "dissipation"}
    np.savez_compressed(tmp_path / "old.npz", **old)
    legacy = History.load(tmp_path / "old.npz")
    assert legacy.dissipation is None and fit_history(legacy).observable == "energy"


@pytest.mark.parametrize("spins", [1.2027, 3.9, "8"])
def test_too_few_samples_for_a_time_constant_are_refused(triana_slug, spins):
    """(Found by review: at 1.2 samples per spin the ripple aliased into the integration check, a 200%
    error bar and a 600 s run.) Fewer than 4 samples per spin (Nyquist for the ripple at up to twice
    the spin rate), or a non-number, is one line; 4 and more run."""
    with pytest.raises(sp.SloshModelError, match=r"samples_per_spin=.*at least 4"):
        sp.time_constant(triana_slug, 60.0, "simulate", samples_per_spin=spins)


def test_four_samples_per_spin_give_the_default_answer(triana_slug):
    lin = sp.time_constant(triana_slug, 60.0)
    run = sp.time_constant(triana_slug, 60.0, "simulate", samples_per_spin=4)
    assert abs(run.tau_s - lin.tau_s) <= 2 * run.tau_err_s


@pytest.mark.parametrize("spring", ["rotation_vector", "euler_xyz"])
def test_recorded_energy_and_momentum_are_the_states_own(tmp_path, spring):
    """The recorder's lean path (one centroidal pass feeding the kinetic energy, rotation vectors and
    spring energy in one loop) gives exactly Dynamics.energy and Dynamics.momentum of each recorded
    state, samples inside long steps included, on a two-tank stack with stiff, anisotropic springs."""
    from slosh_pin.builder import Pendulum, Slug, core_for_totals, write_urdf
    tanks = [Pendulum("p0", "bob0", (0.5, 0.1, 0.6), (0.1, 0.0, -0.03), 40.0, (0.1, 0.12, 0.08),
                      (30.0, 12.0, 5.0), (2.0, 3.0, 1.0)),
             Slug("s1", "slug1", (-0.3, 0.4, 0.9), 60.0, 1.0, 4.0)]
    core = core_for_totals("core", 1300.0, (0, 0, 0.6), (1000.0, 950.0, 380.0), tanks)
    path = tmp_path / f"two_{spring}.urdf"
    text = write_urdf("two", core, tanks)
    if spring != "rotation_vector":
        text = text.replace('<slosh joint="p0"', f'<slosh spring="{spring}" joint="p0"')
    path.write_text(text)
    sm = sp.load(str(path))
    assert sm.joint("p0").spring == spring
    h = sp.simulate(sm, 55.0, nutation_deg=0.05, duration=12.0, rtol=1e-4, start="mode")
    dyn = Dynamics(sm)
    for i in range(0, len(h.t), 7):
        assert h.energy[i] == pytest.approx(dyn.energy(h.q[i], h.v[i]), rel=1e-13)
        p, hw = dyn.momentum(h.q[i], h.v[i])
        assert np.allclose(h.momentum[i], hw, rtol=0, atol=1e-12 * np.linalg.norm(hw))
        assert np.allclose(h.linear_momentum[i], p, rtol=0, atol=1e-12 * max(np.linalg.norm(p), 1.0))


def test_the_history_says_how_the_run_started(triana_pendulum, tmp_path):
    """(Found by review: a mode start that fell back to the paper's rate start left no trace.) History
    .start is the start used: "mode", "rate" (asked for, or fallen back to), "state" (a given q0, v0);
    it is saved and loaded, and --json reports it with the start asked for when they differ."""
    from slosh_pin.history import History
    from slosh_pin.steady import SteadySpin
    h = sp.simulate(triana_pendulum, 60.0, nutation_deg=0.05, duration=2.0, start="mode")
    assert h.start == "mode"
    assert sp.simulate(triana_pendulum, 60.0, duration=2.0).start == "rate"
    assert sp.simulate(triana_pendulum, 60.0, duration=2.0, q0=h.q[-1], v0=h.v[-1]).start == "state"
    h.save(tmp_path / "h.npz")
    assert History.load(tmp_path / "h.npz").start == "mode"
    # a start vector along a neutral direction is refused for the rate start, and the history says so
    spin = SteadySpin.from_rpm(triana_pendulum, 60.0)
    lin = spin.linearize(refuse_unstable=False)
    x = lin.eigenvectors[:, lin.mode]
    nv = triana_pendulum.model.nv
    x[:nv] += 0.03 * np.linalg.norm(x) * spin.equilibrium.v / np.linalg.norm(spin.equilibrium.v)
    assert spin.mode_start(0.05)[2] == "rate"
    assert SIM.simulate_spin(spin, nutation_deg=0.05, duration=2.0, start="mode").start == "rate"


def test_dense_many_is_the_march(triana_pendulum):
    """dense_many (one loop over a step's samples) gives what dense called at each offset gives, bit for
    bit, on a 16-sample step from a kicked 5 deg state; offsets that are not d, 2d, .. fall back to
    dense at each."""
    sm = triana_pendulum
    etd = _kicked_step(sm)
    taus = [0.0625 * k for k in range(1, 16)]
    many = etd.dense_many(taus)
    etd._march = None  # (dense marches from the last call: start again from the step's start)
    one = [etd.dense(t) for t in taus]
    assert len(many) == len(taus)
    assert all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in zip(many, one))
    uneven = [0.05, 0.3, 0.31]
    etd._march = None
    got = etd.dense_many(uneven)
    etd._march = None
    want = [etd.dense(t) for t in uneven]
    assert all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in zip(got, want))
    assert etd.dense_many([]) == []
