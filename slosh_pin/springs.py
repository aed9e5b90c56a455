"""The pivot spring laws behind one interface, in a registry (``SPRING_LAWS``, by the URDF's name).

A law turns a joint rotation R (child relative to its pivot frame) into spring coordinates x (rad) with
the potential V = 1/2 x^T K x (J, K diagonal in N m/rad). Each law gives:

* ``coordinates(rot)`` x, ``energy(rot, k)`` V;
* ``torque(rot, k)``: the generalised force -dV/du (N m, child frame; u the joint's tangent, as
  ``pin.integrate``), so that with zero damping E = T + V is conserved by the continuous dynamics;
* ``jacobian(rot, k)``: d torque / d u (3 x 3), -K at the neutral pose (both laws agree to first order);
* ``singular(...)`` / ``crossed(...)``: whether a pose is near, or a motion passed through, the law's
  singular set, where the torque jumps or blows up and the model does not hold ("" when not).

``rotation_vector`` (default): x = theta = log(R), tau = -Jlog(R)^T K theta, cut at |theta| = pi.
``euler_xyz``: R = Rx(a) Ry(b) Rz(c) (swirl c last), tau = -E^-T K (a, b, c) with omega = E (a, b, c)_dot;
gimbal lock at |b| = pi/2 and a wrap at |a|, |c| = pi. Its tilt stiffness does not depend on the swirl
angle c, which the rotation-vector law's does for K = (k, k, 0): ((c/2) / sin(c/2))^2.
tests/test_springs.py runs the same invariants over every law here and every bundled model.
"""
from __future__ import annotations

import functools
import math

import numpy as np
import pinocchio as pin

from .so3 import euler_rate_matrix, euler_xyz, jr_inv_apply3, quaternion_log3

#: Step (rad) of the central differences of :meth:`SpringLaw.jacobian` away from the neutral pose.
JACOBIAN_EPS = 1e-7


@functools.lru_cache(maxsize=1)
def _perturbations() -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """(exp3(+eps e_a), exp3(-eps e_a)) for a = x, y, z, eps = JACOBIAN_EPS: the differences' rotations,
    made once (read-only)."""
    out = []
    for a in range(3):
        e = JACOBIAN_EPS * np.eye(3)[a]
        pair = (pin.exp3(e), pin.exp3(-e))
        for m in pair:
            m.flags.writeable = False
        out.append(pair)
    return tuple(out)


class SpringLaw:
    """One pivot spring law (see the module doc); subclasses give ``coordinates`` and ``torque``."""
    name = ""
    #: True when :mod:`slosh_pin.pivot`'s plain-float and vectorised torque paths implement this law.
    fast = False

    def coordinates(self, rot: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def torque(self, rot: np.ndarray, k: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def energy(self, rot: np.ndarray, k: np.ndarray) -> float:
        """V = 1/2 x^T K x (J)."""
        x = self.coordinates(rot)
        return 0.5 * float(np.sum(np.asarray(k) * x * x))

    def jacobian(self, rot: np.ndarray, k: np.ndarray) -> np.ndarray:
        """d torque / d u (N m/rad): exact at the neutral pose (-K), central differences on the group
        elsewhere."""
        if not np.any(k):  # no spring (a slug): no torque at any pose, exactly what the differences give
            return np.zeros((3, 3))
        if np.linalg.norm(pin.log3(rot)) < 1e-12:
            return -np.diag(k)
        out = np.empty((3, 3))
        for a, (plus, minus) in enumerate(_perturbations()):
            out[:, a] = (self.torque(rot @ plus, k) - self.torque(rot @ minus, k)) / (2 * JACOBIAN_EPS)
        return out

    def torque_quat(self, x: float, y: float, z: float, w: float, kx: float, ky: float,
                    kz: float) -> tuple[float, float, float]:
        """:meth:`torque` from the joint's quaternion (x, y, z, w) in plain floats: the hot loop's form
        (tests/test_springs.py checks it against :meth:`torque`)."""
        raise NotImplementedError

    def singular(self, rot: np.ndarray, joint: str, k, margin: float, gimbal_margin: float | None = None) -> str:
        """Why joint ``joint`` at ``rot`` is within ``margin`` of this law's singular set, or ""."""
        raise NotImplementedError

    def crossed(self, r0: np.ndarray, r1: np.ndarray, joint: str, k) -> str:
        """Why the motion from r0 to r1 passed through this law's cut, or ""."""
        raise NotImplementedError


class RotationVector(SpringLaw):
    """x = theta = log(R), tau = -Jlog(R)^T K theta (exact gradient of V; the paper's -K theta to first
    order, and exactly for isotropic K since Jlog^T theta = theta)."""
    name = "rotation_vector"
    fast = True

    def coordinates(self, rot: np.ndarray) -> np.ndarray:
        return pin.log3(rot)

    def torque(self, rot: np.ndarray, k: np.ndarray) -> np.ndarray:
        return -pin.Jlog3(rot).T @ (k * pin.log3(rot))

    def torque_quat(self, x, y, z, w, kx, ky, kz):
        t0, t1, t2 = quaternion_log3(x, y, z, w)
        s0, s1, s2 = jr_inv_apply3(t0, t1, t2, kx * t0, ky * t1, kz * t2, -0.5)
        return -s0, -s1, -s2

    def singular(self, rot, joint, k, margin, gimbal_margin=None) -> str:
        angle = float(np.linalg.norm(pin.log3(rot)))
        if angle > margin * math.pi:
            return (f"slosh joint {joint!r} is turned {math.degrees(angle):.1f} deg from its neutral pose, "
                    f"near the 180 deg cut of its pivot spring's rotation-vector potential, where the spring "
                    f"torque (stiffness {k} N m/rad) jumps")
        return ""

    def crossed(self, r0, r1, joint, k) -> str:
        t0, t1 = pin.log3(r0), pin.log3(r1)
        if min(np.linalg.norm(t0), np.linalg.norm(t1)) > math.pi / 2 and float(t0 @ t1) < 0:
            return (f"slosh joint {joint!r} passed through the 180 deg cut of its pivot spring's "
                    f"rotation-vector potential (from {math.degrees(np.linalg.norm(t0)):.1f} deg round to "
                    f"{math.degrees(np.linalg.norm(t1)):.1f} deg), where the spring torque (stiffness "
                    f"{k} N m/rad) jumps")
        return ""


class EulerXYZ(SpringLaw):
    """x = (a, b, c), R = Rx(a) Ry(b) Rz(c): V = 1/2 (kx a^2 + ky b^2 + kz c^2), tau = -E^-T K x."""
    name = "euler_xyz"

    def coordinates(self, rot: np.ndarray) -> np.ndarray:
        return euler_xyz(rot)

    def torque(self, rot: np.ndarray, k: np.ndarray) -> np.ndarray:
        x = euler_xyz(rot)
        return -np.linalg.solve(euler_rate_matrix(x).T, k * x)

    def torque_quat(self, x, y, z, w, kx, ky, kz):
        # the rotation's entries that fix its Euler angles, from the (normalised) quaternion
        s = 2.0 / (x * x + y * y + z * z + w * w)
        r00, r01, r02 = 1.0 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)
        r12, r22 = s * (y * z - x * w), 1.0 - s * (x * x + y * y)
        a, b, c = math.atan2(-r12, r22), math.asin(max(-1.0, min(1.0, r02))), math.atan2(-r01, r00)
        g0, g1, g2 = kx * a, ky * b, kz * c
        # E^T u = g, E = euler_rate_matrix: u2 = g2, then the 2x2 block (determinant cos b)
        cb, sb, cc, sc = math.cos(b), math.sin(b), math.cos(c), math.sin(c)
        r0 = g0 - sb * g2
        return -(cc * r0 + cb * sc * g1) / cb, -(-sc * r0 + cb * cc * g1) / cb, -g2

    def singular(self, rot, joint, k, margin, gimbal_margin=None) -> str:
        a, b, c = euler_xyz(rot)
        if abs(b) > (margin if gimbal_margin is None else gimbal_margin) * math.pi / 2:
            return (f"slosh joint {joint!r} is at Euler angle b = {math.degrees(b):.1f} deg, near the "
                    f"90 deg gimbal lock of its x-y-z Euler-angle pivot spring, where the spring torque "
                    f"(stiffness {k} N m/rad) grows without bound (as 1 / cos b, "
                    f"{1 / math.cos(b):.3g} here)")
        if max(abs(a), abs(c)) > margin * math.pi:
            return (f"slosh joint {joint!r} is at Euler angles ({math.degrees(a):.1f}, "
                    f"{math.degrees(c):.1f}) deg about x, z, near the 180 deg wrap of its Euler-angle "
                    f"pivot spring, where the spring torque (stiffness {k} N m/rad) jumps")
        return ""

    def crossed(self, r0, r1, joint, k) -> str:
        e0, e1 = euler_xyz(r0), euler_xyz(r1)
        flipped = [i for i in (0, 2) if abs(e0[i]) > math.pi / 2 and abs(e1[i]) > math.pi / 2
                   and e0[i] * e1[i] < 0]
        if flipped:
            return (f"slosh joint {joint!r} passed through the 180 deg wrap of its Euler-angle pivot "
                    f"spring (angle {'xyz'[flipped[0]]}), where the spring torque (stiffness "
                    f"{k} N m/rad) jumps")
        return ""


#: Every pivot spring law, by the name a ``<slosh spring=...>`` attribute gives (the first: the default).
SPRING_LAWS: dict[str, SpringLaw] = {law.name: law for law in (RotationVector(), EulerXYZ())}
DEFAULT_LAW = "rotation_vector"
