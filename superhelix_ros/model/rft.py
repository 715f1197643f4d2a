"""Resistive force theory (docs/model.md §3): the local part of SBT only,
``f = -[ξ∥ t̂t̂ + ξ⊥ (I - t̂t̂)] v`` with ``ξ∥ = 4π/c0`` and ``ξ⊥ = 8π/(2 + c0)``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .filament import FilamentSolver, ForceOperator, Snapshot

__all__ = ["RftSolver"]


class RftSolver(FilamentSolver):
    """Local-drag solver with the same interface as :class:`SbtSolver`."""

    model = "rft"

    def force_operators(self, snap: Snapshot, modes: Sequence[int]) -> list[ForceOperator]:
        """``v ↦ -[ξ∥ t̂t̂ + ξ⊥ (I - t̂t̂)] v`` node by node (no modes: the same operator for
        every entry of ``modes``)."""
        t = snap.tangent
        par, perp = self.xi_par, self.xi_perp

        def force(v: np.ndarray) -> np.ndarray:
            tv = np.einsum("qa,qak->qk", t, v)
            return -(perp * v + (par - perp) * t[:, :, None] * tv[:, None, :])

        return [(force, 1.0)] * len(modes)
