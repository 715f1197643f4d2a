"""One record of a swimming result, in every form the package writes and reads back.

A :class:`RunRecord` is what ``superhelix simulate --json`` prints, what a sweep row holds (flat,
:meth:`as_row`), what the node stores in a bag's ``superhelix_ros`` metadata record
(:meth:`as_metadata`) and what ``superhelix analyze`` reads from it (:meth:`from_metadata`).

Units (:data:`UNITS`): the core is dimensionless (docs/model.md §1): lengths in ``1/k_m``,
velocities in ``c_m``, ``eta`` a fraction. Where the gait has physical scales the record also
carries them and the mean velocity in m/s (``U_mean_si``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from .accuracy import TOLERANCE
from .gait import GAIT_FIELDS
from .swimming import SwimResult
from .units import Scales

__all__ = ["RunRecord", "UNITS", "ROW_FIELDS"]

#: What the numbers of a record are measured in (printed with every JSON record).
UNITS = {
    "lengths": "1/k_m (minor wavenumber); SI in *_si fields, m",
    "velocities": "c_m (minor wave speed); SI in *_si fields, m/s",
    "eta": "fraction (not %)",
    "wall_time": "s",
    "error_estimate": "relative (the larger of U_tilde and eta), docs/model.md §3",
}

#: Flat columns of :meth:`RunRecord.as_row` (the sweep CSV, after its key).
ROW_FIELDS = ("species", "chirality", "model", *GAIT_FIELDS, "eps", "modes", "panels",
              "time_samples", "U_x", "U_y", "U_z", "U_tilde", "Ub_x", "Ub_y", "Ub_z", "Uz_mean",
              "eta", "wall_time", "error_estimate", "converged", "tolerance")


def _floats(v: Any) -> list[float]:
    return [float(x) for x in v]


def strict_json(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no inf or NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    return value


@dataclass(frozen=True)
class RunRecord:
    """A swimming result: inputs (species, chirality, model, gait fields, L, ε, c0, the
    resolution), outputs (⟨U⟩ lab, Ũ, ⟨U_z⟩, ⟨U_b⟩ body, η), the wall time, and optionally the
    error estimate, the physical scales (``length_m``, ``time_s``) and the head."""

    species: str | None
    chirality: str
    model: str
    gait: dict[str, float]
    L: float
    eps: float
    c0: float
    resolution: dict[str, int]
    U_mean: list[float]
    U_tilde: float
    Uz_mean: float
    Ub_mean: list[float]
    eta: float
    wall_time: float = 0.0
    error_estimate: float | None = None
    scales: dict[str, float] | None = field(default=None)
    accuracy: dict[str, Any] | None = field(default=None)
    #: the head (head_radius, head_aspect, head_gap, centre_z), None when headless
    head: dict[str, float] | None = field(default=None)

    @classmethod
    def from_result(cls, result: SwimResult, *, species: str | None = None,
                    scales: Scales | None = None) -> RunRecord:
        """The record of a :class:`SwimResult`; the gait's own scales unless given."""
        g = result.gait
        acc = result.accuracy
        if scales is None and g.has_scales:
            scales = Scales.from_wave(g.k_m, g.c_m)
        solver = result.solver
        res = dict(result.resolution.as_dict())
        if solver is not None:
            res.update(graded_panels=solver.disc.panels, nodes=solver.disc.size)
        return cls(
            species=species, chirality=g.chirality.label, model=result.model,
            gait={k: float(getattr(g, k)) for k in GAIT_FIELDS}, L=float(result.L),
            eps=float(result.eps), c0=float(result.c0), resolution=res,
            U_mean=_floats(result.U_mean), U_tilde=float(result.U_tilde),
            Uz_mean=float(result.Uz_mean), Ub_mean=_floats(result.Ub_mean),
            eta=float(result.eta), wall_time=float(result.wall_time),
            error_estimate=None if acc is None else acc.estimate,
            scales=None if scales is None else {"length_m": scales.length,
                                                "time_s": scales.time},
            accuracy=None if acc is None else acc.as_dict(),
            head=None if g.head is None else {
                **g.head.as_dict(g.a), **({} if solver is None else
                                          {"centre_z": float(solver.head_centre[2])})})

    # ------------------------------------------------------------------ derived
    @property
    def direction(self) -> str:
        """``with`` the wave (⟨U_z⟩ > 0) or ``against`` it."""
        return "with" if self.Uz_mean > 0 else "against"

    @property
    def tolerance(self) -> float:
        """The tolerance the result was certified to (the default for an older record)."""
        return float((self.accuracy or {}).get("tolerance", TOLERANCE))

    @property
    def converged(self) -> bool | None:
        """Whether the result met its tolerance (None if not estimated)."""
        if self.accuracy and "converged" in self.accuracy:
            return bool(self.accuracy["converged"])
        if self.error_estimate is None:
            return None
        return bool(self.error_estimate <= self.tolerance)

    @property
    def U_mean_si(self) -> list[float] | None:
        """⟨U⟩ in m/s (None without physical scales)."""
        if not self.scales:
            return None
        v = self.scales["length_m"] / self.scales["time_s"]
        return [x * v for x in self.U_mean]

    # ------------------------------------------------------------------ forms
    def as_json(self) -> dict[str, Any]:
        """The JSON object of ``superhelix simulate --json`` (fields, derived values, units);
        strict JSON: a non-finite number (an infinite error estimate) is null."""
        out = asdict(self)
        out.update(modes=self.resolution.get("modes"), direction=self.direction,
                   converged=self.converged, tolerance=self.tolerance,
                   U_mean_si=self.U_mean_si, units=UNITS)
        return strict_json(out)

    def as_row(self) -> dict[str, Any]:
        """Flat form (columns :data:`ROW_FIELDS`): the sweep CSV."""
        res = self.resolution
        row: dict[str, Any] = {"species": self.species, "chirality": self.chirality,
                               "model": self.model, **self.gait, "eps": self.eps,
                               "modes": res.get("modes"), "panels": res.get("panels"),
                               "time_samples": res.get("time_samples")}
        row.update(zip(("U_x", "U_y", "U_z"), self.U_mean, strict=True))
        row.update(zip(("Ub_x", "Ub_y", "Ub_z"), self.Ub_mean, strict=True))
        row.update(U_tilde=self.U_tilde, Uz_mean=self.Uz_mean, eta=self.eta,
                   wall_time=self.wall_time, error_estimate=self.error_estimate,
                   converged=self.converged, tolerance=self.tolerance)
        return row

    def as_metadata(self, **extra: Any) -> dict[str, str]:
        """MCAP metadata (string → strict JSON text) of the record, plus ``extra`` entries."""
        items = {f.name: getattr(self, f.name) for f in fields(self)}
        items.update(extra)
        return {k: json.dumps(strict_json(v)) for k, v in items.items()}

    @classmethod
    def from_metadata(cls, records: Mapping[str, str]) -> tuple[RunRecord | None,
                                                                dict[str, Any]]:
        """Back from :meth:`as_metadata`: the record (None when a field is missing or does not
        parse) and every entry parsed (JSON where it parses, else the text)."""
        parsed: dict[str, Any] = {}
        for key, value in records.items():
            try:
                parsed[key] = json.loads(value)
            except (TypeError, ValueError):
                parsed[key] = value
        names = [f.name for f in fields(cls)]
        try:
            record = cls(**{n: parsed[n] for n in names if n in parsed})
            float(record.U_tilde), len(record.U_mean), dict(record.gait)
        except (TypeError, ValueError, KeyError):
            record = None
        return record, parsed


