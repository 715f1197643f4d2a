"""Running a sweep: only the points missing from the results file, serially, on a local
process pool (all cores by default) or on a Dask cluster (``tcp://host:port``), appending each
row as it finishes. Points are scheduled longest first (:func:`estimated_cost`); results depend
only on the points, never on the schedule."""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import BrokenExecutor, ProcessPoolExecutor, as_completed
from functools import partial
from typing import Any

from ..model.accuracy import TOLERANCE
from ..model.errors import SuperhelixError
from .evaluate import COLUMNS, estimated_cost, evaluate
from .grid import point_key
from .store import ResultStore

__all__ = ["run_sweep", "pool_map", "SCHEDULERS"]

SCHEDULERS = ("serial", "local")


def _serial(points: Sequence[dict], tol: float) -> Iterator[dict[str, Any]]:
    for point in points:
        yield evaluate(point, tol)


def _worker_start(pids) -> None:
    """Worker initialiser: one BLAS thread; Ctrl-C is left to the parent (which keeps the
    finished rows and stops the workers); the worker's pid is reported to the parent; and on
    Linux the worker gets SIGTERM when the parent dies (no orphans after a kill -9)."""
    from ..compute_policy import use_compute_policy
    from ..model.workers import set_solver_threads

    parent = os.getppid()
    try:  # first, so that a parent killed from here on takes the worker with it
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(0)
    use_compute_policy()
    set_solver_threads(1)  # one worker process per core already
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    pids.put(os.getpid())


def _stop_workers(pids) -> None:
    """Terminate every worker that reported its pid."""
    while not pids.empty():
        try:
            os.kill(pids.get(), signal.SIGTERM)
        except ProcessLookupError:
            pass


def pool_map(fn: Callable[[Any], Any], items: Sequence[Any], workers: int | None = None,
             after_crash: str = "run the same command again") -> Iterator[Any]:
    """``fn(item)`` for every item on a local process pool (``workers`` or every core, never
    more than the items), each result yielded as it finishes. Workers run one BLAS and one
    solver thread, leave Ctrl-C to this process and die with it; an interruption stops them
    (unfinished items are dropped). A worker that dies is a SuperhelixError ending with
    ``after_crash`` (what the user can do). ``fn`` must be a module-level function (it is
    pickled)."""
    # fork when this process has no other threads (no main-module re-import, so scripts need
    # no __main__ guard); else a fork server, so workers inherit no threads (e.g. DDS's)
    method = "fork" if threading.active_count() == 1 else "forkserver"
    ctx = multiprocessing.get_context(method)
    pids = ctx.SimpleQueue()
    count = min(workers or os.cpu_count() or 1, max(1, len(items)))  # no idle processes
    pool = ProcessPoolExecutor(max_workers=count, mp_context=ctx,
                               initializer=_worker_start, initargs=(pids,))
    try:
        futures = [pool.submit(fn, item) for item in items]
        for future in as_completed(futures):
            try:
                result = future.result()
            except BrokenExecutor as err:
                raise SuperhelixError(f"a worker process died ({type(err).__name__}: {err}); "
                                      f"{after_crash}") from None
            yield result
    except BaseException:
        # interrupted (or a worker died): stop the workers now
        _stop_workers(pids)
        raise
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def _local(points: Sequence[dict], tol: float, workers: int | None
           ) -> Iterator[dict[str, Any]]:
    yield from pool_map(partial(evaluate, tol=tol), points, workers,
                        "every finished row is kept: run the same command again to compute "
                        "the rest")


def _dask(points: Sequence[dict], tol: float, address: str
          ) -> Iterator[dict[str, Any]]:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise SuperhelixError("--scheduler tcp://… needs dask.distributed: pip install "
                              "'superhelix_ros[dask]'") from None
    try:
        client = Client(address, timeout="10s")
    except ValueError as err:  # an address distributed cannot parse
        raise SuperhelixError(f"--scheduler {address!r}: {err}: allowed serial, local or a "
                              "Dask scheduler address such as tcp://host:8786") from None
    except (OSError, TimeoutError) as err:
        raise SuperhelixError(f"cannot reach the Dask scheduler at {address}: {err}") from None
    try:
        futures = {client.submit(evaluate, p, tol, key=f"superhelix-{point_key(p)}",
                                 pure=False): p for p in points}
        for future in dask_completed(list(futures)):
            try:
                yield future.result()
            except Exception as err:  # noqa: BLE001 - Dask names the task that kills workers
                yield _crashed(futures[future], err)
    finally:
        client.close()


def _crashed(point: dict, err: BaseException) -> dict[str, Any]:
    row = {c: point.get(c) for c in COLUMNS}
    row.update(key=point_key(point), status="error", error=f"worker failed: {err!r}")
    return row


def _finished(store: ResultStore, key: str, tol: float) -> bool:
    """A stored row answers the point: an error row (``--retry-failed`` drops those), or a
    result certified to ``tol`` or tighter (a rerun with a tighter ``--tol`` recomputes)."""
    row = store.rows.get(key)
    if row is None:
        return False
    if row["status"] == "error":
        return True
    stored = row.get("tolerance")
    return isinstance(stored, float) and stored <= tol * (1 + 1e-12)


def run_sweep(points: Sequence[dict], store: ResultStore, scheduler: str = "local",
              workers: int | None = None, tol: float = TOLERANCE,
              progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Compute the points not yet in ``store`` (or stored at a looser tolerance than ``tol``)
    and return every point's row in grid order.
    ``scheduler``: 'serial', 'local' (process pool, ``workers`` or all cores) or the address
    of a Dask scheduler."""
    keys = [point_key(p) for p in points]
    if len(set(keys)) != len(keys):
        raise SuperhelixError("the sweep has duplicate points")
    todo = [p for p, k in zip(points, keys, strict=True) if not _finished(store, k, tol)]
    # longest first: the last points to finish are short, so no worker idles at the end
    todo.sort(key=estimated_cost, reverse=True)
    done = len(points) - len(todo)
    if progress:
        progress(done, len(points))
    if todo:
        if scheduler == "serial" or (scheduler == "local" and len(todo) == 1):
            rows = _serial(todo, tol)
        elif scheduler == "local":
            rows = _local(todo, tol, workers)
        elif "://" in scheduler:
            rows = _dask(todo, tol, scheduler)
        else:
            raise SuperhelixError(f"scheduler = {scheduler!r} is not known: allowed serial, "
                                  "local or a Dask address tcp://host:port")
        for row in rows:
            store.append(row)
            done += 1
            if progress:
                progress(done, len(points))
    return store.finalize(keys)
