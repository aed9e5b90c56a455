"""slosh_pin: nutation growth of spinning spacecraft with propellant slosh, on Pinocchio.

The data path: URDF -> :func:`load` (:class:`SloshModel`) -> :func:`simulate` (:class:`History`) or
:func:`linearize` (:class:`LinearResult`) -> :func:`time_constant` (:class:`TimeConstant`).
Units are SI throughout; spin rates are given in rpm at this API's edge only.
"""
from . import models
from .errors import SloshModelError
from .fit import fit_time_constant
from .flatley import flatley_damping, flatley_tau_min
from .history import History
from .linear import LinearResult, linearize as _linearize
from .simulate import simulate
from .spin import check_rpm, stack_axes
from .sweep import sweep
from .tank import fill_fraction, slug_inertia
from .timeconst import TimeConstant, time_constant, time_constants
from .urdf import SloshJoint, SloshModel, load_urdf

__version__ = "0.1.0"


def load(model, name=None) -> SloshModel:
    """Load a URDF path or a bundled model name (see :func:`slosh_pin.models.names`)."""
    p = models.resolve(model)
    return load_urdf(p, name=name or p.stem)


def linearize(sm: SloshModel, rpm: float = 60.0, refuse_unstable: bool = True) -> LinearResult:
    """Linearisation about steady spin at ``rpm`` (see :func:`slosh_pin.linear.linearize`; with
    ``refuse_unstable=False`` a slosh mode that grows beside the nutation is reported in
    ``LinearResult.unstable_modes`` instead of raising)."""
    return _linearize(sm, check_rpm(rpm, f"{sm.source}: "), refuse_unstable=refuse_unstable)


__all__ = ["SloshModelError", "SloshModel", "SloshJoint", "History", "LinearResult", "TimeConstant",
           "load", "load_urdf", "models", "simulate", "sweep", "linearize", "time_constant", "time_constants",
           "fit_time_constant", "stack_axes", "flatley_damping", "flatley_tau_min", "fill_fraction",
           "slug_inertia"]
