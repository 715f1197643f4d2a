"""Quadrature and Legendre tools shared by the slender-body solvers.

Everything here is independent of time and geometry: composite Gauss-Legendre panels on the
parameter interval ``[0, L']``, graded geometrically towards both ends, the split rules used for
the jump of the SBT kernel at ``s~ = s``, and the spectral integration matrices that give the
arc length at any node. A :class:`Discretisation` is built once per gait and resolution and is
reused for every time sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre as npleg

__all__ = [
    "Discretisation",
    "legendre_table",
    "log_eigenvalues",
    "graded_breaks",
]


def legendre_table(x: np.ndarray, modes: int) -> np.ndarray:
    """Values ``P_n(x)`` for n = 0..modes-1, stacked on a new last axis.

    Uses Bonnet's recurrence ``(n+1) P_{n+1} = (2n+1) x P_n - n P_{n-1}`` (a loop over modes,
    vectorised over the points).
    """
    x = np.asarray(x, dtype=float)
    out = np.empty((modes,) + x.shape)  # modes first: each recurrence step is contiguous
    out[0] = 1.0
    if modes > 1:
        out[1] = x
    for n in range(1, modes - 1):
        out[n + 1] = ((2 * n + 1) / (n + 1)) * x * out[n] - (n / (n + 1)) * out[n - 1]
    return np.moveaxis(out, 0, -1)


def log_eigenvalues(modes: int) -> np.ndarray:
    """``L_n = 2 sum_{k=1..n} 1/k`` (``L_0 = 0``) for n = 0..modes-1.

    ``∫_{-1}^{1} (P_n(y) - P_n(x)) / |y - x| dy = -L_n P_n(x)``: the finite-part operator of
    Johnson's SBT is diagonal in the Legendre basis with these eigenvalues.
    """
    n = np.arange(modes)
    harmonic = np.concatenate([[0.0], np.cumsum(1.0 / np.arange(1, max(modes, 1)))])[:modes]
    return 2.0 * harmonic[n]


def graded_breaks(length: float, panels: int, min_width: float, chebyshev: bool = False
                  ) -> np.ndarray:
    """Panel break points on ``[0, length]``: ``panels`` equal panels, or with ``chebyshev``
    panels at the Chebyshev–Lobatto points ``(1 - cos(πk/panels)) length / 2``; then the two end
    panels are halved repeatedly (geometric grading, ratio 1/2) until the smallest is at most
    ``min_width``.

    Chebyshev spacing follows the zeros of the Legendre modes: ``P_n(cos θ)`` oscillates
    uniformly in θ, so panels equal in θ hold the same number of its oscillations each, where
    the end panel of equal panels holds about ``(2/π)√panels`` times the average number of its
    zeros (docs/model.md §3).
    """
    k = np.arange(panels + 1)
    unit = 0.5 * (1.0 - np.cos(np.pi * k / panels)) if chebyshev else k / panels
    unit[0], unit[-1] = 0.0, 1.0
    h = length * unit[1]
    levels = max(0, int(np.ceil(np.log2(h / min_width)))) if min_width < h else 0
    inner = h * 0.5 ** np.arange(1, levels + 1)
    breaks = np.concatenate([length * unit, inner, length - inner])
    return np.unique(breaks)


@lru_cache(maxsize=16)
def _reference_rules(order: int) -> tuple[np.ndarray, ...]:
    """Reference-panel data on [-1, 1] for a Gauss rule of ``order`` points.

    Returns the nodes u, weights w, the node-to-node integration matrix ``J[i, j] =
    ∫_{-1}^{u_i} l_j``, the split rules (for each node u_i, the Gauss rules on [-1, u_i] and
    [u_i, 1] concatenated: nodes ``us[i, k]``, weights ``ws[i, k]``) and the integration matrix
    from the panel nodes to the split nodes ``Js[i, k, j] = ∫_{-1}^{us[i,k]} l_j`` and the
    interpolation matrix ``Is[i, k, j] = l_j(us[i, k])``.
    """
    u, w = npleg.leggauss(order)
    # Lagrange basis l_j in Legendre coefficients: V c = I with V[i, n] = P_n(u_i).
    vander = npleg.legvander(u, order - 1)
    coeffs = np.linalg.inv(vander)  # column j: Legendre coefficients of l_j
    integ = npleg.legint(coeffs, lbnd=-1, axis=0)  # antiderivatives vanishing at -1

    def integrate_to(points: np.ndarray) -> np.ndarray:
        return npleg.legvander(points, order) @ integ

    jnode = integrate_to(u)
    left = -1.0 + (u[:, None] + 1.0) * (u[None, :] + 1.0) / 2.0
    right = u[:, None] + (1.0 - u[:, None]) * (u[None, :] + 1.0) / 2.0
    us = np.concatenate([left, right], axis=1)
    ws = np.concatenate(
        [(u[:, None] + 1.0) / 2.0 * w[None, :], (1.0 - u[:, None]) / 2.0 * w[None, :]], axis=1
    )
    jsplit = integrate_to(us.ravel()).reshape(order, 2 * order, order)
    isplit = (npleg.legvander(us.ravel(), order - 1) @ coeffs).reshape(order, 2 * order, order)
    return u, w, jnode, us, ws, jsplit, isplit


@dataclass(frozen=True)
class Discretisation:
    """Time-independent quadrature on the parameter interval ``[0, L']``.

    ``nodes``/``weights``: composite Gauss rule over graded panels (Q nodes). ``panel`` gives each
    node's panel. ``split_nodes``/``split_weights`` (Q × 2p) are, for every node, the Gauss rules
    on the two halves of its own panel cut at that node: the SBT kernel jumps at ``s~ = s``, so
    the inner integral over the node's own panel is done on these, and over every other panel
    on the shared nodes.
    """

    length: float
    order: int
    breaks: np.ndarray
    nodes: np.ndarray
    weights: np.ndarray
    panel: np.ndarray
    local_index: np.ndarray
    split_nodes: np.ndarray
    split_weights: np.ndarray

    @classmethod
    def build(cls, length: float, panels: int, order: int, min_width: float,
              chebyshev: bool = False) -> Discretisation:
        """Graded composite rule: see :func:`graded_breaks`."""
        breaks = graded_breaks(length, panels, min_width, chebyshev)
        u, w, _, us, ws, _, _ = _reference_rules(order)
        lo, hi = breaks[:-1], breaks[1:]
        half = (hi - lo) / 2.0
        nodes = (lo[:, None] + half[:, None] * (u[None, :] + 1.0)).ravel()
        weights = (half[:, None] * w[None, :]).ravel()
        npan = len(lo)
        panel = np.repeat(np.arange(npan), order)
        local = np.tile(np.arange(order), npan)
        split_nodes = lo[panel][:, None] + half[panel][:, None] * (us[local] + 1.0)
        split_weights = half[panel][:, None] * ws[local]
        return cls(length, order, breaks, nodes, weights, panel, local, split_nodes,
                   split_weights)

    @property
    def size(self) -> int:
        """Number of shared quadrature nodes Q."""
        return self.nodes.size

    @property
    def panels(self) -> int:
        """Number of panels after grading."""
        return self.breaks.size - 1

    def arc_length(self, speed: np.ndarray) -> tuple[np.ndarray, float]:
        """Arc length ``s(s'_i) = ∫_0^{s'_i} |∂X/∂s'| ds'`` at the nodes, and the total length,
        from the speed at the nodes (spectral integration panel by panel)."""
        _, w, jnode, _, _, _, _ = _reference_rules(self.order)
        sp = speed.reshape(-1, self.order)
        half = np.diff(self.breaks) / 2.0
        totals = half * (sp @ w)
        start = np.concatenate([[0.0], np.cumsum(totals)[:-1]])
        within = half[:, None] * (sp @ jnode.T)
        return (start[:, None] + within).ravel(), float(totals.sum())

    def split_arc_length(self, speed: np.ndarray, rows: slice | np.ndarray) -> np.ndarray:
        """Arc length at the split nodes of the given rows (from the speed at the shared nodes)."""
        _, w, _, _, _, jsplit, _ = _reference_rules(self.order)
        sp = speed.reshape(-1, self.order)
        half = np.diff(self.breaks) / 2.0
        totals = half * (sp @ w)
        start = np.concatenate([[0.0], np.cumsum(totals)[:-1]])
        pan = self.panel[rows]
        loc = self.local_index[rows]
        within = half[pan][:, None] * np.einsum("ikj,ij->ik", jsplit[loc], sp[pan])
        return start[pan][:, None] + within

    def split_interpolation(self, rows: slice | np.ndarray) -> np.ndarray:
        """``I[i, k, j] = l_j(u_ik)``: values at the split nodes of row i of the Lagrange basis
        on the nodes of i's panel (a density known at the nodes, interpolated to the splits)."""
        return _reference_rules(self.order)[6][self.local_index[rows]]
