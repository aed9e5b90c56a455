"""``slosh-pin sweep MODEL --vary NAME --values SPEC``: the time constant over one or two parameters."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from .. import files
from ..sweep import minimum, parse_values, sweep, write_csv
from ..timeconst import SIM_DURATION
from .common import UNITS, UsageError, add_model_options, load_base, number


def register(sub) -> None:
    w = sub.add_parser("sweep", help="time constant over one or two parameters (CSV + plot)",
                       description="Sweep rpm or JOINT.PARAM[.AXES] (PARAM stiffness or damping, AXES "
                       "from xyz, e.g. tank_pivot.stiffness.xy). SPEC: comma list or START:STOP:N[:log]. "
                       + UNITS)
    add_model_options(w, duration_default=f"{SIM_DURATION:g} s; used by --method simulate")
    w.add_argument("--vary", action="append", required=True, metavar="NAME",
                   help="rpm or JOINT.PARAM[.AXES]; twice for a grid")
    w.add_argument("--values", action="append", required=True, metavar="SPEC",
                   help="values for the matching --vary: 1,2,5 or START:STOP:N[:log]")
    w.add_argument("--method", choices=("linear", "simulate"), default="linear",
                   help="linearisation, or a simulation with an exponential fit at every point")
    w.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    w.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run on a Dask cluster, e.g. tcp://HOST:8786 (pip install 'slosh_pin[distributed]')")
    w.add_argument("--out", default="out/sweep", help="output folder (default out/sweep)")
    w.set_defaults(func=run)


def fixed_params(items: list[str] | None) -> dict[str, float]:
    """--set for a sweep: ``J.P=V`` or ``J.P=X,Y,Z`` -> ``{"J.P": V}`` or ``{"J.P.x": X, ...}``."""
    fixed = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or "." not in key:
            raise UsageError(f"--set {item!r}: expected JOINT.PARAM=VALUE")
        vals = value.split(",")
        if len(vals) == 3:
            for axis, v in zip("xyz", vals):
                fixed[f"{key}.{axis}"] = number(v, f"--set {item!r}")
        elif len(vals) == 1:
            fixed[key] = number(value, f"--set {item!r}")
        else:
            raise UsageError(f"--set {item!r}: give one value or x,y,z")
    return fixed


def run(args) -> int:
    sm = load_base(args)
    fixed = fixed_params(args.set)
    if len(args.vary) != len(args.values):
        raise UsageError("give one --values SPEC for each --vary NAME")
    if len(args.vary) > 2:
        raise UsageError("--vary: at most two names (a grid)")
    vary = {n: parse_values(v) for n, v in zip(args.vary, args.values)}
    opts = {"duration": args.duration} if args.duration is not None and args.method == "simulate" else {}
    out = Path(args.out)
    stem = "sweep_" + "_".join(n.replace(".", "-") for n in vary)
    csv_path, png_path = out / f"{stem}.csv", out / f"{stem}.png"
    if out.is_dir():  # refuse a planted link or special file now, not after the sweep has run
        files.check_target(csv_path, "--out")
        files.check_target(png_path, "--out")
    rows = sweep(sm, vary, rpm=args.rpm, method=args.method, fixed=fixed, workers=args.workers,
                 dask=args.dask, progress=sys.stderr.isatty(), **opts)
    files.make_folder(out, "--out")
    # both through files.Batch: fresh unpredictable names beside the targets, renamed in together at
    # the end; an interrupted or failed run leaves no half-written CSV or PNG, a planted link is not
    # followed, and a target that is a symlink or not a regular file is refused
    with files.Batch("--out") as batch:
        write_csv(rows, batch.open(csv_path, newline=""))
        plot_sweep(rows, list(vary), args, batch.open(png_path, "wb"), sm.name)
    failed = [r for r in rows if r["error"]]
    best = minimum(rows)
    print(f"wrote {csv_path} and {png_path} ({len(rows)} points, {len(failed)} failed)")
    if best is not None:
        where = ", ".join(f"{n} = {best[n]:.6g}" for n in vary)
        print(f"minimum tau = {best['tau_s']:.6g} s at {where} [{args.method}]")
    return 0


def plot_sweep(rows, names, args, path, model_name) -> None:
    import matplotlib  # heavy (~0.3 s): only a sweep that plots pays for it
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    log = [str(v).endswith(":log") for v in args.values]
    if len(names) == 1:
        x = np.array([r[names[0]] for r in rows])
        y = np.array([r["tau_s"] for r in rows])
        ax.plot(x, y, "o-" if len(x) < 30 else "-")
        if log[0]:
            ax.set_xscale("log")
        ax.set(xlabel=names[0], ylabel="nutation time constant, s")
    else:
        xs = sorted({r[names[0]] for r in rows})
        ys = sorted({r[names[1]] for r in rows})
        z = np.full((len(ys), len(xs)), np.nan)
        for r in rows:
            z[ys.index(r[names[1]]), xs.index(r[names[0]])] = r["tau_s"]
        m = ax.pcolormesh(xs, ys, z, shading="nearest")
        if len(xs) > 1 and len(ys) > 1:
            ax.contour(xs, ys, z, colors="k", linewidths=0.6)
        fig.colorbar(m, ax=ax, label="nutation time constant, s")
        if log[0]:
            ax.set_xscale("log")
        if log[1]:
            ax.set_yscale("log")
        ax.set(xlabel=names[0], ylabel=names[1])
    ax.set_title(f"{model_name}: {args.method}, {args.rpm:g} rpm")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)
