"""Speed of the physics core (a benchmark, not a test: figures are printed, nothing asserted).

    python benchmarks/bench_solver.py [--repeat 5] [--no-table]

For the Culicoides and Tenebrio presets at the default (0.1 %-converged) resolution: time per
SBT solve, per RFT solve, per mean-velocity evaluation (one whole period), and the time of the
whole 16-case ``superhelix table``. Targets (2-core machine): Culicoides solve <= 50 ms, whole
Culicoides evaluation <= 0.3 s, Tenebrio <= 1 s, table <= 20 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from functools import partial

from threadpoolctl import threadpool_info

from superhelix_ros.blas import use_one_blas_thread
from superhelix_ros.cli import table_rows
from superhelix_ros.model import make_solver, preset, swim


def best_and_median(fn, repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--no-table", action="store_true")
    args = parser.parse_args()
    use_one_blas_thread()
    threads = sorted({p["num_threads"] for p in threadpool_info()})
    print(f"BLAS threads {threads}, {os.cpu_count()} cores")
    print(f"{'case':28s} {'modes':>5s} {'nodes':>5s} {'SBT solve':>16s} {'RFT solve':>16s}"
          f" {'SBT period':>16s}   (best / median)")
    for name in ("culicoides_melleus", "tenebrio_molitor"):
        for chi in ("same", "opposite"):
            gait = preset(name, chi)
            sbt = make_solver(gait, model="sbt")
            rft = make_solver(gait, model="rft")
            sbt.solve(0.0)
            s = best_and_median(partial(sbt.solve, 0.3), args.repeat)
            r = best_and_median(partial(rft.solve, 0.3), args.repeat)
            p = best_and_median(partial(swim, gait), args.repeat)
            print(f"{name + ' ' + chi:28s} {sbt.resolution.modes:5d} {sbt.disc.size:5d} "
                  f"{s[0] * 1e3:7.1f}/{s[1] * 1e3:6.1f} ms {r[0] * 1e3:7.2f}/{r[1] * 1e3:6.2f} ms "
                  f"{p[0]:7.3f}/{p[1]:6.3f} s")
    if not args.no_table:
        start = time.perf_counter()
        table_rows("sbt")
        print(f"superhelix table (16 SBT cases): {time.perf_counter() - start:.1f} s")
        start = time.perf_counter()
        table_rows("rft")
        print(f"superhelix table --model rft: {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
