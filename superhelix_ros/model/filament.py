"""What SBT and RFT share: the filament at one instant on the quadrature nodes, the rigid-body
modes, the force- and torque-free closure, the resistance matrix and the solution record.

A solver is a linear *force operator* ``v ↦ f`` (velocity of the centreline → force per length
exerted by the fluid on the filament, docs/model.md §3 sign). With the six rigid modes
``V_j = e_j`` and ``V_{3+j} = e_j × X`` the closure is

    f = F[∂X/∂t] + Σ_j ξ_j F[V_j],     ∫ f·V_i ds = 0 (i = 1..6),

i.e. ``R ξ = ∫ F[∂X/∂t]·V ds`` with the resistance matrix ``R_ij = -∫ F[V_j]·V_i ds`` (force and
torque about the origin exerted *on the fluid* by the rigid motion ξ = (U, Ω), μ = 1).

With a head (:mod:`.head`) the head's flow ``u_h`` (per unit force and torque ``h`` it exerts on
the fluid) is subtracted from the filament's velocity, ``f = F[∂X/∂t + Vξ - u_h h]``, and the
head obeys its Faxén laws ``h = R_h (T ξ + s - Φ f)`` (``T ξ`` its rigid velocity, ``s`` its
spin Kc ẑ relative to the frame, ``Φ f`` the filament's flow at the head). Eliminating h,
``h = H ξ + h_0``, the resistance becomes ``R = -∫ F[V]·V + (P_h + Tᵀ) H`` and the balance
``R ξ = b + E`` with the external load E (force and torque on the swimmer about the origin):
the motion is the free swimming plus the mobility ``R⁻¹`` times the load.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .geometry import Centreline, arc_length
from .head import Head, faxen_rows, head_flow_fields
from .quadrature import Discretisation
from .resolution import GRADING, Resolution
from .slenderness import drag_coefficients, log_parameter

__all__ = ["Snapshot", "Solution", "FilamentSolver", "HeadBalance", "rigid_modes",
           "solution_record"]


class HeadBalance(NamedTuple):
    """The head eliminated at one instant: ``h = H ξ + h0`` (the load it exerts on the fluid,
    force and torque about its centre), ``coupling`` (h → force and torque on the fluid about
    the origin, the filament's share included), ``T`` (ξ → the head's rigid velocity),
    ``spin`` (its spin relative to the frame) and ``ambient`` = ``(I - R_h Φ f_H)⁻¹ R_h``: an
    ambient flow's Faxén terms a at the head add ``-ambient · a`` to h."""

    H: np.ndarray
    h0: np.ndarray
    coupling: np.ndarray
    T: np.ndarray
    spin: np.ndarray
    ambient: np.ndarray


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
    #: the 6×6 resistance of the whole swimmer (filament and head) at this instant
    resistance: np.ndarray | None = None
    #: force and torque the head exerts on the fluid about its centre (zeros without a head)
    head_load: np.ndarray | None = None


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

    def __init__(self, curve: Centreline, resolution: Resolution, head: Head | None = None,
                 head_centre: np.ndarray | None = None, spin: float = 0.0) -> None:
        if (head is None) != (head_centre is None):
            raise ValueError("a head needs its centre and a centre its head")
        self.head = head
        self.head_centre = None if head_centre is None else np.asarray(head_centre, float)
        #: the head's angular velocity about z relative to the frame of the solve (Kc)
        self.spin = float(spin)
        #: the solve frame's turn rate relative to the body frame: Kc for a gait's c = 0
        #: frame (set by :func:`~.solvers.make_solver`), 0 when the frame is the body's
        self.frame_spin = 0.0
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
        """The force densities of the rigid modes, the deformation and (with a head) the
        head's unit flows, and their projections ``∫ F[.]·V_i ds`` on the rigid modes."""
        force = self.force_operator(snap) if force is None else force
        fields = self.velocity_fields(snap)
        modes = fields[:, :, :6]
        forces = force(fields)
        proj = np.einsum("q,qai,qaj->ij", snap.w, modes, forces)
        return modes, forces, proj

    def velocity_fields(self, snap: Snapshot) -> np.ndarray:
        """The velocity fields whose force responses close the swimming problem, (Q, 3, k):
        the six rigid modes, the deformation ``∂X/∂t`` and (with a head) the head's six unit
        flows."""
        parts = [rigid_modes(snap.X), snap.Xdot[:, :, None]]
        if self.head is not None:
            parts.append(head_flow_fields(snap.X, self.head_centre, self.head))
        return np.concatenate(parts, axis=2)

    def _head_response(self, snap: Snapshot, forces: np.ndarray, proj: np.ndarray
                       ) -> HeadBalance | None:
        """Eliminate the head: ``h = H ξ + h_0`` and the head's part of R and b (see the
        module docstring), or None without a head."""
        if self.head is None:
            return None
        x = self.head_centre
        T = np.eye(6)
        T[0:3, 3:6] = -_skew(x)  # U + Ω × x_h
        Rh = self.head.resistance()
        Phi = np.einsum("iqa,qaj->ij", faxen_rows(snap.X, snap.w, x, self.head), forces)
        # filament force f = fX + fV ξ - fH h; head: h = Rh (T ξ + s - Φ f)
        lhs = np.eye(6) - Rh @ Phi[:, 7:13]
        spin = np.zeros(6)
        spin[5] = self.spin
        H = np.linalg.solve(lhs, Rh @ (T - Phi[:, :6]))
        h0 = np.linalg.solve(lhs, Rh @ (spin - Phi[:, 6]))
        coupling = proj[:, 7:13] + T.T  # head load → force and torque on the fluid about 0
        return HeadBalance(H, h0, coupling, T, spin, np.linalg.solve(lhs, Rh))

    def resistance(self, t: float = 0.0, modes: int | None = None) -> np.ndarray:
        """6×6 resistance matrix of the swimmer (filament and head): (U, Ω) → force and
        torque (about the origin) on the fluid; with ``modes``, of the Galerkin system
        truncated to that many modes (for an error estimate)."""
        snap = self.snapshot(t)
        force = None if modes is None else self.force_operators(snap, (modes,))[0][0]
        return self.balance(snap, force)[2]

    def balance(self, snap: Snapshot, force=None):
        """The rigid response (modes, their forces), the swimmer's resistance R and the free
        right-hand side b of ``R ξ = b + E`` (the head eliminated), and the head's
        :class:`HeadBalance` (None without), with the force operator ``force`` (default the
        full resolution's)."""
        modes, forces, proj = self._rigid_response(snap, force)
        resist = -proj[:, :6]
        rhs = proj[:, 6].copy()
        head = self._head_response(snap, forces, proj)
        if head is not None:
            resist = resist + head.coupling @ head.H
            rhs -= head.coupling @ head.h0
        return modes, forces, resist, rhs, head

    def solve(self, t: float, load: np.ndarray | None = None) -> Solution:
        """Swimming at time t: U, Ω balancing the filament and head with the external
        ``load`` (force and torque on the swimmer about the origin, frame components; None:
        force- and torque-free)."""
        return self.solve_levels(t, load=load)[0]

    def solve_levels(self, t: float, truncations: Sequence[int] = (),
                     load: np.ndarray | None = None) -> list[Solution]:
        """Swimming at time t at the full resolution, then with the Galerkin system
        truncated to each number of modes in ``truncations`` (same nodes, one assembly: the
        truncated system is the leading block of the full one)."""
        snap = self.snapshot(t)
        ops = self.force_operators(snap, (self.resolution.modes, *truncations))
        return [self._solve(snap, force, rcond, load) for force, rcond in ops]

    def solve_snapshot(self, snap: Snapshot, force, rcond: float = 1.0) -> Solution:
        """Free swimming at the snapshot with a given force operator ``v ↦ f`` on its nodes
        (e.g. one whose responses were corrected by an error estimate)."""
        return self._solve(snap, force, rcond, None)

    def _solve(self, snap: Snapshot, force, rcond: float, load: np.ndarray | None
               ) -> Solution:
        modes, forces, resist, rhs, head = self.balance(snap, force)
        if load is not None:
            rhs += np.asarray(load, float)
        xi = np.linalg.solve(resist, rhs)
        f = forces[:, :, 6] + forces[:, :, :6] @ xi
        head_load = None
        if head is not None:
            head_load = head.H @ xi + head.h0
            f = f - forces[:, :, 7:13] @ head_load
        return solution_record(snap, modes, resist, head, xi, f, head_load, rcond)


def solution_record(snap: Snapshot, modes: np.ndarray, resist: np.ndarray,
                    head: HeadBalance | None, xi: np.ndarray, f: np.ndarray,
                    head_load: np.ndarray | None, rcond: float = 1.0) -> Solution:
    """The :class:`Solution` of twist ξ, force density f and head load h: ``v = Ẋ + V ξ``,
    ``power = -∫ v·f ds + h·(T ξ + s)`` (the head's velocity; an ambient flow's share left
    out), and ``dissipative``: R positive definite and the power not negative (to round-off
    of ``∫ |v||f| ds + |h|·|T ξ + s|``)."""
    v = snap.Xdot + modes @ xi
    head_power = head_scale = 0.0
    if head_load is None:
        head_load = np.zeros(6)
    elif head is not None:
        head_velocity = head.T @ xi + head.spin
        head_power = float(head_load @ head_velocity)
        head_scale = float(np.abs(head_load) @ np.abs(head_velocity))
    power = -float(np.einsum("q,qa,qa->", snap.w, v, f)) + head_power
    eig = np.linalg.eigvalsh(0.5 * (resist + resist.T))
    scale = float(np.einsum("q,q->", snap.w, np.linalg.norm(v, axis=1)
                            * np.linalg.norm(f, axis=1))) + head_scale
    dissipative = bool(eig[0] > 1e-12 * eig[-1] and power >= -1e-9 * scale)
    return Solution(snap.t, xi[:3].copy(), xi[3:].copy(), snap.s, snap.X, v, f, snap.L,
                    power, rcond, dissipative, resist, head_load)


def _skew(x: np.ndarray) -> np.ndarray:
    """``[x]×``: the matrix of ``v ↦ x × v``."""
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])
