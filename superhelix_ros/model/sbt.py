"""Johnson's slender body theory by the Legendre Galerkin method (docs/model.md §3).

``8π v = -Λ[f] - K[f]`` with f expanded in ``P_n(2s/L - 1)``, n < M, tested against every
``P_m``. The finite-part integral of K is diagonal (eigenvalues ``-L_n``); the bounded remainder
``(I + R̂R̂)/|R| - (I + t̂t̂)/|s~ - s|`` jumps at ``s~ = s`` and is integrated on the shared nodes
over every panel but the node's own, and on split Gauss rules over its own panel.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .blocklu import LeadingBlockLU
from .errors import ResolutionError
from .filament import FilamentSolver, ForceOperator, Snapshot
from .quadrature import legendre_table, log_eigenvalues
from .resolution import RCOND_MIN
from .workers import map_in_threads

__all__ = ["SbtSolver", "kernel_rows", "pair_tangents"]

#: Elements of one temporary kernel block (rows of whole panels, at least one panel: up to
#: 7·Q·12 elements, 0.5 M at the 6000-node bound): memory stays bounded and the block stays
#: cache-sized (2^18 was 12 % faster than 2^21 serially, and scales better on 2 cores).
_BLOCK_ELEMENTS = 1 << 18
#: Below this ``Q² M`` a system is assembled in one thread (threads cost more than they gain).
_THREADED_WORK = 1 << 22
_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def pair_tangents(snap: Snapshot) -> np.ndarray:
    """``t_a t_b`` at the nodes for each pair of :data:`_PAIRS`, shape (6, Q)."""
    return np.stack([snap.tangent[:, a] * snap.tangent[:, b] for a, b in _PAIRS])


def kernel_rows(snap: Snapshot, tt: np.ndarray, lo: int, hi: int, p: int
                ) -> tuple[slice, np.ndarray]:
    """The remainder kernel between target nodes ``lo:hi`` (whole panels of ``p`` nodes) and
    every node, off the targets' own panels (0 there: the split rules take it): the δ kernel
    ``1/|R| - 1/|Δs|`` and the six pair kernels ``R_a R_b/|R|³ - t_a t_b/|Δs|`` (t at the
    target), as ``(rows, kern[7, hi - lo, Q])``. ``tt`` is :func:`pair_tangents`."""
    X, s = snap.X, snap.s
    q = X.shape[0]
    rows, b = slice(lo, hi), hi - lo
    # the rows' own-panel entries (node i is in panel i // p: Discretisation.build)
    first = (lo + np.arange(b)) // p * p
    own = (np.repeat(np.arange(b), p), (first[:, None] + np.arange(p)).ravel())
    comp = [X[None, :, a] - X[rows, a, None] for a in range(3)]
    inv = comp[0] * comp[0]
    inv += comp[1] * comp[1]
    inv += comp[2] * comp[2]
    inv[own] = 1.0
    np.sqrt(inv, out=inv)
    np.divide(1.0, inv, out=inv)
    invs = np.abs(s[None, :] - s[rows, None])
    invs[own] = 1.0
    np.divide(1.0, invs, out=invs)
    inv3 = inv * inv
    inv3 *= inv
    kern = np.empty((7, b, q))
    np.subtract(inv, invs, out=kern[0])
    for k, (a, c) in enumerate(_PAIRS, start=1):
        np.multiply(comp[a], comp[c], out=kern[k])
        kern[k] *= inv3
        np.multiply(tt[k - 1, rows, None], invs, out=inv)  # inv is free again
        kern[k] -= inv
    kern[:, own[0], own[1]] = 0.0
    return rows, kern


class SbtSolver(FilamentSolver):
    """Non-local SBT solver; see :class:`FilamentSolver` for the interface."""

    model = "sbt"

    def __init__(self, curve, resolution, head=None, head_centre=None, spin: float = 0.0
                 ) -> None:
        super().__init__(curve, resolution, head, head_centre, spin)
        self._Ln = log_eigenvalues(resolution.modes)

    def galerkin_matrix(self, snap: Snapshot) -> tuple[np.ndarray, np.ndarray]:
        """The 3M × 3M matrix of ``Λ + K`` in the Legendre basis (rows (m, a), columns (n, b)),
        and the Legendre table ``P[i, n] = P_n(2 s_i / L - 1)`` at the nodes.

        Every 3×3 block is symmetric in (a, b), so it is assembled as a δ part and the six
        components of ``_PAIRS``: ``A = δ_ab D + Σ_pairs S_pair``.
        """
        d = self.disc
        M = self.resolution.modes
        q = d.size
        P = legendre_table(2.0 * snap.s / snap.L - 1.0, M)
        Pw = P * snap.w[:, None]
        # H[c, i, n] = ∫ G_c(s_i, s~) P_n(s~) ds~ for the δ kernel (c = 0) and the six pair
        # kernels, row by row, then contracted with Pw once: on the shared nodes of the other
        # panels the δ kernel 1/|R| - 1/|Δs| and the pair kernels R_a R_b/|R|³ - t_a t_b/|Δs|
        # (t at the row node); on the own panel the remainder on the split rules; and the local
        # terms (c0 + 2 - L_n) P_n (δ) and (c0 - 2 - L_n) t_a t_b P_n (pairs)
        H = np.empty((7, q, M))
        tt = pair_tangents(snap)
        Z = (self.c0 - 2.0 - self._Ln)[None, :] * P
        local_delta = (self.c0 + 2.0 - self._Ln)[None, :]
        p = d.order
        rows_per = max(1, _BLOCK_ELEMENTS // (7 * q * p)) * p  # whole panels (_local_block)

        def fill(lo: int) -> None:
            rows, kern = kernel_rows(snap, tt, lo, min(q, lo + rows_per), p)
            b = rows.stop - rows.start
            H[:, rows] = (kern.reshape(-1, q) @ Pw).reshape(7, b, M)
            H[0, rows] += local_delta * P[rows]
            H[1:, rows] += self._local_block(snap, rows, P) + tt[:, rows, None] * Z[None, rows]

        G = np.empty((7, M, M))

        def contract(c: int) -> None:
            np.matmul(Pw.T, H[c], out=G[c])

        # row blocks, then components, side by side (numpy releases the GIL)
        serial = q * q * M < _THREADED_WORK
        map_in_threads(fill, range(0, q, rows_per), serial)
        map_in_threads(contract, range(7), serial)
        A = np.empty((M, 3, M, 3))
        for k, (a, b) in enumerate(_PAIRS, start=1):
            if a == b:
                np.add(G[0], G[k], out=A[:, a, :, a])
            else:
                A[:, a, :, b] = G[k]
                A[:, b, :, a] = G[k]
        return A.reshape(3 * M, 3 * M), P

    def _local_block(self, snap: Snapshot, rows: slice, P: np.ndarray) -> np.ndarray:
        """Own-panel part of the remainder kernel on the split rules, as ``B[pair, i, n]`` =
        ``∫_{own panel} G_pair(s_i, s~) P_n(s~) ds~`` (f interpolated from the panel's nodes),
        for ``rows`` made of whole panels (node i is in panel i // p)."""
        M = self.resolution.modes
        p = self.disc.order
        if rows.start % p or (rows.stop - rows.start) % p:
            raise ValueError(f"rows {rows.start}:{rows.stop} are not whole panels of {p} nodes")
        W = self.own_panel_weights(snap, rows)  # (i, pair, j)
        nb = W.shape[0]
        # one product per panel: its p rows × 6 pairs against the panel's p nodes
        B = np.matmul(W.reshape(-1, p * 6, p), P[rows].reshape(-1, p, M))
        return B.reshape(nb, 6, M).transpose(1, 0, 2)

    def own_panel_weights(self, snap: Snapshot, rows: slice) -> np.ndarray:
        """``W[i, pair, j]``: the remainder kernel of each pair (δ folded into the diagonal
        pairs) integrated over node i's own panel on its split rules, against the Lagrange
        basis of that panel's node j (f interpolated from the panel's p nodes, degree p - 1)."""
        d = self.disc
        sp = d.split_nodes[rows]
        nb, nk = sp.shape
        Xl, dXl, _ = self.curve.evaluate(sp, snap.t)
        speed_l = np.linalg.norm(dXl, axis=-1)
        s_l = d.split_arc_length(snap.speed, rows)
        w_l = d.split_weights[rows] * speed_l
        Rv = Xl - snap.X[rows, None, :]
        dist = np.linalg.norm(Rv, axis=-1)
        ds = np.abs(s_l - snap.s[rows, None])
        t = snap.tangent[rows]
        Gw = np.empty((nb, 6, nk))
        for k, (a, b) in enumerate(_PAIRS):
            g = Rv[..., a] * Rv[..., b] / dist**3 - (t[:, a] * t[:, b])[:, None] / ds
            if a == b:
                g += 1.0 / dist - 1.0 / ds
            Gw[:, k] = g * w_l
        # f on the split nodes from its values on the panel's own nodes (degree p - 1)
        return Gw @ d.split_interpolation(rows)

    def force_operators(self, snap: Snapshot, modes: Sequence[int]) -> list[ForceOperator]:
        """``v ↦ f``: project v on the first m test functions, solve the leading 3m × 3m block
        of the Galerkin system, evaluate f, for each m in ``modes`` (one
        :class:`~.blocklu.LeadingBlockLU` for all). Raises ResolutionError when a system's
        reciprocal condition number is below :data:`RCOND_MIN`."""
        lu, P = self.factorise(snap, modes)
        return [self._operator(lu, m, P[:, :m], snap.w) for m in modes]

    def factorise(self, snap: Snapshot, modes: Sequence[int] = ()
                  ) -> tuple[LeadingBlockLU, np.ndarray]:
        """The assembled Galerkin system factorised for itself and its leading blocks of
        ``modes`` (:class:`~.blocklu.LeadingBlockLU`), and the Legendre table at the nodes."""
        full, P = self.galerkin_matrix(snap)
        sizes = [3 * m for m in modes] or [3 * self.resolution.modes]
        return LeadingBlockLU(full, sizes), P

    def operator_of(self, lu: LeadingBlockLU, P: np.ndarray, snap: Snapshot) -> ForceOperator:
        """The full resolution's force operator from :meth:`factorise` (ResolutionError when
        the system is ill-conditioned)."""
        M = self.resolution.modes
        return self._operator(lu, M, P[:, :M], snap.w)

    def _operator(self, lu: LeadingBlockLU, m: int, P: np.ndarray, w: np.ndarray
                  ) -> ForceOperator:
        rcond = lu.rcond(3 * m)
        if not rcond >= RCOND_MIN:
            raise ResolutionError(
                f"the Galerkin system with {m} modes is ill-conditioned at eps = "
                f"{self.epsilon:.3g} (reciprocal condition number {rcond:.1e}, allowed >= "
                f"{RCOND_MIN:g}): more panels (a quadrature too coarse for the modes) or "
                "fewer modes")
        Pw = P * w[:, None]

        def force(v: np.ndarray) -> np.ndarray:
            k = v.shape[2]
            rhs = (Pw.T @ v.reshape(-1, 3 * k)).reshape(3 * m, k)
            coef = -8.0 * math.pi * lu.solve(3 * m, rhs)
            return (P @ coef.reshape(m, 3 * k)).reshape(-1, 3, k)

        return force, rcond
