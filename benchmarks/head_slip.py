"""How far a swimmer's head misses no-slip on its surface (docs/model.md §8.1): the flow of the
head's load plus the filament's flow, against the head's rigid motion, on a latitude-longitude
grid of its surface, at four phases; the largest miss relative to the head's largest surface
speed, and where it is.

    python benchmarks/head_slip.py [--species culicoides_melleus] [--aspects 1,1.5,3,5]

The head's equatorial radius is 3/√aspect (its volume roughly kept). Prints figures; asserts
nothing.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from superhelix_ros.compute_policy import use_compute_policy  # noqa: E402
from superhelix_ros.model.head import Head, head_flow_fields  # noqa: E402
from superhelix_ros.model.solvers import make_solver  # noqa: E402
from superhelix_ros.model.species import preset  # noqa: E402
from superhelix_ros.model.wall import stokeslet  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--species", default="culicoides_melleus")
    parser.add_argument("--chirality", default="opposite")
    parser.add_argument("--aspects", default="1,1.5,3,5")
    args = parser.parse_args()
    use_compute_policy()
    for aspect in (float(a) for a in args.aspects.split(",")):
        gait = preset(args.species, args.chirality).replace(
            head=Head(3.0 / math.sqrt(aspect), aspect))
        solver = make_solver(gait)
        head, centre = gait.head, solver.head_centre
        eta, phi = np.meshgrid(np.linspace(0, math.pi, 81),
                               np.linspace(0, 2 * math.pi, 48, endpoint=False))
        surface = np.stack([head.radius * np.sin(eta) * np.cos(phi),
                            head.radius * np.sin(eta) * np.sin(phi),
                            head.polar * np.cos(eta)], axis=-1).reshape(-1, 3) + centre
        worst, where = 0.0, 0.0
        for t in np.linspace(0, 2 * math.pi, 4, endpoint=False):
            sol, snap = solver.solve(t), solver.snapshot(t)
            own = head_flow_fields(surface, centre, head) @ sol.head_load
            filament = -np.einsum("abpq,qb->pa", stokeslet(surface, snap.X),
                                  sol.f * snap.w[:, None]) / (8 * math.pi)
            spin = sol.Omega + np.array([0.0, 0.0, gait.K * gait.c])
            rigid = sol.U + np.cross(sol.Omega, centre) + np.cross(spin, surface - centre)
            miss = np.linalg.norm(own + filament - rigid, axis=1)
            share = float(miss.max() / np.linalg.norm(rigid, axis=1).max())
            if share > worst:
                worst, where = share, float((surface[miss.argmax()] - centre)[2] / head.polar)
        print(f"aspect {aspect:g}: no-slip missed by {worst:.3f} of the head's largest surface "
              f"speed, worst at z/c = {where:+.2f} (the filament joins at +1)")


if __name__ == "__main__":
    main()
