"""Linearisation about steady spin with Pinocchio's analytic ABA derivatives.

Steady spin (slosh bodies at rest at their neutral pose, or at the relative equilibrium
:mod:`slosh_pin.equilibrium` finds when the spin pulls them out of it; rigid spin about the stack's
principal axis through the CM) is an equilibrium of the reduced state

    x = (v, u_1, ..., u_n)      v: free-flyer twist (root frame) and joint rates; u_j: joint tangent

because with zero gravity the accelerations do not depend on the base pose (its columns of
d(ddq)/dq vanish; checked in the tests). Then

    A = [[ dA/dv + Minv dtau/dv ,  (dA/dq + Minv dtau/dq)[:, joints] ],
         [ S (joint rows of the identity) ,  0                         ]]

with dA/dq, dA/dv, Minv from ``pin.computeABADerivatives`` (tangent-space, consistent with
``pin.integrate``) and dtau from :func:`slosh_pin.pivot.pivot_jacobians`.

The nutation mode is the eigenpair whose velocity part lies most in the subspace of rigid transverse
rotations about the CM (kinetic-energy metric), not simply the largest real part: with strong slosh
modes a slosh eigenvalue can be the least stable one. tau = 1 / Re(lambda) (negative: decaying) and the
frequency is |Im(lambda)|, the body-frame nutation frequency (rad/s).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .dynamics import Dynamics
from .equilibrium import acceleration_residual, check_nutation_exists, relative_equilibrium
from .errors import SloshModelError
from .pivot import pivot_jacobians, pivot_torque
from .spin import StackAxes, cross3, stack_axes, steady_spin_velocity
from .urdf import SloshModel


@dataclass(frozen=True)
class LinearResult:
    """Linearisation about steady spin at ``w`` rad/s.

    a: state matrix of x = (v, joint tangents); eigenvalues (1/s); mode: index of the nutation mode;
    tau_s: 1/Re(lambda) (s, negative = decaying); frequency_rad_s: |Im(lambda)| (body frame);
    participation: fraction (0..1) of the mode's kinetic energy in rigid transverse rotation.
    """
    w: float
    a: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    mode: int
    tau_s: float
    frequency_rad_s: float
    participation: float
    rigid_frequency_rad_s: float

    @property
    def nutation_eigenvalue(self) -> complex:
        return complex(self.eigenvalues[self.mode])

    @property
    def fastest_rate(self) -> float:
        """Largest |lambda| (1/s): sets the integrator's step."""
        return float(np.abs(self.eigenvalues).max())


def state_matrix(sm: SloshModel, q: np.ndarray, v: np.ndarray, dyn: Dynamics | None = None) -> np.ndarray:
    """A = d(x_dot)/dx at (q, v), x = (v, slosh-joint tangents)."""
    dyn = dyn or Dynamics(sm)
    model, data, pv = dyn.model, dyn.data, dyn.pivots
    nv = model.nv
    tau = pivot_torque(pv, q, v, nv)
    ddq_dq, ddq_dv, minv = pin.computeABADerivatives(model, data, q, v, tau)
    dtau_dq, dtau_dv = pivot_jacobians(pv, q, nv)
    joint_cols = np.arange(6, nv)
    nj = len(joint_cols)
    a = np.zeros((nv + nj, nv + nj))
    a[:nv, :nv] = ddq_dv + minv @ dtau_dv
    a[:nv, nv:] = (ddq_dq + minv @ dtau_dq)[:, joint_cols]
    # du/dt = Jr(u)^-1 v_j: identity to first order at the neutral pose (u = 0)
    a[nv:, joint_cols] = np.eye(nj)
    return a


def equilibrium_residual(dyn: Dynamics, q: np.ndarray, v: np.ndarray) -> float:
    """Max |dv/dt| (1/s^2 or m/s^2) at a supposed steady-spin state: zero at a relative equilibrium."""
    return acceleration_residual(dyn, q, v)


def linearize(sm: SloshModel, w: float, axes: StackAxes | None = None) -> LinearResult:
    """Linearise about steady spin at ``w`` rad/s (see module doc) and pick out the nutation mode."""
    # Steady spin must be a relative equilibrium: the neutral pose when it is one, else the pose Newton
    # finds on the steady-spin conditions (slosh bodies at rest relative to the core, spin axis the
    # deflected stack's principal axis); SloshModelError naming the body when there is none.
    dyn = Dynamics(sm)
    eq = relative_equilibrium(sm, w, axes, dyn)
    axes, q, v = eq.axes, eq.q, eq.v
    from .timeconst import check_stable_spin  # (timeconst imports this module)
    check_stable_spin(sm, axes)
    check_nutation_exists(sm, axes)
    model = sm.model
    a = state_matrix(sm, q, v, dyn)
    if not np.all(np.isfinite(a)):  # e.g. masses or inertias so extreme that the derivatives overflow
        raise SloshModelError(
            f"{sm.source}: the linearisation at {w:.6g} rad/s is not finite (mass properties, stiffness "
            "or damping out of any physical range overflow the dynamics)")
    lam, vec = np.linalg.eig(a)

    # Rigid transverse rotations about the CM, as generalised velocities (joints at rest).
    nv = model.nv
    m = pin.crba(model, dyn.data, q)
    m = np.triu(m) + np.triu(m, 1).T
    basis = []
    for i in range(3):
        if i == axes.spin_index:
            continue
        e = axes.axes[:, i]
        phi = np.zeros(nv)
        phi[:3] = cross3(axes.com, e)
        phi[3:6] = e
        basis.append(phi)
    b = np.array(basis).T
    # every mode at once: kinetic energy of its velocity part and the part of it in rigid transverse
    # rotation (M-orthogonal projection onto span(b)); only oscillatory modes (Im > 0) compete
    dv = vec[:nv]
    mdv = m @ dv
    energy = np.real(np.einsum("ij,ij->j", np.conj(dv), mdv))
    proj = b.T @ mdv
    rigid = np.real(np.einsum("ij,ij->j", np.conj(proj), np.linalg.solve(b.T @ m @ b, proj)))
    candidate = (lam.imag > 1e-9 * max(1.0, w)) & (energy > 0)
    score = rigid / np.where(candidate, energy, 1.0)
    candidate &= np.isfinite(score)
    w_rigid = axes.rigid_nutation_frequency(w)
    if not candidate.any():
        raise SloshModelError(f"{sm.source}: no oscillatory nutation mode found at {w:.6g} rad/s")
    best = int(np.argmax(np.where(candidate, score, -1.0)))
    best_score = float(score[best])
    lk = lam[best]
    tau = np.inf if lk.real == 0 else 1.0 / lk.real
    return LinearResult(w, a, lam, vec, best, float(tau), float(abs(lk.imag)), best_score, w_rigid)
