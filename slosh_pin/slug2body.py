"""The paper's specialised 2-body spherical-slug model, equations (2b), (2c), integrated on its own.

    (I - Iss) w1_dot = - w1 x (I w1) + c Omega                 (2b)
    Iss Omega_dot    = - Iss w1_dot - w1 x (Iss Omega) - c Omega    (2c)

w1: core-body rate (core axes), Omega: slug rate relative to the core; I: system inertia about the CM,
Iss: slug inertia (isotropic). No Pinocchio here: this is the independent reference the general model
is compared with in the paper's Fig. 3. Angular momentum about the CM, core axes: H = I w1 + Iss Omega.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def slug_rates(inertia: np.ndarray, i_ss: float, c: float, w1: np.ndarray, omega: np.ndarray):
    """(w1_dot, Omega_dot) in rad/s^2 from (2b), (2c)."""
    w1_dot = np.linalg.solve(inertia - i_ss * np.eye(3), -np.cross(w1, inertia @ w1) + c * omega)
    omega_dot = (-i_ss * w1_dot - np.cross(w1, i_ss * omega) - c * omega) / i_ss
    return w1_dot, omega_dot


def simulate_slug_2body(inertia: np.ndarray, i_ss: float, c: float, w: float, nutation_deg: float,
                        duration: float, samples: int = 2000, spin_axis=(0.0, 0.0, 1.0),
                        transverse_axis=(1.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """(t s, nutation rad) from the same initial condition as :func:`slosh_pin.spin.initial_state`:
    rigid spin ``w`` rad/s plus a transverse rate giving ``nutation_deg``, slug at rest in the core."""
    s, e = np.asarray(spin_axis, float), np.asarray(transverse_axis, float)
    i_s, i_t = s @ inertia @ s, e @ inertia @ e
    w1 = w * s + (i_s * w * math.tan(math.radians(nutation_deg)) / i_t) * e

    def rhs(_, y):
        a, b = slug_rates(inertia, i_ss, c, y[:3], y[3:])
        return np.concatenate([a, b])

    t = np.linspace(0.0, duration, samples)
    sol = solve_ivp(rhs, (0.0, duration), np.concatenate([w1, np.zeros(3)]), method="DOP853",
                    t_eval=t, rtol=1e-11, atol=1e-12)
    h = inertia @ sol.y[:3] + i_ss * sol.y[3:]
    nut = np.arctan2(np.linalg.norm(np.cross(s, h.T), axis=1), s @ h)
    return sol.t, nut
