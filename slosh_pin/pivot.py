"""Pivot spring and damper torques on the slosh bodies (London 2001, Gamma_21 = -k theta - c theta_dot).

For each slosh joint with rotation R (child relative to its pivot frame, quaternion in q), rotation
vector theta = log(R) and relative angular rate omega (child frame, Pinocchio's spherical-joint v):

    tau = -Jlog(R)^T K theta - C omega        (N m, joint frame)

The spring term is the exact generalised force of the potential V = 1/2 theta^T K theta, so with zero
damping the energy E = T + V is conserved exactly by the continuous dynamics. Jlog(R) = I + O(theta), so
it equals the paper's -K theta to first order, and exactly for isotropic K (Jlog^T theta = theta).

``spring="euler_xyz"`` on a ``<slosh>`` element uses x-y-z Euler angles instead, R = Rx(a) Ry(b) Rz(c)
(swirl c last): V = 1/2 (kx a^2 + ky b^2 + kz c^2) and tau = -E^-T K (a, b, c) - C omega, with
omega = E (a, b, c)_dot. Identical to first order; its tilt stiffness does not depend on the swirl
angle c, which the rotation-vector law's does for K = (k, k, 0): ((c/2) / sin(c/2))^2.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .urdf import SloshModel


@dataclass(frozen=True)
class Pivots:
    """All slosh joints' indices and parameters as arrays: K, C are (n, 3) in N m/rad, N m s/rad.

    quat_index (n, 4) and rate_index (n, 3) gather every joint's quaternion and rate from q and v in
    one step (the vectorised torque path)."""
    idx_q: np.ndarray
    idx_v: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    quat_index: np.ndarray
    rate_index: np.ndarray
    euler: np.ndarray = None

    @property
    def n(self) -> int:
        return len(self.idx_q)

    @property
    def scalars(self) -> list:
        """[(idx_q, idx_v, (kx, ky, kz), (cx, cy, cz))] as plain Python numbers (the scalar path)."""
        return self._scalars

    @property
    def any_euler(self) -> bool:
        """True when some joint uses the Euler-angle spring law (fixed at construction: the hot loop
        reads it at every stage, and np.any costs microseconds)."""
        return self._any_euler

    def __post_init__(self):
        if self.euler is None:
            object.__setattr__(self, "euler", np.zeros(len(self.idx_q), dtype=bool))
        object.__setattr__(self, "_any_euler", bool(np.any(self.euler)))
        # the joints' rates fill v[6:] in order (the slosh_pin models): torques go in with one slice
        object.__setattr__(self, "_packed", [int(i) for i in self.idx_v] == list(range(6, 6 + 3 * self.n, 3)))
        object.__setattr__(self, "_scalars", [
            (int(a), int(b), tuple(map(float, k)), tuple(map(float, c)))
            for a, b, k, c in zip(self.idx_q, self.idx_v, self.stiffness, self.damping)])


def pivots_of(sm: SloshModel) -> Pivots:
    iq = np.array([j.idx_q for j in sm.slosh], dtype=int)
    iv = np.array([j.idx_v for j in sm.slosh], dtype=int)
    return Pivots(iq, iv,
                  np.array([j.stiffness for j in sm.slosh], dtype=float).reshape(-1, 3),
                  np.array([j.damping for j in sm.slosh], dtype=float).reshape(-1, 3),
                  (iq[:, None] + np.arange(4)).reshape(-1, 4), (iv[:, None] + np.arange(3)).reshape(-1, 3),
                  np.array([j.spring == "euler_xyz" for j in sm.slosh], dtype=bool))


def euler_xyz(rot: np.ndarray) -> np.ndarray:
    """(a, b, c) with rot = Rx(a) Ry(b) Rz(c), b in [-pi/2, pi/2] (rad)."""
    return np.array([math.atan2(-rot[1, 2], rot[2, 2]), math.asin(max(-1.0, min(1.0, rot[0, 2]))),
                     math.atan2(-rot[0, 1], rot[0, 0])])


def euler_rate_matrix(angles: np.ndarray) -> np.ndarray:
    """E with omega (child frame) = E (a, b, c)_dot for rot = Rx(a) Ry(b) Rz(c)."""
    _, b, c = angles
    cb, sb, cc, sc = math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    return np.array([[cb * cc, sc, 0.0], [-cb * sc, cc, 0.0], [sb, 0.0, 1.0]])


def spring_angles(rot: np.ndarray, euler: bool) -> np.ndarray:
    """The spring's coordinates of a joint rotation: rotation vector, or x-y-z Euler angles (rad)."""
    return euler_xyz(rot) if euler else pin.log3(rot)


def spring_torque(rot: np.ndarray, k: np.ndarray, euler: bool) -> np.ndarray:
    """Spring generalised force (N m, child frame) of one joint: -dV/du for V = 1/2 x^T K x."""
    if euler:
        x = euler_xyz(rot)
        return -np.linalg.solve(euler_rate_matrix(x).T, k * x)
    return -pin.Jlog3(rot).T @ (k * pin.log3(rot))


def _series_ok(theta: np.ndarray) -> np.ndarray:
    return theta < 1e-4


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (n, 3) arrays (np.cross costs ~40 us per call on small arrays)."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    out = np.empty_like(a)
    out[:, 0] = a1 * b2 - a2 * b1
    out[:, 1] = a2 * b0 - a0 * b2
    out[:, 2] = a0 * b1 - a1 * b0
    return out


def quaternion_logs(quats: np.ndarray) -> np.ndarray:
    """(n, 3) rotation vectors of (n, 4) quaternions (x, y, z, w), angle in [0, pi]: the vectorised
    equivalent of ``pin.log3`` (tests/test_pivot.py checks them equal to 1e-13)."""
    quats = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    quats = np.where(quats[:, 3:4] < 0, -quats, quats)  # q and -q: the same rotation, shortest angle
    xyz, w = quats[:, :3], quats[:, 3]
    s = np.linalg.norm(xyz, axis=1)
    small = s < 1e-8
    # 2 atan2(s, w) / s, with its limit 2 / w (1 + s^2/(3 w^2)...) near the identity
    factor = np.where(small, 2.0 / w, 2.0 * np.arctan2(s, w) / np.where(small, 1.0, s))
    return factor[:, None] * xyz


def jr_inv_apply3(t0: float, t1: float, t2: float, y0: float, y1: float, y2: float,
                  half: float = 0.5) -> tuple[float, float, float]:
    """One joint's Jr(theta)^-1 y (half = 0.5) or Jr^-T y (half = -0.5) in plain float arithmetic: the
    same formula as :func:`jr_inv_apply`, without numpy's per-call overhead on 3-vectors."""
    tt = t0 * t0 + t1 * t1 + t2 * t2
    if tt < 1e-8:
        c = 1.0 / 12.0 + tt / 720.0
    else:
        t = math.sqrt(tt)
        c = 1.0 / tt - (1.0 + math.cos(t)) / (2.0 * t * math.sin(t))
    x0, x1, x2 = t1 * y2 - t2 * y1, t2 * y0 - t0 * y2, t0 * y1 - t1 * y0
    z0, z1, z2 = t1 * x2 - t2 * x1, t2 * x0 - t0 * x2, t0 * x1 - t1 * x0
    return y0 + half * x0 + c * z0, y1 + half * x1 + c * z1, y2 + half * x2 + c * z2


def quaternion_log3(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """Rotation vector of one quaternion (x, y, z, w), plain floats (see :func:`quaternion_logs`)."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if w < 0:
        n = -n
    x, y, z, w = x / n, y / n, z / n, w / n
    s = math.sqrt(x * x + y * y + z * z)
    f = 2.0 / w if s < 1e-8 else 2.0 * math.atan2(s, w) / s
    return f * x, f * y, f * z


def joint_torque3(x: float, y: float, z: float, w: float, r0: float, r1: float, r2: float,
                  kx: float, ky: float, kz: float, cx: float, cy: float, cz: float) -> tuple[float, float, float]:
    """One joint's rotation-vector spring plus damper torque -Jlog^T K theta - C omega (N m) from its
    quaternion (x, y, z, w) and rate omega (rad/s) in plain floats: :func:`quaternion_log3` and
    :func:`jr_inv_apply3` (transposed) in one call, the lean path's unit of work."""
    t0, t1, t2 = quaternion_log3(x, y, z, w)
    s0, s1, s2 = jr_inv_apply3(t0, t1, t2, kx * t0, ky * t1, kz * t2, -0.5)
    return -s0 - cx * r0, -s1 - cy * r1, -s2 - cz * r2


def jr_inv_apply(theta: np.ndarray, y: np.ndarray, transpose: bool = False) -> np.ndarray:
    """Rows of Jr(theta)^-1 y (or Jr^-T y), Jr^-1 = I + [theta]x / 2 + c(theta) [theta]x^2 with
    c = 1/t^2 - (1 + cos t) / (2 t sin t): ``pin.Jlog3(pin.exp3(theta))`` for every row at once."""
    t = np.linalg.norm(theta, axis=1)
    small = _series_ok(t)
    ts = np.where(small, 1.0, t)
    c = np.where(small, 1.0 / 12.0 + t * t / 720.0, 1.0 / ts**2 - (1.0 + np.cos(ts)) / (2.0 * ts * np.sin(ts)))
    cross = cross_rows(theta, y)
    half = -0.5 if transpose else 0.5
    return y + half * cross + c[:, None] * cross_rows(theta, cross)


def joint_rotation(q: np.ndarray, iq: int) -> np.ndarray:
    """Rotation matrix of the spherical joint whose quaternion (x, y, z, w) starts at q[iq]."""
    return pin.Quaternion(q[iq:iq + 4]).normalized().matrix()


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
    if pv.any_euler:
        x = np.array([spring_angles(joint_rotation(q, iq), e) for iq, e in zip(pv.idx_q, pv.euler)])
    else:
        x = rotation_vectors(pv, q) if theta is None else theta
    return 0.5 * float(np.sum(pv.stiffness * x * x))


#: Below this many slosh joints the per-joint Pinocchio calls are cheaper than numpy's per-call
#: overhead on tiny arrays; from it on, one vectorised step for all joints (benchmarks/ measures both).
VECTORISE_FROM = 6


def pivot_torque(pv: Pivots, q: np.ndarray, v: np.ndarray, nv: int, out: np.ndarray | None = None) -> np.ndarray:
    """Generalised force vector (nv,) of all pivot springs and dampers; zero on the free-flyer.

    Few joints in plain floats, many in one vectorised step; both agree with
    :func:`pivot_torque_reference` (the per-joint ``pin.log3`` / ``pin.Jlog3`` form, also the Euler-angle
    law's) to round-off (tested). out: a zeroed (nv,) array to write the joints' entries into instead
    of allocating one (the integrator's hot loop); the answer is the returned array."""
    if pv.any_euler:
        return pivot_torque_reference(pv, q, v, nv)
    tau = np.zeros(nv) if out is None else out
    if pv.n < VECTORISE_FROM:
        qs, vs = q.tolist(), v.tolist()
        if pv._packed and nv == 6 + 3 * pv.n:
            rows = []
            for iq, iv, k, c in pv.scalars:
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


def pivot_torque_reference(pv: Pivots, q: np.ndarray, v: np.ndarray, nv: int) -> np.ndarray:
    """The straightforward per-joint form of :func:`pivot_torque` (``pin.log3`` / ``pin.Jlog3``, or the
    Euler-angle law where a joint asks for it)."""
    tau = np.zeros(nv)
    for iq, iv, k, c, e in zip(pv.idx_q, pv.idx_v, pv.stiffness, pv.damping, pv.euler):
        tau[iv:iv + 3] = spring_torque(joint_rotation(q, iq), k, e) - c * v[iv:iv + 3]
    return tau


def pivot_jacobians(pv: Pivots, q: np.ndarray, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """d tau / d q (tangent, nv x nv) and d tau / d v (nv x nv) of :func:`pivot_torque`.

    Exact for the damper; for the spring, exact at theta = 0 (where d(Jlog^T K theta)/d theta = K) and
    computed by central differences on the Lie group elsewhere.
    """
    dq = np.zeros((nv, nv))
    dv = np.zeros((nv, nv))
    for iq, iv, k, c, e in zip(pv.idx_q, pv.idx_v, pv.stiffness, pv.damping, pv.euler):
        dv[iv:iv + 3, iv:iv + 3] = -np.diag(c)
        rot = joint_rotation(q, iq)
        if np.linalg.norm(pin.log3(rot)) < 1e-12:  # both laws: d tau / d u = -K at the neutral pose
            dq[iv:iv + 3, iv:iv + 3] = -np.diag(k)
            continue
        eps = 1e-7
        for a in range(3):
            cols = []
            for s in (1.0, -1.0):
                r = rot @ pin.exp3(s * eps * np.eye(3)[a])
                cols.append(spring_torque(r, k, e))
            dq[iv:iv + 3, iv + a] = (cols[0] - cols[1]) / (2 * eps)
    return dq, dv
