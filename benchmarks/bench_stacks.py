"""Benchmark 7 (issue 11): wall time to a simulated time constant within 0.1% of the linear one, on
generated stacks of the kinds a new user brings, slosh_pin's defaults against MuJoCo RK4 at its largest
stable step, side by side in one run.

Kinds (built with slosh_pin.builder, none of them a bundled model): four radial pendulums (45 rpm); a
core with products of inertia and a pendulum the spin deflects (60 rpm); an oblate core with two radial
pendulums 0.8 m out (30 rpm, decaying); an off-axis slug, 0.6 m from the spin axis, beside a pendulum (60 rpm);
two small, heavily damped pendulum bobs (c / I = 1200 1/s, 40 rpm).

slosh_pin: ``sp.time_constant(sm, rpm, "simulate")`` as shipped: from NUTATION_DEG (0.02 deg), etd4, the energy fit, the
run stopped by its fit's own precision rule (two standard errors within 0.1%). MuJoCo: the largest RK4
step of a ladder that runs 20 s without blowing up (nutation < 3x, finite), halved until its tau is
within 0.1%, for the shortest duration (5 s, doubling) whose log-fit of the nutation angle (the paper's
fit) is within 0.1% of linear; the time is that one run (the search is not counted). A second MuJoCo
column, *told, settled*, takes the shortest such duration whose doubled run (at most 600 s) is within
0.1% too: a short run's angle fit can cross the answer by luck (the off-axis slug's 5 s run lands at
+0.09%, its 10 s run at +1.3%). A kind MuJoCo never settles on counts as met in that target. The
columns above ask MuJoCo for 0.1%, where slosh_pin's default gives about 1e-5: the last one asks it for
slosh_pin's own accuracy, its two standard errors (energy fit of MuJoCo's state from the same start,
within that bar at the duration and at twice it; RK4's bias at its largest step is 3e-4 on the off-axis
slug, so it needs a smaller step there). That column has no target: it is only as strict as
slosh_pin's bar, which is conservative on some kinds (the oblate one's +/- 0.055% against an actual
4e-6), so it measures the bar as much as the speed. Ratios are medians of interleaved repeats in this run (the machine is
shared): as many rounds as fit in TIMING_BUDGET_S per kind, 3 to MAX_REPEATS.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pinocchio as pin

import slosh_pin as sp
from slosh_pin.builder import Pendulum, Slug, core_for_totals, write_urdf
from slosh_pin import expint, integrate, kernels, pivot
from slosh_pin.crosscheck import mjcf
from slosh_pin.dynamics import Dynamics
from slosh_pin.expint import ETD4, deviation_matrix
from slosh_pin.fit import fit_history, fit_time_constant, precise_enough
from slosh_pin.history import History
from slosh_pin.timeconst import NUTATION_DEG, SIM_DURATION
from slosh_pin.units import rpm_to_rad_s
from slosh_pin.sweep import sweep

from common import fmt_s, in_directory, load, ring_urdf, table, time_interleaved

TOL = 1e-3
#: MuJoCo's shortest trial duration (s): 5, 10, 20, ... up to 600 s (its search, given the linear tau
#: to compare with, is not counted in its time: an oracle no run of its own has)
MJ_FIRST_S = 5.0
MJ_STEPS = (0.032, 0.016, 0.008, 0.004, 0.002, 0.001, 0.0005, 0.00025)
CM_Z = 0.7
#: Each kind's interleaved timing rounds take about this long (s), at least 3 and at most MAX_REPEATS
#: rounds (the fast kinds get 20-25: their medians are then steady to a few percent)
TIMING_BUDGET_S = 4.0
MAX_REPEATS = 25


def _radial(i: int, n: int, mass: float, inertia: float, damping: float, stiffness: float = 5.0,
            r: float = 0.5, arm: float = 0.1, tilt: float = 0.0) -> Pendulum:
    a = 2 * math.pi * i / n
    u = np.array([math.cos(a), math.sin(a), 0.0])
    arm_v = arm * u + np.array([0.0, 0.0, -tilt])
    return Pendulum(f"p{i}", f"bob{i}", tuple(r * u + [0, 0, CM_Z]), tuple(arm_v), mass, (inertia,) * 3,
                    (stiffness,) * 3, (damping,) * 3)


def products_urdf() -> str:
    """A core whose inertia has products (principal axes tilted ~8 deg) and one pendulum hanging 30 deg
    off radial: the spin deflects it (a relative equilibrium away from neutral)."""
    tanks = [_radial(0, 1, 60.0, 0.2, 4.0, stiffness=20.0, arm=0.1, tilt=0.06)]
    inertia = ((1100.0, 40.0, 60.0), (40.0, 1000.0, -30.0), (60.0, -30.0, 400.0))
    core = core_for_totals("core", 1500.0, (0.02, -0.01, CM_Z), inertia, tanks)
    return write_urdf("products", core, tanks)


def oblate_urdf() -> str:
    tanks = [_radial(i, 2, 80.0, 0.1, 20.0, r=0.8) for i in range(2)]
    core = core_for_totals("core", 1200.0, (0, 0, CM_Z), (500.0, 520.0, 900.0), tanks)
    return write_urdf("oblate", core, tanks)


def offaxis_slug_urdf() -> str:
    """A spherical slug (CM at its pivot) 0.6 m off the spin axis and 0.3 m above the CM, beside a
    pendulum: the slug's centre circles the spin axis."""
    tanks = [Slug("slug", "slugbody", (0.6, 0.0, CM_Z + 0.3), 80.0, 1.5, 8.0),
             _radial(1, 2, 40.0, 0.1, 3.0)]
    core = core_for_totals("core", 1500.0, (0, 0, CM_Z), (1100.0, 1050.0, 400.0), tanks)
    return write_urdf("offaxis_slug", core, tanks)


def damped_urdf() -> str:
    tanks = [_radial(i, 2, 30.0, 0.05, 60.0) for i in range(2)]
    core = core_for_totals("core", 1500.0, (0, 0, CM_Z), (1100.0, 1100.0, 400.0), tanks)
    return write_urdf("damped", core, tanks)


KINDS = {  # name: (URDF text, rpm)
    "four radial pendulums": (lambda: ring_urdf(4), 45.0),
    "products of inertia, deflected pendulum": (products_urdf, 60.0),
    "oblate core, two pendulums": (oblate_urdf, 30.0),
    "off-axis slug and a pendulum": (offaxis_slug_urdf, 60.0),
    "heavily damped small bobs (c/I = 1200 1/s)": (damped_urdf, 40.0),
}


def _stable(sm, rpm, m, dt) -> bool:
    try:
        h = mjcf.simulate(sm, rpm, duration=20.0, dt=dt, mj_model=m, stop_growth=None)
    except (sp.SloshModelError, ValueError, FloatingPointError):
        return False
    return bool(np.all(np.isfinite(h.nutation)) and h.nutation.max() < 3 * h.nutation[0])


def _mj_tau(sm, rpm, m, dt, duration) -> float:
    """MuJoCo's tau from a run of ``duration`` s at step ``dt``; NaN when the run blows up (its nutation
    leaves the 10x window within a few samples)."""
    h = mjcf.simulate(sm, rpm, duration=duration, dt=dt, mj_model=m)
    try:
        return fit_time_constant(h.t, h.nutation).tau_s
    except sp.SloshModelError:
        return math.nan


def _as_history(sm, rpm, mh, steady) -> History:
    """A MuJoCo run as a slosh_pin History (what the fits read), with the steady spin's energy and
    |H| as its reference: slosh_pin's energy fit and stopping rule on MuJoCo's own state."""
    n = len(mh.t)
    empty = np.zeros((n, 0, 3))
    return History(t=mh.t, nutation=mh.nutation, spin_rate=np.zeros(n), energy=mh.energy,
                   momentum=mh.momentum, linear_momentum=mh.linear_momentum, joint_angles=empty,
                   joint_rates=empty, q=mh.qpos, v=mh.qvel, spin_axis=np.array([0, 0, 1.0]), joint_names=(),
                   model=sm.name, source="mujoco", w=rpm_to_rad_s(rpm), dt=mh.dt, integrator="mujoco rk4",
                   steady_energy=float(steady.energy[0]),
                   steady_momentum=float(np.linalg.norm(steady.momentum[0])))


def _energy_fitted(sm, rpm, m, dt: float, slowest_decay: float):
    """run(duration) -> (History, Fit): MuJoCo RK4 at step dt from NUTATION_DEG, as a History referred to
    its own steady spin (one step of it from zero nutation), and slosh_pin's energy fit of it."""
    steady = mjcf.simulate(sm, rpm, nutation_deg=0.0, duration=dt, dt=dt, mj_model=m)

    def run(duration):
        h = _as_history(sm, rpm, mjcf.simulate(sm, rpm, nutation_deg=NUTATION_DEG, duration=duration, dt=dt,
                                               mj_model=m), steady)
        return h, fit_history(h, slowest_decay=slowest_decay)
    return run


def mujoco_self_judged(sm, rpm, m, dt: float, slowest_decay: float) -> dict:
    """MuJoCo RK4 at step dt judged by the same rule as slosh_pin's default: from NUTATION_DEG, the
    shortest duration (5 s, doubling, up to 600 s) at which slosh_pin's energy fit of MuJoCo's own state
    has two standard errors within 0.1% (the search is not counted; the time is that run and its fit)."""
    run = _energy_fitted(sm, rpm, m, dt, slowest_decay)
    stop = precise_enough(TOL, slowest_decay)
    d = MJ_FIRST_S
    while True:
        h, fit = run(d)
        if stop(h) or d >= SIM_DURATION:
            return {"dt_s": dt, "duration_s": d, "tau_s": fit.tau_s, "tau_err_s": fit.tau_err_s,
                    "precise": bool(stop(h)), "call": lambda d=d: run(d)}
        d = min(2 * d, SIM_DURATION)


#: the search for MuJoCo at slosh_pin's accuracy stops at these (its runs would cost 50-500x ours)
ACC_LONGEST_S = 160.0
ACC_SMALLEST_DT = 0.001


def mujoco_at_accuracy(sm, rpm, m, ref: float, bar: float, first_dt: float, slowest_decay: float) -> dict | None:
    """MuJoCo RK4 at slosh_pin's own accuracy: the largest step (from first_dt, halving, down to
    ACC_SMALLEST_DT) and shortest duration (5 s doubling, up to ACC_LONGEST_S) whose tau, from
    slosh_pin's energy fit of MuJoCo's own state from NUTATION_DEG, is within ``bar`` (slosh_pin's two
    standard errors, relative) of the linear tau ``ref`` at that duration and at twice it (settled).
    None when no such run was found. The search is not counted; the time is that run and its fit."""
    durations = [MJ_FIRST_S * 2**k for k in range(20) if MJ_FIRST_S * 2**k <= 2 * ACC_LONGEST_S]
    for dt in [x for x in MJ_STEPS if first_dt >= x >= ACC_SMALLEST_DT]:
        run = _energy_fitted(sm, rpm, m, dt, slowest_decay)
        within = []
        for d in durations:
            try:
                tau = run(d)[1].tau_s
            except sp.SloshModelError:
                break
            within.append(math.isfinite(tau) and abs(tau / ref - 1) <= bar)
            if len(within) >= 2 and within[-2] and within[-1]:
                hit = durations[len(within) - 2]
                return {"dt_s": dt, "duration_s": hit, "bar": bar, "call": lambda hit=hit, run=run: run(hit)}
    return None


def mujoco_route(sm, rpm, m, ref: float, d0: float, converged: bool = False, longest: float = SIM_DURATION,
                 smallest_dt: float = 0.0) -> dict | None:
    """Largest stable RK4 step, halved until within TOL; the shortest duration (from d0, doubling) within
    TOL. converged: the shortest whose run of twice the duration (at most SIM_DURATION) is within TOL
    too (the fit has settled there, not crossed the answer by luck: on the off-axis slug the 5 s run
    lands at +0.09%, the 10 s one at +1.3%, 20 s -0.8%, 40 s -0.12%, 80 s and 160 s within). The
    search stops at runs of ``longest`` s (the settled route's doubled run beyond it) and steps of
    ``smallest_dt`` s (benchmark 9's budget); None: not within TOL there."""
    stable = [dt for dt in MJ_STEPS if dt >= smallest_dt and _stable(sm, rpm, m, dt)]
    if not stable:
        return None
    first = stable[0]
    durations = [d0 * 2**k for k in range(20) if d0 * 2**k <= longest]
    if converged and durations[-1] < SIM_DURATION:
        durations.append(min(2 * durations[-1], SIM_DURATION))  # the doubled run of the last one, capped
    for dt in [x for x in MJ_STEPS[MJ_STEPS.index(first):] if x >= smallest_dt]:
        taus = []
        for d in durations:
            tau = _mj_tau(sm, rpm, m, dt, d)
            if not math.isfinite(tau):
                break
            taus.append(tau)
            within = [abs(x / ref - 1) <= TOL for x in taus]
            if converged and len(taus) >= 2 and within[-2] and within[-1]:
                return {"dt_s": dt, "largest_stable_dt_s": first, "duration_s": durations[len(taus) - 2],
                        "tau_s": taus[-2]}
            if not converged and within[-1]:
                return {"dt_s": dt, "largest_stable_dt_s": first, "duration_s": d, "tau_s": tau}
    return None


def stage_costs(workdir, repeats: int) -> dict:
    """One right-hand side of a one-tank stack (triana_pendulum) against a bare pin.aba on the same
    state: Dynamics.acceleration (an rk8 stage's force evaluation), one etd4 stage (acceleration plus its
    chart: N(z) = F(z) - L z) as the default run takes it (the C Remainder, when built) and as
    ETD4.remainder's Python, pin.aba alone. The etd4 stage is timed off a step's start (u_b != 0: the
    base's SE(3) calls too), as three of a step's four stages are."""
    sm = sp.load("triana_pendulum")
    lin = sp.linearize(sm, 60.0)
    eq = lin.equilibrium
    dyn = Dynamics(sm)
    q, v = eq.initial_state(sm, 1.0)
    tau = np.zeros(sm.model.nv)
    data = sm.model.createData()
    etd = ETD4(sm.model, dyn.acceleration, eq.q, eq.v, deviation_matrix(lin.a, eq.v[:6]), dynamics=dyn)
    z = etd.deviation(q, v)
    z[-6:] = 1e-6 * np.arange(1.0, 7.0)  # a base chart off zero, as inside a step
    out = np.empty(len(z))
    calls = {"pin.aba": lambda: pin.aba(sm.model, data, q, v, tau),
             "Dynamics.acceleration": lambda: dyn.acceleration(q, v),
             "etd4 stage N(z)": lambda: etd._stage(z, out),
             "etd4 stage N(z), ETD4.remainder": lambda: etd.remainder(z, out)}
    if kernels.COMPILED:  # the same calls on the pure-Python path (no C kernels), interleaved with them
        def pure(fn):
            def call():
                pivot.native = integrate.native = expint.native = None
                try:
                    return fn()
                finally:
                    pivot.native = integrate.native = expint.native = kernels.native
            return call
        # a Dynamics and an ETD4 bind their kernels when made (Dynamics.__init__, LieChart.joints_kernel):
        # made with the kernels off
        pdyn = pure(lambda: Dynamics(sm))()
        petd = pure(lambda: ETD4(sm.model, pdyn.acceleration, eq.q, eq.v, deviation_matrix(lin.a, eq.v[:6])))()
        calls["Dynamics.acceleration, pure Python"] = pure(lambda: pdyn.acceleration(q, v))
        calls["etd4 stage N(z), pure Python"] = pure(lambda: petd.remainder(z))
    t = time_interleaved(calls, repeats, inner={k: 2000 for k in calls})
    return {k: v["median"] for k, v in t.items()}


def sweep_4x2(workdir) -> dict:
    """The issue's 4 x 2 simulate sweep, damping 1-100 N m s/rad on one tank of a three-tank ring,
    20 and 60 rpm, on 2 worker processes (its default simulate-and-fit per point)."""
    sm = load(workdir, "ring3", ring_urdf(3))
    t0 = time.perf_counter()
    rows = sweep(sm, {"p0.damping": [1.0, 10.0, 30.0, 100.0], "rpm": [20.0, 60.0]}, method="simulate",
                 workers=2)
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "errors": [r["error"] for r in rows if r["error"]], "points": len(rows)}


def run(workdir, quick: bool) -> dict:
    """The table, the stage costs and the sweep; from inside ``workdir``, where MuJoCo writes its
    MUJOCO_LOG.TXT when the stable-step search probes an unstable step."""
    with in_directory(workdir):
        return _run(workdir, quick)


def _run(workdir, quick: bool) -> dict:
    repeats = 1 if quick else 3
    rows, out = [], {}
    kinds = {k: KINDS[k] for k in (list(KINDS)[0], list(KINDS)[-1])} if quick else KINDS  # quick: CI smoke
    for kind, (text, rpm) in kinds.items():
        name = kind.split(",")[0].replace(" ", "_")[:20]
        sm = load(workdir, name, text())
        lin = sp.time_constant(sm, rpm, "linear")
        sim = sp.time_constant(sm, rpm, "simulate")
        fit, hist = sim.detail
        m = mjcf.compile_model(sm)
        mj = mujoco_route(sm, rpm, m, lin.tau_s, MJ_FIRST_S)
        settled = mujoco_route(sm, rpm, m, lin.tau_s, MJ_FIRST_S, converged=True)
        # MuJoCo's runs start from the neutral pose: its energy reference holds only where that is steady spin
        judged = (None if lin.detail.equilibrium.deflected else
                  mujoco_self_judged(sm, rpm, m, mj["dt_s"] if mj else MJ_STEPS[-1], lin.detail.slowest_decay))
        bar = max(2 * abs(sim.tau_err_s / sim.tau_s), abs(sim.tau_s / lin.tau_s - 1))
        accurate = (None if lin.detail.equilibrium.deflected else
                    mujoco_at_accuracy(sm, rpm, m, lin.tau_s, bar, mj["largest_stable_dt_s"] if mj else MJ_STEPS[0],
                                       lin.detail.slowest_decay))
        calls = {"slosh_pin": lambda sm=sm, rpm=rpm: sp.time_constant(sm, rpm, "simulate")}
        if judged:
            calls["mujoco_judged"] = judged.pop("call")
        if accurate:
            calls["mujoco_accurate"] = accurate.pop("call")
        if mj:
            calls["mujoco"] = lambda sm=sm, rpm=rpm, m=m, mj=mj: _mj_tau(sm, rpm, m, mj["dt_s"], mj["duration_s"])
        if settled and settled != mj:
            calls["mujoco_settled"] = (lambda sm=sm, rpm=rpm, m=m, r=settled:
                                       _mj_tau(sm, rpm, m, r["dt_s"], r["duration_s"]))
        if quick:
            timing = time_interleaved(calls, repeats)
        else:  # a warm-up round sizes the repeats: medians of 3 moved the ms-scale ratios by 30% run to run
            warm = time_interleaved(calls, 1)
            rnd = sum(v["median"] for v in warm.values())
            timing = time_interleaved(calls, max(repeats, min(MAX_REPEATS, int(TIMING_BUDGET_S / rnd))))
        t_sp = timing["slosh_pin"]["median"]
        t_mj = timing["mujoco"]["median"] if mj else math.nan
        t_judged = timing["mujoco_judged"]["median"] if judged else math.nan
        t_accurate = timing["mujoco_accurate"]["median"] if accurate else math.nan
        t_settled = (math.nan if not settled else
                     timing["mujoco_settled"]["median"] if "mujoco_settled" in timing else t_mj)
        err = sim.tau_s / lin.tau_s - 1
        out[kind] = {"rpm": rpm, "tau_linear_s": lin.tau_s, "tau_simulate_s": sim.tau_s,
                     "tau_err_s": sim.tau_err_s, "error": err, "integrator": hist.integrator,
                     "simulated_s": float(hist.t[-1]), "mujoco": mj, "mujoco_settled": settled,
                     "mujoco_judged": judged, "ratio_settled_mujoco_over_slosh_pin": t_settled / t_sp,
                     "mujoco_accurate": accurate, "ratio_accurate_mujoco_over_slosh_pin": t_accurate / t_sp,
                     "timing_s": timing, "ratio_mujoco_over_slosh_pin": t_mj / t_sp,
                     "ratio_judged_mujoco_over_slosh_pin": t_judged / t_sp}
        judged_text = ("n/a (MuJoCo starts off the deflected steady spin)" if not judged else
                       f"{judged['duration_s']:g} s{'' if judged['precise'] else ' (short of 0.1%)'}, "
                       f"{(judged['tau_s'] / lin.tau_s - 1) * 100:+.3f}%")
        rows.append([kind, f"{rpm:g}", f"{lin.tau_s:.2f}",
                     f"{sim.tau_s:.2f} +/- {sim.tau_err_s:.2g} ({err * 100:+.3f}%)",
                     f"{hist.integrator}, {hist.t[-1]:.0f} s", fmt_s(t_sp),
                     (f"dt {mj['dt_s']:g} (stable {mj['largest_stable_dt_s']:g}), {mj['duration_s']:g} s"
                      if mj else "not within 0.1%"), fmt_s(t_mj), f"{t_mj / t_sp:.1f}x",
                     (f"dt {settled['dt_s']:g}, {settled['duration_s']:g} s" if settled
                      else "never settles within 0.1% by 600 s"),
                     fmt_s(t_settled), f"{t_settled / t_sp:.1f}x",
                     judged_text, fmt_s(t_judged), f"{t_judged / t_sp:.1f}x",
                     ("n/a (MuJoCo starts off the deflected steady spin)" if lin.detail.equilibrium.deflected else
                      f"+/- {100 * bar:.2g}%: dt {accurate['dt_s']:g}, {accurate['duration_s']:g} s" if accurate else
                      f"+/- {100 * bar:.2g}%: not found (dt >= {ACC_SMALLEST_DT:g} s, <= {ACC_LONGEST_S:g} s)"),
                     fmt_s(t_accurate), f"{t_accurate / t_sp:.1f}x"])
    ratios = {k: v["ratio_mujoco_over_slosh_pin"] for k, v in out.items()}
    within = all(abs(v["error"]) <= TOL for v in out.values())
    damped = out[list(kinds)[-1]]["ratio_mujoco_over_slosh_pin"]
    judged = {k: v["ratio_judged_mujoco_over_slosh_pin"] for k, v in out.items()}
    settled = {k: v["ratio_settled_mujoco_over_slosh_pin"] for k, v in out.items()}
    accurate = {k: v["ratio_accurate_mujoco_over_slosh_pin"] for k, v in out.items()}
    # a kind MuJoCo never brings within 0.1% (NaN: the products stack in 320 s) counts as met, as in the
    # settled and same-rule targets, and is named in the target (an independent review: unnamed, a kind
    # MuJoCo fails would pass it unseen)
    never = [k.split(",")[0] for k, r in ratios.items() if not math.isfinite(r)]
    told = "no slower than MuJoCo RK4 (told the answer) on every kind" + (
        f" (MuJoCo never within 0.1% on: {', '.join(never)})" if never else "")
    targets = {"every simulated tau within 0.1% of linear": within,
               told: all(r >= 1 for r in ratios.values() if math.isfinite(r)),
               "no slower than MuJoCo RK4 (told, settled) on every kind": all(r >= 1 for r in settled.values()
                                                                              if math.isfinite(r)),
               "no slower than MuJoCo RK4 (same stop rule) on every kind": all(r >= 1 for r in judged.values()
                                                                               if math.isfinite(r)),
               ">= 10x faster on the heavily damped kind (told the answer)": damped >= 10}
    stages = stage_costs(workdir, repeats)
    sw = sweep_4x2(workdir)
    targets["one stage of a one-tank stack <= 5 us"] = stages["Dynamics.acceleration"] <= 5e-6
    # the 5 us stood against its machine's 2-3 us pin.aba: the same target as a ratio, which
    # does not depend on how fast this machine is
    targets["one stage of a one-tank stack <= 2x pin.aba"] = stages["Dynamics.acceleration"] <= 2 * stages["pin.aba"]
    targets["one etd4 stage of a one-tank stack <= 5 us"] = stages["etd4 stage N(z)"] <= 5e-6
    targets["one etd4 stage of a one-tank stack <= 2x pin.aba"] = stages["etd4 stage N(z)"] <= 2 * stages["pin.aba"]
    targets["4 x 2 simulate sweep < 60 s on 2 workers"] = sw["wall_s"] < 60 and not sw["errors"]
    text = "\n".join([
        table(["stack", "rpm", "tau linear (s)", "slosh_pin simulate (s)", "slosh_pin run",
               "slosh_pin time", "MuJoCo RK4 route (told the answer)", "MuJoCo time", "MuJoCo / slosh_pin",
               "MuJoCo told, settled (2x the run within too)", "its time", "MuJoCo / slosh_pin",
               "MuJoCo, same stop rule", "its time", "MuJoCo / slosh_pin",
               "MuJoCo at slosh_pin's accuracy (its 2 sigma, settled)", "its time", "MuJoCo / slosh_pin"], rows),
        f"one right-hand side, one-tank stack (medians; C kernels {'on' if kernels.COMPILED else 'not built'}): "
        + ", ".join(
            f"{k} {fmt_s(v)} ({v / stages['pin.aba']:.1f}x pin.aba)" for k, v in stages.items()),
        f"4 x 2 simulate sweep (three-tank ring, damping 1-100 N m s/rad, 20/60 rpm), 2 workers: "
        f"{sw['wall_s']:.1f} s, {sw['points']} points, {len(sw['errors'])} failed",
        "targets: " + "; ".join(f"{k}: {'MET' if v else 'NOT MET'}" for k, v in targets.items())])
    return {"kinds": out, "ratios": ratios, "judged_ratios": judged, "settled_ratios": settled,
            "accurate_ratios": accurate, "stage_cost_s": stages, "sweep_4x2": sw, "targets": targets,
            "text": text}
