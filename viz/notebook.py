"""``slosh_pin.view(...)`` for notebooks and scripts: the viewer's self-contained page as an object.

In Jupyter the returned :class:`ViewPage` shows itself inline (``_repr_html_``: an ``<iframe>`` whose
``srcdoc`` is the page, so it needs no server and no network); :meth:`ViewPage.save` writes it as one
HTML file, as ``slosh-pin view --html`` does. The exaggeration is decided before the simulation, as in
the command (:mod:`slosh_pin.viz.plan`); what was changed is in :attr:`ViewPage.notes`.
"""
from __future__ import annotations

import html
from dataclasses import dataclass, field
from pathlib import Path

from .. import budget, files
from ..errors import SloshModelError
from ..history import History
from ..models import load
from ..urdf import SloshModel
from .command import check_output, planned_history, static_page


@dataclass
class ViewPage:
    """One self-contained viewer page: ``html`` text, ``title``, ``legend`` lines, ``notes``."""
    html: str
    title: str
    legend: list
    notes: list = field(default_factory=list)
    height_px: int = 560

    def _repr_html_(self) -> str:
        return (f'<iframe srcdoc="{html.escape(self.html, quote=True)}" title="{html.escape(self.title)}" '
                f'style="width: 100%; height: {int(self.height_px)}px; border: 0" '
                'sandbox="allow-scripts"></iframe>')

    def save(self, path: str | Path, force: bool = False) -> Path:
        """Write the page to ``path`` as ``slosh-pin view --html`` does (atomically, never through a
        symlink; a file this tool did not write is replaced only with ``force``); returns the path."""
        p = check_output(str(path), force, [])
        files.write_text(p, self.html, label="--html")
        return p

    def __repr__(self) -> str:
        return f"ViewPage({self.title!r}, {len(self.html) / 1e6:.2f} MB)"


def view(sm_or_history: SloshModel | History, rpm: float = 60.0, duration: float | None = None,
         nutation_deg: float = 1.0, exaggerate: float = 1.0, strobe: bool = False,
         speed: float | None = None, model: SloshModel | None = None) -> ViewPage:
    """The coning stack as a page a notebook displays inline.

    A :class:`SloshModel` is simulated at ``rpm`` from ``nutation_deg`` for ``duration`` s (default as
    ``slosh-pin view``); a :class:`History` is replayed (its model is loaded from ``History.source``
    unless ``model`` is given). exaggerate, strobe, speed: as the command's options."""
    if isinstance(sm_or_history, History):
        hist = sm_or_history
        sm = model if model is not None else load(hist.source)
        factor, notes = float(exaggerate), []
    elif isinstance(sm_or_history, SloshModel):
        sm = sm_or_history
        budget.check_model(len(sm.slosh), sm.source, copies=budget.VIEW_DATA_COPIES)  # as the command
        hist, factor, notes = planned_history(sm, rpm, nutation_deg, duration, float(exaggerate))
    else:
        raise SloshModelError(f"view: expected a SloshModel or a History, got {type(sm_or_history).__name__}")
    text, shown = static_page(sm, hist, factor, notes, strobe, speed)
    return ViewPage(text, shown.title, list(shown.legend), list(shown.info["notes"]))
