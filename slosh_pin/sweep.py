"""Kept for old imports: the sweeps live in :mod:`slosh_pin.studies` (docs/studies.md)."""
from .studies.sweep import minimum, parse_values, sweep

__all__ = ["sweep", "minimum", "parse_values"]
