"""Green's functions of Stokes flow for coupled filaments (docs/model.md §9): the free-space
Stokeslet and Blake's image system for a no-slip plane wall.

Both are written for the scaling of the SBT solver, ``8π μ u(x) = G(x, y) F`` with μ = 1: the
velocity at x of a point force F on the fluid at y; kernels are component-major, (3, 3, P, S).
The free-space kernel is ``G = I/r + r rᵀ/r³`` (r = x - y). Blake (1971) adds, for a wall
through ``point`` with unit normal ``n`` and the source at height h = (y - point)·n > 0, the
images at ``Y = y - 2 h n`` (R = x - Y): in wall coordinates (n = e₃)

    G_ij = (δ_ij/r + r_i r_j/r³) - (δ_ij/R + R_i R_j/R³)
           + 2h D_jk ∂/∂R_k [h R_i/R³ - (δ_i3/R + R_i R_3/R³)],   D = diag(1, 1, -1),

a Stokeslet, a source doublet and a Stokes doublet, so that u = 0 on the wall exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Wall", "stokeslet", "blake_image", "wall_green", "rotated"]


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
    """``leftᵀ G right`` on the component axes of G (3, 3, ...): one 9 × 9 product,
    ``G'_ab = Σ_cd left_ca right_db G_cd``."""
    return (np.kron(left.T, right.T) @ G.reshape(9, -1)).reshape(G.shape)


def rotated(G: np.ndarray, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """A kernel (3, 3, ...) in other components: ``leftᵀ G right`` (target components by
    ``left``, source components by ``right``; e.g. lab → body frames)."""
    return _rotate(G, np.asarray(left, float), np.asarray(right, float))


def _separations(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``x_p - y_s`` as (3, ..., P, S) of targets (..., P, 3) and sources (..., S, 3)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    return np.moveaxis(x, -1, 0)[..., :, None] - np.moveaxis(y, -1, 0)[..., None, :]


def stokeslet(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``G(x_p, y_s) = I/r + r rᵀ/r³`` for targets x (..., P, 3) and sources y (..., S, 3)
    (leading axes: batches of pairs of point sets), component-major: shape (3, 3, ..., P, S)
    (r = 0 pairs must not occur)."""
    r = _separations(x, y)
    inv = 1.0 / np.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2)
    scaled = r * inv**3
    G = np.empty((3, 3) + inv.shape)
    for a in range(3):
        for b in range(a, 3):
            np.multiply(r[a], scaled[b], out=G[a, b])
            if a == b:
                G[a, a] += inv
            else:
                G[b, a] = G[a, b]
    return G


def blake_image(x: np.ndarray, y: np.ndarray, wall: Wall) -> np.ndarray:
    """The image part of Blake's tensor (the free-space Stokeslet excluded) for targets x
    (..., P, 3) and sources y (..., S, 3) in the fluid, shape (3, 3, ..., P, S) like
    :func:`stokeslet`, lab components: the flow that, added to the Stokeslet, vanishes on
    ``wall``."""
    return wall_green(x, y, wall, False, np.eye(3), np.eye(3))


def wall_green(x: np.ndarray, y: np.ndarray, wall: Wall, free: bool, left: np.ndarray,
               right: np.ndarray) -> np.ndarray:
    """The kernel beside ``wall`` (its image system, plus the Stokeslet when ``free``) in
    target components ``left``ᵀ and source components ``right`` (frames given by their lab
    axes, e.g. two bodies' rotations): computed in wall coordinates and turned once."""
    B = wall.basis
    xw = (np.asarray(x, float) - wall.point) @ B.T
    yw = (np.asarray(y, float) - wall.point) @ B.T
    G = _image(xw, yw)
    if free:
        G += stokeslet(xw, yw)
    return _rotate(G, B @ np.asarray(left, float), B @ np.asarray(right, float))


def _image(xw: np.ndarray, yw: np.ndarray) -> np.ndarray:
    """The image system in wall coordinates (the wall z = 0, the fluid z > 0).

    With g = h - R₃ the derivative in the module docstring is
    ``∂_j φ_i = g (δ_ij/R³ - 3 R_i R_j/R⁵) + (δ_i3 R_j - δ_j3 R_i)/R³``, and D is diagonal, so
    ``G_ij = R_i R_j c_j + δ_ij d_j + 2h/R³ (δ_i3 R_j (j ≠ 3) + δ_j3 R_i (i ≠ 3))`` with
    ``c_j = -1/R³ ∓ 6 h g/R⁵`` and ``d_j = -1/R ± 2 h g/R³`` (upper signs for j = 1, 2, lower
    for j = 3)."""
    h = yw[..., 2][..., None, :]
    R = _separations(xw, yw * np.array([1.0, 1.0, -1.0]))  # from the image points
    inv = 1.0 / np.sqrt(R[0] ** 2 + R[1] ** 2 + R[2] ** 2)
    inv3 = inv**3
    hg = 2.0 * h * (h - R[2]) * inv3  # 2 h g / R³
    doublet = 3.0 * hg * inv**2  # 6 h g / R⁵
    across = 2.0 * h * inv3
    along = -inv3 - doublet
    Rc = (R[0] * along, R[1] * along, R[2] * (doublet - inv3))
    G = np.empty((3, 3) + inv.shape)
    for a in range(3):
        for b in range(3):
            np.multiply(R[a], Rc[b], out=G[a, b])
    G[0, 0] += hg - inv
    G[1, 1] += hg - inv
    G[2, 2] -= hg + inv
    for j in range(2):
        term = across * R[j]
        G[2, j] += term
        G[j, 2] += term
    return G
