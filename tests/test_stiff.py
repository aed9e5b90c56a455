"""The stiff-proof integrator (slosh_pin.expint, "etd4"), the error-controlled step, the DOP853
coefficients and the off-terminal progress line.

A generated stack with small, heavily damped pendulum bobs (c / I = 1200 1/s against a 4.2 rad/s spin)
is the stiff case: explicit rk8 needs a step of ~3e-4 s there, etd4 takes steps of the sample interval.
"""
import io
import math

import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
from slosh_pin import dop853
from slosh_pin.builder import Pendulum, core_for_totals, write_urdf
from slosh_pin.dynamics import Dynamics
from slosh_pin.expint import ETD4, deviation_matrix
from slosh_pin.fit import fit_time_constant
from slosh_pin.progress import Progress
from slosh_pin.simulate import STIFF_RATIO, choose_integrator, stiffness_ratio

RPM = 40.0


@pytest.fixture(scope="module")
def stiff_stack(tmp_path_factory):
    """Two radial pendulums, damping 60 N m s/rad on 0.05 kg m^2 bobs (c / I = 1200 1/s)."""
    tanks = []
    for i in range(2):
        u = np.array([math.cos(math.pi * i), math.sin(math.pi * i), 0.0])
        tanks.append(Pendulum(f"p{i}", f"bob{i}", tuple(0.5 * u + [0, 0, 0.7]), tuple(0.1 * u), 30.0,
                              (0.05,) * 3, (5.0,) * 3, (60.0,) * 3))
    core = core_for_totals("core", 1500.0, (0, 0, 0.7), (1100.0, 1100.0, 400.0), tanks)
    path = tmp_path_factory.mktemp("stiff") / "stiff2.urdf"
    path.write_text(write_urdf("stiff2", core, tanks))
    return sp.load_urdf(path, name="stiff2")


def _etd(sm, rpm, lin_rpm=None):
    lin = sp.linearize(sm, lin_rpm or rpm)
    eq = sp.linearize(sm, rpm).equilibrium
    return ETD4(sm.model, Dynamics(sm).acceleration, eq.q, eq.v, deviation_matrix(lin.a, lin.equilibrium.v[:6])), eq


def _run(etd, q, v, h, t_end):
    for _ in range(int(round(t_end / h))):
        q, v, _ = etd.step(q, v, h)
    return q, v


def _order(sm, etd, eq, steps, t_end=5.0):
    q0, v0 = eq.initial_state(sm, 5.0)
    v0 = v0.copy()
    v0[6:9] += [0.3, -0.2, 0.5]   # excite a pendulum too
    ref = _run(etd, q0, v0, steps[-1] / 8, t_end)
    errs = []
    for h in steps:
        q, v = _run(etd, q0, v0, h, t_end)
        errs.append(np.linalg.norm(np.concatenate([pin.difference(sm.model, q, ref[0]), v - ref[1]])))
    return np.log2(np.array(errs[:-1]) / np.array(errs[1:]))


def test_linear_part_is_the_jacobian_at_steady_spin(triana_pendulum):
    """L (linear.state_matrix plus the base rows) equals central differences of F(z) at z = 0, and
    steady spin is a fixed point of F."""
    etd, _ = _etd(triana_pendulum, 60.0)
    n = len(etd.lin)
    jac = np.empty((n, n))
    for i in range(n):
        d = np.zeros(n)
        d[i] = 1e-6
        jac[:, i] = (etd.rhs(d) - etd.rhs(-d)) / 2e-6
    assert np.abs(etd.rhs(np.zeros(n))).max() < 1e-10
    assert np.abs(jac - etd.lin).max() < 1e-7 * np.abs(etd.lin).max()


def test_etd4_converges_at_order_4(triana_pendulum):
    etd, eq = _etd(triana_pendulum, 60.0)
    orders = _order(triana_pendulum, etd, eq, (0.2, 0.1, 0.05))
    assert np.all(orders > 3.6), orders


def test_etd4_with_a_wrong_linear_part_still_converges(triana_pendulum):
    """L from the linearisation at 50 rpm for a 60 rpm run: still order 4 (L only sets how large the
    steps can be), so simulate stays an independent check of the linear time constant."""
    etd, eq = _etd(triana_pendulum, 60.0, lin_rpm=50.0)
    orders = _order(triana_pendulum, etd, eq, (0.1, 0.05, 0.025))
    assert np.all(orders > 3.6), orders


def test_etd4_converges_on_the_stiff_stack(stiff_stack):
    """At steps of 0.8 to 0.2 s, 960 to 240 times the stiff modes' time constant, with a pendulum kicked
    at the start: it converges, but at first order in the state (the known order reduction of
    Cox-Matthews ETDRK4 on stiff problems, Hochbruck & Ostermann 2005); the growth rate, which is what
    the fit reads, is still within 0.05% (test_spurious_growth_rate_below_0p05_percent)."""
    etd, eq = _etd(stiff_stack, RPM)
    assert sp.linearize(stiff_stack, RPM).fastest_rate * 0.2 > 200
    orders = _order(stiff_stack, etd, eq, (0.8, 0.4, 0.2), t_end=20.0)
    assert np.all(orders > 0.9), orders


def test_auto_chooses_by_stiffness(stiff_stack, triana_pendulum):
    w = RPM * math.pi / 30
    lin = sp.linearize(stiff_stack, RPM)
    assert stiffness_ratio(lin, w) > 100 * STIFF_RATIO / 10
    assert choose_integrator("auto", lin, w, None, None) == "etd4"
    bundled = sp.linearize(triana_pendulum, 60.0)
    assert stiffness_ratio(bundled, 2 * math.pi) < STIFF_RATIO
    assert choose_integrator("auto", bundled, 2 * math.pi, None, None) == "rk8"
    assert choose_integrator("auto", lin, w, 0.01, None) == "rk8"  # a fixed dt: rk8 as before


def _rate(hist, skip=0.2):
    return 1.0 / fit_time_constant(hist.t, hist.nutation, t_start=skip * hist.t[-1]).tau_s


@pytest.mark.parametrize("rtol", [None, 1e-3])
def test_spurious_growth_rate_below_0p05_percent(stiff_stack, rtol):
    """The default (error-controlled etd4) run's growth rate against a 16x finer fixed-step run of
    the same scheme, fitted alike: the integrator's spurious growth is < 0.05% of 1/tau (and the
    default rtol has a 10x looser margin to spare)."""
    lin = sp.linearize(stiff_stack, RPM)
    opts = dict(duration=150.0, stop_growth=None)
    default = sp.simulate(stiff_stack, RPM, rtol=rtol, **opts)
    assert default.integrator == "etd4"
    fine = sp.simulate(stiff_stack, RPM, integrator="etd4", dt=default.dt / 16, **opts)
    spurious = abs(_rate(default) - _rate(fine))
    assert spurious < 5e-4 / abs(lin.tau_s), spurious * lin.tau_s
    # and it is a real stiff-proof run: steps 100s of times the stiff modes' time constant
    assert default.dt * lin.fastest_rate > 100


def test_etd4_conserves_momentum(stiff_stack):

    h = sp.simulate(stiff_stack, RPM, duration=300.0, stop_growth=None)
    # damped: momentum conserved to the health bound's 1/20, energy never rising
    assert np.abs(h.momentum - h.momentum[0]).max() / np.linalg.norm(h.momentum[0]) < 5e-8
    assert np.all(np.diff(h.energy) <= 1e-9 * h.energy[0])


def test_samples_land_on_the_grid(stiff_stack):
    h = sp.simulate(stiff_stack, RPM, duration=30.0, stop_growth=None)
    sample = 2 * math.pi / (RPM * math.pi / 30) / 8
    k = h.t / sample
    assert np.abs(k - np.round(k)).max() < 1e-9 and h.t[-1] == pytest.approx(30.0, abs=sample)


def test_adaptive_rk8_matches_fixed(triana_pendulum):
    """rk8 with rtol= (DOP853's own estimators, against the deviation from steady spin) against rk8's
    fixed default step: same tau to 1e-6, in steps over twice as long; and the run without dt (error
    control at SIMULATE_RTOL) too."""
    from slosh_pin.simulate import default_step
    from slosh_pin.steady import SteadySpin
    opts = dict(duration=100.0, stop_growth=None)
    a = sp.simulate(triana_pendulum, 60, integrator="rk8", rtol=1e-8, **opts)
    b = sp.simulate(triana_pendulum, 60, dt=default_step(SteadySpin(triana_pendulum, w=2 * np.pi)), **opts)
    c = sp.simulate(triana_pendulum, 60, **opts)
    assert c.dt > 2 * b.dt and _rate(c) == pytest.approx(_rate(b), rel=1e-6)
    assert a.dt > 2 * b.dt
    assert _rate(a) == pytest.approx(_rate(b), rel=1e-6)


def _block_phi(z, kmax):
    """[phi_0 .. phi_kmax](Z) as the first block row of SciPy's expm of [[Z, I, 0..], [0, 0, I, ..], ..]
    (Saad 1992; Sidje 1998): an independent route to the same functions."""
    import scipy.linalg
    n = len(z)
    big = np.zeros(((kmax + 1) * n, (kmax + 1) * n))
    big[:n, :n] = z
    for k in range(kmax):
        big[k * n:(k + 1) * n, (k + 1) * n:(k + 2) * n] = np.eye(n)
    e = scipy.linalg.expm(big)
    return [e[:n, k * n:(k + 1) * n] for k in range(kmax + 1)]


@pytest.mark.parametrize("scale", [1e-3, 1.0, 30.0, 300.0, "stiff 0.05", "stiff 0.4", "stiff 2"])
def test_phi_functions_match_scipy(scale, stiff_stack):
    """phi_0..phi_3 by scaling and modified squaring against SciPy's exponential of the block matrix,
    on random matrices and on tau L of the stiff stack (eigenvalues down to -480, up to 2^10 doublings)."""
    from slosh_pin.expint import phi_functions
    if isinstance(scale, str):
        etd, _ = _etd(stiff_stack, RPM)
        z = float(scale.split()[1]) * etd.lin
    else:
        z = np.random.default_rng(3).normal(size=(12, 12)) * scale / 12
    for k, (got, ref) in enumerate(zip(phi_functions(z, 3), _block_phi(z, 3))):
        assert np.abs(got - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max()), k


def test_dop853_coefficients_satisfy_the_order_conditions():
    """The quadrature conditions b . c^(k-1) = 1/k up to k = 8, the row sums A 1 = c, and the embedded
    differences annihilate the polynomials their orders integrate exactly."""
    b, c, a = dop853.B, dop853.C, dop853.A
    for k in range(1, 9):
        assert b @ c ** (k - 1) == pytest.approx(1.0 / k, abs=1e-14)
    assert a.sum(axis=1) == pytest.approx(c, abs=1e-14)
    for e, order in ((dop853.E5, 5), (dop853.E3, 3)):
        for k in range(1, order + 1):
            assert e @ c ** (k - 1) == pytest.approx(0.0, abs=1e-14)
    # the tall-tree condition of order 3, b . (A c) = 1/6
    assert b @ (a @ c) == pytest.approx(1 / 6, abs=1e-14)


def test_progress_off_a_terminal_prints_a_line_every_few_seconds():
    out = io.StringIO()
    now = [0.0]
    bar = Progress(total=100.0, unit="sim s", desc="simulate x", stream=out, clock=lambda: now[0])
    for i in range(1, 41):
        now[0] = i * 1.0
        bar.update_to(i * 2.5)
    lines = out.getvalue().splitlines()
    assert len(lines) == 7  # quiet for 10 s, then one line every 5 s up to 40 s
    assert lines[0].startswith("simulate x: 25 / 100 sim s (25%), 10 s elapsed, ~30 s left")


def test_default_simulate_and_fit_on_the_stiff_stack(stiff_stack):
    """The default simulate-and-fit on the stiff stack: etd4, stopped by its own precision rule well
    inside SIM_DURATION, within two standard errors (and 0.1%) of the linear time constant."""
    lin = sp.time_constant(stiff_stack, RPM, "linear")
    sim = sp.time_constant(stiff_stack, RPM, "simulate")
    fit, hist = sim.detail
    assert hist.integrator == "etd4" and hist.t[-1] < 300
    assert abs(sim.tau_s - lin.tau_s) <= 2 * sim.tau_err_s
    assert abs(sim.tau_s / lin.tau_s - 1) < 1e-3
