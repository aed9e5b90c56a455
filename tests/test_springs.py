"""One set of invariants over every pivot spring law in the registry, and over every bundled model with
every law (as poliastro runs its propagators and dm_control its suite's tasks).

A spring law is a potential V(R) = 1/2 x^T K x on SO(3); what must hold for any such law:
* V >= 0, and V, the torque and its Jacobian at the neutral pose are 0, 0 and -K (so every law gives
  the same linearisation: the paper's -K theta to first order);
* the torque is the generalised force of V, tau = -dV/du (u: right-trivialised tangent, pin.integrate);
* d tau / d u of a conservative torque has the antisymmetric part [tau]x, from exp(u) exp(w) =
  exp(u + w + u x w / 2 + ...): J - J^T = [tau]x (its symmetric part is -Hessian of V);
* the singular set is flagged near it and not at the neutral pose.
"""
import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
from slosh_pin.pivot import pivot_jacobians, pivot_torque, pivot_torque_reference, pivots_of, spring_energy
from slosh_pin.springs import SPRING_LAWS
from slosh_pin.so3 import joint_rotation

K = np.array([54.74, 30.0, 7.0])

#: Per law: a rotation 1% short of its singular set, and a motion through its cut.
NEAR_SINGULAR = {
    "rotation_vector": (pin.exp3(np.array([0.0, 0.99 * np.pi, 0.0])),
                        (pin.exp3(np.array([0.0, 0.0, 0.98 * np.pi])), pin.exp3(np.array([0.0, 0.0, -0.98 * np.pi])))),
    "euler_xyz": (pin.rpy.rpyToMatrix(0.0, 0.99 * np.pi / 2, 0.0),
                  (pin.rpy.rpyToMatrix(0.98 * np.pi, 0.1, 0.0), pin.rpy.rpyToMatrix(-0.98 * np.pi, 0.1, 0.0))),
}


def _rotations(law, n, seed):
    """Random rotations up to 2 rad, away from the law's singular set."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        th = rng.normal(size=3)
        rot = pin.exp3(th * rng.uniform(1e-3, 2.0) / np.linalg.norm(th))
        if not law.singular(rot, "j", tuple(K), 0.8):
            out.append(rot)
    return out


def _skew(t):
    return np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])


@pytest.mark.parametrize("name", sorted(SPRING_LAWS))
def test_spring_law_invariants(name):
    law = SPRING_LAWS[name]
    assert law.name == name
    eye = np.eye(3)
    assert law.energy(eye, K) == 0.0 and np.abs(law.torque(eye, K)).max() == 0.0
    assert np.array_equal(law.jacobian(eye, K), -np.diag(K))
    assert law.singular(eye, "j", tuple(K), 0.95) == ""
    for rot in _rotations(law, 40, 1):
        assert law.energy(rot, K) >= 0.0
        tau = law.torque(rot, K)
        eps = 1e-6
        grad = np.array([(law.energy(rot @ pin.exp3(eps * e), K) - law.energy(rot @ pin.exp3(-eps * e), K))
                         / (2 * eps) for e in eye])
        assert -grad == pytest.approx(tau, abs=1e-6 * max(1.0, np.abs(tau).max()))
        jac = law.jacobian(rot, K)
        assert jac - jac.T == pytest.approx(_skew(tau), abs=1e-5 * max(1.0, np.abs(jac).max()))
    # first order: -K theta, with an error of second order (10x smaller theta, 100x smaller error)
    th = np.array([1e-3, -2e-3, 3e-3])
    err = [np.abs(law.torque(pin.exp3(s * th), K) + K * s * th).max() for s in (1.0, 0.1)]
    assert err[0] < 1e-2 * np.abs(K * th).max() and 80 < err[0] / err[1] < 120


@pytest.mark.parametrize("name", sorted(SPRING_LAWS))
def test_spring_law_singular_set(name):
    law = SPRING_LAWS[name]
    near, (before, after) = NEAR_SINGULAR[name]  # a law added to the registry needs its examples here
    assert "slosh joint 'j'" in law.singular(near, "j", tuple(K), 0.95)
    assert law.singular(near, "j", tuple(K), 0.999) == ""
    assert "passed through" in law.crossed(before, after, "j", tuple(K))
    assert law.crossed(before, before, "j", tuple(K)) == ""


def _with_law(sm, law):
    """Every slosh joint on spring law ``law``, with an anisotropic spring and no damping."""
    joints = tuple(dataclasses.replace(j, spring=law, stiffness=tuple(K), damping=(0.0, 0.0, 0.0))
                   for j in sm.slosh)
    return dataclasses.replace(sm, slosh=joints)


@pytest.mark.parametrize("law", sorted(SPRING_LAWS))
@pytest.mark.parametrize("model", sp.models.names())
def test_every_bundled_model_every_law(model, law):
    """On each bundled model: the lean torque equals the per-joint law, is -dV/du of the spring energy
    and has the Jacobian pivot_jacobians gives; and the steady-spin time constant does not depend on
    the law (all laws agree to first order)."""
    base = sp.load(model)
    sm = _with_law(base, law)
    pv, nv, m = pivots_of(sm), sm.model.nv, sm.model
    assert spring_energy(pv, pin.neutral(m)) == 0.0
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = pin.integrate(m, pin.neutral(m), np.concatenate([rng.normal(size=6), rng.uniform(-1, 1, nv - 6)]))
        tau = pivot_torque(pv, q, np.zeros(nv), nv)
        assert tau == pytest.approx(pivot_torque_reference(pv, q, np.zeros(nv), nv), abs=1e-9)
        dq, _ = pivot_jacobians(pv, q, nv)
        for i in range(6, nv):
            e = 1e-6 * np.eye(nv)[i]
            dv = (spring_energy(pv, pin.integrate(m, q, e)) - spring_energy(pv, pin.integrate(m, q, -e))) / 2e-6
            assert -dv == pytest.approx(tau[i], abs=1e-6 * max(1.0, abs(tau[i])))
            fd = (pivot_torque(pv, pin.integrate(m, q, e), np.zeros(nv), nv)
                  - pivot_torque(pv, pin.integrate(m, q, -e), np.zeros(nv), nv)) / 2e-6
            assert fd == pytest.approx(dq[:, i], abs=1e-5 * max(1.0, np.abs(dq).max()))
    others = [_with_law(base, other) for other in sorted(SPRING_LAWS) if other != law]
    tau0 = sp.time_constant(sm, 60).tau_s
    for other in others:
        assert sp.time_constant(other, 60).tau_s == pytest.approx(tau0, rel=1e-12)


@pytest.mark.parametrize("law", sorted(SPRING_LAWS))
def test_plain_float_torque_with_damping_matches_reference(law):
    """The hot loop's plain-float path of every law (torque_quat, with the damper) against the
    straightforward per-joint form (Euler law: numpy's solve of E^T u = K x)."""
    sm = _with_law(sp.load("triana_pendulum"), law).with_params(tank_pivot_stiffness=(54.74, 30.0, 7.0),
                                                                tank_pivot_damping=(4.5, 2.0, 0.7))
    pv, nv, m = pivots_of(sm), sm.model.nv, sm.model
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = pin.integrate(m, pin.neutral(m), np.concatenate([rng.normal(size=6), rng.uniform(-1.2, 1.2, nv - 6)]))
        v = rng.normal(size=nv)
        ref = pivot_torque_reference(pv, q, v, nv)
        assert pivot_torque(pv, q, v, nv) == pytest.approx(ref, rel=1e-12, abs=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("law", sorted(SPRING_LAWS))
@pytest.mark.parametrize("model", ["triana_slug", "fuse_prefire"])
def test_pivot_jacobian_shortcuts_equal_each_law(model, law):
    """pivot_jacobians skips the law for an unsprung joint and for a joint exactly at its neutral
    pose: bit for bit what each law's own jacobian gives there (zeros, -K), and the law itself
    elsewhere (tiny and large angles, either quaternion sign); the damper block -C everywhere."""
    sm = _with_law(sp.load(model), law)
    pv, nv, m = pivots_of(sm), sm.model.nv, sm.model
    rng = np.random.default_rng(5)
    poses = [pin.neutral(m)]
    for scale in (0.0, 1e-13, 1e-6, 0.5):
        q = pin.neutral(m)
        for j in sm.slosh:
            if scale:
                turn = pin.Quaternion(pin.exp3(scale * rng.normal(size=3))).coeffs()
                q[j.idx_q:j.idx_q + 4] = turn * rng.choice([-1, 1])
        poses.append(q)
    for q in poses:
        dq, dv = pivot_jacobians(pv, q, nv)
        for j, law_j, k, c in zip(sm.slosh, pv.laws, pv.stiffness, pv.damping):
            s = slice(j.idx_v, j.idx_v + 3)
            assert np.array_equal(dq[s, s], law_j.jacobian(joint_rotation(q, j.idx_q), k))
            assert np.array_equal(dv[s, s], -np.diag(c))
            assert not np.any(np.delete(dq[s], np.r_[s], axis=1)) and not np.any(np.delete(dv[s], np.r_[s], axis=1))
