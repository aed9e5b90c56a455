"""Benchmark 3: sweep throughput, serial vs all local cores (slosh_pin.sweep.sweep, local processes).

A 200-point linear damping sweep (the Fig. 5 range, 0.5..100 N m s/rad, log) and a 16-point simulate
sweep (1..20 N m s/rad) of the bundled Triana pendulum. The simulate points use the cheapest
within-0.5% route of benchmark 1 (rk8, 10 s at dt = 0.2 s) when it was found, else the default step
and 20 s. Points per second and parallel efficiency = speedup / workers; the pool's start-up (process
spawn, imports, model load per worker) is part of the parallel time, as a user would see it.
"""
from __future__ import annotations

import os
import time

import numpy as np

import slosh_pin as sp
from slosh_pin.sweep import sweep

from common import RPM, stats, table


def _timed(fn, repeats):
    times, rows = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        rows = fn()
        times.append(time.perf_counter() - t0)
    return stats(times), rows


def run(workdir, quick: bool, sim_route: dict | None = None) -> dict:
    sm = sp.load("triana_pendulum")
    cores = os.cpu_count() or 1
    # the duration of benchmark 1's cheapest accurate rk8 route; the step from each point's fastest mode
    # (a fixed coarse step that is accurate at the nominal damping is unstable at high damping)
    sim_opts = {"duration": sim_route["duration_s"] if sim_route else 10.0}
    cases = {
        "linear, 200 points": ({"tank_pivot.damping": np.geomspace(0.5, 100.0, 200)}, "linear", {}),
        "simulate, 16 points": ({"tank_pivot.damping": np.geomspace(1.0, 20.0, 16)}, "simulate", sim_opts),
    }
    repeats = 1 if quick else 3
    out, rows = {}, []
    for name, (vary, method, opts) in cases.items():
        n_points = len(next(iter(vary.values())))
        res = {}
        for workers in (1, cores):
            s, pts = _timed(lambda w=workers: sweep(sm, vary, rpm=RPM, method=method, workers=w, **opts), repeats)
            bad = [p for p in pts if p["error"]]
            res[workers] = {"timing_s": s, "points_per_s": n_points / s["median"], "failed_points": len(bad),
                            "tau_range_s": [float(np.nanmin([p["tau_s"] for p in pts])),
                                            float(np.nanmax([p["tau_s"] for p in pts]))]}
        speedup = res[1]["timing_s"]["median"] / res[cores]["timing_s"]["median"]
        out[name] = {"serial": res[1], f"{cores} workers": res[cores], "speedup": speedup,
                     "parallel_efficiency": speedup / cores, "options": opts}
        rows.append([name, f"{res[1]['points_per_s']:.1f}", f"{res[cores]['points_per_s']:.1f}", f"{speedup:.2f}",
                     f"{speedup / cores:.2f}", str(res[1]["failed_points"] + res[cores]["failed_points"])])
    text = "\n".join([f"{cores} local cores; simulate options {sim_opts}",
                      table(["sweep", "points/s serial", f"points/s {cores} workers", "speedup",
                             "parallel efficiency", "failed points"], rows)])
    return {"cores": cores, "cases": out, "text": text}
