"""One study point: the model with some names set, its time constant, as a row of the table.

A :class:`Study` holds what every point shares (the model, the varied names, rpm, method, options) and
travels to the workers once (pickled with the model), so a point is just a tuple of values. A point
that fails is kept as a row with its error.

The linear fast path (:class:`AffineLinear`): about a fixed relative equilibrium the state matrix is
affine in the pivot damping, A(C) = A0 + sum_i C_i B_i, and in the stiffness too where the equilibrium
stays at the neutral pose whatever K is (no spring torque there). So for such names one equilibrium and
1 + n state matrices (ABA derivatives) serve every point, and a point costs one eigen-analysis. A point
where a slosh mode grows beside the nutation (a pendulum tipping) goes the full way
(:func:`slosh_pin.linearize`, which finds the pose it falls into), so the answers are the full path's.
"""
from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from ..dynamics import Dynamics
from ..equilibrium import relative_equilibrium
from ..errors import SloshModelError
from ..linear import linear_result, state_matrix
from ..params import RPM, parse_names, split_rpm
from ..sensitivity import moves_equilibrium
from ..spin import check_nutation_exists, check_stable_spin
from ..steady import SteadySpin
from ..timeconst import METHODS, time_constant_at
from ..units import check_rpm
from ..urdf import SloshModel

#: Affine linearisations kept per process (one per distinct rpm / equilibrium-moving values).
AFFINE_CACHE = 64
RESULT_KEYS = ("tau_s", "tau_err_s", "frequency_rad_s", "deflection_deg", "error")


def failed(error: str) -> dict:
    """The row of a point that has no time constant, with its error."""
    return {"tau_s": math.nan, "tau_err_s": math.nan, "frequency_rad_s": math.nan,
            "deflection_deg": math.nan, "error": error}


class AffineLinear:
    """A(p) = A0 + sum_i p_i B_i about one relative equilibrium, for names that do not move it."""

    def __init__(self, sm: SloshModel, w: float, names: list[str]):
        self.sm, self.names, self.dyn = sm, names, Dynamics(sm)
        self.eq = relative_equilibrium(sm, w=w, dyn=self.dyn)
        if any(moves_equilibrium(n, self.eq) for n in names):
            raise SloshModelError("the equilibrium moves with these names: no affine form")
        check_stable_spin(sm, self.eq.axes)
        check_nutation_exists(sm, self.eq.axes)
        zero = sm.set({n: 0.0 for n in names})
        self.a0 = state_matrix(zero, self.eq.q, self.eq.v)  # (its own Dynamics: the pivots differ)
        self.b = np.array([state_matrix(zero.set(n, 1.0), self.eq.q, self.eq.v) - self.a0 for n in names])
        self.deflection = float(self.eq.deflection_deg.max()) if len(self.eq.deflection) else 0.0

    def row(self, values) -> dict | None:
        """The point's row, or None when a slosh mode grows there (the full path decides that point)."""
        a = self.a0 + np.tensordot(np.asarray(values, dtype=float), self.b, axes=1)
        lin = linear_result(self.sm, self.eq, a, self.dyn)
        if lin.unstable_modes.size:
            return None
        return {"tau_s": lin.tau_s, "tau_err_s": lin.tau_err_s, "frequency_rad_s": lin.frequency_rad_s,
                "deflection_deg": self.deflection, "error": ""}


class Study:
    """What every point of a study shares. ``names``: the varied names (parameter language), each
    point a tuple of their values; ``fixed``: ``{name: value}`` on every point; ``rpm`` unless a
    name sets it; ``options``: passed to :func:`slosh_pin.time_constant` (simulate options)."""

    def __init__(self, sm: SloshModel, names, rpm: float = 60.0, method: str = "linear",
                 fixed: dict | None = None, options: dict | None = None, fast: bool = True):
        if method not in METHODS:
            raise SloshModelError(f"method={method!r}: a study uses {' or '.join(METHODS)}")
        self.names = tuple(names)
        self.fixed = dict(fixed or {})
        parse_names(list(self.names) + list(self.fixed), sm.slosh, sm.source)
        self.rpm = float(rpm)
        check_rpm(self.rpm, f"{sm.source}: ")
        self.base, rpm_fixed = split_rpm(self.fixed, self.rpm)
        self.sm = sm.set(self.base) if self.base else sm
        self.rpm = rpm_fixed
        self.method, self.options, self.fast = method, dict(options or {}), fast and method == "linear"
        self.affine = [n for n in self.names if n != RPM]  # (AffineLinear refuses those it cannot take)
        self._cache: OrderedDict = OrderedDict()

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k != "_cache"}

    def __setstate__(self, state):
        self.__dict__.update(state, _cache=OrderedDict())

    def validate(self, values) -> None:
        """Raise for a value no point could take (negative damping, bad rpm) before any work."""
        settings, rpm = split_rpm(dict(zip(self.names, values)), self.rpm)
        check_rpm(rpm, f"{self.sm.source}: ")
        self.sm.set(settings)

    def run(self, values) -> dict:
        """The point's row of results (every exception but an interrupt becomes its error)."""
        try:
            return self._run(tuple(float(v) for v in values))
        except Exception as e:  # a failing point is reported in the table, never dropped
            return failed(f"{type(e).__name__}: {e}")

    def _run(self, values: tuple) -> dict:
        point = dict(zip(self.names, values))
        settings, rpm = split_rpm(point, self.rpm)
        if self.fast and self.affine:
            aff = self._affine(rpm, {n: v for n, v in settings.items() if n not in self.affine})
            if aff is not None:
                row = aff.row([settings[n] for n in self.affine])
                if row is not None:
                    return row
        return self._full(self.sm.set(settings) if settings else self.sm, rpm)

    def _affine(self, rpm: float, others: dict) -> AffineLinear | None:
        key = (rpm, tuple(sorted(others.items())))
        if key not in self._cache:
            sm = self.sm.set(others) if others else self.sm
            try:
                self._cache[key] = AffineLinear(sm, check_rpm(rpm, f"{sm.source}: "), self.affine)
            except SloshModelError:
                self._cache[key] = None  # the full path says why, point by point
            if len(self._cache) > AFFINE_CACHE:
                self._cache.popitem(last=False)
        return self._cache[key]

    def _full(self, sm: SloshModel, rpm: float) -> dict:
        spin = SteadySpin.from_rpm(sm, rpm)
        r = time_constant_at(spin, self.method, **self.options)
        eq = spin.equilibrium
        return {"tau_s": r.tau_s, "tau_err_s": float(getattr(r, "tau_err_s", math.nan)),
                "frequency_rad_s": r.frequency_rad_s,
                "deflection_deg": float(eq.deflection_deg.max()) if len(eq.deflection) else 0.0,
                "error": ""}
