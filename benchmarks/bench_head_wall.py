"""The head's sources (docs/model.md §8.1, §9.1): what fitting them costs per shape, what a
head's resistance beside a wall costs per level, and a coupled run of a swimmer with a head
beside a wall at each level.

    python benchmarks/bench_head_wall.py [--periods 4]

Targets (2 cores): the default level's wall resistance of a sphere in under 20 ms; a coupled
run with a head beside a wall within 4x the run with the wall far away. Prints figures;
asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from superhelix_ros.compute_policy import use_compute_policy  # noqa: E402
from superhelix_ros.layouts import side_by_side  # noqa: E402
from superhelix_ros.model.chirality import Chirality  # noqa: E402
from superhelix_ros.model.head import Head  # noqa: E402
from superhelix_ros.model.head_sources import (  # noqa: E402
    head_sources,
    surface_slip,
    wall_resistance,
)
from superhelix_ros.model.interaction import CoupledMotion, certify_gaits  # noqa: E402
from superhelix_ros.model.species import gait_from  # noqa: E402
from superhelix_ros.model.wall import Wall  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=float, default=4.0)
    args = parser.parse_args()
    use_compute_policy()
    print("fit of the sources (first use of a shape; cached after)")
    for aspect, level in ((1, 1), (1, 2), (2, 1), (3, 1), (5, 1), (10, 1)):
        head_sources.cache_clear()
        start = time.perf_counter()
        sources = head_sources(1.0, float(aspect), level)
        spent = time.perf_counter() - start
        print(f"  aspect {aspect:>3} level {level}: {sources.count:4d} points, {spent:6.2f} s, "
              f"slip {surface_slip(sources):.1e}")
    print("a sphere's resistance beside a wall, centre at 3 radii")
    wall = Wall(np.zeros(3), np.array([1.0, 0.0, 0.0]))
    for level in (0, 1, 2):
        sources = head_sources(1.0, 1.0, level)
        sources.inverse  # noqa: B018 (built once per shape, not per call)
        start = time.perf_counter()
        for _ in range(20):
            wall_resistance(sources, np.array([3.0, 0, 0]), np.eye(3), wall)
        print(f"  level {level}: {(time.perf_counter() - start) / 20 * 1e3:6.1f} ms a call")
    print(f"coupled run, regular helix with a sphere of radius 1.5, {args.periods:g} periods, "
          "16 steps a period")
    gait = gait_from(None, Chirality.parse("same"), R=1, K=1, r=0, c=1, N=2, a=0.02)
    for H in (4.0, 1e6):
        for level in (0, 1, 2):
            starts, wall = side_by_side(gait.replace(head=Head(1.5, level=level)), 1, None, H)
            solvers = {g: r.solver for g, r in certify_gaits(starts, 1e-8).items()}
            motion = CoupledMotion(starts, wall, 16, solvers=solvers)
            start = time.perf_counter()
            run = motion.run(args.periods, samples=10)
            print(f"  wall at {H:g}, level {level}: {time.perf_counter() - start:6.2f} s, "
                  f"{run.solves} solves, end x {run.positions[0][-1][0]:+.6f}")


if __name__ == "__main__":
    main()
