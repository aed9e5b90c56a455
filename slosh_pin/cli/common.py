"""What every ``slosh-pin`` subcommand shares: the usage error, the parser class, MODEL/--rpm/--set."""
from __future__ import annotations

import argparse

from ..errors import SloshModelError
from ..errors import number as number_arg
from ..models import load, names
from ..params import parse_assignment
from ..simulate import STARTS
from ..timeconst import NUTATION_DEG, PRECISION, START

UNITS = ("Units: SI (kg, m, s, rad, N m); spin rate in rpm; stiffness N m/rad, damping N m s/rad; "
         "time constants in s (negative = nutation decays); frequencies in rad/s (body frame).")


class UsageError(SloshModelError):
    """Bad command-line input."""


class HelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default, unless the text already names it or there is none
    (None, False: the help then says what happens without the option)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS) or not action.option_strings:
            return text
        return f"{text} (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message):  # argparse's own errors: exit 2 with one line, as for every bad input
        raise UsageError(f"{self.prog}: {message}")


def parse_set(items: list[str] | None) -> dict[str, object]:
    """``--set NAME=VALUE`` items in the parameter language (:mod:`slosh_pin.params`), e.g.
    ``tank_*.damping=10`` or ``j.stiffness=1,2,3`` or ``j.damping.xy=4`` -> ``{NAME: "VALUE"}`` (the
    text; :meth:`SloshModel.set` reads it); a name given twice is an error."""
    out: dict[str, object] = {}
    for item in items or []:
        name, value = parse_assignment(item, "--set")
        if name in out:
            raise UsageError(f"--set {name}: given twice")
        out[name] = value  # as typed: errors quote it so
    return out


def add_model_options(p: argparse.ArgumentParser, simulate: bool = True,
                      duration_default: str = "", nutation_default: float = NUTATION_DEG) -> None:
    """MODEL, --rpm, --set and (for simulations) --nutation-deg (default ``nutation_default``: a time
    constant's small-amplitude default, :data:`slosh_pin.timeconst.NUTATION_DEG`), --duration
    (``duration_default``: what an omitted --duration means, for the help)."""
    p.add_argument("model", metavar="MODEL",
                   help=f"URDF file, or a bundled model: {', '.join(names())}")
    p.add_argument("--rpm", type=number_arg, default=60.0, help="spin rate, rpm")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a slosh joint's stiffness (N m/rad) or damping (N m s/rad): NAME is "
                        "JOINT.PARAM[.AXES] (JOINT may be a glob, e.g. 'tank_*.damping'), VALUE one number or "
                        "one per axis; repeatable (default: as in the URDF)")
    if simulate:
        p.add_argument("--nutation-deg", type=number_arg, default=nutation_default,
                       help=f"initial nutation angle, degrees (default: {nutation_default})")
        p.add_argument("--duration", type=number_arg, default=None,
                       help=f"simulated time, s (default: {duration_default or 'see the command'})")


def load_base(args):
    """MODEL as given (no overrides)."""
    return load(args.model)


def model_from_args(args):
    """Load MODEL and apply --set."""
    sm = load_base(args)
    overrides = parse_set(args.set)
    return sm.set(overrides) if overrides else sm


def add_fit_options(p: argparse.ArgumentParser) -> None:
    """--precision, --rtol, --start: how a simulated time constant's run is judged, stepped and started
    (timeconst, sweep and worst alike; refused with --method linear)."""
    p.add_argument("--precision", type=number_arg, default=None,
                   help=f"simulate: stop once two standard errors of 1/tau are within this fraction of it "
                        f"(default: {PRECISION:g}; not with --duration)")
    p.add_argument("--rtol", type=number_arg, default=None,
                   help="simulate: relative tolerance of the error-controlled step (default: the "
                        "integrator's own, see docs/performance.md)")
    p.add_argument("--start", choices=STARTS, default=None,
                   help=f"simulate: how the run starts: on the linearisation's nutation mode, or the paper's "
                        f"transverse rate on the rigid stack (default: {START})")


#: The simulation options of a time constant, by argparse dest (add_model_options and add_fit_options).
FIT_OPTIONS = ("nutation_deg", "duration", "precision", "rtol", "start")


def fit_options(args, simulated: bool, command: str, methods: str) -> dict:
    """The simulation's options given on the command line (``FIT_OPTIONS``), checked: with no
    simulation (``simulated`` False, ``methods`` the ones that simulate) --duration, --precision,
    --rtol and --start are refused, and --duration with --precision always; ``command`` prefixes the
    message."""
    if not simulated:
        used = [f"--{k}" for k in ("duration", "precision", "rtol", "start") if getattr(args, k) is not None]
        if used:
            raise UsageError(f"{command}{', '.join(used)} only {'applies' if len(used) == 1 else 'apply'} "
                             f"to {methods} (the linear time constant has no run)")
        return {}
    if args.duration is not None and args.precision is not None:
        raise UsageError(f"{command}--precision stops a run early; with --duration the run is as long as "
                         "asked: give one of them")
    return {k: getattr(args, k) for k in FIT_OPTIONS if getattr(args, k) is not None}
