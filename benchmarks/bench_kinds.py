"""Benchmark 9 (issue 11): benchmark 7's comparison on many random stacks of each kind, not one.

Benchmark 7 times one hand-made stack per kind; a kind is a family, and on one stack MuJoCo's shortest
run can land within 0.1% by luck (its off-axis slug's 5 s angle fit is +0.09%, its 10 s one +1.3%).
Here every kind is PER_KIND random stacks (benchmarks/generated.py: 2-4 radial pendulums; products of
inertia with a deflected pendulum; oblate; off-axis slugs beside pendulums; small heavily damped bobs;
20-90 rpm), and each stack gets benchmark 7's two MuJoCo routes (bench_stacks.mujoco_route): *told the
answer*, RK4 at its largest stable step for the shortest duration (5 s, doubling) whose angle fit is
within 0.1% of the linear tau (the search not counted), and *told, settled*, whose doubled run is
within 0.1% too; and, on a stack whose steady spin is not deflected (MuJoCo's runs start from the
neutral pose, which is then steady spin), *same rule*: RK4 at the told step judged by slosh_pin's own
stop rule (bench_stacks.mujoco_self_judged: its energy fit of MuJoCo's state, two standard errors
within 0.1%, 5 s doubling; only that last run timed). Nearer like-for-like than *told*, not equal: its
step was found by aiming at the answer, and it has no second run for the finite-amplitude bias where
slosh_pin's default takes one; so its largest |tau / linear - 1| is in the table too. slosh_pin:
``sp.time_constant(sm, rpm, "simulate")`` at its defaults. Per stack the
ratio MuJoCo / slosh_pin is the median of interleaved rounds (as many as fit in TIMING_BUDGET_S, 3 to
MAX_ROUNDS); per kind the table gives the smallest and the median ratio, and how many stacks MuJoCo
never brings within 0.1% (by MJ_LONGEST_S, at steps down to MJ_SMALLEST_DT). A stack with no nutation time
constant (intermediate-axis spin, a slosh mode unstable) is counted and left out.
"""
from __future__ import annotations

import math
import statistics
import time

import slosh_pin as sp
from slosh_pin.crosscheck import mjcf

import bench_stacks as bs
import generated
from common import fmt_s, in_directory, load, table, time_interleaved

PER_KIND = 6
#: MuJoCo's search stops at these (a stack it does not bring within 0.1% there counts as "never"; the
#: slosh_pin runs here take 5-60 s of simulation)
MJ_LONGEST_S = 160.0
MJ_SMALLEST_DT = 0.001
TIMING_BUDGET_S = 2.0
MAX_ROUNDS = 9


def compare(workdir, kind: str, index: int, rounds_budget: float = TIMING_BUDGET_S) -> dict:
    """One stack: linear and default simulated tau, MuJoCo's two routes, their times side by side."""
    text, rpm = generated.draw(kind, index)
    sm = load(workdir, f"{kind}{index}", text)
    out = {"kind": kind, "index": index, "rpm": rpm}
    try:
        lin = sp.time_constant(sm, rpm, "linear")
    except sp.SloshModelError as e:
        return dict(out, refused=str(e).split(": ", 1)[-1][:160])
    sim = sp.time_constant(sm, rpm, "simulate")
    m = mjcf.compile_model(sm)
    budget = {"longest": MJ_LONGEST_S, "smallest_dt": MJ_SMALLEST_DT}
    told = bs.mujoco_route(sm, rpm, m, lin.tau_s, bs.MJ_FIRST_S, **budget)
    settled = bs.mujoco_route(sm, rpm, m, lin.tau_s, bs.MJ_FIRST_S, converged=True, **budget)
    calls = {"slosh_pin": lambda: sp.time_constant(sm, rpm, "simulate")}
    if told:
        calls["told"] = lambda: bs._mj_tau(sm, rpm, m, told["dt_s"], told["duration_s"])
    if settled and settled != told:
        calls["settled"] = lambda: bs._mj_tau(sm, rpm, m, settled["dt_s"], settled["duration_s"])
    judged = None
    if told and not lin.detail.equilibrium.deflected:
        try:
            judged = bs.mujoco_self_judged(sm, rpm, m, told["dt_s"], lin.detail.slowest_decay)
        except sp.SloshModelError as e:  # MuJoCo's state unfit for the energy fit: no same-rule time
            judged = {"precise": False, "error": str(e)[:160]}
        call = judged.pop("call", None)
        if judged["precise"]:
            calls["same_rule"] = call
            judged["error_vs_linear"] = judged["tau_s"] / lin.tau_s - 1
    warm = time_interleaved(calls, 1)
    rounds = max(3, min(MAX_ROUNDS, int(rounds_budget / sum(v["median"] for v in warm.values()))))
    timing = time_interleaved(calls, rounds)
    ours = timing["slosh_pin"]["median"]
    t_told = timing["told"]["median"] if told else math.nan
    t_settled = (math.nan if not settled else timing["settled"]["median"] if "settled" in timing else t_told)
    t_rule = timing["same_rule"]["median"] if "same_rule" in timing else math.nan
    return dict(out, tau_linear_s=lin.tau_s, tau_simulate_s=sim.tau_s, tau_err_s=sim.tau_err_s,
                error=sim.tau_s / lin.tau_s - 1, within_2_sigma=abs(sim.tau_s - lin.tau_s) <= 2 * sim.tau_err_s,
                simulated_s=float(sim.detail[1].t[-1]), slosh_pin_s=ours, mujoco_told=told,
                mujoco_settled=settled, mujoco_told_s=t_told, mujoco_settled_s=t_settled,
                ratio_told=t_told / ours, ratio_settled=t_settled / ours, mujoco_same_rule=judged,
                mujoco_same_rule_s=t_rule, ratio_same_rule=t_rule / ours, rounds=rounds)


def _summary(rows: list[dict]) -> dict:
    ran = [r for r in rows if "refused" not in r]
    told = sorted(r["ratio_told"] for r in ran if math.isfinite(r["ratio_told"]))
    settled = sorted(r["ratio_settled"] for r in ran if math.isfinite(r["ratio_settled"]))
    rule = sorted(r["ratio_same_rule"] for r in ran if math.isfinite(r["ratio_same_rule"]))
    judged = [r["mujoco_same_rule"] for r in ran if r.get("mujoco_same_rule")]
    return {"stacks": len(rows), "refused": len(rows) - len(ran), "compared": len(told),
            "mujoco_never": sum(1 for r in ran if not math.isfinite(r["ratio_told"])),
            "told_min": told[0] if told else math.nan,
            "told_median": statistics.median(told) if told else math.nan,
            "told_below_1": sum(1 for x in told if x < 1),
            "settled_min": settled[0] if settled else math.nan,
            "settled_median": statistics.median(settled) if settled else math.nan,
            "same_rule_compared": len(rule), "same_rule_min": rule[0] if rule else math.nan,
            "same_rule_median": statistics.median(rule) if rule else math.nan,
            "same_rule_not_precise": sum(1 for j in judged if not j["precise"]),
            "same_rule_largest_error": max((abs(j["error_vs_linear"]) for j in judged if j["precise"]),
                                           default=math.nan),
            "slosh_pin_median_s": statistics.median(r["slosh_pin_s"] for r in ran) if ran else math.nan,
            "largest_error": max((abs(r["error"]) for r in ran), default=math.nan),
            "within_2_sigma": sum(1 for r in ran if r["within_2_sigma"])}


def run(workdir, quick: bool) -> dict:
    """The table; from inside ``workdir``, where MuJoCo writes its MUJOCO_LOG.TXT when the stable-step
    search probes an unstable step (as benchmark 7)."""
    with in_directory(workdir):
        return _run(workdir, quick)


def _run(workdir, quick: bool) -> dict:
    kinds = ("slug",) if quick else generated.KINDS
    per = 1 if quick else PER_KIND
    t0 = time.perf_counter()
    rows = [compare(workdir, kind, i, 0.0 if quick else TIMING_BUDGET_S) for kind in kinds for i in range(per)]
    summary = {k: _summary([r for r in rows if r["kind"] == k]) for k in kinds}

    def ratio(s, key):
        return "-" if not math.isfinite(s[key]) else f"{s[key]:.2f}x"
    lines = [[k, f"{s['stacks']} ({s['refused']} no tau)", fmt_s(s["slosh_pin_median_s"]),
              ratio(s, "told_min"), ratio(s, "told_median"), f"{s['told_below_1']}", f"{s['mujoco_never']}",
              ratio(s, "settled_min"), ratio(s, "settled_median"),
              f"{ratio(s, 'same_rule_min')}, {ratio(s, 'same_rule_median')} ({s['same_rule_compared']}; "
              f"{s['same_rule_not_precise']})", f"{s['same_rule_largest_error']:.1e}",
              f"{s['largest_error']:.1e}", f"{s['within_2_sigma']}/{s['stacks'] - s['refused']}"]
             for k, s in summary.items()]
    slower = sum(s["told_below_1"] for s in summary.values())
    compared = sum(s["compared"] for s in summary.values())
    targets = {"no slower than MuJoCo RK4 (told the answer) on the median stack of every kind":
               all(not (s["told_median"] < 1) for s in summary.values()),
               "no slower than MuJoCo RK4 (told the answer) on every stack compared": slower == 0,
               "no slower than MuJoCo RK4 (told, settled) on every stack compared":
               all(not (s["settled_min"] < 1) for s in summary.values()),
               "no slower than MuJoCo RK4 (same rule) on every stack compared":
               all(not (s["same_rule_min"] < 1) for s in summary.values())}
    text = "\n".join([
        table(["kind", "stacks", "slosh_pin (median)", "MuJoCo told / slosh_pin: smallest", "median",
               "stacks below 1x", "MuJoCo never within 0.1%", "told, settled: smallest", "median",
               "same rule: smallest, median (stacks; not within 0.1% by 600 s)", "its largest |tau / linear - 1|",
               "largest |sim / linear - 1|", "within 2 sigma"], lines),
        f"{compared} stacks compared, {slower} where MuJoCo told the answer was faster; "
        f"{time.perf_counter() - t0:.0f} s",
        "targets: " + "; ".join(f"{k}: {'MET' if v else 'NOT MET'}" for k, v in targets.items())])
    return {"rows": rows, "summary": summary, "targets": targets, "text": text}
