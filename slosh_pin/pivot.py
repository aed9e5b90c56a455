"""Pivot spring and damper torques on the slosh bodies (London 2001, Gamma_21 = -k theta - c theta_dot).

For each slosh joint with rotation R (child relative to its pivot frame, quaternion in q), rotation
vector theta = log(R) and relative angular rate omega (child frame, Pinocchio's spherical-joint v):

    tau = -Jlog(R)^T K theta - C omega        (N m, joint frame)

The spring term is the exact generalised force of the potential V = 1/2 theta^T K theta, so with zero
damping the energy E = T + V is conserved exactly by the continuous dynamics. Jlog(R) = I + O(theta), so
it equals the paper's -K theta to first order, and exactly for isotropic K (Jlog^T theta = theta).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .urdf import SloshModel


@dataclass(frozen=True)
class Pivots:
    """All slosh joints' indices and parameters as arrays: K, C are (n, 3) in N m/rad, N m s/rad."""
    idx_q: np.ndarray
    idx_v: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray

    @property
    def n(self) -> int:
        return len(self.idx_q)


def pivots_of(sm: SloshModel) -> Pivots:
    return Pivots(np.array([j.idx_q for j in sm.slosh], dtype=int),
                  np.array([j.idx_v for j in sm.slosh], dtype=int),
                  np.array([j.stiffness for j in sm.slosh], dtype=float).reshape(-1, 3),
                  np.array([j.damping for j in sm.slosh], dtype=float).reshape(-1, 3))


def joint_rotation(q: np.ndarray, iq: int) -> np.ndarray:
    """Rotation matrix of the spherical joint whose quaternion (x, y, z, w) starts at q[iq]."""
    return pin.Quaternion(q[iq:iq + 4]).normalized().matrix()


def rotation_vectors(pv: Pivots, q: np.ndarray) -> np.ndarray:
    """(n, 3) rotation vectors theta = log(R) of every slosh joint (rad)."""
    return np.array([pin.log3(joint_rotation(q, iq)) for iq in pv.idx_q]).reshape(-1, 3)


def spring_energy(pv: Pivots, q: np.ndarray) -> float:
    """Potential energy 1/2 sum theta^T K theta of all pivot springs (J)."""
    th = rotation_vectors(pv, q)
    return 0.5 * float(np.sum(pv.stiffness * th * th))


def pivot_torque(pv: Pivots, q: np.ndarray, v: np.ndarray, nv: int) -> np.ndarray:
    """Generalised force vector (nv,) of all pivot springs and dampers; zero on the free-flyer."""
    tau = np.zeros(nv)
    for iq, iv, k, c in zip(pv.idx_q, pv.idx_v, pv.stiffness, pv.damping):
        rot = joint_rotation(q, iq)
        th = pin.log3(rot)
        tau[iv:iv + 3] = -pin.Jlog3(rot).T @ (k * th) - c * v[iv:iv + 3]
    return tau


def pivot_jacobians(pv: Pivots, q: np.ndarray, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """d tau / d q (tangent, nv x nv) and d tau / d v (nv x nv) of :func:`pivot_torque`.

    Exact for the damper; for the spring, exact at theta = 0 (where d(Jlog^T K theta)/d theta = K) and
    computed by central differences on the Lie group elsewhere.
    """
    dq = np.zeros((nv, nv))
    dv = np.zeros((nv, nv))
    for iq, iv, k, c in zip(pv.idx_q, pv.idx_v, pv.stiffness, pv.damping):
        dv[iv:iv + 3, iv:iv + 3] = -np.diag(c)
        rot = joint_rotation(q, iq)
        if np.linalg.norm(pin.log3(rot)) < 1e-12:
            dq[iv:iv + 3, iv:iv + 3] = -np.diag(k)
            continue
        eps = 1e-7
        for a in range(3):
            cols = []
            for s in (1.0, -1.0):
                r = rot @ pin.exp3(s * eps * np.eye(3)[a])
                cols.append(-pin.Jlog3(r).T @ (k * pin.log3(r)))
            dq[iv:iv + 3, iv + a] = (cols[0] - cols[1]) / (2 * eps)
    return dq, dv
