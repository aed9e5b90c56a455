"""SO(3) and quaternion maths: logarithms, right-Jacobian inverses, Euler angles, cross products.

Plain functions of arrays and floats, no model: the pivot springs (:mod:`slosh_pin.pivot`,
:mod:`slosh_pin.springs`) and the integrator's Lie chart (:mod:`slosh_pin.integrate`) share them.
Quaternions are Pinocchio's (x, y, z, w); rotation vectors theta = log(R) in rad, angle in [0, pi].
The lean forms (plain floats, or one vectorised step for many joints) equal Pinocchio's ``log3`` /
``Jlog3`` to round-off (tests/test_pivot.py).
"""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

#: Below this many joints the per-joint plain-float forms are cheaper than numpy's per-call overhead on
#: tiny arrays; from it on, one vectorised step for all joints (benchmarks/ measures both).
VECTORISE_FROM = 6


def cross3(a: np.ndarray, b: np.ndarray) -> list[float]:
    """a x b of two 3-vectors in plain floats (np.cross costs ~20 us a call on 3-vectors)."""
    (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
    return [a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0]


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (n, 3) arrays (np.cross costs ~40 us per call on small arrays)."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    out = np.empty_like(a)
    out[:, 0] = a1 * b2 - a2 * b1
    out[:, 1] = a2 * b0 - a0 * b2
    out[:, 2] = a0 * b1 - a1 * b0
    return out


def joint_rotation(q: np.ndarray, iq: int) -> np.ndarray:
    """Rotation matrix of the quaternion (x, y, z, w) that starts at q[iq] (normalised)."""
    return pin.Quaternion(q[iq:iq + 4]).normalized().matrix()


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


def quaternion_log3(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """Rotation vector of one quaternion (x, y, z, w), plain floats (see :func:`quaternion_logs`)."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if w < 0:
        n = -n
    x, y, z, w = x / n, y / n, z / n, w / n
    s = math.sqrt(x * x + y * y + z * z)
    f = 2.0 / w if s < 1e-8 else 2.0 * math.atan2(s, w) / s
    return f * x, f * y, f * z


#: Below this rotation angle (rad) Jr^-1's coefficient c(theta) is taken from its series.
SERIES_BELOW = 1e-4


def jr_inv_apply(theta: np.ndarray, y: np.ndarray, transpose: bool = False) -> np.ndarray:
    """Rows of Jr(theta)^-1 y (or Jr^-T y), Jr^-1 = I + [theta]x / 2 + c(theta) [theta]x^2 with
    c = 1/t^2 - (1 + cos t) / (2 t sin t): ``pin.Jlog3(pin.exp3(theta))`` for every row at once."""
    t = np.linalg.norm(theta, axis=1)
    small = t < SERIES_BELOW
    ts = np.where(small, 1.0, t)
    c = np.where(small, 1.0 / 12.0 + t * t / 720.0, 1.0 / ts**2 - (1.0 + np.cos(ts)) / (2.0 * ts * np.sin(ts)))
    cross = cross_rows(theta, y)
    half = -0.5 if transpose else 0.5
    return y + half * cross + c[:, None] * cross_rows(theta, cross)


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


def euler_xyz(rot: np.ndarray) -> np.ndarray:
    """(a, b, c) with rot = Rx(a) Ry(b) Rz(c), b in [-pi/2, pi/2] (rad)."""
    return np.array([math.atan2(-rot[1, 2], rot[2, 2]), math.asin(max(-1.0, min(1.0, rot[0, 2]))),
                     math.atan2(-rot[0, 1], rot[0, 0])])


def euler_rate_matrix(angles: np.ndarray) -> np.ndarray:
    """E with omega (child frame) = E (a, b, c)_dot for rot = Rx(a) Ry(b) Rz(c)."""
    _, b, c = angles
    cb, sb, cc, sc = math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    return np.array([[cb * cc, sc, 0.0], [-cb * sc, cc, 0.0], [sb, 0.0, 1.0]])
