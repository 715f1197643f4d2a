"""How the Legendre modes converge: the error of Ũ and η against the number of modes M, in units
of ``πw`` (w minor waves on the body), from one fine factorisation and its leading blocks (a
study: figures are printed, nothing asserted; docs/model.md §3.7, "The modes converge in steps").

    python benchmarks/mode_staircase.py [--species tenebrio_molitor] [--chirality opposite]
                                        [--R R --K K --r r --N N --a a] [--samples 4]

The gait is built as ``superhelix simulate`` builds it (``gait_from``): ``--R …`` override a
preset, or without ``--species`` give a whole gait; with neither, Tenebrio (opposite).

The reference is the finest system (``--top`` × πw modes, 2.5 nodes per mode, ``--samples`` time
samples); each row is its leading block truncated to M modes on the same nodes, so only the
modes change. The error drops in steps near M = πw, 2πw, 3πw, …: the k-th harmonic of the minor
wave is resolved once M exceeds kπw.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from superhelix_ros.compute_policy import use_compute_policy
from superhelix_ros.model import Resolution, SuperhelixError, gait_from, make_solver
from superhelix_ros.model.swimming import PERIOD, period_means, signals_of


def main() -> None:
    parser = argparse.ArgumentParser(
        description="The error of U~ and eta against the Legendre modes M, in units of pi w "
                    "(w minor waves on the body), from one factorisation and its leading blocks.")
    parser.add_argument("--species", help="preset (default tenebrio_molitor unless --R … "
                                          "give a whole gait)")
    parser.add_argument("--chirality", default="opposite", help="same or opposite")
    for name in ("R", "K", "r", "N", "a"):
        parser.add_argument(f"--{name}", type=float,
                            help="overrides the preset, or without --species a whole gait")
    parser.add_argument("--samples", type=int, default=4, help="time samples per period, 1-64")
    parser.add_argument("--top", type=float, default=5.0,
                        help="reference modes in units of pi w, 1.5-20 (at most 1500 modes)")
    parser.add_argument("--rows", type=int, default=30, help="truncations printed, 2-200")
    opts = parser.parse_args()
    for name, low, high in (("samples", 1, 64), ("top", 1.5, 20), ("rows", 2, 200)):
        if not low <= getattr(opts, name) <= high:
            parser.error(f"--{name} {getattr(opts, name)} is out of range: allowed {low} to {high}")
    use_compute_policy()
    fields = {k: getattr(opts, k) for k in ("R", "K", "r", "N", "a")
              if getattr(opts, k) is not None}
    species = opts.species or (None if fields else "tenebrio_molitor")
    try:
        gait = gait_from(species, opts.chirality, c=0.0, **fields)  # the c = 0 frame
    except SuperhelixError as err:
        parser.error(str(err))
    band = math.pi * gait.minor_waves
    top = min(1500, math.ceil(opts.top * band))
    panels = max(math.ceil(gait.minor_waves), math.ceil(2.5 * top / 12))
    ms = sorted({int(round(m)) for m in np.geomspace(max(4, 0.7 * band), top, opts.rows)}
                - {top}, reverse=True)
    solver = make_solver(gait, resolution=Resolution(top, panels))
    sols = [solver.solve_levels(PERIOD * k / opts.samples, ms) for k in range(opts.samples)]
    means = [period_means(signals_of([s[j] for s in sols]), solver.xi_par, solver.length0)
             for j in range(len(ms) + 1)]
    ref = means[0]
    print(f"w = {gait.minor_waves:.2f} minor waves, pi w = {band:.1f} modes, steepness "
          f"r R^2 K = {gait.steepness:.2f}; reference {top} modes on {solver.disc.size} nodes")
    print(f"{'M':>5s} {'M/(pi w)':>9s} {'U~ rel. error':>14s} {'eta rel. error':>15s}")
    def error(value: float, exact: float) -> float:
        return abs(value - exact) / abs(exact) if exact else abs(value - exact)

    for m, mean in sorted(zip([top, *ms], means, strict=True))[:-1]:
        print(f"{m:5d} {m / band:9.2f} {error(mean.U_tilde, ref.U_tilde):14.1e} "
              f"{error(mean.eta, ref.eta):15.1e}")
    print("(errors are against the reference, whose own modes error is not included; "
          "absolute where the reference value is 0)")


if __name__ == "__main__":
    main()
