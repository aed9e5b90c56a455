"""SteadySpin: steady spin built once (equilibrium, axes, Dynamics, linearisation), and units at the edge:
rpm in the public API, rad/s only as a keyword-only w= inside."""
import math

import numpy as np
import pytest

import slosh_pin as sp
from slosh_pin import linear
from slosh_pin.steady import SteadySpin
from slosh_pin.units import check_rpm, rad_s_to_rpm, rpm_to_rad_s


def test_rpm_and_rad_s_one_conversion():
    assert check_rpm(60) == rpm_to_rad_s(60) == pytest.approx(2 * math.pi, rel=1e-15)
    assert rad_s_to_rpm(2 * math.pi) == pytest.approx(60.0, rel=1e-15)
    for rpm in (0.5, 17.3, 60.0, 150.0, 9999.0):
        assert rad_s_to_rpm(rpm_to_rad_s(rpm)) == pytest.approx(rpm, rel=1e-15)


def test_a_positional_60_is_never_read_as_rad_s(triana_slug):
    """The issue's trap: sp.linearize(sm, 60) read rpm (116.4 s) while slosh_pin.linear.linearize(sm, 60)
    silently read rad/s (57.8 s). Now the rad/s forms refuse a positional spin rate."""
    with pytest.raises(TypeError):
        linear.linearize(triana_slug, 60)
    with pytest.raises(TypeError):
        SteadySpin(triana_slug, 60)
    tau = sp.linearize(triana_slug, 60).tau_s
    assert tau == pytest.approx(116.4, abs=0.05)
    w = rpm_to_rad_s(60)
    assert linear.linearize(triana_slug, w=w).tau_s == tau
    assert SteadySpin(triana_slug, w=w).linearize().tau_s == tau
    assert SteadySpin.from_rpm(triana_slug, 60).rpm == 60.0
    # 60 rad/s, said explicitly, is the other reading the issue measured (57.8 s)
    assert linear.linearize(triana_slug, w=60.0).tau_s == pytest.approx(57.8, abs=0.05)


def _count(monkeypatch, module, name):
    calls = []
    real = getattr(module, name)

    def counted(*a, **k):
        calls.append(1)
        return real(*a, **k)
    monkeypatch.setattr(module, name, counted)
    return calls


def test_time_constant_linearises_once(monkeypatch, triana_pendulum):
    """method="simulate" used to linearise two or three times; one SteadySpin linearises once for the
    check, the default step and the health checks, and "both" shares it too. Same numbers as before."""
    calls = _count(monkeypatch, linear, "linearize_at")
    res = sp.time_constants(triana_pendulum, 60, "both", duration=60.0)
    assert len(calls) == 1
    lin, sim = res
    assert lin.tau_s == pytest.approx(sp.time_constant(triana_pendulum, 60).tau_s, rel=1e-15)
    assert sim.tau_s == pytest.approx(lin.tau_s, rel=0.05)  # a 60 s run against the eigenvalue


def test_failures_are_kept_not_recomputed(monkeypatch, triana_pendulum):
    """A stack a slosh mode makes unstable: the same error at every use, from one linearisation."""
    sm = triana_pendulum.with_params(tank_pivot_stiffness=(5.0, 5.0, 0.0))
    monkeypatch.setattr(linear, "escape_saddle", lambda *a: [])  # no tip-over: the neutral pose grows
    calls = _count(monkeypatch, linear, "linearize_at")
    spin = SteadySpin.from_rpm(sm, 60)
    errors = []
    for _ in range(3):
        with pytest.raises(sp.SloshModelError, match="unstable in a slosh mode") as e:
            spin.check_time_constant()
        errors.append(str(e.value))
    assert len(set(errors)) == 1 and len(calls) == 1
    lin = spin.linearize(refuse_unstable=False)
    assert lin.unstable_modes.size == 2 and lin.nutation_eigenvalue.imag > 0
    assert len(calls) == 1


def test_spin_about_the_intermediate_axis_is_refused_but_simulates(tmp_path):
    """The checks that decide whether a time constant exists live with the spin: intermediate axis."""
    from slosh_pin import builder
    tanks = []
    core = builder.core_for_totals("core", 1000.0, (0, 0, 0), (300.0, 500.0, 400.0), tanks)
    path = tmp_path / "mid.urdf"
    path.write_text(builder.write_urdf("mid", core, tanks))
    spin = SteadySpin.from_rpm(sp.load(path), 60)
    with pytest.raises(sp.SloshModelError, match="intermediate axis"):
        spin.check_time_constant()
    assert not spin.equilibrium.deflected  # but there is steady spin to start a run from
    q, v = spin.initial_state(1.0)
    assert np.allclose(v[3:6] @ spin.axes.spin, 2 * math.pi)
