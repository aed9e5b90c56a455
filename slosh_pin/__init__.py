"""slosh_pin: nutation growth of spinning spacecraft with propellant slosh, on Pinocchio.

The data path: URDF -> :func:`load` (:class:`SloshModel`) -> :class:`SteadySpin` (equilibrium and
linearisation, built once) -> :func:`simulate` (:class:`History`) or :func:`linearize`
(:class:`LinearResult`) -> :func:`time_constant` (:class:`TimeConstant`).
Units are SI throughout; spin rates are given in rpm at this API's edge only (``SteadySpin(sm, w=...)``
takes rad/s, keyword-only). Nothing inside the package imports this module: it only hands names on.
"""
from . import models
from .errors import SloshModelError
from .fit import fit_time_constant
from .flatley import flatley_damping, flatley_tau_min
from .history import History
from .linear import LinearResult
from .models import load
from .simulate import simulate
from .sensitivity import Sensitivities, sensitivities
from .spin import stack_axes
from .steady import SteadySpin
from .studies import WorstCase, sample, worst_case
from .sweep import sweep  # (the old module, imported after studies so the name stays the function)
from .tank import fill_fraction, slug_inertia
from .timeconst import TimeConstant, time_constant, time_constants
from .urdf import SloshJoint, SloshModel, load_urdf
from .version import __version__
from .viz.notebook import ViewPage, view



def linearize(sm: SloshModel, rpm: float = 60.0, refuse_unstable: bool = True) -> LinearResult:
    """Linearisation about steady spin at ``rpm`` (:meth:`SteadySpin.linearize`; with
    ``refuse_unstable=False`` a slosh mode that grows beside the nutation is reported in
    ``LinearResult.unstable_modes`` instead of raising). ``slosh_pin.linear.linearize`` is the rad/s
    form, ``w=`` keyword-only."""
    return SteadySpin.from_rpm(sm, rpm).linearize(refuse_unstable)


__all__ = ["view", "ViewPage", "SloshModelError", "SloshModel", "SloshJoint", "SteadySpin", "History",
           "LinearResult", "TimeConstant", "load", "load_urdf", "models", "simulate", "sweep", "sample", "worst_case",
           "WorstCase", "sensitivities", "Sensitivities", "linearize", "time_constant", "time_constants",
           "fit_time_constant", "stack_axes", "flatley_damping", "flatley_tau_min", "fill_fraction", "slug_inertia",
           "__version__"]
