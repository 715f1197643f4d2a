"""The solver's worker threads (superhelix_ros.model.workers) and the BLAS thread policy."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from superhelix_ros.model import make_solver, preset, workers
from superhelix_ros.model.resolution import Resolution


@pytest.fixture
def two_threads():
    workers.set_solver_threads(2)
    yield
    workers.set_solver_threads(None)


def test_threaded_assembly_is_bit_for_bit_the_serial_one(two_threads):
    solver = make_solver(preset("tenebrio_molitor", "opposite"), resolution=Resolution(300, 40))
    d = solver.disc
    assert np.array_equal(d.panel, np.arange(d.size) // d.order)  # what the assembly assumes
    assert workers._blas_single_threaded()  # so the pool really is used below
    snap = solver.snapshot(0.7)
    threaded, _ = solver.galerkin_matrix(snap)
    workers.set_solver_threads(1)
    serial, _ = solver.galerkin_matrix(snap)
    assert np.array_equal(threaded, serial)


def test_callers_share_the_pool_while_its_size_changes(two_threads):
    errors, done = [], threading.Event()

    def call(k):
        while not done.is_set():
            try:
                assert workers.map_in_threads(lambda j: j, range(2 + k)) == list(range(2 + k))
            except Exception as err:  # noqa: BLE001 - collected for the assertion
                errors.append(err)
                return

    callers = [threading.Thread(target=call, args=(k,)) for k in range(4)]
    for t in callers:
        t.start()
    for size in [2, 3, 4] * 100:  # each change makes a new pool and shuts the old one down
        workers.set_solver_threads(size)
        time.sleep(1e-4)
    done.set()
    for t in callers:
        t.join(30)
    assert errors == []  # a pool shut down between being taken and given work raised


def test_map_in_threads_keeps_the_order_and_runs_on_the_pool(two_threads):
    names = workers.map_in_threads(lambda k: (k, threading.current_thread().name), range(6))
    assert [k for k, _ in names] == list(range(6))
    assert all(name.startswith("solver") for _, name in names)


def test_map_in_threads_raises_the_first_failure_after_the_rest_finished(two_threads):
    done = []

    def work(k):
        if k == 1:
            raise ValueError("item 1")
        done.append(k)
        return k

    with pytest.raises(ValueError, match="item 1"):
        workers.map_in_threads(work, range(4))
    assert sorted(done) == [0, 2, 3]


def test_map_in_threads_inside_a_pool_thread_runs_serially_instead_of_deadlocking(two_threads):
    inner = workers.map_in_threads(
        lambda k: workers.map_in_threads(lambda j: threading.current_thread().name, range(3)),
        range(2))
    for names in inner:  # each inner map ran in its own (pool) thread
        assert len(set(names)) == 1


def test_serial_work_stays_in_the_calling_thread(two_threads):
    here = threading.current_thread().name
    assert workers.map_in_threads(lambda k: threading.current_thread().name, range(3),
                                  serial=True) == [here] * 3


@pytest.mark.parametrize("count", [0, 65, 1.5, True, "2"])
def test_a_thread_count_outside_1_to_64_is_refused_with_its_value(count):
    with pytest.raises(ValueError, match=f"solver threads = {count!r} is out of range"):
        workers.set_solver_threads(count)


def test_threads_are_not_used_while_blas_runs_its_own(two_threads):
    from threadpoolctl import threadpool_limits

    here = threading.current_thread().name
    with threadpool_limits(limits=2):
        assert workers.map_in_threads(lambda k: threading.current_thread().name,
                                      range(3)) == [here] * 3


def test_one_blas_thread_reaches_a_blas_loaded_afterwards():
    # scipy loads its own OpenBLAS on first import; threadpoolctl alone limits only the loaded
    # ones (scipy's ran two threads under the policy before)
    code = (
        "from superhelix_ros.compute_policy import use_compute_policy\n"
        "import sys\n"
        "assert 'scipy' not in sys.modules\n"
        "use_compute_policy()\n"
        "import scipy.linalg\n"
        "from threadpoolctl import threadpool_info\n"
        "info = threadpool_info()\n"
        "assert len(info) >= 2 and all(i['num_threads'] == 1 for i in info), info\n"
        "print('ok')\n")
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_the_compute_policy_keeps_numpy_arrays_off_huge_pages_here_and_in_children():
    # numpy's huge-page advice stalls the first touch of large arrays on kernels that compact
    # memory synchronously (superhelix_ros.compute_policy)
    code = (
        "from superhelix_ros.compute_policy import use_compute_policy\n"
        "import os, subprocess, sys\n"
        "from numpy._core.multiarray import _set_madvise_hugepage as advise\n"
        "assert advise(True) is True\n"
        "use_compute_policy()\n"
        "assert advise(False) is False\n"
        "child = 'from numpy._core.multiarray import _set_madvise_hugepage as a; print(a(0))'\n"
        "print(subprocess.run([sys.executable, '-c', child], capture_output=True, text=True,"
        " check=True).stdout.strip())\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


@pytest.mark.skipif(not sys.platform.startswith("linux") or
                    __import__("platform").libc_ver()[0] != "glibc", reason="glibc only")
def test_the_compute_policy_keeps_freed_memory_for_the_next_system_under_glibc():
    from superhelix_ros.compute_policy import _keep_freed_memory

    assert _keep_freed_memory() is True  # both mallopt settings taken
