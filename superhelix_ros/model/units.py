"""The one place that converts between the dimensionless core and SI units (REP-103).

Lengths are scaled by ``1/k_m``, velocities by ``c_m`` and time by ``1/(c_m k_m)``
(docs/model.md §1);
force densities (computed with μ = 1) by ``μ c_m``, forces by ``μ c_m / k_m`` and torques by
``μ c_m / k_m²``.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["MICRO", "Scales"]

#: One micrometre (or one µm/s) in SI.
MICRO = 1e-6


@dataclass(frozen=True)
class Scales:
    """Physical scales of a run: ``length`` in m (``1/k_m``) and ``time`` in s
    (``1/(c_m k_m)``); the velocity scale is ``length/time = c_m``."""

    length: float
    time: float

    @classmethod
    def from_wave(cls, k_m: float, c_m: float) -> Scales:
        """Scales from the minor wavenumber k_m (1/m) and wave speed c_m (m/s)."""
        return cls(1.0 / k_m, 1.0 / (c_m * k_m))

    @property
    def velocity(self) -> float:
        """Velocity scale c_m in m/s."""
        return self.length / self.time

    def to_si_length(self, x):
        """Dimensionless length → metres."""
        return x * self.length

    def to_si_time(self, t):
        """Dimensionless time → seconds."""
        return t * self.time

    def to_si_velocity(self, u):
        """Dimensionless velocity → m/s."""
        return u * self.velocity

    def to_si_rate(self, w):
        """Dimensionless angular velocity (or frequency) → rad/s."""
        return w / self.time

    def to_si_force_density(self, f, viscosity: float):
        """Dimensionless force per length (μ = 1) → N/m: ``μ c_m f`` (viscosity μ in Pa·s)."""
        return f * (viscosity * self.velocity)

    def force_unit(self, viscosity: float) -> float:
        """The force of one model unit in N: ``μ c_m / k_m``."""
        return viscosity * self.velocity * self.length

    def torque_unit(self, viscosity: float) -> float:
        """The torque of one model unit in N·m: ``μ c_m / k_m²``."""
        return self.force_unit(viscosity) * self.length

    def to_model_force(self, force_si, viscosity: float):
        """Force in N → dimensionless (μ = 1): ``F / (μ c_m / k_m)``."""
        return force_si / self.force_unit(viscosity)

    def to_model_torque(self, torque_si, viscosity: float):
        """Torque in N·m → dimensionless: ``T / (μ c_m / k_m²)``; a magnetic moment in A·m²
        scaled so (with B in T) ``m × B`` is a dimensionless torque."""
        return torque_si / self.torque_unit(viscosity)

    def to_model_time(self, t_si):
        """Seconds → dimensionless time."""
        return t_si / self.time
