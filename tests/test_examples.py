"""Every script in examples/ runs (in a fresh folder, as a user would) and prints what the library
computes, so none goes stale."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

import slosh_pin as sp

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run(name, tmp_path, *args):
    r = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True,
                       cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_every_example_is_tested():
    tested = {"reference_loop.py", "new_geometry.py", "design_study.py", "saved_animation.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_reference_loop_grows_at_the_linear_rate(tmp_path):
    """ABA + pivot torques + RK4 in 20 lines: the fitted growth agrees with the linearisation."""
    out = run("reference_loop.py", tmp_path)
    loop, linear = map(float, re.search(r"tau = ([\d.]+) s; slosh_pin linear: tau = ([\d.]+) s", out).groups())
    assert linear == pytest.approx(sp.time_constant(sp.load("triana_slug"), 60).tau_s, abs=0.01)
    assert loop == pytest.approx(linear, rel=0.02)


def test_new_geometry_from_urdf(tmp_path):
    out = run("new_geometry.py", tmp_path)
    sm = sp.load(tmp_path / "three_tanks.urdf")
    assert len(sm.slosh) == 3 and {j.kind for j in sm.slosh} == {"pendulum"}
    lin, sim = map(float, re.search(r"linear tau = ([\d.]+) s, simulated tau = ([\d.]+) s", out).groups())
    assert lin == pytest.approx(sp.time_constant(sm, 30).tau_s, abs=0.01)
    assert sim == pytest.approx(lin, rel=0.02)  # two methods agree
    # the core was sized so that the whole stack has 1200 kg and moments (900, 900, 600) kg m^2 about
    # its CM (parallel axis theorem over the four bodies): the loader composes the same totals
    ax = sp.stack_axes(sm)
    assert ax.mass == pytest.approx(1200.0, rel=1e-12)
    assert sorted(ax.moments) == pytest.approx([600.0, 900.0, 900.0], rel=1e-6)


def test_design_study(tmp_path):
    out = run("design_study.py", tmp_path)
    rows = [tuple(map(float, ln.split())) for ln in out.splitlines() if re.fullmatch(r"\s*[\d.]+\s+[\d.]+", ln)]
    assert len(rows) == 12
    sm = sp.load("triana_pendulum")
    for c, tau in rows[::5]:
        assert tau == pytest.approx(sp.time_constant(sm.with_params(tank_pivot_damping=c), 60).tau_s, abs=0.06)
    c_min = min(rows, key=lambda r: r[1])[0]
    assert f"at damping {c_min:.3f}" in out
    assert rows[0][1] > min(r[1] for r in rows) < rows[-1][1]  # an interior optimum (the energy sink)


def test_saved_animation(tmp_path):
    out = run("saved_animation.py", tmp_path, "anim.html")
    page = (tmp_path / "anim.html").read_text()
    assert "wrote anim.html" in out and "nutation x5 (exaggerated)" in page
    assert str(tmp_path) not in page and "triana_pendulum: triana_pendulum.urdf" in page
