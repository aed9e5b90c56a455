"""Every `slosh-pin view` example of docs/cli.md runs on every bundled model and on a user's own
three-tank model at 30 rpm, and --exaggerate is decided before the simulation (issue 14)."""
import math
import re

import numpy as np
import pytest

import slosh_pin as sp
from slosh_pin.builder import Pendulum, core_for_totals, write_urdf
from slosh_pin.cli import main
from slosh_pin.viz import plan as vplan
from slosh_pin.viz.command import plan_for_view, run_plan
from slosh_pin.viz.scene import MAX_DISPLAY_NUTATION_DEG


def three_tanks_urdf() -> str:
    """A user's stack: three pendulum tanks 120 deg apart, arms radial (a relative equilibrium under
    spin), prolate (spin moment 600 < 900 kg m^2), so energy dissipation grows the nutation."""
    tanks = []
    for i in range(3):
        a = 2 * math.pi * i / 3
        u = (math.cos(a), math.sin(a), 0.0)
        tanks.append(Pendulum(f"tank{i}_pivot", f"tank{i}_fluid", (0.6 * u[0], 0.6 * u[1], 0.5),
                              (0.3 * u[0], 0.3 * u[1], 0.0), 80.0, (2.0, 2.0, 2.0), (0.0, 0.0, 0.0),
                              (40.0, 40.0, 40.0)))
    core = core_for_totals("core", 1200.0, (0, 0, 0.5), (900.0, 900.0, 600.0), tanks)
    return write_urdf("three_tanks", core, tanks)


@pytest.fixture(scope="module")
def three_tanks(tmp_path_factory):
    p = tmp_path_factory.mktemp("user") / "three_tanks.urdf"
    p.write_text(three_tanks_urdf())
    return str(p)


MODELS = sorted(sp.models.names()) + ["three_tanks"]


def _model(name, three_tanks):
    return (three_tanks, "30") if name == "three_tanks" else (name, "60")


@pytest.mark.parametrize("name", MODELS)
def test_every_view_example_runs(name, three_tanks, tmp_path, capsys):
    """docs/cli.md's three view commands (the live one written as a page), durations shortened."""
    model, rpm = _model(name, three_tanks)
    live = tmp_path / "live.html"
    assert main(["view", model, "--rpm", rpm, "--exaggerate", "5", "--strobe", "--duration", "20",
                 "--html", str(live)]) == 0
    page = tmp_path / "page.html"
    assert main(["view", model, "--rpm", rpm, "--duration", "60", "--html", str(page)]) == 0
    run = tmp_path / "run.npz"
    sp.simulate(sp.load(model), float(rpm), duration=20.0, stop_growth=None).save(run)
    replay = tmp_path / "run.html"
    assert main(["view", model, "--history", str(run), "--html", str(replay)]) == 0
    out = capsys.readouterr().out
    assert out.count("wrote ") == 3 and "stroboscopic" in out
    for p in (live, page, replay):
        text = p.read_text()
        assert f"{sp.load(model).name}: {sp.load(model).name}.urdf" in text  # the file's name ...
        assert str(tmp_path) not in text and "/work/" not in text and "/urdf/" not in text  # ... only
    assert "nutation x5 (exaggerated)" in live.read_text()
    assert "one frame per spin period" in live.read_text() and "few spin period" not in live.read_text()


def test_the_readme_command_on_a_three_tank_model_at_30_rpm(three_tanks, tmp_path, capsys):
    """`view MODEL --exaggerate 5 --strobe --html F`, no --duration: the duration is chosen before
    simulating so that x5 stays on screen, and the simulated growth bears the linear prediction out."""
    sm = sp.load(three_tanks)
    tau = sp.time_constant(sm, 30).tau_s
    limit = vplan.EXAGGERATION_MARGIN * MAX_DISPLAY_NUTATION_DEG
    expect = tau * math.log(limit / 5.0)  # 1 deg x5 x exp(T / tau) reaches the limit at T
    assert expect < vplan.DURATION_TAUS * tau  # the default would have gone out of range
    f = tmp_path / "three.html"
    assert main(["view", three_tanks, "--rpm", "30", "--exaggerate", "5", "--strobe", "--html", str(f)]) == 0
    cap = capsys.readouterr()
    assert "nutation shown x5" in cap.out and f"--duration {expect:.4g} s" in cap.err
    assert re.search(r"<title>[^<]*x5 \(exaggerated\)</title>", f.read_text())
    spin, dt, chosen = plan_for_view(sm, 30, 1.0, None, 5.0)
    assert chosen.duration == pytest.approx(expect, rel=1e-12) and chosen.exaggerate == 5.0
    hist = run_plan(spin, dt, chosen, 1.0)
    peak = math.degrees(float(np.max(hist.nutation)))
    assert 5 * peak < MAX_DISPLAY_NUTATION_DEG
    assert peak == pytest.approx(limit / 5.0, rel=0.15)  # exp growth at the linear rate, to 15%


def test_a_duration_too_long_for_the_factor_caps_it_with_a_note(three_tanks, tmp_path, capsys):
    sm = sp.load(three_tanks)
    tau = sp.time_constant(sm, 30).tau_s
    f = tmp_path / "capped.html"
    assert main(["view", three_tanks, "--rpm", "30", "--exaggerate", "5", "--duration", "120",
                 "--html", str(f)]) == 0
    cap = capsys.readouterr()
    predicted = math.exp(120.0 / tau)  # deg, from 1 deg
    shown = math.floor(10 * vplan.EXAGGERATION_MARGIN * MAX_DISPLAY_NUTATION_DEG / predicted) / 10
    assert f"--exaggerate 5 lowered to x{shown:g}" in cap.err
    assert f"for x5 use --duration {tau * math.log(72.0 / 5.0):.4g} or less" in cap.err
    assert f"nutation x{shown:g} (exaggerated)" in f.read_text()
    assert "note: --exaggerate 5 lowered" in f.read_text()  # the page says so too


@pytest.mark.parametrize("tau, duration, factor, expect", [
    (None, None, 5.0, (vplan.DURATION_RANGE[0], 5.0)),     # no time constant: the low end, as asked
    (-100.0, 500.0, 50.0, (500.0, 50.0)),                   # decaying: 1 deg x50 stays in range
    (-100.0, 500.0, 90.0, (500.0, 72.0)),                   # ... unless the factor itself is too big
    (1e4, None, 5.0, (3000.0, 5.0)),                        # slow growth: the default fits
])
def test_plan_cases(tau, duration, factor, expect):
    p = vplan.plan(tau, 1.0, 1.0, duration, factor)
    assert (p.duration, p.exaggerate) == pytest.approx(expect)
    assert (p.note == "") == (p.exaggerate == factor and (duration is not None or tau is None or tau > 9e3))
