"""The one place rpm is converted: rpm at the user-facing edge, rad/s inside.

Internal functions take spin rates in rad/s as a keyword-only ``w=``, so a positional 60 cannot be
read as rad/s; the public API (``slosh_pin.load`` ... ``time_constant(sm, rpm=...)``) takes rpm.
"""
import math

from .errors import SloshModelError

#: Spin rates accepted at the edge (rpm): finite, > 0 and below this.
MAX_RPM = 1e4


def rpm_to_rad_s(rpm: float) -> float:
    return float(rpm) * 2.0 * math.pi / 60.0


def rad_s_to_rpm(w: float) -> float:
    return float(w) * 60.0 / (2.0 * math.pi)


def check_rpm(rpm: float, source: str = "") -> float:
    """Validate a spin rate in rpm (finite, > 0, < 10000) and return it in rad/s."""
    try:
        r = float(rpm)
    except (TypeError, ValueError):
        raise SloshModelError(f"{source}rpm={rpm!r}: not a number") from None
    if not math.isfinite(r) or r <= 0 or r > MAX_RPM:
        raise SloshModelError(f"{source}rpm={rpm!r}: spin rate must be finite, > 0 and < 10000 rpm")
    return rpm_to_rad_s(r)
