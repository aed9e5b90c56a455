"""``slosh-pin timeconst MODEL``: the nutation time constant, linear and/or by simulation."""
from __future__ import annotations

import json
import math
import sys

from ..errors import SloshModelError
from ..steady import SteadySpin
from ..timeconst import SIM_DURATION, time_constants
from .common import UNITS, add_model_options, model_from_args

#: Angles (deg) below this print as 0: rounding residue of an equilibrium search, not a deflection.
ZERO_DEG = 1e-9


def _json_number(x: float) -> float | None:
    """JSON has no inf or NaN (json.dumps would write the invalid ``Infinity``): null instead."""
    return float(x) if math.isfinite(x) else None


def register(sub) -> None:
    t = sub.add_parser("timeconst", help="nutation time constant of a model", description=UNITS)
    add_model_options(t, duration_default=f"{SIM_DURATION:g} s; used by --method simulate or both")
    t.add_argument("--method", choices=("linear", "simulate", "both"), default="linear",
                   help="linearisation about steady spin, a simulation with an exponential fit, or both")
    t.add_argument("--json", action="store_true",
                   help="one JSON object on stdout (results, the options used and the joints' parameters)")
    t.set_defaults(func=run)


def shown_deg(x: float) -> float:
    """An angle for display: 0 below ZERO_DEG."""
    return 0.0 if abs(x) < ZERO_DEG else float(x)


def run(args) -> int:
    sm = model_from_args(args)
    if not sm.slosh:
        raise SloshModelError(f"{sm.source}: no slosh body: no time constant (a rigid spinner's "
                              "nutation neither grows nor decays)")
    duration = args.duration if args.duration is not None else SIM_DURATION
    res = time_constants(sm, args.rpm, args.method, nutation_deg=args.nutation_deg, duration=duration,
                         progress=not args.json and sys.stderr.isatty())
    # both methods work about the same relative equilibrium: say so when it is not the neutral pose
    lin = next((r.detail for r in res if r.method == "linear"), None) or SteadySpin.from_rpm(sm, args.rpm).linearize()
    eq = lin.equilibrium
    deflection = ({j.name: shown_deg(d) for j, d in zip(sm.slosh, eq.deflection_deg)}
                  if eq.deflected else {})
    tilt = shown_deg(math.degrees(math.acos(min(1.0, abs(eq.axes.spin[2])))))
    if args.json:
        print(json.dumps(as_json(args, sm, res, deflection, duration), allow_nan=False))
        return 0
    for r in res:
        kind = "grows" if r.tau_s > 0 else "decays"
        print(f"{sm.name} at {args.rpm:g} rpm [{r.method}]: nutation time constant "
              f"{r.tau_s:.6g} s ({kind}), nutation frequency {r.frequency_rad_s:.6g} rad/s")
    if deflection:
        print("  about the deflected relative equilibrium the spin pulls the slosh bodies to: "
              + ", ".join(f"{n} turned {d:.4g} deg" for n, d in deflection.items())
              + f" from neutral; spin axis tilted {tilt:.3g} deg in the core frame")
    return 0


def as_json(args, sm, res, deflection: dict, duration: float) -> dict:
    """The --json object: results, every option used (--set as given) and the joints' parameters."""
    simulated = args.method in ("simulate", "both")
    options = {"method": args.method, "rpm": args.rpm, "set": list(args.set or []),
               "nutation_deg": args.nutation_deg if simulated else None,
               "duration_s": duration if simulated else None}
    joints = {j.name: {"kind": j.kind, "spring": j.spring, "stiffness": list(j.stiffness),
                       "damping": list(j.damping)}
              for j in sm.slosh}
    return {"model": sm.name, "source": sm.source, "rpm": args.rpm, "options": options,
            "slosh_joints": joints,
            "results": [{"method": r.method, "tau_s": _json_number(r.tau_s),
                         "frequency_rad_s": _json_number(r.frequency_rad_s)} for r in res],
            "deflection_deg": deflection}
