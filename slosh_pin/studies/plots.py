"""Plots of a study (PNG bytes, written by the caller through :mod:`slosh_pin.files`).

Every axis carries its unit; the title names the model, the method and what is held fixed, never a
value being varied; the minimum (smallest positive tau, the worst case) is marked; the colour scale is
logarithmic in tau so the worst region (small tau) is resolved instead of one flat colour. Points where
the nutation decays (tau < 0) or that failed are grey.
"""
from __future__ import annotations

import io
import math

import numpy as np

from .output import axis_label
from .sweep import minimum

TAU_LABEL = "nutation time constant tau, s"


def _figure():
    import matplotlib  # (heavy: loaded only when a plot is drawn)
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _png(fig, plt) -> bytes:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    return buf.getvalue()


def title(model: str, method: str, rows: list[dict], names: list[str]) -> str:
    held = "" if "rpm" in names or not rows else f", {rows[0]['rpm']:g} rpm"
    return f"{model}: nutation time constant [{method}{held}]"


def _norm(tau: np.ndarray):
    from matplotlib.colors import LogNorm  # (heavy, as above)
    pos = tau[np.isfinite(tau) & (tau > 0)]
    return LogNorm(pos.min(), pos.max()) if pos.size and pos.min() < pos.max() else None


def _tau(rows) -> np.ndarray:
    return np.array([r["tau_s"] if not r["error"] else math.nan for r in rows], dtype=float)


def _mark(ax, best, names) -> None:
    if best is None:
        return
    x = best[names[0]]
    y = best[names[1]] if len(names) > 1 else best["tau_s"]
    ax.plot([x], [y], marker="*", ms=14, color="red", mec="k", ls="none",
            label=f"minimum tau = {best['tau_s']:.4g} s")
    ax.legend(loc="best", fontsize=8)


def line(rows, names, log, model, method) -> bytes:
    """tau over one name."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    x, tau = np.array([r[names[0]] for r in rows]), _tau(rows)
    ax.plot(x, tau, "o-" if len(x) < 30 else "-")
    if log[0]:
        ax.set_xscale("log")
    ax.set(xlabel=axis_label(names[0]), ylabel=TAU_LABEL, title=title(model, method, rows, names))
    _mark(ax, minimum(rows), names)
    ax.grid(True, which="both", alpha=0.3)
    return _png(fig, plt)


def _reduce(rows, names):
    """(xs, ys, z): the grid of the first two names, z the smallest positive tau over the others."""
    xs = sorted({r[names[0]] for r in rows})
    ys = sorted({r[names[1]] for r in rows})
    z = np.full((len(ys), len(xs)), np.nan)
    for r, t in zip(rows, _tau(rows)):
        i, j = ys.index(r[names[1]]), xs.index(r[names[0]])
        if t > 0 and not (z[i, j] <= t):
            z[i, j] = t
    return np.array(xs), np.array(ys), z


def grid(rows, names, log, model, method) -> bytes:
    """tau over the first two names (over more: the worst, smallest positive tau, of the others)."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(7, 5))
    xs, ys, z = _reduce(rows, names)
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.8")
    m = ax.pcolormesh(xs, ys, np.ma.masked_invalid(z), shading="nearest", cmap=cmap, norm=_norm(z.ravel()))
    over = f" (smallest over {', '.join(names[2:])})" if len(names) > 2 else ""
    return _finish(plt, fig, ax, m, over, rows, names, log, model, method)


def _finish(plt, fig, ax, mappable, note, rows, names, log, model, method) -> bytes:
    """Colour bar, log axes where asked, labels with units, title, the minimum marked; PNG bytes."""
    fig.colorbar(mappable, ax=ax, label=TAU_LABEL + " (log scale; grey: decays or failed)" + note)
    for flag, setter in zip(log, (ax.set_xscale, ax.set_yscale)):
        if flag:
            setter("log")
    ax.set(xlabel=axis_label(names[0]), ylabel=axis_label(names[1]), title=title(model, method, rows, names))
    _mark(ax, minimum(rows), names)
    return _png(fig, plt)


def scatter(rows, names, log, model, method) -> bytes:
    """Sampled points over the first two names (one name: tau against it), coloured by tau."""
    if len(names) == 1:
        return line(sorted(rows, key=lambda r: r[names[0]]), names, log, model, method)
    plt = _figure()
    fig, ax = plt.subplots(figsize=(7, 5))
    tau = _tau(rows)
    good = np.isfinite(tau) & (tau > 0)
    x, y = np.array([r[names[0]] for r in rows]), np.array([r[names[1]] for r in rows])
    ax.scatter(x[~good], y[~good], s=4, color="0.8")
    m = ax.scatter(x[good], y[good], c=tau[good], s=4, norm=_norm(tau), cmap="viridis")
    return _finish(plt, fig, ax, m, "", rows, names, log, model, method)


def histogram(rows, pct: dict, model, method, names) -> bytes:
    """Histogram of the growing points' tau with the percentiles marked."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    tau = _tau(rows)
    ax.hist(tau[np.isfinite(tau) & (tau > 0)], bins=60, color="tab:blue", alpha=0.8)
    for (q, v), style in zip(pct.items(), (":", "--", "-.")):
        ax.axvline(v, color="k", ls=style, lw=1, label=f"P{q:g} = {v:.4g} s")
    if pct:
        ax.legend(loc="upper right", fontsize=8)
    ax.set(xlabel=TAU_LABEL, ylabel="points",
           title=f"{title(model, method, rows, names)}: {len(rows):,} samples")
    return _png(fig, plt)
