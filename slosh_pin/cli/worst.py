"""``slosh-pin worst MODEL --over NAME=LO:HI[:log] [--over ...]``: the fastest nutation growth in a box."""
from __future__ import annotations

import json

from ..errors import integer
from ..params import SYNTAX, parse_assignment
from ..studies import worst_case
from ..timeconst import SIM_DURATION
from .common import UNITS, UsageError, add_fit_options, add_model_options, load_base, parse_set
from .sweep import sigterm_as_interrupt, sim_options


def register(sub) -> None:
    w = sub.add_parser(
        "worst", help="worst case (smallest positive tau) over a box of parameters",
        description=UNITS + " Search the box for the fastest nutation growth: a quasi-random seed, then bounded "
        f"local refinement. NAME: {SYNTAX}. --json prints tau_s, params, rpm, evaluations and on_bound (the "
        "names whose worst value lies on its bound: widen the box).")
    add_model_options(w, duration_default=f"{SIM_DURATION:g} s; used by --method simulate")
    w.add_argument("--over", action="append", required=True, metavar="NAME=LO:HI[:log]",
                   help="a searched range; repeatable")
    add_fit_options(w)
    w.add_argument("--method", choices=("linear", "simulate"), default="linear",
                   help="linearisation about steady spin, or a simulation and fit per evaluation")
    w.add_argument("--seed", type=integer, default=0, help="seed of the quasi-random start")
    w.add_argument("--json", action="store_true", help="one JSON object on stdout")
    w.set_defaults(func=run)


def over_specs(items: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        name, spec = parse_assignment(item, "--over")
        if name in out:
            raise UsageError(f"--over {name}: given twice")
        out[name] = spec
    return out


def run(args) -> int:
    sm = load_base(args)
    over = over_specs(args.over)
    with sigterm_as_interrupt():
        w = worst_case(sm, over, rpm=args.rpm, method=args.method, fixed=parse_set(args.set), seed=args.seed,
                       **sim_options(args))
    if args.json:
        print(json.dumps(w.as_json()))
        return 0
    where = ", ".join(f"{n} = {v:.6g}" for n, v in w.params.items())
    kind = "grows" if w.tau_s > 0 else "decays everywhere in the box; slowest decay"
    print(f"{sm.name} worst case [{args.method}]: nutation time constant {w.tau_s:.6g} s ({kind}) at {where}, "
          f"{w.rpm:g} rpm ({w.evaluations} evaluations)")
    if w.on_bound:
        print(f"  on its bound: {', '.join(w.on_bound)} (the worst case may lie outside the box)")
    return 0
