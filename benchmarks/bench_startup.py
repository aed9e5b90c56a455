"""Benchmark 6: start-up. ``slosh-pin timeconst triana_slug`` end to end (a fresh process: imports, model
load, linearisation, printing) against ``python -c "import pinocchio"`` in the same run, interleaved.

Target (issue 14): the ratio at most 2, i.e. the command costs no more than twice the bare import of
the library it is built on. ``python benchmarks/bench_startup.py`` prints the ratio on its own.
"""
from __future__ import annotations

import functools
import shutil
import subprocess
import sys
from pathlib import Path

from common import fmt_stats, table, time_interleaved

TARGET = 2.0


def command() -> list[str]:
    """The installed console script beside this interpreter, else ``python -m slosh_pin.cli``."""
    script = Path(sys.executable).with_name("slosh-pin")
    found = str(script) if script.is_file() else shutil.which("slosh-pin")
    return [found] if found else [sys.executable, "-m", "slosh_pin.cli"]


def run(workdir=None, quick: bool = False) -> dict:
    routes = {"slosh-pin timeconst triana_slug": command() + ["timeconst", "triana_slug"],
              "python -c 'import pinocchio'": [sys.executable, "-c", "import pinocchio"]}
    calls = {k: functools.partial(subprocess.run, v, check=True, capture_output=True) for k, v in routes.items()}
    for fn in calls.values():  # warm the file cache
        fn()
    res = time_interleaved(calls, 3 if quick else 9)
    a, b = (res[k]["median"] for k in routes)
    ratio = a / b
    text = "\n".join([
        table(["process", "wall: median [min, max]"], [[k, fmt_stats(v)] for k, v in res.items()]),
        f"start-up ratio slosh-pin timeconst / import pinocchio = {ratio:.2f} (medians; target <= {TARGET:g})",
    ])
    return {"routes": res, "ratio": ratio, "target": TARGET, "text": text}


if __name__ == "__main__":
    print(run(quick="--quick" in sys.argv)["text"])
