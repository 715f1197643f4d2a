"""The head as Stokeslets inside it, fitted to no-slip on its surface (docs/model.md §8.1, §9.1).

A method of fundamental solutions: point forces ``q_k`` at points ``y_k`` inside the head make
the flow ``u(x) = (1/8π) Σ_k G(x - y_k) q_k`` (G = I/r + r rᵀ/r³, μ = 1), which is a Stokes
flow everywhere outside. The q are the least-squares fit of ``u = U + Ω × x`` on points of the
surface (more points than sources), for each of the six rigid motions; the flow outside is then
the head's own to the fit's surface slip, which :func:`surface_slip` measures.

Points follow the surface's curvature: rings of latitude on the spheroid (polar semi-axis
``aspect × b`` on z, equatorial b, centred at 0), spaced ``β δ`` along the meridian and around
each ring, with the sources a depth ``δ = SOURCE_DEPTH / κ`` below them (κ the larger principal
curvature there: 1/b on a sphere, aspect/b at a spheroid's tip). ``level`` picks β from
:data:`SPACINGS`: each level about doubles the points and cuts the slip by 5–50×. The points
grow with the aspect ratio; beyond :data:`MAX_POINTS` the spacing is widened to fit.

The same sources carry the head's load into the wall's image system (Blake's images of each
point force are exact), so the head's resistance beside a wall, every reflection included,
is one more fit (:func:`wall_resistance`). A sphere's depends only on its height: it is
tabulated once in b/h (:func:`sphere_wall_resistance`, within 1e-5 of the fit at level 1).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .wall import Wall, stokeslet, wall_green

__all__ = ["HeadSources", "head_sources", "wall_resistance", "sphere_wall_resistance",
           "surface_slip", "SPACINGS",
           "SOURCE_DEPTH", "DEFAULT_LEVEL", "rigid_velocities"]

#: Nearest a head's surface may come to a wall, in its equatorial radii (a sphere's table's
#: range; the coupling refuses nearer heads).
MIN_WALL_GAP = 0.5
#: Ring spacing over depth, by level (0 coarsest).
SPACINGS = (1.0, 0.7, 0.5, 0.35)
#: Source depth times the larger principal curvature.
SOURCE_DEPTH = 0.5
#: The level used unless one is asked for.
DEFAULT_LEVEL = 1
#: Most source points of a head (a slender head gets a coarser spacing than its level's:
#: the fit's matrix is then about 60 MB and the process peaks near 0.4 GB while fitting; its
#: slip is what :func:`surface_slip` says).
MAX_POINTS = 600


@dataclass(frozen=True)
class HeadSources:
    """A head's sources: ``points`` (P, 3) about its centre (body axes), ``cluster`` (3P × 6,
    point-major) the point forces per unit load h (force and torque the head exerts on the
    fluid about its centre), ``surface`` (M, 3) the fitted surface points, ``resistance`` the
    fit's own 6×6 resistance (the exact one to the fit's accuracy)."""

    points: np.ndarray
    cluster: np.ndarray
    surface: np.ndarray
    resistance: np.ndarray
    radius: float
    aspect: float
    spacing: float
    level: int

    @functools.cached_property
    def inverse(self) -> np.ndarray:
        """The fit's pseudo-inverse (3P × 3M): surface velocities → strengths (computed when
        a wall first needs it)."""
        Q, R = scipy.linalg.qr(_matrix(self.surface, self.points), mode="economic",
                               overwrite_a=True, check_finite=False)
        return scipy.linalg.solve_triangular(R, Q.T, check_finite=False)

    @functools.cached_property
    def slip(self) -> float:
        """:func:`surface_slip` of this fit (computed once)."""
        return surface_slip(self)

    @property
    def capped(self) -> bool:
        """Whether :data:`MAX_POINTS` widened the spacing beyond its level's (the level below
        may then be no coarser)."""
        return self.spacing > SPACINGS[self.level]

    @property
    def count(self) -> int:
        """Number of source points P."""
        return int(self.points.shape[0])

    def flow(self, x: np.ndarray) -> np.ndarray:
        """The flow at points ``x`` (Q, 3; about the centre, outside the head) per unit load,
        shape (Q, 3, 6): ``(1/8π) Σ_k G(x - y_k) C_k``."""
        return (_matrix(x, self.points) @ self.cluster).reshape(-1, 3, 6)


def rigid_velocities(x: np.ndarray) -> np.ndarray:
    """``U + Ω × x`` at points x (Q, 3) for the six unit motions (U, Ω), shape (3Q, 6),
    point-major rows."""
    V = np.zeros((x.shape[0], 3, 6))
    V[:, :, :3] = np.eye(3)
    V[:, :, 3:] = np.cross(np.eye(3)[None, :, :], x[:, None, :]).transpose(0, 2, 1)
    return V.reshape(-1, 6)


def _matrix(x: np.ndarray, y: np.ndarray, kernel: np.ndarray | None = None) -> np.ndarray:
    """``(1/8π) G(x_p, y_s)`` as the point-major matrix (3P × 3S)."""
    G = stokeslet(x, y) if kernel is None else kernel
    return G.transpose(2, 0, 3, 1).reshape(3 * x.shape[0], 3 * y.shape[0]) / (8.0 * math.pi)


def _rings(b: float, aspect: float, spacing: float, shift: float
           ) -> tuple[np.ndarray, np.ndarray]:
    """Surface points and the source points below them (see the module docstring); ``shift``
    turns every ring by that fraction of its spacing (for the second, denser set of surface
    points)."""
    c = aspect * b
    eta = np.linspace(0.0, math.pi, 4001)

    def shape(e):
        D = np.sqrt((b * np.cos(e)) ** 2 + (c * np.sin(e)) ** 2)  # |dx/dη| on the meridian
        kappa = np.maximum(b * c / D**3, c / (b * D))  # meridional, azimuthal curvature
        return D, SOURCE_DEPTH / kappa

    D, depth = shape(eta)
    density = D / (spacing * depth)
    count = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1])
                                             * np.diff(eta))])
    n = max(2, round(count[-1]))
    rings = np.interp((np.arange(n) + 0.5) / n * count[-1], count, eta)
    surface, sources = [], []
    for i, e in enumerate(rings):
        Di, d = shape(e)
        r, z = b * math.sin(e), c * math.cos(e)
        m = max(3, math.ceil(2.0 * math.pi * r / (spacing * d)))
        phi = 2.0 * math.pi * (np.arange(m) + 0.5 * (i % 2) + shift) / m
        nr, nz = c * math.sin(e) / Di, b * math.cos(e) / Di  # outward normal (r, z)
        ring = np.stack([r * np.cos(phi), r * np.sin(phi), np.full(m, z)], axis=1)
        normal = np.stack([nr * np.cos(phi), nr * np.sin(phi), np.full(m, nz)], axis=1)
        surface.append(ring)
        sources.append(ring - d * normal)
    return np.concatenate(surface), np.concatenate(sources)


def _loads(q: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Force and torque on the fluid about the centre (6 × k) of strengths q (3P × k)."""
    qq = q.reshape(-1, 3, q.shape[1])
    force = qq.sum(axis=0)
    torque = np.cross(points[:, :, None], qq, axis=1).sum(axis=0)
    return np.vstack([force, torque])


@functools.lru_cache(maxsize=16)
def head_sources(radius: float, aspect: float, level: int = DEFAULT_LEVEL) -> HeadSources:
    """The fitted sources of a head of equatorial radius ``radius`` and ``aspect`` at
    ``level`` (0 … len(SPACINGS) - 1), cached."""
    if not 0 <= level < len(SPACINGS):
        raise ValueError(f"head level = {level} is out of range: allowed 0 <= level <= "
                         f"{len(SPACINGS) - 1}")
    spacing = SPACINGS[level]
    surface, points = _rings(radius, aspect, spacing, 0.0)
    while points.shape[0] > MAX_POINTS:  # a slender head: coarser, within the memory bound
        spacing *= math.sqrt(points.shape[0] / MAX_POINTS) * 1.02
        surface, points = _rings(radius, aspect, spacing, 0.0)
    extra, _ = _rings(radius, aspect, spacing / 1.5, 0.25)
    surface = np.concatenate([surface, extra])
    q = scipy.linalg.lstsq(_matrix(surface, points), rigid_velocities(surface),
                           lapack_driver="gelsy", check_finite=False)[0]
    R = _loads(q, points)
    return HeadSources(points, q @ np.linalg.inv(R), surface, R, float(radius), float(aspect),
                       spacing, level)


def wall_resistance(sources: HeadSources, centre: np.ndarray, rotation: np.ndarray,
                    wall: Wall) -> np.ndarray:
    """What ``wall`` adds to the head's 6×6 resistance about its centre, in its body axes,
    every reflection between head and wall included: with the sources at the lab points
    ``centre + E y_k`` (E = ``rotation``) and B the flow of their images on the surface, the
    strengths solve ``q = q₀ - A⁺ B q`` (A⁺ the free fit's inverse, q₀ its strengths for the
    rigid motions; the method of reflections is this equation's Neumann series, summed here
    by one dense solve). Returned is the loads of ``q - q₀``: the fit's own error in the free
    resistance cancels, so the exact free resistance plus this is the head's beside the
    wall."""
    E = np.asarray(rotation, float)
    centre = np.asarray(centre, float).reshape(3)
    x = centre + sources.surface @ E.T
    y = centre + sources.points @ E.T
    # the images' flow in body components (the fit's own frame), read back by the fit
    image = sources.inverse @ _matrix(x, y, wall_green(x, y, wall, False, E, E))
    q0 = sources.inverse @ rigid_velocities(sources.surface)
    dq = np.linalg.solve(np.eye(image.shape[0]) + image, -image @ q0)
    return _loads(dq, sources.points)


#: Chebyshev degree of a sphere's wall resistance in b/h (:func:`sphere_wall_resistance`).
SPHERE_TABLE_DEGREE = 40


@functools.lru_cache(maxsize=16)
def _sphere_table(radius: float, level: int) -> np.ndarray:
    """Chebyshev coefficients (degree + 1, 36) in ``u = b/h`` on [0, 1/(1 + MIN_WALL_GAP)] of
    what a wall with normal +x adds to a sphere's resistance, its centre at height h (lab
    axes; 0 at u = 0): :func:`wall_resistance` at the Chebyshev points, once per sphere."""
    fit = head_sources(radius, 1.0, level)
    top = 1.0 / (1.0 + MIN_WALL_GAP)
    k = np.arange(SPHERE_TABLE_DEGREE + 1)
    u = 0.5 * top * (1.0 - np.cos(math.pi * (k + 0.5) / (SPHERE_TABLE_DEGREE + 1)))
    wall = Wall(np.zeros(3), np.array([1.0, 0.0, 0.0]))
    values = np.array([wall_resistance(fit, np.array([radius / x, 0.0, 0.0]), np.eye(3),
                                       wall).reshape(-1) for x in u])
    return np.polynomial.chebyshev.chebfit(2.0 * u / top - 1.0, values, SPHERE_TABLE_DEGREE)


def sphere_wall_resistance(sources: HeadSources, height: float, normal: np.ndarray,
                           rotation: np.ndarray) -> np.ndarray:
    """:func:`wall_resistance` of a sphere (aspect 1) from its table in b/h: a sphere's
    depends only on its height, and turns with the wall's normal n and its body axes E as
    ``Tᵀ ΔR T`` (blockwise) with ``T = W E``, W the rows (n, t₁, t₂) of a right-handed frame."""
    if sources.aspect != 1.0:
        raise ValueError("the table is a sphere's")
    top = 1.0 / (1.0 + MIN_WALL_GAP)
    u = sources.radius / float(height)
    if top < u <= top * (1.0 + 1e-9):  # at the limit, to round-off
        u = top
    if not 0.0 < u <= top:
        raise ValueError(f"height {height:g} outside the table (b/h <= {top:g})")
    table = _sphere_table(sources.radius, sources.level)
    R = np.polynomial.chebyshev.chebval(2.0 * u / top - 1.0, table).reshape(6, 6)
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    helper = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
    t1 = np.cross(helper, n)
    t1 /= np.linalg.norm(t1)
    W = np.stack([n, t1, np.cross(n, t1)])
    turn = np.kron(np.eye(2), W @ np.asarray(rotation, float))
    return turn.T @ R @ turn


def surface_slip(sources: HeadSources) -> float:
    """The largest slip of the fit on surface points other than the fitted ones (rings at a
    third of its spacing), ``max |u - (U + Ω × x)|`` over the six unit motions, relative to
    each motion's largest surface speed."""
    surface, _ = _rings(sources.radius, sources.aspect, sources.spacing / 3.0, 0.37)
    q = sources.cluster @ sources.resistance  # per unit motion
    V = rigid_velocities(surface)
    slip = (_matrix(surface, sources.points) @ q - V).reshape(-1, 3, 6)
    scale = np.abs(V.reshape(-1, 3, 6)).max(axis=(0, 1))
    return float((np.linalg.norm(slip, axis=1).max(axis=0) / scale).max())
