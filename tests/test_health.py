"""Numerical health of simulations (issue 5): a run that diverges stops with a SloshModelError saying
when and what (non-finite state, quaternion norm drift, energy rising with damping on or moving with
it off, angular momentum drifting); the step comes from the model's fastest mode and can be overridden;
results are reproducible bit for bit; and long runs keep energy and momentum within the documented
tolerances (docs/hardening.md, "Numerical health").

The 10,000 s run takes a few minutes: it runs on demand, ``SLOSH_PIN_LONG=1 pytest -m slow``.
"""
import hashlib
import os
import re
import subprocess
import sys

import numpy as np
import pytest

import slosh_pin as sp
from slosh_pin.integrate import RKMK
from slosh_pin.simulate import ENERGY_RTOL, STEP_FACTOR, default_step
from slosh_pin.steady import SteadySpin

W = 2 * np.pi
# the module (slosh_pin.simulate is also the name of the function the package exports)
simulate_mod = sys.modules["slosh_pin.simulate"]


def stopped(call) -> str:
    with pytest.raises(sp.SloshModelError) as e:
        call()
    msg = str(e.value)
    assert "simulation stopped at t = " in msg and "try a smaller dt" in msg
    return msg


def when(msg: str) -> tuple[float, int]:
    m = re.search(r"at t = ([0-9.e+-]+) s \(step (\d+) of \d+, dt = ([0-9.e+-]+) s", msg)
    assert m, msg
    t, k, dt = float(m[1]), int(m[2]), float(m[3])
    assert t == pytest.approx(k * dt, rel=1e-5)
    return t, k


# --- real divergences: a step far beyond the fastest mode ----------------------------------------

@pytest.mark.filterwarnings("error")
def test_step_too_large_energy_rises_with_damping_on(triana_pendulum):
    """dt = 1 s is 15 / |lambda|max: RK8 is unstable there and the energy explodes at the first step."""
    msg = stopped(lambda: sp.simulate(triana_pendulum, 60, duration=100.0, dt=1.0))
    assert when(msg) == (1.0, 1)
    assert "energy rose from 11359.356" in msg and "with damping on" in msg
    from slosh_pin.simulate import STEP_FACTOR
    assert f"14.7 / |lambda|max, the default {STEP_FACTOR['rk8']} / |lambda|max" in msg
    assert triana_pendulum.source in msg


@pytest.mark.filterwarnings("error")
def test_step_too_large_state_goes_non_finite(triana_pendulum):
    """Sampled rarely, the same blow-up is caught by the every-step check as NaN/inf, at the step it
    happens, naming the parts of the state affected (and without numpy overflow warnings first)."""
    msg = stopped(lambda: sp.simulate(triana_pendulum, 60, duration=100.0, dt=2.0, samples_per_spin=0.01))
    t, k = when(msg)
    assert k <= 3 and "non-finite (NaN/inf) state of the core body (free-flyer)" in msg


def test_inaccurate_step_breaks_momentum(triana_pendulum):
    """dt = 7 / |lambda|max with RK8: not yet NaN, but the angular momentum about the CM (conserved: no
    external torque) moves by 0.2% in one step."""
    msg = stopped(lambda: sp.simulate(triana_pendulum, 60, duration=100.0, dt=0.5))
    assert when(msg) == (0.5, 1)
    assert "angular momentum about the CM moved by" in msg and "MOMENTUM_RTOL" in msg


def test_undamped_energy_may_not_fall(triana_pendulum):
    """Zero damping: RK4 at 42x its default step dissipates numerically; the energy must be conserved,
    so the run stops instead of reporting a spuriously decaying nutation."""
    sm = triana_pendulum.with_params(tank_pivot_damping=0.0)
    msg = stopped(lambda: sp.simulate(sm, 60, duration=100.0, dt=0.3, integrator="rk4"))
    assert "energy fell" in msg and "with zero damping" in msg and "it is conserved" in msg


# --- each detector by fault injection into one integrator step -----------------------------------

def _faulty_step(at_step, fault):
    """An RKMK.step that applies ``fault`` to the state from step ``at_step`` on (RKMK is the fixed-step
    path: the runs below give dt, since a run without one is error-controlled)."""
    calls = {"n": 0}
    clean = RKMK.step

    def step(self, q, v):
        q, v = clean(self, q, v)
        calls["n"] += 1
        if calls["n"] >= at_step:
            q, v = fault(q.copy(), v.copy())
        return q, v
    return step


def test_quaternion_norm_drift_detected(triana_pendulum, monkeypatch):
    """RKMK keeps quaternions unit to 1e-16; one that drifts (here the pendulum's, scaled by 1 + 1e-6
    from step 40 on) is reported with the joint, the norm and the time."""
    def fault(q, v):
        q[7:11] *= 1 + 1e-6
        return q, v
    monkeypatch.setattr(RKMK, "step", _faulty_step(40, fault))
    dt = default_step(SteadySpin(triana_pendulum, w=W))
    msg = stopped(lambda: sp.simulate(triana_pendulum, 60, duration=10.0, dt=dt))
    t, k = when(msg)
    every = round(2 * np.pi / W / 8 / dt)
    assert 40 <= k < 40 + every  # at the first sample after the fault
    assert "quaternion of the slosh joint 'tank_pivot' has norm 1.000001" in msg


def test_non_finite_detected_at_its_step(triana_pendulum, monkeypatch):
    def fault(q, v):
        v[7] = np.nan
        return q, v
    monkeypatch.setattr(RKMK, "step", _faulty_step(13, fault))
    msg = stopped(lambda: sp.simulate(triana_pendulum, 60, duration=10.0, dt=default_step(SteadySpin(triana_pendulum, w=W))))
    assert when(msg)[1] == 13
    assert "non-finite (NaN/inf) state of the slosh joint 'tank_pivot'" in msg
    assert "core body" not in msg


def test_energy_rise_detected(triana_pendulum, monkeypatch):
    """A 1e-5 kick to the pendulum's rate adds energy a damper cannot: caught at the next sample."""
    def fault(q, v):
        v[6:9] += 0.05
        return q, v
    monkeypatch.setattr(RKMK, "step", _faulty_step(100, fault))
    msg = stopped(lambda: sp.simulate(triana_pendulum, 60, duration=10.0, dt=default_step(SteadySpin(triana_pendulum, w=W))))
    assert "energy rose" in msg and "with damping on" in msg and when(msg)[1] >= 100


def test_integrator_exception_becomes_a_clear_error(triana_pendulum, monkeypatch):
    def step(*args):
        raise RuntimeError("The input argument is not normalized")
    monkeypatch.setattr(RKMK, "step", step)
    msg = stopped(lambda: sp.simulate(triana_pendulum, 60, duration=1.0, dt=default_step(SteadySpin(triana_pendulum, w=W))))
    assert when(msg)[1] == 1 and "integrator step failed (RuntimeError: The input argument" in msg


# --- the step size --------------------------------------------------------------------------------

@pytest.mark.parametrize("integrator", ["rk8", "rk4"])
def test_step_from_the_fastest_mode(triana_pendulum, integrator):
    """default dt = STEP_FACTOR / |lambda|max: a 10x stiffer pivot has a faster mode and a smaller
    step, with the same dt |lambda|max."""
    stiff = triana_pendulum.with_params(tank_pivot_stiffness=(547.4, 547.4, 0.0))
    for sm in (triana_pendulum, stiff):
        rate = sp.linearize(sm, 60).fastest_rate
        assert default_step(SteadySpin(sm, w=W), integrator) * rate == pytest.approx(STEP_FACTOR[integrator], rel=1e-12)
    assert sp.linearize(stiff, 60).fastest_rate > 2 * sp.linearize(triana_pendulum, 60).fastest_rate
    assert default_step(SteadySpin(stiff, w=W), integrator) < default_step(SteadySpin(triana_pendulum, w=W), integrator) / 2


def test_step_override(triana_slug):
    h = sp.simulate(triana_slug, 60, duration=2.0, dt=0.01)
    assert h.dt == 0.01 and h.t[-1] == pytest.approx(2.0)
    assert np.diff(h.t)[:-1] == pytest.approx(np.full(len(h.t) - 2, 0.13))  # 1/8 spin, in whole steps
    # without dt a run is error-controlled (rk8 with DOP853's estimate at SIMULATE_RTOL, steps up to the
    # sample interval); the default fixed step is rk4's, which has no estimate
    h = sp.simulate(triana_slug, 60, duration=2.0)
    assert h.t[1] == pytest.approx(0.125, rel=1e-12) and h.dt > 2 * default_step(SteadySpin(triana_slug, w=W))
    assert sp.simulate(triana_slug, 60, duration=2.0, integrator="rk4").dt == pytest.approx(
        default_step(SteadySpin(triana_slug, w=W), "rk4"), rel=1e-12)


# --- reproducibility ------------------------------------------------------------------------------

FIELDS = ("t", "nutation", "spin_rate", "energy", "momentum", "linear_momentum", "joint_angles",
          "joint_rates", "q", "v")
RUN = "import slosh_pin as sp; h = sp.simulate(sp.load('triana_pendulum'), 60, nutation_deg=2.0, duration=5.0)"


def digest(h) -> str:
    d = hashlib.sha256()
    for f in FIELDS:
        d.update(np.ascontiguousarray(getattr(h, f), dtype=np.float64).tobytes())
    return d.hexdigest()


def test_bit_for_bit_reproducible(triana_pendulum):
    """Same inputs, same version: identical arrays (not merely close), in this process and in a fresh
    interpreter (no hidden state, no thread-dependent reductions)."""
    ns = {}
    exec(RUN, ns)
    a = ns["h"]
    b = sp.simulate(triana_pendulum, 60, nutation_deg=2.0, duration=5.0)
    for f in FIELDS:
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    code = RUN + (f"; import hashlib, numpy as np; d = hashlib.sha256()\nfor f in {FIELDS!r}: "
                  "d.update(np.ascontiguousarray(getattr(h, f), dtype=np.float64).tobytes())\nprint(d.hexdigest())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "OMP_NUM_THREADS": "2"})
    assert out.stdout.strip() == digest(a)


def test_linearisation_reproducible(triana_pendulum):
    a, b = sp.linearize(triana_pendulum, 60), sp.linearize(triana_pendulum, 60)
    assert a.tau_s == b.tau_s and np.array_equal(a.a, b.a)


# --- long runs (docs/hardening.md, "Numerical health": measured once, kept as a test on demand) ------

LONG = pytest.mark.skipif(not os.environ.get("SLOSH_PIN_LONG"),
                          reason="10,000 s runs take minutes: set SLOSH_PIN_LONG=1")


@pytest.mark.slow
@LONG
def test_10000_s_undamped(triana_pendulum):
    """Measured: |dE|/E 5.6e-14, |dH|/|H| 4.7e-14, nutation 0.9984..1.0000 deg, quaternions 2e-16."""
    h = sp.simulate(triana_pendulum.with_params(tank_pivot_damping=0.0), 60, duration=10000.0,
                    stop_growth=None)
    assert h.t[-1] == pytest.approx(10000.0, abs=h.dt)
    assert np.abs(h.energy - h.energy[0]).max() / h.energy[0] < 1e-12
    assert np.linalg.norm(h.momentum - h.momentum[0], axis=1).max() / np.linalg.norm(h.momentum[0]) < 1e-12
    assert h.nutation_deg.min() > 0.995 and h.nutation_deg.max() < 1.0 + 1e-9
    assert np.abs(np.linalg.norm(h.q[:, 3:7], axis=1) - 1).max() < 1e-14


@pytest.mark.slow
@LONG
def test_10000_s_damped(triana_pendulum):
    """Nominal damping, run to 55 deg of nutation (energy -46%): measured |dH|/|H| 8.0e-13, energy
    falling at every sample, |p| 9e-10 kg m/s."""
    h = sp.simulate(triana_pendulum, 60, duration=10000.0, stop_growth=None)
    assert h.t[-1] == pytest.approx(10000.0, abs=h.dt)
    assert np.linalg.norm(h.momentum - h.momentum[0], axis=1).max() / np.linalg.norm(h.momentum[0]) < 5e-12
    assert np.diff(h.energy).max() <= 1e-13 * h.energy[0]
    assert 0.4 < 1 - h.energy[-1] / h.energy[0] < 0.5
    assert 50 < h.nutation_deg[-1] < 60
    assert np.abs(h.linear_momentum).max() < 1e-8


def test_spring_cut_named_when_it_is_the_cause(triana_pendulum):
    """Undamped, swirling through 180 deg: the pivot spring's potential 1/2 theta^T K theta (theta =
    log R) has a kink at the cut |theta| = pi when K is anisotropic (Triana: 54.74, 54.74, 0), so the
    energy jumps there at a fixed step (the default fixed step and 0.005 s). The message says so instead
    of suggesting a smaller dt. The error-controlled default shortens its steps at the kink (DOP853's
    estimate sees it) and goes through with the energy within its bound."""
    import pinocchio as pin
    from slosh_pin.spin import stack_axes, steady_spin_velocity
    sm = triana_pendulum.with_params(tank_pivot_damping=0.0)
    q0 = pin.neutral(sm.model)
    q0[7:11] = pin.Quaternion(pin.exp3(np.radians([15.0, 0, 0])) @ pin.exp3(np.radians([0, 0, 170.0]))).coeffs()
    v0 = steady_spin_velocity(sm, stack_axes(sm), w=W)
    v0[6:9] = [0, 0, 3.0]  # swirling at 3 rad/s
    h = sp.simulate(sm, 60, duration=20.0, q0=q0, v0=v0, stop_growth=None, samples_per_spin=64)
    assert np.degrees(np.linalg.norm(h.joint_angles[:, 0], axis=1)).max() > 179.9  # at the cut
    assert abs(h.energy[-1] / h.energy[0] - 1) < ENERGY_RTOL
    for dt in (default_step(SteadySpin(sm, w=W)), 0.005):
        with pytest.raises(sp.SloshModelError) as e:
            sp.simulate(sm, 60, duration=20.0, q0=q0, v0=v0, stop_growth=None, dt=dt)
        msg = str(e.value)
        assert re.search(r"energy (rose|fell)", msg)
        assert re.search(r"slosh joint 'tank_pivot' is turned 1[6-7]\d\.\d deg", msg)
        assert "near the 180 deg cut" in msg and "try a smaller dt" not in msg


def test_same_swirl_with_the_euler_spring_conserves_energy(tmp_path):
    """The cross-check: the same start with the x-y-z Euler-angle spring (tilt stiffness independent of
    the swirl, no swirl stiffness: no kink at 180 deg) swirls through the wrap conserving energy."""
    import pinocchio as pin
    from slosh_pin.spin import stack_axes, steady_spin_velocity
    text = sp.models.path("triana_pendulum").read_text()
    path = tmp_path / "euler.urdf"
    path.write_text(text.replace('model="pendulum"', 'model="pendulum" spring="euler_xyz"'))
    sm = sp.load(path).with_params(tank_pivot_damping=0.0)
    q0 = pin.neutral(sm.model)
    q0[7:11] = pin.Quaternion(pin.exp3(np.radians([15.0, 0, 0])) @ pin.exp3(np.radians([0, 0, 170.0]))).coeffs()
    v0 = steady_spin_velocity(sm, stack_axes(sm), w=W)
    v0[6:9] = [0, 0, 3.0]
    h = sp.simulate(sm, 60, duration=20.0, q0=q0, v0=v0, stop_growth=None, samples_per_spin=64,
                    dt=0.02)  # fine enough to sample the pass within 1 deg of the wrap
    assert np.degrees(np.linalg.norm(h.joint_angles[:, 0], axis=1)).max() > 179.0
    assert np.abs(h.energy - h.energy[0]).max() / h.energy[0] < 1e-11


FOUND_BY_PROPERTIES = """<?xml version="1.0"?>
<robot name="random">
  <link name="core"><inertial><origin xyz="0 0 -0.0110070850202"/><mass value="494"/>
    <inertia ixx="995.0124146" ixy="0" ixz="0" iyy="995.0124146" iyz="0" izz="1499.875"/></inertial></link>
  <link name="b0"><inertial><origin xyz="0 0 -0.09375"/><mass value="6"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0.125"/></inertial></link>
  <joint name="j0" type="floating"><parent link="core"/><child link="b0"/><origin xyz="0 0 1"/></joint>
  <slosh joint="j0" model="pendulum" stiffness="0.104093483918" damping="0"/>
</robot>"""


@pytest.mark.parametrize("dt", [0.126, 0.084])
def test_spring_cut_crossed_between_samples_is_named(tmp_path, dt):
    """Found by tests/test_properties.py (deep profile): an undamped weak-spring pendulum whipped round
    through 180 deg at t = 3.9 s; by the next sample it is back at 157 deg, so the pose alone does not
    show the cut. The jump in energy and momentum there (~1e-6 of E and |H| even at a 6x smaller step)
    is traced to the crossing."""
    path = tmp_path / "found.urdf"
    path.write_text(FOUND_BY_PROPERTIES)
    with pytest.raises(sp.SloshModelError) as e:
        sp.simulate(sp.load(path), 30, nutation_deg=3.0, duration=20.0, stop_growth=None, dt=dt)
    msg = str(e.value)
    t, _ = when(msg)
    assert 3.9 < t < 4.1
    assert "slosh joint 'j0' passed through the 180 deg cut" in msg and "try a smaller dt" not in msg


GIMBAL_FOUND_BY_PROPERTIES = """<?xml version="1.0"?>
<robot name="found">
  <link name="core"><inertial><origin xyz="0 0 -0.0480099789474"/><mass value="475"/>
    <inertia ixx="973.931185557" iyy="973.931185557" izz="1299.6344"/></inertial></link>
  <link name="b0"><inertial><mass value="2"/><inertia ixx="0.05" iyy="0.05" izz="0.05"/></inertial></link>
  <joint name="j0" type="floating"><parent link="core"/><child link="b0"/></joint>
  <slosh joint="j0" model="slug" damping="0"/>
  <link name="b1"><inertial><mass value="2"/><inertia ixx="0.1125" iyy="0.1125" izz="0.1125"/></inertial></link>
  <joint name="j1" type="floating"><parent link="core"/><child link="b1"/></joint>
  <slosh joint="j1" model="slug" damping="0"/>
  <link name="b2"><inertial><origin xyz="0 0 0.08594"/><mass value="21"/>
    <inertia ixx="0.04688" iyy="0.04688" izz="0.2031"/></inertial></link>
  <joint name="j2" type="floating"><parent link="core"/><child link="b2"/><origin xyz="0 0 1"/></joint>
  <slosh joint="j2" model="pendulum" spring="euler_xyz" stiffness="0.299018450544" damping="0"/>
</robot>"""


@pytest.mark.parametrize("dt", [0.112437, 0.0281093])
def test_euler_spring_gimbal_lock_is_named(tmp_path, dt):
    """Found by tests/test_properties.py (deep profile): an undamped weak Euler-angle spring on an
    inverted pendulum, thrown to b = 86 deg by 3 deg of nutation at 30 rpm. Near gimbal lock its torque
    grows as 1 / cos b (16x at 86 deg): at the default step the state overflows, at a quarter of it the
    energy jumps; both times the message names the cause, from the last pose before the failure."""
    path = tmp_path / "found.urdf"
    path.write_text(GIMBAL_FOUND_BY_PROPERTIES)
    with pytest.raises(sp.SloshModelError) as e:
        sp.simulate(sp.load(path), 30, nutation_deg=3.0, duration=20.0, stop_growth=None, dt=dt)
    msg = str(e.value)
    assert 4.2 < when(msg)[0] < 4.4
    m = re.search(r"slosh joint 'j2' is at Euler angle b = (\d+\.\d) deg, near the 90 deg gimbal lock", msg)
    assert m and float(m[1]) > 67.5
    assert "try a smaller dt" not in msg
