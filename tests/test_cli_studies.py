"""The study commands end to end: sweep (grid and Monte Carlo), worst, timeconst --sensitivities; their
files, their refusals, and what a killed sweep leaves behind (issues 12 and 13)."""
import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest

import slosh_pin as sp
from slosh_pin.cli import main
from test_studies import three_tank_urdf


@pytest.fixture(scope="module")
def three(tmp_path_factory):
    p = tmp_path_factory.mktemp("cli_three") / "three_tank.urdf"
    p.write_text(three_tank_urdf())
    return str(p)


def cli(capsys, *args):
    rc = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return rc, out, err


def test_tied_grid_sweep_writes_a_tidy_table(three, tmp_path, capsys):
    rc, out, err = cli(capsys, "sweep", three, "--vary", "pivot_*.damping=2,16", "--vary", "rpm=55,65",
                       "--set", "slug_pivot.damping=4", "--workers", "1", "--out", tmp_path)
    assert rc == 0, err
    rows = list(csv.DictReader(open(tmp_path / "sweep_pivot_ALL-damping_rpm.csv")))
    assert len(rows) == 4 and {"tau_s", "tau_err_s", "frequency_rad_s", "deflection_deg", "error"} <= set(rows[0])
    sm = sp.load(three).set({"slug_pivot.damping": 4.0})
    for r in rows:
        ref = sp.time_constant(sm.set("pivot_*.damping", float(r["pivot_*.damping"])), float(r["rpm"])).tau_s
        assert float(r["tau_s"]) == pytest.approx(ref, rel=1e-9)
    summary = json.loads((tmp_path / "sweep_pivot_ALL-damping_rpm.json").read_text())  # valid JSON: no NaN
    assert summary["minimum"]["tau_s"] == min(float(r["tau_s"]) for r in rows)
    assert f"minimum tau = {summary['minimum']['tau_s']:.6g} s" in out
    # the same study again replaces its own files; a file it did not write is refused before any work
    assert cli(capsys, "sweep", three, "--vary", "pivot_*.damping=2,16", "--vary", "rpm=55,65",
               "--workers", "1", "--out", tmp_path)[0] == 0
    (tmp_path / "sweep_rpm.png").write_text("mine")
    rc, out, err = cli(capsys, "sweep", three, "--vary", "rpm=1e-9", "--out", tmp_path)
    assert rc == 2 and "not written by slosh-pin sweep" in err and (tmp_path / "sweep_rpm.png").read_text() == "mine"


@pytest.mark.parametrize("args, expect", [
    (("--vary", "rpm=50,60", "--vary", "rpm=1,2"), "given twice"),
    (("--vary", "rpm", "--values", "50", "--values", "60"), "no --vary NAME left"),
    (("--vary", "rpm=0:10:5:log"), "log range needs START > 0"),
    (("--vary", "rpm=50,60", "--workers", "-3"), "whole number >= 1"),
    (("--vary", "tank_*.damping=1,2"), "no slosh joint matches 'tank_\\*' \\(slosh joints: pivot_px, pivot_mx"),
    (("--vary", "rpm=50:70:101", "--vary", "pivot_*.damping=1:9:100", "--max-points", "1000"),
     "10,100 points is beyond the limit of 1,000 .*h at"),
    (("--vary", "rpm=50,60", "--precision", "1e-3"), "--precision only applies to --method simulate"),
    (("--vary", "rpm=50,60", "--duration", "5", "--start", "rate"), "--duration, --start only apply to"),
    (("--vary", "rpm=50,60", "--method", "simulate", "--duration", "5", "--precision", "1e-3"), "give one of them"),
])
def test_sweep_refusals(three, tmp_path, capsys, args, expect):
    rc, out, err = cli(capsys, "sweep", three, *args, "--out", tmp_path / "o")
    assert rc == 2 and err.count("\n") == 1
    assert __import__("re").search(expect, err), err


def test_monte_carlo_writes_histogram_and_percentiles(tmp_path, capsys):
    args = ("sweep", "triana_pendulum", "--vary", "tank_pivot.damping=1:20:log", "--vary",
            "tank_pivot.stiffness.xy=normal:54.74:8:30:80", "--samples", "256", "--seed", "3", "--workers", "1")
    rc, out, err = cli(capsys, *args, "--out", tmp_path / "a")
    assert rc == 0, err
    stem = "montecarlo_tank_pivot-damping_tank_pivot-stiffness-xy"
    assert (tmp_path / "a" / f"{stem}.hist.png").stat().st_size > 10_000
    rows = list(csv.DictReader(open(tmp_path / "a" / f"{stem}.csv")))
    assert len(rows) == 256 and "P50 = " in out
    cli(capsys, *args, "--out", tmp_path / "b")
    assert (tmp_path / "a" / f"{stem}.csv").read_text() == (tmp_path / "b" / f"{stem}.csv").read_text()


def test_worst_json(three, capsys):
    rc, out, err = cli(capsys, "worst", three, "--over", "pivot_*.damping=1:8", "--over", "slug_pivot.damping=1:20",
                       "--json")
    assert rc == 0, err
    w = json.loads(out)
    assert list(w) == ["tau_s", "params", "rpm", "evaluations", "on_bound"]
    assert w["on_bound"] == ["pivot_*.damping"] and set(w["params"]) == {"pivot_*.damping", "slug_pivot.damping"}
    sm = sp.load(three).set(w["params"])
    assert w["tau_s"] == pytest.approx(sp.time_constant(sm, 60).tau_s, rel=1e-9)


def test_timeconst_sensitivities_json(three, capsys):
    rc, out, err = cli(capsys, "timeconst", three, "--sensitivities", "--json", "--set", "pivot_*.damping.xy=5")
    assert rc == 0, err
    sens = json.loads(out)["results"][0]["sensitivities"]
    sm = sp.load(three).set("pivot_*.damping.xy", 5.0)
    assert sens == pytest.approx(sp.sensitivities(sm, 60).values, rel=1e-12)
    assert set(sens) == {"pivot_px.stiffness", "pivot_px.damping", "pivot_mx.stiffness", "pivot_mx.damping",
                         "slug_pivot.stiffness", "slug_pivot.damping", "rpm"}


def test_sigterm_stops_a_sweep_and_leaves_nothing(tmp_path):
    """SIGTERM is Ctrl+C: exit 130, no output file, no scratch file, no worker left running."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "slosh_pin.cli", "sweep", "triana_slug", "--method", "simulate",
                             "--vary", "rpm=50:70:2000", "--duration", "2000", "--workers", "2", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(6)
    children = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 130, proc.stderr.read()
    assert list(tmp_path.iterdir()) == []  # not even the --out folder
    time.sleep(1)
    assert children and not [c for c in children if os.path.exists(f"/proc/{c}") and
                             "State:\tZ" not in open(f"/proc/{c}/status").read()]


def test_sweep_and_worst_take_the_fit_options(three, tmp_path, capsys):
    """--precision, --rtol and --start reach every simulated point: each row is the API's own answer
    with those options, bit for bit; from 0.05 deg a precision the runs cannot reach (1e-4: below the
    finite-amplitude allowance there) runs them to the cap and gives other taus than 4e-3, whose rows
    have two standard errors within it; worst refuses them with --method linear."""
    rows = {}
    for prec in ("1e-4", "4e-3"):
        out = tmp_path / prec
        rc, _, err = cli(capsys, "sweep", three, "--vary", "rpm=40,60", "--method", "simulate", "--workers", 1,
                         "--precision", prec, "--rtol", "1e-5", "--start", "rate", "--nutation-deg", "0.05",
                         "--out", out)
        assert rc == 0, err
        (csv_path,) = out.glob("*.csv")
        rows[prec] = list(csv.DictReader(csv_path.open()))
        sm = sp.load(three)
        for r in rows[prec]:
            direct = sp.time_constant(sm, float(r["rpm"]), "simulate", precision=float(prec), rtol=1e-5,
                                      start="rate", nutation_deg=0.05)
            assert float(r["tau_s"]) == direct.tau_s and float(r["tau_err_s"]) == direct.tau_err_s
    for r in rows["4e-3"]:
        assert 2 * float(r["tau_err_s"]) <= 4e-3 * abs(float(r["tau_s"])) * 1.0001
    assert all(a["tau_s"] != b["tau_s"] for a, b in zip(rows["1e-4"], rows["4e-3"]))
    rc, _, err = cli(capsys, "worst", three, "--over", "rpm=40:60", "--start", "mode")
    assert rc == 2 and "--start only applies to --method simulate" in err
