"""The slosh-pin command line end to end, in subprocesses, against the engine."""
import csv
import json
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest
from PIL import Image

import slosh_pin as sp
from slosh_pin import paper

ROOT = Path(__file__).resolve().parent.parent


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "slosh_pin.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=900)


@pytest.mark.parametrize("name", sorted(sp.models.names()))
def test_timeconst_json_linear(name):
    r = run("timeconst", name, "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["model"] == name and out["rpm"] == 60.0
    (res,) = out["results"]
    ref = sp.time_constant(sp.load(name), 60)
    assert res["method"] == "linear"
    assert res["tau_s"] == pytest.approx(ref.tau_s, rel=1e-12)
    assert res["frequency_rad_s"] == pytest.approx(ref.frequency_rad_s, rel=1e-12)


def test_timeconst_both_with_set(bundled_time_constants):
    r = run("timeconst", "triana_slug", "--method", "both", "--json")
    assert r.returncode == 0, r.stderr
    res = {x["method"]: x for x in json.loads(r.stdout)["results"]}
    for m in ("linear", "simulate"):
        assert res[m]["tau_s"] == pytest.approx(bundled_time_constants["triana_slug"][m].tau_s, rel=1e-9)
    r = run("timeconst", "triana_pendulum", "--set", "tank_pivot.damping=13.2", "--set",
            "tank_pivot.stiffness=54.74,54.74,0", "--rpm", "60")
    assert r.returncode == 0, r.stderr
    ref = sp.time_constant(sp.load("triana_pendulum").with_params(tank_pivot_damping=13.2), 60).tau_s
    assert f"{ref:.6g} s" in r.stdout and "grows" in r.stdout


def test_timeconst_both_without_growth_keeps_the_linear_answer():
    """Every damping zero: --method both prints the linear answer as neither growing nor decaying, and
    says on stderr why there is no simulated one (exit 0), instead of a 600 s run to a meaningless fit."""
    r = run("timeconst", "triana_pendulum", "--set", "tank_pivot.damping=0", "--method", "both")
    assert r.returncode == 0, r.stderr
    assert "[linear]" in r.stdout and "[simulate]" not in r.stdout
    assert "neither grows nor decays" in r.stdout
    assert "no growth to fit" in r.stderr


def test_sweep_csv_and_minimum(tmp_path):
    out = tmp_path / "fig5"
    r = run("sweep", "triana_pendulum", "--vary", "tank_pivot.damping", "--values", "0.5:100:200:log",
            "--workers", "2", "--out", str(out))
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(open(out / "sweep_tank_pivot-damping.csv")))
    assert len(rows) == 200 and all(row["error"] == "" for row in rows)
    assert (out / "sweep_tank_pivot-damping.png").stat().st_size > 10_000
    taus = [float(row["tau_s"]) for row in rows]
    assert min(taus) == pytest.approx(1043.0, rel=0.05)
    sm = sp.load("triana_pendulum")
    for row in rows[::50]:
        c = float(row["tank_pivot.damping"])
        assert float(row["tau_s"]) == pytest.approx(
            sp.time_constant(sm.with_params(tank_pivot_damping=c), 60).tau_s, rel=1e-9)  # (fast path)
    assert f"minimum tau = {min(taus):.6g} s" in r.stdout


def test_sweep_grid(tmp_path):
    r = run("sweep", "triana_pendulum", "--vary", "rpm", "--values", "52,60,68", "--vary",
            "tank_pivot.stiffness.xy", "--values", "20:80:4", "--workers", "1", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(open(tmp_path / "sweep_rpm_tank_pivot-stiffness-xy.csv")))
    assert len(rows) == 12
    sm = sp.load("triana_pendulum")
    for row in rows:
        k, rpm = float(row["tank_pivot.stiffness.xy"]), float(row["rpm"])
        ref = sp.time_constant(sm.with_params(tank_pivot_stiffness=(k, k, 0.0)), rpm).tau_s
        # (the sweep's affine fast path sums A0 + k B: the same matrix to rounding, ~1e-11 in tau)
        assert float(row["tau_s"]) == pytest.approx(ref, rel=1e-9)


@pytest.mark.parametrize("args, expect", [
    (("timeconst", "no_such_model"), "no bundled model"),
    (("timeconst", "missing.urdf"), "no such file"),
    (("timeconst", "triana_pendulum", "--set", "nope.damping=1"), "nope"),
    (("timeconst", "triana_pendulum", "--set", "tank_pivot.mass=1"), "unknown parameter"),
    (("timeconst", "triana_pendulum", "--set", "tank_pivot.damping=-2"), "-2"),
    (("timeconst", "triana_pendulum", "--rpm", "0"), "rpm"),
    (("timeconst", "triana_pendulum", "--rpm", "nan"), "rpm"),
    (("sweep", "triana_pendulum", "--vary", "tank_pivot.damping", "--values", "1:2"), "START:STOP:N"),
    (("sweep", "triana_pendulum", "--vary", "tank_pivot.damping", "--values", "1,x"), "comma list"),
    (("sweep", "triana_pendulum", "--vary", "tank_pivot.damping", "--values", "1,-2,3"), "-2"),
    (("sweep", "triana_pendulum", "--vary", "nope.damping", "--values", "1,2"), "nope"),
    (("sweep", "triana_pendulum", "--vary", "tank_pivot.colour", "--values", "1,2"), "colour"),
    (("sweep", "triana_pendulum", "--vary", "rpm", "--values", "0,60"), "rpm"),
    (("timeconst",), "MODEL"),
])
def test_bad_input_exit_2(tmp_path, args, expect):
    out = tmp_path / "out"
    extra = ("--out", str(out)) if args[0] == "sweep" else ()
    r = run(*args, *extra, cwd=tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert expect in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()  # nothing half-written


def test_help_explains_units():
    for cmd in ((), ("timeconst",), ("sweep",), ("paper",)):
        r = run(*cmd, "--help")
        assert r.returncode == 0 and "rpm" in r.stdout and "N m s/rad" in r.stdout


NUMBER = re.compile(r"\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def check_report(out):
    """report.md opens with its provenance, embeds every figure beside its table, and states every
    number the figures' legends print (kept in each PNG's "Description"); report.html stands alone."""
    report = (out / "report.md").read_text()
    head = report.split("## Summary")[0]
    assert "## Provenance" in head and f"slosh_pin: `{metadata.version('slosh_pin')}`" in head
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    if commit.returncode == 0:
        assert f"git commit: `{commit.stdout.strip()}" in head
    embedded = re.findall(r"^!\[[^\]]+\]\(([^)]+\.png)\)$", report, re.M)
    assert sorted(embedded) == sorted(n for n in paper.OUTPUTS if n.endswith(".png")) and len(embedded) >= 4
    stated = set(NUMBER.findall(report))
    for name in embedded:
        legend = Image.open(out / name).text["Description"]
        assert legend and set(NUMBER.findall(legend)) <= stated, (name, set(NUMBER.findall(legend)) - stated)
    page = (out / "report.html").read_text()
    assert page.count("<img ") == len(embedded) and not re.search(r"""(src|href)=["'](?!data:)""", page)


def test_paper_writes_everything(tmp_path):
    out = tmp_path / "paper"
    r = run("paper", "--out", str(out), "--workers", "2")
    assert r.returncode == 0, r.stderr
    for name in paper.OUTPUTS:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    report = (out / "report.md").read_text()
    # the report's numbers are the engine's
    for name in ("triana_pendulum", "triana_slug", "fuse_burnout"):
        tau = sp.time_constant(sp.load(name), 60).tau_s
        assert f"{tau:.1f}" in report or f"{tau:.2f}" in report, name
    # Fig. 6's tipping stiffness, against the hand derivation of tests/test_stability.py (9.87785)
    assert "k_c = 9.878 N m/rad" in report
    rows = list(csv.DictReader(open(out / "table1.csv")))
    assert [round(float(r["c_F"]), 4) for r in rows] == [12.4657, 14.3836, 16.3014]
    check_report(out)
    # a second run into its own folder is allowed; a folder with the user's files is refused
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    r = run("paper", "--out", str(tmp_path / "mine"))
    assert r.returncode == 2 and "did not write" in r.stderr
    assert (tmp_path / "mine" / "notes.txt").read_text() == "mine"


def test_timeconst_reports_a_tipped_pendulum():
    """Below k_c (9.88 N m/rad at 60 rpm) the pendulum tips over: the answer is about the off-axis pose,
    and the command says so (text and JSON), with the engine's deflection."""
    sm = sp.load("triana_pendulum").with_params(tank_pivot_stiffness=(5.0, 5.0, 0.0))
    eq = sp.linearize(sm, 60).equilibrium
    r = run("timeconst", "triana_pendulum", "--set", "tank_pivot.stiffness=5,5,0")
    assert r.returncode == 0, r.stderr
    assert f"tank_pivot turned {eq.deflection_deg[0]:.4g} deg from neutral" in r.stdout
    r = run("timeconst", "triana_pendulum", "--json")
    assert json.loads(r.stdout)["deflection_deg"] == {}
    r = run("timeconst", "triana_pendulum", "--rpm", "150", "--json")
    assert json.loads(r.stdout)["deflection_deg"]["tank_pivot"] == pytest.approx(
        float(sp.linearize(sp.load("triana_pendulum"), 150).equilibrium.deflection_deg[0]), rel=1e-9)
