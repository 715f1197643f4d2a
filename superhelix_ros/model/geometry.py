"""Centrelines: the superhelix of docs/model.md §2 and the rigid test bodies (straight rod, helix).

This is the one place that builds geometry. Every centreline offers the same small interface,
used by the solvers: ``param_length`` (the parameter interval ``[0, L']``), ``radius`` (the
maximal filament radius a, so ``ε = a / L``) and ``evaluate(sp, t) -> (X, ∂X/∂s', ∂X/∂t)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .quadrature import Discretisation

__all__ = [
    "Centreline",
    "Superhelix",
    "StraightRod",
    "RigidHelix",
    "alpha",
    "parameter_length",
    "arc_length",
]


class Centreline(Protocol):
    """What a solver needs of a filament: see the module docstring."""

    param_length: float
    radius: float

    def evaluate(self, sp: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position X, derivative ∂X/∂s' and deformation velocity ∂X/∂t (shape (..., 3))."""
        ...


def alpha(R: float, K: float) -> float:
    """``α = 1 / sqrt(1 + R²K²)``: the cosine of the major helix's pitch angle."""
    return 1.0 / np.sqrt(1.0 + (R * K) ** 2)


def parameter_length(R: float, K: float, N: float) -> float:
    """``L' = 2πN / (α|K|)``: arc length of the major helix spanning N major wavelengths
    (a negative K is the mirror image of the same gait, see the tests)."""
    return 2.0 * np.pi * N / (alpha(R, K) * abs(K))


def arc_length(curve: Centreline, t: float = 0.0, per_unit: float = 2.0) -> float:
    """True arc length ``L(t) = ∫ |∂X/∂s'| ds'`` of a centreline (16-point Gauss panels, about
    ``per_unit`` panels per unit of parameter length, converged to round-off for smooth curves)."""
    panels = max(4, int(np.ceil(curve.param_length * per_unit / (2 * np.pi) * 2)))
    disc = Discretisation.build(curve.param_length, panels, 16, curve.param_length)
    _, dx, _ = curve.evaluate(disc.nodes, t)
    return float(np.linalg.norm(dx, axis=-1) @ disc.weights)


@dataclass(frozen=True)
class Superhelix:
    """The superhelical centreline of docs/model.md §2, in the body frame.

    ``φ = K(α s' - c t)``, ``ψ = s' - t``, ``X = H + rR cos ψ n̂ + χ rR sin ψ b̂`` with the major
    helix ``H = (R cos φ, R sin φ, α s')``, normal ``n̂ = -(cos φ, sin φ, 0)`` and binormal
    ``b̂ = α (sin φ, -cos φ, RK)``; s' ∈ [0, L'] labels material points.
    """

    R: float
    K: float
    r: float
    c: float
    N: float
    a: float
    chirality: int

    @property
    def alpha(self) -> float:
        """α of :func:`alpha`."""
        return alpha(self.R, self.K)

    @property
    def param_length(self) -> float:
        """L' of :func:`parameter_length`."""
        return parameter_length(self.R, self.K, self.N)

    @property
    def radius(self) -> float:
        """Filament radius a (dimensionless, ``a_r k_m``)."""
        return self.a

    @property
    def lowest_point(self) -> float:
        """Smallest z of the centreline over the beat: ``z = α s' + χαrR²K sin ψ`` is least
        at the base s' = 0 with sin ψ = -χ, ``-α r R² K``."""
        return -self.alpha * self.r * self.R**2 * self.K

    def evaluate(self, sp: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """X, ∂X/∂s' and ∂X/∂t at parameters ``sp`` and time ``t`` (docs/model.md §2)."""
        R, K, r, chi, al = self.R, self.K, self.r, self.chirality, self.alpha
        sp = np.asarray(sp, dtype=float)
        phi = K * (al * sp - self.c * t)
        psi = sp - t
        cf, sf, cp, spsi = np.cos(phi), np.sin(phi), np.cos(psi), np.sin(psi)
        x = R * (cf - r * cp * cf + chi * al * r * spsi * sf)
        y = R * (sf - r * cp * sf - chi * al * r * spsi * cf)
        z = al * sp + chi * al * r * R * R * K * spsi
        # partial derivatives with respect to the phases
        x_phi, y_phi = -y, x
        x_psi = R * r * (spsi * cf + chi * al * cp * sf)
        y_psi = R * r * (spsi * sf - chi * al * cp * cf)
        z_psi = chi * al * r * R * R * K * cp
        pos = np.stack([x, y, z], axis=-1)
        ka = K * al
        dsp = np.stack([ka * x_phi + x_psi, ka * y_phi + y_psi, al + z_psi], axis=-1)
        kc = K * self.c
        dt = np.stack([-kc * x_phi - x_psi, -kc * y_phi - y_psi, -z_psi], axis=-1)
        return pos, dsp, dt


@dataclass(frozen=True)
class StraightRod:
    """A straight rod of length L along z, centred at the origin (prolate-spheroid check)."""

    length: float
    radius: float

    @property
    def param_length(self) -> float:
        """The rod's length (the parameter is its arc length)."""
        return self.length

    def evaluate(self, sp: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``X = (0, 0, s' - L/2)``, unit tangent, no deformation."""
        sp = np.asarray(sp, dtype=float)
        zeros = np.zeros_like(sp)
        pos = np.stack([zeros, zeros, sp - self.length / 2], axis=-1)
        dsp = np.stack([zeros, zeros, np.ones_like(sp)], axis=-1)
        return pos, dsp, np.zeros_like(pos)


@dataclass(frozen=True)
class RigidHelix:
    """Rigid helix ``(ρ cos πNs, ρ sin πNs, s cos ψ)``, ``s ∈ [-1, 1]``, ``ρ = sin ψ / (πN)``:
    arc length 2, axis z, centred at the origin; ``radius = 2ε`` so that ``ε = a/L``."""

    turns: float
    pitch_angle: float
    radius: float

    @property
    def param_length(self) -> float:
        """Arc length 2 (the parameter is ``s' = s + 1``)."""
        return 2.0

    def evaluate(self, sp: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position and unit tangent of the helix; no deformation."""
        s = np.asarray(sp, dtype=float) - 1.0
        k = np.pi * self.turns
        rho = np.sin(self.pitch_angle) / k
        cz = np.cos(self.pitch_angle)
        pos = np.stack([rho * np.cos(k * s), rho * np.sin(k * s), s * cz], axis=-1)
        dsp = np.stack([-rho * k * np.sin(k * s), rho * k * np.cos(k * s),
                        np.full_like(s, cz)], axis=-1)
        return pos, dsp, np.zeros_like(pos)
