"""``slosh-pin timeconst MODEL``: the nutation time constant, linear and/or by simulation."""
from __future__ import annotations

import json
import math
import sys

from ..steady import SteadySpin
from ..timeconst import SIM_DURATION, time_constants
from .common import UNITS, add_model_options, model_from_args


def register(sub) -> None:
    t = sub.add_parser("timeconst", help="nutation time constant of a model", description=UNITS)
    add_model_options(t)
    t.add_argument("--method", choices=("linear", "simulate", "both"), default="linear")
    t.add_argument("--json", action="store_true", help="one JSON object on stdout")
    t.set_defaults(func=run)


def run(args) -> int:
    sm = model_from_args(args)
    opts = {"nutation_deg": args.nutation_deg,
            "duration": args.duration if args.duration is not None else SIM_DURATION,
            "progress": not args.json and sys.stderr.isatty()}
    res = time_constants(sm, args.rpm, args.method, **opts)
    # both methods work about the same relative equilibrium: say so when it is not the neutral pose
    lin = next((r.detail for r in res if r.method == "linear"), None) or SteadySpin.from_rpm(sm, args.rpm).linearize()
    eq = lin.equilibrium
    deflection = {j.name: float(d) for j, d in zip(sm.slosh, eq.deflection_deg)} if eq.deflected else {}
    if args.json:
        print(json.dumps({"model": sm.name, "source": sm.source, "rpm": args.rpm,
                          "results": [{"method": r.method, "tau_s": r.tau_s,
                                       "frequency_rad_s": r.frequency_rad_s} for r in res],
                          "deflection_deg": deflection}))
    else:
        for r in res:
            kind = "grows" if r.tau_s > 0 else "decays"
            print(f"{sm.name} at {args.rpm:g} rpm [{r.method}]: nutation time constant "
                  f"{r.tau_s:.6g} s ({kind}), nutation frequency {r.frequency_rad_s:.6g} rad/s")
        if deflection:
            print("  about the deflected relative equilibrium the spin pulls the slosh bodies to: "
                  + ", ".join(f"{n} turned {d:.4g} deg" for n, d in deflection.items())
                  + f" from neutral; spin axis tilted {math.degrees(math.acos(min(1.0, abs(eq.axes.spin[2])))):.3g} deg "
                  "in the core frame")
    return 0
