"""Sweeps: value specs, parallel == serial point by point, a real Dask LocalCluster, failures kept."""
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import slosh_pin as sp
from slosh_pin import SloshModelError
from slosh_pin.studies.evaluate import Study
from slosh_pin.studies.executors import _chunk, resolve_workers, run_dask, run_pool, run_serial
from slosh_pin.studies.sweep import parse_values, sweep


def same(a: list[dict], b: list[dict]) -> bool:
    """Row tables equal value by value (NaN, e.g. tau_err_s of a linear point, equal to NaN)."""
    def key(r):
        return {k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
    return [key(r) for r in a] == [key(r) for r in b]


def test_parse_values():
    assert list(parse_values("1,2.5,4")) == [1.0, 2.5, 4.0]
    assert parse_values("0:10:11") == pytest.approx(np.arange(11.0))
    assert parse_values("1:100:3:log") == pytest.approx([1, 10, 100])
    for bad in ("", "1:2", "1:2:0", "1:2:3:lin", "a,b", "0:1:3:log", "1,inf", []):
        with pytest.raises(SloshModelError):
            parse_values(bad)
    with pytest.raises(SloshModelError, match="log range needs START > 0"):  # its own message (issue 12)
        parse_values("0:10:5:log")
    with pytest.raises(SloshModelError, match="beyond the limit"):  # refused before allocating 1e12
        parse_values("0:1:1000000000000")


def test_parallel_equals_serial(triana_pendulum):
    vary = {"tank_pivot.damping": "1:40:24:log"}
    serial = sweep(triana_pendulum, vary, workers=1)
    parallel = sweep(triana_pendulum, vary, workers=2)
    assert same(serial, parallel)


def test_in_memory_overrides_reach_the_workers(triana_pendulum):
    sm = triana_pendulum.with_params(tank_pivot_stiffness=(30.0, 30.0, 0.0))
    rows = sweep(sm, {"rpm": [52.0, 68.0]}, workers=2)
    for r in rows:
        assert r["tau_s"] == pytest.approx(sp.time_constant(sm, r["rpm"]).tau_s, rel=1e-12)


def _die_on_rpm_61(points, timeout):
    """Chunk runner that kills its worker process for the 61 rpm point."""
    if (61.0,) in points:
        os._exit(1)
    return _chunk(points, timeout)


def test_dead_worker_loses_only_its_point(triana_pendulum):
    study = Study(triana_pendulum, ["rpm"])
    points = [(float(r),) for r in range(55, 67)]
    out = run_pool(study, points, 2, fn=_die_on_rpm_61)
    for p, res in zip(points, out):
        if p == (61.0,):
            assert res["error"] == "worker process died" and math.isnan(res["tau_s"])
        else:
            assert res["error"] == ""
            assert res["tau_s"] == pytest.approx(sp.time_constant(triana_pendulum, p[0]).tau_s, rel=1e-12)


def test_failing_point_is_reported_not_dropped(triana_slug):
    # 0.3 s of simulation is too short to fit: each point fails with a message, none is dropped
    rows = sweep(triana_slug, {"rpm": [60.0, 68.0]}, method="simulate", workers=1, duration=0.3)
    assert len(rows) == 2
    assert all("cannot fit" in r["error"] and math.isnan(r["tau_s"]) for r in rows)


def test_dask_local_cluster_matches_serial(triana_pendulum):
    distributed = pytest.importorskip("distributed")
    vary = {"tank_pivot.damping": [1.0, 4.569, 13.2, 40.0], "rpm": [52.0, 68.0]}
    serial = sweep(triana_pendulum, vary, workers=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        on_cluster = sweep(triana_pendulum, vary, dask=cluster.scheduler_address)
    assert len(on_cluster) == len(serial) == 8
    assert same(serial, on_cluster)


def test_bad_dask_address(triana_pendulum):
    pytest.importorskip("distributed")
    with pytest.raises(SloshModelError, match="cannot connect"):
        sweep(triana_pendulum, {"rpm": [60.0]}, dask="tcp://127.0.0.1:1")


def _blas_threads(points, timeout):
    import numpy  # noqa: F401  (the BLAS a worker uses is numpy's)
    from threadpoolctl import threadpool_info
    return [sorted({p["num_threads"] for p in threadpool_info()}) for _ in points]


def test_local_workers_run_one_blas_thread():
    """n workers on n cores: each gets one BLAS thread (the default is one per core in every worker)."""
    if _blas_threads([()], None) == [[1]]:
        pytest.skip("one BLAS thread here already: nothing to limit on this machine")
    study = Study(sp.load("triana_pendulum"), ["rpm"])
    assert run_pool(study, [(60.0,)] * 4, 2, fn=_blas_threads) == [[1]] * 4


def test_short_linear_sweep_skips_the_pool(triana_pendulum, monkeypatch):
    """A default-workers linear sweep whose points would take under SERIAL_BUDGET_S here runs here
    (quicker than starting a pool); same numbers as an explicit pool; a slow one still gets the pool."""
    import importlib
    sweep_mod = importlib.import_module("slosh_pin.studies.executors")
    grid = {"tank_pivot.damping": "1:20:6"}
    pooled = sweep(triana_pendulum, grid, workers=2)

    def no_pool(*a, **k):
        raise AssertionError("a pool was started")
    monkeypatch.setattr(sweep_mod, "run_pool", no_pool)
    here = sweep(triana_pendulum, grid)
    assert [r["tau_s"] for r in here] == pytest.approx([r["tau_s"] for r in pooled], rel=1e-12)
    with pytest.raises(AssertionError, match="pool was started"):
        sweep(triana_pendulum, grid, workers=2)
    monkeypatch.setattr(sweep_mod, "SERIAL_BUDGET_S", 0.0)  # as if each point took long
    monkeypatch.setattr(sweep_mod.os, "cpu_count", lambda: 2)  # (a 1-core runner has no pool to start)
    with pytest.raises(AssertionError, match="pool was started"):
        sweep(triana_pendulum, grid)


class Hang(Study):
    """A study whose 61 rpm point hangs (and says where it runs), the others as usual."""

    def _run(self, values):
        if values == (61.0,):
            if self.options.get("pid_file"):
                with open(self.options["pid_file"], "a") as f:
                    f.write(f"{os.getpid()}\n")
            time.sleep(60)
        return super()._run(values)


class Spin(Study):
    """A study whose point 61 rpm hangs in Python code (a busy loop: what a stuck simulation is)."""

    def _run(self, values):
        if values == (61.0,):
            end = time.monotonic() + 60
            while time.monotonic() < end:
                pass
        return super()._run(values)


def test_point_timeout_on_dask_worker_threads(triana_pendulum):
    """(Was silently ignored: Dask runs tasks in threads, where no SIGALRM arrives.) On a local
    cluster of worker threads the hanging point is marked timed out and the others are the serial
    answers."""
    distributed = pytest.importorskip("distributed")
    study = Spin(triana_pendulum, ["rpm"])
    points = [(60.0,), (61.0,), (62.0,)]
    start = time.perf_counter()
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        rows = run_dask(study, points, cluster.scheduler_address, timeout=0.5)
    assert time.perf_counter() - start < 30
    assert "timed out after 0.5 s" in rows[1]["error"] and math.isnan(rows[1]["tau_s"])
    serial = run_serial(study, [points[0], points[2]])
    assert [rows[0], rows[2]] == serial


def test_point_timeout_marks_a_hanging_point(triana_pendulum):
    study = Hang(triana_pendulum, ["rpm"])
    points = [(60.0,), (61.0,), (62.0,)]
    start = time.perf_counter()
    for rows in (run_serial(study, points, timeout=0.5), run_pool(study, points, 2, timeout=0.5)):
        assert "timed out after 0.5 s" in rows[1]["error"] and math.isnan(rows[1]["tau_s"])
        assert rows[0]["error"] == rows[2]["error"] == ""
    assert time.perf_counter() - start < 20


_ORPHAN = """
import sys
sys.path.insert(0, {tests!r})
import slosh_pin as sp
from test_sweep import Hang
from slosh_pin.studies.executors import run_pool
study = Hang(sp.load("triana_pendulum"), ["rpm"])
study.options = {{"pid_file": {pid_file!r}}}
run_pool(study, [(61.0,), (61.0,)], 2)
"""


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as f:
            return "\\nState:\\tZ" not in f.read()
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="needs Linux /proc")
def test_workers_die_with_their_parent(tmp_path):
    """A sweep killed by SIGKILL leaves no worker behind (PR_SET_PDEATHSIG; issue 12, item 4)."""
    pid_file = tmp_path / "pids"
    code = _ORPHAN.format(tests=os.path.dirname(__file__), pid_file=str(pid_file))
    parent = subprocess.Popen([sys.executable, "-c", code])
    deadline = time.time() + 60
    while time.time() < deadline and len(pid_file.read_text().split() if pid_file.exists() else []) < 2:
        time.sleep(0.2)
    workers = [int(p) for p in pid_file.read_text().split()]
    assert len(workers) == 2 and all(_alive(p) for p in workers)
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.1)
    assert not any(_alive(p) for p in workers)


def test_workers_capped_at_the_cores(triana_pendulum, monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    with pytest.warns(RuntimeWarning, match="capped at the 2 cores"):
        assert resolve_workers(1000) == 2
    for bad in (0, -3, True, 2.0):
        with pytest.raises(SloshModelError, match="whole number >= 1"):
            resolve_workers(bad)


def test_lost_dask_scheduler_fails_the_study(triana_pendulum):
    """A scheduler that goes away mid-study: an error, never a minimum over the points that came back."""
    distributed = pytest.importorskip("distributed")
    import threading
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None)
    study = Hang(triana_pendulum, ["rpm"])
    closer = threading.Timer(4.0, cluster.close)
    closer.start()
    with pytest.raises(SloshModelError, match="lost the scheduler") as e:
        run_dask(study, [(60.0,), (61.0,)], cluster.scheduler_address)
    closer.join()
