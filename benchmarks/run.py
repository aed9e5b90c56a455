"""slosh_pin benchmarks, side by side with MuJoCo on the same stacks (issue 6).

    python benchmarks/run.py [--quick] [--json FILE] [--only NAME ...] [--blas-threads N]

1. timeconst   time to a nutation time constant within 0.5% (Triana, 60 rpm): linear, simulate, MuJoCo
2. throughput  simulated seconds per wall second at equal accuracy (state error vs a fine reference)
3. sweep       200-point linear and 16-point simulate damping sweeps, serial vs all cores
4. scaling     cost of one linear tau and of one simulated second vs the number of tanks N = 1..32
5. memory      peak RSS of a 10,000 s simulation with history at the default rate (subprocess)
6. startup     `slosh-pin timeconst triana_slug` as a fresh process vs `python -c 'import pinocchio'`
7. stacks      generated stacks: time to a simulated tau within 0.1%, slosh_pin defaults vs MuJoCo RK4; RHS cost; 4x2 sweep
8. montecarlo  a 100,000-sample linear Monte Carlo over pivot damping and stiffness: affine fast path vs per point
9. kinds       benchmark 7's MuJoCo comparison on PER_KIND random stacks of each kind (smallest, median ratio)

Everything reported is a ratio measured in this run; absolute times (min/median/max over repeats) are
context. ``--quick`` (the CI smoke test, about a minute) shortens runs and repeats; it must run, not be
fast. MuJoCo (``pip install mujoco``, the ``bench`` extra) is a benchmark-only dependency.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

BENCHES = ("timeconst", "throughput", "sweep", "scaling", "memory", "startup", "stacks", "montecarlo", "kinds")


def _args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="short runs and few repeats (CI smoke test)")
    ap.add_argument("--json", metavar="FILE", help="also write all numbers to FILE")
    ap.add_argument("--only", nargs="+", choices=BENCHES, help="run only these benchmarks")
    ap.add_argument("--blas-threads", type=int, metavar="N",
                    help="set OPENBLAS/OMP/MKL thread counts before numpy loads (default: leave as is)")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = _args(argv)
    if args.blas_threads:
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[var] = str(args.blas_threads)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import numpy as np  # noqa: F401  (after the BLAS settings)
    try:
        import mujoco
        import threadpoolctl  # noqa: F401
    except ImportError as e:
        print(f"benchmarks/run.py: {e.name} is missing; the benchmarks need: pip install mujoco threadpoolctl",
              file=sys.stderr)
        return 2
    import pinocchio
    import slosh_pin

    import bench_kinds
    import bench_memory
    import bench_scaling
    import bench_montecarlo
    import bench_stacks
    import bench_startup
    import bench_sweep
    import bench_throughput
    import bench_timeconst
    mods = {"timeconst": bench_timeconst, "throughput": bench_throughput, "sweep": bench_sweep,
            "scaling": bench_scaling, "memory": bench_memory,
            "startup": bench_startup, "stacks": bench_stacks, "montecarlo": bench_montecarlo,
            "kinds": bench_kinds}
    env = {"python": platform.python_version(), "slosh_pin": slosh_pin.__version__, "pin": pinocchio.__version__,
           "mujoco": mujoco.__version__, "cpus": os.cpu_count(), "machine": platform.machine(),
           "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
           "blas_threads": {v: os.environ.get(v) for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")},
           "quick": args.quick}
    print(f"# slosh_pin benchmarks ({'quick' if args.quick else 'full'})\n")
    print("environment: " + ", ".join(f"{k}={v}" for k, v in env.items()) + "\n")
    results = {"environment": env}
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="slosh_bench_") as work:
        for name in args.only or BENCHES:
            t0 = time.perf_counter()
            print(f"## {name}\n", flush=True)
            if name == "sweep":  # simulate points on benchmark 1's cheapest accurate rk8 route
                route = results.get("timeconst", {}).get("routes", {}).get("slosh_pin rk8")
                r = mods[name].run(Path(work), args.quick, sim_route=route)
            else:
                r = mods[name].run(Path(work), args.quick)
            r["wall_s"] = time.perf_counter() - t0
            print(r.pop("text"))
            print(f"\n({name}: {r['wall_s']:.1f} s)\n", flush=True)
            results[name] = r
    results["wall_s"] = time.perf_counter() - t_all
    print(f"total {results['wall_s']:.1f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2, default=_jsonable))
        print(f"wrote {args.json}")
    return 0


def _jsonable(x):
    import numpy as np
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


if __name__ == "__main__":
    sys.exit(main())
