"""A study's files: the tidy CSV, the plot of tau over the varied names, the Monte Carlo histogram.

Everything is written through :mod:`slosh_pin.files` (temporary file in the folder, then an atomic
rename; symlinks and special files refused). :func:`check_outputs` runs before any point: the folder
must be writable, and a file there that a study did not write is never replaced (a study's files are
listed in its ``*.json`` summary, which carries :data:`MARKER`).
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path

import numpy as np

from .. import files
from ..errors import SloshModelError
from ..params import UNITS

MARKER = "written by slosh-pin sweep"
LABEL = "--out"


def check_outputs(out: str | Path, stem: str, suffixes=(".csv", ".png", ".json")) -> dict[str, Path]:
    """The output paths ``out/stem.SUFFIX``, checked before any work (nothing is created yet): the
    folder is a writable directory or can be made in one, and every target is absent or written by an
    earlier study (listed in our own summary). :func:`make_folder` makes it when there is something to
    write."""
    out = Path(out)
    paths = {s: out / f"{stem}{s}" for s in suffixes}
    if not out.exists():
        _check_creatable(out)
        return paths
    if not out.is_dir():
        raise SloshModelError(f"{LABEL} {out}: exists and is not a directory")
    ours = _listed(paths[".json"]) if ".json" in paths else set()
    for p in paths.values():
        files.check_target(p, LABEL)
        if p.exists() and p.name not in ours:
            raise SloshModelError(f"{LABEL} {p}: exists and was not written by slosh-pin sweep; "
                                  "refusing to replace it (move it away or choose another --out)")
    return paths


def _check_creatable(out: Path) -> None:
    """A missing --out folder can be made: its nearest existing ancestor is a writable directory."""
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise SloshModelError(f"{LABEL} {out}: cannot be created ({parent} is not a writable directory)")


def make_folder(out: str | Path) -> None:
    try:
        Path(out).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise files.fail(out, LABEL, e) from None


def _listed(summary: Path) -> set[str]:
    """Names a summary of ours lists (and itself), or nothing when it is not ours."""
    if not files.is_ours(summary, MARKER.encode()):
        return set()
    try:
        return set(json.loads(summary.read_text())["files"]) | {summary.name}
    except (OSError, ValueError, KeyError, TypeError):
        return set()


def csv_text(rows: list[dict]) -> str:
    """Tidy CSV: one row per point, every column of the rows (floats in full precision)."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def _json_safe(x):
    """NaN and infinities as null (valid JSON), numpy numbers as floats, recursively."""
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def summary_text(paths: dict[str, Path], info: dict) -> str:
    """The study's summary (JSON, carrying :data:`MARKER` and the names of the files it wrote)."""
    data = {"marker": MARKER, "files": [p.name for p in paths.values()], **info}
    return json.dumps(_json_safe(data), indent=1, allow_nan=False)


def axis_label(name: str) -> str:
    """``pivot_*.damping`` -> ``pivot_*.damping, N m s/rad`` (the unit of a parameter-language name)."""
    if name == "rpm":
        return "spin rate, rpm"
    return f"{name}, {UNITS[name.split('.')[1]]}"

