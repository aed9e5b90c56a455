"""Conservation laws over long runs: the integrator and the dynamics together.

Zero damping: energy (kinetic + pivot springs) and angular momentum about the CM are constant; with
damping, momentum is still conserved and energy never increases (the damper only dissipates).
"""
import numpy as np
import pytest

import slosh_pin as sp
from slosh_pin.fit import fit_time_constant


@pytest.fixture(scope="module")
def undamped_pendulum(triana_pendulum):
    sm = triana_pendulum.with_params(tank_pivot_damping=0.0)
    return sp.simulate(sm, 60.0, duration=1000.0, stop_growth=None)


def _rel_drift(series):
    series = np.asarray(series)
    return np.abs(series - series[0]).max() / np.abs(series[0]).max()


def test_undamped_energy_and_momentum_conserved(undamped_pendulum):
    h = undamped_pendulum
    assert h.t[-1] == pytest.approx(1000.0, abs=h.dt)
    assert _rel_drift(h.energy) < 1e-8
    assert np.abs(h.momentum - h.momentum[0]).max() / np.linalg.norm(h.momentum[0]) < 1e-8
    assert np.abs(h.linear_momentum).max() < 1e-8 * np.linalg.norm(h.momentum[0])


def test_undamped_nutation_constant(undamped_pendulum):
    h = undamped_pendulum
    # only the slosh modes' small ripple, no trend: growth rate far below the physical 1/1634 s
    assert h.nutation_deg.max() - h.nutation_deg.min() < 0.005
    assert abs(1.0 / fit_time_constant(h.t, h.nutation).tau_s) < 1e-7


def test_undamped_slug_conserved(triana_slug):
    h = sp.simulate(triana_slug.with_params(slug_pivot_damping=0.0), 60.0, duration=1000.0,
                    stop_growth=None)
    assert _rel_drift(h.energy) < 1e-8
    assert np.abs(h.momentum - h.momentum[0]).max() / np.linalg.norm(h.momentum[0]) < 1e-8


@pytest.mark.parametrize("name", ["triana_pendulum", "triana_slug"])
def test_damped_momentum_conserved_energy_decreasing(name):
    h = sp.simulate(sp.load(name), 60.0, duration=300.0)
    assert np.abs(h.momentum - h.momentum[0]).max() / np.linalg.norm(h.momentum[0]) < 1e-8
    de = np.diff(h.energy)
    assert np.all(de <= 1e-9 * h.energy[0])
    assert h.energy[-1] < h.energy[0]
    # the energy lost is what lets the prolate stack's nutation grow
    assert h.nutation[-1] > h.nutation[0]


@pytest.mark.parametrize("samples_per_spin", [4.0, 1.0])
def test_default_error_control_conserves_at_low_sample_rates(triana_slug, samples_per_spin):
    """A run without dt is error-controlled (rk8 at SIMULATE_RTOL); its steps may grow to the sample
    interval, so at few samples per spin they are long. The damped slug takes 0.25-1 s steps, and its
    angular momentum still holds over 1000 s, its energy never rising (session 13: at rtol 1e-4, 4
    samples per spin drifted |H| past the health bound, 1e-6, by 340 s)."""
    h = sp.simulate(triana_slug, 60.0, duration=1000.0, stop_growth=None, samples_per_spin=samples_per_spin)
    assert h.dt >= 0.25  # long steps were taken
    assert np.abs(h.momentum - h.momentum[0]).max() / np.linalg.norm(h.momentum[0]) < 2e-7
    assert np.diff(h.energy).max() <= 1e-9 * h.energy[0]
