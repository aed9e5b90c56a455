"""Table 1 (Flatley's maximum-dissipation slug) and the tank fill fraction, to the paper's digits."""
import pytest

from slosh_pin.stacks import TRIANA_ISPIN, TRIANA_IT, TRIANA_PROPELLANT, TRIANA_TANK_RADIUS
from slosh_pin.flatley import flatley_damping, flatley_tau_min
from slosh_pin.tank import fill_fraction, segment_volume, slug_inertia
from slosh_pin.units import rpm_to_rad_s

TABLE_1 = [(52, 12.4658, 134.21), (60, 14.3836, 116.32), (68, 16.3014, 102.63)]


def test_triana_slug_inertia():
    assert round(slug_inertia(TRIANA_PROPELLANT, TRIANA_TANK_RADIUS), 4) == 7.3342


@pytest.mark.parametrize("rpm, c_paper, tau_paper", TABLE_1)
def test_table_1(rpm, c_paper, tau_paper):
    # The paper evaluates Table 1 with its printed I_ss = 7.3342 (the unrounded 7.334179 gives
    # 12.46575 at 52 rpm, which rounds to 12.4657 instead of the printed 12.4658).
    i_ss = round(slug_inertia(TRIANA_PROPELLANT, TRIANA_TANK_RADIUS), 4)
    w = rpm_to_rad_s(rpm)
    assert round(flatley_damping(i_ss, TRIANA_ISPIN, TRIANA_IT, w), 4) == c_paper
    assert round(flatley_tau_min(i_ss, TRIANA_ISPIN, TRIANA_IT, w), 2) == tau_paper


def test_oblate_tau_min_is_negative():
    assert flatley_tau_min(1.0, 2000.0, 1000.0, 6.0) < 0


def test_fill_fraction_triana():
    # 145 kg of hydrazine (1000 kg/m^3 as in the brief) in the 28-inch tank: paper 0.689
    assert round(fill_fraction(145.0, 1000.0, 0.0254 * 14), 3) == 0.689


def test_segment_volume_limits():
    r = 0.3
    assert segment_volume(r, 2 * r) == pytest.approx(4 / 3 * 3.141592653589793 * r**3, rel=1e-14)
    assert segment_volume(r, r) == pytest.approx(2 / 3 * 3.141592653589793 * r**3, rel=1e-14)
    assert fill_fraction(0.5 * 4 / 3 * 3.141592653589793 * r**3 * 1000, 1000, r) == pytest.approx(0.5)
