"""Monte Carlo studies: N points drawn quasi-randomly from per-name distributions.

A distribution spec (text, as ``--vary NAME=SPEC`` with ``--samples N``):

* ``LO:HI`` uniform on [LO, HI]; ``LO:HI:log`` log-uniform (LO > 0);
* ``normal:MEAN:SD`` or ``normal:MEAN:SD:LO:HI`` a normal truncated to [LO, HI] (a pivot parameter's
  normal is truncated at 0 when no LO is given: stiffness and damping are >= 0).

The unit-cube points come from :mod:`scipy.stats.qmc` (scrambled Sobol, or Latin hypercube), seeded:
the same seed gives the same points, and they fill the box far more evenly than independent draws.
Each coordinate is mapped through its distribution's inverse CDF.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import NUMBER, SloshModelError
from ..urdf import SloshModel
from .evaluate import Study
from .executors import MAX_POINTS, check_count, run
from .sweep import rows_of

SAMPLERS = ("sobol", "lhs")
DIST_SYNTAX = "LO:HI (uniform), LO:HI:log (log-uniform) or normal:MEAN:SD[:LO:HI]"
PERCENTILES = (5.0, 50.0, 95.0)


@dataclass(frozen=True)
class Distribution:
    """``kind`` uniform | loguniform | normal; (a, b) = (LO, HI) or (MEAN, SD); normal bounds lo, hi."""
    kind: str
    a: float
    b: float
    lo: float = -math.inf
    hi: float = math.inf

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF: unit-interval points -> values."""
        if self.kind == "uniform":
            return self.a + u * (self.b - self.a)
        if self.kind == "loguniform":
            return np.exp(math.log(self.a) + u * (math.log(self.b) - math.log(self.a)))
        from scipy.stats import truncnorm  # (heavy, ~0.4 s: only a Monte Carlo run pays for it)
        return truncnorm.ppf(u, (self.lo - self.a) / self.b, (self.hi - self.a) / self.b, self.a, self.b)


def _numbers(spec: str, parts: list[str]) -> list[float]:
    if not all(NUMBER.fullmatch(p.strip()) for p in parts):
        raise SloshModelError(f"distribution {spec!r}: expected {DIST_SYNTAX}")
    vals = [float(p) for p in parts]
    if not all(math.isfinite(v) for v in vals):
        raise SloshModelError(f"distribution {spec!r}: numbers must be finite")
    return vals


def parse_distribution(spec, nonnegative: bool = False) -> Distribution:
    """A spec (see the module doc) or a Distribution -> a validated Distribution."""
    if isinstance(spec, Distribution):
        return spec
    parts = str(spec).strip().split(":")
    if parts[0] == "normal" and len(parts) in (3, 5):
        m, sd, *bounds = _numbers(spec, parts[1:])
        lo, hi = bounds or (0.0 if nonnegative else -math.inf, math.inf)
        if not sd > 0 or not lo < hi or not lo <= m + 10 * sd or not hi >= m - 10 * sd:
            raise SloshModelError(f"distribution {spec!r}: need SD > 0 and LO < HI around the mean")
        return Distribution("normal", m, sd, max(lo, 0.0) if nonnegative else lo, hi)
    log = len(parts) == 3 and parts[2] == "log"
    if len(parts) != 2 and not log:
        raise SloshModelError(f"distribution {spec!r}: expected {DIST_SYNTAX}")
    lo, hi = _numbers(spec, parts[:2])
    if not lo < hi or (log and lo <= 0):
        raise SloshModelError(f"distribution {spec!r}: need LO < HI{' and LO > 0 (log)' if log else ''}")
    return Distribution("loguniform" if log else "uniform", lo, hi)


def unit_points(n: int, d: int, seed: int = 0, sampler: str = "sobol") -> np.ndarray:
    """(n, d) quasi-random points in the unit cube, reproducible for a seed."""
    if sampler not in SAMPLERS:
        raise SloshModelError(f"sampler={sampler!r}: choose one of {', '.join(SAMPLERS)}")
    from scipy.stats import qmc  # (heavy, ~0.4 s: only sampling pays for it, not every slosh-pin command)
    rng = np.random.default_rng(seed)
    engine = qmc.Sobol(d, scramble=True, seed=rng) if sampler == "sobol" else qmc.LatinHypercube(d, seed=rng)
    with warnings.catch_warnings():  # Sobol's balance is best at powers of 2; any N is still valid
        warnings.filterwarnings("ignore", message=".*balance properties.*")
        return engine.random(n)


def draw(dists: dict, n: int, seed: int = 0, sampler: str = "sobol") -> np.ndarray:
    """(n, len(dists)) values, one column per name in order."""
    u = unit_points(n, len(dists), seed, sampler)
    return np.column_stack([d.ppf(u[:, i]) for i, d in enumerate(dists.values())])


def sample(sm: SloshModel, vary: dict, n: int, rpm: float = 60.0, method: str = "linear",
           fixed: dict | None = None, seed: int = 0, sampler: str = "sobol", workers: int | None = None,
           dask: str | None = None, progress: bool = False, point_timeout: float | None = None,
           max_points: int = MAX_POINTS, **options) -> list[dict]:
    """Monte Carlo: time constants at ``n`` points drawn from ``vary`` (``{name: distribution}``,
    see the module doc); other arguments and the rows as :func:`slosh_pin.studies.sweep`."""
    if not vary:
        raise SloshModelError("vary: give at least one name with its distribution")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise SloshModelError(f"samples={n!r}: give a whole number >= 1")
    dists = {name: parse_distribution(spec, nonnegative=name != "rpm") for name, spec in vary.items()}
    study = Study(sm, list(dists), rpm, method, fixed, options, fast="rpm" not in dists)
    mids = [float(d.ppf(np.array([0.5]))[0]) for d in dists.values()]
    check_count(study, n, mids, workers, max_points)
    for i, d in enumerate(dists.values()):  # the extremes of each range are valid values
        for edge in d.ppf(np.array([1e-12, 1 - 1e-12])):
            study.validate(mids[:i] + [float(edge)] + mids[i + 1:])
    points = [tuple(map(float, p)) for p in draw(dists, n, seed, sampler)]
    return rows_of(list(dists), points, run(study, points, workers, dask, progress, point_timeout), study)


def percentiles(rows: list[dict], qs=PERCENTILES) -> dict[float, float]:
    """Percentiles of tau (s) over the successful points."""
    tau = np.array([r["tau_s"] for r in rows if not r["error"]])
    return {q: float(np.percentile(tau, q)) for q in qs} if tau.size else {}
