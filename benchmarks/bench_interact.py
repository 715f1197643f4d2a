"""Coupled swimmers benchmark (issue 12): cost per step and real-time factor of N Culicoides
side by side (one body length apart) beside a wall, for N = 1, 2, 4, 8, and the two coupling
modes; the single free swimmer's stepping cost for comparison.

    python benchmarks/bench_interact.py [--periods 2] [--counts 1 2 4 8] [--species S]

The first period computes every swimmer's factorised operator at the phases of the step grid
(reused every period after), so it is timed apart: "warm" is the steady state. The real-time
factor is simulated physical time over wall time (the species' beat period, 1/f_m). Target
(2 cores): two Culicoides and a wall at a real-time factor >= 0.5. Prints figures; asserts
nothing.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

from superhelix_ros.compute_policy import use_compute_policy  # noqa: E402
from superhelix_ros.model import Scales, preset, swim  # noqa: E402
from superhelix_ros.model.interaction import CoupledMotion, SwimmerStart  # noqa: E402
from superhelix_ros.model.kinematics import Pose  # noqa: E402
from superhelix_ros.model.swimming import PERIOD, Swimmer, SwimmerState  # noqa: E402
from superhelix_ros.model.wall import Wall  # noqa: E402


def run(species: str, count: int, coupling: str, periods: float, n: int) -> None:
    gait = preset(species, "opposite")
    result = swim(gait)
    solver = result.solver
    L = solver.length0
    starts = [SwimmerStart(gait, Pose(np.array([k * L, 0.0, 0.0]), np.array([1.0, 0, 0, 0])),
                           phase=0.3 * k) for k in range(count)]
    wall = Wall(np.array([-0.5 * L, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    motion = CoupledMotion(starts, wall, steps_per_period=n, coupling=coupling,
                           solvers={gait: solver})
    dt = PERIOD / n
    poses = [s.pose for s in starts]
    t0 = time.perf_counter()
    for i in range(n):  # the first period: every phase's factorisation made
        poses = motion.step(i * dt, poses, dt)
    cold = time.perf_counter() - t0
    steps = max(1, round(periods * n))
    solves = motion.solves
    t0 = time.perf_counter()
    for i in range(n, n + steps):
        poses = motion.step(i * dt, poses, dt)
    warm = time.perf_counter() - t0
    per_step = warm / steps
    beat = Scales.from_wave(gait.k_m, gait.c_m).time * PERIOD if gait.has_scales else math.nan
    rtf = beat / (per_step * n)
    print(f"{species} x{count} + wall, coupling {coupling}, {n} steps/period: "
          f"{per_step * 1e3:7.1f} ms per step ({(motion.solves - solves) / steps:.0f} coupled "
          f"solves), real-time factor {rtf:6.3f} (beat period {beat * 1e3:.1f} ms); first "
          f"period {cold:.2f} s")


def free(species: str, n: int) -> None:
    """The single swimmer of the node: interpolated twist, one Magnus step."""
    gait = preset(species, "opposite")
    result = swim(gait)
    swimmer = Swimmer(gait, result.signals)
    state = SwimmerState(0.0, Pose.identity())
    dt = PERIOD / n
    t0 = time.perf_counter()
    for _ in range(2000):
        state = swimmer.step(state, dt)
    per = (time.perf_counter() - t0) / 2000
    print(f"{species} free (node's stepper): {per * 1e6:.1f} us per step")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--species", default="culicoides_melleus")
    parser.add_argument("--periods", type=float, default=2.0)
    parser.add_argument("--counts", type=int, nargs="+", default=[1, 2, 4, 8])
    parser.add_argument("--steps-per-period", type=int, default=8)
    args = parser.parse_args()
    use_compute_policy()
    free(args.species, args.steps_per_period)
    for count in args.counts:
        for coupling in ("step", "stage"):
            if coupling == "stage" and count > 2:
                continue
            run(args.species, count, coupling, args.periods, args.steps_per_period)


if __name__ == "__main__":
    main()
