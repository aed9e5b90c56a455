"""Parameter sweeps of the nutation time constant: serial, local processes, or a Dask cluster.

A sweep varies one or two names over value lists: ``rpm`` or ``JOINT.PARAM`` (PARAM ``stiffness`` or
``damping``; all three pivot axes) or ``JOINT.PARAM.AXES`` (only those of x, y, z, e.g.
``tank_pivot.stiffness.xy`` keeps the swirl-axis stiffness as it is). Every point is one
:func:`slosh_pin.time_constant` call; a point that fails is kept in the table with its error.
"""
from __future__ import annotations

import csv
import functools
import hashlib
import itertools
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from . import files
from .errors import SloshModelError
from .models import load
from .steady import SteadySpin
from .timeconst import time_constant_at
from .units import check_rpm
from .urdf import SloshModel

AXES = "xyz"


def parse_values(spec: str) -> np.ndarray:
    """``"1,2,5"`` or ``"START:STOP:N"`` (linear) or ``"START:STOP:N:log"`` (geometric) -> values."""
    s = str(spec).strip()
    try:
        if ":" in s:
            parts = s.split(":")
            if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] != "log"):
                raise ValueError
            start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1 or not (math.isfinite(start) and math.isfinite(stop)):
                raise ValueError
            if len(parts) == 4:
                if start <= 0 or stop <= 0:
                    raise SloshModelError(f"--values {spec!r}: a log range needs START, STOP > 0")
                return np.geomspace(start, stop, n)
            return np.linspace(start, stop, n)
        vals = np.array([float(x) for x in s.split(",") if x.strip() != ""])
        if vals.size == 0 or not np.all(np.isfinite(vals)):
            raise ValueError
        return vals
    except ValueError:
        raise SloshModelError(f"--values {spec!r}: expected a comma list (1,2,5) or START:STOP:N[:log] "
                              "with N a positive integer") from None


@dataclass(frozen=True)
class Parameter:
    """A sweepable name: ``rpm``, or a slosh joint's stiffness/damping on some pivot axes."""
    name: str
    joint: str = ""
    param: str = ""
    axes: str = AXES


def parse_name(sm: SloshModel, name: str) -> Parameter:
    """Validate a sweep/override name against the model (SloshModelError naming what is wrong)."""
    if name == "rpm":
        return Parameter("rpm")
    parts = name.split(".")
    if len(parts) not in (2, 3) or parts[1] not in ("stiffness", "damping"):
        raise SloshModelError(f"{name!r}: expected rpm, JOINT.stiffness, JOINT.damping or "
                              "JOINT.PARAM.AXES (AXES from xyz)")
    sm.joint(parts[0])  # raises, naming the joints that exist
    axes = parts[2] if len(parts) == 3 else AXES
    if not axes or any(a not in AXES for a in axes) or len(set(axes)) != len(axes):
        raise SloshModelError(f"{name!r}: axes {axes!r} must be letters from xyz")
    return Parameter(name, parts[0], parts[1], axes)


def apply(sm: SloshModel, settings: list[tuple[Parameter, float]]) -> tuple[SloshModel, float | None]:
    """The model with the joint settings applied, and the rpm setting if any."""
    rpm = None
    params: dict[str, dict] = {}
    for p, value in settings:
        if p.name == "rpm":
            rpm = float(value)
            continue
        current = params.setdefault(p.joint, {}).get(p.param, getattr(sm.joint(p.joint), p.param))
        new = list(current)
        for a in p.axes:
            new[AXES.index(a)] = float(value)
        params[p.joint][p.param] = tuple(new)
    return (sm.with_joint_params(params) if params else sm), rpm


def _load_cached(source: str):
    """Load once per process per file *content* (a file rewritten between sweeps is reloaded)."""
    try:
        digest = hashlib.sha256(Path(source).read_bytes()).hexdigest()
    except OSError:
        digest = ""
    return _load_by_digest(source, digest)


@functools.lru_cache(maxsize=16)
def _load_by_digest(source: str, digest: str):
    return load(source)


def _point(source: str, settings: tuple, rpm: float, method: str, options: tuple) -> dict:
    """One sweep point in a worker: load (cached per process), apply settings, compute."""
    sm = _load_cached(source)
    params = [(parse_name(sm, n), v) for n, v in settings]
    sm, rpm_set = apply(sm, params)
    r = time_constant_at(SteadySpin.from_rpm(sm, rpm_set if rpm_set is not None else rpm), method, **dict(options))
    return {"tau_s": r.tau_s, "frequency_rad_s": r.frequency_rad_s}


def _safe_point(*args) -> dict:
    try:
        return {**_point(*args), "error": ""}
    except Exception as e:  # a failing point is reported in the table, never dropped
        return {"tau_s": math.nan, "frequency_rad_s": math.nan, "error": f"{type(e).__name__}: {e}"}


def sweep(sm: SloshModel, vary: dict[str, object], rpm: float = 60.0, method: str = "linear",
          fixed: dict[str, float] | None = None, workers: int | None = None, dask: str | None = None,
          progress: bool = False, **options) -> list[dict]:
    """Time constant over the grid of ``vary`` (``{name: values or SPEC}``, one or two names).

    fixed: extra ``{name: value}`` settings on every point. workers: local processes (default all
    cores, except for linear sweeps short enough to be quicker in this process: :data:`SERIAL_BUDGET_S`;
    1 = serial in this process). dask: a Dask scheduler address (``tcp://host:8786``) instead of
    local processes. options: passed to :func:`slosh_pin.time_constant` (e.g. duration for simulate).
    Returns one record per point: the varied and fixed values, rpm, method, tau_s (s),
    frequency_rad_s, error ("" when the point succeeded).
    """
    if method not in ("linear", "simulate"):
        raise SloshModelError(f"method={method!r}: a sweep uses linear or simulate")
    if not 1 <= len(vary) <= 2:
        raise SloshModelError(f"vary: give one or two names, got {len(vary)}")
    check_rpm(rpm, f"{sm.source}: ")
    grids = {}
    for name, values in vary.items():
        parse_name(sm, name)
        grids[name] = parse_values(values) if isinstance(values, str) else np.atleast_1d(
            np.asarray(values, dtype=float))
    fixed = dict(fixed or {})
    for name, value in fixed.items():
        parse_name(sm, name)
    # validate every value before any work: a bad value fails the whole sweep up front
    for name, values in list(grids.items()) + [(n, [v]) for n, v in fixed.items()]:
        for v in values:
            p = parse_name(sm, name)
            if p.name == "rpm":
                check_rpm(v, f"{name}=")
            else:
                apply(sm, [(p, v)])
    names = list(grids)
    points = [dict(zip(names, combo)) for combo in itertools.product(*(grids[n] for n in names))]
    jobs = [(sm.source, tuple(sorted({**fixed, **pt}.items())), float(rpm), method,
             tuple(sorted(options.items()))) for pt in points]
    results = _run(jobs, workers, dask, progress, sm.source if _is_plain(sm) else None, sm)
    rows = []
    for pt, res in zip(points, results):
        row = {**{n: float(v) for n, v in pt.items()}, **{n: float(v) for n, v in fixed.items()}}
        row.setdefault("rpm", float(rpm))
        rows.append({**row, "method": method, **res})
    return rows


def _is_plain(sm: SloshModel) -> bool:
    """True when the model is exactly its file (no in-memory overrides), so workers can reload it."""
    try:
        return load(sm.source).slosh == sm.slosh
    except SloshModelError:
        return False


#: With the default workers, a linear sweep whose points would take less than this (s) in this process
#: runs here (timed on its first point): a Triana point takes ~0.5 ms, a process pool ~0.2 s to start
#: and fill (benchmarks/bench_sweep.py: 200 points, 2040 points/s serial, 940 on 2 workers), while a
#: 32-tank point takes 30-80 ms and is worth the pool. Give workers= to choose yourself.
SERIAL_BUDGET_S = 0.5


def _run(jobs, workers, dask, progress, reloadable, sm) -> list[dict]:
    if reloadable is None:
        # parameters were changed in memory: send them along as fixed settings on every point
        base = _load_cached(sm.source)
        extra = []
        for j, jb in zip(sm.slosh, base.slosh):
            for param in ("stiffness", "damping"):
                for a, (new, old) in enumerate(zip(getattr(j, param), getattr(jb, param))):
                    if new != old:
                        extra.append((f"{j.name}.{param}.{AXES[a]}", new))
        jobs = [(s, tuple(sorted(dict(extra + list(st)).items())), r, m, o) for s, st, r, m, o in jobs]
    bar = None
    if progress:
        from tqdm import tqdm  # (optional progress bar: imported only when asked for)
        bar = tqdm(total=len(jobs), unit="point", desc="sweep", leave=False)
    try:
        if dask:
            return _run_dask(jobs, dask, bar)
        n = workers or os.cpu_count() or 1
        first = []
        if workers is None and n > 1 and all(j[3] == "linear" for j in jobs):
            # time one point here: a sweep that takes less than SERIAL_BUDGET_S this way stays here
            start = time.perf_counter()
            first = [_safe_point(*jobs[0])]
            bar and bar.update()
            if (time.perf_counter() - start) * (len(jobs) - 1) < SERIAL_BUDGET_S:
                n = 1
            jobs = jobs[1:]
        if n <= 1 or len(jobs) <= 1:
            out = first
            for j in jobs:
                out.append(_safe_point(*j))
                bar and bar.update()
            return out
        return first + _run_pool(jobs, n, bar)
    finally:
        if bar is not None:
            bar.close()


def _run_pool(jobs, n, bar, fn=None) -> list[dict]:
    """Run jobs on ``n`` local processes; ``fn(jobs) -> results`` per chunk (default :func:`_chunk`).

    A worker that dies breaks the pool and every chunk in flight with it: the finished points are
    kept, and each lost point is rerun alone in a fresh process, so only a point that itself kills
    its worker is reported as failed ("worker process died").
    """
    fn = fn or _chunk
    out: list[dict | None] = [None] * len(jobs)
    lost = []
    chunks = max(1, len(jobs) // (4 * n))
    with ProcessPoolExecutor(max_workers=n, initializer=_one_blas_thread) as ex:
        futs = {}
        for start in range(0, len(jobs), chunks):
            idx = list(range(start, min(start + chunks, len(jobs))))
            futs[ex.submit(fn, [jobs[i] for i in idx])] = idx
        for f in as_completed(futs):
            idx = futs[f]
            try:
                for i, res in zip(idx, f.result()):
                    out[i] = res
            except BrokenProcessPool:
                lost.extend(idx)
                continue
            bar and bar.update(len(idx))
    for i in sorted(lost):
        with ProcessPoolExecutor(max_workers=1, initializer=_one_blas_thread) as ex:
            try:
                out[i] = ex.submit(fn, [jobs[i]]).result()[0]
            except BrokenProcessPool:
                out[i] = {"tau_s": math.nan, "frequency_rad_s": math.nan, "error": "worker process died"}
        bar and bar.update()
    return out  # type: ignore[return-value]


def _one_blas_thread() -> None:
    """Worker start-up: one BLAS/OpenMP thread per worker process. n workers already fill n cores; with
    the default (one thread per core each) they fight over them, and the many-tank eigenproblems of a
    sweep slowed from 84 ms to 0.3-3.5 s a point (README, "Performance"). Dask's nanny does the same
    for its workers by default."""
    threadpool_limits(1)


def _chunk(jobs) -> list[dict]:
    return [_safe_point(*j) for j in jobs]


def _run_dask(jobs, address, bar, fn=None) -> list[dict]:
    """Run jobs on a Dask cluster, one task per point (``fn(*job)``, default :func:`_safe_point`)."""
    fn = fn or _safe_point
    try:
        from distributed import Client, as_completed as dask_completed  # (optional extra, heavy to import)
    except ImportError:
        raise SloshModelError("--dask needs the distributed extra: pip install 'slosh_pin[distributed]'") from None
    try:
        client = Client(address, timeout="10s")
    except Exception as e:
        raise SloshModelError(f"--dask {address}: cannot connect to the scheduler ({e})") from None
    try:
        futs = [client.submit(fn, *j, pure=False) for j in jobs]
        index = {f.key: i for i, f in enumerate(futs)}
        out: list[dict | None] = [None] * len(jobs)
        for f in dask_completed(futs):
            try:
                out[index[f.key]] = f.result()
            except Exception as e:  # e.g. KilledWorker: this point lost, the others kept
                out[index[f.key]] = {"tau_s": math.nan, "frequency_rad_s": math.nan,
                                     "error": f"{type(e).__name__}: {e}"}
            bar and bar.update()
        return out  # type: ignore[return-value]
    finally:
        client.close()


def minimum(rows: list[dict]) -> dict | None:
    """The successful point with the smallest positive tau (the worst case for nutation control)."""
    ok = [r for r in rows if not r["error"] and r["tau_s"] > 0]
    return min(ok, key=lambda r: r["tau_s"]) if ok else None


def write_csv(rows: list[dict], path) -> None:
    """Tidy CSV: one row per point, every varied/fixed value, method, tau_s, frequency_rad_s, error.
    ``path``: a file name (written safely, :mod:`slosh_pin.files`) or an open text file (newline="")."""
    if not hasattr(path, "write"):
        with files.Batch() as b:
            return write_csv(rows, b.open(path, newline=""))
    keys = list(dict.fromkeys(k for r in rows for k in r))
    w = csv.DictWriter(path, fieldnames=keys)
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
