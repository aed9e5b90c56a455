"""Grid sweeps: the time constant over the product of value lists of any number of names.

Names are the parameter language's (:mod:`slosh_pin.params`): ``rpm`` or ``JOINT.PARAM[.AXES]``,
JOINT a glob tying every matching slosh joint to one value (``pivot_*.damping``). Every point is one
:func:`slosh_pin.time_constant` (or its affine fast path, :mod:`~slosh_pin.studies.evaluate`); a point
that fails is kept in the table with its error.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from ..errors import NUMBER, SloshModelError
from ..urdf import SloshModel
from .evaluate import AFFINE_CACHE, RESULT_KEYS, Study
from .executors import MAX_POINTS, check_count, run

VALUES_SYNTAX = "a comma list (1,2,5) or START:STOP:N[:log] with N a positive integer"


def _range(spec: str, parts: list[str], limit: int) -> np.ndarray:
    if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] != "log"):
        raise ValueError
    if not all(NUMBER.fullmatch(p) for p in parts[:3]):
        raise ValueError
    start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
    if n < 1 or not (math.isfinite(start) and math.isfinite(stop)):
        raise ValueError
    if n > limit:
        raise SloshModelError(f"values {spec!r}: {n:,} values is beyond the limit of {limit:,} points")
    if len(parts) == 4:
        if start <= 0 or stop <= 0:
            raise SloshModelError(f"values {spec!r}: a log range needs START > 0 and STOP > 0")
        return np.geomspace(start, stop, n)
    return np.linspace(start, stop, n)


def parse_values(spec, limit: int = MAX_POINTS) -> np.ndarray:
    """``"1,2,5"`` or ``"START:STOP:N"`` (linear) or ``"START:STOP:N:log"`` (geometric), or a
    sequence of numbers -> a non-empty array of finite values."""
    if not isinstance(spec, str):
        vals = np.atleast_1d(np.asarray(spec, dtype=float))
        if vals.size == 0 or not np.all(np.isfinite(vals)):
            raise SloshModelError(f"values {list(vals)!r}: give at least one finite value")
        return vals
    s = spec.strip()
    try:
        if ":" in s:
            return _range(spec, s.split(":"), limit)
        words = [x.strip() for x in s.split(",") if x.strip() != ""]
        if not all(NUMBER.fullmatch(w) for w in words):
            raise ValueError
        vals = np.array([float(x) for x in words])
        if vals.size == 0 or not np.all(np.isfinite(vals)):
            raise ValueError
        return vals
    except SloshModelError:
        raise
    except ValueError:
        raise SloshModelError(f"values {spec!r}: expected {VALUES_SYNTAX}") from None


def validate_values(study: Study, grids: dict[str, np.ndarray]) -> None:
    """Every value of every name checked (negative damping, bad rpm) before any point runs."""
    base = [float(g[0]) for g in grids.values()]
    for i, values in enumerate(grids.values()):
        for v in values:
            study.validate(base[:i] + [float(v)] + base[i + 1:])


def rows_of(names, points, results, study: Study) -> list[dict]:
    """Tidy rows: the point's values, fixed values, rpm, method, then the results."""
    fixed = {n: float(v) if isinstance(v, str) and NUMBER.fullmatch(v.strip()) else v
             for n, v in study.fixed.items()}  # (--set gives text)
    rows = []
    for values, res in zip(points, results):
        row = {**dict(zip(names, map(float, values))), **fixed}
        row.setdefault("rpm", study.rpm)
        rows.append({**row, "method": study.method, **{k: res[k] for k in RESULT_KEYS}})
    return rows


def sweep(sm: SloshModel, vary: dict, rpm: float = 60.0, method: str = "linear", fixed: dict | None = None,
          workers: int | None = None, dask: str | None = None, progress: bool = False,
          point_timeout: float | None = None, max_points: int = MAX_POINTS, **options) -> list[dict]:
    """Time constant over the grid (product) of ``vary`` (``{name: values or SPEC}``, any number).

    fixed: ``{name: value}`` on every point. workers: local processes (default all cores, except for
    linear sweeps quick enough in this process; 1 = here). dask: a Dask scheduler address you trust
    (``tcp://host:8786``). point_timeout: s after which a point is marked timed out. options: passed
    to :func:`slosh_pin.time_constant` (nutation_deg, duration, ... for simulate).
    Returns one row per point: the varied and fixed values, rpm, method, tau_s (s), tau_err_s (the
    fit's uncertainty, simulate), frequency_rad_s, deflection_deg (largest pivot deflection of the
    equilibrium), error ("" when the point succeeded).
    """
    if not vary:
        raise SloshModelError("vary: give at least one name")
    grids = {name: parse_values(values, max_points) for name, values in vary.items()}
    count = math.prod(len(g) for g in grids.values())
    study = Study(sm, list(grids), rpm, method, fixed, options,
                  fast=math.prod(len(g) for n, g in grids.items() if not _affine_name(n)) <= AFFINE_CACHE)
    check_count(study, count, [float(g[0]) for g in grids.values()], workers, max_points)
    validate_values(study, grids)
    points = list(itertools.product(*(map(float, g) for g in grids.values())))
    return rows_of(list(grids), points, run(study, points, workers, dask, progress, point_timeout), study)


def _affine_name(name: str) -> bool:
    """Names the fast path can take without a new equilibrium (it checks stiffness itself)."""
    return name != "rpm"


def minimum(rows: list[dict]) -> dict | None:
    """The successful point with the smallest positive tau (the worst case for nutation control)."""
    ok = [r for r in rows if not r["error"] and r["tau_s"] > 0]
    return min(ok, key=lambda r: r["tau_s"]) if ok else None
