"""Speed of the physics core, with the accuracy reached (a benchmark: figures are printed,
nothing asserted).

    python benchmarks/bench_solver.py [--repeat 3] [--no-table] [--no-steps]

1. ``superhelix simulate --json`` as whole processes (import included) for Culicoides and
   Tenebrio in both chiralities, certified to 1e-4, against the dense numpy Galerkin
   reference of ``benchmarks/dense_reference.py`` run at the same modes (equal panels, 3.5
   nodes per mode, one dense solve per sample, no estimate): wall times, the ratio, our error
   estimate and the difference between the two results.
2. What each step of the solver gained, per time sample of Tenebrio (opposite) at its
   certified modes with its two truncations: equal panels → Chebyshev panels, three LUs → one
   block factorisation, the assembly on one thread → on the cores side by side.
3. ``superhelix table`` (16 certified cases, on the local process pool as the command runs
   them): total time and largest estimate.

Targets of issue 11 (2 cores): simulate ≥ 4× faster than the reference at the same accuracy,
table ≤ 5 s.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

from threadpoolctl import threadpool_info

from superhelix_ros.compute_policy import use_compute_policy

HERE = os.path.dirname(os.path.abspath(__file__))
CASES = [("culicoides_melleus", "same"), ("culicoides_melleus", "opposite"),
         ("tenebrio_molitor", "same"), ("tenebrio_molitor", "opposite")]


def timed_json(cmd: list[str], repeat: int) -> tuple[float, dict]:
    """Best wall time of a process over ``repeat`` runs, and its JSON output."""
    times, out = [], {}
    for _ in range(repeat):
        start = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, check=True)
        times.append(time.perf_counter() - start)
        out = json.loads(proc.stdout)
    return min(times), out


def whole_processes(repeat: int) -> None:
    print(f"{'case':28s} {'modes':>5s} {'simulate':>9s} {'estimate':>9s} {'reference':>9s}"
          f" {'ratio':>6s} {'|ours-ref|':>10s}")
    for name, chi in CASES:
        ours_t, ours = timed_json([sys.executable, "-m", "superhelix_ros", "simulate",
                                   "--species", name, "--chirality", chi, "--json"], repeat)
        modes = ours["resolution"]["modes"]
        ref_t, ref = timed_json([sys.executable, os.path.join(HERE, "dense_reference.py"),
                                 name, chi, str(modes)], repeat)
        diff = max(abs(ours["U_tilde"] / ref["U_tilde"] - 1), abs(ours["eta"] / ref["eta"] - 1))
        print(f"{name + ' ' + chi:28s} {modes:5d} {ours_t:8.2f}s {ours['error_estimate']:9.1e} "
              f"{ref_t:8.2f}s {ref_t / ours_t:5.1f}x {diff:10.1e}", flush=True)


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def solver_steps(repeat: int) -> None:
    from scipy.linalg import lu_factor

    from superhelix_ros.model import make_solver, preset, swim
    from superhelix_ros.model.blocklu import LeadingBlockLU
    from superhelix_ros.model.certify import COARSE_MODES
    from superhelix_ros.model.quadrature import Discretisation
    from superhelix_ros.model.resolution import GRADING, Resolution
    from superhelix_ros.model.workers import set_solver_threads, solver_threads

    gait = preset("tenebrio_molitor", "opposite")
    res = swim(gait).resolution
    M = res.modes
    sizes = [3 * M] + [3 * max(2, int(f * M)) for f in COARSE_MODES]
    print(f"\nper time sample, Tenebrio opposite, {M} modes and truncations "
          f"{[n // 3 for n in sizes[1:]]}:")
    rows = []
    for label, npm, chebyshev in (("equal panels, 3.5 nodes/mode", 3.5, False),
                                  ("Chebyshev panels, 1.5 nodes/mode", 1.5, True)):
        panels = max(math.ceil(gait.minor_waves), math.ceil(npm * M / 12))
        solver = make_solver(gait, resolution=Resolution(M, panels))
        lp = solver.curve.param_length
        solver.disc = Discretisation.build(lp, panels, 12, GRADING * lp / M**2, chebyshev)
        snap = solver.snapshot(0.3)
        A, _ = solver.galerkin_matrix(snap)
        assemble = best(lambda s=solver, sn=snap: s.galerkin_matrix(sn), repeat)
        separate = best(lambda A=A: [lu_factor(A[:n, :n]) for n in sizes], repeat)
        block = best(lambda A=A: LeadingBlockLU(A, sizes), repeat)
        rows.append((label, solver.disc.size, assemble, separate, block))
    for label, q, assemble, separate, block in rows:
        print(f"  {label:34s} {q:5d} nodes: assembly {assemble:6.3f} s, three LUs "
              f"{separate:6.3f} s, one block LU {block:6.3f} s")
    old = rows[0][2] + rows[0][3]
    new = rows[1][2] + rows[1][4]
    print(f"  per sample: {old:.3f} s -> {new:.3f} s ({old / new:.1f}x), assembly on "
          f"{solver_threads()} threads")
    set_solver_threads(1)
    serial = best(lambda s=solver, sn=snap: s.galerkin_matrix(sn), repeat)
    set_solver_threads(None)
    print(f"  the Chebyshev assembly on one thread {serial:6.3f} s, on {solver_threads()} "
          f"{rows[1][2]:6.3f} s ({serial / rows[1][2]:.2f}x)")


def table() -> None:
    from superhelix_ros.cli import table_rows

    start = time.perf_counter()
    rows = table_rows("sbt")
    worst = max(r["error_estimate"] for r in rows)
    print(f"\nsuperhelix table (16 SBT cases, certified to 1e-4): "
          f"{time.perf_counter() - start:.1f} s, largest estimate {worst:.1e}, "
          f"{sum(not r['converged'] for r in rows)} not converged")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-table", action="store_true")
    parser.add_argument("--no-steps", action="store_true")
    args = parser.parse_args()
    use_compute_policy()
    threads = sorted({p["num_threads"] for p in threadpool_info()})
    print(f"BLAS threads {threads}, {os.cpu_count()} cores, best of {args.repeat} runs")
    whole_processes(args.repeat)
    if not args.no_steps:
        solver_steps(args.repeat)
    if not args.no_table:
        table()


if __name__ == "__main__":
    main()
