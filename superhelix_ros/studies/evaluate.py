"""One sweep point → one result row (pure; runs in any worker process).

The gait is the species preset with the point's fields as simulation values, or, without a
species, the point's fields (c defaults to 0). ``eps`` fixes the slenderness: ``a = eps·L(0)``.
The row holds the inputs, the resolution, ⟨U⟩ (lab), Ũ, ⟨U_b⟩ (body), ⟨U_z⟩, η, the wall time
and, with ``convergence``, the relative change of Ũ and η against a 0.75× coarser resolution
(an upper bound on the default's error when the method converges spectrally). A point that
fails gives a row with ``status = error`` and the message.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from typing import Any

from ..model.gait import Gait
from ..model.resolution import default_resolution
from ..model.species import gait_from
from ..model.swimming import swim
from ..simulation.config import GAIT_FIELDS
from .grid import point_key

__all__ = ["COLUMNS", "evaluate", "gait_of", "estimated_cost"]

COLUMNS = ("key", "species", "chirality", "model", *GAIT_FIELDS, "eps", "modes", "panels",
           "time_samples", "U_x", "U_y", "U_z", "U_tilde", "Ub_x", "Ub_y", "Ub_z", "Uz_mean",
           "eta", "wall_time", "conv_estimate", "status", "error")


def gait_of(point: Mapping[str, Any]) -> Gait:
    """The gait of a sweep point (see the module docstring)."""
    fields = {k: point.get(k) for k in GAIT_FIELDS}
    eps = point.get("eps")
    if eps is not None:
        fields["a"] = 1e-9  # placeholder (valid for any length): the length does not depend on a
    gait = gait_from(point.get("species"), point["chirality"], **fields)
    if eps is not None:
        gait = gait.replace(a=float(eps) * gait.length)
    return gait


def estimated_cost(point: Mapping[str, Any]) -> float:
    """Relative cost of a point, for scheduling the longest first: about M² for SBT (the
    kernel assembly is O(Q·M) per node block, Q ∝ M), M for RFT; 0 if the gait is invalid."""
    try:
        gait = gait_of(point)
        modes = default_resolution(gait.minor_waves, gait.epsilon, gait.steepness).modes
    except Exception:  # noqa: BLE001 - an invalid point fails fast anyway
        return 0.0
    return float(modes) ** (2 if point.get("model") == "sbt" else 1)


def evaluate(point: Mapping[str, Any], convergence: bool = True) -> dict[str, Any]:
    """Swim one point; never raises for a bad gait (the row carries the error)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    row: dict[str, Any] = {c: None for c in COLUMNS}
    row.update({k: point.get(k) for k in ("species", "chirality", "model", *GAIT_FIELDS, "eps")})
    row["key"] = point_key(point)
    start = time.perf_counter()
    try:
        gait = gait_of(point)
        result = swim(gait, point["model"])
        res = result.resolution
        row.update({k: getattr(gait, k) for k in GAIT_FIELDS})
        u, ub = result.U_mean.tolist(), result.Ub_mean.tolist()
        row.update(modes=res.modes, panels=res.panels, time_samples=res.time_samples,
                   U_x=u[0], U_y=u[1], U_z=u[2], U_tilde=float(result.U_tilde), Ub_x=ub[0],
                   Ub_y=ub[1], Ub_z=ub[2], Uz_mean=float(result.Uz_mean),
                   eta=float(result.eta), eps=float(result.eps))
        if convergence:
            coarse_res = res.refined(modes=0.75, panels=0.75)
            coarse = swim(gait, point["model"], coarse_res)
            row["conv_estimate"] = float(max(
                abs(coarse.U_tilde - result.U_tilde) / max(result.U_tilde, 1e-300),
                abs(coarse.eta - result.eta) / max(result.eta, 1e-300)))
        row["status"] = "ok"
    except Exception as err:  # noqa: BLE001 - a failing point must not abort a sweep
        row["status"] = "error"
        row["error"] = f"{type(err).__name__}: {err}"
    row["wall_time"] = time.perf_counter() - start
    return row
