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
from superhelix_ros.model.certify import RESIDUAL_SAFETY, ResidualLevel
from superhelix_ros.model.resolution import panels_for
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
    parser.add_argument("--estimate", action="store_true",
                        help="also the residual certificate's estimate at each M (a solve of "
                             "each M on its own panels)")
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
    head = f"{'M':>5s} {'M/(pi w)':>9s} {'U~ rel. error':>14s} {'eta rel. error':>15s}"
    print(head + (f" {'own err':>9s} {'estimate':>9s} {'est/err':>8s}" if opts.estimate else ""))

    def error(value: float, exact: float) -> float:
        return abs(value - exact) / abs(exact) if exact else abs(value - exact)

    below = 0
    for m, mean in sorted(zip([top, *ms], means, strict=True))[:-1]:
        eu, ee = error(mean.U_tilde, ref.U_tilde), error(mean.eta, ref.eta)
        line = f"{m:5d} {m / band:9.2f} {eu:14.1e} {ee:15.1e}"
        if opts.estimate:
            means, est = residual_estimate(gait, m, opts.samples)
            own = max(error(means.U_tilde, ref.U_tilde), error(means.eta, ref.eta))
            below += est < own
            line += f" {own:9.1e} {est:9.1e} {est / max(own, 1e-300):8.2f}"
        print(line)
    print("(errors are against the reference, whose own modes error is not included; "
          "absolute where the reference value is 0)")
    if opts.estimate:
        print(f"own err: the error of M on its own panels (the solve the certificate judges; "
              f"the columns before are M truncated on the reference's nodes); estimate: the "
              f"residual certificate's modes component there (docs/model.md §3.7, x "
              f"{RESIDUAL_SAFETY} as reported), below its own error at {below} of {len(ms)} "
              "rows")


def residual_estimate(gait, modes: int, samples: int):
    """The period means of ``modes`` on their own panels (a solve of its own: the rows are
    truncations on the reference's nodes) and the residual certificate's modes component."""
    level = ResidualLevel(gait, Resolution(modes, panels_for(modes, gait.minor_waves)))

    def rel(a, b) -> float:
        return max(abs(a.U_tilde / b.U_tilde - 1), abs(a.eta / b.eta - 1))

    estimate, _, means = level.modes_estimate(samples, rel)
    return means, estimate


if __name__ == "__main__":
    main()
