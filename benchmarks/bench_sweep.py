"""Sweep benchmark: the 20 × 11 R–r map of the Culicoides gait (K = 0.16, a = 0.28,
N = 3), both chiralities, SBT, every point certified to ``--tol`` (default 1e-4), serially and
on the local pool (all cores). Prints wall times, the speed-up and the accuracy reached;
asserts nothing. Target of issue 11: ≤ 60 s on the local pool.

    python benchmarks/bench_sweep.py [--R 1:10:20] [--r 0:0.5:11] [--tol 1e-4] [--local-only]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from superhelix_ros.compute_policy import use_compute_policy
from superhelix_ros.studies import ResultStore, expand, parse_axis, run_sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--R", default="1:10:20")
    parser.add_argument("--r", default="0:0.5:11")
    parser.add_argument("--tol", type=float, default=1e-4)
    parser.add_argument("--local-only", action="store_true", help="skip the serial run")
    opts = parser.parse_args()
    use_compute_policy()
    points = expand([parse_axis(f"R={opts.R}"), parse_axis(f"r={opts.r}")],
                    {"K": 0.16, "a": 0.28, "N": 3.0}, chiralities=("same", "opposite"))
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        for scheduler in ("local",) if opts.local_only else ("serial", "local"):
            start = time.perf_counter()
            rows = run_sweep(points, ResultStore(Path(tmp, f"{scheduler}.csv")), scheduler,
                             tol=opts.tol)
            times[scheduler] = time.perf_counter() - start
            failed = sum(r["status"] == "error" for r in rows)
            short = sum(r["status"] == "unconverged" for r in rows)
            worst = max(float(r["error_estimate"]) for r in rows if r["status"] != "error")
            print(f"{scheduler:6s}: {len(rows)} points in {times[scheduler]:.1f} s "
                  f"({failed} failed, {short} not converged, largest error estimate "
                  f"{worst:.1e}, tolerance {opts.tol:g})", flush=True)
    if "serial" in times:
        print(f"speed-up on {os.cpu_count()} cores: {times['serial'] / times['local']:.2f}x")


if __name__ == "__main__":
    main()
