"""Resistive force theory (docs/model.md §3): the local part of SBT only,
``f = -[ξ∥ t̂t̂ + ξ⊥ (I - t̂t̂)] v`` with ``ξ∥ = 4π/c0`` and ``ξ⊥ = 8π/(2 + c0)``."""

from __future__ import annotations

import numpy as np

from .filament import FilamentSolver, Snapshot

__all__ = ["RftSolver"]


class RftSolver(FilamentSolver):
    """Local-drag solver with the same interface as :class:`SbtSolver`."""

    model = "rft"

    def _check_resolution(self) -> None:
        """RFT has no Legendre modes: no definiteness limit."""

    def force_operator(self, snap: Snapshot):
        """``v ↦ -[ξ∥ t̂t̂ + ξ⊥ (I - t̂t̂)] v`` node by node."""
        t = snap.tangent
        par, perp = self.xi_par, self.xi_perp

        def force(v: np.ndarray) -> np.ndarray:
            tv = np.einsum("qa,qak->qk", t, v)
            return -(perp * v + (par - perp) * t[:, :, None] * tv[:, None, :])

        return force
