"""Studies of the nutation time constant over parameters: grid sweeps, Monte Carlo sampling, the worst
case in a box (docs/studies.md). All speak the parameter language of :mod:`slosh_pin.params`."""
from .sampling import percentiles, sample
from .sweep import minimum, parse_values, sweep
from .worst import WorstCase, worst_case

__all__ = ["sweep", "sample", "worst_case", "WorstCase", "minimum", "parse_values", "percentiles"]
