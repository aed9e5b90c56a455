"""The right-hand side: Pinocchio ABA with the pivot torques, plus energy and momentum of a state.

Gravity is zero (free space). v is Pinocchio's generalised velocity: the free-flyer twist in the root
frame, then each spherical joint's relative angular rate in its child frame.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from .pivot import Pivots, native_torque, pivot_torque, pivots_of, spring_energy
from .urdf import ROOT_QUATERNION, SloshModel


class Dynamics:
    """Accelerations, energy and momenta for one :class:`SloshModel` (owns a ``pin.Data``)."""

    def __init__(self, sm: SloshModel):
        self.sm = sm
        self.model = sm.model
        self.data = sm.model.createData()
        self.pivots: Pivots = pivots_of(sm)
        self._tau = np.zeros(self.model.nv)  # the hot loop's torque buffer (its base entries stay zero)
        fast = native_torque(self.pivots)
        if fast is not None:
            self.acceleration = self._native_acceleration(*fast)

    def __reduce__(self):  # (the native closure does not pickle; the rest is scratch made from sm)
        return Dynamics, (self.sm,)

    def acceleration(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """dv/dt (nv,) from ``pin.aba`` with the pivot spring/damper torques."""
        model = self.model
        return pin.aba(model, self.data, q, v, pivot_torque(self.pivots, q, v, model.nv, self._tau))

    def _native_acceleration(self, kernel, table):
        """:meth:`acceleration` calling the C kernel itself (bit-equal; the integrators' stage, where
        pivot_torque's dispatch cost 0.8 us of a 4.5 us stage on triana_pendulum)."""
        model, data, tau, pv, aba = self.model, self.data, self._tau, self.pivots, pin.aba

        def acceleration(q: np.ndarray, v: np.ndarray) -> np.ndarray:
            """dv/dt (nv,) from ``pin.aba`` with the pivot spring/damper torques."""
            try:
                kernel(q, v, table, tau)
            except (BufferError, TypeError, ValueError):  # arrays the kernel cannot read: the Python path
                pivot_torque(pv, q, v, model.nv, tau)
            return aba(model, data, q, v, tau)
        return acceleration

    def energy(self, q: np.ndarray, v: np.ndarray, theta: np.ndarray | None = None) -> float:
        """Kinetic plus pivot-spring energy (J); theta: the joints' rotation vectors at q, if known."""
        return (float(pin.computeKineticEnergy(self.model, self.data, q, v))
                + spring_energy(self.pivots, q, theta))

    def momentum(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(linear momentum kg m/s, angular momentum about the system CM N m s), both world frame."""
        hg = pin.computeCentroidalMomentum(self.model, self.data, q, v)
        return hg.linear.copy(), hg.angular.copy()

    def base_rotation(self, q: np.ndarray) -> np.ndarray:
        """Rotation of the root (core) link in the world."""
        return pin.Quaternion(q[ROOT_QUATERNION]).normalized().matrix()
