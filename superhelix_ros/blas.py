"""The BLAS thread policy of every entry point (the CLI, the ROS executables, sweep workers,
benchmarks and the test suite): one BLAS thread per process.

The Galerkin matrices are a few hundred rows: a threaded BLAS spends more on synchronisation
than it gains (Culicoides opposite: 84 ms with two OpenBLAS threads, 47 ms with one), and the
node's real-time loop must not compete with BLAS threads for the two cores. The library itself
never changes threads; programs call :func:`use_one_blas_thread` once at start-up.
"""

from __future__ import annotations

import os

__all__ = ["use_one_blas_thread"]

_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

_limiter = None


def use_one_blas_thread() -> None:
    """Limit every BLAS/OpenMP pool to one thread for the rest of the process: those loaded
    now through threadpoolctl, those loaded later (and child processes) through
    ``OPENBLAS_NUM_THREADS`` and its kin (idempotent; a missing threadpoolctl leaves the loaded
    ones at their defaults)."""
    global _limiter
    if _limiter is not None:
        return
    # a BLAS loaded later (scipy's own OpenBLAS, on the first solve) reads these when it loads;
    # threadpoolctl below only reaches the libraries already loaded
    for name in _THREAD_VARIABLES:
        os.environ[name] = "1"
    try:
        import numpy  # noqa: F401 - load the BLAS so that threadpoolctl sees it
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        return
    _limiter = threadpool_limits(limits=1)
