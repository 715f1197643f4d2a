"""Several swimmers and a wall in one fluid (docs/model.md §9): each filament's SBT with the flow
of the others and of the wall images, all force- and torque-free (or under their loads)
together.

Swimmer i, at its phase t_i, has its body-frame (c = 0 frame) centreline X_i on its solver's
nodes and its lab pose (E_i, x_i): lab nodes ``Y_i = x_i + E_i X_i``. The fluid force on it per
length is f_i (body components). The others, and the wall's images of all (its own included),
add at its nodes the flow

    u_i = -(1/8π) Σ_j K_ij f_j,   K_ij = E_iᵀ G(Y_i, Y_j) E_j w_j

(G the Stokeslet of :mod:`.wall`, with Blake's image; for j = i only the image), and its SBT sees
its velocity relative to that flow: ``f_i = F_i[Ẋ_i + V_i ξ_i - u_i]`` with its own force operator
F_i (local and non-local free-space terms unchanged), closed by ``∫ f_i·V_i ds + E_i = 0``.

Two solutions of the same linear system:

* :meth:`Suspension.solve` – the structure: each swimmer's own operator and 6×6 balance
  factorised once; the coupling is the fixed point ``f = f⁰ + L f`` (L: the flow of f, answered by
  every swimmer alone), solved by GMRES on ``(I - L) f = f⁰`` (the block-diagonal solves are the
  preconditioner);
* :meth:`Suspension.solve_direct` – every swimmer's Galerkin unknowns and twist in one dense
  system (for checking).

Heads are not coupled yet: a swimmer with a head is refused.
"""

from __future__ import annotations

import functools
import math
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.sparse.linalg import LinearOperator, gmres

from .errors import SuperhelixError
from .filament import FilamentSolver, Snapshot, Solution, rigid_modes
from .wall import Wall, blake_image, rotated, stokeslet, wall_green

__all__ = ["Placement", "PhaseResponse", "CoupledResult", "Suspension", "ContactError",
           "FarRule", "MIN_GAP_RADII", "dipole_flow"]

#: Closest approach allowed between two filaments, or of a filament to the wall, in filament
#: radii: the point-force (Stokeslet) picture of a neighbour's flow is off by O((a/d)²), a few
#: per cent at this gap. Contact itself is outside the model.
MIN_GAP_RADII = 5.0
#: Far interactions on coarse rules (docs/model.md §9.1): each filament's side of a kernel
#: across a gap d is interpolated along its parameter from the fewest Gauss–Legendre nodes
#: that interpolate ``1/|X(s') - p|`` to ``FAR_TOL`` (relative to its largest value) for probe
#: points p at distance d from the centreline; where that takes more than ``FAR_MAX_SHARE``
#: of the solver's own nodes (near contact), the full rule is used.
FAR_TOL = 3e-5
FAR_MAX_SHARE = 0.6
#: The node counts tried (each a multiple of 8, about 15 % apart).
FAR_LADDER = (16, 24, 32, 40, 48, 56, 64, 80, 96, 112, 128, 152, 176, 200, 232, 264, 304,
              352, 400, 464, 536, 616, 712, 816, 944, 1088)


class ContactError(SuperhelixError):
    """Two filaments, or a filament and the wall, closer than the model allows."""


@dataclass(frozen=True)
class Placement:
    """One swimmer in the shared fluid: its SBT ``solver`` (c = 0 frame), its phase ``t``,
    the lab orientation ``rotation`` (3×3, body → lab) and ``position`` of that frame, and an
    optional ``load`` (force and torque on the swimmer about its body origin, body
    components, μ = 1)."""

    solver: FilamentSolver
    t: float = 0.0
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    load: np.ndarray | None = None


@dataclass(frozen=True)
class CoupledResult:
    """Per swimmer its body-frame :class:`~.filament.Solution` (with the coupled force
    density), and the solve's report: GMRES iterations and the relative residual reached."""

    solutions: list[Solution]
    iterations: int
    residual: float


class PhaseResponse:
    """What a swimmer's coupled problem needs of its own at one phase, independent of its
    pose (so it is reused wherever and whenever the swimmer is at that phase): the snapshot,
    the factorised force operator, the rigid modes and their forces, the 6×6 resistance and
    the free right-hand side."""

    def __init__(self, solver: FilamentSolver, t: float) -> None:
        if getattr(solver, "head", None) is not None:
            raise SuperhelixError("coupled swimmers with a head are not modelled yet: "
                                  "allowed head_radius = 0")
        if solver.model != "sbt":
            raise SuperhelixError(f"coupled swimmers need the non-local model: model = "
                                  f"{solver.model!r}, allowed 'sbt'")
        self.solver = solver
        self.snap = solver.snapshot(t)
        self.force = solver.force_operator(self.snap)
        self.modes = rigid_modes(self.snap.X)
        forces = self.force(np.concatenate([self.modes, self.snap.Xdot[:, :, None]], axis=2))
        proj = np.einsum("q,qai,qaj->ij", self.snap.w, self.modes, forces)
        self.resist = -proj[:, :6]
        self.rhs = proj[:, 6]
        self.mode_forces = forces[:, :, :6]
        self.free_force = forces[:, :, 6]
        self.size = 3 * self.snap.X.shape[0]
        self._alone: np.ndarray | None = None
        #: far rules by gap bin (None: the full rule)
        self._far: dict[int, FarRule | None] = {}

    def far_rule(self, gap: float) -> FarRule | None:
        """The far rule for sources or targets on this swimmer across ``gap`` (see
        :data:`FAR_TOL`; gaps binned down to powers of 2^(1/4) of its length, each bin's rule
        found once), or None where the full rule is needed."""
        if not gap > 0:
            return None
        k = math.floor(4.0 * math.log2(gap / self.snap.L))
        if k not in self._far:
            self._far[k] = self._far_search(k)
        return self._far[k]

    def _far_search(self, k: int) -> FarRule | None:
        """The rule of the fewest nodes of :data:`FAR_LADDER` that passes the probes at the
        gap of bin k (found by bisection: the interpolation error falls with the nodes)."""
        snap = self.snap
        probes = _probes(snap.X, snap.tangent, snap.L * 2.0 ** (k / 4.0))
        exact = 1.0 / np.sqrt(((snap.X[:, None, :] - probes[None]) ** 2).sum(axis=2))
        scale = FAR_TOL * np.abs(exact).max()
        limit = FAR_MAX_SHARE * snap.X.shape[0]
        ladder = [n for n in FAR_LADDER if n <= limit]

        def passing(n: int) -> FarRule | None:
            rule = FarRule(self.solver, snap, n)
            near = 1.0 / np.sqrt(((rule.X[:, None, :] - probes[None]) ** 2).sum(axis=2))
            return rule if np.abs(rule.spread @ near - exact).max() <= scale else None

        hints = _FAR_HINTS.setdefault(self.solver, {})
        hint = hints.get(k)
        if hint is not None and hint in ladder:  # the count found at another phase
            rule = passing(hint)
            if rule is not None:
                return rule
        found = None
        lo, hi = 0, len(ladder)  # the first passing count is in ladder[lo:hi], or none
        while lo < hi:
            mid = (lo + hi) // 2
            rule = passing(ladder[mid])
            if rule is not None:
                found, hi = rule, mid
            else:
                lo = mid + 1
        hints[k] = None if found is None else found.nodes
        return found

    @property
    def alone(self) -> np.ndarray:
        """The twist (U, Ω) of this swimmer alone in unbounded fluid, force- and
        torque-free."""
        if self._alone is None:
            self._alone = np.linalg.solve(self.resist, self.rhs)
        return self._alone


#: The node counts far rules were found with, per solver and gap bin: tried first at other
#: phases (each still checked by the probes).
_FAR_HINTS: weakref.WeakKeyDictionary[FilamentSolver, dict[int, int | None]] = (
    weakref.WeakKeyDictionary())


class FarRule:
    """A coarse rule on one swimmer at one phase for its far interactions (docs/model.md
    §9.1): ``nodes`` Gauss–Legendre nodes on the solver's parameter interval, the body
    positions ``X`` there (from the curve), and ``spread`` (Q × n), the Lagrange basis of
    those nodes at the solver's nodes. A flow known at the rule's nodes is interpolated to
    the solver's by ``spread``; a force density f on the solver's nodes acts through the
    interpolated kernel as the point forces ``spreadᵀ (w f)`` at the rule's nodes
    (anterpolation: the total force is kept exactly, its moments as far as the interpolated
    centreline is exact)."""

    def __init__(self, solver: FilamentSolver, snap: Snapshot, nodes: int) -> None:
        u, bary = _gauss(nodes)
        half = 0.5 * solver.disc.length
        self.nodes = nodes
        self.X = solver.curve.evaluate(half * (u + 1.0), snap.t)[0]
        diff = snap.sp[:, None] / half - 1.0 - u[None, :]
        hit = diff == 0.0
        diff[hit] = 1.0
        terms = bary / diff
        spread = terms / terms.sum(axis=1, keepdims=True)
        rows = hit.any(axis=1)
        spread[rows] = hit[rows]
        self.spread = spread
        self.weights = snap.w

    def gather(self, f: np.ndarray) -> np.ndarray:
        """Node force densities (Q, 3) as the point forces at the rule's nodes (n, 3)."""
        return self.spread.T @ (self.weights[:, None] * f)


@functools.cache
def _gauss(nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes on [-1, 1] and their barycentric weights (Wang & Xiang):
    ``(-1)^j sqrt((1 - u_j²) w_j)``."""
    u, weights = np.polynomial.legendre.leggauss(nodes)
    return u, (-1.0) ** np.arange(nodes) * np.sqrt((1.0 - u**2) * weights)


def _probes(X: np.ndarray, tangent: np.ndarray, gap: float, count: int = 16) -> np.ndarray:
    """Probe points at distance ``gap`` from the centreline X: at ``count`` nodes spread
    along it, four directions normal to the tangent; those nearer than 0.9 gap to another
    part of it dropped (unless that leaves none)."""
    index = np.linspace(0, X.shape[0] - 1, count).round().astype(int)
    t = tangent[index]
    helper = np.where(np.abs(t[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    e1 = np.cross(t, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(t, e1)
    points = np.concatenate([X[index] + gap * e for e in (e1, -e1, e2, -e2)])
    far = np.sqrt(((points[:, None, :] - X[None]) ** 2).sum(axis=2)).min(axis=1) >= 0.9 * gap
    return points[far] if far.any() else points


class _Member:
    """A swimmer of the suspension: its phase response, pose and load."""

    def __init__(self, placement: Placement, response: PhaseResponse) -> None:
        rotation = np.asarray(placement.rotation, float)
        if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-9):
            raise SuperhelixError("a placement's rotation must be orthonormal")
        self.placement = placement
        self.rotation = rotation
        self.position = np.asarray(placement.position, float).reshape(3)
        self.load = np.zeros(6) if placement.load is None else np.asarray(placement.load,
                                                                          float)
        self.solver, self.response = response.solver, response
        self.snap, self.force, self.modes = response.snap, response.force, response.modes
        self.resist, self.rhs = response.resist, response.rhs + self.load
        self.mode_forces, self.free_force = response.mode_forces, response.free_force
        self.size = response.size
        self.lab = self.position + self.snap.X @ rotation.T
        centre = self.lab.mean(axis=0)
        #: bounding sphere (centre, radius) of the nodes
        self.reach = (centre, float(np.sqrt(((self.lab - centre) ** 2).sum(axis=1).max())))

    def respond(self, u: np.ndarray, constant: bool) -> tuple[np.ndarray, np.ndarray]:
        """Force density and twist of this swimmer alone in the flow u (Q, 3): the linear
        response to u, plus the free swimming when ``constant``."""
        g = self.force(-u[:, :, None])[:, :, 0]
        rhs = np.einsum("q,qai,qa->i", self.snap.w, self.modes, g)
        if constant:
            rhs = rhs + self.rhs
            g = g + self.free_force
        xi = np.linalg.solve(self.resist, rhs)
        return g + self.mode_forces @ xi, xi

    def solution(self, f: np.ndarray, xi: np.ndarray) -> Solution:
        """The body-frame record (power with the velocity relative to the ambient flow left
        out: the centreline's own velocity times the force)."""
        snap = self.snap
        v = snap.Xdot + self.modes @ xi
        power = -float(np.einsum("q,qa,qa->", snap.w, v, f))
        return Solution(snap.t, xi[:3].copy(), xi[3:].copy(), snap.s, snap.X, v, f, snap.L,
                        power, resistance=self.resist)


class Suspension:
    """N swimmers (:class:`Placement`) and an optional no-slip ``wall`` in one fluid at one
    instant; see the module docstring. ``responses(solver, t)`` gives each swimmer's
    :class:`PhaseResponse` (default: computed afresh; a cache reuses them). Raises
    :class:`ContactError` when two filaments, or a filament and the wall, come closer than
    :data:`MIN_GAP_RADII` radii."""

    def __init__(self, placements: Sequence[Placement], wall: Wall | None = None,
                 responses: Callable[[FilamentSolver, float], PhaseResponse] = PhaseResponse,
                 far_field: bool = True) -> None:
        if not placements:
            raise SuperhelixError("a suspension needs at least one swimmer")
        self.members = [_Member(p, responses(p.solver, p.t)) for p in placements]
        self.wall = wall
        self.far_field = far_field
        self._gaps: dict[tuple[int, int], float] = {}
        self._check_gaps()
        n = len(self.members)
        #: K_ij kernels (3, 3, P_i, S_j), body components, with the far rules (None: the
        #: solver's nodes) of their targets on i and sources on j; or None
        self.coupling: list[list[_Block | None]] = [[None] * n for _ in range(n)]
        for i in range(n):
            for j in range(i, n):
                self._blocks(i, j)

    def _check_gaps(self) -> None:
        members = self.members
        #: the smallest distance between a filament and the wall, or a lower bound of the
        #: smallest between two filaments when they are far apart (inf alone)
        self.closest = math.inf
        for i, m in enumerate(members):
            radius = m.solver.curve.radius
            if self.wall is not None:
                height = float(self.wall.height(m.lab).min())
                self._gaps[i, i] = 2.0 * height  # to its own image
                self.closest = min(self.closest, height)
                if height < MIN_GAP_RADII * radius:
                    where = (f"comes within {height:.3g} of the wall" if height >= 0 else
                             f"crosses the wall (a point {-height:.3g} behind it)")
                    raise ContactError(
                        f"swimmer {i} {where}: allowed >= "
                        f"{MIN_GAP_RADII:g} filament radii = {MIN_GAP_RADII * radius:.3g} "
                        "(contact is outside the model)")
            for j in range(i + 1, len(members)):
                gap = _closest(m.lab, members[j].lab, m.reach, members[j].reach)
                self._gaps[i, j] = gap
                self.closest = min(self.closest, gap)
                least = MIN_GAP_RADII * max(radius, members[j].solver.curve.radius)
                if gap < least:
                    raise ContactError(
                        f"swimmers {i} and {j} come within {gap:.3g} of each other: allowed "
                        f">= {MIN_GAP_RADII:g} filament radii = {least:.3g} (contact is "
                        "outside the model)")

    def _blocks(self, i: int, j: int) -> None:
        """The kernels of ``K_ij`` and ``K_ji`` (i <= j), component-major (3, 3, P_i, S_j) in
        the body frames (the source weights are applied with the forces), from one
        evaluation: Stokes flow is reciprocal, ``G(x, y) = G(y, x)ᵀ``, so ``K_ji`` is a
        transposed view. With ``far_field``, each side on its :class:`FarRule` across the
        pair's gap where it has one. Nothing when i = j without a wall."""
        if i == j and self.wall is None:
            return
        a, b = self.members[i], self.members[j]
        rows = cols = None
        if self.far_field:
            gap = self._gaps[i, j]
            rows, cols = a.response.far_rule(gap), b.response.far_rule(gap)
        x = a.lab if rows is None else a.position + rows.X @ a.rotation.T
        y = b.lab if cols is None else b.position + cols.X @ b.rotation.T
        if self.wall is not None:
            G = wall_green(x, y, self.wall, i != j, a.rotation, b.rotation)
        else:
            G = rotated(stokeslet(x, y), a.rotation, b.rotation)
        P, S = G.shape[2], G.shape[3]
        matrix = G.transpose(0, 2, 1, 3).reshape(3 * P, 3 * S)
        self.coupling[i][j] = _Block(matrix, rows, cols)
        if i != j:
            self.coupling[j][i] = _Block(matrix.T, cols, rows)

    def flows(self, forces: Sequence[np.ndarray]) -> list[np.ndarray]:
        """The ambient flow ``u_i`` (Q_i, 3; body i components) of the force densities
        ``forces`` (fluid on filament j, body j components) of the other swimmers and the
        wall images: ``u_i = -(1/8π) Σ_j K_ij f_j`` (through the far rules where they are
        used)."""
        loads: dict[tuple[int, int], np.ndarray] = {}  # by source and its rule
        out = []
        for i, m in enumerate(self.members):
            sums: dict[int, tuple[FarRule | None, np.ndarray]] = {}  # by target rule
            for j, f in enumerate(forces):
                block = self.coupling[i][j]
                if block is None:
                    continue
                matrix, rows, cols = block
                key = (j, id(cols))
                load = loads.get(key)
                if load is None:
                    load = (self.members[j].snap.w[:, None] * f if cols is None
                            else cols.gather(f))
                    load = loads[key] = load.T.reshape(-1)
                v = matrix @ load
                if id(rows) in sums:
                    v = v + sums[id(rows)][1]
                sums[id(rows)] = (rows, v)
            u = np.zeros((m.size // 3, 3))
            for rows, v in sums.values():
                v = v.reshape(3, -1).T
                u += v if rows is None else rows.spread @ v
            out.append(u / (-8.0 * math.pi))
        return out

    def _kernel(self, i: int, j: int) -> np.ndarray | None:
        """``K_ij`` as the node-major matrix (3Q_i × 3Q_j) from node forces of j (weights
        included) to node flows of i, or None."""
        block = self.coupling[i][j]
        if block is None:
            return None
        matrix, rows, cols = block
        P, S = matrix.shape[0] // 3, matrix.shape[1] // 3
        G = matrix.reshape(3, P, 3, S).transpose(0, 2, 1, 3)
        if cols is None:
            G = G * self.members[j].snap.w
        K = _node_major(G)
        if rows is not None:
            K = np.kron(rows.spread, np.eye(3)) @ K
        if cols is not None:
            K = K @ np.kron(cols.spread.T * cols.weights, np.eye(3))
        return K

    def _split(self, vector: np.ndarray) -> list[np.ndarray]:
        edges = np.cumsum([0] + [m.size for m in self.members])
        return [vector[lo:hi].reshape(-1, 3) for lo, hi in zip(edges[:-1], edges[1:], strict=True)]

    def solve(self, tol: float = 1e-10, max_iterations: int = 200) -> CoupledResult:
        """The coupled swimming by GMRES on the force densities (see the module docstring);
        SuperhelixError when it does not reach ``tol`` (relative residual) in
        ``max_iterations``."""
        zero = [np.zeros((m.size // 3, 3)) for m in self.members]
        base = [m.respond(u, True) for m, u in zip(self.members, zero, strict=True)]
        f0 = np.concatenate([f.reshape(-1) for f, _ in base])
        if len(self.members) == 1 and self.wall is None:
            f, xi = base[0]
            return CoupledResult([self.members[0].solution(f, xi)], 0, 0.0)

        def apply(vector: np.ndarray) -> np.ndarray:
            flows = self.flows(self._split(vector))
            response = [m.respond(u, False)[0] for m, u in zip(self.members, flows, strict=True)]
            return vector - np.concatenate([r.reshape(-1) for r in response])

        count = [0]

        def note(_residual) -> None:
            count[0] += 1

        n = f0.size
        f, info = gmres(LinearOperator((n, n), matvec=apply), f0, rtol=tol, atol=0.0,
                        restart=min(n, 60), maxiter=max_iterations, callback=note,
                        callback_type="pr_norm")
        residual = float(np.linalg.norm(apply(f) - f0) / max(np.linalg.norm(f0), 1e-300))
        if info != 0 or not residual <= 10 * tol:
            raise SuperhelixError(f"the coupled solve did not converge: relative residual "
                                  f"{residual:.1e} after {count[0]} iterations, allowed <= "
                                  f"{tol:g} (swimmers too close for the iteration)")
        flows = self.flows(self._split(f))
        solutions = []
        for m, u in zip(self.members, flows, strict=True):
            fi, xi = m.respond(u, True)
            solutions.append(m.solution(fi, xi))
        return CoupledResult(solutions, count[0], residual)

    def _galerkin(self) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
        """Every swimmer's Galerkin unknowns in one dense operator, coupling included:
        ``A_i c_i + Π_i Σ_j K_ij 𝒫_j c_j`` (Π_i: node velocities → tested coefficients,
        ``Pwᵀ ⊗ I₃``; 𝒫_j: coefficients → node values, ``P ⊗ I₃``), with each swimmer's (Π, 𝒫)
        and the offsets of its block."""
        maps, sizes = [], []
        for m in self.members:
            A, P = m.solver.galerkin_matrix(m.snap)
            Pw = P * m.snap.w[:, None]
            maps.append((A, np.kron(Pw.T, np.eye(3)), np.kron(P, np.eye(3))))
            sizes.append(A.shape[0])
        edges = np.cumsum([0] + sizes)
        system = np.zeros((edges[-1], edges[-1]))
        for i, (A, proj, _) in enumerate(maps):
            rows = slice(edges[i], edges[i + 1])
            system[rows, rows] += A
            for j, (_, _, interp) in enumerate(maps):
                K = self._kernel(i, j)
                if K is not None:
                    system[rows, edges[j]:edges[j + 1]] += proj @ K @ interp
        return system, [(proj, interp) for _, proj, interp in maps], edges

    def solve_direct(self) -> CoupledResult:
        """The same problem as one dense system in every swimmer's Galerkin coefficients and
        twist (for checking :meth:`solve`; its cost grows as the cube of all unknowns)."""
        galerkin, maps, edges = self._galerkin()
        k, n = edges[-1], len(self.members)
        system = np.zeros((k + 6 * n, k + 6 * n))
        system[:k, :k] = galerkin
        rhs = np.zeros(k + 6 * n)
        for i, (m, (proj, interp)) in enumerate(zip(self.members, maps, strict=True)):
            rows, twist = slice(edges[i], edges[i + 1]), slice(k + 6 * i, k + 6 * i + 6)
            V = m.modes.reshape(-1, 6)
            system[rows, twist] = 8.0 * math.pi * proj @ V
            rhs[rows] = -8.0 * math.pi * proj @ m.snap.Xdot.reshape(-1)
            system[twist, rows] = (V * np.repeat(m.snap.w, 3)[:, None]).T @ interp
            rhs[twist] = -m.load
        x = np.linalg.solve(system, rhs)
        solutions = [m.solution((interp @ x[edges[i]:edges[i + 1]]).reshape(-1, 3),
                                x[k + 6 * i:k + 6 * i + 6])
                     for i, (m, (_, interp)) in enumerate(zip(self.members, maps, strict=True))]
        return CoupledResult(solutions, 0, 0.0)

    def resistance(self) -> np.ndarray:
        """The grand resistance (6N × 6N) of the swimmers frozen at their phases: rigid twists
        (body components, each about its own body origin) → force and torque each exerts on the
        fluid, with every coupling and image (dense solve)."""
        galerkin, maps, edges = self._galerkin()
        n = len(self.members)
        rhs = np.zeros((edges[-1], 6 * n))
        for i, (m, (proj, _)) in enumerate(zip(self.members, maps, strict=True)):
            rhs[edges[i]:edges[i + 1], 6 * i:6 * i + 6] = (-8.0 * math.pi * proj
                                                            @ m.modes.reshape(-1, 6))
        coef = np.linalg.solve(galerkin, rhs)
        out = np.zeros((6 * n, 6 * n))
        for i, (m, (_, interp)) in enumerate(zip(self.members, maps, strict=True)):
            V = m.modes.reshape(-1, 6) * np.repeat(m.snap.w, 3)[:, None]
            out[6 * i:6 * i + 6] = -V.T @ interp @ coef[edges[i]:edges[i + 1]]
        return out

    def flow_at(self, points: np.ndarray, result: CoupledResult) -> np.ndarray:
        """The lab flow at lab ``points`` (P, 3) in the fluid: the Stokeslets of every
        swimmer's force density in ``result`` (their force on the fluid, ``-f``) and their wall
        images, ``u = -(1/8π) Σ_j Σ_q w_q G(x, Y_jq) E_j f_jq``."""
        points = np.asarray(points, float).reshape(-1, 3)
        u = np.zeros_like(points)
        for m, sol in zip(self.members, result.solutions, strict=True):
            G = stokeslet(points, m.lab)
            if self.wall is not None:
                G = G + blake_image(points, m.lab, self.wall)
            lab_force = (sol.f @ m.rotation.T) * m.snap.w[:, None]
            u -= np.einsum("abps,sb->pa", G, lab_force) / (8.0 * math.pi)
        return u

    def force_dipole(self, i: int, result: CoupledResult) -> tuple[np.ndarray, np.ndarray]:
        """Swimmer i's centreline centroid ``x₀`` (lab) and the first moment of its force
        density about it, ``D_jk = ∫ F_j (Y - x₀)_k ds`` (F = E f, the fluid's force on the
        filament, lab components)."""
        m = self.members[i]
        w = m.snap.w
        centre = (w @ m.lab) / w.sum()
        F = result.solutions[i].f @ m.rotation.T
        return centre, np.einsum("q,qj,qk->jk", w, F, m.lab - centre)


class _Block(NamedTuple):
    """A coupling kernel as the matrix (3P × 3S) with rows (component, target) and columns
    (component, source), and the far rules of its targets and sources (None: the solver's
    nodes)."""

    matrix: np.ndarray
    rows: FarRule | None
    cols: FarRule | None


def dipole_flow(points: np.ndarray, centre: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """Far flow of a force- and torque-free filament (docs/model.md §9):
    ``u_i = -(1/8π) ∂_k G_ij(x - x₀) D_jk``, with ``∂_k G_ij(r) = (δ_ij r_k - δ_ik r_j -
    δ_jk r_i)/r³ + 3 r_i r_j r_k / r⁵``, decaying as 1/|x - x₀|²."""
    r = np.asarray(points, float).reshape(-1, 3) - centre
    n = np.linalg.norm(r, axis=1)
    eye = np.eye(3)
    dG = ((eye[None, :, :, None] * r[:, None, None, :] - eye[None, :, None, :] * r[:, None, :,
                                                                                   None]
           - eye[None, None, :, :] * r[:, :, None, None]) / n[:, None, None, None] ** 3
          + 3 * np.einsum("pi,pj,pk->pijk", r, r, r) / n[:, None, None, None] ** 5)
    return -np.einsum("pijk,jk->pi", dG, moment) / (8.0 * math.pi)


def _node_major(G: np.ndarray) -> np.ndarray:
    """A component-major kernel (3, 3, P, S) as the matrix (3P × 3S) with rows (p, a) and
    columns (s, b)."""
    P, S = G.shape[2], G.shape[3]
    return G.transpose(2, 0, 3, 1).reshape(3 * P, 3 * S)


def _closest(a: np.ndarray, b: np.ndarray, reach_a: tuple[np.ndarray, float],
             reach_b: tuple[np.ndarray, float], stride: int = 8) -> float:
    """Smallest distance between two chains of points; a lower bound when they are far apart
    (what the gap checks and the far rules need: the exact value only near contact). From
    their bounding spheres (centre, radius) when they are farther apart than their radii;
    else from every ``stride``-th point of each less half the longest arc between them
    (every point lies within it of one of them) unless that is near contact."""
    reach = reach_a[1] + reach_b[1]
    bound = float(np.linalg.norm(reach_a[0] - reach_b[0])) - reach
    if bound > reach:
        return bound
    bound = _least_distance(a[::stride], b[::stride]) - 0.5 * (_longest_chord(a, stride)
                                                               + _longest_chord(b, stride))
    if bound > 0.05 * reach:
        return bound
    return _least_distance(a, b)


def _least_distance(a: np.ndarray, b: np.ndarray) -> float:
    d = a[:, None, :] - b[None, :, :]
    return float(np.sqrt(np.einsum("psa,psa->ps", d, d).min()))


def _longest_chord(points: np.ndarray, stride: int) -> float:
    """The longest span of the chain between two consecutive kept points (its arc along the
    nodes), every ``stride``-th point kept and the last."""
    steps = np.sqrt(((points[1:] - points[:-1]) ** 2).sum(axis=1))
    arcs = np.add.reduceat(steps, np.arange(0, steps.size, stride)) if steps.size else steps
    return float(arcs.max()) if arcs.size else 0.0
