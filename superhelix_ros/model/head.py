"""The cell head: a rigid, axisymmetric body (sphere or prolate spheroid) on the body z axis
behind the filament, its exact resistance, its flow and its Faxén laws (docs/model.md §8).

All lengths are dimensionless like the gait's; μ = 1. The head's axis is z; ``radius`` is its
equatorial semi-axis b and ``aspect`` = (polar semi-axis)/b ≥ 1 (1: a sphere of radius b). Its
centre is on the z axis, its nearest point ``gap`` below the lowest point of the filament over
the beat (:func:`head_centre`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import GaitError
from .head_sources import DEFAULT_LEVEL, SPACINGS, HeadSources, head_sources

__all__ = ["Head", "MAX_HEAD_RADIUS", "MAX_HEAD_ASPECT", "MAX_HEAD_GAP", "spheroid_coefficients",
           "head_centre", "head_flow_fields", "faxen_rows"]

#: Largest head radius (dimensionless, like every length; the longest preset is L ≈ 200).
MAX_HEAD_RADIUS = 1000.0
#: Largest aspect ratio of the spheroidal head.
MAX_HEAD_ASPECT = 100.0
#: Largest gap between head and filament (beyond, round-off in the translated head's terms
#: dominates, and the head no longer interacts).
MAX_HEAD_GAP = 1000.0


@dataclass(frozen=True)
class Head:
    """A rigid head: equatorial radius ``radius`` (> 0), ``aspect`` (1 ≤ aspect ≤ 100, polar
    semi-axis ``aspect × radius`` along z) and the ``gap`` between it and the filament's lowest
    point over the beat (> 0; None: twice the filament radius, set by the gait)."""

    radius: float
    aspect: float = 1.0
    gap: float | None = None
    #: resolution of its sources (:mod:`.head_sources`): 0 … 3
    level: int = DEFAULT_LEVEL

    def __post_init__(self) -> None:
        if (isinstance(self.level, bool) or not isinstance(self.level, int | np.integer)
                or not 0 <= self.level < len(SPACINGS)):
            raise GaitError(f"head_level = {self.level!r} is out of range: allowed integers "
                            f"0 <= head_level <= {len(SPACINGS) - 1}")
        for name, low, high, allowed in (
                ("head_radius", 0.0, MAX_HEAD_RADIUS, f"0 < head_radius <= {MAX_HEAD_RADIUS:g}"),
                ("head_aspect", 1.0, MAX_HEAD_ASPECT, f"1 <= head_aspect <= {MAX_HEAD_ASPECT:g}"),
                ("head_gap", 0.0, MAX_HEAD_GAP, f"0 < head_gap <= {MAX_HEAD_GAP:g}")):
            field = name.removeprefix("head_")
            value = getattr(self, field)
            if value is None:
                continue
            if isinstance(value, bool):
                raise GaitError(f"{name} = {value!r} is not a number")
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise GaitError(f"{name} = {value!r} is not a number") from None
            ok = low <= value <= high if name == "head_aspect" else low < value <= high
            if not math.isfinite(value) or not ok:
                raise GaitError(f"{name} = {value:g} is out of range: allowed {allowed}")
            object.__setattr__(self, field, value)

    def sources(self) -> HeadSources:
        """Its fitted sources at its level (cached per shape)."""
        return head_sources(self.radius, self.aspect, int(self.level))

    def far_sources(self) -> HeadSources:
        """Its sources a level coarser (level 0 at most): how others and the images see it,
        from at least a head radius away, where its flow is far smoother than at its
        surface."""
        return head_sources(self.radius, self.aspect, max(0, int(self.level) - 1))

    @property
    def polar(self) -> float:
        """The polar semi-axis (along z)."""
        return self.aspect * self.radius

    def resistance(self) -> np.ndarray:
        """6×6 resistance about the head's centre (force and torque on the fluid for its
        translation U and rotation Ω), diagonal in the body axes: for a sphere of radius b
        ``6πb`` and ``8πb³`` exactly; for a prolate spheroid the classical closed forms
        (:func:`spheroid_coefficients`)."""
        a = self.polar
        xa, ya, xc, yc = spheroid_coefficients(self.aspect)
        trans, rot = 6.0 * math.pi * a, 8.0 * math.pi * a**3
        return np.diag([trans * ya, trans * ya, trans * xa, rot * yc, rot * yc, rot * xc])

    def as_dict(self, filament_radius: float) -> dict[str, float]:
        """The head as plain numbers (the gap resolved for a filament of this radius)."""
        return {"head_radius": self.radius, "head_aspect": self.aspect,
                "head_gap": self.gap_for(filament_radius)}

    def gap_for(self, filament_radius: float) -> float:
        """The gap, ``2a`` unless given."""
        return 2.0 * filament_radius if self.gap is None else self.gap


def spheroid_coefficients(aspect: float) -> tuple[float, float, float, float]:
    """Resistance of a prolate spheroid of semi-axes (a, b, b), aspect ``a/b``, relative to the
    sphere of radius a (6πa translation, 8πa³ rotation): ``(X^A, Y^A, X^C, Y^C)`` along and
    across the axis (Kim & Karrila, Microhydrodynamics, table 3.4) with eccentricity
    ``e = sqrt(1 - 1/aspect²)`` and ``L = ln((1+e)/(1-e))``:

    ``X^A = 8/3 e³ / (-2e + (1+e²)L)``, ``Y^A = 16/3 e³ / (2e + (3e²-1)L)``,
    ``X^C = 4/3 e³ (1-e²) / (2e - (1-e²)L)``, ``Y^C = 4/3 e³ (2-e²) / (-2e + (1+e²)L)``.

    The brackets cancel to O(e³) near a sphere; below e = 0.5 they are summed as power series
    (``L = 2 Σ e^(2k+1)/(2k+1)``), so aspect 1 is exactly (1, 1, 1, 1).
    """
    e2 = max(0.0, 1.0 - 1.0 / aspect**2)
    e = math.sqrt(e2)
    if e < 0.5:
        k = np.arange(1, 40)
        powers = e2 ** (k - 1)  # e^(2k+1) / e³
        inv_p, inv_m = 1.0 / (2 * k + 1), 1.0 / (2 * k - 1)
        # brackets divided by e³
        b1 = float(powers @ (2 * inv_p + 2 * inv_m))       # -2e + (1+e²)L
        b2 = float(powers @ (-2 * inv_p + 6 * inv_m))      # 2e + (3e²-1)L
        b3 = float(powers @ (-2 * inv_p + 2 * inv_m))      # 2e - (1-e²)L
        return (8 / 3) / b1, (16 / 3) / b2, (4 / 3) * (1 - e2) / b3, (4 / 3) * (2 - e2) / b1
    L = math.log((1 + e) / (1 - e))
    e3 = e**3
    b1 = -2 * e + (1 + e2) * L
    return ((8 / 3) * e3 / b1, (16 / 3) * e3 / (2 * e + (3 * e2 - 1) * L),
            (4 / 3) * e3 * (1 - e2) / (2 * e - (1 - e2) * L), (4 / 3) * e3 * (2 - e2) / b1)


def head_centre(head: Head, lowest: float, filament_radius: float) -> np.ndarray:
    """The head's centre ``(0, 0, lowest - gap - aspect·radius)`` below the filament's lowest
    point ``lowest`` (its smallest z over the beat)."""
    return np.array([0.0, 0.0, lowest - head.gap_for(filament_radius) - head.polar])


def head_flow_fields(X: np.ndarray, centre: np.ndarray, head: Head) -> np.ndarray:
    """Flow of the head at the points X (Q, 3) per unit force (columns 0–2) and torque (3–5)
    it exerts on the fluid, shape (Q, 3, 6), μ = 1.

    A sphere's is exact in closed form (Stokeslet, source dipole, rotlet):
    ``u = (1/8π) [G + (b²/6) ∇²G]·F + (1/8π) T × r / r³`` with ``G = I/r + r r/r³``,
    ``∇²G = 2I/r³ - 6 r r/r⁵``. A spheroid's is that of its fitted sources
    (:mod:`.head_sources`), exact to their surface slip.
    """
    if head.aspect != 1.0:
        return head.sources().flow(np.asarray(X, float) - centre)
    r = X - centre
    inv = 1.0 / np.linalg.norm(r, axis=-1)
    n = r * inv[:, None]
    nn = n[:, :, None] * n[:, None, :]
    eye = np.eye(3)[None]
    G = (eye + nn) * inv[:, None, None]
    G += (head.radius**2 / 6.0) * (2.0 * eye - 6.0 * nn) * (inv**3)[:, None, None]
    out = np.empty((X.shape[0], 3, 6))
    out[:, :, :3] = G / (8.0 * math.pi)
    # T × r / r³: column j is e_j × r / r³
    rot = np.cross(np.eye(3)[None, :, :], r[:, None, :]).transpose(0, 2, 1)
    out[:, :, 3:] = rot * (inv**3 / (8.0 * math.pi))[:, None, None]
    return out


def faxen_rows(X: np.ndarray, w: np.ndarray, centre: np.ndarray, head: Head) -> np.ndarray:
    """The filament's flow at the head, as the linear map of the force density f (fluid on
    filament, on the nodes X with weights w) to the six numbers of the Faxén laws, shape
    (6, Q, 3): for a sphere ``u_F = (1 + (b²/6)∇²) u(x_h)`` and ``ω/2 (x_h)`` where
    ``u(x) = (1/8π) ∫ G(x - X(s))·(-f(s)) ds``. By the reciprocal theorem these rows are the
    transposes of :func:`head_flow_fields` times the weights (the same Green's functions), for
    a spheroid too."""
    fields = head_flow_fields(X, centre, head)  # (Q, 3, 6)
    return -(fields * w[:, None, None]).transpose(2, 0, 1)
