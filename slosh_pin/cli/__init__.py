"""The ``slosh-pin`` command line: thin wrappers over the Python API, one module per subcommand.

Exit codes: 0 success; 2 bad input (one-line message on stderr, no traceback); a bare ``slosh-pin``
prints the usage and the commands on stderr and exits 2.
"""
from __future__ import annotations

import os
import platform
import sys

import numpy as np
import pinocchio as pin

from ..version import __version__
from ..errors import SloshModelError
from . import paper, sweep, timeconst, view, worst
from .common import UNITS, Parser, UsageError, add_model_options, model_from_args, parse_set

COMMANDS = (timeconst, sweep, worst, paper, view)


def version() -> str:
    return (f"slosh-pin {__version__} (pin {pin.__version__}, numpy {np.__version__}, "
            f"Python {platform.python_version()})")


def build_parser() -> Parser:
    p = Parser(prog="slosh-pin", description="Nutation time constants of spinning spacecraft with "
               "propellant slosh (London 2001), on Pinocchio. " + UNITS,
               epilog="Each command's --help lists its options and their defaults.")
    p.add_argument("--version", action="version", version=version())
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for cmd in COMMANDS:
        cmd.register(sub)
    return p


def main(argv=None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.command is None:  # a bare slosh-pin: the usage and the commands, as a usage error
            parser.print_help(sys.stderr)
            return 2
        code = args.func(args)
        sys.stdout.flush()  # here, so that a closed pipe is caught below, not at interpreter exit
        return code
    except SloshModelError as e:
        print(f"slosh-pin: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # the reader closed our output (| head): stop quietly, as cat would
        quiet_stdout()
        return 0


def quiet_stdout() -> None:
    """Point stdout at /dev/null, so that Python's own flush at exit does not fail again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


__all__ = ["main", "build_parser", "version", "UsageError", "add_model_options", "model_from_args",
           "parse_set"]
