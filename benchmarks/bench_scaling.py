"""Benchmark 4: cost vs number of tanks, N = 1, 2, 4, 8, 16, 32 radial pendulums (common.ring_urdf).

Per N: one linear time constant (``sp.time_constant(..., "linear")`` after load) and its bare
eigenproblem (``numpy.linalg.eig`` of the state matrix), each with BLAS limited to one thread
(threadpoolctl) and with the environment's default thread count; one simulated second of slosh_pin
rk8 at a fixed step (0.05 s, so this is the per-step cost; the default step is printed too) and of
MuJoCo RK4 at 0.01 s; one right-hand side (``Dynamics.acceleration``). Fitted exponents p of
cost ~ N^p over N >= 4 (the asymptote; small N is dominated by fixed per-call overhead).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
from threadpoolctl import ThreadpoolController

import slosh_pin as sp
from slosh_pin.crosscheck import mjcf
from slosh_pin.dynamics import Dynamics
from slosh_pin.linear import linearize
from slosh_pin.simulate import default_step
from slosh_pin.spin import stack_axes, steady_spin_velocity
from slosh_pin.steady import SteadySpin

from common import RPM, W, fmt_s, load, loglog_exponent, ring_urdf, table, time_interleaved

NS = (1, 2, 4, 8, 16, 32)
SP_DT, MJ_DT = 0.05, 0.01
COLS = ("linear", "linear, BLAS default threads", "eig", "eig, BLAS default threads", "rhs",
        "simulate 1 s", "mujoco 1 s")


def run(workdir, quick: bool) -> dict:
    sim_t = 1.0 if quick else 4.0
    repeats = 2 if quick else 5
    controller = ThreadpoolController()
    blas_threads = max((i["num_threads"] for i in controller.info()), default=1)
    per_n = {}
    for n in NS:
        sm = load(workdir, f"ring{n}", ring_urdf(n))
        m = mjcf.compile_model(sm)
        lin = linearize(sm, w=W)
        dyn = Dynamics(sm)
        q0 = pin.neutral(sm.model)
        v0 = steady_spin_velocity(sm, stack_axes(sm), w=W, transverse_rate=0.1)  # spin plus a nutation rate
        tc = lambda sm=sm: sp.time_constant(sm, RPM, "linear")  # noqa: E731
        eig = lambda a=lin.a: np.linalg.eig(a)  # noqa: E731
        calls = {
            "linear": tc,
            "eig": eig,
            "rhs": lambda dyn=dyn, q=q0, v=v0: dyn.acceleration(q, v),
            "simulate 1 s": lambda sm=sm: sp.simulate(sm, RPM, duration=sim_t, dt=SP_DT, stop_growth=None),
            "mujoco 1 s": lambda sm=sm, m=m: mjcf.simulate(sm, RPM, duration=sim_t, dt=MJ_DT, mj_model=m,
                                                           stop_growth=None),
        }
        # one block under a one-thread limit, one with the default threads: toggling the limit per call
        # would time OpenBLAS re-creating its thread pool, not the work
        with controller.limit(limits=1):
            t = time_interleaved(calls, repeats, inner={"rhs": 200, "eig": 5})
        t.update({f"{k}, BLAS default threads": v for k, v in time_interleaved(
            {"linear": tc, "eig": eig}, repeats, inner={"eig": 1 if quick else 3}).items()})
        for k in ("simulate 1 s", "mujoco 1 s"):
            t[k] = {s: v / sim_t if s != "n" else v for s, v in t[k].items()}
        per_n[n] = {"nv": sm.model.nv, "state_dim": lin.a.shape[0], "tau_s": lin.tau_s,
                    "default_step_s": default_step(SteadySpin(sm, w=W)), "timing_s": t}
    big = [n for n in NS if n >= 4]
    fits = {k: loglog_exponent(big, [per_n[n]["timing_s"][k]["median"] for n in big]) for k in COLS}
    rows = [[n, per_n[n]["nv"], f"{per_n[n]['tau_s']:.1f}", f"{per_n[n]['default_step_s']:.4f}",
             *(fmt_s(per_n[n]["timing_s"][k]["median"]) for k in COLS)] for n in NS]
    rows.append(["exponent (N>=4)", "", "", "", *(f"{fits[k]:.2f}" for k in COLS)])
    t32 = per_n[32]["timing_s"]
    ratio32 = t32["simulate 1 s"]["median"] / t32["mujoco 1 s"]["median"]
    threads32 = t32["linear, BLAS default threads"]["median"] / t32["linear"]["median"]
    text = "\n".join([
        f"medians; BLAS default threads here: {blas_threads}; slosh_pin simulate at dt = {SP_DT:g} s (rk8), "
        f"MuJoCo RK4 at dt = {MJ_DT:g} s, per simulated second",
        table(["N", "nv", "tau (s)", "default dt (s)", "linear tau (1 BLAS thread)", f"linear tau ({blas_threads})",
               "eig (1)", f"eig ({blas_threads})", "RHS (one call)", "slosh_pin 1 sim s", "MuJoCo 1 sim s"], rows),
        f"targets: 32-tank linear tau {fmt_s(t32['linear']['median'])} with 1 BLAS thread, "
        f"{fmt_s(t32['linear, BLAS default threads']['median'])} with {blas_threads} "
        f"({'MET' if t32['linear, BLAS default threads']['median'] < 1.0 else 'NOT MET'} as shipped: well under 1 s); "
        f"simulation cost per step exponent {fits['simulate 1 s']:.2f} "
        f"({'MET' if fits['simulate 1 s'] <= 1.1 else 'NOT MET'}: no worse than linear)",
        f"ratios at N = 32: slosh_pin / MuJoCo time per simulated second {ratio32:.2f}; linear tau with "
        f"{blas_threads} BLAS threads / with 1 thread {threads32:.2f}",
    ])
    return {"per_n": per_n, "exponents_n_ge_4": fits, "blas_default_threads": blas_threads,
            "ratio_sim_slosh_pin_over_mujoco_n32": ratio32, "ratio_linear_threads_n32": threads32, "text": text}
