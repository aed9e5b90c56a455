"""Flatley's maximum-dissipation spherical-slug formulas (London 2001, Table 1).

For a slug of inertia ``i_ss`` at the CM of an axisymmetric spinner (spin inertia ``i_spin``,
transverse ``i_t``, spin rate ``w`` rad/s):

* c_F = I_ss I_spin w / I_T  (N m s/rad): the damping that makes the dissipation stationary;
* tau_min = 2 I_T^2 / (I_ss w (I_T - I_spin))  (s): the energy-sink time constant at that damping.
"""
from __future__ import annotations


def flatley_damping(i_ss: float, i_spin: float, i_t: float, w: float) -> float:
    """c_F in N m s/rad (inertias kg m^2, spin rate rad/s)."""
    return i_ss * i_spin * w / i_t


def flatley_tau_min(i_ss: float, i_spin: float, i_t: float, w: float) -> float:
    """tau_min in s; negative for an oblate spinner (i_spin > i_t): the nutation decays."""
    return 2.0 * i_t**2 / (i_ss * w * (i_t - i_spin))


def slug_inertia_from_tau(tau: float, i_spin: float, i_t: float, w: float) -> float:
    """Invert tau_min for I_ss (kg m^2): how FUSE's slug inertia is recovered from Houghton's taus."""
    return 2.0 * i_t**2 / (tau * w * (i_t - i_spin))
