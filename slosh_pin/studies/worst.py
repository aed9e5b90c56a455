"""The worst case in a box of parameters: the fastest nutation growth (smallest positive tau).

The search maximises the growth rate 1/tau = Re(lambda) (smooth through tau = infinity, and the right
order everywhere: fastest growth first, then the slowest decay) over the box, in unit coordinates
(logarithmic for a ``:log`` range):

1. a coarse seed: a scrambled Sobol set of at least 16 (8 per name) points plus the box's centre;
2. bounded local refinement from the best seeds: :func:`scipy.optimize.minimize_scalar` (bounded) for
   one name, Nelder-Mead with bounds for several.

A point without a time constant (a slosh mode growing, a failed fit) counts as no growth. The answer
names every parameter whose worst value lies on its bound (``on_bound``): the box may be too small.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SloshModelError
from ..params import number
from ..urdf import SloshModel
from .evaluate import Study
from .sampling import unit_points

#: Local refinements started, from this many of the best seed points.
STARTS = 3
#: Unit-coordinate distance from a bound within which the worst value counts as on it.
ON_BOUND = 1e-4


@dataclass(frozen=True)
class Bound:
    """A search range ``lo..hi`` of ``name``, geometric when ``log``."""
    name: str
    lo: float
    hi: float
    log: bool = False

    def value(self, u: float) -> float:
        u = min(1.0, max(0.0, float(u)))
        if self.log:
            return math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)


@dataclass(frozen=True)
class WorstCase:
    """tau_s (s) at the worst point ``params`` ({name: value}), ``rpm``, after ``evaluations`` points."""
    tau_s: float
    params: dict
    rpm: float
    evaluations: int
    on_bound: list

    def as_json(self) -> dict:
        return {"tau_s": self.tau_s, "params": dict(self.params), "rpm": self.rpm,
                "evaluations": self.evaluations, "on_bound": list(self.on_bound)}


def parse_bound(name: str, spec) -> Bound:
    """``"LO:HI"`` / ``"LO:HI:log"`` or ``(lo, hi)`` / ``(lo, hi, "log")`` -> a Bound."""
    parts = spec.split(":") if isinstance(spec, str) else list(spec)
    log = len(parts) == 3 and str(parts[2]).strip() == "log"
    try:
        if len(parts) != 2 and not log:
            raise ValueError
        lo, hi = (number(x, f"{name}={spec!r}") for x in parts[:2])
    except (TypeError, ValueError):
        raise SloshModelError(f"{name}={spec!r}: expected LO:HI or LO:HI:log") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi) or (log and lo <= 0):
        raise SloshModelError(f"{name}={spec!r}: need finite LO < HI{' and LO > 0 (log)' if log else ''}")
    return Bound(name, lo, hi, log)


class _Objective:
    """Negative growth rate at unit coordinates u, counting evaluations and keeping the best point."""

    def __init__(self, study: Study, bounds: list[Bound]):
        self.study, self.bounds = study, bounds
        self.evaluations, self.best = 0, (math.inf, None, None)

    def __call__(self, u) -> float:
        values = [b.value(x) for b, x in zip(self.bounds, np.atleast_1d(u))]
        row = self.study.run(values)
        self.evaluations += 1
        tau = row["tau_s"]
        f = -1.0 / tau if not row["error"] and tau != 0 and math.isfinite(tau) else math.inf
        if f < self.best[0]:
            self.best = (f, np.clip(np.atleast_1d(u).astype(float), 0, 1), tau)
        return f if math.isfinite(f) else 1e300


def _refine(obj: _Objective, u0: np.ndarray, scale: float, width: float) -> None:
    """Bounded local refinement from ``u0`` (the objective keeps the best point it sees)."""
    from scipy import optimize  # (heavy: loaded only when a worst case is searched)
    if len(u0) == 1:
        lo, hi = max(0.0, u0[0] - width), min(1.0, u0[0] + width)
        optimize.minimize_scalar(obj, bounds=(lo, hi), method="bounded", options={"xatol": 1e-7})
        return
    optimize.minimize(lambda u: obj(u) / scale, u0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(u0),
                      options={"xatol": 1e-7, "fatol": 1e-9, "maxfev": 400 * len(u0)})


def worst_case(sm: SloshModel, over: dict, rpm: float = 60.0, method: str = "linear",
               fixed: dict | None = None, seed: int = 0, n_seed: int | None = None, **options) -> WorstCase:
    """The point of the box ``over`` (``{name: "LO:HI[:log]"}``) with the smallest positive tau
    (fastest growth; where nothing grows, the slowest decay); see the module doc."""
    if not over:
        raise SloshModelError("over: give at least one NAME=LO:HI range")
    bounds = [parse_bound(n, s) for n, s in over.items()]
    study = Study(sm, [b.name for b in bounds], rpm, method, fixed, options, fast="rpm" not in over)
    for corner in ([b.lo for b in bounds], [b.hi for b in bounds]):
        study.validate(corner)
    obj = _Objective(study, bounds)
    d = len(bounds)
    n = n_seed or 2 ** math.ceil(math.log2(max(16, 8 * d)))
    seeds = np.vstack([np.full(d, 0.5), unit_points(n, d, seed)])
    scores = np.array([obj(u) for u in seeds])
    if not np.isfinite(obj.best[0]):
        raise SloshModelError(f"{sm.source}: no point of the box has a nutation time constant "
                              f"(first seed point: {study.run([b.value(0.5) for b in bounds])['error']})")
    for i in np.argsort(scores)[:STARTS]:
        if scores[i] < 1e300:
            _refine(obj, seeds[i], abs(obj.best[0]), 2.0 / n ** (1 / d))
    f, u, tau = obj.best
    params = {b.name: b.value(x) for b, x in zip(bounds, u)}
    on_bound = [b.name for b, x in zip(bounds, u) if x <= ON_BOUND or x >= 1 - ON_BOUND]
    return WorstCase(float(tau), params, float(params.get("rpm", study.rpm)), obj.evaluations, on_bound)
