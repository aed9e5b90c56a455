"""The ``slosh-pin`` command line: thin wrappers over the Python API, one module per subcommand.

Exit codes: 0 success; 2 bad input (one-line message on stderr, no traceback).
"""
from __future__ import annotations

import sys

from ..errors import SloshModelError
from . import paper, sweep, timeconst, view
from .common import UNITS, Parser, UsageError, add_model_options, model_from_args, parse_set

COMMANDS = (timeconst, sweep, paper, view)


def build_parser() -> Parser:
    p = Parser(prog="slosh-pin", description="Nutation time constants of spinning spacecraft with "
               "propellant slosh (London 2001), on Pinocchio. " + UNITS)
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for cmd in COMMANDS:
        cmd.register(sub)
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


__all__ = ["main", "build_parser", "UsageError", "add_model_options", "model_from_args", "parse_set"]
