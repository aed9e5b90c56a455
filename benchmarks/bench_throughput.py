"""Benchmark 2: simulated seconds per wall second at equal accuracy, slosh_pin vs MuJoCo (Triana disc stack).

Accuracy: the engine-neutral state error after T s (1000 s; 100 s with --quick) against that engine's own
fine-step reference from the same initial state (slosh_pin's, mapped into MuJoCo): max over the core and
the pivot of the rotation error (rad) and the rate error / spin rate (slosh_pin.crosscheck.mjcf.state_error). The
two engines' references differ by more than these errors (their pivot laws differ at second order:
docs/validation.md, "Independent checks"), so each is held to its own.

Throughput: T / wall time of the same ``simulate`` call (history at the default 8 samples per spin in
both), timed from short runs repeated interleaved. Equal accuracy: each engine's throughput is
interpolated (log-log, between neighbouring steps) at target errors; slosh_pin takes its better
integrator at each target.
"""
from __future__ import annotations

import math

import slosh_pin as sp
from slosh_pin import SloshModelError
from slosh_pin.crosscheck import mjcf
from slosh_pin.spin import initial_state

from common import RPM, W, fmt_s, load, table, time_interleaved, triana_disc_urdf

SP_LADDER = {"rk8": (0.25, 0.2, 0.1, 0.05, 0.025), "rk4": (0.025, 0.0125, 0.00625)}
SP_REF = {"full": ("rk8", 0.0125), "quick": ("rk8", 0.025)}
MJ_LADDER = (0.08, 0.04, 0.02, 0.01, 0.005, 0.0025, 0.00125)
MJ_REF = {"full": 0.0003125, "quick": 0.000625}
TARGETS = (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)


def _interp(points, target):
    """Throughput at error ``target`` on a curve [(error, throughput)], log-log between neighbours;
    None when the target is outside the curve's range of errors."""
    pts = sorted((e, t) for e, t in points if e > 0 and math.isfinite(e))
    for (e1, t1), (e2, t2) in zip(pts, pts[1:]):
        if e1 <= target <= e2:
            f = (math.log(target) - math.log(e1)) / (math.log(e2) - math.log(e1))
            return math.exp(math.log(t1) + f * (math.log(t2) - math.log(t1)))
    return None


def run(workdir, quick: bool) -> dict:
    import mujoco
    sm = load(workdir, "triana_disc", triana_disc_urdf())
    m = mjcf.compile_model(sm)
    names = [j.name for j in sm.slosh]
    T = 50.0 if quick else 1000.0
    t_speed = 10.0 if quick else 20.0
    sp_ref, mj_ref = SP_REF["quick" if quick else "full"], MJ_REF["quick" if quick else "full"]
    q0, v0 = initial_state(sm, w=W, nutation_deg=1.0)
    qp, qv = mjcf.state_from_pinocchio(m, sm, q0, v0)

    def sp_sim(integ, dt, duration):
        return sp.simulate(sm, RPM, duration=duration, dt=dt, integrator=integ, stop_growth=None, q0=q0, v0=v0)

    def mj_sim(dt, duration):
        return mjcf.simulate(sm, RPM, duration=duration, dt=dt, stop_growth=None, qpos0=qp, qvel0=qv, mj_model=m)

    def sp_final(integ, dt):
        h = sp_sim(integ, dt, T)
        assert abs(h.t[-1] - T) < 1e-9 * T
        return mjcf.physical_state_pinocchio(sm, h.q[-1], h.v[-1])

    def mj_final(dt):
        h = mj_sim(dt, T)
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = h.qpos[-1], h.qvel[-1]
        mujoco.mj_forward(m, d)
        return mjcf.physical_state(m, d, names)

    ref_sp = sp_final(*sp_ref)
    ref_mj = mj_final(mj_ref)
    cross = mjcf.state_error(ref_sp, ref_mj, w=W)

    curves = {}
    calls = {}
    for integ, ladder in SP_LADDER.items():
        for dt in ladder:
            key = f"slosh_pin {integ} dt={dt:g}"
            try:
                err = mjcf.state_error(sp_final(integ, dt), ref_sp, w=W)
            except SloshModelError:
                err = math.nan
            curves[key] = {"engine": f"slosh_pin {integ}", "dt_s": dt, "error": err}
            if math.isfinite(err):
                calls[key] = lambda i=integ, h=dt: sp_sim(i, h, t_speed)
    for dt in MJ_LADDER:
        key = f"mujoco rk4 dt={dt:g}"
        curves[key] = {"engine": "mujoco rk4", "dt_s": dt, "error": mjcf.state_error(mj_final(dt), ref_mj, w=W)}
        calls[key] = lambda h=dt: mj_sim(h, t_speed)
    timing = time_interleaved(calls, 3 if quick else 5)
    for k, s in timing.items():
        curves[k]["sim_s_per_wall_s"] = t_speed / s["median"]
        curves[k]["timing_s"] = s

    at_target = {}
    for eps in TARGETS:
        row = {}
        for eng in ("slosh_pin rk8", "slosh_pin rk4", "mujoco rk4"):
            pts = [(c["error"], c["sim_s_per_wall_s"]) for c in curves.values()
                   if c["engine"] == eng and "sim_s_per_wall_s" in c]
            row[eng] = _interp(pts, eps)
        sp_best = max((v for k, v in row.items() if k.startswith("slosh_pin") and v), default=None)
        row["slosh_pin best"] = sp_best
        row["ratio slosh_pin / mujoco"] = (sp_best / row["mujoco rk4"]) if sp_best and row["mujoco rk4"] else None
        at_target[f"{eps:g}"] = row

    rows = [[k, f"{c['error']:.3g}" if math.isfinite(c["error"]) else "refused (health check)",
             f"{c.get('sim_s_per_wall_s', math.nan):.0f}" if "sim_s_per_wall_s" in c else "-",
             f"{fmt_s(c['timing_s']['min'])} / {fmt_s(c['timing_s']['median'])} / {fmt_s(c['timing_s']['max'])}"
             if "timing_s" in c else "-"] for k, c in curves.items()]
    trows = [[eps, *(f"{r[k]:.0f}" if r[k] else "out of range" for k in ("slosh_pin rk8", "slosh_pin rk4", "mujoco rk4")),
              f"{r['ratio slosh_pin / mujoco']:.2f}" if r["ratio slosh_pin / mujoco"] else "-"]
             for eps, r in at_target.items()]
    text = "\n".join([
        f"state error after {T:g} s vs each engine's own reference (slosh_pin {sp_ref[0]} dt={sp_ref[1]:g}, "
        f"MuJoCo dt={mj_ref:g}); throughput from {t_speed:g} s runs (min / median / max wall time)",
        table(["engine, step", "state error", "sim s / wall s (median)", f"wall per {t_speed:g} s sim"], rows),
        "",
        "throughput at equal accuracy (interpolated):",
        table(["target error", "slosh_pin rk8", "slosh_pin rk4", "MuJoCo RK4", "ratio ours / MuJoCo"], trows),
        f"the two engines' fine references differ by {cross:.3g} after {T:g} s (second-order pivot-law "
        "differences; see docs/validation.md)",
    ])
    return {"duration_s": T, "curves": curves, "at_target": at_target, "reference_cross_error": cross,
            "text": text}
