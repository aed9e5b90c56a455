"""The one exception users of slosh_pin need to catch, and the number check behind many of its messages."""
import re

import numpy as np

#: The one number syntax read from text (URDF attributes, ``--set`` values): ASCII digits, an optional
#: sign, fraction and exponent. It is what Pinocchio's URDF parser (a C++ stream in the classic locale)
#: reads as well, so the physics and the viewer never disagree on a file: no other digits (``١٤٥``),
#: no ``1_45``, no ``inf``/``nan``, no hex. Several numbers are separated by spaces.
PLAIN = "write plain decimal numbers, e.g. 145, 0.5, 1e-3"
NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


class SloshModelError(ValueError):
    """Bad model or bad input: the message names the file, the element and the offending value."""


INTEGER = re.compile(r"[+-]?[0-9]+")


def number(text: str) -> float:
    """A command-line number in the NUMBER syntax (argparse ``type=``): the same syntax as the URDF's,
    so ``--rpm 1_45`` or Arabic digits are refused as they are in a file (float() would take them)."""
    if not NUMBER.fullmatch(text):
        raise ValueError(text)
    return float(text)


def integer(text: str) -> int:
    """A command-line integer, ASCII digits with an optional sign (argparse ``type=``)."""
    if not INTEGER.fullmatch(text):
        raise ValueError(text)
    return int(text)


def finite_numbers(raw, n: int, label: str) -> np.ndarray:
    """``raw`` (numbers, strings of numbers, or one text of numbers separated by spaces) as ``n``
    finite floats, else a SloshModelError "``label``: not a number / expected n numbers, got m / not
    finite". Text must be in the NUMBER syntax."""
    if raw is None:
        raise SloshModelError(f"{label}: not a number")
    if isinstance(raw, str):
        if n == 1 and raw != raw.rstrip():
            raise SloshModelError(f"{label}: not a number: ends in white space (Pinocchio's URDF parser "
                                  "rejects that)")
        raw = [w for w in raw.split(" ") if w]
    if isinstance(raw, (list, tuple)):
        bad = [w for w in raw if isinstance(w, str) and not NUMBER.fullmatch(w)]
        if bad:
            special = all(w.lower().lstrip("+-") in ("inf", "infinity", "nan") for w in bad)
            raise SloshModelError(f"{label}: {'not finite' if special else f'not a number ({PLAIN})'}")
    try:
        arr = np.array(raw, dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise SloshModelError(f"{label}: not a number") from None
    if arr.size != n:
        raise SloshModelError(f"{label}: expected {n} numbers, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise SloshModelError(f"{label}: not finite")
    return arr
