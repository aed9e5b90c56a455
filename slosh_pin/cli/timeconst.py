"""``slosh-pin timeconst MODEL``: the nutation time constant, linear and/or by simulation."""
from __future__ import annotations

import json
import math
import sys

from ..errors import SloshModelError
from ..sensitivity import EXACT, sensitivities
from ..steady import SteadySpin
from ..timeconst import PRECISION, SIM_DURATION, START, no_growth, time_constants
from .common import UNITS, UsageError, add_fit_options, add_model_options, fit_options, model_from_args

#: Angles (deg) below this print as 0: rounding residue of an equilibrium search, not a deflection.
ZERO_DEG = 1e-9


def _json_number(x: float) -> float | None:
    """JSON has no inf or NaN (json.dumps would write the invalid ``Infinity``): null instead."""
    return float(x) if math.isfinite(x) else None


def register(sub) -> None:
    t = sub.add_parser("timeconst", help="nutation time constant of a model", description=UNITS)
    add_model_options(t, duration_default=f"run until two standard errors of the fit's 1/tau are within "
                                          f"--precision of it, at most {SIM_DURATION:g} s; used by --method "
                                          "simulate or both")
    t.add_argument("--method", choices=("linear", "simulate", "both"), default="linear",
                   help="linearisation about steady spin, a simulation with an exponential fit, or both")
    add_fit_options(t)
    t.add_argument("--quiet", action="store_true",
                   help="no progress output on stderr (by default a long simulation reports progress: a "
                        "bar on a terminal, a line every few seconds otherwise)")
    t.add_argument("--json", action="store_true",
                   help="one JSON object on stdout (results, the options used and the joints' parameters)")
    t.add_argument("--sensitivities", action="store_true",
                   help="also d tau/d p of every slosh joint's stiffness and damping (all axes together) and "
                        "of rpm, s per unit, from the linearisation (JSON: results[0]['sensitivities'])")
    t.set_defaults(func=run)


def shown_deg(x: float) -> float:
    """An angle for display: 0 below ZERO_DEG."""
    return 0.0 if abs(x) < ZERO_DEG else float(x)


def _simulate_options(args) -> dict:
    """The simulation's options from the command line; those given with --method linear are refused."""
    opts = fit_options(args, args.method != "linear", "timeconst: ", "--method simulate or both")
    if args.method != "linear":
        opts["progress"] = not (args.quiet or args.json)
    return opts


def disagreement(res) -> str:
    """A warning when linear and simulate differ by more than twice their combined standard error."""
    by = {r.method: r for r in res}
    if len(by) < 2:
        return ""
    lin, sim = by["linear"], by["simulate"]
    if not math.isfinite(sim.tau_err_s):
        return (f"warning: simulate {sim.tau_s:.6g} s against linear {lin.tau_s:.6g} s "
                f"({(sim.tau_s / lin.tau_s - 1) * 100:+.3g}%): the run is too short for the fit to estimate "
                "its own uncertainty; run longer")
    if not sim.disagrees_with(lin):
        return ""
    return (f"warning: the methods disagree: simulate {sim.tau_s:.6g} +/- {sim.tau_err_s:.2g} s against linear "
            f"{lin.tau_s:.6g} s ({(sim.tau_s / lin.tau_s - 1) * 100:+.3g}%, more than twice their combined "
            "standard error): a short or large-amplitude run, or a stack far from small-angle motion")


def run(args) -> int:
    sm = model_from_args(args)
    if not sm.slosh:
        raise SloshModelError(f"{sm.source}: no slosh body: no time constant (a rigid spinner's "
                              "nutation neither grows nor decays)")
    opts = _simulate_options(args)
    res = time_constants(sm, args.rpm, args.method, **opts)
    # both methods work about the same relative equilibrium: say so when it is not the neutral pose
    lin = next((r.detail for r in res if r.method == "linear"), None) or SteadySpin.from_rpm(sm, args.rpm).linearize()
    eq = lin.equilibrium
    deflection = ({j.name: shown_deg(d) for j, d in zip(sm.slosh, eq.deflection_deg)}
                  if eq.deflected else {})
    tilt = shown_deg(math.degrees(math.acos(min(1.0, abs(eq.axes.spin[2])))))
    warning = "; ".join(filter(None, [disagreement(res)] + [f"warning: {r.method}: {r.warning}"
                                                            for r in res if r.warning]))
    if warning:
        print(warning, file=sys.stderr)
    sens = sensitivities(sm, args.rpm) if args.sensitivities else None
    if args.json:
        out = as_json(args, sm, res, deflection, warning)
        if sens is not None:
            out["results"][0]["sensitivities"] = sens.values
        print(json.dumps(out, allow_nan=False))
        return 0
    for r in res:
        kind = ("neither grows nor decays: 1/tau is zero within its rounding bound" if no_growth(r)
                else "grows" if r.tau_s > 0 else "decays")
        err = f" +/- {r.tau_err_s:.2g}" if r.method == "simulate" else ""
        print(f"{sm.name} at {args.rpm:g} rpm [{r.method}]: nutation time constant "
              f"tau = {r.tau_s:.6g}{err} s ({kind}), nutation frequency {r.frequency_rad_s:.6g} rad/s")
        if r.method == "simulate":
            fit, hist = r.detail
            measure = "energy nutation" if fit.observable == "energy" else "nutation angle"
            print(f"  simulated {hist.t[-1]:.4g} s ({hist.integrator}) from {hist.nutation_deg[0]:.3g} deg, "
                  f"fitted over [{fit.t_start:.4g}, {fit.t_end:.4g}] s; log({measure}) ripple "
                  f"{fit.ripple:.2g} peak to peak")
            if r.amplitude is not None:
                a = r.amplitude
                print(f"  the slosh bodies swing {a.slosh_gain:.3g} times the nutation angle: tau extrapolated to "
                      f"zero amplitude from runs from {a.nutation_deg[0]:.3g} and {a.nutation_deg[1]:.3g} deg "
                      f"(tau {a.tau_s[0]:.6g} and {a.tau_s[1]:.6g} s; bias at the first {100 * a.bias:+.2g}% "
                      "of 1/tau)")
    if deflection:
        print("  about the deflected relative equilibrium the spin pulls the slosh bodies to: "
              + ", ".join(f"{n} turned {d:.4g} deg" for n, d in deflection.items())
              + f" from neutral; spin axis tilted {tilt:.3g} deg in the core frame")
    if sens is not None:
        print_sensitivities(sens)
    return 0


def print_sensitivities(sens) -> None:
    units = {"stiffness": "s per N m/rad", "damping": "s per N m s/rad", "rpm": "s per rpm"}
    print("  sensitivities d tau / d p (of the linearisation):")
    for name, value in sens.values.items():
        how = "" if sens.methods[name] == EXACT else " (central difference)"
        print(f"    {name:32s} {value: .6g} {units[name.split('.')[-1]]}{how}")


def _extrapolation(r) -> dict:
    """{"amplitude_extrapolation": ...} of a simulated time constant taken from two runs
    (:mod:`slosh_pin.amplitude`), else {}."""
    a = getattr(r, "amplitude", None)
    if a is None:
        return {}
    return {"amplitude_extrapolation": {
        "slosh_gain": _json_number(a.slosh_gain), "nutation_deg": [_json_number(x) for x in a.nutation_deg],
        "tau_s": [_json_number(x) for x in a.tau_s], "tau_err_s": [_json_number(x) for x in a.tau_err_s],
        "simulated_s": [_json_number(x) for x in a.simulated_s],
        "coefficient_per_rad2": _json_number(a.coefficient), "bias": _json_number(a.bias),
        "next_order_per_s": _json_number(a.residual)}}


def as_json(args, sm, res, deflection: dict, warning: str = "") -> dict:
    """The --json object: results, every option used (--set as given) and the joints' parameters."""
    simulated = args.method in ("simulate", "both")
    sim = next((r for r in res if r.method == "simulate"), None)
    options = {"method": args.method, "rpm": args.rpm, "set": list(args.set or []),
               "nutation_deg": args.nutation_deg if simulated else None,
               "duration_s": args.duration if simulated else None}
    if sim is not None:  # what the simulation ran with, and for how long
        fit, hist = sim.detail
        options.update({"precision": (args.precision or PRECISION) if args.duration is None else None,
                        "rtol": sim.rtol if math.isfinite(sim.rtol) else None,
                        "start": hist.start or args.start or START,
                        "simulated_s": float(hist.t[-1]), "integrator": hist.integrator,
                        "fitted": fit.observable, "fit_window_s": [fit.t_start, fit.t_end]})
        if hist.start and hist.start != (args.start or START):  # a mode start that fell back to the rate
            options["start_requested"] = args.start or START
    joints = {j.name: {"kind": j.kind, "spring": j.spring, "stiffness": list(j.stiffness),
                       "damping": list(j.damping)}
              for j in sm.slosh}
    return {"model": sm.name, "source": sm.source, "rpm": args.rpm, "options": options,
            "slosh_joints": joints,
            "results": [dict({"method": r.method, "tau_s": _json_number(r.tau_s),
                              "tau_err_s": _json_number(r.tau_err_s),
                              "frequency_rad_s": _json_number(r.frequency_rad_s)}, **_extrapolation(r))
                        for r in res],
            "warning": warning,
            "deflection_deg": deflection}
