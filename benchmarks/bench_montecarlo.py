"""Benchmark: a 100,000-sample linear Monte Carlo over the Triana pendulum's pivot damping and stiffness
(issue 13's target: under 60 s on 2 cores), and the affine fast path against the plain per-point path.

Both routes run the same quasi-random points (``slosh_pin.sample``): the fast path re-uses one relative
equilibrium and 1 + n state matrices for every point (A = A0 + c B_c + k B_k, docs/studies.md); the plain
path linearises each point from scratch (``time_constant`` per point). The ratio is measured in this run,
on the same subset, interleaved; the full Monte Carlo then runs on all local cores.
"""
from __future__ import annotations

import os
import time

import numpy as np

import slosh_pin as sp
from slosh_pin.studies.evaluate import Study
from slosh_pin.studies.sampling import draw, parse_distribution

from common import RPM, table, time_interleaved

VARY = {"tank_pivot.damping": "1:20:log", "tank_pivot.stiffness.xy": "normal:54.74:8:30:80"}


def run(workdir, quick: bool) -> dict:
    sm = sp.load("triana_pendulum")
    names = list(VARY)
    dists = {n: parse_distribution(s, nonnegative=True) for n, s in VARY.items()}
    subset = [tuple(p) for p in draw(dists, 200 if quick else 2000, seed=1)]
    fast, plain = Study(sm, names, RPM), Study(sm, names, RPM, fast=False)
    tau = {k: np.array([s.run(p)["tau_s"] for p in subset]) for k, s in (("fast", fast), ("plain", plain))}
    agree = float(np.max(np.abs(tau["fast"] - tau["plain"]) / np.abs(tau["plain"])))
    timing = time_interleaved({k: (lambda s=s: [s.run(p) for p in subset]) for k, s in
                               (("fast", fast), ("plain", plain))}, 2 if quick else 3)
    res = {k: {"timing_s": t, "points_per_s": len(subset) / t["median"]} for k, t in timing.items()}
    ratio = res["fast"]["points_per_s"] / res["plain"]["points_per_s"]
    n = 10_000 if quick else 100_000
    cores = os.cpu_count() or 1
    t0 = time.perf_counter()
    rows = sp.sample(sm, VARY, n, rpm=RPM, seed=0, workers=cores)
    wall = time.perf_counter() - t0
    failed = sum(1 for r in rows if r["error"])
    text = "\n".join([
        f"{len(subset)} points, serial: fast path vs plain per-point path (same points, max |d tau|/tau {agree:.1e})",
        table(["route", "points/s", "ratio"], [
            ["plain (time_constant per point)", f"{res['plain']['points_per_s']:.0f}", "1.00"],
            ["affine fast path", f"{res['fast']['points_per_s']:.0f}", f"{ratio:.2f}"]]),
        f"\nMonte Carlo: {n:,} samples on {cores} workers in {wall:.1f} s ({n / wall:.0f} points/s, "
        f"{failed} failed); target: 100,000 in < 60 s on 2 cores. The plain path at its serial rate "
        f"above would take about {n / res['plain']['points_per_s'] / cores:.0f} s on {cores} workers"])
    return {"routes": res, "fast_over_plain": ratio, "max_rel_difference": agree, "samples": n,
            "workers": cores, "monte_carlo_wall_s": wall, "failed_points": failed, "text": text}
