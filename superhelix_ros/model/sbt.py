"""Johnson's slender body theory by the Legendre Galerkin method (model.md §3).

``8π v = -Λ[f] - K[f]`` with f expanded in ``P_n(2s/L - 1)``, n < M, tested against every
``P_m``. The finite-part integral of K is diagonal (eigenvalues ``-L_n``); the bounded remainder
``(I + R̂R̂)/|R| - (I + t̂t̂)/|s~ - s|`` jumps at ``s~ = s`` and is integrated on the shared nodes
over every panel but the node's own, and on split Gauss rules over its own panel.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lu_factor, lu_solve

from .filament import FilamentSolver, Snapshot
from .quadrature import legendre_table, log_eigenvalues

__all__ = ["SbtSolver"]

#: Upper bound on the elements of one temporary kernel block (memory stays bounded).
_BLOCK_ELEMENTS = 1 << 21
_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


class SbtSolver(FilamentSolver):
    """Non-local SBT solver; see :class:`FilamentSolver` for the interface."""

    model = "sbt"
    interpolate_local = True

    def __init__(self, curve, resolution) -> None:
        super().__init__(curve, resolution)
        self._Ln = log_eigenvalues(resolution.modes)

    def galerkin_matrix(self, snap: Snapshot) -> tuple[np.ndarray, np.ndarray]:
        """The 3M × 3M matrix of ``Λ + K`` in the Legendre basis (rows (m, a), columns (n, b)),
        and the Legendre table ``P[i, n] = P_n(2 s_i / L - 1)`` at the nodes."""
        d = self.disc
        M = self.resolution.modes
        q = d.size
        P = legendre_table(2.0 * snap.s / snap.L - 1.0, M)
        Pw = P * snap.w[:, None]
        # far field on the shared nodes (pairs in different panels): the δ kernel
        # 1/|R| - 1/|Δs| and the six kernels R_a R_b/|R|³ - t_a t_b/|Δs| (t at the row node)
        H = np.empty((7, q, M))
        A9 = np.zeros((M, 9, M))  # [m, (a, b), n]
        block = max(1, _BLOCK_ELEMENTS // (7 * q))
        for lo in range(0, q, block):
            rows = slice(lo, min(q, lo + block))
            comp = [snap.X[None, :, a] - snap.X[rows, a, None] for a in range(3)]
            mask = d.panel[rows, None] != d.panel[None, :]
            dist = np.sqrt(comp[0] ** 2 + comp[1] ** 2 + comp[2] ** 2)
            inv = np.where(mask, 1.0 / np.where(mask, dist, 1.0), 0.0)
            ds = np.abs(snap.s[None, :] - snap.s[rows, None])
            invs = np.where(mask, 1.0 / np.where(mask, ds, 1.0), 0.0)
            inv3 = inv**3
            t = snap.tangent[rows]
            kern = np.empty((7,) + inv.shape)
            np.subtract(inv, invs, out=kern[0])
            for k, (a, b) in enumerate(_PAIRS, start=1):
                np.multiply(comp[a] * inv3, comp[b], out=kern[k])
                kern[k] -= (t[:, a] * t[:, b])[:, None] * invs
            H[:, rows] = (kern.reshape(-1, q) @ Pw).reshape(7, -1, M)
            A9 += self._local_block(snap, rows, P, Pw)
        far = Pw.T[None] @ H
        T = (snap.tangent[:, :, None] * snap.tangent[:, None, :]).reshape(q, 1, 9)
        Z = (self.c0 - 2.0 - self._Ln)[None, :] * P
        A9 += ((Pw[:, :, None] * T).reshape(q, 9 * M).T @ Z).reshape(M, 9, M)
        diag = far[0] + Pw.T @ ((self.c0 + 2.0 - self._Ln)[None, :] * P)
        for a in range(3):
            A9[:, 4 * a] += diag
        for k, (a, b) in enumerate(_PAIRS, start=1):
            A9[:, 3 * a + b] += far[k]
            if a != b:
                A9[:, 3 * b + a] += far[k]
        A = A9.reshape(M, 3, 3, M).transpose(0, 1, 3, 2)
        return A.reshape(3 * M, 3 * M), P

    def _local_block(self, snap: Snapshot, rows: slice, P: np.ndarray,
                     Pw: np.ndarray) -> np.ndarray:
        """Own-panel part of the remainder kernel on the split rules, as ``[m, (a, b), n]``."""
        d = self.disc
        M = self.resolution.modes
        sp = d.split_nodes[rows]
        nb, nk = sp.shape
        Xl, dXl, _ = self.curve.evaluate(sp, snap.t)
        speed_l = np.linalg.norm(dXl, axis=-1)
        s_l = d.split_arc_length(snap.speed, rows)
        w_l = d.split_weights[rows] * speed_l
        Rv = Xl - snap.X[rows, None, :]
        dist = np.linalg.norm(Rv, axis=-1)
        Rh = Rv / dist[..., None]
        ds = np.abs(s_l - snap.s[rows, None])
        t = snap.tangent[rows]
        eye = np.eye(3)
        G = (eye + Rh[..., :, None] * Rh[..., None, :]) / dist[..., None, None] - (
            eye + t[:, None, :, None] * t[:, None, None, :]
        ) / ds[..., None, None]
        Gw = (G * w_l[..., None, None]).reshape(nb, nk, 9).transpose(0, 2, 1)
        if self.interpolate_local:
            # f on the split nodes from its values on the panel's own nodes (degree p-1)
            W = Gw @ d.split_interpolation(rows)  # (i, (a, b), j)
            p = d.order
            Pp = P.reshape(-1, p, M)[d.panel[rows]]
            B = W @ Pp
        else:
            Pl = legendre_table(2.0 * s_l / snap.L - 1.0, M)
            B = Gw @ Pl  # (i, (a, b), n)
        return (Pw[rows].T @ B.reshape(nb, 9 * M)).reshape(M, 9, M)

    def force_operator(self, snap: Snapshot):
        """``v ↦ f``: project v on the test functions, solve the Galerkin system, evaluate f."""
        A, P = self.galerkin_matrix(snap)
        lu = lu_factor(A)
        M = self.resolution.modes
        Pw = P * snap.w[:, None]

        def force(v: np.ndarray) -> np.ndarray:
            k = v.shape[2]
            rhs = (Pw.T @ v.reshape(-1, 3 * k)).reshape(3 * M, k)
            coef = -8.0 * math.pi * lu_solve(lu, rhs)
            return (P @ coef.reshape(M, 3 * k)).reshape(-1, 3, k)

        return force
