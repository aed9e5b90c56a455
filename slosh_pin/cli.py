"""The ``slosh-pin`` command line: thin wrappers over the Python API.

Exit codes: 0 success; 2 bad input (one-line message on stderr, no traceback).
"""
from __future__ import annotations

import argparse
import json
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
    res = time_constants(sm, args.rpm, args.method, **opts)
    if args.json:
        print(json.dumps({"model": sm.name, "source": sm.source, "rpm": args.rpm,
                          "results": [{"method": r.method, "tau_s": r.tau_s,
                                       "frequency_rad_s": r.frequency_rad_s} for r in res]}))
    else:
        for r in res:
            kind = "grows" if r.tau_s > 0 else "decays"
            print(f"{sm.name} at {args.rpm:g} rpm [{r.method}]: nutation time constant "
                  f"{r.tau_s:.6g} s ({kind}), nutation frequency {r.frequency_rad_s:.6g} rad/s")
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
