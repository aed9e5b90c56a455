"""Benchmark 5: peak RSS of a 10,000 s simulation with history at the default rate (8 samples per spin).

Each run is a fresh subprocess (``python bench_memory.py --child ENGINE DURATION WORKDIR``). After
imports, model load and a 1 s warm-up run the kernel's RSS high-water mark is reset
(``/proc/self/clear_refs``); the high-water mark after the run minus the RSS before it is what the
simulation itself costs (the process's lifetime peak, ``ru_maxrss``, is reported too); the History
arrays' own size is printed beside it. The Triana pendulum
(slosh_pin: the bundled model; MuJoCo: the disc variant, see common.py) starts at 0.01 degree of
nutation so that 10,000 s of growth (tau ~ 1700 s) stays in the small-angle regime, without early stop.
"""
from __future__ import annotations

import json
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _status_mib(key: str) -> float | None:
    try:
        for line in open("/proc/self/status"):
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def _reset_peak() -> bool:
    """Reset the kernel's RSS high-water mark (VmHWM) to the current RSS (Linux >= 4.0)."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _maxrss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def child(engine: str, duration: float, workdir: str) -> dict:
    sys.path.insert(0, str(HERE))
    import numpy as np
    import slosh_pin as sp
    from common import RPM, load, triana_disc_urdf
    if engine == "slosh_pin":
        sm = sp.load("triana_pendulum")
        run = lambda d: sp.simulate(sm, RPM, nutation_deg=0.01, duration=d, stop_growth=None)  # noqa: E731
    else:
        from slosh_pin.crosscheck import mjcf
        sm = load(Path(workdir), "triana_disc", triana_disc_urdf())
        m = mjcf.compile_model(sm)
        run = lambda d: mjcf.simulate(sm, RPM, nutation_deg=0.01, duration=d, dt=0.01, mj_model=m,  # noqa: E731
                                      stop_growth=None)
    run(1.0)
    reset = _reset_peak()  # else the import-time peak (Pinocchio, SciPy) would hide the run's own
    base = _status_mib("VmRSS") if reset else _maxrss_mib()
    t0 = time.perf_counter()
    hist = run(duration)
    wall = time.perf_counter() - t0
    peak = _status_mib("VmHWM") if reset else _maxrss_mib()
    nbytes = sum(v.nbytes for v in vars(hist).values() if isinstance(v, np.ndarray))
    return {"engine": engine, "duration_s": duration, "samples": len(hist.t), "wall_s": wall,
            "baseline_rss_mib": base, "peak_rss_mib": peak, "simulation_rss_mib": peak - base,
            "history_mib": nbytes / 2**20, "process_peak_rss_mib": _maxrss_mib(), "peak_reset": reset,
            "final_nutation_deg": float(np.degrees(hist.nutation[-1]))}


def run(workdir, quick: bool) -> dict:
    duration = 300.0 if quick else 10000.0
    out = {}
    for engine in ("slosh_pin", "mujoco"):
        p = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child", engine, str(duration),
                            str(workdir)], capture_output=True, text=True, check=True)
        out[engine] = json.loads(p.stdout.strip().splitlines()[-1])
    from common import table
    rows = [[e, f"{r['duration_s']:g} s", r["samples"], f"{r['wall_s']:.1f} s", f"{r['baseline_rss_mib']:.0f}",
             f"{r['peak_rss_mib']:.0f} (lifetime {r['process_peak_rss_mib']:.0f})",
             f"{r['simulation_rss_mib']:.1f}", f"{r['history_mib']:.1f}",
             f"{r['final_nutation_deg']:.3f}"] for e, r in out.items()]
    ratio = out["slosh_pin"]["simulation_rss_mib"] / max(out["mujoco"]["simulation_rss_mib"], 1e-3)
    text = "\n".join([
        table(["engine", "simulated", "samples", "wall", "RSS before run (MiB)", "peak RSS during run (MiB)",
               "simulation's share (MiB)", "History arrays (MiB)", "final nutation (deg)"], rows),
        f"ratio of the simulations' RSS shares slosh_pin / MuJoCo = {ratio:.2f}" +
        (" (quick: 300 s; the full run simulates 10,000 s)" if quick else ""),
    ])
    return {"runs": out, "rss_ratio": ratio, "text": text}


if __name__ == "__main__" and len(sys.argv) == 5 and sys.argv[1] == "--child":
    print(json.dumps(child(sys.argv[2], float(sys.argv[3]), sys.argv[4])))
