"""Grids of gait parameters: axes from text, their Cartesian product as points, a stable key.

An axis is ``NAME=START:STOP:COUNT`` (COUNT values, both ends included) or ``NAME=V1,V2,…``.
A point is a plain dict: ``species`` (or None), ``chirality`` ('same'/'opposite'), ``model``,
the gridded and fixed gait fields (simulation values: no wavelength correction for a field that
is given), and optionally ``eps`` (fixed slenderness: ``a = eps · L(0)``). Its key is a hash of
its canonical JSON, so a rerun of the same sweep recognises finished points.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from ..model.errors import SuperhelixError
from ..model.gait import GAIT_FIELDS

__all__ = ["AXES", "parse_axis", "expand", "point_key"]

#: Names that may be gridded or fixed.
AXES = (*GAIT_FIELDS, "eps")
#: Most points one sweep may have: each is a certified solve of about a second, so this is
#: already weeks of work on one machine, and the grid and its results fit in memory.
MAX_POINTS = 100_000


def parse_axis(text: str, option: str = "--grid") -> tuple[str, list[float]]:
    """``R=1:10:19`` → ("R", [1.0, 1.5, …, 10.0]); ``r=0,0.1`` → ("r", [0.0, 0.1]); messages
    name ``option``."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep or name not in AXES:
        raise SuperhelixError(f"{option} {text!r} is not NAME=START:STOP:COUNT or NAME=V1,V2,...: "
                              f"allowed names {', '.join(AXES)}")
    bad = SuperhelixError(f"{option} {text!r}: values must be START:STOP:COUNT (COUNT >= 1) "
                          "or a comma-separated list of numbers")
    if ":" in spec:
        try:
            start, stop, count = spec.split(":")
            lo, hi, n = float(start), float(stop), int(count)
        except ValueError:
            raise bad from None
        if n < 1:
            raise bad
        if n > MAX_POINTS:  # before the values are made: a COUNT of 1e9 would need 8 GB
            raise SuperhelixError(f"{option} {text!r}: COUNT = {n} is out of range: allowed "
                                  f"1 <= COUNT <= {MAX_POINTS} (points per sweep)")
        values = np.linspace(lo, hi, n)
    else:
        try:
            values = np.array([float(v) for v in spec.split(",")])
        except ValueError:
            raise bad from None
    if not np.all(np.isfinite(values)):
        raise SuperhelixError(f"{option} {text!r}: {values[~np.isfinite(values)][0]} is not a "
                              "finite number: allowed finite values")
    # 12 significant digits: equal points get equal keys, and 1e-300 stays 1e-300
    return name, [float(f"{float(v):.12g}") for v in values]


def point_key(point: Mapping[str, Any]) -> str:
    """16 hex digits identifying a point (inputs only)."""
    return hashlib.sha1(json.dumps(point, sort_keys=True).encode()).hexdigest()[:16]


def expand(axes: Iterable[tuple[str, list[float]]], fixed: Mapping[str, float] | None = None,
           species: str | None = None, chiralities: Iterable[str] = ("same",),
           models: Iterable[str] = ("sbt",)) -> list[dict[str, Any]]:
    """Every combination, in a fixed order (species, chirality, model, then the axes)."""
    axes = list(axes)
    names = [n for n, _ in axes]
    if len(set(names)) != len(names):
        raise SuperhelixError(f"an axis is given twice: {', '.join(names)}")
    fixed = dict(fixed or {})
    clash = set(fixed) & set(names)
    if clash:
        raise SuperhelixError(f"{', '.join(sorted(clash))} both fixed and gridded")
    if "eps" in fixed or "eps" in names:
        if "a" in fixed or "a" in names:
            raise SuperhelixError("give either a or eps, not both")
    chiralities, models = list(chiralities), list(models)
    total = len(chiralities) * len(models) * int(np.prod([len(v) for _, v in axes] or [1]))
    if total > MAX_POINTS:
        raise SuperhelixError(f"the grid has {total} points: allowed at most {MAX_POINTS} per "
                              "sweep (fewer values per axis, or several sweeps)")
    points = []
    for chirality, model in itertools.product(chiralities, models):
        for values in itertools.product(*(v for _, v in axes)):
            point: dict[str, Any] = {"species": species, "chirality": chirality,
                                     "model": model}
            point.update(fixed)
            point.update(zip(names, values, strict=True))
            points.append(point)
    return points
