"""The gait: an immutable, validated set of dimensionless superhelix parameters
(docs/model.md §1)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass, replace
from functools import cached_property
from typing import Any

from .chirality import Chirality
from .errors import GaitError
from .geometry import Superhelix, arc_length
from .head import Head
from .slenderness import EPS_MAX, log_parameter

__all__ = ["Gait", "GAIT_FIELDS", "GAIT_RANGES", "POSITIVE_FIELDS"]

#: The six dimensionless shape fields of a gait, in the order they are printed.
GAIT_FIELDS = ("R", "K", "r", "c", "N", "a")
#: Most minor waves a gait may carry: beyond, no resolution fits in memory (the default needs
#: about 4.5 Legendre modes per wave) and even the arc length would be costly to compute.
MAX_MINOR_WAVES = 10_000
#: Allowed values of the shape fields (inclusive; 0 excluded where it says ``> 0``), the one
#: place the CLI, the node's parameters and layout files take them from. Below R = 1e-3 the
#: filament is a straight rod to rounding (its spin about the axis meets no resistance: the
#: 6×6 system is singular), and far above these the lengths overflow. The radius a is bounded
#: in effect by the slenderness ``ε = a/L ≤ EPS_MAX``; its own bound only keeps it finite.
GAIT_RANGES: dict[str, tuple[float, float]] = {
    "R": (1e-3, 100.0), "K": (1e-3, 10.0), "r": (0.0, 1.0), "c": (-10.0, 10.0),
    "N": (0.0, 20.0), "a": (0.0, 1e6)}
#: The fields whose lower bound is excluded (``0 < N``), not included.
POSITIVE_FIELDS = ("N", "a")


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise GaitError(f"{name} = {value!r} is not a number") from None
        except OverflowError:  # a Fraction of a huge integer (whose str may itself fail)
            raise GaitError(f"{name} = a {type(value).__name__} too large for a float is not a "
                            "finite number" + _range_note(name)) from None
    try:
        value = float(value)
    except OverflowError:  # an integer of hundreds of digits
        digits = int(value.bit_length() * math.log10(2)) + 1
        raise GaitError(f"{name} = an integer of about {digits} digits is not a finite number"
                        + _range_note(name)) from None
    if not math.isfinite(value):
        raise GaitError(f"{name} = {value} is not a finite number" + _range_note(name))
    return value


def _range_note(name: str) -> str:
    return f": allowed {allowed_range(name)}" if name in GAIT_RANGES else ""


def allowed_range(name: str) -> str:
    """The allowed values of a shape field, as messages say them (``0 < N <= 20``)."""
    low, high = GAIT_RANGES[name]
    return f"{low:g} {'<' if name in POSITIVE_FIELDS else '<='} {name} <= {high:g}"


@dataclass(frozen=True)
class Gait(Superhelix):
    """Dimensionless superhelix gait (docs/model.md §1), validated on construction.

    R major amplitude ``A_M k_m``; K wavenumber ratio ``k_M/k_m``; r amplitude ratio ``A_m/A_M``;
    c wave-speed ratio ``c_M/c_m``; N major wavelengths on the body; a radius ``a_r k_m`` (each
    within :data:`GAIT_RANGES`, and ``ε = a/L(0) ≤ EPS_MAX``); chirality +1 (same)
    or −1 (opposite), a :class:`Chirality`. Optional physical scales: ``k_m`` minor
    wavenumber in 1/m and ``c_m`` minor wave speed in m/s (see :mod:`.units`). Optional
    ``head``: a rigid cell body behind the filament (:class:`~.head.Head`; None: headless, as
    in the paper). A gait is the :class:`Superhelix` of its fields, validated (the shape fields
    are declared there).
    """

    chirality: Chirality = Chirality.SAME
    k_m: float | None = None
    c_m: float | None = None
    head: Head | None = None

    def __post_init__(self) -> None:
        for name, (low, high) in GAIT_RANGES.items():
            value = _finite(name, getattr(self, name))
            if not (low < value if name in POSITIVE_FIELDS else low <= value) or value > high:
                raise GaitError(f"{name} = {value:g} is out of range: allowed "
                                f"{allowed_range(name)}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "chirality", Chirality.parse(self.chirality))
        for name in ("k_m", "c_m"):
            value = getattr(self, name)
            if value is not None:
                value = _finite(name, value)
                if value <= 0:
                    raise GaitError(f"{name} = {value:g} is out of range: allowed {name} > 0")
                object.__setattr__(self, name, value)
        if self.head is not None and not isinstance(self.head, Head):
            raise GaitError(f"head = {self.head!r} is not a Head")
        if self.head is not None and self.head.gap is not None and self.head.gap <= self.a:
            raise GaitError(f"head_gap = {self.head.gap:g} is out of range: allowed head_gap > "
                            f"a = {self.a:g} (the gap is measured from the centreline)")
        waves = self.minor_waves
        if waves > MAX_MINOR_WAVES:
            raise GaitError(
                f"this gait has {waves:.3g} minor waves on the body (L' = 2 pi N/(alpha K) = "
                f"{self.param_length:.3g}): allowed at most {MAX_MINOR_WAVES} (raise K or "
                "lower N)")
        eps = self.epsilon
        if eps > EPS_MAX:
            raise GaitError(
                f"slenderness eps = a/L = {self.a:g}/{self.length:.6g} = {eps:.6g} is too large"
                f" for slender body theory: allowed eps <= {EPS_MAX}"
            )

    @classmethod
    def from_preset(cls, species: str, chirality: Chirality | str | int, **overrides: float
                    ) -> Gait:
        """The simulation gait of a species preset, with the 2-D → 3-D minor-wavelength
        correction applied (docs/model.md §6); ``overrides`` are simulation values."""
        from .species import preset

        return preset(species, chirality, **overrides)

    @staticmethod
    def missing_fields(given: Iterable[str]) -> list[str]:
        """The fields a gait given field by field still needs: every one of
        :data:`GAIT_FIELDS` but c (which defaults to 0)."""
        given = set(given)
        return [k for k in GAIT_FIELDS if k != "c" and k not in given]

    @classmethod
    def from_fields(cls, chirality: Chirality | str | int, **fields: float | None) -> Gait:
        """A gait given field by field (simulation values, no correction): R, K, r, N, a are
        needed, c defaults to 0; a missing field raises GaitError naming it."""
        fields = {k: v for k, v in fields.items() if v is not None}
        missing = cls.missing_fields(fields)
        if missing:
            raise GaitError(f"without a species every gait field is needed: missing "
                            f"{', '.join(missing)}")
        fields.setdefault("c", 0.0)
        return cls(chirality=chirality, **fields)

    @property
    def superhelix(self) -> Superhelix:
        """The centreline of this gait (body frame)."""
        return Superhelix(self.R, self.K, self.r, self.c, self.N, self.a, self.chirality)

    @cached_property
    def length(self) -> float:
        """Arc length at t = 0, ``L = L(0)`` (computed once per gait)."""
        return arc_length(self.superhelix, 0.0)

    @property
    def epsilon(self) -> float:
        """Slenderness ``ε = a / L(0)`` (docs/model.md §3)."""
        return self.a / self.length

    @property
    def c0(self) -> float:
        """``c0 = -ln(ε² e)`` (:func:`~.slenderness.log_parameter`)."""
        return log_parameter(self.epsilon)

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
        """Plain dict of all fields (JSON-ready; chirality as ``same``/``opposite``)."""
        out = asdict(self)
        out["chirality"] = self.chirality.label
        out.pop("head")
        if self.head is not None:
            out.update(self.head.as_dict(self.a))
        return out

