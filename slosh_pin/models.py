"""The registry of bundled models (``urdf/`` in the source tree, ``slosh_pin.bundled`` when installed)."""
from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from .errors import SloshModelError
from .urdf import SloshModel, load_urdf


def _dir() -> Path:
    return Path(str(resources.files("slosh_pin.bundled")))


def names() -> list[str]:
    """Names of the bundled models, e.g. ``['fuse_burnout', ..., 'triana_pendulum', 'triana_slug']``."""
    return sorted(p.stem for p in _dir().glob("*.urdf"))


def path(name: str) -> Path:
    """Path of a bundled model's URDF file."""
    p = _dir() / f"{name}.urdf"
    if not p.is_file():
        raise SloshModelError(f"{name}: no bundled model of that name (bundled: {', '.join(names())})")
    return p


def resolve(name_or_path: str | Path) -> Path:
    """A URDF path, or a bundled model's name, -> a path (SloshModelError when neither). Anything
    path-like (a slash, any suffix such as a mistyped ``.urd``, or an existing path) is a file."""
    p = Path(name_or_path)
    if p.suffix or p.exists() or "/" in str(name_or_path) or os.sep in str(name_or_path):
        if not p.is_file():
            raise SloshModelError(f"{name_or_path}: no such file")
        return p
    return path(str(name_or_path))


def load(name_or_path: str | Path, name: str | None = None) -> SloshModel:
    """Load a URDF path or a bundled model name (see :func:`names`); ``name``: the model's name
    (default: the file's stem). The same function as ``slosh_pin.load``."""
    p = resolve(name_or_path)
    return load_urdf(p, name=name or p.stem)
