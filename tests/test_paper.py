"""The paper's numbers (London 2001) by both methods: linearisation and simulate-and-fit."""
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import slosh_pin as sp
from slosh_pin import builder, stacks

# Table 2, "Time Constant, s from General Model" (60 rpm)
TABLE_2 = {"fuse_prefire": 2164.0, "fuse_burnout": 1065.0, "fuse_separation": 830.0}


@pytest.fixture(scope="module")
def both(bundled_time_constants):
    return bundled_time_constants


@pytest.mark.parametrize("name", sorted(TABLE_2))
@pytest.mark.parametrize("method", ["linear", "simulate"])
def test_table_2_fuse(both, name, method):
    assert both[name][method].tau_s == pytest.approx(TABLE_2[name], rel=0.02)


@pytest.mark.parametrize("method", ["linear", "simulate"])
def test_triana_slug_flatley(both, method):
    assert both["triana_slug"][method].tau_s == pytest.approx(116.32, rel=0.01)


@pytest.mark.parametrize("method", ["linear", "simulate"])
def test_triana_pendulum_nominal(both, method):
    assert both["triana_pendulum"][method].tau_s == pytest.approx(1681.0, rel=0.05)


@pytest.mark.parametrize("name", ["triana_pendulum", "triana_slug", "fuse_prefire"])
def test_methods_agree(both, name):
    lin, sim = both[name]["linear"], both[name]["simulate"]
    assert sim.tau_s == pytest.approx(lin.tau_s, rel=0.01)
    assert sim.frequency_rad_s == pytest.approx(lin.frequency_rad_s, rel=0.01)


def test_nutation_frequency_near_rigid_body(both):
    """Slosh barely shifts the body-frame nutation frequency from w (IT - Is) / IT."""
    w = 2 * np.pi
    rigid = w * (1843.5195 - 575.4170) / 1843.5195
    assert both["triana_pendulum"]["linear"].frequency_rad_s == pytest.approx(rigid, rel=1e-3)


def test_fig5_minimum_over_damping(triana_pendulum):
    def tau(log_c):
        return sp.time_constant(triana_pendulum.with_params(tank_pivot_damping=np.exp(log_c)), 60).tau_s
    res = minimize_scalar(tau, bounds=(np.log(0.5), np.log(100)), method="bounded",
                          options={"xatol": 1e-4})
    assert res.fun == pytest.approx(1043.0, rel=0.05)
    # the nominal damping 4.569 lies on the low side of the minimum, as in Fig. 5
    assert np.exp(res.x) > 4.569


def test_fig6_lower_stiffness_shorter_tau(triana_pendulum):
    taus = [sp.time_constant(triana_pendulum.with_params(tank_pivot_stiffness=(k, k, 0)), 60).tau_s
            for k in (10.0, 30.0, 54.74, 80.0)]
    assert all(a < b for a, b in zip(taus, taus[1:]))


def test_swirl_suppressed_by_small_spin_inertia(tmp_path):
    """Near-zero pendulum inertia about its own axis: less dissipation, a longer tau (paper)."""
    path = tmp_path / "small_spin.urdf"
    path.write_text(stacks.triana_pendulum(pendulum_spin=1e-6))
    nominal = sp.time_constant(sp.load("triana_pendulum"), 60).tau_s
    assert sp.time_constant(sp.load(path), 60).tau_s > 1.2 * nominal


def test_oblate_stack_decays_by_both_methods(tmp_path):
    """An oblate stack (Ispin > IT) with the Triana slug: the nutation decays (negative tau)."""
    i_ss = sp.slug_inertia(145.0, 0.3556)
    c_f = sp.flatley_damping(i_ss, 1800.0, 1200.0, 2 * np.pi)
    slug = builder.Slug("slug_pivot", "slug", (0, 0, 0), 145.0, i_ss, c_f)
    core = builder.core_for_totals("core", 2989.0, (0, 0, 0), (1200.0, 1200.0, 1800.0), [slug])
    path = tmp_path / "oblate.urdf"
    path.write_text(builder.write_urdf("oblate", core, [slug]))
    sm = sp.load(path)
    lin = sp.time_constant(sm, 60, "linear")
    sim = sp.time_constant(sm, 60, "simulate", duration=200.0)
    assert lin.tau_s < 0 and sim.tau_s < 0
    assert sim.tau_s == pytest.approx(lin.tau_s, rel=0.01)
    # at c_F the energy-sink formula holds for the oblate case too (with its sign)
    assert lin.tau_s == pytest.approx(sp.flatley_tau_min(i_ss, 1800.0, 1200.0, 2 * np.pi), rel=0.02)
