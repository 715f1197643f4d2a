"""Green's functions of Stokes flow for coupled filaments (docs/model.md §9): the free-space
Stokeslet and Blake's image system for a no-slip plane wall.

Both are written for the scaling of the SBT solver, ``8π μ u(x) = G(x, y) F`` with μ = 1: the
velocity at x of a point force F on the fluid at y. The free-space kernel is
``G = I/r + r rᵀ/r³`` (r = x - y). Blake (1971) adds, for a wall through ``point`` with unit
normal ``n`` and the source at height h = (y - point)·n > 0, the images at
``Y = y - 2 h n`` (R = x - Y): in wall coordinates (n = e₃)

    G_ij = (δ_ij/r + r_i r_j/r³) - (δ_ij/R + R_i R_j/R³)
           + 2h D_jk ∂/∂R_k [h R_i/R³ - (δ_i3/R + R_i R_3/R³)],   D = diag(1, 1, -1),

a Stokeslet, a source doublet and a Stokes doublet, so that u = 0 on the wall exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Wall", "stokeslet", "blake_image", "rotated"]


@dataclass(frozen=True)
class Wall:
    """A no-slip plane through ``point`` with unit ``normal`` pointing into the fluid (lab
    frame, model lengths)."""

    point: np.ndarray
    normal: np.ndarray

    def __post_init__(self) -> None:
        point = np.asarray(self.point, float).reshape(3)
        normal = np.asarray(self.normal, float).reshape(3)
        size = float(np.linalg.norm(normal))
        if not (np.all(np.isfinite(point)) and np.isfinite(size) and size > 0):
            raise ValueError(f"wall point {point.tolist()} and normal {normal.tolist()}: "
                             "allowed finite numbers and a non-zero normal")
        object.__setattr__(self, "point", point)
        object.__setattr__(self, "normal", normal / size)

    @property
    def basis(self) -> np.ndarray:
        """Rows (t₁, t₂, n): lab → wall coordinates ``x_w = B (x - point)``."""
        n = self.normal
        helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        t1 = np.cross(n, helper)
        t1 /= np.linalg.norm(t1)
        return np.stack([t1, np.cross(n, t1), n])

    def height(self, x: np.ndarray) -> np.ndarray:
        """Signed distances of points ``x`` (..., 3) from the wall (> 0 in the fluid)."""
        return (np.asarray(x, float) - self.point) @ self.normal


def _rotate(G: np.ndarray, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """``leftᵀ G right`` on the component indices of G (P, 3, S, 3)."""
    P, _, S, _ = G.shape
    G = np.matmul(left.T, G.reshape(P, 3, S * 3)).reshape(P * 3, S, 3)
    return np.matmul(G, right).reshape(P, 3, S, 3)


def rotated(G: np.ndarray, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """A kernel (P, 3, S, 3) in other components: ``leftᵀ G right`` (target components by
    ``left``, source components by ``right``; e.g. lab → body frames)."""
    return _rotate(G, np.asarray(left, float), np.asarray(right, float))


def _outer(r: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``r_a r_b scale`` laid out (P, 3, S, 3) from r (P, S, 3) and scale (P, S)."""
    return r.transpose(0, 2, 1)[:, :, :, None] * (r * scale[..., None])[:, None, :, :]


def _diagonal(G: np.ndarray, value: np.ndarray) -> None:
    """Add ``δ_ab value`` (value (P, S)) to G (P, 3, S, 3) in place."""
    for a in range(3):
        G[:, a, :, a] += value


def stokeslet(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``G(x_i, y_j) = I/r + r rᵀ/r³`` for targets x (P, 3) and sources y (S, 3), shape
    (P, 3, S, 3) (r = 0 pairs must not occur)."""
    r = np.asarray(x, float)[:, None, :] - np.asarray(y, float)[None, :, :]
    inv = 1.0 / np.sqrt(np.einsum("psa,psa->ps", r, r))
    G = _outer(r, inv**3)
    _diagonal(G, inv)
    return G


def blake_image(x: np.ndarray, y: np.ndarray, wall: Wall) -> np.ndarray:
    """The image part of Blake's tensor (the free-space Stokeslet excluded) for targets x
    (P, 3) and sources y (S, 3) in the fluid, shape (P, 3, S, 3), lab components: the flow
    that, added to :func:`stokeslet`, vanishes on ``wall``.

    With g = h - R₃ the derivative in the module docstring is
    ``∂_j φ_i = g (δ_ij/R³ - 3 R_i R_j/R⁵) + (δ_i3 R_j - δ_j3 R_i)/R³``, and D is diagonal, so
    ``G_ij = -(δ_ij/R + R_i R_j/R³) + 2 h D_jj ∂_j φ_i``."""
    B = wall.basis
    xw = (np.asarray(x, float) - wall.point) @ B.T
    yw = (np.asarray(y, float) - wall.point) @ B.T
    h = yw[:, 2][None, :]
    R = xw[:, None, :] - (yw * np.array([1.0, 1.0, -1.0]))[None, :, :]  # (P, S, 3)
    inv = 1.0 / np.sqrt(np.einsum("psa,psa->ps", R, R))
    inv3 = inv**3
    two_h = 2.0 * h
    g = h - R[..., 2]
    # R_i R_j (-1/R³ - 2h D_j 3 g/R⁵): D_j = +1 for j = 1, 2 and -1 for j = 3
    coeff = -inv3 - two_h * 3.0 * g * inv3 * inv**2
    G = _outer(R, coeff)
    G[:, :, :, 2] += 2.0 * _outer(R, two_h * 3.0 * g * inv3 * inv**2)[:, :, :, 2]
    diag = -inv + two_h * g * inv3
    _diagonal(G, diag)
    G[:, 2, :, 2] -= 2.0 * two_h * g * inv3
    # (δ_i3 R_j - δ_j3 R_i)/R³ times 2h D_j
    cross = two_h * inv3
    for j in range(2):
        G[:, 2, :, j] += cross * R[..., j]
        G[:, j, :, 2] += cross * R[..., j]  # -δ_j3 R_i with D_3 = -1
    return _rotate(G, B, B)
