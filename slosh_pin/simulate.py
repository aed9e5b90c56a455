"""Time-domain simulation of the spinning stack (the paper's method): RKMK on the Lie group."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .dynamics import Dynamics
from .errors import SloshModelError
from .history import History
from .integrate import rkmk_step, tableau
from .linear import linearize
from .pivot import rotation_vectors
from .spin import check_rpm, initial_state, nutation_angle, stack_axes
from .urdf import SloshModel

#: h * |lambda_max| per integrator: the step is chosen from the model's fastest mode. At these values the
#: integrator's own amplitude error on the nutation mode is < 1e-4 of the physical growth rate for the
#: bundled models (tests/test_integrator.py proves convergence).
STEP_FACTOR = {"rk4": 0.1, "rk8": 0.4}


def default_step(sm: SloshModel, w: float, integrator: str = "rk8") -> float:
    """Step (s) = STEP_FACTOR / max(|lambda|_max of the linearisation, w)."""
    lin = linearize(sm, w)
    return STEP_FACTOR[integrator] / max(lin.fastest_rate, w)


def simulate(sm: SloshModel, rpm: float = 60.0, nutation_deg: float = 1.0, duration: float = 3000.0,
             dt: float | None = None, integrator: str = "rk8", samples_per_spin: float = 8.0,
             stop_growth: float | None = 10.0, progress: bool = False,
             q0: np.ndarray | None = None, v0: np.ndarray | None = None) -> History:
    """Simulate ``duration`` s of free spin from a ``nutation_deg`` initial nutation at ``rpm``.

    dt: integrator step (s), default :func:`default_step`. samples_per_spin: recording rate (history
    memory is bounded by it, never every stage). stop_growth: stop early once the nutation angle has
    grown (or decayed) by this factor from its initial value (keeps a fit in the small-angle regime);
    None runs the full duration. q0, v0: start from this state instead.
    """
    w = check_rpm(rpm, f"{sm.source}: ")
    if not (math.isfinite(duration) and duration > 0):
        raise SloshModelError(f"{sm.source}: duration={duration!r}: must be finite and > 0 s")
    axes = stack_axes(sm)
    if q0 is None or v0 is None:
        q0, v0 = initial_state(sm, w, nutation_deg, axes)
    h = default_step(sm, w, integrator) if dt is None else float(dt)
    if not (math.isfinite(h) and h > 0):
        raise SloshModelError(f"{sm.source}: dt={dt!r}: must be finite and > 0 s")
    tab = tableau(integrator)
    dyn = Dynamics(sm)
    model = sm.model
    n_steps = int(math.ceil(duration / h - 1e-9))
    every = max(1, int(round(2 * math.pi / w / samples_per_spin / h)))
    spin_axis = axes.spin

    rows: dict[str, list] = {k: [] for k in ("t", "nut", "spin", "e", "h", "p", "th", "om", "q", "v")}
    pv = dyn.pivots
    iv = np.concatenate([np.arange(i, i + 3) for i in pv.idx_v]) if pv.n else np.zeros(0, int)

    def record(t, q, v):
        p, hw = dyn.momentum(q, v)
        rot = dyn.base_rotation(q)
        rows["t"].append(t)
        rows["nut"].append(nutation_angle(rot.T @ hw, spin_axis))
        rows["spin"].append(float(v[3:6] @ spin_axis))
        rows["e"].append(dyn.energy(q, v))
        rows["h"].append(hw)
        rows["p"].append(p)
        rows["th"].append(rotation_vectors(pv, q))
        rows["om"].append(v[iv].reshape(-1, 3))
        rows["q"].append(q.copy())
        rows["v"].append(v.copy())

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=round(n_steps * h), unit="sim s", desc=f"simulate {sm.name}", leave=False)
    q, v = q0.copy(), v0.copy()
    record(0.0, q, v)
    theta0 = rows["nut"][0]
    for k in range(1, n_steps + 1):
        q, v = rkmk_step(model, dyn.acceleration, q, v, h, tab)
        if k % every == 0 or k == n_steps:
            if not (np.all(np.isfinite(v)) and np.all(np.isfinite(q))):
                raise SloshModelError(f"{sm.source}: simulation diverged (non-finite state) at t = {k * h:.6g} s")
            record(k * h, q, v)
            if bar is not None:
                bar.update(round(k * h) - bar.n)
            if stop_growth and theta0 > 0:
                ratio = rows["nut"][-1] / theta0
                if ratio > stop_growth or ratio < 1.0 / stop_growth:
                    break
    if bar is not None:
        bar.close()
    return History(
        t=np.array(rows["t"]), nutation=np.array(rows["nut"]), spin_rate=np.array(rows["spin"]),
        energy=np.array(rows["e"]), momentum=np.array(rows["h"]), linear_momentum=np.array(rows["p"]),
        joint_angles=np.array(rows["th"]).reshape(len(rows["t"]), pv.n, 3),
        joint_rates=np.array(rows["om"]).reshape(len(rows["t"]), pv.n, 3),
        q=np.array(rows["q"]), v=np.array(rows["v"]), spin_axis=spin_axis,
        joint_names=tuple(j.name for j in sm.slosh), model=sm.name, source=sm.source, w=w, dt=h,
        integrator=integrator)
