"""slosh_pin: nutation growth of spinning spacecraft with propellant slosh, on Pinocchio.

URDF -> :func:`load` -> :class:`SloshModel` -> :func:`simulate` / :func:`linearize` ->
:func:`time_constant`.
"""
from .errors import SloshModelError
from .urdf import SloshModel, SloshJoint, load_urdf
from . import models


def load(model, name=None) -> SloshModel:
    """Load a URDF path or a bundled model name (see :func:`slosh_pin.models.names`)."""
    p = models.resolve(model)
    return load_urdf(p, name=name or p.stem)


__all__ = ["SloshModelError", "SloshModel", "SloshJoint", "load", "load_urdf", "models"]
