"""The solver's worker threads: the Galerkin assembly's row blocks and contractions side by side.

The assembly is numpy work that releases the GIL (kernel arrays and matrix products), so its
independent blocks run on the cores at once, each with one BLAS thread. Threads are used only
under the one-BLAS-thread policy of :mod:`superhelix_ros.compute_policy` (every entry point
sets it): a program that leaves BLAS threaded gets its parallelism from BLAS, and this stays
serial. Only numpy work is put on threads: scipy's LU solves on one factorisation from two threads
corrupted the heap here (``malloc(): invalid size``, scipy 1.17). Processes that leave the
cores to something else set one thread: ``superhelix sweep`` workers (one process per core)
and the ROS nodes (their stepping loop). The results do not depend on the number of threads:
each block is the same computation either way.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ThreadPoolExecutor, wait
from typing import TypeVar

__all__ = ["MAX_THREADS", "solver_threads", "set_solver_threads", "map_in_threads"]

#: Most threads used by default.
MAX_THREADS = 4

T = TypeVar("T")
R = TypeVar("R")

_threads: int | None = None


def _available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def solver_threads() -> int:
    """Threads for independent blocks of work: :func:`set_solver_threads`'s value, else the cores
    this process may run on, at most :data:`MAX_THREADS`."""
    if _threads is not None:
        return _threads
    return max(1, min(MAX_THREADS, _available_cores()))


def set_solver_threads(count: int | None) -> None:
    """Use ``count`` threads (1: serial) for independent blocks in this process; None restores
    the default. ValueError outside 1 to 64."""
    global _threads
    if count is not None and (isinstance(count, bool) or not isinstance(count, int)
                              or not 1 <= count <= 64):
        raise ValueError(f"solver threads = {count!r} is out of range: allowed 1 to 64")
    _threads = count


def _reset_after_fork() -> None:
    global _pool, _pool_size, _pool_lock
    # a forked child has none of the parent's threads, and a lock another thread held at the
    # fork would stay held
    _pool, _pool_size, _pool_lock = None, 0, threading.Lock()


_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_pool_lock = threading.Lock()
os.register_at_fork(after_in_child=_reset_after_fork)


def _submit(fn: Callable[[T], R], items: list[T], size: int) -> list[Future]:
    """Submit every item to the shared pool of ``size`` threads (made anew when the size
    changed; the old pool still runs what it was given), under the lock: a pool is never
    shut down between being taken and being given work."""
    global _pool, _pool_size
    with _pool_lock:
        if _pool is None or _pool_size != size:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool = ThreadPoolExecutor(max_workers=size, thread_name_prefix="solver",
                                       initializer=_mark_worker)
            _pool_size = size
        return [_pool.submit(fn, item) for item in items]


_local = threading.local()
_blas = None


def _blas_single_threaded() -> bool:
    """Whether every BLAS loaded at the first call (numpy's, which the pool threads use, and
    scipy's: the solver imports both) runs one thread per call. Concurrent calls into an
    OpenBLAS that runs its own threads corrupt its memory (seen here: ``malloc(): invalid
    size``), so the pool is used only under the one-thread policy of
    :mod:`superhelix_ros.compute_policy`."""
    global _blas
    try:
        if _blas is None:
            from threadpoolctl import ThreadpoolController

            _blas = ThreadpoolController()
        return all(lib.get_num_threads() == 1 for lib in _blas.lib_controllers)
    except Exception:  # noqa: BLE001 - no threadpoolctl or an unknown library: stay serial
        return False


def _mark_worker() -> None:
    _local.worker = True


def map_in_threads(fn: Callable[[T], R], items: Iterable[T], serial: bool = False) -> list[R]:
    """``[fn(item) for item in items]`` computed on the shared pool of :func:`solver_threads`
    threads (several callers share it), or in this thread when ``serial``, for one item, with
    one thread, from a pool thread, or while BLAS runs threads of its own. On the pool the
    first exception is raised after every item has finished; in this thread, at once."""
    items = list(items)
    nested = getattr(_local, "worker", False)  # a pool thread waiting on the pool could deadlock
    size = solver_threads()
    if serial or nested or size <= 1 or len(items) <= 1 or not _blas_single_threaded():
        return [fn(item) for item in items]
    futures = _submit(fn, items, size)
    wait(futures)
    return [future.result() for future in futures]
