"""Steady spin of the whole stack: spin axis, initial state with a nutation angle, nutation angle, and
the checks on the stack's moments that decide whether a nutation time constant can exist (spin about
the intermediate axis; no nutation at all). The whole steady-spin object, with its equilibrium and
linearisation, is :class:`slosh_pin.steady.SteadySpin`.

The spin axis is the principal axis of the whole stack (slosh bodies at their neutral pose) nearest the
root link's z axis, through the system CM. The nutation angle is the angle between that body-fixed axis
and the system angular momentum about the CM (``pin.computeCentroidalMomentum``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import SloshModelError
from .so3 import cross3
from .urdf import ROOT_ANGULAR, ROOT_LINEAR, SloshModel


@dataclass(frozen=True)
class StackAxes:
    """Mass properties of the stack at rest, root-link frame: CM (m), inertia about CM (kg m^2),
    principal moments (kg m^2) and axes; ``spin`` and ``transverse`` are unit vectors."""
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    moments: np.ndarray
    axes: np.ndarray
    spin_index: int

    @property
    def spin(self) -> np.ndarray:
        return self.axes[:, self.spin_index]

    @property
    def transverse(self) -> np.ndarray:
        return self.axes[:, [i for i in range(3) if i != self.spin_index][0]]

    @property
    def i_spin(self) -> float:
        return float(self.moments[self.spin_index])

    @property
    def i_transverse(self) -> tuple[float, float]:
        others = [float(self.moments[i]) for i in range(3) if i != self.spin_index]
        return others[0], others[1]

    def rigid_nutation_frequency(self, *, w: float) -> float:
        """Body-frame nutation frequency (rad/s) of the stack with its slosh bodies locked:
        w sqrt((Is - I1)(Is - I2) / (I1 I2)); w |Is - IT| / IT for an axisymmetric stack."""
        i1, i2 = self.i_transverse
        prod = (self.i_spin - i1) * (self.i_spin - i2) / (i1 * i2)
        return w * math.sqrt(abs(prod))

    @property
    def prolate(self) -> bool:
        return self.i_spin < min(self.i_transverse)

    @property
    def oblate(self) -> bool:
        return self.i_spin > max(self.i_transverse)


def stack_axes(sm: SloshModel, q: np.ndarray | None = None, data: pin.Data | None = None) -> StackAxes:
    """Mass properties of the stack in pose ``q`` (default: every slosh body at its neutral pose), base
    at the origin; the spin axis is the principal axis nearest the root link's z axis. data: a
    ``pin.Data`` of ``sm.model`` to work in (the equilibrium search calls this ~20 times per Newton
    step; a fresh Data costs more than the rest of the call)."""
    model = sm.model
    data = model.createData() if data is None else data
    q = pin.neutral(model) if q is None else q
    pin.ccrba(model, data, q, np.zeros(model.nv))
    inertia = data.Ig.inertia.copy()
    com = data.com[0].copy()
    moments, axes = np.linalg.eigh(inertia)
    # deterministic signs: each axis with its largest entry positive, then the spin axis along +z (in
    # plain floats: the equilibrium search takes ~45 of these per time constant, numpy's calls cost more
    # than the 3 x 3 arithmetic)
    cols = axes.T.tolist()
    spin_index = max(range(3), key=lambda j: abs(cols[j][2]))  # (the first of equals, as np.argmax)
    signs = [math.copysign(1.0, c[max(range(3), key=lambda i: abs(c[i]))]) for c in cols]
    if cols[spin_index][2] * signs[spin_index] < 0:
        signs[spin_index] = -signs[spin_index]
    axes = axes * signs
    return StackAxes(float(data.Ig.mass), com, inertia, moments, axes, spin_index)


def steady_spin_velocity(sm: SloshModel, axes: StackAxes, *, w: float,
                         transverse_rate: float = 0.0) -> np.ndarray:
    """Generalised velocity v of the rigid stack spinning at ``w`` rad/s about its spin axis through the
    CM, plus ``transverse_rate`` rad/s about a transverse principal axis; slosh joints at rest.

    Free-flyer velocity is in the root-link frame: omega, and the root origin's velocity -omega x com.
    """
    omega = w * axes.spin + transverse_rate * axes.transverse if transverse_rate else w * axes.spin
    v = np.zeros(sm.model.nv)
    v[ROOT_LINEAR] = cross3(axes.com, omega)
    v[ROOT_ANGULAR] = omega
    return v


def initial_state(sm: SloshModel, *, w: float, nutation_deg: float = 1.0,
                  axes: StackAxes | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(q, v): stack at rest pose, spinning at ``w`` rad/s, with a transverse rate giving an initial
    nutation of ``nutation_deg`` degrees: tan(theta) = I_t w_t / (I_s w)."""
    axes = axes or stack_axes(sm)
    if not (isinstance(nutation_deg, (int, float)) and 0 <= nutation_deg < 90):
        raise SloshModelError(f"{sm.source}: nutation_deg={nutation_deg!r}: must be in [0, 90) degrees")
    i_t = float(axes.transverse @ axes.inertia @ axes.transverse)
    w_t = axes.i_spin * w * math.tan(math.radians(nutation_deg)) / i_t
    return pin.neutral(sm.model), steady_spin_velocity(sm, axes, w=w, transverse_rate=w_t)


def nutation_angle(h_body: np.ndarray, spin_axis: np.ndarray) -> float:
    """Angle (rad) between the body spin axis and the angular momentum, both in the body frame.

    atan2 of cross and dot keeps full precision at small angles (arccos would not)."""
    c0, c1, c2 = cross3(spin_axis, h_body)
    return math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), float(spin_axis @ h_body))


def nutation_angles(quats: np.ndarray, spin_axis: np.ndarray, h_world: np.ndarray) -> np.ndarray:
    """:func:`nutation_angle` of many samples at once (rad), from the world-frame momentum: quats (n, 4)
    the core's (x, y, z, w), spin_axis (3,) in the body, h_world (n, 3) N m s (the recorder's batches).
    Rotating the body spin axis into the world keeps the angle; written out on columns, because
    np.cross's axis handling costs more than the arithmetic at these sizes."""
    x, y, z, w = (quats / np.sqrt(np.einsum("ij,ij->i", quats, quats))[:, None]).T
    s0, s1, s2 = (float(a) for a in spin_axis)
    c0, c1, c2 = y * s2 - z * s1, z * s0 - x * s2, x * s1 - y * s0
    a0 = s0 + 2.0 * (w * c0 + y * c2 - z * c1)
    a1 = s1 + 2.0 * (w * c1 + z * c0 - x * c2)
    a2 = s2 + 2.0 * (w * c2 + x * c1 - y * c0)  # R s = s + 2 w (u x s) + 2 u x (u x s), u = (x, y, z)
    h0, h1, h2 = h_world.T
    d0, d1, d2 = a1 * h2 - a2 * h1, a2 * h0 - a0 * h2, a0 * h1 - a1 * h0
    return np.arctan2(np.sqrt(d0 * d0 + d1 * d1 + d2 * d2), a0 * h0 + a1 * h1 + a2 * h2)


def check_stable_spin(sm: SloshModel, axes: StackAxes) -> None:
    """Spin about the intermediate principal axis is unstable without any slosh: refuse it."""
    i1, i2 = axes.i_transverse
    if min(i1, i2) < axes.i_spin < max(i1, i2):
        raise SloshModelError(
            f"{sm.source}: spin axis (principal moment {axes.i_spin:.6g} kg m^2) is the intermediate "
            f"axis (others {i1:.6g}, {i2:.6g}): spin is unstable even without slosh, no slosh time "
            "constant exists")


#: The spin axis's moment and a transverse one closer than this (relative) are equal to rounding.
DEGENERATE_RTOL = 1e-9


def check_nutation_exists(sm: SloshModel, axes: StackAxes) -> None:
    """Refuse a stack whose spin moment equals a transverse one (e.g. a sphere-like stack): its rigid
    nutation frequency w |Is - IT| / IT is zero, there is no nutation mode and no time constant (the
    linearisation would otherwise return a slosh mode's eigenvalue in its place)."""
    for i_t in axes.i_transverse:
        if abs(axes.i_spin - i_t) <= DEGENERATE_RTOL * max(i_t, axes.i_spin):
            raise SloshModelError(
                f"{sm.source}: spin moment {axes.i_spin:.9g} kg m^2 equals a transverse moment "
                f"{i_t:.9g} kg m^2: the rigid stack has no nutation (frequency w |Is - IT| / IT = 0), "
                "so there is no nutation time constant")
