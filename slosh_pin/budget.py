"""Memory budget: refuse work whose memory is known to be too large before anything is allocated.

Pinocchio's ``Data`` for a stack grows like nv^3 (per joint, a dozen nv x nv work matrices; nv = 6 +
3 per slosh body). Measured (``createData`` RSS, free-flyer core + n spherical slosh joints):

====  ====  ============  ================
 n     nv    Data (MB)     bytes / nv^3
====  ====  ============  ================
 40    126        70          35
 60    186       217          34
 80    246       495          33
100    306       938          33
120    366      1598          33
====  ====  ============  ================

A run holds two of them at once (measured peak RSS of ``timeconst``, linear or simulate, minus the
imports: 2.0 x Data at 40 and 60 bodies), so the estimate is ``DATA_COPIES * DATA_BYTES_PER_NV3 * nv^3``;
``view`` holds nearer four (3.7 x Data at 60 bodies: its stage and the visualiser have their own), and
checks again with VIEW_DATA_COPIES before it builds them.

The limit is the smaller of MEMORY_FRACTION of physical memory and what the process's address-space
limit (``ulimit -v``) leaves; the environment variable ``SLOSH_PIN_MEMORY_LIMIT`` (bytes, or with a
K/M/G/T suffix: ``8G``) sets it instead.
"""
from __future__ import annotations

import os
import re
import resource

from .errors import SloshModelError

#: Pinocchio Data bytes per nv^3 (measured: 33-35 from nv = 126 to 366; rounded up).
DATA_BYTES_PER_NV3 = 36
#: Pinocchio Data objects alive at once in a run (measured peak: 2.0).
DATA_COPIES = 2
#: ... and in ``view`` (measured 3.7 at 60 bodies).
VIEW_DATA_COPIES = 4
#: Default limit: this fraction of physical memory.
MEMORY_FRACTION = 0.5
ENV = "SLOSH_PIN_MEMORY_LIMIT"
_SIZE = re.compile(r"([0-9]+(?:\.[0-9]*)?)\s*([KMGT]?)i?B?", re.IGNORECASE)
_UNITS = {"": 1, "K": 2 ** 10, "M": 2 ** 20, "G": 2 ** 30, "T": 2 ** 40}


def human(n: float) -> str:
    """Bytes as a short decimal text: 1.2 GB, 350 MB."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def _address_space_left() -> float:
    """Bytes the address-space limit still allows (inf without one)."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return float("inf")
    try:
        with open("/proc/self/statm") as f:
            used = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        used = 0
    return max(0.0, float(soft - used))


def memory_limit() -> tuple[float, str]:
    """(bytes, how it was set) of the memory a single model or file may take."""
    raw = os.environ.get(ENV)
    if raw is not None:
        m = _SIZE.fullmatch(raw.strip())
        if not m:
            raise SloshModelError(f"{ENV}={raw!r}: expected bytes, optionally with K, M, G or T (e.g. 8G)")
        return float(m.group(1)) * _UNITS[m.group(2).upper()], f"set by {ENV}"
    phys = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    limit, how = MEMORY_FRACTION * phys, f"{MEMORY_FRACTION:g} of physical memory; set {ENV} to change it"
    left = _address_space_left()
    if left < limit:
        limit, how = left, f"what the address-space limit leaves; set {ENV} to change it"
    return limit, how


def check_memory(estimate: float, what: str) -> None:
    """SloshModelError "``what``: needs about X, above the memory limit Y (...)" when over the limit."""
    limit, how = memory_limit()
    if estimate > limit:
        raise SloshModelError(f"{what}: needs about {human(estimate)}, above the memory limit "
                              f"{human(limit)} ({how})")


def model_bytes(nv: int, copies: int = DATA_COPIES) -> float:
    """Estimated peak bytes of ``copies`` Pinocchio Data for a model with ``nv`` velocity variables."""
    return float(copies * DATA_BYTES_PER_NV3) * float(nv) ** 3


def check_model(n_slosh: int, source: str, copies: int = DATA_COPIES) -> None:
    """Refuse, before building anything, a stack of ``n_slosh`` slosh bodies too large for memory
    when ``copies`` Pinocchio Data are alive at once."""
    nv = 6 + 3 * n_slosh
    check_memory(model_bytes(nv, copies), f"{source}: {n_slosh} slosh bodies (nv = {nv}): Pinocchio's "
                 f"data ({copies} x {DATA_BYTES_PER_NV3} B x nv^3)")
