"""What the viewer simulates and how much it exaggerates, decided before the simulation.

The displayed nutation angle is ``exaggerate`` times the true one and must stay below
:data:`~slosh_pin.viz.scene.MAX_DISPLAY_NUTATION_DEG`. The linear time constant tau predicts the true
angle after ``T`` s of simulation from ``theta0`` (the initial nutation): ``theta0 exp(T / tau)`` while it
grows (tau > 0), at most ``theta0`` while it decays. From that prediction, before simulating:

* without ``--duration``: the default (DURATION_TAUS tau, clipped to DURATION_RANGE) is shortened so the
  exaggerated cone stays under EXAGGERATION_MARGIN of the limit;
* with ``--duration`` (or when even MIN_DURATION would not fit): the factor is capped instead, with a
  note that says what would show the factor asked for.

After the simulation (or for a replayed history) :func:`fit_history` caps the factor on the angles
actually reached, so large-angle growth beyond the linear prediction never fails the command.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SloshModelError
from .scene import MAX_DISPLAY_NUTATION_DEG

#: Default simulated time: this many linear time constants, clipped to DURATION_RANGE (s).
DURATION_TAUS = 3.0
DURATION_RANGE = (60.0, 3000.0)
#: The default duration is never shortened below this many spin periods (enough cone to watch).
MIN_SPIN_PERIODS = 10
#: The predicted exaggerated cone is kept below this share of the limit (the prediction is linear).
EXAGGERATION_MARGIN = 0.9


@dataclass(frozen=True)
class Plan:
    """duration: s to simulate; exaggerate: the factor to show; note: "" or what changed and why."""
    duration: float
    exaggerate: float
    note: str = ""


def linear_tau(spin) -> float | None:
    """The linear nutation time constant (s) of a SteadySpin; None when it has none."""
    try:
        return float(spin.linearize().tau_s)
    except SloshModelError:
        return None


def predicted_peak_deg(nutation_deg: float, tau: float | None, duration: float) -> float:
    """Largest true nutation angle (deg) over ``duration`` s by the linear prediction."""
    if tau is None or not math.isfinite(tau) or tau <= 0:
        return float(nutation_deg)
    return float(nutation_deg) * math.exp(min(duration / tau, 700.0))


def default_duration(tau: float | None) -> float:
    """DURATION_TAUS |tau|, clipped to DURATION_RANGE; the range's low end without a time constant."""
    if tau is None:
        return DURATION_RANGE[0]
    if not math.isfinite(tau):
        return DURATION_RANGE[1]
    return float(np.clip(DURATION_TAUS * abs(tau), *DURATION_RANGE))


def plan(tau: float | None, period: float, nutation_deg: float, duration: float | None,
         exaggerate: float) -> Plan:
    """The duration and factor for a view (see the module docstring). ``period``: spin period, s."""
    limit = EXAGGERATION_MARGIN * MAX_DISPLAY_NUTATION_DEG
    if duration is None:
        duration = default_duration(tau)
        fits = predicted_peak_deg(nutation_deg, tau, duration) * exaggerate <= limit
        shortest = MIN_SPIN_PERIODS * period
        if not fits and tau is not None and tau > 0 and nutation_deg * exaggerate < limit:
            short = tau * math.log(limit / (nutation_deg * exaggerate))
            if short >= shortest:
                return Plan(short, exaggerate, f"--duration {short:.4g} s (not {duration:.4g} s): the "
                            f"nutation grows with tau = {tau:.4g} s and x{exaggerate:g} must stay under "
                            f"{MAX_DISPLAY_NUTATION_DEG:g} deg on screen")
    peak = predicted_peak_deg(nutation_deg, tau, duration)
    if peak * exaggerate <= limit:
        return Plan(duration, exaggerate)
    capped = floor_tenth(limit / peak)
    return Plan(duration, capped, cap_note(exaggerate, capped, peak, duration, tau, nutation_deg))


def floor_tenth(factor: float) -> float:
    """A capped factor: rounded down to 0.1 (a readable label that stays in range), at least 1."""
    return max(1.0, math.floor(10.0 * factor) / 10.0)


def cap_note(asked: float, capped: float, peak: float, duration: float, tau: float | None,
             nutation_deg: float) -> str:
    """Why the factor was lowered, and what would show the factor asked for."""
    limit = EXAGGERATION_MARGIN * MAX_DISPLAY_NUTATION_DEG
    text = (f"--exaggerate {asked:g} lowered to x{capped:g}: the nutation reaches about {peak:.3g} deg "
            f"in {duration:.4g} s, x{asked:g} would show {asked * peak:.3g} deg (over "
            f"{MAX_DISPLAY_NUTATION_DEG:g})")
    if tau is not None and 0 < tau and nutation_deg * asked < limit:
        fit = tau * math.log(limit / (nutation_deg * asked))
        text += f"; for x{asked:g} use --duration {fit:.4g} or less"
    return text


def fit_history(nutation_rad: np.ndarray, exaggerate: float) -> tuple[float, str]:
    """The factor capped on the angles a history actually reaches (deg, below the limit)."""
    peak = math.degrees(float(np.max(nutation_rad))) if len(nutation_rad) else 0.0
    limit = 0.99 * MAX_DISPLAY_NUTATION_DEG
    if peak * exaggerate <= limit:
        return exaggerate, ""
    capped = floor_tenth(limit / peak)
    return capped, (f"--exaggerate {exaggerate:g} lowered to x{capped:g}: the run reaches "
                    f"{peak:.3g} deg of nutation, x{exaggerate:g} would show {exaggerate * peak:.3g} deg "
                    f"(over {MAX_DISPLAY_NUTATION_DEG:g}); a shorter --duration keeps the factor")
