"""The one place rpm is converted: rpm at the user-facing edge, rad/s inside."""
import math


def rpm_to_rad_s(rpm: float) -> float:
    return float(rpm) * 2.0 * math.pi / 60.0


def rad_s_to_rpm(w: float) -> float:
    return float(w) * 60.0 / (2.0 * math.pi)
