"""The right-hand side: Pinocchio ABA with the pivot torques, plus energy and momentum of a state.

Gravity is zero (free space). v is Pinocchio's generalised velocity: the free-flyer twist in the root
frame, then each spherical joint's relative angular rate in its child frame.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from .pivot import VECTORISE_FROM, Pivots, joint_torque3, pivot_torque, pivots_of, spring_energy
from .urdf import SloshModel


class Dynamics:
    """Accelerations, energy and momenta for one :class:`SloshModel` (owns a ``pin.Data``)."""

    def __init__(self, sm: SloshModel):
        self.sm = sm
        self.model = sm.model
        self.data = sm.model.createData()
        self.pivots: Pivots = pivots_of(sm)
        pv = self.pivots
        # The lean path (the integrator's hot loop calls acceleration 12 times a step): few rotation-vector
        # joints whose rates fill v[6:] in order get their torques in plain floats, written with one slice
        # assignment into a buffer allocated once. Anything else takes pivot_torque (same numbers: tested).
        self._tau = np.zeros(self.model.nv)
        self._lean = (0 < pv.n < VECTORISE_FROM and not pv.any_euler and self.model.nv == 6 + 3 * pv.n
                      and list(pv.idx_v) == list(range(6, self.model.nv, 3)))

    def torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Pivot spring/damper generalised forces (nv,), N m (:func:`slosh_pin.pivot.pivot_torque`)."""
        return self._torque(q, v).copy()

    def _torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """:meth:`torque` for the hot loop: on the lean path, a buffer the next call overwrites."""
        if not self._lean:
            return pivot_torque(self.pivots, q, v, self.model.nv)
        qs, vs = q.tolist(), v.tolist()
        out = []
        for iq, iv, k, c in self.pivots.scalars:
            out += joint_torque3(*qs[iq:iq + 4], *vs[iv:iv + 3], *k, *c)
        self._tau[6:] = out
        return self._tau

    def acceleration(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """dv/dt (nv,) from ``pin.aba`` with the pivot spring/damper torques."""
        return pin.aba(self.model, self.data, q, v, self._torque(q, v))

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
        return pin.Quaternion(q[3:7]).normalized().matrix()
