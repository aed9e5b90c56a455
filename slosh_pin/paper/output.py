"""``slosh-pin paper``'s files: the CSVs, the PNGs, report.md and report.html, written together.

Everything is computed first; then all files go through one :class:`slosh_pin.files.Batch` (each a
temporary file in the folder renamed into place, all or none), so a failure leaves no partial report.
A folder holding files the paper job did not write is refused before any work.
"""
from __future__ import annotations

from pathlib import Path

from .. import files
from ..errors import SloshModelError
from ..studies.output import csv_text
from . import figures
from .compute import NOMINAL, SLUG_RATE, SMALL_SPIN, SWIRL_LOCKED, compute
from .html import to_html
from .report import MARKER, provenance, report

LABEL = "--out"
CSVS = ("table1.csv", "table2.csv", "fig4_pendulum_history.csv", "fig4_slug_history.csv", "fig5_damping.csv",
        "fig5_damping_simulate.csv", "fig6_3dof.csv", "fig6_swirl.csv", "fig6_pendulum.csv", "sensitivity.csv",
        "spin_rate_pendulum.csv", "spin_rate_slug.csv")
OUTPUTS = ("report.md", "report.html", *CSVS, *figures.FIGURES)


def _history_rows(h) -> list[dict]:
    return [{"t_s": t, "nutation_deg": n} for t, n in zip(h.t, h.nutation_deg)]


def tables(res: dict, data: dict) -> dict[str, list[dict]]:
    """CSV file name -> its rows."""
    h, f6, sr = data["fig4"]["histories"], data["fig6"]["curves"], data["spin_rate"]["curves"]
    out = {"table1.csv": res["table1"], "table2.csv": res["table2"],
           "fig4_pendulum_history.csv": _history_rows(h["pendulum_long"]),
           "fig4_slug_history.csv": _history_rows(h["slug"]),
           "fig5_damping.csv": data["fig5"]["rows"], "fig5_damping_simulate.csv": data["fig5"]["simulate_rows"],
           "fig6_3dof.csv": f6[NOMINAL], "fig6_swirl.csv": f6[SWIRL_LOCKED], "fig6_pendulum.csv": f6[SMALL_SPIN],
           "sensitivity.csv": res["sensitivity"],
           "spin_rate_pendulum.csv": sr["pendulum"], "spin_rate_slug.csv": sr[SLUG_RATE]}
    return out


def check_out(out: Path) -> None:
    """Refuse, before any work, a non-folder or a folder holding files this job did not write."""
    if out.exists() and not out.is_dir():
        raise SloshModelError(f"{LABEL} {out}: exists and is not a directory")
    if not out.exists():
        return
    foreign = sorted(p.name for p in out.iterdir() if p.name not in OUTPUTS)
    report_md = out / "report.md"
    if foreign or (report_md.exists() and not files.is_ours(report_md, MARKER.encode())):
        raise SloshModelError(f"{LABEL} {out}: folder holds files slosh-pin paper did not write "
                              f"({', '.join(foreign[:3]) or 'report.md'}): choose another")
    for name in OUTPUTS:
        files.check_target(out / name, LABEL)


def run(out: str | Path, progress: bool = False, workers: int | None = None,
        argv: list[str] | None = None) -> dict:
    """Compute the study and write every output into ``out``; return the report's numbers."""
    out = Path(out)
    check_out(out)
    res, data = compute(workers=workers, progress=progress)
    text = report(res, provenance(argv))
    pngs = figures.draw_all(data)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise files.fail(out, LABEL, e) from None
    with files.Batch(LABEL) as batch:
        batch.open(out / "report.md").write(text)
        batch.open(out / "report.html").write(to_html(text, pngs, "slosh_pin reproduction of London (2001)"))
        for name, rows in tables(res, data).items():
            batch.open(out / name).write(csv_text(rows))
        for name, png in pngs.items():
            batch.open(out / name, "wb").write(png)
    return res
