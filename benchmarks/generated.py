"""Random spinning stacks of the kinds issue 11 names, for benchmark 9 (bench_kinds.py).

``draw(kind, index)`` gives (URDF text, rpm): the same stack for the same (kind, index) on every machine
(its own numpy Generator). Built with slosh_pin.builder; none is a bundled model, and the seeds differ
from the 300-stack surveys' (docs/performance.md), so these are new draws of the same families:

  radial    2-4 radial pendulums (CM straight out from the pivot: a relative equilibrium at neutral)
  products  a core whose inertia has products (principal axes tilted 2-10 deg), CM offset, 1-2
            pendulums, one tilted off radial (the spin deflects it)
  oblate    oblate stack (spin 1.2-1.8x transverse) with 1-4 pendulums: tau < 0, decaying nutation
  slug      1-2 spherical slugs (CM at pivot, 0.2-0.8 m off the spin axis) beside 1-2 pendulums
  heavy     1-4 small-inertia bobs (0.02-0.2 kg m^2) with damping 10-100 N m s/rad

Totals: the stack's inertia about its CM is drawn (transverse 300-3000 kg m^2, spin 0.3-0.8x of it for
prolate, 1.2-1.8x for oblate) and core_for_totals makes the core (500-3000 kg of its own); 20-90 rpm.
A draw whose core would be unphysical (not positive definite, or breaking the triangle inequality) is
drawn again from the same generator.
"""
from __future__ import annotations

import math

import numpy as np

from slosh_pin.builder import Pendulum, Slug, core_for_totals, write_urdf

KINDS = ("radial", "products", "oblate", "slug", "heavy")
CM_Z = 0.7  # system CM height in the root frame (m)
#: the generators' seed: [SEED, kind's position in KINDS, index]
SEED = 2611


def _diag3(rng, lo, hi):
    """Three moments within 1.5x of each other (the triangle inequality holds)."""
    x = rng.uniform(lo, hi)
    return tuple(float(x * rng.uniform(1.0, 1.5)) for _ in range(3))


def _pendulum(rng, i, *, tilt=0.0, heavy=False, n=1, phase=0.0):
    a = phase + 2 * math.pi * i / n + rng.uniform(-0.3, 0.3)
    u = np.array([math.cos(a), math.sin(a), 0.0])
    r = rng.uniform(0.3, 0.9)
    h = rng.uniform(-0.5, 0.5)  # pivot height about the CM
    arm_len = rng.uniform(0.05, 0.3)
    arm = arm_len * u + np.array([0.0, 0.0, -tilt * arm_len])
    if heavy:
        mass, inertia, damping = rng.uniform(5.0, 50.0), _diag3(rng, 0.02, 0.2 / 1.5), rng.uniform(10.0, 100.0)
    else:
        mass, inertia, damping = rng.uniform(5.0, 150.0), _diag3(rng, 0.02, 2.0), rng.uniform(0.5, 20.0)
    k = rng.uniform(0.0, 100.0)
    return Pendulum(f"p{i}", f"bob{i}", tuple(map(float, r * u + [0, 0, CM_Z + h])), tuple(map(float, arm)),
                    float(mass), inertia, (float(k),) * 3, (float(damping),) * 3)


def _slug(rng, i):
    a = rng.uniform(0, 2 * math.pi)
    r = rng.uniform(0.2, 0.8)
    centre = (r * math.cos(a), r * math.sin(a), CM_Z + rng.uniform(-0.5, 0.5))
    return Slug(f"s{i}", f"slug{i}", tuple(map(float, centre)), float(rng.uniform(5.0, 150.0)),
                float(rng.uniform(0.2, 8.0)), float(rng.uniform(0.5, 20.0)))


def _rotation(rng, max_deg):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    ang = math.radians(rng.uniform(2.0, max_deg))
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(ang) * k + (1 - math.cos(ang)) * k @ k


def _valid_core(core) -> bool:
    if core.mass <= 0:
        return False
    ev = np.linalg.eigvalsh(np.asarray(core.inertia, float))
    return bool(ev[0] > 1e-6 * ev[-1] and ev[2] <= (ev[0] + ev[1]) * (1 - 1e-9))


def _tanks(rng, kind):
    if kind == "radial":
        n, ph = int(rng.integers(2, 5)), rng.uniform(0, 2 * math.pi)
        return [_pendulum(rng, i, n=n, phase=ph) for i in range(n)]
    if kind == "products":
        n = int(rng.integers(1, 3))
        return [_pendulum(rng, 0, tilt=rng.uniform(0.3, 1.5))] + [_pendulum(rng, i, n=n) for i in range(1, n)]
    if kind == "oblate":
        n, ph = int(rng.integers(1, 5)), rng.uniform(0, 2 * math.pi)
        return [_pendulum(rng, i, n=n, phase=ph) for i in range(n)]
    if kind == "slug":
        ns, npd = int(rng.integers(1, 3)), int(rng.integers(1, 3))
        return [_slug(rng, i) for i in range(ns)] + [_pendulum(rng, i, n=npd) for i in range(npd)]
    if kind == "heavy":
        n = int(rng.integers(1, 5))
        return [_pendulum(rng, i, n=n, heavy=True) for i in range(n)]
    raise ValueError(f"kind {kind!r}: one of {', '.join(KINDS)}")


def draw(kind: str, index: int) -> tuple[str, float]:
    """(URDF text, rpm) of stack ``index`` of ``kind``."""
    rng = np.random.default_rng([SEED, KINDS.index(kind), index])
    rpm = float(rng.uniform(20.0, 90.0))
    for _ in range(200):
        tanks = _tanks(rng, kind)
        it = rng.uniform(300.0, 3000.0)
        ratio = rng.uniform(1.2, 1.8) if kind == "oblate" else rng.uniform(0.3, 0.8)
        inertia = np.diag([it * rng.uniform(0.95, 1.05), it * rng.uniform(0.95, 1.05), ratio * it])
        cm = np.array([0.0, 0.0, CM_Z])
        if kind == "products":
            rot = _rotation(rng, 10.0)
            inertia = rot @ inertia @ rot.T
            cm = cm + rng.uniform(-0.05, 0.05, size=3)
        total = rng.uniform(500.0, 3000.0) + sum(t.mass for t in tanks)
        core = core_for_totals("core", total, tuple(cm), tuple(map(tuple, inertia)), tanks)
        if _valid_core(core):
            name = f"{kind}{index}"
            return write_urdf(name, core, tanks, comment=f"benchmark 9 stack: {kind} {index}, {rpm:.3f} rpm"), rpm
    raise RuntimeError(f"{kind} {index}: no physical core in 200 draws")
