"""Registers ``slosh-pin view`` (the command itself is :mod:`slosh_pin.viz.command`)."""
from __future__ import annotations

from ..viz import command
from .common import UNITS, add_model_options, model_from_args


def register(sub) -> None:
    v = sub.add_parser("view", help="animate the coning stack in meshcat", description=UNITS)
    add_model_options(v, duration_default=command.DURATION_HELP, nutation_default=1.0)
    command.add_arguments(v)
    v.set_defaults(func=run)


def run(args) -> int:
    return command.run(args, load_model=model_from_args)
