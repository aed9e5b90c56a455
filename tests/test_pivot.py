"""The lean paths equal the straightforward ones: vectorised pivot torques vs per-joint Pinocchio,
the blockwise Lie chart vs the dense dIntegrate solve; and the spring is the gradient of its energy."""
import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
from slosh_pin import builder
from slosh_pin.dynamics import Dynamics
from slosh_pin.integrate import RKMK, LieChart, dexp_inverse_generic, rkmk_step, tableau
from slosh_pin.pivot import pivot_torque, pivot_torque_reference, pivots_of, rotation_vectors, spring_energy
from slosh_pin.so3 import VECTORISE_FROM, jr_inv_apply, quaternion_logs
from slosh_pin.spin import initial_state, nutation_angle


@pytest.fixture(scope="module")
def many_tanks(tmp_path_factory):
    tanks = [builder.Pendulum(f"p{i}", f"b{i}", (0, 0, 0.1 * i), (0, 0, -0.1), 1.0, (0, 0, 0.01),
                              (50 + i, 40, 3.0 * i), (1, 2, 0.5)) for i in range(12)]
    core = builder.core_for_totals("core", 3000, (0, 0, 0.5), (1800, 1800, 600), tanks)
    path = tmp_path_factory.mktemp("m") / "twelve.urdf"
    path.write_text(builder.write_urdf("twelve", core, tanks))
    return sp.load(path)


def _random_states(sm, n, seed):
    rng = np.random.default_rng(seed)
    m = sm.model
    for k in range(n):
        q = pin.randomConfiguration(m, -np.ones(m.nq), np.ones(m.nq))
        if k % 2:  # small and tiny joint angles too, either quaternion sign
            for j in sm.slosh:
                th = rng.normal(size=3) * 10.0 ** rng.uniform(-10, -1)
                q[j.idx_q:j.idx_q + 4] = pin.Quaternion(pin.exp3(th)).coeffs() * rng.choice([-1, 1])
        yield q, rng.normal(size=m.nv)


@pytest.mark.parametrize("which", ["triana_pendulum", "many"])
def test_lean_torque_equals_per_joint_pinocchio(which, many_tanks):
    """Scalar path (few joints) and vectorised path (many) against pin.log3 / pin.Jlog3 per joint."""
    sm = sp.load("triana_pendulum").with_params(tank_pivot_stiffness=(3, 5, 7)) if which != "many" else many_tanks
    pv = pivots_of(sm)
    for q, v in _random_states(sm, 200, 0):
        a = pivot_torque(pv, q, v, sm.model.nv)
        b = pivot_torque_reference(pv, q, v, sm.model.nv)
        assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max())


def test_quaternion_log_equals_pin_log3():
    rng = np.random.default_rng(1)
    for _ in range(500):
        th = rng.normal(size=3)
        th *= rng.uniform(1e-9, 3.1) / np.linalg.norm(th)
        quat = pin.Quaternion(pin.exp3(th)).coeffs() * rng.choice([-1, 1])
        assert quaternion_logs(quat[None, :])[0] == pytest.approx(th, abs=1e-12)


def test_jr_inverse_equals_pin_jlog3():
    rng = np.random.default_rng(2)
    for _ in range(300):
        th, y = rng.normal(size=3) * rng.uniform(1e-7, 1.0), rng.normal(size=3)
        jl = pin.Jlog3(pin.exp3(th))
        assert jr_inv_apply(th[None], y[None])[0] == pytest.approx(jl @ y, abs=1e-13)
        assert jr_inv_apply(th[None], y[None], transpose=True)[0] == pytest.approx(jl.T @ y, abs=1e-13)


@pytest.mark.parametrize("which", ["triana_pendulum", "many"])
def test_lie_chart_equals_dense_solve(which, many_tanks):
    sm = sp.load("triana_pendulum") if which == "triana_pendulum" else many_tanks
    chart = LieChart(sm.model)
    rng = np.random.default_rng(3)
    for q, v in _random_states(sm, 50, 4):
        u = rng.normal(size=sm.model.nv) * 0.5
        assert chart(sm.model, q, u, v) == pytest.approx(dexp_inverse_generic(sm.model, q, u, v), abs=1e-12)


def test_spring_is_gradient_of_its_energy(many_tanks):
    """tau_spring = -dV/du along the joint tangent (Lie-group derivative): the spring is conservative,
    also for anisotropic K (which the paper's plain -K theta is not, at second order)."""
    sm = many_tanks.with_joint_params({j.name: {"damping": 0.0} for j in many_tanks.slosh})
    pv = pivots_of(sm)
    for q, _ in _random_states(sm, 10, 5):
        tau = pivot_torque(pv, q, np.zeros(sm.model.nv), sm.model.nv)
        eps = 1e-6
        for i in range(6, sm.model.nv, 5):
            e = np.zeros(sm.model.nv)
            e[i] = eps
            dv = (spring_energy(pv, pin.integrate(sm.model, q, e)) -
                  spring_energy(pv, pin.integrate(sm.model, q, -e))) / (2 * eps)
            assert -dv == pytest.approx(tau[i], abs=1e-6 * max(1.0, abs(tau[i])))


@pytest.fixture(scope="module")
def triana_euler(tmp_path_factory):
    text = sp.models.path("triana_pendulum").read_text().replace(
        'damping="4.569 4.569 4.569"/>', 'damping="4.569 4.569 4.569" spring="euler_xyz"/>')
    assert 'spring="euler_xyz"' in text
    path = tmp_path_factory.mktemp("e") / "triana_euler.urdf"
    path.write_text(text)
    return sp.load(path)


def test_euler_spring_is_gradient_of_its_energy(triana_euler):
    sm = triana_euler.with_params(tank_pivot_stiffness=(54.74, 30.0, 7.0), tank_pivot_damping=0.0)
    pv = pivots_of(sm)
    assert sm.joint("tank_pivot").spring == "euler_xyz" and not pv.fast
    for q, _ in _random_states(sm, 20, 6):
        tau = pivot_torque(pv, q, np.zeros(sm.model.nv), sm.model.nv)
        for i in range(6, 9):
            e = np.zeros(sm.model.nv)
            e[i] = 1e-6
            dv = (spring_energy(pv, pin.integrate(sm.model, q, e)) -
                  spring_energy(pv, pin.integrate(sm.model, q, -e))) / 2e-6
            assert -dv == pytest.approx(tau[i], abs=1e-6 * max(1.0, abs(tau[i])))


def test_euler_spring_tilt_stiffness_ignores_swirl(triana_euler, triana_pendulum):
    """A pure tilt b on top of a swirl c: the Euler law's restoring torque does not depend on c; the
    rotation-vector law's grows like ((c/2)/sin(c/2))^2 (the second-order effect in docs/validation.md)."""
    def tilt_torque(sm, c):
        q = pin.neutral(sm.model)
        q[7:11] = pin.Quaternion(pin.rpy.rpyToMatrix(0, 0.01, 0) @ pin.exp3(np.array([0, 0, c]))).coeffs()
        # rotate back into the tilt direction: torque magnitude about the tilt axis
        return np.linalg.norm(pivot_torque(pivots_of(sm), q, np.zeros(9), 9)[6:8])
    e0, e1 = tilt_torque(triana_euler, 0.0), tilt_torque(triana_euler, 1.5)
    r0, r1 = tilt_torque(triana_pendulum, 0.0), tilt_torque(triana_pendulum, 1.5)
    assert e1 == pytest.approx(e0, rel=1e-4)
    assert r1 / r0 == pytest.approx((0.75 / np.sin(0.75)) ** 2, rel=0.01)


def test_euler_spring_same_linearisation_conserves_energy(triana_euler, triana_pendulum):
    assert sp.time_constant(triana_euler, 60).tau_s == pytest.approx(
        sp.time_constant(triana_pendulum, 60).tau_s, rel=1e-12)
    h = sp.simulate(triana_euler.with_params(tank_pivot_damping=0.0), 60, duration=200.0, stop_growth=None)
    assert np.abs(h.energy / h.energy[0] - 1).max() < 1e-9


def test_unknown_spring_law(tmp_path):
    text = sp.models.path("triana_pendulum").read_text().replace(
        'damping="4.569 4.569 4.569"/>', 'damping="4.569" spring="bungee"/>')
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(sp.SloshModelError, match="bungee"):
        sp.load(path)


# --- the lean simulation loop against the straightforward one (issue 6) -----------------------------

@pytest.fixture(scope="module")
def three_tanks(tmp_path_factory):
    """Three anisotropic pendulums: the plain-float torque path (fewer than VECTORISE_FROM joints)."""
    tanks = [builder.Pendulum(f"p{i}", f"b{i}", (0.2 * i, 0, 0.3 * i), (0, 0, -0.2), 5.0, (0.1, 0.2, 0.05),
                              (30 + 10 * i, 20, 2.0 * i), (1, 2, 0.5 * i)) for i in range(3)]
    core = builder.core_for_totals("core", 1500, (0, 0, 0.5), (900, 1000, 500), tanks)
    path = tmp_path_factory.mktemp("m") / "three.urdf"
    path.write_text(builder.write_urdf("three", core, tanks))
    return sp.load(path)


def _reference_acceleration(sm):
    pv, data = pivots_of(sm), sm.model.createData()
    return lambda q, v: pin.aba(sm.model, data, q, v, pivot_torque_reference(pv, q, v, sm.model.nv))


@pytest.mark.parametrize("which", ["triana_pendulum", "three", "many"])
def test_lean_acceleration_equals_reference(which, three_tanks, many_tanks):
    sm = {"triana_pendulum": sp.load("triana_pendulum").with_params(tank_pivot_stiffness=(3, 5, 7)),
          "three": three_tanks, "many": many_tanks}[which]
    dyn = Dynamics(sm)
    # the case under test takes the path it is meant to: plain floats in one slice, or vectorised
    assert (dyn.pivots.n < VECTORISE_FROM and dyn.pivots.packed) == (which != "many")
    ref = _reference_acceleration(sm)
    for q, v in _random_states(sm, 60, 6):
        a, b = dyn.acceleration(q, v), ref(q, v)
        assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max())


@pytest.mark.parametrize("which", ["triana_pendulum", "three"])
def test_lean_stepper_equals_reference_step(which, three_tanks):
    """The run's stepper (blockwise chart, plain-float torques in a reused buffer) against single
    rkmk_steps with the dense dIntegrate solve and the per-joint Pinocchio torques: 50 rk8 steps of a
    nutating stack."""
    sm = sp.load("triana_pendulum") if which == "triana_pendulum" else three_tanks
    w = 2 * np.pi
    q0, v0 = initial_state(sm, w=w, nutation_deg=5.0)
    v0[6:] += 0.3  # the slosh bodies moving too
    h, tab = 0.05, tableau("rk8")
    lean = RKMK(sm.model, Dynamics(sm).acceleration, h, tab, LieChart(sm.model))
    ref = _reference_acceleration(sm)
    q, v, qr, vr = q0, v0, q0, v0
    for _ in range(50):
        q, v = lean.step(q, v)
        qr, vr = rkmk_step(sm.model, ref, qr, vr, h, tab)
    assert np.abs(pin.difference(sm.model, qr, q)).max() < 1e-11
    assert np.abs(v - vr).max() < 1e-11 * np.abs(vr).max()
    assert np.abs(pin.difference(sm.model, q0, q)).max() > 0.1  # it did move


def test_rotation_vectors_and_nutation_angle_lean_forms(three_tanks):
    pv = pivots_of(three_tanks)
    for q, v in _random_states(three_tanks, 30, 7):
        assert rotation_vectors(pv, q) == pytest.approx(quaternion_logs(q[pv.quat_index]), abs=1e-13)
        a, hb = v[:3] / np.linalg.norm(v[:3]), v[3:6]
        expected = np.arctan2(np.linalg.norm(np.cross(a, hb)), a @ hb)
        assert nutation_angle(hb, a) == pytest.approx(expected, abs=1e-15)
