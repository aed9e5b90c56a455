"""The paper's figures as PNG bytes, drawn from :func:`slosh_pin.paper.compute.compute`'s data.

Every number a legend prints is one the report's tables state, in the same digits. Curves that
coincide are drawn so both show (dashed over solid, with markers).
"""
from __future__ import annotations

import io

import numpy as np

from .. import stacks
from .compute import NOMINAL, SMALL_SPIN, SWIRL_LOCKED

DPI = 120


def _plt():
    # matplotlib is heavy (0.3-0.5 s): imported only when a figure is drawn
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _png(plt, fig, ax) -> bytes:
    """Grid, legend, layout; the PNG's bytes, its legend's text kept in the file (PNG text chunk
    "Description", one entry a line) so a reader or a test can check it against the report's tables;
    the figure freed."""
    ax.grid(True, which="both", alpha=0.3)
    legend = ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    texts = "\n".join(t.get_text() for t in legend.get_texts())
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None, "Title": ax.get_title(),
                                                      "Description": texts})
    plt.close(fig)
    return buf.getvalue()


def _fit_line(ax, fit, style: str, label: str) -> None:
    tt = np.array([fit.t_start, fit.t_end])
    ax.semilogy(tt, np.degrees(fit.theta0 * np.exp(tt / fit.tau_s)), style, lw=1.3, label=label)


def fig4(d: dict) -> bytes:
    """Nutation growth at 60 rpm, slug vs pendulum, with the fits the tables use (and one longer)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    h, f = d["histories"], d["fits"]
    wide = {"lw": 5, "alpha": 0.4}  # the simulated curves wide and pale, so the fits drawn on them show
    ax.semilogy(h["slug"].t, h["slug"].nutation_deg, color="C0", label="spherical slug, c_F", **wide)
    ax.semilogy(h["pendulum_long"].t, h["pendulum_long"].nutation_deg, color="C1", label="3-DOF pendulum", **wide)
    for key, style, what in (("slug", "k--", "slug"), ("pendulum", "k-.", "pendulum"),
                             ("pendulum_long", "m:", "pendulum continued")):
        fit = f[key]
        _fit_line(ax, fit, style, f"fit, {what} ({fit.t_start:.0f}-{fit.t_end:.0f} s): tau = {fit.tau_s:.2f} s")
    ax.set(xlabel="time, s", ylabel="nutation angle, deg", title="Fig. 4: Triana at 60 rpm")
    return _png(plt, fig, ax)


def fig3(d: dict) -> bytes:
    """The general model against the 2-body slug equations at 68 rpm."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    (tg, ng), (tb, nb) = d["curves"]["general"], d["curves"]["two_body"]
    ax.plot(tg, ng, lw=3, alpha=0.5, label=f"general model (Pinocchio): tau = {d['general']:.3f} s")
    ax.plot(tb, nb, "k--", label=f"2-body eqs (2b),(2c): tau = {d['two_body']:.3f} s")
    ax.set(xlabel="time, s", ylabel="nutation angle, deg", title="Fig. 3: spherical slug at 68 rpm, c_F")
    return _png(plt, fig, ax)


def fig5(d: dict) -> bytes:
    """tau over pivot damping: the linear curve, the simulate-and-fit points, the minimum."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.semilogx([r["tank_pivot.damping"] for r in d["rows"]], [r["tau_s"] for r in d["rows"]], label="linear")
    ax.semilogx(list(d["simulate"]), list(d["simulate"].values()), "o", label="simulate + fit")
    ax.plot([d["c_at_min"]], [d["min_tau"]], "kv", ms=11, mfc="none",
            label=f"linear minimum {d['min_tau']:.2f} s at c = {d['c_at_min']:.3f} N m s/rad")
    ax.axvline(stacks.TRIANA_C, color="gray", ls=":", label=f"nominal c = {stacks.TRIANA_C:g}")
    top = 1.1 * max(6000.0, *d["simulate"].values())
    ax.set(xlabel="pivot damping c, N m s/rad", ylabel="time constant, s", ylim=(0, top),
           title="Fig. 5: Triana pendulum, 60 rpm")
    return _png(plt, fig, ax)


def fig6(d: dict) -> bytes:
    """tau over pivot stiffness; the swirl-locked curve lies on the nominal one, drawn dashed on top."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    styles = {NOMINAL: {"lw": 4, "alpha": 0.45},
              SWIRL_LOCKED: {"ls": "--", "marker": "o", "ms": 3, "markevery": 4, "color": "k"},
              SMALL_SPIN: {}}
    for label, rows in d["curves"].items():
        note = (f": on the 3-DOF curve above k_c (to {d['swirl_locked_above_kc']:.0e})"
                if label == SWIRL_LOCKED else "")
        ax.loglog([r["tank_pivot.stiffness.xy"] for r in rows], [r["tau_s"] for r in rows],
                  label=label + note, **styles[label])
    ax.axvline(stacks.TRIANA_K, color="gray", ls=":", label=f"nominal k = {stacks.TRIANA_K:g}")
    ax.axvline(d["critical_k"], color="red", ls="--",
               label=f"k_c = {d['critical_k']:.3f}: below it the pendulum tips off axis")
    ax.axvline(d["critical_k_small_spin"], color="green", ls="--",
               label=f"k_c = {d['critical_k_small_spin']:.2f} for spin inertia ~ 0")
    ax.set(xlabel="pivot stiffness k (x, y), N m/rad", ylabel="time constant, s",
           title="Fig. 6: Triana pendulum, 60 rpm")
    return _png(plt, fig, ax)


def spin_rate(d: dict) -> bytes:
    """tau over spin rate: pendulum, slug at fixed damping, Flatley's tau_min at c_F(w)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, rows in d["curves"].items():
        ax.semilogy([r["rpm"] for r in rows], [r["tau_s"] for r in rows], label=label)
    ax.semilogy(*d["flatley"], "--", label="Flatley tau_min (c = c_F(w))")
    ax.set(xlabel="spin rate, rpm", ylabel="time constant, s", title="Time constant vs spin rate")
    return _png(plt, fig, ax)


#: PNG file name -> (the data key in compute's ``data``, the function drawing it).
FIGURES = {"fig3_general_vs_2body.png": ("fig3", fig3), "fig4_slug_vs_pendulum.png": ("fig4", fig4),
           "fig5_damping.png": ("fig5", fig5), "fig6_stiffness.png": ("fig6", fig6),
           "spin_rate.png": ("spin_rate", spin_rate)}


def draw_all(data: dict) -> dict[str, bytes]:
    """Every figure: file name -> PNG bytes."""
    return {name: draw(data[key]) for name, (key, draw) in FIGURES.items()}
