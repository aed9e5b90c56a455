"""Where a study's points run: in this process, on local worker processes, or on a Dask cluster.

Every executor takes a :class:`~slosh_pin.studies.evaluate.Study` (sent to each worker once, model
included) and a list of value tuples, and returns one row per point in order.

* Local workers: at most one per core (more only fight over the cores: capped, with a warning); one
  BLAS thread each; each asks the kernel to end it when its parent dies (``PR_SET_PDEATHSIG`` on Linux)
  and checks its parent as it starts, so a killed sweep leaves no worker behind. A worker that dies
  loses only its own point (the others of its chunk are rerun alone).
* ``point_timeout`` (s): a point still running after it is marked "timed out" and the study goes on.
  In a process's main thread (serial, local workers) a SIGALRM interrupts it; in any other thread (a
  Dask worker runs its tasks in threads, where no signal arrives) a watchdog timer raises the timeout
  in that thread (``PyThreadState_SetAsyncExc``). Either way Python code is interrupted, one long C
  call only once it returns.
* Dask: the scheduler must be one you trust: Dask's protocol is pickle, and unpickling runs code.
  A point whose worker dies (KilledWorker) is kept as a failed row; losing the scheduler itself is a
  SloshModelError, so no minimum is ever reported over a partial table.
"""
from __future__ import annotations

import ctypes
import os
import signal
import threading
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

from threadpoolctl import threadpool_limits

from ..errors import SloshModelError
from .evaluate import Study, failed

_STUDY: Study | None = None  # the study of this worker process (set by the pool initializer)
PR_SET_PDEATHSIG = 1


class PointTimeout(BaseException):
    """Raised in a point that ran past its timeout (a BaseException: Study.run must not catch it)."""


def resolve_workers(workers: int | None) -> int:
    """The number of local processes: default all cores; at most the core count (warning); >= 1."""
    cores = os.cpu_count() or 1
    if workers is None:
        return cores
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SloshModelError(f"workers={workers!r} (--workers): give a whole number >= 1 (1 = in this process)")
    if workers > cores:
        warnings.warn(f"workers={workers}: capped at the {cores} cores of this machine", RuntimeWarning,
                      stacklevel=3)
        return cores
    return workers


def _on_alarm(signum, frame):
    raise PointTimeout


def _timed_out(timeout: float) -> dict:
    return failed(f"timed out after {timeout:g} s (--point-timeout)")


def run_point(study: Study, values, timeout: float | None = None) -> dict:
    """``study.run(values)``, marked as timed out after ``timeout`` s (module doc)."""
    if not timeout:
        return study.run(values)
    if threading.current_thread() is not threading.main_thread():
        return _run_watched(study, values, timeout)
    old = signal.signal(signal.SIGALRM, _on_alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        return study.run(values)
    except PointTimeout:
        return _timed_out(timeout)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _run_watched(study: Study, values, timeout: float) -> dict:
    """run_point off the main thread: a timer thread raises PointTimeout in this one after ``timeout``
    s, unless the point has finished (the lock orders the two, so a finished point is never hit)."""
    target, lock, done = threading.get_ident(), threading.Lock(), []

    def fire():
        with lock:
            if not done:
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(target), ctypes.py_object(PointTimeout))

    timer = threading.Timer(timeout, fire)
    timer.daemon = True
    try:
        timer.start()
        try:
            return study.run(values)
        finally:
            with lock:
                done.append(True)
            timer.cancel()
    except PointTimeout:  # raised in the point, or (fired just before it finished) in the finally above
        return _timed_out(timeout)


def _init_worker(study: Study, parent: int) -> None:
    """Pool start-up: this worker's study; die with the parent; one BLAS thread (n workers fill n
    cores; one thread per core in every worker slowed many-tank eigenproblems 10-40x)."""
    global _STUDY
    _STUDY = study
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler (the CLI's SIGTERM = Ctrl+C)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # not Linux: the parent check below still catches an orphan
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    threadpool_limits(1)


def _chunk(points, timeout) -> list[dict]:
    return [run_point(_STUDY, p, timeout) for p in points]


def _kill(ex: ProcessPoolExecutor) -> None:
    """Stop a pool at once (an interrupt): terminate its workers, drop what is queued."""
    for p in list(getattr(ex, "_processes", {}).values()):
        p.terminate()
    ex.shutdown(wait=False, cancel_futures=True)


def run_pool(study: Study, points: list, n: int, timeout=None, bar=None, fn=None) -> list[dict]:
    """Run ``points`` on ``n`` local processes in chunks (``fn(points, timeout)``, default
    :func:`_chunk`). A broken pool loses the chunks in flight: each lost point is rerun alone in a
    fresh process, so only a point that itself kills its worker fails ("worker process died")."""
    fn = fn or _chunk
    out: list = [None] * len(points)
    lost: list[int] = []
    size = max(1, min(500, len(points) // (4 * n)))
    ex = ProcessPoolExecutor(n, initializer=_init_worker, initargs=(study, os.getpid()))
    try:
        futs = {ex.submit(fn, points[i:i + size], timeout): range(i, min(i + size, len(points)))
                for i in range(0, len(points), size)}
        for f in as_completed(futs):
            try:
                for i, row in zip(futs[f], f.result()):
                    out[i] = row
            except BrokenProcessPool:
                lost.extend(futs[f])
                continue
            bar and bar.update(len(futs[f]))
    except BaseException:
        _kill(ex)
        raise
    ex.shutdown()
    for i in sorted(lost):
        out[i] = _alone(study, points[i], timeout, fn)
        bar and bar.update()
    return out


def _alone(study: Study, point, timeout, fn) -> dict:
    with ProcessPoolExecutor(1, initializer=_init_worker, initargs=(study, os.getpid())) as ex:
        try:
            return ex.submit(fn, [point], timeout).result()[0]
        except BrokenProcessPool:
            return failed("worker process died")


def run_serial(study: Study, points: list, timeout=None, bar=None) -> list[dict]:
    out = []
    for p in points:
        out.append(run_point(study, p, timeout))
        bar and bar.update()
    return out


def _dask_chunk(study: Study, points, timeout) -> list[dict]:
    return [run_point(study, p, timeout) for p in points]


def run_dask(study: Study, points: list, address: str, timeout=None, bar=None) -> list[dict]:
    """Run ``points`` on the Dask scheduler at ``address`` (see the module doc: trust it)."""
    try:
        from distributed import Client, as_completed as dask_completed  # (optional extra)
    except ImportError:
        raise SloshModelError("--dask needs the distributed extra: pip install 'slosh_pin[distributed]'") from None
    try:
        client = Client(address, timeout="10s")
    except Exception as e:
        raise SloshModelError(f"--dask {address}: cannot connect to the scheduler ({e})") from None
    try:
        shared = client.scatter(study, broadcast=True)
        size = max(1, min(200, len(points) // 64))
        starts = range(0, len(points), size)
        futs = [client.submit(_dask_chunk, shared, points[i:i + size], timeout, pure=False) for i in starts]
        index = {f.key: i for f, i in zip(futs, starts)}
        out: list = [None] * len(points)
        for f in dask_completed(futs):
            i = index[f.key]
            out[i:i + size] = _dask_rows(f, client, address, len(points[i:i + size]))
            bar and bar.update(len(points[i:i + size]))
        return out
    finally:
        client.close()


def _dask_rows(f, client, address: str, n: int) -> list[dict]:
    """A finished Dask chunk's rows; a dead worker fails its points; a lost scheduler fails the study."""
    try:
        return f.result()
    except Exception as e:
        if type(e).__name__ != "KilledWorker" or client.status != "running":
            raise SloshModelError(f"--dask {address}: lost the scheduler or the computation "
                                  f"({type(e).__name__}: {e}); no results over a partial table") from None
        return [failed(f"{type(e).__name__}: {e}")] * n


#: With the default workers, a linear study whose points would take less than this (s) in this process
#: runs here (timed on its first point): a pool takes ~0.2 s to start and fill, a Triana point 0.3 ms.
SERIAL_BUDGET_S = 0.5
#: Studies of more points than this are refused (with the estimated time) unless max_points says more.
MAX_POINTS = 1_000_000


def size_error(n: int, seconds_per_point: float, workers: int, limit: int) -> SloshModelError:
    hours = n * seconds_per_point / max(1, workers) / 3600
    return SloshModelError(
        f"{n:,} points is beyond the limit of {limit:,} (about {hours:.3g} h at {seconds_per_point * 1e3:.3g} ms "
        f"a point on {workers} worker(s)): fewer values or samples, or raise max_points (--max-points)")


def check_count(study: Study, n: int, first, workers: int | None = None, limit: int = MAX_POINTS) -> None:
    """Refuse a study of ``n`` points beyond ``limit`` before any is allocated, with an estimated time
    (one point, ``first``, timed here)."""
    if n <= limit:
        return
    start = time.perf_counter()
    study.run(first)
    raise size_error(n, time.perf_counter() - start, resolve_workers(workers), limit)


def run(study: Study, points: list, workers: int | None = None, dask: str | None = None,
        progress: bool = False, timeout: float | None = None) -> list[dict]:
    """Every point's row, in order, on the executor asked for (see the module doc)."""
    if not points:
        return []
    bar = None
    if progress:
        from tqdm import tqdm  # (optional: only for a progress bar on a terminal)
        bar = tqdm(total=len(points), unit="point", desc="study", leave=False)
    try:
        if dask:
            return run_dask(study, points, dask, timeout, bar)
        n = resolve_workers(workers)
        first = []
        if workers is None and n > 1 and study.method == "linear":
            # time one point here: a study that would take less than SERIAL_BUDGET_S this way stays here
            start = time.perf_counter()
            first = [run_point(study, points[0], timeout)]
            bar and bar.update()
            if (time.perf_counter() - start) * (len(points) - 1) < SERIAL_BUDGET_S:
                n = 1
            points = points[1:]
        if n <= 1 or len(points) <= 1:
            return first + run_serial(study, points, timeout, bar)
        return first + run_pool(study, points, n, timeout, bar)
    finally:
        if bar is not None:
            bar.close()
