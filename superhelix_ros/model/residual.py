"""The one-solve error estimate of the Legendre modes and the quadrature (docs/model.md §3.7,
"The residual certificate").

A solution at M modes on Q nodes is judged by the residual it leaves in Johnson's equation on a
finer discretisation, without a second assembly or factorisation:

1. the fine discretisation has ``M_f = M + ⌈1.5 πw⌉`` modes (the next one and a half harmonics
   of the minor wave, docs/model.md §3.7) and the panels of 1.5 nodes per fine mode;
2. ``(Λ + K)`` is applied to a Legendre series on the fine nodes as a matrix-vector product
   (:class:`NodeOperator`: the kernel rows of :func:`~.sbt.kernel_rows` built once per
   snapshot and reused, the own panel on its split rules, the local part mode by mode), and
   ``ρ_m = ⟨P_m, 8π v + (Λ + K) f⟩`` for m < M_f;
3. a two-level iteration on the fine space: the tail ``ρ_{m ≥ M}`` is inverted with the
   straight rod's local symbol (normal ``c0 + 2 − L_n``, tangential ``2 (c0 − L_n)``, frozen at
   each node), the coarse block ``ρ_{m < M}`` (which also holds the quadrature's difference)
   with the existing factorisation, in one block Gauss–Seidel sweep: two products and one
   back-substitution (:func:`two_level_sweeps`);
4. the corrected force responses go through the same force- and torque-free closure. After
   three sweeps, the estimate of a result is ``|result − it₃| + |it₂ − it₃|`` (relative, the
   larger of Ũ and η); it is flagged unreliable when the sweeps do not contract
   (``|it₂ − it₃| > |result − it₃| / 2`` above ``tol / 40``), which happens where the fine modes
   reach the definiteness limit (the local tangential symbol changes sign there).

This is a defect correction with a local (RFT-like) coarse-to-fine preconditioner (Stetter
1978 on defect correction; Becker & Rannacher 2001 on estimates from the residual of the
discrete solution); its honesty is measured, not proved: docs/model.md §3.7 and
``benchmarks/certificate_honesty.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .filament import Snapshot, Solution
from .quadrature import legendre_table, log_eigenvalues
from .resolution import MAX_MODES, MAX_NODES, PANEL_ORDER, Resolution, panels_for
from .sbt import _BLOCK_ELEMENTS, _PAIRS, _THREADED_WORK, SbtSolver, kernel_rows, pair_tangents
from .workers import map_in_threads

__all__ = ["SWEEPS", "FINE_BAND", "NodeOperator", "fine_resolution", "Corrected",
           "corrected_solutions"]

#: Block Gauss–Seidel sweeps of the two-level iteration (one was not honest on 3 of 16
#: gaits; three were on all that converge).
SWEEPS = 3
#: The fine space reaches this many πw modes beyond M (1 harmonic was too few: the iteration
#: then did not contract on Tenebrio).
FINE_BAND = 1.5
#: Nodes per fine mode.
FINE_NODES_PER_MODE = 1.5
#: The local tangential symbol is kept at least this fraction of the normal one (it passes
#: through zero at the definiteness limit).
SYMBOL_FLOOR = 0.25
#: The normal symbol c0 + 2 − L_n is kept at least this fraction of c0 + 2 (it passes through
#: zero far beyond the definiteness limit, near n ≈ exp((c0 + 2)/2 − γ)).
NORMAL_FLOOR = 0.05
#: The fine kernel rows are kept for the sweeps' products up to this many elements (2 GB at
#: the node bound otherwise: 256 MB here, about 2300 nodes); beyond it each product builds
#: them again.
MAX_KERNEL_ELEMENTS = 1 << 25


def fine_resolution(res: Resolution, minor_waves: float) -> Resolution | None:
    """The fine discretisation that judges ``res``: ``M + ⌈1.5 πw⌉`` modes, 1.5 nodes per
    mode and at least as many panels per mode as ``res``; None where the bounds of
    :class:`~.resolution.Resolution` would cut it (then it could not judge ``res``)."""
    modes = res.modes + math.ceil(FINE_BAND * math.pi * minor_waves)
    panels = max(panels_for(modes, minor_waves),
                 math.ceil(FINE_NODES_PER_MODE * modes / res.order),
                 math.ceil(res.panels * modes / res.modes))
    if modes > MAX_MODES or panels > MAX_NODES // PANEL_ORDER:
        return None
    return Resolution(modes, panels, res.order, res.time_samples)


class NodeOperator:
    """``(Λ + K)`` applied to Legendre series ``f = Σ_n c_n P_n(2s/L − 1)`` (n < ``modes``) at
    the nodes of ``solver`` at ``snap``, as sbt.py assembles it but without the Galerkin
    matrix: the far kernel rows are built once and every :meth:`apply` is a product with them."""

    def __init__(self, solver: SbtSolver, snap: Snapshot, length: float, modes: int) -> None:
        d = solver.disc
        self.solver, self.snap, self.modes = solver, snap, modes
        self.q, self.p = d.size, d.order
        self.Ln = log_eigenvalues(modes)
        self.P = legendre_table(2.0 * snap.s / length - 1.0, modes)
        tt = pair_tangents(snap)
        rows_per = max(1, _BLOCK_ELEMENTS // (7 * self.q * self.p)) * self.p
        #: the kernel is built once and applied a few times: serial below the size at which
        #: sbt.py assembles on threads
        self._serial = self.q * self.q * modes < _THREADED_WORK
        starts = range(0, self.q, rows_per)
        self._rows = (lambda lo: kernel_rows(snap, tt, lo, min(self.q, lo + rows_per), self.p))
        #: the kernel rows, kept when they fit in MAX_KERNEL_ELEMENTS (else built per product)
        self._blocks = (map_in_threads(self._rows, starts, self._serial)
                        if 7 * self.q * self.q <= MAX_KERNEL_ELEMENTS else None)
        self._starts = starts
        self._own = solver.own_panel_weights(snap, slice(0, self.q))  # (Q, 6, p)

    @staticmethod
    def _add_pairs(H: np.ndarray, out: np.ndarray) -> None:
        """``out[:, a] += Σ_b G_ab f_b`` from the six pair products ``H[pair] = G_pair f``
        (each 3×3 block symmetric: a pair (a, b) acts on f_b in row a and f_a in row b)."""
        for k, (a, b) in enumerate(_PAIRS):
            out[:, a] += H[k][:, b]
            if a != b:
                out[:, b] += H[k][:, a]

    def values(self, coef: np.ndarray) -> np.ndarray:
        """The series of coefficients ``coef`` (n, 3, k) at the nodes, (Q, 3, k)."""
        n, _, k = coef.shape
        return (self.P[:, :n] @ coef.reshape(n, 3 * k)).reshape(-1, 3, k)

    def apply(self, coef: np.ndarray) -> np.ndarray:
        """``(Λ + K)[f]`` at the nodes for ``coef`` (n, 3, k), n ≤ modes: the local part
        ``[(c0 + 2 − L_n) I + (c0 − 2 − L_n) t̂t̂] P_n``, the far rows, the own panel."""
        n, _, k = coef.shape
        q, p = self.q, self.p
        P, Ln, c0 = self.P[:, :n], self.Ln[:n], self.solver.c0
        t = self.snap.tangent
        flat = coef.reshape(n, 3 * k)
        F = (P @ flat).reshape(q, 3, k)
        out = ((P * (c0 + 2.0 - Ln)) @ flat).reshape(q, 3, k)
        Z = ((P * (c0 - 2.0 - Ln)) @ flat).reshape(q, 3, k)
        out += t[:, :, None] * np.einsum("qa,qak->qk", t, Z)[:, None, :]
        wF = (F * self.snap.w[:, None, None]).reshape(q, 3 * k)

        def far(block) -> None:
            rows, kern = block if self._blocks is not None else self._rows(block)
            b = rows.stop - rows.start  # each block writes its own rows of out
            H = (kern.reshape(7 * b, q) @ wF).reshape(7, b, 3, k)
            out[rows] += H[0]
            self._add_pairs(H[1:], out[rows])

        map_in_threads(far, self._blocks if self._blocks is not None else self._starts,
                       self._serial)
        own = F.reshape(-1, p, 3 * k)[self.solver.disc.panel]  # (Q, p, 3k)
        H = np.matmul(self._own, own).transpose(1, 0, 2).reshape(6, q, 3, k)
        self._add_pairs(H, out)
        return out


def _local_inverse(solver: SbtSolver, snap: Snapshot, P: np.ndarray, rcoef: np.ndarray
                   ) -> np.ndarray:
    """At the nodes, the straight rod's local operator inverted on the residual function of
    Legendre coefficients ``rcoef`` (n, 3, k): ``Σ_n r_n P_n / (c0 + 2 − L_n)`` normal to the
    tangent, ``Σ_n r_n P_n / (2 (c0 − L_n))`` along it (that symbol kept at least
    :data:`SYMBOL_FLOOR` of the normal one in size)."""
    n = rcoef.shape[0]
    Ln = log_eigenvalues(n)
    normal = solver.c0 + 2.0 - Ln
    normal = np.maximum(normal, NORMAL_FLOOR * (solver.c0 + 2.0))  # a guard against ~0
    tangential = 2.0 * (solver.c0 - Ln)
    small = np.abs(tangential) < SYMBOL_FLOOR * np.abs(normal)
    tangential = np.where(small, np.where(tangential < 0, -1.0, 1.0) * SYMBOL_FLOOR
                          * np.abs(normal), tangential)
    flat = rcoef.reshape(n, -1)
    gn = ((P[:, :n] / normal) @ flat).reshape(-1, 3, rcoef.shape[2])
    gt = ((P[:, :n] / tangential) @ flat).reshape(-1, 3, rcoef.shape[2])
    t = snap.tangent
    along_n = np.einsum("qak,qa->qk", gn, t)[:, None, :]
    along_t = np.einsum("qak,qa->qk", gt, t)[:, None, :]
    return gn + t[:, :, None] * (along_t - along_n)


@dataclass(frozen=True)
class Corrected:
    """One time sample: the result's solution and the fine closure's solutions after each
    two-level sweep."""

    solution: Solution
    sweeps: tuple[Solution, ...]


def corrected_solutions(coarse: SbtSolver, fine: SbtSolver, t: float, sweeps: int = SWEEPS
                        ) -> Corrected:
    """Solve at ``coarse``'s resolution at time t (one assembly, one LU), then correct its force
    responses on ``fine``'s discretisation by ``sweeps`` two-level sweeps (module docstring),
    each followed by the closure. ResolutionError when the coarse system is ill-conditioned."""
    snap = coarse.snapshot(t)
    lu, P = coarse.factorise(snap)
    force, rcond = coarse.operator_of(lu, P, snap)
    solution = coarse.solve_snapshot(snap, force, rcond)
    M = coarse.resolution.modes
    v = coarse.velocity_fields(snap)
    k = v.shape[2]
    rhs = ((P * snap.w[:, None]).T @ v.reshape(-1, 3 * k)).reshape(3 * M, k)
    coef = np.zeros((fine.resolution.modes, 3, k))
    coef[:M] = (-8.0 * math.pi * lu.solve(3 * M, rhs)).reshape(M, 3, k)
    fsnap = fine.snapshot(t)
    op = NodeOperator(fine, fsnap, fsnap.L, fine.resolution.modes)
    out = []
    for f in two_level_sweeps(op, lu, M, coef, 8.0 * math.pi * fine.velocity_fields(fsnap),
                              sweeps):
        out.append(fine.solve_snapshot(fsnap, lambda _v, f=f: f))
    return Corrected(solution, tuple(out))


def two_level_sweeps(op: NodeOperator, lu, coarse_modes: int, coef: np.ndarray,
                     forcing: np.ndarray, sweeps: int):
    """Block Gauss–Seidel on the fine Galerkin system ``⟨P_m, (Λ + K) f + 8π v⟩ = 0``: per
    sweep the residual, its tail inverted by the local symbol, one more product, the coarse
    block corrected with ``lu`` (the coarse system's factorisation). Yields the force
    responses at the fine nodes after each sweep; ``coef`` (M_f, 3, k) is updated in place."""
    M = coarse_modes
    n, _, k = coef.shape
    P = op.P
    Pw = P * op.snap.w[:, None]
    scale = ((2.0 * np.arange(n) + 1.0) / op.snap.L)[:, None, None]  # ⟨P_m, P_m⟩ = L/(2m+1)

    def project(values: np.ndarray, upto: int) -> np.ndarray:
        return (Pw[:, :upto].T @ values.reshape(-1, 3 * k)).reshape(upto, 3, k)

    for _ in range(sweeps):
        rho = project(forcing + op.apply(coef), n)
        tail = rho * scale
        tail[:M] = 0.0
        step = project(-_local_inverse(op.solver, op.snap, P, tail), n) * scale
        coarse_rhs = rho[:M] + project(op.apply(step), M)
        coef += step
        coef[:M] -= lu.solve(3 * M, coarse_rhs.reshape(3 * M, k)).reshape(M, 3, k)
        yield op.values(coef)
