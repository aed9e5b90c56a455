"""Steady spin of one model at one spin rate, built once: :class:`SteadySpin`.

It holds what every layer above needs about steady spin at ``w`` rad/s and computes each piece once:
the stack's axes at the neutral pose, one :class:`~slosh_pin.dynamics.Dynamics`, the relative
equilibrium (:mod:`slosh_pin.equilibrium`), the linearisation about where the stack settles
(:mod:`slosh_pin.linear`, including a tip-over to an off-axis pose), and the checks that decide
whether a nutation time constant exists at all (:meth:`SteadySpin.check_time_constant`).
:mod:`slosh_pin.simulate`, :mod:`slosh_pin.timeconst` and the studies take a SteadySpin instead of
rebuilding these; the public functions (``slosh_pin.time_constant(sm, rpm=...)``...) make one from rpm.

Failures are kept too: a model with no equilibrium, or no nutation mode, raises the same
:class:`~slosh_pin.errors.SloshModelError` at every use, without recomputing.
"""
from __future__ import annotations

import math
from functools import cached_property

import numpy as np
import pinocchio as pin

from .dynamics import Dynamics
from .equilibrium import RelativeEquilibrium, relative_equilibrium
from .errors import SloshModelError
from .linear import LinearResult, refuse_unstable_spin, settle
from .spin import StackAxes, check_stable_spin, nutation_angle, stack_axes
from .units import check_rpm, rad_s_to_rpm
from .urdf import SloshModel


class _Outcome:
    """A value, or the SloshModelError computing it raised (kept, and raised again at each use)."""

    def __init__(self, make):
        try:
            self.value, self.error = make(), None
        except SloshModelError as e:
            self.value, self.error = None, e

    def get(self):
        if self.error is not None:
            raise self.error
        return self.value


#: The mode start's momentum check (:meth:`SteadySpin.mode_state`): |H| may move by this many theta^2
#: of itself (a nutation mode moves it by ~theta^2 / 2 at most; 3% of a neutral mode at 0.05 deg: 40x this).
MODE_MOMENTUM_TOL = 2.0


class SteadySpin:
    """Steady spin of ``sm`` at ``w`` rad/s (keyword-only; :meth:`from_rpm` for rpm).

    sm, w (rad/s), rpm; axes: :class:`~slosh_pin.spin.StackAxes` at the neutral pose; dynamics: the
    one :class:`~slosh_pin.dynamics.Dynamics` of ``sm``; :attr:`equilibrium`, :meth:`linearize`,
    :meth:`initial_state`, :meth:`check_time_constant`: computed on first use, then kept."""

    def __init__(self, sm: SloshModel, *, w: float, rpm: float | None = None):
        try:
            self.w = float(w)
        except (TypeError, ValueError):
            raise SloshModelError(f"{sm.source}: w={w!r}: not a number") from None
        if not (math.isfinite(self.w) and self.w > 0):
            raise SloshModelError(f"{sm.source}: w={w!r}: spin rate must be finite and > 0 rad/s")
        self.sm = sm
        self.rpm = rad_s_to_rpm(w) if rpm is None else float(rpm)

    @classmethod
    def from_rpm(cls, sm: SloshModel, rpm: float) -> "SteadySpin":
        """The user-facing edge: ``rpm`` validated (finite, > 0, < 10000) and converted once."""
        return cls(sm, w=check_rpm(rpm, f"{sm.source}: "), rpm=float(rpm))

    def __repr__(self) -> str:
        return f"SteadySpin({self.sm.name!r}, w={self.w:.6g} rad/s = {self.rpm:.6g} rpm)"

    @cached_property
    def axes(self) -> StackAxes:
        return stack_axes(self.sm, data=self.dynamics.data)  # the dynamics' Data: a fresh one costs 33 us

    @cached_property
    def dynamics(self) -> Dynamics:
        return Dynamics(self.sm)

    @cached_property
    def _found(self) -> _Outcome:
        """The relative equilibrium nearest the neutral pose."""
        return _Outcome(lambda: relative_equilibrium(self.sm, w=self.w, axes=self.axes, dyn=self.dynamics))

    @cached_property
    def _settled(self) -> _Outcome:
        """(linearisation where the stack settles, the error when it tips to nowhere the model holds)."""
        return _Outcome(lambda: settle(self.sm, self._found.get(), self.dynamics))

    @property
    def equilibrium(self) -> RelativeEquilibrium:
        """The relative equilibrium steady spin settles on: the linearisation's (off-axis when a slosh
        body tips over), or, when there is no linearisation (e.g. no nutation mode), the one nearest
        the neutral pose. SloshModelError when Newton finds none."""
        if self._settled.error is None:
            return self._settled.value[0].equilibrium
        return self._found.get()

    def linearize(self, refuse_unstable: bool = True) -> LinearResult:
        """The linearisation about :attr:`equilibrium` (:func:`slosh_pin.linear.settle`). With
        ``refuse_unstable`` (default) a mode other than the nutation that grows raises SloshModelError;
        without, it is in ``LinearResult.unstable_modes``."""
        lin, escape_error = self._settled.get()
        if refuse_unstable:
            refuse_unstable_spin(self.sm, lin, escape_error)
        return lin

    def check_time_constant(self) -> LinearResult:
        """The checks that decide whether a nutation time constant exists, in order: spin not about
        the intermediate axis, a nutation mode, no slosh mode growing beside it. Returns the
        linearisation; SloshModelError saying which check failed."""
        check_stable_spin(self.sm, self.axes)
        return self.linearize(refuse_unstable=True)

    def initial_state(self, nutation_deg: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(q, v): the equilibrium pose spinning at w with ``nutation_deg`` of nutation."""
        return self.equilibrium.initial_state(self.sm, nutation_deg)

    def mode_state(self, nutation_deg: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) of :meth:`mode_start` (the state alone)."""
        return self.mode_start(nutation_deg)[:2]

    def mode_start(self, nutation_deg: float) -> tuple[np.ndarray, np.ndarray, str]:
        """(q, v, start): steady spin displaced along the linearisation's nutation mode (the real part of its
        eigenvector, phased so its largest entry is real) by ``nutation_deg`` of nutation: a start
        that excites the nutation alone, to first order, where :meth:`initial_state` (a transverse
        rate on the rigid stack, the paper's start) also rings the slosh modes. What the run then
        measures is the nonlinear dynamics' own growth: content of other damped modes in a wrong
        eigenvector only adds a transient (the fit's error terms see it); content along a neutral
        direction (the spin rate, the CM's drift) would leave a permanent offset in the energy fit's
        Q, so a start that moves |H| or the CM's momentum at first order is refused for the paper's
        (:meth:`_keeps_momentum`). Returns (q, v, start): start is "mode", or "rate" when it fell back."""
        if not (isinstance(nutation_deg, (int, float)) and 0 < nutation_deg < 90):
            raise SloshModelError(f"{self.sm.source}: nutation_deg={nutation_deg!r}: must be in (0, 90) degrees")
        lin, eq, nv = self.linearize(refuse_unstable=False), self.equilibrium, self.sm.model.nv
        x = lin.eigenvectors[:, lin.mode]
        k = int(np.argmax(np.abs(x)))
        x = (x * np.conj(x[k]) / abs(x[k])).real

        def state(c: float) -> tuple[np.ndarray, np.ndarray]:
            du = np.concatenate((np.zeros(6), c * x[nv:]))
            return pin.integrate(self.sm.model, eq.q, du), eq.v + c * x[:nv]

        def angle(c: float) -> float:
            q, v = state(c)
            h = self.dynamics.momentum(q, v)[1]
            return nutation_angle(self.dynamics.base_rotation(q).T @ h, eq.axes.spin)
        target = math.radians(nutation_deg)
        c = 1e-3 * np.linalg.norm(eq.v) / max(np.linalg.norm(x), 1e-300)
        for _ in range(3):  # theta is linear in c to O(c^2): rescale until it is the target
            c *= target / max(angle(c), 1e-300)
        q, v = state(c)
        if not self._keeps_momentum(q, v, target):
            return (*self.initial_state(nutation_deg), "rate")
        return q, v, "mode"

    def _keeps_momentum(self, q: np.ndarray, v: np.ndarray, theta: float) -> bool:
        """A true nutation mode moves |H| only at second order in theta and the CM not at all; a start
        that moves either at first order carries content along the neutral directions (the spin rate,
        the CM's drift), which would leave a permanent offset in the energy fit's Q: then the run
        takes the paper's start instead. Bounds: |H| within MODE_MOMENTUM_TOL theta^2 of steady spin's,
        the CM's momentum within that fraction of |H| per unit length of the stack."""
        p, h = self.dynamics.momentum(q, v)
        _, p0, hs = self.reference
        tol = MODE_MOMENTUM_TOL * theta * theta
        return (abs(float(np.linalg.norm(h)) - hs) <= tol * hs
                and float(np.linalg.norm(p - p0)) * self.axes_length <= tol * hs)

    @cached_property
    def reference(self) -> tuple[float, np.ndarray, float]:
        """(energy J, linear momentum kg m/s, |angular momentum| N m s) of steady spin itself (the
        equilibrium state): the energy fit's reference (History.steady_energy, steady_momentum) and
        the mode start's momentum check."""
        eq = self.equilibrium
        p, h = self.dynamics.momentum(eq.q, eq.v)
        return self.dynamics.energy(eq.q, eq.v), p, float(np.linalg.norm(h))

    def exponential_tables(self, lin: np.ndarray, grid: float) -> dict:
        """A dict that etd4 (:class:`slosh_pin.expint.ETD4`, ``tables=``) keeps its phi-functions and step
        matrices in, one per (L, grid): they depend on nothing else, so the runs of one time constant on
        this steady spin (the amplitude's second run, a retry at a tighter rtol) compute them once."""
        return self._exponential_tables.setdefault((float(grid), lin.shape, lin.tobytes()), {})

    @cached_property
    def _exponential_tables(self) -> dict:
        return {}

    @cached_property
    def axes_length(self) -> float:
        """A length of the stack (m): sqrt(trace(I) / mass), for comparing linear with angular momentum."""
        return math.sqrt(float(np.trace(self.axes.inertia)) / max(self.axes.mass, 1e-300))
