"""What every ``slosh-pin`` subcommand shares: the usage error, the parser class, MODEL/--rpm/--set."""
from __future__ import annotations

import argparse

from ..models import load
from ..errors import SloshModelError

UNITS = ("Units: SI (kg, m, s, rad, N m); spin rate in rpm; stiffness N m/rad, damping N m s/rad; "
         "time constants in s (negative = nutation decays); frequencies in rad/s (body frame).")


class UsageError(SloshModelError):
    """Bad command-line input."""


class Parser(argparse.ArgumentParser):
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


def number(text: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise UsageError(f"{where}: {text!r} is not a number") from None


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


def load_base(args):
    """MODEL as given (no overrides)."""
    return load(args.model)


def model_from_args(args):
    """Load MODEL and apply --set."""
    sm = load_base(args)
    overrides = parse_set(args.set)
    return sm.with_joint_params(overrides) if overrides else sm
