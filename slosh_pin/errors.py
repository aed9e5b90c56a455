"""The one exception users of slosh_pin need to catch, and the number check behind many of its messages."""
import numpy as np


class SloshModelError(ValueError):
    """Bad model or bad input: the message names the file, the element and the offending value."""


def finite_numbers(raw, n: int, label: str) -> np.ndarray:
    """``raw`` (numbers, or strings of numbers) as ``n`` finite floats, else a SloshModelError
    "``label``: not a number / expected n numbers, got m / not finite"."""
    if raw is None:
        raise SloshModelError(f"{label}: not a number")
    try:
        arr = np.array(raw, dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise SloshModelError(f"{label}: not a number") from None
    if arr.size != n:
        raise SloshModelError(f"{label}: expected {n} numbers, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise SloshModelError(f"{label}: not finite")
    return arr
