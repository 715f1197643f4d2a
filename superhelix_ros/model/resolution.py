"""Resolution of the Galerkin method: Legendre modes, quadrature panels, time samples.

The minor waves set the first guess (docs/model.md §3): modes proportional to the number of minor
waves on the body, ``L'/2π``; :mod:`.certify` refines from there until the result is certified.

The definiteness limit (on a straight rod the tangential eigenvalue of mode n is
``2(c0 - L_n)``, which turns negative near ``n ≈ 0.34/ε``) is *not* a cap: beyond it the
Galerkin solutions stay converged (docs/model.md §3, "Beyond the definiteness limit"); what is
refused is a system too ill-conditioned to carry the tolerance (:data:`RCOND_MIN`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ResolutionError
from .quadrature import log_eigenvalues
from .slenderness import log_parameter

__all__ = ["Resolution", "definiteness_limit", "default_resolution", "staircase_resolution",
           "panels_for"]

#: First-guess modes ``M = MODES_BASE + MODES_PER_WAVE · w · (1 + STEEPNESS_GAIN · β)`` for w
#: minor waves and binormal steepness ``β = r R² K`` (every species preset is within 1e-3 of its
#: converged Ũ and η there; the adaptive scheme refines to the tolerance).
MODES_BASE = 25
MODES_PER_WAVE = 4.5
STEEPNESS_GAIN = 0.08
#: The residual certificate's first guess: ``M = ⌈(k + STAIRCASE_MARGIN) πw⌉`` past the step of
#: the k-th minor-wave harmonic (docs/model.md §3.7), k = 2, or 3 when the minor wave's
#: steepness ``r R`` exceeds ``THIRD_HARMONIC_STEEPNESS``; at least ``STAIRCASE_BASE``. On 46
#: gaits below the definiteness limit it lands at or above the M at which the error first
#: stays below 1e-4 in 40, at most 0.66 πw short in the others, 1.18× above it on average.
STAIRCASE_MARGIN = 0.25
THIRD_HARMONIC_STEEPNESS = 2.1
STAIRCASE_BASE = 20
#: Quadrature: at least ``PANELS_PER_WAVE`` panels per minor wave and ``NODES_PER_MODE`` nodes
#: per Legendre mode, each panel of ``PANEL_ORDER`` Gauss nodes, the panels at Chebyshev points
#: (:func:`~.quadrature.graded_breaks`).
PANELS_PER_WAVE = 1.0
NODES_PER_MODE = 1.5
PANEL_ORDER = 12
MIN_PANELS = 6
#: End grading: the smallest end panel is ``GRADING · L'/M²`` wide.
GRADING = 64.0
#: Time samples per period for c = 0 (the body-frame signals are smooth and 2π-periodic).
TIME_SAMPLES = 4
#: The definiteness limit is searched up to this many modes (ε below about 1e-270): far more
#: than any resolution that fits in memory, so a larger limit changes nothing.
MAX_LIMIT = 1 << 20
#: A Galerkin system whose reciprocal condition number (1-norm, Hager's estimate as in LAPACK
#: ``gecon``) is below this cannot carry a relative tolerance of 1e-4 in double precision: the
#: solve is refused.
RCOND_MIN = 1e-11
#: Largest number of modes any resolution may have: the kernel blocks of one solve then stay
#: under about 0.5 GB (7·Q·M doubles with Q ≈ 1.5M nodes, plus the 3M × 3M matrix).
MAX_MODES = 1500
#: Largest number of quadrature nodes.
MAX_NODES = 6000
#: Largest number of time samples per period.
MAX_TIME_SAMPLES = 256


@dataclass(frozen=True)
class Resolution:
    """Modes M (Legendre polynomials per force component), ``panels`` Chebyshev-spaced panels
    before end grading, ``order`` Gauss nodes per panel, ``time_samples`` per period."""

    modes: int
    panels: int
    order: int = PANEL_ORDER
    time_samples: int = TIME_SAMPLES

    def __post_init__(self) -> None:
        limits = (("modes", 2, MAX_MODES), ("panels", 1, MAX_NODES // PANEL_ORDER),
                  ("order", 2, 64), ("time_samples", 1, MAX_TIME_SAMPLES))
        for name, low, high in limits:
            value = getattr(self, name)
            if (isinstance(value, bool) or not isinstance(value, int) or value < low
                    or value > high):
                raise ResolutionError(
                    f"{name} = {value!r} is out of range: allowed integer {low} <= {name} <= "
                    f"{high} (a bound on the memory and time of one solve)")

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


def panels_for(modes: int, minor_waves: float) -> int:
    """Equal panels before grading for M modes: at least ``PANELS_PER_WAVE`` per minor wave and
    ``NODES_PER_MODE`` nodes per mode (and :data:`MIN_PANELS`)."""
    return max(MIN_PANELS, int(math.ceil(PANELS_PER_WAVE * minor_waves)),
               int(math.ceil(NODES_PER_MODE * modes / PANEL_ORDER)))


def default_resolution(minor_waves: float, steepness: float = 0.0, modes: int | None = None,
                       panels: int | None = None, time_samples: int | None = None
                       ) -> Resolution:
    """First-guess resolution from the number of minor waves w and the steepness β = r R² K
    (overrides win): ``M = MODES_BASE + MODES_PER_WAVE · w · (1 + STEEPNESS_GAIN · β)``,
    panels from :func:`panels_for`, :data:`TIME_SAMPLES` per period. A gait whose first guess
    exceeds :data:`MAX_MODES` raises ResolutionError naming the bound."""
    need = MODES_BASE + MODES_PER_WAVE * minor_waves * (1.0 + STEEPNESS_GAIN * steepness)
    return _first_resolution(need, minor_waves, modes, panels, time_samples)


def staircase_resolution(minor_waves: float, minor_steepness: float,
                         modes: int | None = None, panels: int | None = None,
                         time_samples: int | None = None) -> Resolution:
    """The residual certificate's first guess (overrides win): ``M = ⌈(k + 0.25) πw⌉``, k = 2
    harmonics of the minor wave, 3 when its steepness ``r R`` exceeds
    :data:`THIRD_HARMONIC_STEEPNESS` (module constants), panels and time samples as
    :func:`default_resolution`."""
    k = 3 if minor_steepness > THIRD_HARMONIC_STEEPNESS else 2
    need = max(STAIRCASE_BASE, (k + STAIRCASE_MARGIN) * math.pi * minor_waves)
    return _first_resolution(need, minor_waves, modes, panels, time_samples)


def _first_resolution(need: float, minor_waves: float, modes: int | None,
                      panels: int | None, time_samples: int | None) -> Resolution:
    """The resolution of ``modes``, or of ``need`` modes rounded up (ResolutionError naming
    the bound beyond :data:`MAX_MODES`), panels from :func:`panels_for`."""
    if modes is None:
        if not need <= MAX_MODES:
            raise ResolutionError(
                f"this gait needs about {need:.3g} Legendre modes ({minor_waves:.4g} minor "
                f"waves): allowed at most {MAX_MODES} modes (fewer minor waves, w = N "
                "sqrt(1/K^2 + R^2): a smaller N or R, or a larger K)")
        modes = int(math.ceil(need))
    if panels is None:
        panels = min(panels_for(modes, minor_waves), MAX_NODES // PANEL_ORDER)
    return Resolution(modes=modes, panels=panels,
                      time_samples=TIME_SAMPLES if time_samples is None else time_samples)
