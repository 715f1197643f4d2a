"""Resolution of the Galerkin method: Legendre modes, quadrature panels, time samples.

The minor waves set the resolution (docs/model.md §3): the default is proportional to the number of
minor waves on the body, ``L'/2π``, with modes capped by the definiteness limit of the SBT
operator (on a straight rod the tangential eigenvalue of mode n is ``2(c0 - L_n)``, which turns
negative near ``n ≈ 0.34/ε``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .errors import ResolutionError
from .quadrature import log_eigenvalues
from .slenderness import log_parameter

__all__ = ["Resolution", "definiteness_limit", "check_modes", "default_resolution"]

#: Default modes ``M = MODES_BASE + MODES_PER_WAVE · w · (1 + STEEPNESS_GAIN · β)`` for w minor
#: waves and binormal steepness ``β = r R² K`` (calibrated so that every species preset is
#: converged to better than 1e-3 in Ũ and η; see README "Resolution").
MODES_BASE = 25
MODES_PER_WAVE = 4.5
STEEPNESS_GAIN = 0.08
#: Quadrature: at least ``PANELS_PER_WAVE`` panels per minor wave and ``NODES_PER_MODE`` nodes
#: per Legendre mode, each panel of ``PANEL_ORDER`` Gauss nodes.
PANELS_PER_WAVE = 1.0
NODES_PER_MODE = 2.5
PANEL_ORDER = 12
MIN_PANELS = 6
#: End grading: the smallest end panel is ``GRADING · L'/M²`` wide.
GRADING = 64.0
#: Time samples per period for c = 0 (the body-frame signals are smooth and 2π-periodic).
TIME_SAMPLES = 4
#: The definiteness limit is searched up to this many modes (ε below about 1e-270): far more
#: than any resolution that fits in memory, so a larger limit changes nothing.
MAX_LIMIT = 1 << 20
#: A default resolution capped by the definiteness limit below this fraction of the modes the
#: gait needs is refused as unresolvable.
MIN_CAPPED_FRACTION = 0.6


@dataclass(frozen=True)
class Resolution:
    """Modes M (Legendre polynomials per force component), ``panels`` equal quadrature panels
    before end grading, ``order`` Gauss nodes per panel, ``time_samples`` per period."""

    modes: int
    panels: int
    order: int = PANEL_ORDER
    time_samples: int = TIME_SAMPLES

    def __post_init__(self) -> None:
        for name, low in (("modes", 2), ("panels", 1), ("order", 2), ("time_samples", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ResolutionError(
                    f"{name} = {value!r} is out of range: allowed integer >= {low}")

    def refined(self, modes: float = 1.0, panels: float = 1.0, time: int = 0) -> Resolution:
        """A finer resolution (factors on modes and panels, extra time samples)."""
        return replace(self, modes=int(math.ceil(self.modes * modes)),
                       panels=int(math.ceil(self.panels * panels)),
                       time_samples=self.time_samples + time)

    def as_dict(self) -> dict[str, int]:
        """JSON-ready dict."""
        return {"modes": self.modes, "panels": self.panels, "order": self.order,
                "time_samples": self.time_samples}


def definiteness_limit(epsilon: float) -> int:
    """Largest number of modes M such that every mode n < M has ``L_n < c0``, i.e. a positive
    tangential eigenvalue ``2(c0 - L_n)`` of the straight-rod SBT operator."""
    c0 = log_parameter(epsilon)
    n = 1
    while n < MAX_LIMIT:
        n *= 2
        if log_eigenvalues(n)[-1] >= c0:
            break
    else:  # ε so small that no resolution that fits in memory reaches the limit
        return MAX_LIMIT
    ln = log_eigenvalues(n)
    return int((ln < c0).sum())


def check_modes(modes: int, epsilon: float) -> None:
    """Refuse (ResolutionError) an SBT resolution with more modes than the definiteness limit."""
    limit = definiteness_limit(epsilon)
    if modes > limit:
        raise ResolutionError(
            f"modes = {modes} exceeds the definiteness limit of the SBT operator at "
            f"eps = {epsilon:.3g}: allowed modes <= {limit} (tangential eigenvalue "
            f"2(c0 - L_n) changes sign at n = {limit})"
        )


def default_resolution(minor_waves: float, epsilon: float, steepness: float = 0.0,
                       modes: int | None = None, panels: int | None = None,
                       time_samples: int | None = None) -> Resolution:
    """Default resolution from the number of minor waves w and the steepness β = r R² K
    (overrides win). The modes are capped at the definiteness limit; a gait needing far more
    (see MIN_CAPPED_FRACTION) raises ResolutionError: the method cannot resolve it.
    """
    limit = definiteness_limit(epsilon)
    if modes is None:
        need = int(math.ceil(MODES_BASE + MODES_PER_WAVE * minor_waves
                             * (1.0 + STEEPNESS_GAIN * steepness)))
        if need * MIN_CAPPED_FRACTION > limit:
            raise ResolutionError(
                f"this gait needs about {need} Legendre modes ({minor_waves:.1f} minor waves) but "
                f"the SBT operator loses definiteness beyond {limit} modes at eps = {epsilon:.3g}:"
                f" allowed at most {limit / MIN_CAPPED_FRACTION:.0f} needed modes (fewer minor "
                f"waves or a thinner filament), or pass modes <= {limit} explicitly"
            )
        modes = min(need, limit)
    if panels is None:
        panels = max(MIN_PANELS, int(math.ceil(PANELS_PER_WAVE * minor_waves)),
                     int(math.ceil(NODES_PER_MODE * modes / PANEL_ORDER)))
    return Resolution(modes=modes, panels=panels,
                      time_samples=TIME_SAMPLES if time_samples is None else time_samples)
