"""What SBT and RFT share: the filament at one instant on the quadrature nodes, the rigid-body
modes, the force- and torque-free closure, the resistance matrix and the solution record.

A solver is a linear *force operator* ``v ↦ f`` (velocity of the centreline → force per length
exerted by the fluid on the filament, docs/model.md §3 sign). With the six rigid modes
``V_j = e_j`` and ``V_{3+j} = e_j × X`` the closure is

    f = F[∂X/∂t] + Σ_j ξ_j F[V_j],     ∫ f·V_i ds = 0 (i = 1..6),

i.e. ``R ξ = ∫ F[∂X/∂t]·V ds`` with the resistance matrix ``R_ij = -∫ F[V_j]·V_i ds`` (force and
torque about the origin exerted *on the fluid* by the rigid motion ξ = (U, Ω), μ = 1).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .geometry import Centreline, arc_length
from .quadrature import Discretisation
from .resolution import GRADING, Resolution
from .slenderness import drag_coefficients, log_parameter

__all__ = ["Snapshot", "Solution", "FilamentSolver", "rigid_modes"]


@dataclass(frozen=True)
class Snapshot:
    """The centreline at time t on the shared nodes: parameter ``sp``, position ``X``,
    deformation velocity ``Xdot``, speed ``|∂X/∂s'|``, unit tangent, arc length ``s``,
    length ``L`` and arc-length weights ``w`` (``∫ g ds ≈ Σ w_i g_i``)."""

    t: float
    sp: np.ndarray
    X: np.ndarray
    Xdot: np.ndarray
    speed: np.ndarray
    tangent: np.ndarray
    s: np.ndarray
    L: float
    w: np.ndarray


@dataclass(frozen=True)
class Solution:
    """Body-frame result at one instant: U, Ω, and on the nodes the arc length ``s``, position,
    centreline velocity ``v = U + Ω×X + ∂X/∂t`` and force density ``f`` (fluid on filament);
    ``power = -∫ v·f ds`` is the power done on the fluid (> 0)."""

    t: float
    U: np.ndarray
    Omega: np.ndarray
    s: np.ndarray
    X: np.ndarray
    v: np.ndarray
    f: np.ndarray
    L: float
    power: float
    rcond: float = 1.0
    #: the resistance matrix is positive definite and the power not negative, as the Stokes
    #: equations require; a discretised operator past its definiteness limit can break both
    dissipative: bool = True


#: A force operator: velocity fields (Q, 3, k) → force densities (Q, 3, k), and the reciprocal
#: condition number of the system behind it (1 for a local model).
ForceOperator = tuple[Callable[[np.ndarray], np.ndarray], float]


def rigid_modes(X: np.ndarray) -> np.ndarray:
    """Velocity fields of the six rigid modes on the nodes, shape (Q, 3, 6): translations
    ``e_j`` then rotations ``e_j × X``."""
    q = X.shape[0]
    modes = np.zeros((q, 3, 6))
    modes[:, 0, 0] = modes[:, 1, 1] = modes[:, 2, 2] = 1.0
    x, y, z = X[:, 0], X[:, 1], X[:, 2]
    # e_x × X = (0, -z, y), e_y × X = (z, 0, -x), e_z × X = (-y, x, 0)
    modes[:, 1, 3], modes[:, 2, 3] = -z, y
    modes[:, 0, 4], modes[:, 2, 4] = z, -x
    modes[:, 0, 5], modes[:, 1, 5] = -y, x
    return modes


class FilamentSolver(ABC):
    """Common part of :class:`SbtSolver` and :class:`RftSolver` (see the module docstring).

    The discretisation is built once from the resolution and reused at every time.
    ``ε = a / L(0)`` and ``c0 = -ln(ε² e)`` are fixed for the run (docs/model.md §6).
    """

    model: str = ""

    def __init__(self, curve: Centreline, resolution: Resolution) -> None:
        self.curve = curve
        self.resolution = resolution
        self.length0 = arc_length(curve, 0.0)
        self.epsilon = curve.radius / self.length0
        self.c0 = log_parameter(self.epsilon)
        self.xi_par, self.xi_perp = drag_coefficients(self.c0)
        lp = curve.param_length
        self.disc = Discretisation.build(
            lp, resolution.panels, resolution.order, GRADING * lp / max(resolution.modes, 4) ** 2,
            chebyshev=True)

    def snapshot(self, t: float) -> Snapshot:
        """The centreline on the shared nodes at time t."""
        d = self.disc
        X, dX, Xdot = self.curve.evaluate(d.nodes, t)
        speed = np.linalg.norm(dX, axis=1)
        s, L = d.arc_length(speed)
        return Snapshot(t, d.nodes, X, Xdot, speed, dX / speed[:, None], s, L, d.weights * speed)

    @abstractmethod
    def force_operators(self, snap: Snapshot, modes: Sequence[int]) -> list[ForceOperator]:
        """Force operators (with their reciprocal condition numbers) of the Galerkin system
        truncated to each number of modes in ``modes`` (each <= the resolution's), all from one
        assembly; a local model returns the same operator for each."""

    def force_operator(self, snap: Snapshot) -> Callable[[np.ndarray], np.ndarray]:
        """The force operator at the solver's full resolution."""
        return self.force_operators(snap, (self.resolution.modes,))[0][0]

    def _rigid_response(self, snap: Snapshot, force=None):
        force = self.force_operator(snap) if force is None else force
        modes = rigid_modes(snap.X)
        fields = np.concatenate([modes, snap.Xdot[:, :, None]], axis=2)
        forces = force(fields)
        # projections ∫ F[.]·V_i ds
        proj = np.einsum("q,qai,qaj->ij", snap.w, modes, forces)
        return modes, forces, proj

    def resistance(self, t: float = 0.0) -> np.ndarray:
        """6×6 resistance matrix: (U, Ω) → force and torque (about the origin) on the fluid."""
        snap = self.snapshot(t)
        _, _, proj = self._rigid_response(snap)
        return -proj[:, :6]

    def solve(self, t: float) -> Solution:
        """Free swimming at time t: U, Ω making the filament force- and torque-free."""
        return self.solve_levels(t)[0]

    def solve_levels(self, t: float, truncations: Sequence[int] = ()) -> list[Solution]:
        """Free swimming at time t at the full resolution, then with the Galerkin system
        truncated to each number of modes in ``truncations`` (same nodes, one assembly: the
        truncated system is the leading block of the full one)."""
        snap = self.snapshot(t)
        ops = self.force_operators(snap, (self.resolution.modes, *truncations))
        return [self._free(snap, force, rcond) for force, rcond in ops]

    def _free(self, snap: Snapshot, force, rcond: float) -> Solution:
        modes, forces, proj = self._rigid_response(snap, force)
        resist = -proj[:, :6]
        xi = np.linalg.solve(resist, proj[:, 6])
        f = forces[:, :, 6] + forces[:, :, :6] @ xi
        v = snap.Xdot + modes @ xi
        power = -float(np.einsum("q,qa,qa->", snap.w, v, f))
        eig = np.linalg.eigvalsh(0.5 * (resist + resist.T))
        scale = float(np.einsum("q,q->", snap.w, np.linalg.norm(v, axis=1)
                                * np.linalg.norm(f, axis=1)))
        dissipative = bool(eig[0] > 1e-12 * eig[-1] and power >= -1e-9 * scale)
        return Solution(snap.t, xi[:3].copy(), xi[3:].copy(), snap.s, snap.X, v, f, snap.L,
                        power, rcond, dissipative)
