"""Benchmark 1: time to a nutation time constant within 0.5% of the converged value, Triana at 60 rpm.

Routes: slosh_pin ``linear``; slosh_pin ``simulate`` + log-fit (RKMK rk8 or rk4) at its cheapest
(duration, step) that is within 0.5%; MuJoCo RK4 + the same log-fit (slosh_pin.fit) on the same stack
converted by slosh_pin.crosscheck.mjcf, at its cheapest (duration, step). A (duration, step) counts only if the
next finer step at the same duration is within 0.5% as well (no lucky cancellation of errors).

The converged value is the linear time constant (the small-amplitude limit, which simulate-and-fit
approaches as step -> 0 and duration grows: the long fine runs below show by how much). Timed after
model load: ``sp.time_constant`` from a loaded SloshModel; MuJoCo from a compiled MjModel.
"""
from __future__ import annotations

import math

import slosh_pin as sp
from slosh_pin import SloshModelError
from slosh_pin.crosscheck import mjcf

from common import RPM, fmt_s, fmt_stats, load, table, time_interleaved, triana_disc_urdf

TOL = 5e-3
DURATIONS = (1.25, 2.5, 5.0, 10.0, 20.0, 40.0, 80.0, 160.0)
SP_STEPS = {"rk8": (0.4, 0.2, 0.1, 0.05, 0.025), "rk4": (0.05, 0.025, 0.0125, 0.00625)}
MJ_STEPS = (0.064, 0.032, 0.016, 0.008, 0.004, 0.002)
STAGES = {"rk8": 12, "rk4": 4, "mujoco": 4}


def _sp_tau(sm, integrator, duration, dt):
    return sp.time_constant(sm, RPM, "simulate", duration=duration, dt=dt, integrator=integrator).tau_s


def _mj_tau(sm, m, duration, dt):
    return mjcf.time_constant(sm, RPM, duration=duration, dt=dt, mj_model=m)[0].tau_s


def cheapest(route: str, steps, tau_of, ref: float, log: list) -> dict | None:
    """Cheapest (duration, dt) by step count whose tau and the next finer step's are within TOL."""
    cache = {}

    def err(d, h):
        if (d, h) not in cache:
            try:
                cache[(d, h)] = tau_of(d, h) / ref - 1.0
            except SloshModelError as e:  # slosh_pin's health checks refuse a diverging run
                cache[(d, h)] = math.nan
                log.append(f"{route} D={d:g} dt={h:g}: refused ({str(e).split(':')[-1].strip()[:60]})")
        return cache[(d, h)]

    cands = sorted(((d, h) for d in DURATIONS for h in steps[:-1]), key=lambda c: (c[0] / c[1], c[0]))
    for d, h in cands:
        e = err(d, h)
        if not abs(e) <= TOL:
            continue
        finer = steps[steps.index(h) + 1]
        e2 = err(d, finer)
        if abs(e2) <= TOL:
            return {"route": route, "duration_s": d, "dt_s": h, "steps": int(math.ceil(d / h)),
                    "rhs_evaluations": int(math.ceil(d / h)) * STAGES[route.split()[-1]],
                    "error": e, "error_finer_step": e2, "evaluated": len(cache)}
    return None


def run(workdir, quick: bool) -> dict:
    sm = load(workdir, "triana_disc", triana_disc_urdf())
    bundled = sp.load("triana_pendulum")
    m = mjcf.compile_model(sm, 0.004)
    ref = sp.time_constant(sm, RPM, "linear").tau_s
    log: list[str] = []
    routes = {}
    for integ, steps in SP_STEPS.items():
        routes[f"slosh_pin {integ}"] = cheapest(f"slosh_pin {integ}", steps,
                                                lambda d, h, i=integ: _sp_tau(sm, i, d, h), ref, log)
    routes["mujoco"] = cheapest("mujoco", MJ_STEPS, lambda d, h: _mj_tau(sm, m, d, h), ref, log)

    found = {k: v for k, v in routes.items() if v}
    calls = {"linear": lambda: sp.time_constant(sm, RPM, "linear"),
             "linear (bundled literal Triana)": lambda: sp.time_constant(bundled, RPM, "linear")}
    for k, v in found.items():
        if k.startswith("slosh_pin"):
            calls[k] = lambda v=v, k=k: _sp_tau(sm, k.split()[-1], v["duration_s"], v["dt_s"])
        else:
            calls[k] = lambda v=v: _mj_tau(sm, m, v["duration_s"], v["dt_s"])
    repeats = 3 if quick else 7
    timing = time_interleaved(calls, repeats, inner={"linear": 20, "linear (bundled literal Triana)": 20})

    # how far the long, fine runs of each engine are from the linear value (the "converged" check)
    dur = 80.0 if quick else 300.0
    converged = {"duration_s": dur,
                 "slosh_pin rk8 default step": sp.time_constant(sm, RPM, "simulate", duration=dur).tau_s / ref - 1,
                 "mujoco dt=2e-3": _mj_tau(sm, m, dur, 2e-3) / ref - 1}

    med = {k: v["median"] for k, v in timing.items()}
    fastest_sim = min((k for k in found), key=lambda k: med[k], default=None)
    ratios = {}
    if fastest_sim:
        ratios["fastest simulate route / linear"] = med[fastest_sim] / med["linear"]
    best_sp = min((k for k in found if k.startswith("slosh_pin")), key=lambda k: med[k], default=None)
    if "mujoco" in med:
        ratios["mujoco / linear"] = med["mujoco"] / med["linear"]
        if best_sp:
            ratios[f"mujoco / {best_sp} (> 1: ours faster)"] = med["mujoco"] / med[best_sp]
    for k in found:
        if k.startswith("slosh_pin"):
            ratios[f"{k} / linear"] = med[k] / med["linear"]

    rows = [["linear", "-", "-", "-", "0 (reference)", fmt_stats(timing["linear"])],
            ["linear, bundled literal Triana", "-", "-", "-", "-", fmt_stats(timing["linear (bundled literal Triana)"])]]
    for k, v in routes.items():
        if v is None:
            rows.append([k, "not within 0.5% on the ladder", "", "", "", ""])
            continue
        rows.append([k, f"{v['duration_s']:g} s", f"{v['dt_s']:g} s", str(v["rhs_evaluations"]),
                     f"{v['error'] * 100:+.3f}% (finer {v['error_finer_step'] * 100:+.3f}%)", fmt_stats(timing[k])])
    text = [f"tau (linear, Triana disc stack) = {ref:.4f} s; bundled literal Triana: "
            f"{sp.time_constant(bundled, RPM, 'linear').tau_s:.4f} s",
            table(["route", "duration", "step", "RHS evals", "error vs linear", "time median [min, max]"], rows),
            f"long fine runs ({dur:g} s): " + ", ".join(f"{k} {v * 100:+.4f}%" for k, v in converged.items()
                                                         if k != "duration_s"),
            "ratios (medians, same run): " + "; ".join(f"{k} = {v:.3g}" for k, v in ratios.items())]
    targets = {
        "linear >= 1000x faster than the fastest simulate route": bool(
            ratios.get("fastest simulate route / linear", 0) >= 1000),
        "linear < 1 ms after model load": bool(med["linear"] < 1e-3),
    }
    text.append("targets: " + "; ".join(f"{k}: {'MET' if v else 'NOT MET'}" for k, v in targets.items()))
    if log:
        text.append("search notes: " + " | ".join(log[:6]) + (" ..." if len(log) > 6 else ""))
    text.append(f"linear time per call: {fmt_s(med['linear'])}")
    return {"reference_tau_s": ref, "routes": routes, "timing_s": timing, "ratios": ratios,
            "converged_check": converged, "targets": targets, "text": "\n".join(text)}
