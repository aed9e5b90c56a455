"""Shared pieces of the benchmarks: the stacks, repeated timing, and table printing.

Every benchmark reports *ratios measured in the same run* (the machines are shared and noisy); absolute
times are context only, as min/median/max over repeats. Routes that are compared are timed interleaved
(A, B, C, A, B, C, ...) so that a burst of load from another process hits them alike.
"""
from __future__ import annotations

import contextlib
import math
import os
import statistics
import time
from pathlib import Path

import numpy as np

import slosh_pin as sp
from slosh_pin import stacks
from slosh_pin.builder import Pendulum, core_for_totals, write_urdf

RPM = 60.0
W = 2 * math.pi * RPM / 60.0


def triana_disc_urdf() -> str:
    """The Triana pendulum stack with the pendulum's transverse moments set to half its spin moment
    (a thin disc bob). The bundled literal reading (transverse 0, spin 0.35 kg m^2) violates the
    triangle inequality, which MuJoCo refuses; the disc is the nearest stack both engines can run."""
    spin = stacks.TRIANA_IO / stacks.TRIANA_PROPELLANT * stacks.TRIANA_M2
    return stacks.triana_pendulum(pendulum_transverse=spin / 2, pendulum_spin=spin)


def ring_urdf(n: int) -> str:
    """n radial pendulums (relative equilibria under spin) evenly around the spin axis at the system CM
    height; total slosh mass 150 kg and the stack totals fixed, so only the number of bodies changes."""
    cm_z = 0.7
    tanks = []
    for i in range(n):
        a = 2 * math.pi * i / n
        u = np.array([math.cos(a), math.sin(a), 0.0])
        tanks.append(Pendulum(f"p{i}", f"bob{i}", tuple(0.5 * u + [0, 0, cm_z]), tuple(0.1 * u), 150.0 / n,
                              (0.2 / n,) * 3, (5.0 / n,) * 3, (1.5 / n,) * 3))
    core = core_for_totals("core", 1500.0, (0, 0, cm_z), (1100.0, 1100.0, 400.0), tanks)
    return write_urdf(f"ring{n}", core, tanks)


def write(workdir: Path, name: str, text: str) -> Path:
    p = Path(workdir) / f"{name}.urdf"
    p.write_text(text)
    return p


def load(workdir: Path, name: str, text: str) -> sp.SloshModel:
    return sp.load_urdf(write(workdir, name, text), name=name)


@contextlib.contextmanager
def in_directory(workdir):
    """Run inside ``workdir`` (where MuJoCo writes its MUJOCO_LOG.TXT when a stable-step search probes
    an unstable step), back where it was afterwards."""
    here = os.getcwd()
    os.chdir(workdir)
    try:
        yield
    finally:
        os.chdir(here)


def stats(times: list[float]) -> dict:
    return {"min": min(times), "median": statistics.median(times), "max": max(times), "n": len(times)}


def time_interleaved(routes: dict, repeats: int, inner: dict | None = None) -> dict:
    """{name: stats(seconds per call)} of ``routes`` ({name: zero-argument callable}), called in turn
    ``repeats`` times; ``inner[name]`` calls per timing for very fast routes (the mean is taken)."""
    inner = inner or {}
    times = {k: [] for k in routes}
    for _ in range(repeats):
        for k, fn in routes.items():
            n = inner.get(k, 1)
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            times[k].append((time.perf_counter() - t0) / n)
    return {k: stats(v) for k, v in times.items()}


def fmt_s(x: float) -> str:
    if not math.isfinite(x):
        return "-"
    if x < 1e-3:
        return f"{x * 1e6:.1f} us"
    if x < 1:
        return f"{x * 1e3:.2f} ms"
    return f"{x:.2f} s"


def fmt_stats(s: dict) -> str:
    return f"{fmt_s(s['median'])} [{fmt_s(s['min'])}, {fmt_s(s['max'])}]"


def table(headers: list[str], rows: list[list]) -> str:
    """A GitHub-markdown table (also readable as plain text)."""
    cells = [[str(c) for c in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(headers)]
    line = lambda r: "| " + " | ".join(c.ljust(w) for c, w in zip(r, widths)) + " |"  # noqa: E731
    return "\n".join([line(headers), "|" + "|".join("-" * (w + 2) for w in widths) + "|"] + [line(r) for r in cells])


def loglog_exponent(n, cost) -> float:
    """Slope of log(cost) vs log(n): the fitted exponent p of cost ~ n^p."""
    return float(np.polyfit(np.log(n), np.log(cost), 1)[0])
