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

A head (docs/model.md §8) is coupled through its sources (:mod:`.head_sources`, a level
coarser than its own: they are seen from a head radius away at least): point forces inside it,
fitted so that their flow is the head's own outside it. Its load h (force and
torque on the fluid) goes out as the point forces ``C h`` there, images included; the flow it
meets there gives its Faxén terms ``a = Cᵀ u`` (the transpose: by the reciprocal theorem the
exact force and torque of a flow regular inside the head, and reciprocity holds). Beside a
wall the head's own images are not taken through C (that is one reflection) but through its
resistance beside the wall with every reflection (:func:`~.head_sources.wall_resistance`):
``a`` gains ``M_w h`` with ``M_w = (R_h + ΔR_w)⁻¹ - R_h⁻¹``.
"""

from __future__ import annotations

import functools
import math
import weakref
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.sparse.linalg import LinearOperator, gmres

from .errors import SuperhelixError
from .filament import FilamentSolver, HeadBalance, Snapshot, Solution, solution_record
from .head import faxen_rows, head_flow_fields
from .head_sources import MIN_WALL_GAP, sphere_wall_resistance, wall_resistance
from .wall import Wall, blake_image, rotated, stokeslet, wall_green

__all__ = ["Placement", "PhaseResponse", "CoupledResult", "Suspension", "ContactError",
           "FarRule", "MIN_GAP_RADII", "MIN_HEAD_GAP", "dipole_flow"]

#: Closest approach allowed between two filaments, or of a filament to the wall, in filament
#: radii: the point-force (Stokeslet) picture of a neighbour's flow is off by O((a/d)²), a few
#: per cent at this gap. Contact itself is outside the model.
MIN_GAP_RADII = 5.0
#: Nearest a head may come to the wall, in its equatorial radii (a sphere's wall mobility is
#: within 1.1e-3 of the exact one there at the default level; its table's range).
MIN_HEAD_GAP = MIN_WALL_GAP
#: Far interactions on coarse rules (docs/model.md §9.1): each filament's side of a kernel
#: across a gap d is interpolated along its parameter from the fewest Gauss–Legendre nodes
#: that interpolate ``1/|X(s') - p|`` to ``FAR_TOL`` (relative to its variation along the
#: filament) for probe points p at distance d from the centreline; where that takes more than
#: ``FAR_MAX_SHARE`` of the solver's own nodes (near contact), the full rule is used.
FAR_TOL = 1e-4
FAR_MAX_SHARE = 0.6
#: Far rules a phase response keeps (the most recently used node counts; gaps in different
#: bins often share one): what the phase caches count for them.
FAR_RULES_KEPT = 4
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
        if solver.model != "sbt":
            raise SuperhelixError(f"coupled swimmers need the non-local model: model = "
                                  f"{solver.model!r}, allowed 'sbt'")
        self.solver = solver
        self.snap = solver.snapshot(t)
        self.force = solver.force_operator(self.snap)
        self.modes, forces, self.resist, self.rhs, balance = solver.balance(self.snap,
                                                                            self.force)
        self.mode_forces = forces[:, :, :6]
        self.free_force = forces[:, :, 6]
        self._mobility: np.ndarray | None = None
        self.size = 3 * self.snap.X.shape[0]
        #: the head (None without): its elimination, the forces of its unit loads on the
        #: filament, its Faxén rows and its source points (:class:`_HeadResponse`)
        self.head = None if balance is None else _HeadResponse(solver, self.snap, forces,
                                                               balance)
        self._alone: np.ndarray | None = None
        #: node counts of the far rules by gap bin (None: the full rule) ...
        self._far_nodes: dict[int, int | None] = {}
        #: ... and the rules by node count, the most recently used kept
        self._far: OrderedDict[int, FarRule] = OrderedDict()

    def far_rule(self, gap: float) -> FarRule | None:
        """The far rule for sources or targets on this swimmer across ``gap`` (see
        :data:`FAR_TOL`; gaps binned down to powers of 2^(1/4) of its length, each bin's node
        count found once), or None where the full rule is needed."""
        if not gap > 0:
            return None
        k = math.floor(4.0 * math.log2(gap / self.snap.L))
        if k not in self._far_nodes:
            rule = self._far_search(k)
            self._far_nodes[k] = None if rule is None else rule.nodes
            if rule is not None:
                self._far[rule.nodes] = rule
        n = self._far_nodes[k]
        if n is None:
            return None
        rule = self._far.get(n)
        if rule is None:
            rule = self._far[n] = FarRule(self.solver, self.snap, n)
        self._far.move_to_end(n)
        while len(self._far) > FAR_RULES_KEPT:  # the least recently used goes
            self._far.popitem(last=False)
        return rule

    def _far_search(self, k: int) -> FarRule | None:
        """The rule of the fewest nodes of :data:`FAR_LADDER` that passes the probes at the
        gap of bin k (found by bisection: the interpolation error falls with the nodes)."""
        snap = self.snap
        probes = _probes(snap.X, snap.tangent, snap.L * 2.0 ** (k / 4.0))
        exact = 1.0 / np.sqrt(((snap.X[:, None, :] - probes[None]) ** 2).sum(axis=2))
        # against each probe's variation along the filament: a force-free swimmer's far flow
        # is the difference of its Stokeslets, not their size
        scale = FAR_TOL * (exact.max(axis=0) - exact.min(axis=0))
        limit = FAR_MAX_SHARE * snap.X.shape[0]
        ladder = [n for n in FAR_LADDER if n <= limit]

        def passing(n: int) -> FarRule | None:
            rule = FarRule(self.solver, snap, n)
            near = 1.0 / np.sqrt(((rule.X[:, None, :] - probes[None]) ** 2).sum(axis=2))
            return rule if np.all(np.abs(rule.spread @ near - exact).max(axis=0) <= scale) \
                else None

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
    def mobility(self) -> np.ndarray:
        """``R⁻¹`` (the swimmer's 6×6 mobility at this phase; computed when first needed: a
        straight rod's has no axial spin)."""
        if self._mobility is None:
            self._mobility = np.linalg.inv(self.resist)
        return self._mobility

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
        self.head = response.head
        self.size = response.size
        self.lab = self.position + self.snap.X @ rotation.T
        #: the head's centre and points in the lab (None without)
        self.head_lab = (None if self.head is None else
                         (self.position + rotation @ self.head.centre,
                          self.position + self.head.points @ rotation.T))
        #: what a wall adds to the head's mobility, every reflection (set by the suspension
        #: beside a wall)
        self.wall_mobility: np.ndarray | None = None
        centre = self.lab.mean(axis=0)
        #: bounding sphere (centre, radius) of the nodes
        self.reach = (centre, float(np.sqrt(((self.lab - centre) ** 2).sum(axis=1).max())))

    @property
    def unknowns(self) -> int:
        """Force density components, and the head's load."""
        return self.size + (0 if self.head is None else 6)

    @property
    def head_points(self) -> int:
        """Number of the head's source points (0 without a head)."""
        return 0 if self.head is None else self.head.count

    def points(self, rule: FarRule | None) -> np.ndarray:
        """The lab points where this swimmer's flow is felt and emitted: its nodes (or a far
        rule's), then the head's source points."""
        nodes = self.lab if rule is None else self.position + rule.X @ self.rotation.T
        return nodes if self.head is None else np.concatenate([nodes, self.head_lab[1]])

    def respond(self, u: np.ndarray, a: np.ndarray | None, constant: bool
                ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Force density, head load and twist of this swimmer alone in the ambient flow u
        (Q, 3) at its nodes, with the Faxén terms ``a`` (6) of that flow at the head: the linear
        response, plus the free swimming when ``constant``. With a head (docs/model.md §9.1)
        ``h = H ξ + h0 - A (Φ g + a)`` (g = F[-u], A = ``HeadBalance.ambient``), and the
        balance gains ``-coupling·(-A (Φ g + a))``."""
        g = self.force(-u[:, :, None])[:, :, 0]
        rhs = np.einsum("q,qai,qa->i", self.snap.w, self.modes, g)
        head = self.head
        if head is not None:
            extra = -head.balance.ambient @ (np.einsum("iqa,qa->i", head.faxen, g) + a)
            rhs = rhs - head.balance.coupling @ extra
        if constant:
            rhs = rhs + self.rhs
            g = g + self.free_force
        xi = self.response.mobility @ rhs
        f = g + self.mode_forces @ xi
        if head is None:
            return f, None, xi
        h = head.balance.H @ xi + extra + (head.balance.h0 if constant else 0.0)
        return f - head.forces @ h, h, xi

    def solution(self, f: np.ndarray, h: np.ndarray | None, xi: np.ndarray) -> Solution:
        """The body-frame record (power with the velocity relative to the ambient flow left
        out: the centreline's own velocity times the force, and the head's)."""
        return solution_record(self.snap, self.modes, self.resist,
                               None if self.head is None else self.head.balance, xi, f, h)


class _HeadResponse:
    """A head at one phase: its elimination (:class:`~.filament.HeadBalance`), the filament
    forces of its unit loads (Q, 3, 6), its Faxén rows (6, Q, 3), its centre and its source
    points in the body frame and the map ``C`` (3P × 6) of its load (force and torque on the
    fluid) to point forces there (docs/model.md §9.1)."""

    def __init__(self, solver: FilamentSolver, snap: Snapshot, forces: np.ndarray,
                 balance: HeadBalance) -> None:
        self.balance = balance
        self.forces = forces[:, :, 7:13]
        self.centre = np.asarray(solver.head_centre, float)
        self.faxen = faxen_rows(snap.X, snap.w, self.centre, solver.head)
        self.radius = solver.head.polar  # bounding sphere
        self.equatorial = solver.head.radius
        self.sources = solver.head.sources()  # beside a wall, every reflection
        far = solver.head.far_sources()  # towards the others and the images
        self.points = self.centre + far.points
        self.cluster = far.cluster
        self.count = far.count
        self.resistance = solver.head.resistance()

    def wall_mobility(self, centre: np.ndarray, rotation: np.ndarray, wall: Wall
                      ) -> np.ndarray:
        """``M_w = (R_h + ΔR_w)⁻¹ - R_h⁻¹`` (body components, about the head's centre): what
        the wall adds to the head's mobility with every reflection, for its lab centre and
        its body axes ``rotation``."""
        R = self.resistance
        if self.sources.aspect == 1.0:  # a sphere's, from its table in b/h
            change = sphere_wall_resistance(self.sources, float(wall.height(centre)),
                                            wall.normal, rotation)
        else:
            change = wall_resistance(self.sources, centre, rotation, wall)
        change = 0.5 * (change + change.T)  # reciprocal; the fit's asymmetry is its error
        return np.linalg.inv(R + change) - np.linalg.inv(R)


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
        if wall is not None:  # each head's own images, every reflection (see _blocks)
            for m in self.members:
                if m.head is not None:
                    m.wall_mobility = m.head.wall_mobility(m.head_lab[0], m.rotation, wall)
        n = len(self.members)
        #: K_ij kernels (3, 3, P_i, S_j), body components, with the far rules (None: the
        #: solver's nodes) of their targets on i and sources on j; or None
        self.coupling: list[list[_Block | None]] = [[None] * n for _ in range(n)]
        for i in range(n):
            for j in range(i, n):
                self._blocks(i, j)

    @property
    def far_used(self) -> bool:
        """Whether any kernel went through a far rule."""
        return any(b is not None and (b.rows is not None or b.cols is not None)
                   for row in self.coupling for b in row)

    def _check_gaps(self) -> None:
        members = self.members
        #: the smallest distance between a filament (or head) and the wall, or a lower bound
        #: of the smallest between two swimmers when they are far apart (inf alone)
        self.closest = math.inf
        for i, m in enumerate(members):
            radius = m.solver.curve.radius
            if self.wall is not None:
                height = float(self.wall.height(m.lab).min())
                what = f"swimmer {i}"
                if m.head is not None:
                    head = self._head_clearance(m)
                    least = MIN_HEAD_GAP * m.head.equatorial
                    if head < 0:
                        raise ContactError(f"swimmer {i}'s head crosses the wall (its nearest "
                                           f"point {-head:.4g} behind it)")
                    if head < least:
                        raise ContactError(
                            f"swimmer {i}'s head comes within {head:.4g} of the wall: allowed "
                            f">= {MIN_HEAD_GAP:g} of its equatorial radius = {least:.4g} "
                            "(nearer, its sources would need more points than they have)")
                    if head < height:
                        height, what = head, f"swimmer {i}'s head"
                self._gaps[i, i] = 2.0 * height  # to its own image
                self.closest = min(self.closest, height)
                if height < MIN_GAP_RADII * radius:
                    where = (f"comes within {height:.3g} of the wall" if height >= 0 else
                             f"crosses the wall (a point {-height:.3g} behind it)")
                    raise ContactError(
                        f"{what} {where}: allowed >= "
                        f"{MIN_GAP_RADII:g} filament radii = {MIN_GAP_RADII * radius:.3g} "
                        "(contact is outside the model)")
            for j in range(i + 1, len(members)):
                gap = _gap(m, members[j])
                self._gaps[i, j] = gap
                self.closest = min(self.closest, gap)
                least = MIN_GAP_RADII * max(radius, members[j].solver.curve.radius)
                heads = [x.head.equatorial for x in (m, members[j]) if x.head is not None]
                near = MIN_HEAD_GAP * min(heads) if heads else 0.0
                if gap < max(least, near):
                    where = (f"come within {gap:.4g} of each other" if gap > 0 else
                             "touch or overlap")
                    allowed = (f"{MIN_GAP_RADII:g} filament radii = {least:.4g} (contact is "
                               "outside the model)" if least >= near else
                               f"{MIN_HEAD_GAP:g} of a head's equatorial radius = {near:.4g} "
                               "(nearer, its sources would need more points than they have; "
                               "heads count as their bounding spheres)")
                    raise ContactError(f"swimmers {i} and {j} {where}: allowed >= {allowed}")

    def _head_clearance(self, m: _Member) -> float:
        """The distance from the wall of the nearest point of m's head (a spheroid of
        semi-axes b, b, c about its lab axis d): its centre's height less its support
        ``√(b² + (c² - b²)(n·d)²)`` along the wall's normal n."""
        head = m.head
        tilt = float(self.wall.normal @ m.rotation[:, 2])
        reach = math.sqrt(head.equatorial**2 + (head.radius**2 - head.equatorial**2) * tilt**2)
        return float(self.wall.height(m.head_lab[0])) - reach

    def _blocks(self, i: int, j: int) -> None:
        """The kernels of ``K_ij`` and ``K_ji`` (i <= j) between the points of each
        (:meth:`_Member.points`) in the body frames (the source weights are applied with the
        forces), from one evaluation: Stokes flow is reciprocal, ``G(x, y) = G(y, x)ᵀ``, so
        ``K_ji`` is a transposed view. With ``far_field``, each filament on its
        :class:`FarRule` across the pair's gap where it has one. Nothing when i = j without a
        wall."""
        if i == j and self.wall is None:
            return
        a, b = self.members[i], self.members[j]
        rows = cols = None
        if self.far_field:
            gap = self._gaps[i, j]
            rows, cols = a.response.far_rule(gap), b.response.far_rule(gap)
        x, y = a.points(rows), b.points(cols)
        if self.wall is not None:
            G = wall_green(x, y, self.wall, i != j, a.rotation, b.rotation)
            if i == j and a.head is not None:
                # the head's own images go through its wall mobility (every reflection)
                G[:, :, -a.head_points:, -a.head_points:] = 0.0
        else:
            G = rotated(stokeslet(x, y), a.rotation, b.rotation)
        P, S = G.shape[2], G.shape[3]
        matrix = G.transpose(0, 2, 1, 3).reshape(3 * P, 3 * S)
        self.coupling[i][j] = _Block(matrix, rows, cols)
        if i != j:
            self.coupling[j][i] = _Block(matrix.T, cols, rows)

    def flows(self, forces: Sequence[tuple[np.ndarray, np.ndarray | None]]
              ) -> list[tuple[np.ndarray, np.ndarray | None]]:
        """The ambient flow of every swimmer, ``(u_i, a_i)``: ``u_i`` (Q_i, 3; body i
        components) at its nodes and the Faxén terms ``a_i = Cᵀ u`` (6) at its head's points
        (None without a head), of the force densities and head loads ``forces`` ((f_j, h_j);
        fluid on filament, body j components) of the other swimmers and the wall images:
        ``u_i = -(1/8π) Σ_j K_ij f_j`` (through the far rules where they are used)."""
        loads: dict[tuple[int, int], np.ndarray] = {}  # by source and its rule
        out = []
        for i, m in enumerate(self.members):
            sums: dict[int, tuple[FarRule | None, np.ndarray]] = {}  # by target rule
            for j, (f, h) in enumerate(forces):
                block = self.coupling[i][j]
                if block is None:
                    continue
                matrix, rows, cols = block
                key = (j, id(cols))
                load = loads.get(key)
                if load is None:
                    source = self.members[j]
                    load = (source.snap.w[:, None] * f if cols is None else cols.gather(f))
                    if h is not None:  # the head's point forces on the fluid, C h
                        load = np.concatenate([load, -(source.head.cluster @ h).reshape(-1, 3)])
                    load = loads[key] = load.T.reshape(-1)
                v = matrix @ load
                if id(rows) in sums:
                    v = v + sums[id(rows)][1]
                sums[id(rows)] = (rows, v)
            u = np.zeros((m.size // 3, 3))
            count = m.head_points
            at_head = np.zeros((count, 3))
            for rows, v in sums.values():
                v = v.reshape(3, -1).T
                if count:
                    at_head += v[-count:]
                    v = v[:-count]
                u += v if rows is None else rows.spread @ v
            scale = -1.0 / (8.0 * math.pi)
            a = None
            if m.head is not None:
                a = m.head.cluster.T @ at_head.reshape(-1) * scale
                if m.wall_mobility is not None:  # its own images, every reflection
                    a = a + m.wall_mobility @ forces[i][1]
            out.append((u * scale, a))
        return out

    def _kernel(self, i: int, j: int) -> np.ndarray | None:
        """``K_ij`` as the node-major matrix from node-major loads of j (its node force
        densities, weights not yet applied, then its head's point loads ``-C h``) to node-major
        flows of i (at its nodes, then its head's points), or None."""
        block = self.coupling[i][j]
        if block is None:
            return None
        matrix, rows, cols = block
        P, S = matrix.shape[0] // 3, matrix.shape[1] // 3
        G = matrix.reshape(3, P, 3, S).transpose(0, 2, 1, 3)
        source, target = self.members[j], self.members[i]
        weights = np.ones(S)
        if cols is None:
            weights[:source.size // 3] = source.snap.w
        K = _node_major(G * weights)
        eye = np.eye(3)
        if rows is not None:
            K = _with_head(np.kron(rows.spread, eye), target.head_points) @ K
        if cols is not None:
            gather = np.kron(cols.spread.T * cols.weights, eye)
            K = K @ _with_head(gather, source.head_points)
        return K

    def _split(self, vector: np.ndarray) -> list[tuple[np.ndarray, np.ndarray | None]]:
        edges = np.cumsum([0] + [m.unknowns for m in self.members])
        out = []
        for m, lo, hi in zip(self.members, edges[:-1], edges[1:], strict=True):
            part = vector[lo:hi]
            out.append((part[:m.size].reshape(-1, 3),
                        None if m.head is None else part[m.size:]))
        return out

    @staticmethod
    def _join(parts: Sequence[tuple[np.ndarray, np.ndarray | None, np.ndarray]]) -> np.ndarray:
        return np.concatenate([np.concatenate([f.reshape(-1), [] if h is None else h])
                               for f, h, _ in parts])

    def solve(self, tol: float = 1e-10, max_iterations: int = 200) -> CoupledResult:
        """The coupled swimming by GMRES on the force densities and head loads (see the
        module docstring); SuperhelixError when it does not reach ``tol`` (relative
        residual) in ``max_iterations``."""
        base = [m.respond(np.zeros((m.size // 3, 3)), None if m.head is None else np.zeros(6),
                          True) for m in self.members]
        f0 = self._join(base)
        if len(self.members) == 1 and self.wall is None:
            f, h, xi = base[0]
            return CoupledResult([self.members[0].solution(f, h, xi)], 0, 0.0)

        def apply(vector: np.ndarray) -> np.ndarray:
            flows = self.flows(self._split(vector))
            return vector - self._join([m.respond(u, a, False)
                                        for m, (u, a) in zip(self.members, flows, strict=True)])

        count = [0]

        def note(_residual) -> None:
            count[0] += 1

        n = f0.size
        x, info = gmres(LinearOperator((n, n), matvec=apply), f0, rtol=tol, atol=0.0,
                        restart=min(n, 60), maxiter=max_iterations, callback=note,
                        callback_type="pr_norm")
        # the response to the final flows gives both the true residual and, added to the
        # free response (linearity), the solution
        flows = self.flows(self._split(x))
        linear = [m.respond(u, a, False) for m, (u, a) in zip(self.members, flows, strict=True)]
        residual = float(np.linalg.norm(x - self._join(linear) - f0)
                         / max(np.linalg.norm(f0), 1e-300))
        if info != 0 or not residual <= 10 * tol:
            raise SuperhelixError(f"the coupled solve did not converge: relative residual "
                                  f"{residual:.1e} after {count[0]} iterations, allowed <= "
                                  f"{tol:g} (swimmers too close for the iteration)")
        solutions = []
        for m, (f, h, xi), (f1, h1, xi1) in zip(self.members, base, linear, strict=True):
            solutions.append(m.solution(f + f1, None if h is None else h + h1, xi + xi1))
        return CoupledResult(solutions, count[0], residual)

    def _system(self) -> tuple[np.ndarray, np.ndarray, list[int], int, list[np.ndarray]]:
        """Every swimmer's Galerkin coefficients, head load and twist in one dense system
        ``S x = b`` (docs/model.md §9.1): per swimmer the Galerkin rows
        ``A c + 8π Π (V ξ - U_h h) + Π Σ_j K_ij L_j x_j = -8π Π Ẋ`` (Π: node velocities →
        tested coefficients; L_j: its unknowns → node-major loads), the head's Faxén rows
        ``h + R_h (Φ 𝒫 c - T ξ + Cᵀ u_head) = R_h s`` and the balance rows
        ``(V w)ᵀ 𝒫 c - Tᵀ h = -E``. Also the offsets of each swimmer's (c, h) block and of the
        twists, and each swimmer's Legendre table at its nodes."""
        blocks = []
        for m in self.members:
            A, P = m.solver.galerkin_matrix(m.snap)
            Pw = P * m.snap.w[:, None]
            proj = np.kron(Pw.T, np.eye(3))  # (3M, 3Q)
            interp = np.kron(P, np.eye(3))  # (3Q, 3M)
            k = A.shape[0]
            # unknowns (c, h) → node-major loads (3Q + 3P)
            load = np.zeros((m.size + 3 * m.head_points, k + (0 if m.head is None else 6)))
            load[:m.size, :k] = interp
            if m.head is not None:
                load[m.size:, k:] = -m.head.cluster
            blocks.append((A, proj, interp, load, k, P))
        edges = np.cumsum([0] + [b[4] + (0 if m.head is None else 6)
                                 for b, m in zip(blocks, self.members, strict=True)])
        total = int(edges[-1])
        n = len(self.members)
        system = np.zeros((total + 6 * n, total + 6 * n))
        rhs = np.zeros(total + 6 * n)
        for i, (m, (A, proj, interp, _, k, _)) in enumerate(zip(self.members, blocks,
                                                                strict=True)):
            lo = int(edges[i])
            rows, twist = slice(lo, lo + k), slice(total + 6 * i, total + 6 * i + 6)
            V = m.modes.reshape(-1, 6)
            system[rows, rows] += A
            system[rows, twist] = 8.0 * math.pi * proj @ V
            rhs[rows] = -8.0 * math.pi * proj @ m.snap.Xdot.reshape(-1)
            system[twist, rows] = (V * np.repeat(m.snap.w, 3)[:, None]).T @ interp
            rhs[twist] = -m.load
            head = m.head
            if head is not None:
                hrows = slice(lo + k, lo + k + 6)
                Rh = m.solver.head.resistance()  # also for the coupling rows below
                flows = head_flow_fields(m.snap.X, head.centre, m.solver.head)
                system[rows, hrows] = -8.0 * math.pi * proj @ flows.reshape(-1, 6)
                system[hrows, hrows] += np.eye(6)
                system[hrows, rows] = Rh @ head.faxen.reshape(6, -1) @ interp
                system[hrows, twist] = -Rh @ head.balance.T
                rhs[hrows] = Rh @ head.balance.spin
                system[twist, hrows] = -head.balance.T.T
                if m.wall_mobility is not None:  # a gains M_w h: its images, every reflection
                    system[hrows, hrows] += Rh @ m.wall_mobility
            for j, (_, _, _, load, _, _) in enumerate(blocks):
                K = self._kernel(i, j)
                if K is None:
                    continue
                cols = slice(int(edges[j]), int(edges[j + 1]))
                KL = K @ load
                system[rows, cols] += proj @ KL[:m.size]
                if head is not None:  # a = Cᵀ u_head, u = -(1/8π) K L x
                    system[hrows, cols] -= Rh @ head.cluster.T @ KL[m.size:] / (8.0 * math.pi)
        tables = [b[5] for b in blocks]
        return system, rhs, [int(e) for e in edges], total, tables

    def _unpack(self, x: np.ndarray, edges: list[int], total: int, tables: list[np.ndarray]
                ) -> list[tuple[np.ndarray, np.ndarray | None, np.ndarray]]:
        """Per swimmer (f on its nodes, h, ξ) from the dense system's solution."""
        out = []
        for i, (m, P) in enumerate(zip(self.members, tables, strict=True)):
            k = 3 * P.shape[1]
            f = P @ x[edges[i]:edges[i] + k].reshape(-1, 3)
            h = None if m.head is None else x[edges[i] + k:edges[i] + k + 6]
            out.append((f, h, x[total + 6 * i:total + 6 * i + 6]))
        return out

    def solve_direct(self) -> CoupledResult:
        """The same problem as one dense system in every swimmer's Galerkin coefficients,
        head load and twist (for checking :meth:`solve`; its cost grows as the cube of all
        unknowns)."""
        system, rhs, edges, total, tables = self._system()
        x = np.linalg.solve(system, rhs)
        parts = self._unpack(x, edges, total, tables)
        return CoupledResult([m.solution(*part) for m, part in
                              zip(self.members, parts, strict=True)], 0, 0.0)

    def resistance(self) -> np.ndarray:
        """The grand resistance (6N × 6N) of the swimmers frozen at their phases: rigid twists
        (body components, each about its own body origin) → force and torque each exerts on the
        fluid (filament and head), with every coupling and image (dense solve)."""
        system, _, _, total, _ = self._system()
        inner = system[:total, :total]
        coef = np.linalg.solve(inner, -system[:total, total:])  # per unit twist
        # force and torque on the fluid: minus the balance rows' left-hand side
        return -system[total:, :total] @ coef

    def flow_at(self, points: np.ndarray, result: CoupledResult) -> np.ndarray:
        """The lab flow at lab ``points`` (P, 3) in the fluid: the Stokeslets of every
        swimmer's force density in ``result`` (their force on the fluid, ``-f``), its head's
        point forces and their wall images,
        ``u = -(1/8π) Σ_j Σ_q w_q G(x, Y_jq) E_j f_jq`` (the head's points with ``-C h``)."""
        points = np.asarray(points, float).reshape(-1, 3)
        u = np.zeros_like(points)
        for m, sol in zip(self.members, result.solutions, strict=True):
            sources = m.points(None)
            load = sol.f * m.snap.w[:, None]
            if m.head is not None:
                load = np.concatenate([load, -(m.head.cluster @ sol.head_load).reshape(-1, 3)])
            G = stokeslet(points, sources)
            if self.wall is not None:
                G = G + blake_image(points, sources, self.wall)
            u -= np.einsum("abps,sb->pa", G, load @ m.rotation.T) / (8.0 * math.pi)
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


def _with_head(matrix: np.ndarray, points: int) -> np.ndarray:
    """A node map extended by the identity on a head's ``points`` source points."""
    if not points:
        return matrix
    n = 3 * points
    out = np.zeros((matrix.shape[0] + n, matrix.shape[1] + n))
    out[:matrix.shape[0], :matrix.shape[1]] = matrix
    out[matrix.shape[0]:, matrix.shape[1]:] = np.eye(n)
    return out


def _gap(a: _Member, b: _Member) -> float:
    """The smallest gap between two swimmers, filaments and heads (a head as its bounding
    sphere); a lower bound when they are far apart (see :func:`_closest`)."""
    gap = _closest(a.lab, b.lab, a.reach, b.reach)
    for x, y in ((a, b), (b, a)):
        if x.head is not None:
            centre = x.head_lab[0]
            gap = min(gap, float(np.sqrt(((y.lab - centre) ** 2).sum(axis=1)).min())
                      - x.head.radius)
    if a.head is not None and b.head is not None:
        gap = min(gap, float(np.linalg.norm(a.head_lab[0] - b.head_lab[0])) - a.head.radius
                  - b.head.radius)
    return gap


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
