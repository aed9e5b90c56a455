"""``slosh-pin paper``: reproduce London (2001) on the bundled models; tables, figures, report.md.

Every slosh_pin number is computed here; the paper's values appear only in the "paper" columns.
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from . import builder, load
from .equilibrium import potential_curvature
from .errors import SloshModelError
from .fit import fit_time_constant
from .flatley import flatley_damping, flatley_tau_min
from .simulate import simulate
from .slug2body import simulate_slug_2body
from .spin import stack_axes
from .sweep import minimum, sweep, write_csv
from .tank import fill_fraction, slug_inertia
from .timeconst import time_constant
from .units import rpm_to_rad_s

PAPER = {
    "table1": {52: (12.4658, 134.21), 60: (14.3836, 116.32), 68: (16.3014, 102.63)},
    "table2": {"fuse_prefire": (2126.0, 2164.0), "fuse_burnout": (1058.0, 1065.0),
               "fuse_separation": (826.0, 830.0)},
    "slug_60": 116.32, "pendulum_60": 1681.0, "fig5_min": 1043.0, "fill": 0.689,
}
MARKER = "<!-- written by slosh-pin paper -->"


def _diff(ours: float, paper: float) -> str:
    return f"{100.0 * (ours - paper) / paper:+.2f}%"


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(plt, fig, ax, path: Path) -> None:
    """Grid, legend, layout, write the PNG, free the figure."""
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _variant(tmp: Path, name: str, text: str):
    p = tmp / f"{name}.urdf"
    p.write_text(text)
    return load(p, name=name)


def compute(out: Path, progress: bool = False, workers: int | None = None) -> dict:
    """Run the whole study, writing CSVs and PNGs into ``out``; return every number of the report."""
    plt = _plt()
    res: dict = {}
    pend, slug = load("triana_pendulum"), load("triana_slug")
    ax = stack_axes(slug)
    i_t, i_s = ax.i_transverse[0], ax.i_spin
    i_ss = slug_inertia(builder.TRIANA_PROPELLANT, builder.TRIANA_TANK_RADIUS)
    res["fill"] = fill_fraction(builder.TRIANA_PROPELLANT, 1000.0, builder.TRIANA_TANK_RADIUS)

    # Table 1: Flatley at 52/60/68 rpm, and the exact model's tau at that damping
    t1 = []
    for rpm in (52, 60, 68):
        w = rpm_to_rad_s(rpm)
        c_f = flatley_damping(i_ss, i_s, i_t, w)
        t1.append({"rpm": rpm, "c_F": c_f, "tau_min": flatley_tau_min(i_ss, i_s, i_t, w),
                   "tau_linear": time_constant(slug.with_params(slug_pivot_damping=c_f), rpm).tau_s})
    res["table1"] = t1
    write_csv(t1, out / "table1.csv")

    # Table 2: FUSE, both methods
    t2 = []
    for name in PAPER["table2"]:
        sm = load(name)
        lin = time_constant(sm, 60, "linear")
        sim = time_constant(sm, 60, "simulate", progress=progress)
        t2.append({"model": name, "i_spin": stack_axes(sm).i_spin, "i_t": stack_axes(sm).i_transverse[0],
                   "tau_linear": lin.tau_s, "tau_simulate": sim.tau_s})
    res["table2"] = t2
    write_csv(t2, out / "table2.csv")

    # Triana slug and pendulum at 60 rpm, both methods
    res["slug_60"] = {m: time_constant(slug, 60, m, progress=progress).tau_s for m in ("linear", "simulate")}
    res["pendulum_60"] = {m: time_constant(pend, 60, m, progress=progress).tau_s for m in ("linear", "simulate")}

    # Fig. 4: nutation growth, slug (max dissipation) vs pendulum, 60 rpm, semilog with fits
    h_slug = simulate(slug, 60, duration=300.0, progress=progress)
    h_pend = simulate(pend, 60, duration=1500.0, stop_growth=None, progress=progress)
    fig, axp = plt.subplots(figsize=(7, 4.5))
    for h, label in ((h_slug, "spherical slug, c_F"), (h_pend, "3-DOF pendulum")):
        f = fit_time_constant(h.t, h.nutation)
        axp.semilogy(h.t, h.nutation_deg, label=f"{label}: tau = {f.tau_s:.1f} s")
        tt = np.array([f.t_start, f.t_end])
        axp.semilogy(tt, np.degrees(f.theta0 * np.exp(tt / f.tau_s)), "k--", lw=0.8)
    axp.set(xlabel="time, s", ylabel="nutation angle, deg", title="Fig. 4: Triana at 60 rpm (fits dashed)")
    _save(plt, fig, axp, out / "fig4_slug_vs_pendulum.png")
    write_csv([{"t_s": t, "nutation_deg": n} for t, n in zip(h_pend.t, h_pend.nutation_deg)],
              out / "fig4_pendulum_history.csv")
    write_csv([{"t_s": t, "nutation_deg": n} for t, n in zip(h_slug.t, h_slug.nutation_deg)],
              out / "fig4_slug_history.csv")

    # Fig. 3: general model vs the 2-body slug equations (2b), (2c) at 68 rpm, c_F(68)
    w68 = rpm_to_rad_s(68)
    c68 = flatley_damping(i_ss, i_s, i_t, w68)
    h_gen = simulate(slug.with_params(slug_pivot_damping=c68), 68, duration=230.0, stop_growth=None,
                     progress=progress)
    t2b, n2b = simulate_slug_2body(ax.inertia, i_ss, c68, w68, 1.0, 230.0, spin_axis=ax.spin,
                                   transverse_axis=ax.transverse)
    res["fig3"] = {"general": fit_time_constant(h_gen.t, h_gen.nutation).tau_s,
                   "two_body": fit_time_constant(t2b, n2b).tau_s,
                   "max_angle_difference_deg": float(np.max(np.abs(
                       np.interp(t2b, h_gen.t, h_gen.nutation_deg) - np.degrees(n2b))))}
    fig, axp = plt.subplots(figsize=(7, 4.5))
    axp.plot(h_gen.t, h_gen.nutation_deg, label=f"general model (Pinocchio): tau = {res['fig3']['general']:.2f} s")
    axp.plot(t2b, np.degrees(n2b), "--", label=f"2-body eqs (2b),(2c): tau = {res['fig3']['two_body']:.2f} s")
    axp.set(xlabel="time, s", ylabel="nutation angle, deg", title="Fig. 3: spherical slug at 68 rpm, c_F")
    _save(plt, fig, axp, out / "fig3_general_vs_2body.png")

    # Fig. 5: tau vs pivot damping (linear), minimum; a few simulate points as a check
    rows = sweep(pend, {"tank_pivot.damping": "0.5:100:200:log"}, workers=workers, progress=progress)
    write_csv(rows, out / "fig5_damping.csv")
    mn = minimum(rows)
    c_min = mn["tank_pivot.damping"]
    sim_pts = sweep(pend, {"tank_pivot.damping": [1.0, 4.569, c_min, 40.0]}, method="simulate",
                    workers=workers, duration=400.0, progress=progress)
    write_csv(sim_pts, out / "fig5_damping_simulate.csv")
    res["fig5"] = {"min_tau": mn["tau_s"], "c_at_min": c_min,
                   "simulate_at_min": sim_pts[2]["tau_s"]}
    fig, axp = plt.subplots(figsize=(7, 4.5))
    axp.semilogx([r["tank_pivot.damping"] for r in rows], [r["tau_s"] for r in rows], label="linear")
    axp.semilogx([r["tank_pivot.damping"] for r in sim_pts], [r["tau_s"] for r in sim_pts], "o",
                 label="simulate + fit")
    axp.plot([c_min], [mn["tau_s"]], "kv", label=f"minimum {mn['tau_s']:.0f} s at c = {c_min:.2f} N m s/rad")
    axp.axvline(4.569, color="gray", ls=":", label="nominal c = 4.569")
    axp.set(xlabel="pivot damping c, N m s/rad", ylabel="time constant, s", ylim=(0, 6000),
            title="Fig. 5: Triana pendulum, 60 rpm")
    _save(plt, fig, axp, out / "fig5_damping.png")

    # Fig. 6: tau vs pivot stiffness: 3-DOF; swirl locked (stiff z); near-zero pendulum spin inertia
    with tempfile.TemporaryDirectory() as td:
        no_swirl = _variant(Path(td), "pendulum_small_spin_inertia", builder.triana_pendulum(pendulum_spin=1e-6))
        ks = "5:200:60:log"
        curves = {
            "3-DOF (nominal)": sweep(pend, {"tank_pivot.stiffness.xy": ks}, workers=workers, progress=progress),
            "swirl locked (k_z = 1e4 N m/rad)": sweep(pend, {"tank_pivot.stiffness.xy": ks},
                                                      fixed={"tank_pivot.stiffness.z": 1e4}, workers=workers, progress=progress),
            "pendulum spin inertia ~ 0": sweep(no_swirl, {"tank_pivot.stiffness.xy": ks}, workers=1),
        }
        res["fig6"] = {k: float(np.interp(54.74, [r["tank_pivot.stiffness.xy"] for r in v],
                                          [r["tau_s"] for r in v])) for k, v in curves.items()}
        # below k_c the on-axis pendulum tips over (README, "Spin stability"); V_w'' = k - k_c in tilt
        res["fig6_critical_k"], res["fig6_critical_k_small_spin"] = (
            float(-potential_curvature(m.with_params(tank_pivot_stiffness=(0.0, 0.0, 0.0)), w=2 * np.pi).min())
            for m in (pend, no_swirl))
        res["fig6_min"] = minimum(curves["3-DOF (nominal)"])
        res["fig6_exact"] = {
            "3-DOF (nominal)": res["pendulum_60"]["linear"],
            "swirl locked (k_z = 1e4 N m/rad)": time_constant(
                pend.with_params(tank_pivot_stiffness=(54.74, 54.74, 1e4)), 60).tau_s,
            "pendulum spin inertia ~ 0": time_constant(no_swirl, 60).tau_s}
        # sensitivity to the paper's ambiguous choices (linear, 60 rpm)
        share = builder.TRIANA_IO / builder.TRIANA_PROPELLANT * builder.TRIANA_M2
        variants = {
            "literal (transverse 0, spin Io m2/M, pivot below centre)": {},
            "pendulum transverse = Io m2/M": {"pendulum_transverse": share},
            "pendulum transverse = Io m2/M / 2 (thin disc)": {"pendulum_transverse": share / 2},
            "pivot h1 above the tank centre": {"pivot_above": True},
            "pendulum spin inertia 0 (all Io to fixed mass)": {"pendulum_spin": 1e-9},
            "pendulum spin inertia = Io": {"pendulum_spin": builder.TRIANA_IO},
        }
        sens = []
        for label, kw in variants.items():
            sm = _variant(Path(td), "variant", builder.triana_pendulum(**kw))
            rows_c = sweep(sm, {"tank_pivot.damping": "0.5:100:120:log"}, workers=1)
            sens.append({"variant": label, "tau_nominal": time_constant(sm, 60).tau_s,
                         "tau_min_over_damping": minimum(rows_c)["tau_s"]})
    res["sensitivity"] = sens
    write_csv(sens, out / "sensitivity.csv")
    fig, axp = plt.subplots(figsize=(7, 4.5))
    for label, v in curves.items():
        write_csv(v, out / f"fig6_{label.split()[0].lower().replace('-', '')}.csv")
        axp.loglog([r["tank_pivot.stiffness.xy"] for r in v], [r["tau_s"] for r in v], label=label)
    axp.axvline(54.74, color="gray", ls=":", label="nominal k = 54.74")
    axp.axvline(res["fig6_critical_k"], color="red", ls="--",
                label=f"k_c = {res['fig6_critical_k']:.2f}: below it the pendulum tips off axis")
    axp.axvline(res["fig6_critical_k_small_spin"], color="green", ls="--",
                label=f"k_c = {res['fig6_critical_k_small_spin']:.2f} for spin inertia ~ 0")
    axp.set(xlabel="pivot stiffness k (x, y), N m/rad", ylabel="time constant, s",
            title="Fig. 6: Triana pendulum, 60 rpm")
    _save(plt, fig, axp, out / "fig6_stiffness.png")

    # tau vs spin rate
    rpms = "30:90:61"
    sr = {"pendulum": sweep(pend, {"rpm": rpms}, workers=workers, progress=progress),
          "slug, c fixed at c_F(60 rpm)": sweep(slug, {"rpm": rpms}, workers=workers, progress=progress)}
    wr = np.linspace(30, 90, 61)
    flat = [flatley_tau_min(i_ss, i_s, i_t, rpm_to_rad_s(r)) for r in wr]
    fig, axp = plt.subplots(figsize=(7, 4.5))
    for label, v in sr.items():
        write_csv(v, out / f"spin_rate_{label.split(',')[0]}.csv")
        axp.semilogy([r["rpm"] for r in v], [r["tau_s"] for r in v], label=label)
    axp.semilogy(wr, flat, "--", label="Flatley tau_min (c = c_F(w))")
    axp.set(xlabel="spin rate, rpm", ylabel="time constant, s", title="Time constant vs spin rate")
    _save(plt, fig, axp, out / "spin_rate.png")
    res["spin_rate"] = {k: {r["rpm"]: r["tau_s"] for r in v if r["rpm"] in (52.0, 60.0, 68.0)}
                        for k, v in sr.items()}
    return res


def report(res: dict) -> str:
    """report.md text: each table as paper value | slosh_pin value | difference."""
    p = PAPER
    L = [MARKER, "# slosh_pin reproduction of London (2001)", "",
         "All slosh_pin values computed by `slosh-pin paper`; paper values from the paper.", "",
         "## Summary", "", summary_table(table_rows(res)), "",
         f"Fill fraction (145 kg, 28-in tank, 1000 kg/m^3): paper {p['fill']} | slosh_pin "
         f"{res['fill']:.4f} | {_diff(res['fill'], p['fill'])}", "",
         "## Table 1: Flatley maximum-dissipation slug (Triana)", "",
         "| rpm | c_F paper (N m s) | c_F slosh_pin | diff | tau_min paper (s) | tau_min slosh_pin | diff "
         "| exact linear tau at c_F (s) |", "|---|---|---|---|---|---|---|---|"]
    for r in res["table1"]:
        cp, tp = p["table1"][r["rpm"]]
        L.append(f"| {r['rpm']} | {cp} | {r['c_F']:.4f} | {_diff(r['c_F'], cp)} | {tp} | "
                 f"{r['tau_min']:.2f} | {_diff(r['tau_min'], tp)} | {r['tau_linear']:.2f} |")
    L += ["", "## Table 2: FUSE, spherical slug, 60 rpm", "",
          "| configuration | Houghton (s) | paper general model (s) | slosh_pin linear | diff | "
          "slosh_pin simulate | diff |", "|---|---|---|---|---|---|---|"]
    for r in res["table2"]:
        hough, gen = p["table2"][r["model"]]
        L.append(f"| {r['model']} | {hough:g} | {gen:g} | {r['tau_linear']:.1f} | "
                 f"{_diff(r['tau_linear'], gen)} | {r['tau_simulate']:.1f} | {_diff(r['tau_simulate'], gen)} |")
    L += ["", "FUSE's slug inertia is not in the paper: it is recovered from Houghton's time constants "
          f"(I_ss = {builder.fuse_slug_inertia():.4f} kg m^2), so the Houghton column is matched by "
          "construction and the general-model column is the independent comparison.", "",
          "## Triana at 60 rpm", "", "| case | paper (s) | slosh_pin linear | diff | slosh_pin simulate | diff |",
          "|---|---|---|---|---|---|"]
    for key, label in (("slug_60", "spherical slug, c_F"), ("pendulum_60", "3-DOF pendulum, nominal")):
        r = res[key]
        L.append(f"| {label} | {p[key]:g} | {r['linear']:.2f} | {_diff(r['linear'], p[key])} | "
                 f"{r['simulate']:.2f} | {_diff(r['simulate'], p[key])} |")
    f5 = res["fig5"]
    L.append(f"| pendulum, worst damping (Fig. 5 minimum) | {p['fig5_min']:g} | {f5['min_tau']:.2f} | "
             f"{_diff(f5['min_tau'], p['fig5_min'])} | {f5['simulate_at_min']:.2f} | "
             f"{_diff(f5['simulate_at_min'], p['fig5_min'])} |")
    L += ["", f"Fig. 5 minimum at c = {f5['c_at_min']:.3f} N m s/rad (nominal 4.569).", "",
          "## Fig. 3: general model vs 2-body slug equations (68 rpm, c_F)", "",
          f"general model (Pinocchio) tau = {res['fig3']['general']:.3f} s; 2-body equations (2b),(2c) "
          f"tau = {res['fig3']['two_body']:.3f} s; largest nutation difference over the run "
          f"{res['fig3']['max_angle_difference_deg']:.2e} deg.", "",
          "## Fig. 6: stiffness and swirl (60 rpm, nominal k = 54.74 N m/rad)", "",
          "| case | tau at nominal k (s) |", "|---|---|"]
    for k, v in res["fig6_exact"].items():
        L.append(f"| {k} | {v:.1f} |")
    L += ["", "The paper reports that suppressing swirl gives somewhat less dissipation, confirmed by "
          "near-zero pendulum spin inertia. slosh_pin agrees for near-zero spin inertia (longer tau). "
          "Locking the swirl axis with a stiff z spring changes nothing here: for a pendulum on the spin "
          "axis, swirl about the pendulum's own axis decouples from the transverse (nutation) motion at "
          "first order, so the linear time constant is the same to "
          f"{abs(res['fig6_exact']['swirl locked (k_z = 1e4 N m/rad)'] / res['fig6_exact']['3-DOF (nominal)'] - 1):.1e} "
          "relative. This is where our model and the paper's remark differ.", "",
          f"Lower stiffness gives a shorter tau, as the paper says, down to k_c = {res['fig6_critical_k']:.3f} "
          "N m/rad: below it the spring is weaker than the centrifugal pull of the pendulum's own tilt, the "
          "on-axis pose tips over, and the points there are about the off-axis pose the pendulum settles "
          f"into (README, \"Spin stability\"), where tau rises again. The 3-DOF curve's minimum: "
          f"{res['fig6_min']['tau_s']:.1f} s at k = {res['fig6_min']['tank_pivot.stiffness.xy']:.2f} N m/rad. "
          f"With near-zero pendulum spin inertia k_c = {res['fig6_critical_k_small_spin']:.2f} N m/rad.", "",
          "## Sensitivity to the paper's ambiguous choices (linear, 60 rpm)", "",
          "| variant | tau nominal c (s) | min over damping (s) |", "|---|---|---|"]
    for r in res["sensitivity"]:
        L.append(f"| {r['variant']} | {r['tau_nominal']:.1f} | {r['tau_min_over_damping']:.1f} |")
    L += ["", "## Time constant vs spin rate (linear)", "", "| rpm | pendulum (s) | slug, c = c_F(60) (s) |",
          "|---|---|---|"]
    for rpm in (52.0, 60.0, 68.0):
        L.append(f"| {rpm:g} | {res['spin_rate']['pendulum'][rpm]:.1f} | "
                 f"{res['spin_rate']['slug, c fixed at c_F(60 rpm)'][rpm]:.2f} |")
    L += ["", "Figures: fig3_general_vs_2body.png, fig4_slug_vs_pendulum.png, fig5_damping.png, "
          "fig6_stiffness.png, spin_rate.png; data in the CSV files beside them.", ""]
    return "\n".join(L)


OUTPUTS = ("report.md", "table1.csv", "table2.csv", "fig3_general_vs_2body.png", "fig4_slug_vs_pendulum.png",
           "fig4_pendulum_history.csv", "fig4_slug_history.csv", "fig5_damping.csv",
           "fig5_damping_simulate.csv", "fig5_damping.png", "fig6_3dof.csv", "fig6_swirl.csv",
           "fig6_pendulum.csv", "fig6_stiffness.png", "sensitivity.csv", "spin_rate.png",
           "spin_rate_pendulum.csv", "spin_rate_slug.csv")


def run(out: str | Path, progress: bool = False, workers: int | None = None) -> dict:
    """Write everything into ``out`` atomically: computed in a scratch folder, moved in at the end, so
    a failure leaves no partial report. Refuses a non-empty folder it did not write."""
    out = Path(out)
    if out.exists():
        if not out.is_dir():
            raise SloshModelError(f"--out {out}: exists and is not a directory")
        foreign = [p.name for p in out.iterdir() if p.name not in OUTPUTS]
        report_md = out / "report.md"
        if foreign or (report_md.exists() and MARKER not in report_md.read_text(errors="replace")):
            raise SloshModelError(f"--out {out}: folder holds files slosh-pin paper did not write "
                                  f"({', '.join(sorted(foreign)[:3]) or 'report.md'}): choose another")
    out.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=".paper-", dir=out.parent))
    try:
        res = compute(scratch, progress=progress, workers=workers)
        (scratch / "report.md").write_text(report(res))
        missing = [n for n in OUTPUTS if not (scratch / n).is_file()]
        if missing:
            raise RuntimeError(f"paper: outputs not written: {missing}")
        out.mkdir(exist_ok=True)
        for n in OUTPUTS:
            shutil.move(str(scratch / n), str(out / n))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return res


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
    rows.append(("Triana slug, c_F, 60 rpm (s), linear", PAPER["slug_60"], res["slug_60"]["linear"]))
    rows.append(("Triana slug, c_F, 60 rpm (s), simulate", PAPER["slug_60"], res["slug_60"]["simulate"]))
    rows.append(("Triana pendulum, 60 rpm (s), linear", PAPER["pendulum_60"], res["pendulum_60"]["linear"]))
    rows.append(("Triana pendulum, 60 rpm (s), simulate", PAPER["pendulum_60"], res["pendulum_60"]["simulate"]))
    rows.append(("Fig. 5 minimum over damping (s), linear", PAPER["fig5_min"], res["fig5"]["min_tau"]))
    return rows
