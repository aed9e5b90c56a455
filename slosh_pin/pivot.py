"""Pivot spring and damper torques on the slosh bodies (London 2001, Gamma_21 = -k theta - c theta_dot).

For each slosh joint with rotation R (child relative to its pivot frame, quaternion in q), rotation
vector theta = log(R) and relative angular rate omega (child frame, Pinocchio's spherical-joint v):

    tau = -Jlog(R)^T K theta - C omega        (N m, joint frame)

The spring term is the exact generalised force of the potential V = 1/2 theta^T K theta, so with zero
damping the energy E = T + V is conserved exactly by the continuous dynamics. Jlog(R) = I + O(theta), so
it equals the paper's -K theta to first order, and exactly for isotropic K (Jlog^T theta = theta).

The spring laws themselves (this rotation-vector law, and ``spring="euler_xyz"``) are in
:mod:`slosh_pin.springs`; this module applies them to all joints of a model at once, with lean paths
(plain floats for a few joints, one vectorised step for many) for the rotation-vector law.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .kernels import native
from .so3 import VECTORISE_FROM, jr_inv_apply, jr_inv_apply3, joint_rotation, quaternion_log3, quaternion_logs
from .springs import SPRING_LAWS, SpringLaw
from .urdf import SloshModel

__all__ = ["Pivots", "pivots_of", "VECTORISE_FROM", "rotation_vectors", "spring_energy",
           "pivot_torque",
           "pivot_torque_reference", "pivot_jacobians", "joint_torque3"]


@dataclass(frozen=True)
class Pivots:
    """All slosh joints' indices and parameters as arrays: K, C are (n, 3) in N m/rad, N m s/rad.

    Made by :func:`pivots_of`, every field fixed there. quat_index (n, 4) and rate_index (n, 3) gather
    every joint's quaternion and rate from q and v in one step (the vectorised torque path); laws: each
    joint's :class:`~slosh_pin.springs.SpringLaw`; fast: every law has the lean paths (fixed at
    construction: the hot loop reads it at every stage); packed: the joints' rates fill v[6:] in order,
    so torques go in with one slice; scalars: [(idx_q, idx_v, (kx, ky, kz), (cx, cy, cz))] as plain
    Python numbers (the plain-float path)."""
    idx_q: np.ndarray
    idx_v: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    quat_index: np.ndarray
    rate_index: np.ndarray
    laws: tuple[SpringLaw, ...]
    fast: bool
    packed: bool
    scalars: tuple
    #: (n, 9) rows (idx_q, idx_v, kx, ky, kz, cx, cy, cz, sprung) for the C kernel (slosh_pin.kernels)
    table: np.ndarray

    @property
    def n(self) -> int:
        return len(self.idx_q)


def pivots_of(sm: SloshModel) -> Pivots:
    """The :class:`Pivots` of a model's slosh joints (from plain floats first: one array per field,
    each made once; every time constant builds one)."""
    scalars = tuple((int(j.idx_q), int(j.idx_v), tuple(map(float, j.stiffness)),
                     tuple(map(float, j.damping))) for j in sm.slosh)
    n = len(scalars)
    laws = tuple(SPRING_LAWS[j.spring] for j in sm.slosh)
    iq = np.array([a for a, _, _, _ in scalars], dtype=int)
    iv = np.array([b for _, b, _, _ in scalars], dtype=int)
    table = np.array([(a, b, *ka, *ca, 0.0 if ka == UNSPRUNG else 1.0) for a, b, ka, ca in scalars],
                     float).reshape(n, 9)
    return Pivots(iq, iv, table[:, 2:5].copy(), table[:, 5:8].copy(), (iq[:, None] + np.arange(4)).reshape(n, 4),
                  (iv[:, None] + np.arange(3)).reshape(n, 3), laws, all(law.fast for law in laws),
                  [b for _, b, _, _ in scalars] == list(range(6, 6 + 3 * n, 3)), scalars, table)


#: The stiffness of a joint without a spring (N m/rad per axis), as the plain-float path stores it.
UNSPRUNG = (0.0, 0.0, 0.0)


def joint_torque3(x: float, y: float, z: float, w: float, r0: float, r1: float, r2: float,
                  kx: float, ky: float, kz: float, cx: float, cy: float, cz: float) -> tuple[float, float, float]:
    """One joint's rotation-vector spring plus damper torque -Jlog^T K theta - C omega (N m) from its
    quaternion (x, y, z, w) and rate omega (rad/s) in plain floats: :func:`~slosh_pin.so3.quaternion_log3`
    and :func:`~slosh_pin.so3.jr_inv_apply3` (transposed) in one call, the lean path's unit of work."""
    t0, t1, t2 = quaternion_log3(x, y, z, w)
    s0, s1, s2 = jr_inv_apply3(t0, t1, t2, kx * t0, ky * t1, kz * t2, -0.5)
    return -s0 - cx * r0, -s1 - cy * r1, -s2 - cz * r2


def rotation_vectors(pv: Pivots, q: np.ndarray) -> np.ndarray:
    """(n, 3) rotation vectors theta = log(R) of every slosh joint (rad)."""
    if not pv.n:
        return np.zeros((0, 3))
    if pv.n < VECTORISE_FROM:  # plain floats: numpy's per-call overhead dominates on a few 4-vectors
        qs = q.tolist()
        return np.array([quaternion_log3(*qs[iq:iq + 4]) for iq in pv.idx_q.tolist()])
    return quaternion_logs(q[pv.quat_index])


def spring_energy(pv: Pivots, q: np.ndarray, theta: np.ndarray | None = None) -> float:
    """Potential energy 1/2 sum x^T K x of all pivot springs (J), x the spring's coordinates;
    theta: the joints' :func:`rotation_vectors` at q, if already computed (rotation-vector law)."""
    if not pv.fast:
        x = np.array([law.coordinates(joint_rotation(q, iq)) for iq, law in zip(pv.idx_q, pv.laws)])
    else:
        x = rotation_vectors(pv, q) if theta is None else theta
        if pv.n < VECTORISE_FROM:  # plain floats: numpy's per-call overhead dominates on a few joints
            return _spring_sum(pv, x.tolist())
    return 0.5 * float(np.sum(pv.stiffness * x * x))


def _spring_sum(pv: Pivots, rows) -> float:
    """1/2 sum kx a^2 + ky b^2 + kz c^2 over the joints' rotation vectors ``rows`` ((a, b, c) floats, rad)
    in plain floats (J): the few-joint path of :func:`spring_energy`."""
    return 0.5 * sum(kx * a * a + ky * b * b + kz * c * c
                     for (_, _, (kx, ky, kz), _), (a, b, c) in zip(pv.scalars, rows))


def pivot_torque(pv: Pivots, q: np.ndarray, v: np.ndarray, nv: int, out: np.ndarray | None = None) -> np.ndarray:
    """Generalised force vector (nv,) of all pivot springs and dampers; zero on the free-flyer.

    Few joints in plain floats, many in one vectorised step; both agree with
    :func:`pivot_torque_reference` (the per-joint ``pin.log3`` / ``pin.Jlog3`` form, also the Euler-angle
    law's) to round-off (tested). out: a zeroed (nv,) array to write the joints' entries into instead
    of allocating one (the integrator's hot loop); the answer is the returned array."""
    tau = np.zeros(nv) if out is None else out
    if not pv.fast:  # a law without the vectorised path: every joint in plain floats, its own law
        qs, vs = q.tolist(), v.tolist()
        for (iq, iv, k, c), law in zip(pv.scalars, pv.laws):
            s0, s1, s2 = law.torque_quat(*qs[iq:iq + 4], *k)
            tau[iv:iv + 3] = s0 - c[0] * vs[iv], s1 - c[1] * vs[iv + 1], s2 - c[2] * vs[iv + 2]
        return tau
    n = len(pv.scalars)
    if native is not None and n:
        # joint_torque3's arithmetic in C (slosh_pin.kernels), at any joint count: bit-equal to the plain
        # floats below, to rounding to the vectorised form (which beats plain floats, not C, from
        # VECTORISE_FROM joints on: at six joints it took 30 us against C's 2)
        try:
            native.pivot_torque(q, v, pv.table, tau)
            return tau
        except (BufferError, TypeError, ValueError):  # not contiguous float64 (numpy: ValueError): Python
            pass
    if n < VECTORISE_FROM:
        qs, vs = q.tolist(), v.tolist()
        if pv.packed and nv == 6 + 3 * n:
            rows = []
            for iq, iv, k, c in pv.scalars:
                if k == UNSPRUNG:  # a slug: the damper alone (its rotation needs no logarithm)
                    rows += (-c[0] * vs[iv], -c[1] * vs[iv + 1], -c[2] * vs[iv + 2])
                else:
                    rows += joint_torque3(*qs[iq:iq + 4], *vs[iv:iv + 3], *k, *c)
            tau[6:] = rows
            return tau
        for iq, iv, k, c in pv.scalars:
            tau[iv:iv + 3] = joint_torque3(*qs[iq:iq + 4], *vs[iv:iv + 3], *k, *c)
        return tau
    if pv.n:
        theta = quaternion_logs(q[pv.quat_index])
        spring = jr_inv_apply(theta, pv.stiffness * theta, transpose=True)
        tau[pv.rate_index] = -spring - pv.damping * v[pv.rate_index]
    return tau


def native_torque(pv: Pivots):
    """(kernel, table) when :func:`pivot_torque` would run the C kernel (slosh_pin.kernels) for ``pv``:
    ``kernel(q, v, table, out)`` writes the joints' torques into a zeroed out, bit-equal to
    :func:`pivot_torque`, and raises BufferError / TypeError / ValueError on arrays it cannot read (a
    caller then falls back to :func:`pivot_torque`); None when another path serves ``pv``. For a hot
    loop that calls the kernel itself, without :func:`pivot_torque`'s dispatch."""
    if native is None or not pv.fast or not pv.scalars:
        return None
    return native.pivot_torque, pv.table


def pivot_torque_reference(pv: Pivots, q: np.ndarray, v: np.ndarray, nv: int) -> np.ndarray:
    """The straightforward per-joint form of :func:`pivot_torque` (``pin.log3`` / ``pin.Jlog3``, or the
    Euler-angle law where a joint asks for it)."""
    tau = np.zeros(nv)
    for iq, iv, k, c, law in zip(pv.idx_q, pv.idx_v, pv.stiffness, pv.damping, pv.laws):
        tau[iv:iv + 3] = law.torque(joint_rotation(q, iq), k) - c * v[iv:iv + 3]
    return tau


def pivot_jacobians(pv: Pivots, q: np.ndarray, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """d tau / d q (tangent, nv x nv) and d tau / d v (nv x nv) of :func:`pivot_torque`.

    Exact for the damper; for the spring, exact at theta = 0 (where d(Jlog^T K theta)/d theta = K) and
    computed by central differences on the Lie group elsewhere.
    """
    dq = np.zeros((nv, nv))
    dv = np.zeros((nv, nv))
    qs = q.tolist()
    for (iq, iv, ks, _), k, c, law in zip(pv.scalars, pv.stiffness, pv.damping, pv.laws):
        dv[iv:iv + 3, iv:iv + 3] = -np.diag(c)
        if ks == UNSPRUNG:  # no spring: no torque at any pose (what law.jacobian returns)
            continue
        wq = qs[iq + 3]
        if qs[iq] == qs[iq + 1] == qs[iq + 2] == 0.0 and wq != 0.0 and math.isfinite(wq):  # exactly neutral: -K
            dq[iv:iv + 3, iv:iv + 3] = -np.diag(k)
            continue
        dq[iv:iv + 3, iv:iv + 3] = law.jacobian(joint_rotation(q, iq), k)
    return dq, dv
