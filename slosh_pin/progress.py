"""Progress of a long run on stderr: a tqdm bar on a terminal; off a terminal (a log, CI, a pipe), one
plain line every :data:`PERIOD` s once the run has taken :data:`QUIET_FOR` s (short runs print nothing).

    bar = Progress(total=600.0, unit="sim s", desc="simulate triana")
    bar.update_to(120.0)   # absolute position
    bar.close()
"""
from __future__ import annotations

import sys
import time

#: off a terminal: nothing during the first QUIET_FOR s, then a line every PERIOD s
QUIET_FOR = 10.0
PERIOD = 5.0


class Progress:
    """Position ``n`` of ``total`` (units ``unit``), shown as described in the module doc."""

    def __init__(self, total: float, unit: str = "it", desc: str = "", stream=None, clock=time.monotonic):
        self.total, self.unit, self.desc = float(total), unit, desc
        self.stream = sys.stderr if stream is None else stream
        self.clock = clock
        self.start = self.last = clock()
        self.n = 0.0
        self.bar = None
        if _is_terminal(self.stream):
            from tqdm import tqdm  # optional extra, only for the interactive bar
            self.bar = tqdm(total=round(self.total), unit=unit, desc=desc, leave=False, file=self.stream)

    def update_to(self, n: float) -> None:
        self.n = float(n)
        if self.bar is not None:
            self.bar.update(round(self.n) - self.bar.n)
            return
        now = self.clock()
        if now - self.start >= QUIET_FOR and now - self.last >= PERIOD:
            self.last = now
            print(self.line(now), file=self.stream, flush=True)

    def line(self, now: float) -> str:
        elapsed = now - self.start
        frac = self.n / self.total if self.total > 0 else 0.0
        left = f", ~{elapsed * (1 - frac) / frac:.0f} s left" if frac > 0 else ""
        return (f"{self.desc}: {self.n:.6g} / {self.total:.6g} {self.unit} ({100 * frac:.0f}%), "
                f"{elapsed:.0f} s elapsed{left}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
