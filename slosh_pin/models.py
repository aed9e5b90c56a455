"""The registry of bundled models (``urdf/`` in the source tree, ``slosh_pin.bundled`` when installed)."""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from .errors import SloshModelError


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


def resolve(model: str | Path) -> Path:
    """A URDF path, or a bundled model's name, -> a path (SloshModelError when neither)."""
    p = Path(model)
    if p.suffix == ".urdf" or p.exists() or "/" in str(model):
        if not p.is_file():
            raise SloshModelError(f"{model}: no such file")
        return p
    return path(str(model))
