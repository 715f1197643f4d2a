"""The gait: an immutable, validated set of dimensionless superhelix parameters (model.md §1)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from functools import cached_property
from typing import Any

from .errors import GaitError
from .geometry import Superhelix, arc_length

__all__ = ["Gait", "EPS_MAX", "CHIRALITY_NAMES", "parse_chirality"]

#: Largest slenderness ε = a/L accepted: SBT is an expansion in ε and loses meaning beyond.
EPS_MAX = 0.05

#: Chirality names used on the command line and in presets (+1 same, −1 opposite).
CHIRALITY_NAMES = {"same": 1, "opposite": -1, "+": 1, "-": -1, "+1": 1, "-1": -1}


def parse_chirality(value: Any) -> int:
    """``+1``/``"same"`` → +1, ``-1``/``"opposite"`` → −1; anything else raises GaitError."""
    if isinstance(value, str):
        key = value.strip().lower()
        if key in CHIRALITY_NAMES:
            return CHIRALITY_NAMES[key]
    elif not isinstance(value, bool) and value in (1, -1):
        return int(value)
    raise GaitError(f"chirality = {value!r} is not allowed: use +1 ('same') or -1 ('opposite')")


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise GaitError(f"{name} = {value!r} is not a number") from None
    value = float(value)
    if not math.isfinite(value):
        raise GaitError(f"{name} = {value} is not a finite number")
    return value


@dataclass(frozen=True)
class Gait:
    """Dimensionless superhelix gait (model.md §1), validated on construction.

    R major amplitude ``A_M k_m`` (> 0); K wavenumber ratio ``k_M/k_m`` (> 0); r amplitude ratio
    ``A_m/A_M`` (0 ≤ r ≤ 1); c wave-speed ratio ``c_M/c_m`` (finite); N major wavelengths on the
    body (> 0); a radius ``a_r k_m`` (> 0, with ``ε = a/L(0) ≤ EPS_MAX``); chirality +1 (same)
    or −1 (opposite). Optional physical scales: ``k_m`` minor wavenumber in 1/m and ``c_m`` minor
    wave speed in m/s (see :mod:`superhelix_ros.model.units`).
    """

    R: float
    K: float
    r: float
    c: float
    N: float
    a: float
    chirality: int = 1
    k_m: float | None = None
    c_m: float | None = None

    def __post_init__(self) -> None:
        checks = {
            "R": (lambda v: v > 0, "R > 0"),
            "K": (lambda v: v > 0, "K > 0"),
            "r": (lambda v: 0 <= v <= 1, "0 <= r <= 1"),
            "c": (lambda v: True, "finite"),
            "N": (lambda v: v > 0, "N > 0"),
            "a": (lambda v: v > 0, "a > 0"),
        }
        for name, (ok, allowed) in checks.items():
            value = _finite(name, getattr(self, name))
            if not ok(value):
                raise GaitError(f"{name} = {value:g} is out of range: allowed {allowed}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "chirality", parse_chirality(self.chirality))
        for name in ("k_m", "c_m"):
            value = getattr(self, name)
            if value is not None:
                value = _finite(name, value)
                if value <= 0:
                    raise GaitError(f"{name} = {value:g} is out of range: allowed {name} > 0")
                object.__setattr__(self, name, value)
        eps = self.epsilon
        if eps > EPS_MAX:
            raise GaitError(
                f"slenderness eps = a/L = {self.a:g}/{self.length:.4g} = {eps:.3g} is too large"
                f" for slender body theory: allowed eps <= {EPS_MAX}"
            )

    @property
    def superhelix(self) -> Superhelix:
        """The centreline of this gait (body frame)."""
        return Superhelix(self.R, self.K, self.r, self.c, self.N, self.a, self.chirality)

    @property
    def alpha(self) -> float:
        """``α = 1/sqrt(1 + R²K²)``."""
        return self.superhelix.alpha

    @property
    def param_length(self) -> float:
        """``L' = 2πN/(αK)``."""
        return self.superhelix.param_length

    @cached_property
    def length(self) -> float:
        """Arc length at t = 0, ``L = L(0)`` (computed once per gait)."""
        return arc_length(self.superhelix, 0.0)

    @property
    def epsilon(self) -> float:
        """Slenderness ``ε = a / L(0)`` (model.md §3, §6)."""
        return self.a / self.length

    @property
    def c0(self) -> float:
        """``c0 = -ln(ε² e)``."""
        return -math.log(self.epsilon**2 * math.e)

    @property
    def minor_waves(self) -> float:
        """Number of minor waves on the body, ``L' / 2π`` (it sets the resolution)."""
        return self.param_length / (2 * math.pi)

    @property
    def steepness(self) -> float:
        """Binormal steepness ``β = r R² K``: amplitude of the axial oscillation of the minor
        wave relative to α (z = α s' + χ α β sin ψ); large β needs more modes."""
        return self.r * self.R**2 * self.K

    @property
    def has_scales(self) -> bool:
        """True when both physical scales are known (SI output possible)."""
        return self.k_m is not None and self.c_m is not None

    def replace(self, **changes: Any) -> Gait:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        """Plain dict of all fields (JSON-ready)."""
        return asdict(self)

