"""The result of a simulation: a plain dataclass of arrays, saved and loaded as ``.npz``."""
from __future__ import annotations

import math
import os
import stat
import zipfile
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from .budget import check_memory
from .errors import SloshModelError
from .files import Batch


@dataclass
class History:
    """Sampled states of one run (SI units, world frame unless noted).

    t: s; nutation: rad (spin axis vs angular momentum about the CM); spin_rate: rad/s (core body rate
    about its spin axis); energy: J (kinetic + pivot springs); momentum: N m s, angular about the CM;
    linear_momentum: kg m/s; joint_angles: rad, rotation vector of each slosh joint (n, nj, 3, joint
    frame); joint_rates: rad/s (n, nj, 3, joint frame); q, v: Pinocchio states (for replay/animation).
    spin_axis: the body-fixed spin axis (root frame); joint_names, model, source, w (rad/s), dt (s).
    steady_energy (J), steady_momentum (N m s): energy and |angular momentum| of the steady spin the
    run started from (the reference of :func:`slosh_pin.fit.energy_deviation`); NaN for a run from a
    given state, or a file saved before they existed. dissipation: W, the pivot dampers' power
    sum c omega^2 at each sample (the energy fit's integration check); None in a file saved before it
    existed. start: how the run started, "mode" (the nutation mode), "rate" (the paper's transverse
    rate, also when a mode start fell back to it) or "state" (a given q0, v0); "" in an older file.
    """
    t: np.ndarray
    nutation: np.ndarray
    spin_rate: np.ndarray
    energy: np.ndarray
    momentum: np.ndarray
    linear_momentum: np.ndarray
    joint_angles: np.ndarray
    joint_rates: np.ndarray
    q: np.ndarray
    v: np.ndarray
    spin_axis: np.ndarray
    joint_names: tuple
    model: str
    source: str
    w: float
    dt: float
    integrator: str
    steady_energy: float = math.nan
    steady_momentum: float = math.nan
    dissipation: np.ndarray | None = None
    start: str = ""

    @property
    def nutation_deg(self) -> np.ndarray:
        return np.degrees(self.nutation)

    def save(self, path: str | Path) -> None:
        """Write a compressed ``.npz`` (``.npz`` appended when missing, as numpy does), safely: see
        :mod:`slosh_pin.files`."""
        d = {k: val for k, val in asdict(self).items() if val is not None}
        d["joint_names"] = np.array(self.joint_names, dtype=str)
        path = Path(path) if str(path).endswith(".npz") else Path(f"{path}.npz")
        with Batch() as b:
            np.savez_compressed(b.open(path, "wb"), **{k: np.asarray(val) for k, val in d.items()})

    @classmethod
    def load(cls, path: str | Path) -> "History":
        """A history saved by :meth:`save`. The file is checked before any array is read: a regular
        file, a zip of ``.npy`` members, each member's header (dtype, shape) read without its data
        and checked against the field it must be, its size against the member's and the memory
        limit, and its compression ratio (a zip bomb is refused); see :func:`check_npz`."""
        check_npz(path)
        try:
            with np.load(path, allow_pickle=False) as f:
                kw = {fl.name: _value(fl.name, f[fl.name]) for fl in fields(cls) if fl.name in f.files}
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as e:
            raise SloshModelError(f"{path}: not a slosh_pin history file ({e})") from None
        return cls(**kw)


def _value(name: str, val: np.ndarray):
    if name == "joint_names":
        return tuple(str(x) for x in val)
    if name in _TEXT:
        return str(val)
    if name in _SCALARS:
        return float(val)
    return val


#: Per field: the dtype kind and the shape, in the symbols n (samples) and j (slosh joints); "*" any.
FIELDS = {"t": ("f", ("n",)), "nutation": ("f", ("n",)), "spin_rate": ("f", ("n",)),
          "energy": ("f", ("n",)), "momentum": ("f", ("n", 3)), "linear_momentum": ("f", ("n", 3)),
          "joint_angles": ("f", ("n", "j", 3)), "joint_rates": ("f", ("n", "j", 3)),
          "q": ("f", ("n", "*")), "v": ("f", ("n", "*")), "spin_axis": ("f", (3,)),
          "joint_names": ("U", ("j",)), "model": ("U", ()), "source": ("U", ()), "integrator": ("U", ()),
          "w": ("f", ()), "dt": ("f", ())}
_TEXT = ("model", "source", "integrator", "start")
_SCALARS = ("w", "dt", "steady_energy", "steady_momentum")
#: Fields a file may lack (written before they existed): they keep their defaults.
OPTIONAL = {"steady_energy": ("f", ()), "steady_momentum": ("f", ()), "dissipation": ("f", ("n",)),
            "start": ("U", ())}
#: A member larger than this (bytes) may not be compressed more than MAX_RATIO times: sampled
#: floats deflate ~1.1-3x; a zip bomb ~1000x.
RATIO_FLOOR = 2 ** 20
MAX_RATIO = 50


def _header(z: zipfile.ZipFile, info: zipfile.ZipInfo) -> tuple[tuple, np.dtype, int]:
    """(shape, dtype, header bytes) of one .npy member, read without its data."""
    with z.open(info) as f:
        version = np.lib.format.read_magic(f)
        read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, _, dtype = read(f)
        return shape, dtype, f.tell()


def _check_member(path, name: str, info: zipfile.ZipInfo, shape, dtype, head: int, dims: dict) -> int:
    """Bytes of the member's data after checking it against FIELDS[name]; binds dims n and j."""
    kind, want = {**FIELDS, **OPTIONAL}[name]
    where = f"{path}: history field {name!r}"
    if dtype.kind != kind or dtype.hasobject:
        raise SloshModelError(f"{where}: dtype {dtype}, expected {'float' if kind == 'f' else 'text'}")
    if len(shape) != len(want):
        raise SloshModelError(f"{where}: shape {shape}, expected {len(want)} dimensions")
    for got, sym in zip(shape, want):
        expected = got if sym == "*" else sym if isinstance(sym, int) else dims.setdefault(sym, got)
        if got != expected:
            raise SloshModelError(f"{where}: shape {shape} does not match the other fields")
    nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
    if head + nbytes != info.file_size:
        raise SloshModelError(f"{where}: header claims {nbytes} bytes, the member holds "
                              f"{info.file_size - head}")
    if info.file_size > RATIO_FLOOR and info.file_size > MAX_RATIO * max(info.compress_size, 1):
        raise SloshModelError(f"{where}: compressed {info.file_size / max(info.compress_size, 1):.0f}x "
                              f"(more than {MAX_RATIO}x: not sampled data)")
    return nbytes


def check_npz(path: str | Path) -> None:
    """SloshModelError unless ``path`` is a regular file holding exactly the fields of a History, each
    of the right dtype and of consistent shape, together within the memory limit. Reads headers only."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            raise SloshModelError(f"{path}: not a regular file")
        with zipfile.ZipFile(path) as z:
            members = {i.filename[:-4]: i for i in z.infolist() if i.filename.endswith(".npy")}
            missing = [k for k in FIELDS if k not in members]
            if missing:
                raise SloshModelError(f"{path}: not a slosh_pin history file (no {', '.join(missing)})")
            dims: dict = {}
            present = [*FIELDS, *(k for k in OPTIONAL if k in members)]
            total = sum(_check_member(path, k, members[k], *_header(z, members[k]), dims) for k in present)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        if isinstance(e, SloshModelError):
            raise
        raise SloshModelError(f"{path}: not a slosh_pin history file ({e})") from None
    check_memory(total, f"{path}: history of {dims.get('n', 0)} samples")
