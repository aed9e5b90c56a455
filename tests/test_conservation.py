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


# An independent review's four-tank stack with products of inertia (stiffness ratio 11: etd4), 50 rpm,
# tau = 457 s: from 2 deg its nutation grows to 100 deg within 2000 s.
FOUR_POI_URDF = """<?xml version="1.0"?>
<robot name="four_poi">
  <link name="core">
    <inertial>
      <origin xyz="-0.0119060614562 -0.00361623225047 0.596186440678" rpy="0 0 0"/>
      <mass value="1180"/>
      <inertia ixx="979.330489521" ixy="38.5328469217" ixz="-17.748169109" iyy="915.316987352" iyz="28.0809874718" izz="328.841798907"/>
    </inertial>
  </link>
  <link name="a">
    <inertial>
      <origin xyz="0.118176930361 0.02083778132 0" rpy="0 0 0"/>
      <mass value="45"/>
      <inertia ixx="0.15" ixy="0" ixz="0" iyy="0.15" iyz="0" izz="0.15"/>
    </inertial>
  </link>
  <joint name="a_pivot" type="floating">
    <parent link="core"/>
    <child link="a"/>
    <origin xyz="0.541644264157 0.0955064977168 0.6" rpy="0 0 0"/>
  </joint>
  <slosh joint="a_pivot" model="pendulum" stiffness="8 8 8" damping="2 2 2"/>
  <link name="b">
    <inertial>
      <origin xyz="-0.02083778132 0.118176930361 0" rpy="0 0 0"/>
      <mass value="30"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <joint name="b_pivot" type="floating">
    <parent link="core"/>
    <child link="b"/>
    <origin xyz="-0.0781416799501 0.443163488855 0.8" rpy="0 0 0"/>
  </joint>
  <slosh joint="b_pivot" model="pendulum" stiffness="3 3 3" damping="1.2 1.2 1.2"/>
  <link name="c">
    <inertial>
      <origin xyz="-0.112763114494 -0.0410424171991 -0.04" rpy="0 0 0"/>
      <mass value="25"/>
      <inertia ixx="0.08" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/>
    </inertial>
  </link>
  <joint name="c_pivot" type="floating">
    <parent link="core"/>
    <child link="c"/>
    <origin xyz="-0.563815572472 -0.205212085995 0.5" rpy="0 0 0"/>
  </joint>
  <slosh joint="c_pivot" model="pendulum" stiffness="12 12 12" damping="0.8 0.8 0.8"/>
  <link name="d">
    <inertial>
      <origin xyz="0.0410424171991 -0.112763114494 0" rpy="0 0 0"/>
      <mass value="20"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
  </link>
  <joint name="d_pivot" type="floating">
    <parent link="core"/>
    <child link="d"/>
    <origin xyz="0.171010071663 -0.469846310393 0.7" rpy="0 0 0"/>
  </joint>
  <slosh joint="d_pivot" model="pendulum" stiffness="5 5 5" damping="3 3 3"/>
</robot>
"""


def test_a_stiff_stack_growing_far_from_steady_spin_runs_healthy_by_default(tmp_path):
    """A run without dt on a stiff stack takes etd4 only while its nutation cannot grow past
    ETD_STIFF_LARGEST_DEG; this one can (2 -> 100 deg), so it runs rk8, whose adaptive steps follow the
    stiff modes. etd4 (at 1e-4, the previous default) drifted its angular momentum past MOMENTUM_RTOL
    at 1687 s (session 13's review); the same stack bounded to 10x growth from 0.5 deg keeps etd4."""
    from slosh_pin.simulate import MOMENTUM_RTOL
    path = tmp_path / "four_poi.urdf"
    path.write_text(FOUR_POI_URDF)
    sm = sp.load(str(path))
    h = sp.simulate(sm, 50.0, nutation_deg=2.0, duration=2000.0, stop_growth=None)
    big = np.linalg.norm(h.momentum, axis=1)
    assert h.integrator == "rk8" and h.nutation_deg.max() > 90.0
    assert np.abs(big / big[0] - 1).max() < 1e-3 * MOMENTUM_RTOL
    assert sp.simulate(sm, 50.0, nutation_deg=0.5, duration=5.0).integrator == "etd4"
