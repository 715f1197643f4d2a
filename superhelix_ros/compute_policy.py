"""The compute policy of every entry point (the CLI, the ROS executables, sweep workers,
benchmarks and the test suite): one BLAS thread per process, and numpy's large arrays on
ordinary pages.

- **One BLAS thread.** The Galerkin matrices are a few hundred rows: a threaded BLAS spends
  more on synchronisation than it gains (Culicoides opposite: 84 ms with two OpenBLAS threads,
  47 ms with one), and the node's real-time loop must not compete with BLAS threads for the two
  cores.
- **No transparent huge pages for numpy.** numpy asks the kernel for huge pages on every array
  of 4 MB or more (``madvise(MADV_HUGEPAGE)``). Where the kernel then compacts memory
  synchronously (``/sys/kernel/mm/transparent_hugepage/defrag`` = ``madvise``, as on these
  machines), the first touch of a fresh array stalls: 1.7 s for 100 MB in a new process against
  0.03 s on ordinary pages, and the solver allocates a few hundred MB per Galerkin system at
  700 modes. Its matrix products are as fast either way (67 against 68 GFlop/s for the
  assembly's kernel block product).
- **Freed memory kept for the next system (glibc; the command line, sweep workers and
  benchmarks).** glibc serves every allocation above 32 MB from a fresh ``mmap`` and returns it
  on ``free``, so each Galerkin system touched its arrays' pages anew (0.4-0.6 s of kernel time
  in a certified Tenebrio or Ceratitis run, and page faults serialise the assembly's two
  threads). With ``heap=True`` large arrays come from the main heap (``M_MMAP_MAX`` = 0) and
  its free top is returned to the system only beyond :data:`TRIM_THRESHOLD`
  (``M_TRIM_THRESHOLD``): the peak resident memory is unchanged (220 MB for Tenebrio opposite
  either way) and the kernel time falls to 0.1-0.2 s. The price: the process keeps its peak
  (207 MB after that run against 146 MB without), and memory freed below live allocations
  stays with it, as small allocations always do. A thread's own arena still maps anything
  above 64 MB afresh, so the policy helps the main thread most. The ROS nodes, which run for
  hours and certify in a background thread, use ``heap=False``.

The library itself never changes either; programs call :func:`use_compute_policy` once at
start-up.
"""

from __future__ import annotations

import ctypes
import os
import platform

__all__ = ["use_compute_policy", "TRIM_THRESHOLD"]

#: Free memory at the top of the heap beyond this is returned to the system (bytes).
TRIM_THRESHOLD = 1 << 30
_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4  # glibc's mallopt parameters (malloc.h)

_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

_limiter = None


def use_compute_policy(heap: bool = True) -> None:
    """For the rest of the process and its children (idempotent): limit every BLAS/OpenMP pool
    to one thread (those loaded now through threadpoolctl, those loaded later and child
    processes through ``OPENBLAS_NUM_THREADS`` and its kin), turn off numpy's huge-page
    advice (now, and through ``NUMPY_MADVISE_HUGEPAGE=0`` in children), and with ``heap``,
    under glibc, serve large arrays from the heap and keep its free top up to
    :data:`TRIM_THRESHOLD` (``mallopt``; this process and its forks). A missing threadpoolctl
    leaves the loaded pools at their defaults; another C library keeps its allocator's
    defaults."""
    global _limiter
    if _limiter is not None:
        return
    # a BLAS loaded later (scipy's own OpenBLAS, on the first solve) reads these when it loads;
    # threadpoolctl below only reaches the libraries already loaded
    for name in _THREAD_VARIABLES:
        os.environ[name] = "1"
    os.environ["NUMPY_MADVISE_HUGEPAGE"] = "0"
    import numpy

    multiarray = getattr(getattr(numpy, "_core", None), "multiarray", None)
    advise = getattr(multiarray, "_set_madvise_hugepage", None)
    if advise is not None:  # numpy >= 2 (an older numpy keeps its default)
        advise(False)
    if heap:
        _keep_freed_memory()
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        return
    _limiter = threadpool_limits(limits=1)


def _keep_freed_memory() -> bool:
    """Under glibc: no ``mmap`` for large allocations, and the heap trimmed only beyond
    :data:`TRIM_THRESHOLD`. True when both settings were taken."""
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # pragma: no cover - glibc always has it
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(_M_MMAP_MAX, 0)) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
