"""One sweep point → one result row (pure; runs in any worker process).

The gait is the species preset with the point's fields as simulation values, or, without a
species, the point's fields (c defaults to 0). ``eps`` fixes the slenderness: ``a = eps·L(0)``.
The row is the point's key, the flat :class:`~..model.record.RunRecord` (inputs, resolution,
⟨U⟩ lab, Ũ, ⟨U_b⟩ body, ⟨U_z⟩, η, wall time, ``error_estimate``, ``converged``,
``tolerance``), ``status`` and ``error``. Every row is certified to the sweep's tolerance
(docs/model.md §3): ``status = ok`` when it was reached, ``unconverged`` (with the reason in
``error``) when not. A point that fails gives a row with ``status = error`` and the message.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

from ..model.accuracy import TOLERANCE
from ..model.certify import swim
from ..model.errors import SuperhelixError
from ..model.gait import GAIT_FIELDS, Gait
from ..model.record import ROW_FIELDS, RunRecord
from ..model.resolution import default_resolution
from ..model.species import gait_from
from .grid import point_key

__all__ = ["COLUMNS", "STATUSES", "evaluate", "gait_of", "estimated_cost", "check_axes"]

COLUMNS = ("key", *ROW_FIELDS, "status", "error")
#: The status of a finished row: certified, computed but short of the tolerance, failed.
STATUSES = ("ok", "unconverged", "error")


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


def check_axes(points: Sequence[Mapping[str, Any]], names: Sequence[str]) -> None:
    """SuperhelixError naming the first value of a gridded or fixed field that makes no gait
    (each value of each axis with the first values of the others: the gait's ranges are per
    field), before any point is scheduled."""
    if not points:
        return
    first = points[0]
    try:
        gait_of(first)
    except SuperhelixError as err:
        given = ", ".join(f"{k}={first[k]!r}" for k in (*names, "chirality") if k in first)
        raise SuperhelixError(f"the sweep's first point ({given}) makes no gait ({err}); "
                              "nothing computed") from None
    tried: set[tuple[str, Any]] = set()
    for point in points:
        for name in (*names, "chirality"):
            value = point.get(name)
            if (name, value) in tried:
                continue
            tried.add((name, value))
            trial = dict(first)
            trial[name] = value
            try:
                gait_of(trial)
            except SuperhelixError as err:
                raise SuperhelixError(f"the sweep's {name} = {value!r} makes no gait ({err}); "
                                      "nothing computed") from None


def estimated_cost(point: Mapping[str, Any]) -> float:
    """Relative cost of a point, for scheduling the longest first: about M² for SBT (the
    kernel assembly is O(Q·M) per node block, Q ∝ M), M for RFT; 0 if the gait is invalid."""
    try:
        gait = gait_of(point)
        modes = default_resolution(gait.minor_waves, gait.steepness).modes
    except Exception:  # noqa: BLE001 - an invalid point fails fast anyway
        return 0.0
    return float(modes) ** (2 if point.get("model") == "sbt" else 1)


def evaluate(point: Mapping[str, Any], tol: float = TOLERANCE) -> dict[str, Any]:
    """Swim one point; never raises for a bad gait (the row carries the error)."""
    row: dict[str, Any] = {c: None for c in COLUMNS}
    row.update({k: point.get(k) for k in ("species", "chirality", "model", *GAIT_FIELDS, "eps")})
    row["key"] = point_key(point)
    start = time.perf_counter()
    try:
        gait = gait_of(point)
        result = swim(gait, model=point["model"], tol=tol)
        record = RunRecord.from_result(result, species=point.get("species"))
        acc = result.accuracy
        row.update(record.as_row(), status="ok" if acc.converged else "unconverged",
                   error=None if acc.converged else acc.summary())
    except Exception as err:  # noqa: BLE001 - a failing point must not abort a sweep
        row["status"] = "error"
        row["error"] = f"{type(err).__name__}: {err}"
    row["wall_time"] = time.perf_counter() - start
    return row
