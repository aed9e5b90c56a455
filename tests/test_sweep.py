"""Sweeps: value specs, parallel == serial point by point, a real Dask LocalCluster, failures kept."""
import math
import os

import numpy as np
import pytest

import slosh_pin as sp
from slosh_pin import SloshModelError
from slosh_pin.sweep import _chunk, _run_pool, _safe_point, parse_values, sweep


def test_parse_values():
    assert list(parse_values("1,2.5,4")) == [1.0, 2.5, 4.0]
    assert parse_values("0:10:11") == pytest.approx(np.arange(11.0))
    assert parse_values("1:100:3:log") == pytest.approx([1, 10, 100])
    for bad in ("", "1:2", "1:2:0", "1:2:3:lin", "a,b", "0:1:3:log", "1,inf"):
        with pytest.raises(SloshModelError):
            parse_values(bad)


def test_parallel_equals_serial(triana_pendulum):
    vary = {"tank_pivot.damping": "1:40:24:log"}
    serial = sweep(triana_pendulum, vary, workers=1)
    parallel = sweep(triana_pendulum, vary, workers=2)
    assert serial == parallel


def test_in_memory_overrides_reach_the_workers(triana_pendulum):
    sm = triana_pendulum.with_params(tank_pivot_stiffness=(30.0, 30.0, 0.0))
    rows = sweep(sm, {"rpm": [52.0, 68.0]}, workers=2)
    for r in rows:
        assert r["tau_s"] == pytest.approx(sp.time_constant(sm, r["rpm"]).tau_s, rel=1e-12)


def _die_on_rpm_61(jobs):
    """Chunk runner that kills its worker process for the 61 rpm point."""
    if any(j[1] == (("rpm", 61.0),) for j in jobs):
        os._exit(1)
    return _chunk(jobs)


def test_dead_worker_loses_only_its_point(triana_pendulum):
    src = triana_pendulum.source
    jobs = [(src, (("rpm", float(r)),), 60.0, "linear", ()) for r in range(55, 67)]
    out = _run_pool(jobs, 2, None, fn=_die_on_rpm_61)
    for job, res in zip(jobs, out):
        if job[1] == (("rpm", 61.0),):
            assert res["error"] == "worker process died" and math.isnan(res["tau_s"])
        else:
            assert res["error"] == ""
            assert res["tau_s"] == pytest.approx(_safe_point(*job)["tau_s"], rel=1e-12)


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
    for a, b in zip(serial, on_cluster):
        assert a == b


def test_bad_dask_address(triana_pendulum):
    pytest.importorskip("distributed")
    with pytest.raises(SloshModelError, match="cannot connect"):
        sweep(triana_pendulum, {"rpm": [60.0]}, dask="tcp://127.0.0.1:1")


def _blas_threads(jobs):
    import numpy  # noqa: F401  (the BLAS a worker uses is numpy's)
    from threadpoolctl import threadpool_info
    return [sorted({p["num_threads"] for p in threadpool_info()}) for _ in jobs]


def test_local_workers_run_one_blas_thread():
    """n workers on n cores: each gets one BLAS thread (the default is one per core in every worker)."""
    if _blas_threads([()]) == [[1]]:
        pytest.skip("one BLAS thread here already: nothing to limit on this machine")
    assert _run_pool([()] * 4, 2, None, fn=_blas_threads) == [[1]] * 4


def test_short_linear_sweep_skips_the_pool(triana_pendulum, monkeypatch):
    """A default-workers linear sweep whose points would take under SERIAL_BUDGET_S here runs here
    (quicker than starting a pool); same numbers as an explicit pool; a slow one still gets the pool."""
    import importlib
    sweep_mod = importlib.import_module("slosh_pin.sweep")
    grid = {"tank_pivot.damping": "1:20:6"}
    pooled = sweep(triana_pendulum, grid, workers=2)

    def no_pool(*a, **k):
        raise AssertionError("a pool was started")
    monkeypatch.setattr(sweep_mod, "_run_pool", no_pool)
    here = sweep(triana_pendulum, grid)
    assert [r["tau_s"] for r in here] == pytest.approx([r["tau_s"] for r in pooled], rel=1e-12)
    with pytest.raises(AssertionError, match="pool was started"):
        sweep(triana_pendulum, grid, workers=2)
    monkeypatch.setattr(sweep_mod, "SERIAL_BUDGET_S", 0.0)  # as if each point took long
    monkeypatch.setattr(sweep_mod.os, "cpu_count", lambda: 2)  # (a 1-core runner has no pool to start)
    with pytest.raises(AssertionError, match="pool was started"):
        sweep(triana_pendulum, grid)
