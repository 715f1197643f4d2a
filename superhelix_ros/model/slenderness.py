"""The slenderness constants of slender body theory (docs/model.md §3).

``ε = a / L`` with the arc length at t = 0, ``c0 = −ln(ε² e)`` (the logarithmic parameter of
Johnson's local operator), and the resistive-force coefficients ``ξ∥ = 4π/c0``,
``ξ⊥ = 8π/(2 + c0)``. Every module takes c0 and the drag coefficients from here.
"""

from __future__ import annotations

import math

from .errors import GaitError

__all__ = ["EPS_MAX", "log_parameter", "drag_coefficients"]

#: Largest slenderness ε = a/L accepted: SBT is an expansion in ε and loses meaning beyond.
EPS_MAX = 0.05


def log_parameter(epsilon: float) -> float:
    """``c0 = −ln(ε² e) = −2 ln ε − 1`` for ``0 < ε`` (GaitError otherwise)."""
    if not (isinstance(epsilon, (int, float)) and math.isfinite(epsilon) and epsilon > 0):
        raise GaitError(f"slenderness eps = {epsilon!r} is out of range: allowed 0 < eps <= "
                        f"{EPS_MAX}")
    return -2.0 * math.log(epsilon) - 1.0


def drag_coefficients(c0: float) -> tuple[float, float]:
    """``(ξ∥, ξ⊥) = (4π/c0, 8π/(2 + c0))``: tangential and normal drag per length (μ = 1)."""
    return 4.0 * math.pi / c0, 8.0 * math.pi / (2.0 + c0)
