"""``slosh-pin paper``: reproduce London (2001) on the bundled models; tables, figures, report.md.

- :mod:`~slosh_pin.paper.compute`: every slosh_pin number and the figures' curves (no files);
- :mod:`~slosh_pin.paper.figures`: the PNGs, drawn from that data;
- :mod:`~slosh_pin.paper.report`: report.md (provenance, tables with their figures) and the paper's
  own values (:data:`~slosh_pin.paper.report.PAPER`); :mod:`~slosh_pin.paper.html`: report.html;
- :mod:`~slosh_pin.paper.output`: :func:`run`, which writes all of it together.

The spacecraft themselves (the paper's numbers, the bundled models) are in :mod:`slosh_pin.stacks`.
"""
from .output import OUTPUTS, run
from .report import MARKER, PAPER, summary_table, table_rows

__all__ = ["run", "OUTPUTS", "MARKER", "PAPER", "summary_table", "table_rows"]
