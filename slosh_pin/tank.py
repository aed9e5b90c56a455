"""Tank helpers: spherical-slug inertia and the fill fraction of a spherical tank."""
from __future__ import annotations

import math



def slug_inertia(mass: float, radius: float) -> float:
    """Moment of inertia (kg m^2) of a uniform solid sphere of ``mass`` kg, ``radius`` m: (2/5) m r^2.

    The paper's Triana slug: (2/5)(145 kg)(0.3556 m)^2 = 7.3342 kg m^2.
    """
    return 0.4 * mass * radius**2


def segment_volume(radius: float, height: float) -> float:
    """Volume (m^3) of a spherical segment (cap) of ``height`` m cut from a sphere of ``radius`` m."""
    return math.pi * height**2 * (3.0 * radius - height) / 3.0


def fill_fraction(mass: float, density: float, radius: float) -> float:
    """Fill height as a fraction of the tank diameter for ``mass`` kg of liquid of ``density`` kg/m^3.

    The liquid is taken as a spherical segment (the paper: 145 kg of hydrazine in the 28-inch Triana tank
    fills 0.689 of the diameter).
    """
    volume = mass / density
    full = 4.0 / 3.0 * math.pi * radius**3
    if not 0 < volume <= full:
        raise ValueError(f"{mass} kg at {density} kg/m^3 does not fit a tank of radius {radius} m")
    from scipy.optimize import brentq  # scipy.optimize costs ~0.3 s of start-up: only a fill computation pays
    h = brentq(lambda h: segment_volume(radius, h) - volume, 0.0, 2.0 * radius, xtol=1e-14)
    return h / (2.0 * radius)
