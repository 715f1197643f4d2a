"""A dense numpy Galerkin reference for the speed benchmark (not part of the package).

    python benchmarks/dense_reference.py SPECIES CHIRALITY MODES [NODES_PER_MODE]

The same equations as ``superhelix_ros.model.sbt`` assembled the plain way: equal panels (as
the package had before its Chebyshev panels), the full 3Q × 3Q far-field kernel built at once,
``A = Pᵀ W K W P`` by two dense products, one ``numpy.linalg.solve`` per system (no shared
factorisation, no error estimate), 4 time samples. It prints Ũ and η as JSON so that the
benchmark can compare accuracy as well as time; the own-panel split rules are the package's.
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

from superhelix_ros.compute_policy import use_compute_policy
from superhelix_ros.model import preset
from superhelix_ros.model.filament import Snapshot, rigid_modes
from superhelix_ros.model.quadrature import Discretisation, legendre_table
from superhelix_ros.model.resolution import GRADING, Resolution
from superhelix_ros.model.sbt import SbtSolver
from superhelix_ros.model.swimming import PERIOD, period_means, signals_of


class DenseSolver(SbtSolver):
    """SbtSolver with equal panels and a dense, unblocked assembly and solve."""

    def __init__(self, curve, resolution: Resolution) -> None:
        super().__init__(curve, resolution)
        lp = curve.param_length
        self.disc = Discretisation.build(lp, resolution.panels, resolution.order,
                                         GRADING * lp / resolution.modes**2)

    def galerkin_matrix(self, snap: Snapshot) -> tuple[np.ndarray, np.ndarray]:
        d, M, q = self.disc, self.resolution.modes, self.disc.size
        P = legendre_table(2.0 * snap.s / snap.L - 1.0, M)
        R = snap.X[None, :, :] - snap.X[:, None, :]
        mask = d.panel[:, None] != d.panel[None, :]
        dist = np.where(mask, np.linalg.norm(R, axis=-1), 1.0)
        ds = np.where(mask, np.abs(snap.s[None, :] - snap.s[:, None]), 1.0)
        eye = np.eye(3)
        tt = snap.tangent[:, :, None] * snap.tangent[:, None, :]
        # K[i a j b] = δ_ab/|R| + R_a R_b/|R|³ - (δ_ab + t_a t_b)(s_i)/|s_j - s_i|
        K = (np.einsum("ij,ab->iajb", 1.0 / dist, eye)
             + np.einsum("ija,ijb,ij->iajb", R, R, dist**-3.0)
             - np.einsum("iab,ij->iajb", eye[None] + tt, 1.0 / ds))
        K *= mask[:, None, :, None]
        Pw = P * snap.w[:, None]
        # far field: A[m a, n b] = Σ_ij Pw[i m] K[i a j b] Pw[j n]
        far = np.einsum("im,iajb->majb", Pw, K, optimize=True)
        far = np.einsum("majb,jn->manb", far, Pw, optimize=True)
        local = np.zeros((q, 3, 3, M))
        B = self._local_block(snap, slice(0, q), P)  # (pair, i, n), pairs as in sbt
        pairs = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
        for k, (a, b) in enumerate(pairs):
            local[:, a, b] += B[k]
            if a != b:
                local[:, b, a] += B[k]
        lam = self.c0 - self._Ln
        local += ((lam + 2.0)[None, None, None, :] * eye[None, :, :, None]
                  + (lam - 2.0)[None, None, None, :] * tt[..., None]) * P[:, None, None, :]
        A = far + np.einsum("im,iabn->manb", Pw, local, optimize=True)
        return A.reshape(3 * M, 3 * M), P

    def solve_values(self, t: float):
        snap = self.snapshot(t)
        A, P = self.galerkin_matrix(snap)
        Pw = P * snap.w[:, None]
        modes = rigid_modes(snap.X)
        fields = np.concatenate([modes, snap.Xdot[:, :, None]], axis=2)
        rhs = np.einsum("im,iak->mak", Pw, fields).reshape(-1, 7)
        coef = -8.0 * math.pi * np.linalg.solve(A, rhs)
        M = self.resolution.modes
        forces = np.einsum("im,mak->iak", P, coef.reshape(M, 3, 7))
        return self._solve(snap, lambda fields: forces, 1.0, None)  # fields are these seven


def main() -> None:
    start = time.perf_counter()
    name, chi, modes = sys.argv[1], sys.argv[2], int(sys.argv[3])
    npm = float(sys.argv[4]) if len(sys.argv) > 4 else 3.5
    use_compute_policy()
    gait = preset(name, chi)
    panels = max(6, math.ceil(gait.minor_waves), math.ceil(npm * modes / 12))
    solver = DenseSolver(gait.replace(c=0.0).superhelix, Resolution(modes, panels))  # c = 0 frame
    sols = [solver.solve_values(PERIOD * k / 4) for k in range(4)]
    means = period_means(signals_of(sols), solver.xi_par, solver.length0)
    print(json.dumps({"U_tilde": means.U_tilde, "eta": means.eta, "modes": modes,
                      "nodes": solver.disc.size, "seconds": time.perf_counter() - start}))


if __name__ == "__main__":
    main()
