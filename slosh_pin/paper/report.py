"""``report.md`` (and a self-contained ``report.html``): provenance, then each table of the paper
against slosh_pin with its figure beside it.

Every slosh_pin number comes from :func:`slosh_pin.paper.compute.compute`; the paper's values appear
only in the "paper" columns (:data:`PAPER`).
"""
from __future__ import annotations

import platform
import shlex
import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin

from .. import stacks
from ..timeconst import NUTATION_DEG
from .compute import NOMINAL, SLUG_RATE, SWIRL_LOCKED

PAPER = {
    "table1": {52: (12.4658, 134.21), 60: (14.3836, 116.32), 68: (16.3014, 102.63)},
    "table2": {"fuse_prefire": (2126.0, 2164.0), "fuse_burnout": (1058.0, 1065.0),
               "fuse_separation": (826.0, 830.0)},
    "slug_60": 116.32, "pendulum_60": 1681.0, "fig5_min": 1043.0, "fill": 0.689,
}
MARKER = "<!-- written by slosh-pin paper -->"
PACKAGE_DIR = Path(__file__).resolve().parent.parent


def _diff(ours: float, paper: float) -> str:
    return f"{100.0 * (ours - paper) / paper:+.2f}%"


def _git(*args: str) -> str | None:
    try:
        r = subprocess.run(["git", "-C", str(PACKAGE_DIR), *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def git_commit() -> str:
    """The commit of the slosh_pin checkout this package runs from, or why there is none."""
    top = _git("rev-parse", "--show-toplevel")
    if top is None or Path(top).resolve() != PACKAGE_DIR.parent:
        return "not available (slosh_pin is not running from a git checkout)"
    commit = _git("rev-parse", "HEAD") or "unknown"
    dirty = _git("status", "--porcelain", "--untracked-files=no")
    return commit + (" (with uncommitted changes)" if dirty else "")


def provenance(argv: list[str] | None = None) -> dict[str, str]:
    """What produced a report: versions, commit, date (UTC) and the command line."""
    try:
        version = metadata.version("slosh_pin")
    except metadata.PackageNotFoundError:
        version = "unknown (not installed)"
    return {"slosh_pin": version, "git commit": git_commit(), "pin (Pinocchio)": pin.__version__,
            "numpy": np.__version__, "Python": platform.python_version(),
            "date (UTC)": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "command": _command(sys.argv if argv is None else argv)}


def _command(argv: list[str]) -> str:
    """The command line, its program named without the local folder it was run from (a package's
    ``__main__.py`` as ``python -m PACKAGE``)."""
    if not argv:
        return ""
    prog = Path(argv[0])
    if prog.name == "__main__.py" and prog.resolve().parent.is_relative_to(PACKAGE_DIR):
        package = ".".join(prog.resolve().parent.relative_to(PACKAGE_DIR.parent).parts)
        return shlex.join(["python", "-m", package, *argv[1:]])
    return shlex.join([prog.name, *argv[1:]])


def _table(header: list[str], rows: list[list]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + \
        ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]


def _figure(caption: str, name: str) -> list[str]:
    return [f"![{caption}]({name})", ""]


def _head(res: dict, prov: dict) -> list[str]:
    p = PAPER
    return [MARKER, "", "# slosh_pin reproduction of London (2001)", "", "## Provenance", "",
            *[f"- {k}: `{v}`" for k, v in prov.items()], "",
            "All slosh_pin values computed by `slosh-pin paper`; paper values from the paper.", "",
            "## Summary", "", summary_table(table_rows(res)), "",
            f"Fill fraction (145 kg, 28-in tank, 1000 kg/m^3): paper {p['fill']} | slosh_pin "
            f"{res['fill']:.4f} | {_diff(res['fill'], p['fill'])}", ""]


def _tables_1_2(res: dict) -> list[str]:
    t1 = [[r["rpm"], PAPER["table1"][r["rpm"]][0], f"{r['c_F']:.4f}", _diff(r["c_F"], PAPER["table1"][r["rpm"]][0]),
           PAPER["table1"][r["rpm"]][1], f"{r['tau_min']:.2f}", _diff(r["tau_min"], PAPER["table1"][r["rpm"]][1]),
           f"{r['tau_linear']:.2f}"] for r in res["table1"]]
    t2 = []
    for r in res["table2"]:
        hough, gen = PAPER["table2"][r["model"]]
        t2.append([r["model"], f"{hough:g}", f"{gen:g}", f"{r['tau_linear']:.1f}", _diff(r["tau_linear"], gen),
                   f"{r['tau_simulate']:.1f}", _diff(r["tau_simulate"], gen)])
    return ["## Table 1: Flatley maximum-dissipation slug (Triana)", "",
            *_table(["rpm", "c_F paper (N m s)", "c_F slosh_pin", "diff", "tau_min paper (s)",
                     "tau_min slosh_pin", "diff", "exact linear tau at c_F (s)"], t1), "",
            "## Table 2: FUSE, spherical slug, 60 rpm", "",
            *_table(["configuration", "Houghton (s)", "paper general model (s)", "slosh_pin linear", "diff",
                     "slosh_pin simulate", "diff"], t2), "",
            "FUSE's slug inertia is not in the paper: it is recovered from Houghton's time constants "
            f"(I_ss = {stacks.fuse_slug_inertia():.4f} kg m^2), so the Houghton column is matched by "
            "construction and the general-model column is the independent comparison.", ""]


def _triana(res: dict) -> list[str]:
    rows = []
    for key, label in (("slug_60", "spherical slug, c_F"), ("pendulum_60", "3-DOF pendulum, nominal")):
        r = res[key]
        rows.append([label, f"{PAPER[key]:g}", f"{r['linear']:.2f}", _diff(r["linear"], PAPER[key]),
                     f"{r['simulate']:.2f}", _diff(r["simulate"], PAPER[key])])
    f5, f4 = res["fig5"], res["fig4"]
    rows.append(["pendulum, worst damping (Fig. 5 minimum)", f"{PAPER['fig5_min']:g}", f"{f5['min_tau']:.2f}",
                 _diff(f5["min_tau"], PAPER["fig5_min"]), f"{f5['simulate_at_min']:.2f}",
                 _diff(f5["simulate_at_min"], PAPER["fig5_min"])])
    fits = [[label, f"{w[0]:.0f}-{w[1]:.0f}", f"{f4[key]:.2f}"] for key, label, w in (
        ("slug", "spherical slug, c_F, from 1 deg until 10x", res["fig4_windows"]["slug"]),
        ("pendulum", "3-DOF pendulum, from 1 deg", res["fig4_windows"]["pendulum"]),
        ("pendulum_long", "3-DOF pendulum, run continued (longer window)", res["fig4_windows"]["pendulum_long"]))]
    return ["## Triana at 60 rpm (Fig. 4)", "",
            *_table(["case", "paper (s)", "slosh_pin linear", "diff", "slosh_pin simulate", "diff"], rows), "",
            "The fits drawn in Fig. 4:", "", *_table(["run", "fit window (s)", "tau (s)"], fits), "",
            f"The simulate column above is the default run: started on the nutation mode at {NUTATION_DEG:g} deg, "
            "its energy nutation fitted and the run stopped once two standard errors are within 0.1% (a few "
            "seconds). Fig. 4 draws runs "
            "from 1 deg fitted the paper's way, a line through log of the nutation angle; at 1 deg the "
            "growth rate carries a finite-amplitude part, O(theta^2) (docs, \"Validation\"). The longer window "
            f"gives a longer tau ({f4['pendulum_long']:.2f} s against {f4['pendulum']:.2f} s): the pivot's "
            "rotation-vector spring stiffens as the free swirl angle drifts under coning, a second-order "
            "effect of the specified spring law (docs, \"Validation\"); the linear tau "
            f"({res['pendulum_60']['linear']:.2f} s) is the small-angle limit.", "",
            *_figure("Fig. 4: nutation growth at 60 rpm, slug vs pendulum, with the fits of the table above",
                     "fig4_slug_vs_pendulum.png")]


def _fig5(res: dict) -> list[str]:
    f5 = res["fig5"]
    pts = [[f"{c:.3f}", f"{tau:.2f}"] for c, tau in f5["simulate"].items()]
    return ["## Fig. 5: time constant over pivot damping (Triana pendulum, 60 rpm)", "",
            f"Linear minimum {f5['min_tau']:.2f} s at c = {f5['c_at_min']:.3f} N m s/rad (nominal "
            f"{stacks.TRIANA_C:g}; paper {PAPER['fig5_min']:g} s). Simulate-and-fit points (400 s runs):", "",
            *_table(["c (N m s/rad)", "simulate + fit tau (s)"], pts), "",
            *_figure("Fig. 5: tau over pivot damping, linear curve and simulate-and-fit points", "fig5_damping.png")]


def _fig3(res: dict) -> list[str]:
    f3 = res["fig3"]
    return ["## Fig. 3: general model vs 2-body slug equations (68 rpm, c_F)", "",
            *_table(["model", "tau (s)"], [["general model (Pinocchio)", f"{f3['general']:.3f}"],
                                           ["2-body equations (2b),(2c)", f"{f3['two_body']:.3f}"]]), "",
            f"Largest nutation difference over the run {f3['max_angle_difference_deg']:.2e} deg: the two "
            "curves coincide (the 2-body curve is drawn dashed over the general model's wide line).", "",
            *_figure("Fig. 3: general model vs the 2-body slug equations, 68 rpm", "fig3_general_vs_2body.png")]


def _fig6(res: dict) -> list[str]:
    rows = [[k, f"{v:.1f}"] for k, v in res["fig6_exact"].items()]
    mn = res["fig6_min"]
    return [f"## Fig. 6: stiffness and swirl (60 rpm, nominal k = {stacks.TRIANA_K:g} N m/rad)", "",
            *_table(["case", "tau at nominal k (s)"], rows), "",
            "The paper reports that suppressing swirl gives somewhat less dissipation, confirmed by near-zero "
            "pendulum spin inertia. slosh_pin agrees for near-zero spin inertia (longer tau). Locking the swirl "
            "axis with a stiff z spring changes nothing here: for a pendulum on the spin axis, swirl about the "
            "pendulum's own axis decouples from the transverse (nutation) motion at first order, so the linear "
            f"time constant is the same to {res['fig6_swirl_locked_rel']:.1e} relative at nominal k, and to "
            f"{res['fig6_swirl_locked_above_kc']:.0e} at every stiffness above k_c: in the figure the "
            f"\"{SWIRL_LOCKED}\" curve (dashed, markers) lies on the \"{NOMINAL}\" one (wide line). This is "
            "where our model and the paper's remark differ. Below k_c, where the pendulum hangs off the axis, "
            f"locking the swirl does lengthen tau ({100 * res['fig6_swirl_locked_rel_low']:+.1f}% at "
            f"k = {res['fig6_swirl_locked_k_low']:g} N m/rad), and the two curves part.", "",
            f"Lower stiffness gives a shorter tau, as the paper says, down to k_c = {res['fig6_critical_k']:.3f} "
            "N m/rad: below it the spring is weaker than the centrifugal pull of the pendulum's own tilt, the "
            "on-axis pose tips over, and the points there are about the off-axis pose the pendulum settles "
            "into (docs, \"Spin stability\"), where tau rises again. The 3-DOF curve's minimum: "
            f"{mn['tau_s']:.1f} s at k = {mn['tank_pivot.stiffness.xy']:.2f} N m/rad. "
            f"With near-zero pendulum spin inertia k_c = {res['fig6_critical_k_small_spin']:.2f} N m/rad.", "",
            *_figure("Fig. 6: tau over pivot stiffness, with the tipping stiffness k_c", "fig6_stiffness.png")]


def _rest(res: dict) -> list[str]:
    sens = [[r["variant"], f"{r['tau_nominal']:.1f}", f"{r['tau_min_over_damping']:.1f}"] for r in res["sensitivity"]]
    sr = res["spin_rate"]
    rates = [[f"{rpm:g}", f"{sr['pendulum'][rpm]:.1f}", f"{sr[SLUG_RATE][rpm]:.2f}"] for rpm in (52.0, 60.0, 68.0)]
    return ["## Sensitivity to the paper's ambiguous choices (linear, 60 rpm)", "",
            *_table(["variant", "tau nominal c (s)", "min over damping (s)"], sens), "",
            "## Time constant vs spin rate (linear)", "",
            *_table(["rpm", "pendulum (s)", "slug, c = c_F(60) (s)"], rates), "",
            *_figure("Time constant over spin rate: pendulum, slug at fixed damping, Flatley's tau_min",
                     "spin_rate.png"),
            "Data for every figure in the CSV files beside this report.", ""]


def report(res: dict, prov: dict) -> str:
    """report.md text: provenance, then each table as paper | slosh_pin | difference, with its figure."""
    parts = (_head(res, prov), _tables_1_2(res), _triana(res), _fig5(res), _fig3(res), _fig6(res), _rest(res))
    return "\n".join(line for part in parts for line in part)


def _decimals(paper: float) -> int:
    text = f"{paper:g}"
    return len(text.split(".")[1]) + 1 if "." in text else 2


def summary_table(rows: list[tuple[str, float, float]]) -> str:
    """Markdown summary table (the README's): ours to one more decimal than the paper prints."""
    lines = ["| quantity | paper | slosh_pin | difference |", "|---|---|---|---|"]
    for name, p, ours in rows:
        lines.append(f"| {name} | {p:g} | {ours:.{_decimals(p)}f} | {_diff(ours, p)} |")
    return "\n".join(lines)


def table_rows(res: dict) -> list[tuple[str, float, float]]:
    """(quantity, paper, slosh_pin) for the README summary table."""
    rows = [("fill fraction, 145 kg in the 28-in tank", PAPER["fill"], res["fill"])]
    for r in res["table1"]:
        rows.append((f"Table 1 c_F at {r['rpm']} rpm (N m s/rad)", PAPER["table1"][r["rpm"]][0], r["c_F"]))
        rows.append((f"Table 1 tau_min at {r['rpm']} rpm (s)", PAPER["table1"][r["rpm"]][1], r["tau_min"]))
    for r in res["table2"]:
        rows.append((f"Table 2 {r['model']} (s), linear", PAPER["table2"][r["model"]][1], r["tau_linear"]))
    for key, label in (("slug_60", "Triana slug, c_F, 60 rpm"), ("pendulum_60", "Triana pendulum, 60 rpm")):
        for m in ("linear", "simulate"):
            rows.append((f"{label} (s), {m}", PAPER[key], res[key][m]))
    rows.append(("Fig. 5 minimum over damping (s), linear", PAPER["fig5_min"], res["fig5"]["min_tau"]))
    return rows
