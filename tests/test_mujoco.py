"""Independent-engine cross-check (issue 5): the same stacks in MuJoCo (slosh_pin.crosscheck.mjcf) against slosh_pin.

MuJoCo is a test-only dependency: these tests skip when it is not installed, except under CI (env CI set),
where a missing MuJoCo is a failure. The converter's own text generation is tested without MuJoCo.

What is checked, from the bottom up:
* the MJCF reproduces the stack's mass, CM and inertia, and the kinematics/momenta/energy of random states;
* full nonlinear dynamics: at random large-angle states MuJoCo's accelerations equal pin.aba's when both get
  the same pivot torque;
* the pivot springs: identical for isotropic stiffness; for anisotropic stiffness MuJoCo's ball-joint law
  -K theta differs from ours -Jlog3^T K theta by exactly (1/2) theta x K theta + O(theta^3), and the hinge
  chain used instead agrees to O(theta^3) for Triana's K = (k, k, 0);
* the nutation time constant from MuJoCo RK4 + the same log-fit agrees with slosh_pin's to 1% (target of
  issue 5; measured agreement is 0.07% or better) on the Triana pendulum (disc variant: see below), the
  Triana slug, and three generated multi-tank stacks no other test was tuned on.
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
from slosh_pin import stacks as spacecraft  # (a fixture below is named "stacks")
from slosh_pin.crosscheck import mjcf
from slosh_pin.so3 import euler_rate_matrix
from slosh_pin.builder import Pendulum, RigidPart, Slug, core_for_totals, write_urdf
from slosh_pin.dynamics import Dynamics
from slosh_pin.pivot import pivot_torque, pivots_of
from slosh_pin.spin import initial_state, stack_axes

RPM = 60.0
W = 2 * np.pi
DT = 2.5e-3       # MuJoCo RK4 step (s): h |lambda|max <= 0.18 here; 2e-3 and 4e-3 give the same tau to 1e-5
DURATION = 300.0  # s: the log-fit skips the first 10%; slosh modes decay in seconds


def _ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


@pytest.fixture(scope="module")
def mujoco():
    try:
        import mujoco as mj
    except ImportError:
        if _ci():
            raise
        pytest.skip("mujoco not installed (test-only dependency: pip install mujoco)")
    return mj


# --- stacks ------------------------------------------------------------------------------------------

def triana_disc() -> str:
    """Triana pendulum with the pendulum's transverse moments = half its spin moment (a thin disc bob).

    The bundled literal reading (transverse 0, spin 0.35 kg m^2) violates the triangle inequality:
    MuJoCo refuses it (test_impossible_inertia_is_refused). The disc is the nearest physical stack.
    """
    spin = spacecraft.TRIANA_IO / spacecraft.TRIANA_PROPELLANT * spacecraft.TRIANA_M2
    return spacecraft.triana_pendulum(pendulum_transverse=spin / 2, pendulum_spin=spin)


def two_pendulums_and_slug() -> str:
    """Prolate stack: an anisotropic pendulum above the CM hanging toward it, an isotropic one below
    pointing up, and a slug off the CM on the axis."""
    tanks = [Pendulum("upper_pivot", "upper_bob", (0, 0, 1.6), (0, 0, -0.15), 30.0, (0.05, 0.05, 0.08),
                      (40.0, 40.0, 0.0), (3.0, 3.0, 3.0)),
             Pendulum("lower_pivot", "lower_bob", (0, 0, 0.1), (0, 0, 0.12), 20.0, (0.03, 0.03, 0.04),
                      (25.0, 25.0, 25.0), (2.0, 2.0, 2.0)),
             Slug("mid_slug", "slug", (0, 0, 1.2), 60.0, 1.5, 6.0),
             RigidPart("ballast", 40.0, (0.0, 0.0, 1.9), (0.4, 0.4, 0.3))]
    core = core_for_totals("core", 1500.0, (0, 0, 0.8), (900.0, 900.0, 300.0), tanks)
    return write_urdf("two_pendulums_slug", core, tanks)


def radial_ring(n: int, oblate: bool = False) -> str:
    """A symmetric ring of n off-axis pendulums pointing radially outward (relative equilibrium under
    spin), pivots at radius 0.5 m, 1.0 m above the origin."""
    tanks = []
    for i in range(n):
        a = 2 * np.pi * i / n
        u = np.array([np.cos(a), np.sin(a), 0.0])
        tanks.append(Pendulum(f"ring_pivot_{i}", f"ring_bob_{i}", tuple(0.5 * u + [0, 0, 1.0]), tuple(0.1 * u),
                              15.0, (0.02, 0.02, 0.02), (5.0,) * 3, (1.5,) * 3))
    it, isp = (700.0, 900.0) if oblate else (1100.0, 400.0)
    core = core_for_totals("core", 1200.0, (0, 0, 0.7), (it, it, isp), tanks)
    return write_urdf(f"ring{n}{'_oblate' if oblate else ''}", core, tanks)


STACKS = {
    "triana_disc": triana_disc,
    "triana_slug": spacecraft.triana_slug,
    "two_pendulums_slug": two_pendulums_and_slug,
    "ring4": lambda: radial_ring(4),
    "ring3_oblate": lambda: radial_ring(3, oblate=True),
}


@pytest.fixture(scope="module")
def stacks(tmp_path_factory):
    d = tmp_path_factory.mktemp("mj_stacks")
    out = {}
    for name, make in STACKS.items():
        p = d / f"{name}.urdf"
        p.write_text(make())
        out[name] = sp.load_urdf(p, name=name)
    return out


# --- without MuJoCo ------------------------------------------------------------------------------------

def test_module_does_not_import_mujoco():
    code = ("import sys, slosh_pin.crosscheck.mjcf as m; t = m.to_mjcf('triana_slug'); "
            "assert 'mujoco' not in sys.modules, 'imported'; assert '<freejoint' in t")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_impossible_inertia_is_refused(tmp_path):
    p = tmp_path / "literal.urdf"
    p.write_text(spacecraft.triana_pendulum(pendulum_transverse=0.0))
    with pytest.raises(sp.SloshModelError, match=r"literal.urdf: link 'pendulum' <inertial>.*triangle"):
        mjcf.to_mjcf(p)


def test_bad_pivot_option():
    with pytest.raises(sp.SloshModelError, match="pivot='gimbal'"):
        mjcf.to_mjcf("triana_slug", pivot="gimbal")


# --- with MuJoCo ---------------------------------------------------------------------------------------

def _random_state(sm, rng, angle=0.5):
    q = pin.neutral(sm.model)
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(size=3))).coeffs()
    q[:3] = rng.normal(size=3)
    for j in sm.slosh:
        q[j.idx_q:j.idx_q + 4] = pin.Quaternion(pin.exp3(angle * rng.normal(size=3))).coeffs()
    return q, rng.normal(size=sm.model.nv)


@pytest.mark.parametrize("name", list(STACKS))
def test_mass_properties_and_momenta(mujoco, stacks, name):
    """Converted model: same mass, CM, inertia at rest; same momenta and energy at random states."""
    sm = stacks[name]
    m = mjcf.compile_model(sm, DT)
    ax, ma = stack_axes(sm), mjcf.mass_properties(m)
    assert ma.mass == pytest.approx(ax.mass, rel=1e-12)
    np.testing.assert_allclose(ma.com, ax.com, atol=1e-12)
    np.testing.assert_allclose(ma.inertia, ax.inertia, atol=1e-9 * np.abs(ax.inertia).max())
    rng = np.random.default_rng(5)
    d = mujoco.MjData(m)
    dyn = Dynamics(sm)
    for _ in range(3):
        q, v = _random_state(sm, rng)
        d.qpos[:], d.qvel[:] = mjcf.state_from_pinocchio(m, sm, q, v)
        mujoco.mj_forward(m, d)
        _, h, p = mjcf.nutation_and_momentum(m, d, ma.spin)
        p_ref, h_ref = dyn.momentum(q, v)
        scale = 1.0 + np.linalg.norm(h_ref) + np.linalg.norm(p_ref)
        np.testing.assert_allclose(h, h_ref, atol=1e-11 * scale)
        np.testing.assert_allclose(p, p_ref, atol=1e-11 * scale)
        ke = pin.computeKineticEnergy(sm.model, dyn.data, q, v)
        assert d.energy[1] == pytest.approx(ke, rel=1e-11)


def _mujoco_pivot_torque(m, d, joint):
    """MuJoCo's pivot torque in the joint frame: ball dofs directly; hinge forces Q mapped by J^-T."""
    kind, qa, da = mjcf._pivot_dofs(m, joint)
    gen = d.qfrc_passive[da:da + 3] + d.qfrc_actuator[da:da + 3]
    if kind == "ball":
        return gen
    return np.linalg.solve(euler_rate_matrix(d.qpos[qa:qa + 3]).T, gen)


@pytest.mark.parametrize("name", ["triana_disc", "two_pendulums_slug", "ring4"])
def test_full_dynamics_agree(mujoco, stacks, name):
    """At random large-angle states (pivots ~0.5 rad, arbitrary rates) MuJoCo's root angular
    acceleration equals Pinocchio ABA's when ABA is given MuJoCo's pivot torques: the converted
    model has the same inertias, geometry and Coriolis/centrifugal terms, not only the same linearisation."""
    sm = stacks[name]
    m = mjcf.compile_model(sm, DT)
    d = mujoco.MjData(m)
    data = sm.model.createData()
    rng = np.random.default_rng(11)
    for _ in range(3):
        q, v = _random_state(sm, rng)
        d.qpos[:], d.qvel[:] = mjcf.state_from_pinocchio(m, sm, q, v)
        mujoco.mj_forward(m, d)
        tau = np.zeros(sm.model.nv)
        for j in sm.slosh:
            tau[j.idx_v:j.idx_v + 3] = _mujoco_pivot_torque(m, d, j.name)
        a = pin.aba(sm.model, data, q, v, tau)
        np.testing.assert_allclose(d.qacc[3:6], a[3:6], atol=1e-9 * (1 + np.abs(a[3:6]).max()))
        for j in sm.slosh:  # ball pivots: joint accelerations are the same coordinates in both engines
            kind, _, da = mjcf._pivot_dofs(m, j.name)
            if kind == "ball":
                np.testing.assert_allclose(d.qacc[da:da + 3], a[j.idx_v:j.idx_v + 3],
                                           atol=1e-9 * (1 + np.abs(a).max()))


def _torques_along(mujoco, sm, pivot, direction, scales):
    """(theta, ours, MuJoCo's) pivot torque of the first slosh joint rotated by s * direction."""
    m = mjcf.compile_model(sm, DT, pivot)
    d = mujoco.MjData(m)
    j = sm.slosh[0]
    pv = pivots_of(sm)
    out = []
    for s in scales:
        th = s * direction
        q = pin.neutral(sm.model)
        q[j.idx_q:j.idx_q + 4] = pin.Quaternion(pin.exp3(th)).coeffs()
        v = np.zeros(sm.model.nv)
        ours = pivot_torque(pv, q, v, sm.model.nv)[j.idx_v:j.idx_v + 3]
        d.qpos[:], d.qvel[:] = mjcf.state_from_pinocchio(m, sm, q, v)
        mujoco.mj_forward(m, d)
        out.append((th, ours, _mujoco_pivot_torque(m, d, j.name)))
    return out


DIRECTION = np.array([0.6, -0.3, 0.74]) / np.linalg.norm([0.6, -0.3, 0.74])


def test_isotropic_ball_spring_identical(mujoco, stacks):
    """Isotropic K: MuJoCo's ball spring -k log(q) is ours exactly (Jlog3^T theta = theta), at any angle;
    the damper too (rates are child-frame in both engines)."""
    sm = stacks["two_pendulums_slug"]  # first pivot is anisotropic: use the lower (isotropic) one
    j = sm.joint("lower_pivot")
    m = mjcf.compile_model(sm, DT)
    d = mujoco.MjData(m)
    pv = pivots_of(sm)
    q, v = _random_state(sm, np.random.default_rng(3), angle=1.0)
    d.qpos[:], d.qvel[:] = mjcf.state_from_pinocchio(m, sm, q, v)
    mujoco.mj_forward(m, d)
    ours = pivot_torque(pv, q, v, sm.model.nv)[j.idx_v:j.idx_v + 3]
    np.testing.assert_allclose(_mujoco_pivot_torque(m, d, j.name), ours, rtol=1e-12, atol=1e-12)


def test_anisotropic_ball_spring_second_order(mujoco, stacks):
    """K = (k, k, 0) on a MuJoCo ball joint (per-axis actuators): tau_ours - tau_mj = 1/2 theta x K theta
    + O(theta^3). Halving theta divides the difference by 4 and the remainder by 8."""
    sm = stacks["triana_disc"]
    k = np.array(sm.slosh[0].stiffness)
    rows = _torques_along(mujoco, sm, "ball", DIRECTION, [0.04, 0.02, 0.01])
    diffs, rests = [], []
    for th, ours, theirs in rows:
        np.testing.assert_allclose(theirs, -k * th, rtol=1e-12, atol=1e-14)  # MuJoCo's law: -K theta
        diffs.append(np.linalg.norm(ours - theirs))
        rests.append(np.linalg.norm(ours - theirs - 0.5 * np.cross(th, k * th)))
    for a, b in zip(diffs, diffs[1:]):
        assert a / b == pytest.approx(4.0, rel=0.02)
    for a, b in zip(rests, rests[1:]):
        assert a / b == pytest.approx(8.0, rel=0.05)
    assert rests[-1] < 0.01 * diffs[-1]


def test_hinge_chain_spring_third_order(mujoco, stacks):
    """The default for anisotropic K: an x-y-z hinge chain with per-hinge springs (a potential force).
    For Triana's K = (k, k, 0) its torque equals ours to O(theta^3): halving theta divides the difference
    by 8 (with a swirl stiffness kz the potentials differ by kz a b g / 2 and the torques at second order)."""
    sm = stacks["triana_disc"]
    rows = _torques_along(mujoco, sm, "auto", DIRECTION, [0.04, 0.02, 0.01])
    diffs = [np.linalg.norm(ours - theirs) for _, ours, theirs in rows]
    for a, b in zip(diffs, diffs[1:]):
        assert a / b == pytest.approx(8.0, rel=0.05)
    th, ours, _ = rows[-1]
    assert diffs[-1] < 1e-3 * np.linalg.norm(ours)


def test_converter_honours_overrides(mujoco, stacks):
    sm = stacks["triana_slug"].with_params(slug_pivot_damping=7.5)
    m = mjcf.compile_model(sm, DT)
    np.testing.assert_allclose(m.dof_damping[6:9], 7.5)


@pytest.mark.parametrize("name", list(STACKS))
def test_time_constant_matches_slosh_pin(mujoco, stacks, name):
    """MuJoCo RK4 + slosh_pin's log-fit on the nutation angle (spin axis vs angular momentum about the CM,
    mj_subtreeVel) against slosh_pin's linear time constant: within 1% (issue 5's target)."""
    sm = stacks[name]
    lin = sp.time_constant(sm, RPM, "linear").tau_s
    fit, hist = mjcf.time_constant(sm, RPM, duration=DURATION, dt=DT)
    assert np.sign(fit.tau_s) == np.sign(lin)
    assert fit.tau_s == pytest.approx(lin, rel=1e-2), f"MuJoCo {fit.tau_s:.6g} s vs slosh_pin {lin:.6g} s"
    # the MuJoCo run is healthy: free space, momentum about the CM conserved, CM at rest
    h0 = np.linalg.norm(hist.momentum[0])
    assert np.abs(hist.momentum - hist.momentum[0]).max() < 1e-7 * h0
    assert np.abs(hist.linear_momentum).max() < 1e-7 * h0


def test_same_initial_state_same_history(mujoco, stacks):
    """Triana slug from slosh_pin's own initial state: both engines' simulate-and-fit give the same tau
    (to 1e-4: two integrators of the same ODE) and the same nutation at the end."""
    sm = stacks["triana_slug"]
    q0, v0 = initial_state(sm, w=W, nutation_deg=1.0)
    from slosh_pin.simulate import default_step
    from slosh_pin.steady import SteadySpin
    # at rk8's default fixed step (a run without dt is error-controlled: its steps vary)
    hist = sp.simulate(sm, RPM, duration=DURATION, stop_growth=None, dt=default_step(SteadySpin(sm, w=W)))
    ours = sp.fit_time_constant(hist.t, hist.nutation)
    dt = hist.dt / 8  # MuJoCo's step divides slosh_pin's: both runs end at the same instant
    m = mjcf.compile_model(sm, dt)
    qp, qv = mjcf.state_from_pinocchio(m, sm, q0, v0)
    fit, mh = mjcf.time_constant(sm, RPM, duration=hist.t[-1], dt=dt, qpos0=qp, qvel0=qv, mj_model=m,
                                 stop_growth=None)
    assert fit.tau_s == pytest.approx(ours.tau_s, rel=1e-4)
    assert mh.t[-1] == pytest.approx(hist.t[-1], rel=1e-12)
    assert mh.nutation[-1] == pytest.approx(hist.nutation[-1], rel=1e-5)
