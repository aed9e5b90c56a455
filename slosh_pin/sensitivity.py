"""Sensitivities of the nutation time constant to the pivot parameters and the spin rate.

For a parameter p the nutation eigenvalue lambda of the state matrix A moves by first-order
perturbation theory (left eigenvector y, right x):

    d lambda / d p = y^H (dA/dp) x / (y^H x),        d tau / d p = -d Re(lambda)/dp / Re(lambda)^2

(tau = 1 / Re lambda). The pivot torques are linear in K and C, so A is affine in them about a fixed
pose: :func:`slope` gives dA/dp exactly as the difference of two state matrices one unit apart. That is
the whole derivative wherever the relative equilibrium does not move with p:

* damping: never moves it (the bodies are at rest relative to the core);
* stiffness: does not at the neutral pose (no spring torque there, whatever K), but does when the
  equilibrium is deflected: then d tau/dK is the central difference of the whole linearisation;
* rpm: moves everything; central difference of the whole linearisation.

``JOINT.PARAM`` means every axis of that parameter shifted together (d/dp of p added to x, y and z).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dynamics import Dynamics
from .equilibrium import RelativeEquilibrium
from .linear import LinearResult, state_matrix
from .params import PARAMS, parse_name
from .steady import SteadySpin
from .urdf import SloshModel

#: Central-difference step, relative to the parameter (absolute 1e-4 at zero), for the derivatives that
#: need one (stiffness at a deflected equilibrium, rpm).
FD_STEP = 1e-4

EXACT = "eigenvector perturbation (exact dA/dp)"
CENTRAL = "central difference of the whole linearisation"


@dataclass(frozen=True)
class Sensitivities:
    """d tau / d p (s per unit: s/(N m/rad), s/(N m s/rad), s/rpm) at ``rpm``, and how each was found."""
    rpm: float
    tau_s: float
    values: dict
    methods: dict


def shifted(sm: SloshModel, name: str, delta: float) -> SloshModel:
    """``sm`` with every axis of ``name`` (every joint its glob matches) shifted by ``delta``."""
    n = parse_name(name, sm.slosh, sm.source)
    updates = {}
    for jn in n.joints:
        triple = list(getattr(sm.joint(jn), n.param))
        for a in n.axes:
            triple["xyz".index(a)] += delta
        updates[jn] = {n.param: tuple(triple)}
    return sm.with_joint_params(updates)


def slope(sm: SloshModel, eq: RelativeEquilibrium, name: str, dyn: Dynamics | None = None) -> np.ndarray:
    """dA/dp of ``name`` (a stiffness or damping) about the fixed pose ``eq``: exact, A being affine in
    the pivot parameters there (moving the pose with p is not included: see the module doc)."""
    base = state_matrix(sm, eq.q, eq.v, dyn)
    return state_matrix(shifted(sm, name, 1.0), eq.q, eq.v) - base


def moves_equilibrium(name: str, eq: RelativeEquilibrium) -> bool:
    """Whether the relative equilibrium moves with ``name`` (rpm always; stiffness when deflected)."""
    return name == "rpm" or (name.split(".")[1] == "stiffness" and eq.deflected)


def eigenvalue_derivative(lin: LinearResult, da: np.ndarray) -> complex:
    """d lambda of the nutation mode for a change ``da`` of the state matrix (first order): y^H dA x /
    (y^H x), the left eigenvectors y^H being the rows of V^-1 (so y^H x = 1 already)."""
    lam, vec = np.linalg.eig(lin.a)
    k = int(np.argmin(np.abs(lam - lin.nutation_eigenvalue)))
    return complex(np.linalg.inv(vec)[k] @ da @ vec[:, k])


def _tau(sm: SloshModel, rpm: float) -> float:
    return SteadySpin.from_rpm(sm, rpm).check_time_constant().tau_s


def derivative(f, x: float, h: float, lower: float = -np.inf) -> float:
    """df/dx by a second-order difference of step ``h``: central, or one-sided forward where x - h
    would pass ``lower`` (a zero stiffness axis cannot go negative)."""
    if x - h >= lower:
        return (f(x + h) - f(x - h)) / (2 * h)
    return (-3 * f(x) + 4 * f(x + h) - f(x + 2 * h)) / (2 * h)


def _central(sm: SloshModel, rpm: float, name: str) -> float:
    """d tau / d ``name`` by differences of the whole linearisation (equilibrium re-found each time)."""
    if name == "rpm":
        return derivative(lambda r: _tau(sm, r), rpm, FD_STEP * rpm, 0.0)
    n = parse_name(name, sm.slosh, sm.source)
    current = [getattr(sm.joint(j), n.param)["xyz".index(a)] for j in n.joints for a in n.axes]
    h = FD_STEP * max([abs(c) for c in current] + [1.0])
    return derivative(lambda d: _tau(shifted(sm, name, d), rpm), 0.0, h, -min(current))


def sensitivities(sm: SloshModel, rpm: float = 60.0) -> Sensitivities:
    """d tau / d p for every slosh joint's ``JOINT.stiffness`` and ``JOINT.damping`` (all axes
    together) and for ``rpm``, at ``rpm`` (see the module doc for how each is computed)."""
    lin = SteadySpin.from_rpm(sm, rpm).check_time_constant()
    eq, dyn = lin.equilibrium, Dynamics(sm)
    re = lin.nutation_eigenvalue.real
    values, methods = {}, {}
    for name in [f"{j.name}.{p}" for j in sm.slosh for p in PARAMS] + ["rpm"]:
        if moves_equilibrium(name, eq):
            values[name], methods[name] = _central(sm, rpm, name), CENTRAL
        else:
            d_re = eigenvalue_derivative(lin, slope(sm, eq, name, dyn)).real
            values[name], methods[name] = -d_re / re**2, EXACT
    return Sensitivities(float(rpm), lin.tau_s, values, methods)
