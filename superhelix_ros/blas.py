"""The BLAS thread policy of every entry point (the CLI, the ROS executables, sweep workers,
benchmarks and the test suite): one BLAS thread per process.

The Galerkin matrices are a few hundred rows: a threaded BLAS spends more on synchronisation
than it gains (Culicoides opposite: 84 ms with two OpenBLAS threads, 47 ms with one), and the
node's real-time loop must not compete with BLAS threads for the two cores. The library itself
never changes threads; programs call :func:`use_one_blas_thread` once at start-up.
"""

from __future__ import annotations

__all__ = ["use_one_blas_thread"]

_limiter = None


def use_one_blas_thread() -> None:
    """Limit every loaded BLAS/OpenMP pool to one thread for the rest of the process
    (threadpoolctl; idempotent; a missing threadpoolctl leaves the defaults)."""
    global _limiter
    if _limiter is not None:
        return
    try:
        import numpy  # noqa: F401 - load the BLAS so that threadpoolctl sees it
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        return
    _limiter = threadpool_limits(limits=1)
