"""``slosh-pin sweep MODEL --vary NAME=SPEC [--vary ...]``: the time constant over a grid of any number of
names, or over ``--samples N`` quasi-random points (Monte Carlo); CSV, plot and summary in ``--out``."""
from __future__ import annotations

import os
import re
import signal
import sys
from contextlib import contextmanager

from .. import files
from ..errors import integer, number
from ..params import SYNTAX, parse_assignment
from ..studies import minimum, percentiles, sample, sweep
from ..studies.executors import MAX_POINTS
from ..studies.output import check_outputs, csv_text, make_folder, summary_text
from ..studies.plots import grid, histogram, line, scatter
from ..timeconst import SIM_DURATION
from .common import UNITS, UsageError, add_fit_options, add_model_options, fit_options, load_base, parse_set

#: timeconst/simulate options a sweep forwards to every point when the command line has them.


def register(sub) -> None:
    w = sub.add_parser(
        "sweep", help="time constant over a grid or a Monte Carlo sample of parameters (CSV + plots)",
        description=UNITS + f" Vary {SYNTAX}. Grid: --vary NAME=SPEC, SPEC a comma list or START:STOP:N[:log]; "
        "repeat --vary for the product grid (the older --vary NAME --values SPEC pairs work too). Monte Carlo: "
        "--samples N with --vary NAME=DIST, DIST LO:HI, LO:HI:log or normal:MEAN:SD[:LO:HI].")
    add_model_options(w, duration_default=f"{SIM_DURATION:g} s; used by --method simulate")
    w.add_argument("--vary", action="append", required=True, metavar="NAME[=SPEC]",
                   help="a name and its values (grid) or distribution (--samples); repeatable")
    w.add_argument("--values", action="append", default=None, metavar="SPEC",
                   help="values for a --vary given without =SPEC, in order")
    w.add_argument("--samples", type=integer, default=None, metavar="N", help="Monte Carlo: N quasi-random points")
    w.add_argument("--sampler", choices=("sobol", "lhs"), default="sobol", help="quasi-random sequence")
    w.add_argument("--seed", type=integer, default=0, help="seed of the sample (same seed, same points)")
    add_fit_options(w)
    w.add_argument("--method", choices=("linear", "simulate"), default="linear",
                   help="linearisation about steady spin (fast path) or a simulation and fit per point")
    w.add_argument("--workers", type=integer, default=None, help="local processes (default: all cores; never more)")
    w.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="a Dask scheduler YOU TRUST (Dask's protocol is pickle: a scheduler can run code "
                        "here), e.g. tcp://HOST:8786 (pip install 'slosh_pin[distributed]')")
    w.add_argument("--point-timeout", type=number, default=None, metavar="S",
                   help="mark a point still running after S seconds as timed out and go on")
    w.add_argument("--max-points", type=integer, default=MAX_POINTS, help=f"refuse more points (default {MAX_POINTS:,})")
    w.add_argument("--out", default="out/sweep", help="output folder (default out/sweep)")
    w.set_defaults(func=run)


def vary_specs(vary: list[str], values: list[str]) -> dict[str, str]:
    """--vary NAME=SPEC, or NAME paired in order with --values; a name given twice is an error."""
    out: dict[str, str] = {}
    queue = list(values or [])
    for item in vary:
        if "=" in item:
            name, spec = parse_assignment(item, "--vary")
        elif queue:
            name, spec = item.strip(), queue.pop(0)
        else:
            raise UsageError(f"--vary {item!r}: give NAME=SPEC (or one --values SPEC for it)")
        if name in out:
            raise UsageError(f"--vary {name}: given twice (each name once; the grid is their product)")
        out[name] = spec
    if queue:
        raise UsageError(f"--values {queue[0]!r}: no --vary NAME left for it")
    return out


def stem_of(names, samples) -> str:
    """File stem: ``sweep_rpm_tank_pivot-damping``; a glob's ``*`` / ``?`` spelt ``ALL`` / ``ANY``."""
    safe = [re.sub(r"[^A-Za-z0-9_-]", "-", n.replace("*", "ALL").replace("?", "ANY")) for n in names]
    return ("montecarlo_" if samples else "sweep_") + "_".join(safe)


def sim_options(args) -> dict:
    """The simulation's options from the command line; refused with --method linear (no run)."""
    return fit_options(args, args.method == "simulate", "", "--method simulate")


@contextmanager
def sigterm_as_interrupt():
    """SIGTERM handled like Ctrl+C: the workers are stopped and nothing is written."""
    def handler(signum, frame):
        raise KeyboardInterrupt
    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def workers_of(args) -> int | None:
    cores = os.cpu_count() or 1
    if args.workers is not None and args.workers > cores:
        print(f"note: --workers {args.workers} capped at the {cores} cores of this machine", file=sys.stderr)
        return cores
    return args.workers


def run(args) -> int:
    sm = load_base(args)
    specs = vary_specs(args.vary, args.values)
    fixed = parse_set(args.set)
    paths = check_outputs(args.out, stem_of(specs, args.samples),
                          (".csv", ".png", ".json") + ((".hist.png",) if args.samples else ()))
    common = dict(rpm=args.rpm, method=args.method, fixed=fixed, workers=workers_of(args), dask=args.dask,
                  progress=sys.stderr.isatty(), point_timeout=args.point_timeout, max_points=args.max_points,
                  **sim_options(args))
    with sigterm_as_interrupt():
        if args.samples is not None:
            rows = sample(sm, specs, args.samples, seed=args.seed, sampler=args.sampler, **common)
        else:
            rows = sweep(sm, specs, **common)
    write(rows, list(specs), paths, args, sm.name)
    report(rows, list(specs), paths, args)
    return 0


def write(rows, names, paths, args, model) -> None:
    """CSV, plot(s) and the summary, together (all or none)."""
    log = [str(spec).endswith(":log") for spec in vary_specs(args.vary, args.values).values()]
    if args.samples:
        png = scatter(rows, names, log, model, args.method)
    else:
        png = (line if len(names) == 1 else grid)(rows, names, log, model, args.method)
    best = minimum(rows)
    info = {"model": model, "method": args.method, "points": len(rows),
            "failed": sum(1 for r in rows if r["error"]), "minimum": best,
            "percentiles_tau_s": {f"P{q:g}": v for q, v in percentiles(rows).items()} if args.samples else None}
    make_folder(paths[".csv"].parent)
    with files.Batch("--out") as batch:
        batch.open(paths[".csv"], newline="").write(csv_text(rows))
        batch.open(paths[".png"], "wb").write(png)
        if args.samples:
            batch.open(paths[".hist.png"], "wb").write(histogram(rows, percentiles(rows), model, args.method, names))
        batch.open(paths[".json"]).write(summary_text(paths, info))


def report(rows, names, paths, args) -> None:
    failed = sum(1 for r in rows if r["error"])
    print(f"wrote {', '.join(str(p) for p in paths.values())} ({len(rows)} points, {failed} failed)")
    best = minimum(rows)
    if best is not None:
        where = ", ".join(f"{n} = {best[n]:.6g}" for n in names)
        defl = f"; the slosh bodies there deflected {best['deflection_deg']:.3g} deg" if best["deflection_deg"] > 0 else ""
        print(f"minimum tau = {best['tau_s']:.6g} s at {where} [{args.method}]{defl}")
    if args.samples:
        print("tau percentiles: " + ", ".join(f"P{q:g} = {v:.6g} s" for q, v in percentiles(rows).items()))
