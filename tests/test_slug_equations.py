"""Pinocchio's accelerations for the 2-body slug vs the paper's velocity equations (2b), (2c).

(2b)  (I - Iss) w1_dot = - w1 x (I w1) + c Omega        (system rotation, core-body axes)
(2c)  Iss Omega_dot   = - Iss w1_dot - w1 x (Iss Omega) - c Omega        (slug, relative rate)
(2a)  m v_cm_dot = 0
Written out here independently of slosh_pin's dynamics.
"""
import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
from slosh_pin.dynamics import Dynamics
from slosh_pin.spin import stack_axes


def paper_rates(inertia, i_ss, c, w1, omega):
    w1_dot = np.linalg.solve(inertia - i_ss * np.eye(3), -np.cross(w1, inertia @ w1) + c * omega)
    omega_dot = (-i_ss * w1_dot - np.cross(w1, i_ss * omega) - c * omega) / i_ss
    return w1_dot, omega_dot


@pytest.mark.parametrize("name", ["triana_slug", "fuse_prefire", "fuse_separation"])
def test_slug_accelerations_match_paper(name):
    sm = sp.load(name)
    ax = stack_axes(sm)
    j = sm.slosh[0]
    i_ss, c = sm.model.inertias[j.joint_id].inertia[0, 0], j.damping[0]
    dyn = Dynamics(sm)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = pin.randomConfiguration(sm.model, -np.ones(sm.model.nq), np.ones(sm.model.nq))
        q[:3] = rng.normal(size=3)
        w1 = rng.normal(size=3) * 3
        omega_core = rng.normal(size=3)          # slug rate relative to core, core axes
        r_joint = pin.Quaternion(q[j.idx_q:j.idx_q + 4]).matrix()
        v = np.zeros(sm.model.nv)
        v_cm = rng.normal(size=3)                # CM drift (root frame), must not matter
        v[:3] = v_cm - np.cross(w1, ax.com)
        v[3:6] = w1
        v[j.idx_v:j.idx_v + 3] = r_joint.T @ omega_core   # Pinocchio: child-frame rate
        a = dyn.acceleration(q, v)
        w1_dot, omega_dot = paper_rates(ax.inertia, i_ss, c, w1, omega_core)
        scale = np.abs(w1_dot).max() + np.abs(omega_dot).max()
        assert a[3:6] == pytest.approx(w1_dot, abs=1e-10 * scale)
        # d/dt of the child-frame components = R^T (Omega_dot), the Omega x Omega term vanishing
        assert a[j.idx_v:j.idx_v + 3] == pytest.approx(r_joint.T @ omega_dot, abs=1e-10 * scale)
        # (2a): the system CM does not accelerate
        pin.centerOfMass(sm.model, dyn.data, q, v, a)
        assert np.abs(dyn.data.acom[0]).max() < 1e-9 * scale
