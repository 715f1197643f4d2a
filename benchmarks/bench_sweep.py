"""Sweep benchmark: the 20 × 11 R–r map of the Culicoides gait (K = 0.16, a = 0.28,
N = 3), both chiralities, SBT, with the per-row error estimate, serially and on the local
pool (all cores). Prints wall times and the speed-up; asserts nothing.

    python benchmarks/bench_sweep.py [--R 1:10:20] [--r 0:0.5:11] [--no-convergence]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from superhelix_ros.blas import use_one_blas_thread
from superhelix_ros.studies import ResultStore, expand, parse_axis, run_sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--R", default="1:10:20")
    parser.add_argument("--r", default="0:0.5:11")
    parser.add_argument("--no-convergence", action="store_true")
    opts = parser.parse_args()
    use_one_blas_thread()
    points = expand([parse_axis(f"R={opts.R}"), parse_axis(f"r={opts.r}")],
                    {"K": 0.16, "a": 0.28, "N": 3.0}, chiralities=("same", "opposite"))
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        for scheduler in ("serial", "local"):
            start = time.perf_counter()
            rows = run_sweep(points, ResultStore(Path(tmp, f"{scheduler}.csv")), scheduler,
                             convergence=not opts.no_convergence)
            times[scheduler] = time.perf_counter() - start
            failed = sum(r["status"] != "ok" for r in rows)
            print(f"{scheduler:6s}: {len(rows)} points in {times[scheduler]:.1f} s "
                  f"({failed} failed)", flush=True)
    print(f"speed-up on {os.cpu_count()} cores: {times['serial'] / times['local']:.2f}x; "
          f"total {sum(times.values()):.0f} s")


if __name__ == "__main__":
    main()
