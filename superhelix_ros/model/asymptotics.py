"""Small-amplitude (r ≪ 1) resistive-force-theory speed of a superhelix (docs/model.md §5.5)."""

from __future__ import annotations

import math

__all__ = ["small_amplitude_speed"]


def small_amplitude_speed(R: float, K: float, r: float, N: float, chirality: int,
                          c0: float) -> float:
    """``Ũ± ≈ R² r² / (2 L² (1 + R²K²)^{3/2}) · {(2 − 2L²)(ξ − 1) + R²K² [2(ξ − 1 ± K) −
    L² (2ξ − 2 ± K)] − 2 [ξ − 1 + R²K² (ξ − 1 ± K)] cos L}`` with ``L = L' = 2πN/(αK)``,
    ``ξ = ξ⊥/ξ∥ = 2c0/(2 + c0)`` and ± the chirality; this is the body-frame period mean of
    U_z (the paper prints ``2 L`` in the denominator; ``2 L²`` is what RFT gives)."""
    xi = 2 * c0 / (2 + c0)
    L = 2 * math.pi * N * math.sqrt(1 + (R * K) ** 2) / K
    rk2 = (R * K) ** 2
    chi = chirality
    return R * R * r * r / (2 * L * L * (1 + rk2) ** 1.5) * (
        (2 - 2 * L * L) * (xi - 1)
        + rk2 * (2 * (xi - 1 + chi * K) - L * L * (2 * xi - 2 + chi * K))
        - 2 * (xi - 1 + rk2 * (xi - 1 + chi * K)) * math.cos(L)
    )
