"""The ``slosh-pin`` command line: thin wrappers over the Python API.

Exit codes: 0 success; 2 bad input (one-line message on stderr, no traceback).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

from .errors import SloshModelError

UNITS = ("Units: SI (kg, m, s, rad, N m); spin rate in rpm; stiffness N m/rad, damping N m s/rad; "
         "time constants in s (negative = nutation decays); frequencies in rad/s (body frame).")


class UsageError(SloshModelError):
    """Bad command-line input."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: exit 2 with one line, as for every bad input
        raise UsageError(f"{self.prog}: {message}")


def parse_set(items: list[str] | None) -> dict[str, dict]:
    """``["tank_pivot.damping=10", "j.stiffness=1,2,3"]`` -> ``{"tank_pivot": {"damping": "10"}, ...}``."""
    out: dict[str, dict] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        joint, dot, param = key.partition(".")
        if not sep or not dot or not joint or not param or not value:
            raise UsageError(f"--set {item!r}: expected JOINT.PARAM=VALUE (PARAM: stiffness or damping)")
        if param not in ("stiffness", "damping"):
            raise UsageError(f"--set {item!r}: unknown parameter {param!r} (use stiffness or damping)")
        out.setdefault(joint, {})[param] = value
    return out


def add_model_options(p: argparse.ArgumentParser, simulate: bool = True) -> None:
    """MODEL, --rpm, --set and (for simulations) --nutation-deg, --duration."""
    p.add_argument("model", metavar="MODEL", help="URDF path or bundled model name (e.g. triana_pendulum)")
    p.add_argument("--rpm", type=float, default=60.0, help="spin rate, rpm (default 60)")
    p.add_argument("--set", action="append", metavar="JOINT.PARAM=VALUE",
                   help="override a slosh joint's stiffness (N m/rad) or damping (N m s/rad): one value "
                        "or x,y,z; repeatable")
    if simulate:
        p.add_argument("--nutation-deg", type=float, default=1.0, help="initial nutation angle, degrees")
        p.add_argument("--duration", type=float, default=None, help="simulated time, s")


def model_from_args(args):
    """Load MODEL and apply --set."""
    from . import load
    sm = load(args.model)
    overrides = parse_set(args.set)
    return sm.with_joint_params(overrides) if overrides else sm


def _timeconst(args) -> int:
    from .timeconst import SIM_DURATION, time_constants
    sm = model_from_args(args)
    opts = {"nutation_deg": args.nutation_deg,
            "duration": args.duration if args.duration is not None else SIM_DURATION,
            "progress": not args.json and sys.stderr.isatty()}
    from .linear import linearize
    from .spin import check_rpm
    res = time_constants(sm, args.rpm, args.method, **opts)
    # both methods work about the same relative equilibrium: say so when it is not the neutral pose
    lin = next((r.detail for r in res if r.method == "linear"), None) or linearize(sm, check_rpm(args.rpm))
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


def _sweep(args) -> int:
    from pathlib import Path

    from .sweep import minimum, parse_values, sweep, write_csv
    sm = load_base(args)
    fixed = {}
    for item in args.set or []:
        key, sep, value = item.partition("=")
        if not sep or "." not in key:
            raise UsageError(f"--set {item!r}: expected JOINT.PARAM=VALUE")
        vals = value.split(",")
        if len(vals) == 3:
            for axis, v in zip("xyz", vals):
                fixed[f"{key}.{axis}"] = _number(v, f"--set {item!r}")
        elif len(vals) == 1:
            fixed[key] = _number(value, f"--set {item!r}")
        else:
            raise UsageError(f"--set {item!r}: give one value or x,y,z")
    if len(args.vary) != len(args.values):
        raise UsageError("give one --values SPEC for each --vary NAME")
    if len(args.vary) > 2:
        raise UsageError("--vary: at most two names (a grid)")
    vary = {n: parse_values(v) for n, v in zip(args.vary, args.values)}
    opts = {"duration": args.duration} if args.duration is not None and args.method == "simulate" else {}
    out = Path(args.out)
    stem = "sweep_" + "_".join(n.replace(".", "-") for n in vary)
    csv_path, png_path = out / f"{stem}.csv", out / f"{stem}.png"
    rows = sweep(sm, vary, rpm=args.rpm, method=args.method, fixed=fixed, workers=args.workers,
                 dask=args.dask, progress=sys.stderr.isatty(), **opts)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    # write beside the targets, then rename: an interrupted run leaves no half-written CSV or PNG
    tmp_csv, tmp_png = out / f".{stem}.csv.tmp", out / f".{stem}.tmp.png"
    try:
        write_csv(rows, tmp_csv)
        _plot_sweep(rows, list(vary), args, tmp_png, sm.name)
        os.replace(tmp_csv, csv_path)
        os.replace(tmp_png, png_path)
    finally:
        for t in (tmp_csv, tmp_png):
            t.unlink(missing_ok=True)
    failed = [r for r in rows if r["error"]]
    best = minimum(rows)
    print(f"wrote {csv_path} and {png_path} ({len(rows)} points, {len(failed)} failed)")
    if best is not None:
        where = ", ".join(f"{n} = {best[n]:.6g}" for n in vary)
        print(f"minimum tau = {best['tau_s']:.6g} s at {where} [{args.method}]")
    return 0


def _number(text: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise UsageError(f"{where}: {text!r} is not a number") from None


def load_base(args):
    from . import load
    return load(args.model)


def _plot_sweep(rows, names, args, path, model_name) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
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
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _paper(args) -> int:
    from . import paper
    res = paper.run(args.out, progress=sys.stderr.isatty(), workers=args.workers)
    for name, p, ours in paper.table_rows(res):
        print(f"{name:48s} paper {p:>10.6g}   slosh_pin {ours:>10.6g}   {100 * (ours - p) / p:+.2f}%")
    print(f"wrote {args.out}/report.md and figures")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="slosh-pin", description="Nutation time constants of spinning spacecraft with "
                "propellant slosh (London 2001), on Pinocchio. " + UNITS)
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    t = sub.add_parser("timeconst", help="nutation time constant of a model", description=UNITS)
    add_model_options(t)
    t.add_argument("--method", choices=("linear", "simulate", "both"), default="linear")
    t.add_argument("--json", action="store_true", help="one JSON object on stdout")
    t.set_defaults(func=_timeconst)

    w = sub.add_parser("sweep", help="time constant over one or two parameters (CSV + plot)",
                       description="Sweep rpm or JOINT.PARAM[.AXES] (PARAM stiffness or damping, AXES "
                       "from xyz, e.g. tank_pivot.stiffness.xy). SPEC: comma list or START:STOP:N[:log]. "
                       + UNITS)
    add_model_options(w)
    w.add_argument("--vary", action="append", required=True, metavar="NAME",
                   help="rpm or JOINT.PARAM[.AXES]; twice for a grid")
    w.add_argument("--values", action="append", required=True, metavar="SPEC",
                   help="values for the matching --vary: 1,2,5 or START:STOP:N[:log]")
    w.add_argument("--method", choices=("linear", "simulate"), default="linear")
    w.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    w.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run on a Dask cluster, e.g. tcp://HOST:8786 (pip install 'slosh_pin[distributed]')")
    w.add_argument("--out", default="out/sweep", help="output folder (default out/sweep)")
    w.set_defaults(func=_sweep)

    pp = sub.add_parser("paper", help="reproduce London (2001) on the bundled models",
                        description="Tables 1-2 and Figs. 3-6 of the paper plus tau vs spin rate: PNGs, "
                        "CSVs and report.md (paper | slosh_pin | difference). " + UNITS)
    pp.add_argument("--out", default="out/paper", help="output folder (default out/paper)")
    pp.add_argument("--workers", type=int, default=None, help="local processes for sweeps")
    pp.set_defaults(func=_paper)
    try:
        from .viz import command as view_command
    except ImportError:  # the viewer is optional at import time; its own errors surface when used
        view_command = None
    if view_command is not None and hasattr(view_command, "add_arguments"):
        v = sub.add_parser("view", help="animate the coning stack in meshcat", description=UNITS)
        add_model_options(v)
        view_command.add_arguments(v)
        v.set_defaults(func=view_command.run)
    return p


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except SloshModelError as e:
        print(f"slosh-pin: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
