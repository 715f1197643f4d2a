"""How accurate a result is: the a-posteriori error estimate of a swimming result
(docs/model.md §3, "Certified accuracy").

Each component is the relative change of Ũ and of η (the larger of the two) when one
resolution is changed and the others held: ``modes`` (the Galerkin system truncated to 0.85 M
and to 0.7 M on the same nodes, the larger change), ``panels`` (0.85× the quadrature panels,
same modes) and ``time`` (the period sampled at 2n instead of n times). ``estimate`` is the
largest component; ``converged`` is ``estimate <= tolerance`` with no reason against it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Accuracy", "TOLERANCE", "check_tolerance", "relative_change"]

#: Default relative tolerance of a certified result (``superhelix … --tol``, node ``tolerance``).
TOLERANCE = 1e-4
#: Components of an estimate, in the order they are refined.
COMPONENTS = ("modes", "panels", "time")


def check_tolerance(tol: object) -> float:
    """``tol`` as a float if ``1e-12 <= tol <= 0.5``; otherwise ResolutionError naming it."""
    from .errors import ResolutionError

    if isinstance(tol, bool) or not (isinstance(tol, float | int) and 1e-12 <= tol <= 0.5):
        raise ResolutionError(f"tolerance = {tol!r} is out of range: allowed 1e-12 <= "
                              "tolerance <= 0.5")
    return float(tol)


def relative_change(new: float, old: float, scale: float = 0.0) -> float:
    """``|new - old| / max(|new|, scale)``: the relative change, with a floor ``scale`` for a
    quantity that vanishes (a gait that does not swim)."""
    return float(abs(new - old) / max(abs(new), scale, 1e-300))


@dataclass(frozen=True)
class Accuracy:
    """The error estimate of one result: per-component relative changes (None where a
    component does not apply, e.g. modes for RFT), the tolerance, how many resolutions were
    tried, and ``reason``: why the tolerance was not reached (None when it was)."""

    tolerance: float
    modes: float | None
    panels: float | None
    time: float | None
    levels: int = 1
    adaptive: bool = True
    reason: str | None = None
    history: tuple[dict[str, Any], ...] = field(default=(), compare=False)
    #: which certificate judged the result (``residual`` or ``levels``, docs/model.md §3.7)
    certificate: str = "levels"
    #: why the residual certificate handed this gait to the levels one (None if it did not)
    handed_over: str | None = None

    @property
    def estimate(self) -> float:
        """The largest component (relative, over Ũ and η)."""
        parts = [v for v in (self.modes, self.panels, self.time) if v is not None]
        return float(max(parts)) if parts else 0.0

    @property
    def converged(self) -> bool:
        """``estimate <= tolerance`` and nothing else against it."""
        return bool(self.reason is None and np.isfinite(self.estimate)
                    and self.estimate <= self.tolerance)

    def components(self) -> dict[str, float | None]:
        """The components by name."""
        return {"modes": self.modes, "panels": self.panels, "time": self.time}

    def summary(self) -> str:
        """One line: the estimate, the tolerance and the verdict (with the reason, if any)."""
        parts = ", ".join(f"{k} {v:.1e}" for k, v in self.components().items() if v is not None)
        verdict = "converged" if self.converged else "NOT CONVERGED"
        line = (f"error estimate {self.estimate:.1e} ({parts}); tolerance {self.tolerance:g}: "
                f"{verdict}")
        if self.reason:
            line += f": {self.reason}"
        return line

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"estimate": self.estimate, "tolerance": self.tolerance,
                "converged": self.converged, "components": self.components(),
                "levels": self.levels, "adaptive": self.adaptive, "reason": self.reason,
                "certificate": self.certificate, "handed_over": self.handed_over}
