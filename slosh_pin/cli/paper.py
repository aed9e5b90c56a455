"""``slosh-pin paper``: reproduce London (2001) on the bundled models."""
from __future__ import annotations

import sys

from ..errors import integer
from .common import UNITS


def register(sub) -> None:
    pp = sub.add_parser("paper", help="reproduce London (2001) on the bundled models",
                        description="Tables 1-2 and Figs. 3-6 of the paper plus tau vs spin rate: PNGs, "
                        "CSVs and report.md (paper | slosh_pin | difference). " + UNITS)
    pp.add_argument("--out", default="out/paper", help="output folder (default out/paper)")
    pp.add_argument("--workers", type=integer, default=None, help="local processes for sweeps (default: all cores)")
    pp.set_defaults(func=run)


def run(args) -> int:
    from .. import paper  # the paper's machinery (scipy.integrate, the figures): only this command pays
    res = paper.run(args.out, progress=sys.stderr.isatty(), workers=args.workers)
    for name, p, ours in paper.table_rows(res):
        print(f"{name:48s} paper {p:>10.6g}   slosh_pin {ours:>10.6g}   {100 * (ours - p) / p:+.2f}%")
    print(f"wrote {args.out}/report.md and figures")
    return 0
