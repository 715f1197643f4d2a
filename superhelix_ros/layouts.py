"""Where several swimmers start, for ``superhelix interact`` (docs/model.md §9): side by side
from the command line, or any layout from a YAML file. Bad input raises SuperhelixError with
one line naming the value and what is allowed; a key given twice in one mapping is bad input
(YAML would keep the last silently), a key overriding a merged anchor (``<<: *s``) is not.

A layout file::

    swimmers:                       # one entry per swimmer, 1 to MAX_SWIMMERS
      - species: culicoides_melleus # or the gait fields R, K, r, N, a (all five)
        chirality: opposite         # same or opposite (default opposite)
        position: [0, 0, 0]         # body origin, model lengths (default the origin)
        orientation: [1, 0, 0, 0]   # unit quaternion w, x, y, z (default the identity)
        phase: 0.0                  # start phase, rad (default 0)
        head_radius: 3.0            # optional: a head (docs/model.md §8), with
        head_aspect: 1.5            #   head_aspect (default 1) and head_gap (default 2a)
        load:                       # optional (docs/model.md §8): all keys optional
          force: [0, 0, 0.5]        #   model units (mu = 1), in frame (lab or body)
          torque: [0, 0, 0]
          frame: lab
          at: origin                #   or head: where the force acts
          moment: [0, 1, 0]         #   a magnetic moment (body frame) in the lab field,
          field: [0, 0, 0.1]        #   rotating about lab z at field_frequency (rad per
          field_frequency: 0        #   time unit)
    wall:                           # optional: a no-slip plane
      point: [-100, 0, 0]
      normal: [1, 0, 0]             # into the fluid
"""

from __future__ import annotations

import math
import reprlib
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .model import GAIT_FIELDS, Chirality, SuperhelixError, gait_from
from .model.gait import Gait
from .model.head import Head
from .model.interaction import SwimmerStart
from .model.kinematics import Pose
from .model.loads import Load
from .model.wall import Wall
from .paths import read_config_text

__all__ = ["MAX_SWIMMERS", "MAX_EXTENT", "OPTIONS", "side_by_side", "load_layout"]

#: Most swimmers in one run.
MAX_SWIMMERS = 16
#: Largest coordinate, spacing or wall distance (model lengths).
MAX_EXTENT = 1e7
_HEAD_KEYS = ("head_radius", "head_aspect", "head_gap")
_SWIMMER_KEYS = {"species", "chirality", "position", "orientation", "phase", *GAIT_FIELDS,
                 *_HEAD_KEYS, "load"}
_LOAD_KEYS = ("force", "torque", "frame", "at", "moment", "field", "field_frequency")


_REPR = reprlib.Repr()  # Python 3.11: limits as attributes
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict, _REPR.maxstring, _REPR.maxother = 2, 4, 4, 60, 60


def _shown(value: Any, limit: int = 60) -> str:
    """``repr(value)`` bounded (a few items, two levels: YAML aliases can nest a small file
    into gigabytes) and cut to ``limit`` characters with an ellipsis: a message stays one
    short line whatever a file holds."""
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[:limit - 1] + "…"


def _short_words(where: str, entry: dict) -> None:
    """Refuse a text value longer than any name the layout knows (its message would be as
    long)."""
    for key, value in entry.items():
        if isinstance(value, str) and len(value) > 64:
            raise SuperhelixError(f"{where}.{key} = {_shown(value)}: allowed a name of at most "
                                  "64 characters")


def _number(name: str, value: Any, lo: float = -math.inf, hi: float = math.inf) -> float:
    """A finite number within [lo, hi]; a string that reads as one counts (YAML 1.1 reads
    ``1.0e-3`` without a sign in the exponent as text)."""
    allowed = "a finite number" if math.isinf(lo) and math.isinf(hi) else f"{lo:g} to {hi:g}"
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise SuperhelixError(f"{name} = {_shown(value)} is not a number: allowed "
                                  f"{allowed}") from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SuperhelixError(f"{name} = {_shown(value)} is not a number: allowed {allowed}")
    value = float(value)
    if not (math.isfinite(value) and lo <= value <= hi):
        raise SuperhelixError(f"{name} = {_shown(value)} is out of range: allowed {allowed}")
    return value


def _vector(name: str, value: Any, size: int = 3) -> np.ndarray:
    if not isinstance(value, list | tuple) or len(value) != size:
        raise SuperhelixError(f"{name} = {_shown(value)}: allowed a list of {size} numbers")
    return np.array([_number(f"{name}[{k}]", v, -MAX_EXTENT, MAX_EXTENT)
                     for k, v in enumerate(value)])


#: How the side-by-side settings are named in messages: as the command line's options.
OPTIONS = {"count": "--count", "spacing": "--spacing", "wall_distance": "--wall-distance"}


def side_by_side(gait: Gait, count: int, spacing: float, wall_distance: float | None,
                 names: dict[str, str] = OPTIONS, load: Load | None = None
                 ) -> tuple[list[SwimmerStart], Wall | None]:
    """``count`` copies of ``gait`` along x at ``spacing`` (swimmer k at x = k·spacing),
    their axes along z, in phase, each under ``load``; with ``wall_distance`` H the plane
    x = -H, normal +x. ``names``: how messages name the three settings (options, or a node's
    parameters)."""
    n_count, n_spacing, n_wall = names["count"], names["spacing"], names["wall_distance"]
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_SWIMMERS:
        raise SuperhelixError(f"{n_count} = {count!r}: allowed 1 to {MAX_SWIMMERS}")
    if count > 1 and spacing is None:
        raise SuperhelixError(f"{n_count} = {count} needs {n_spacing} (model lengths)")
    d = 0.0 if spacing is None else _number(n_spacing, spacing, 0.0, MAX_EXTENT)
    if count > 1 and d <= 0:
        raise SuperhelixError(f"{n_spacing} = {d!r}: allowed a positive distance, up to "
                              f"{MAX_EXTENT:g} model lengths")
    starts = [SwimmerStart(gait, Pose(np.array([k * d, 0.0, 0.0]),
                                      np.array([1.0, 0.0, 0.0, 0.0])), load=load)
              for k in range(count)]
    wall = None
    if wall_distance is not None:
        h = _number(n_wall, wall_distance, 0.0, MAX_EXTENT)
        if h <= 0:
            raise SuperhelixError(f"{n_wall} = {h!r}: allowed a positive distance")
        wall = Wall(np.array([-h, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    return starts, wall


def _swimmer(k: int, entry: Any) -> SwimmerStart:
    where = f"swimmers[{k}]"
    if not isinstance(entry, dict):
        raise SuperhelixError(f"{where} = {_shown(entry)}: allowed a mapping with species or the "
                              "gait fields, position, orientation, phase")
    unknown = sorted(set(map(str, entry)) - _SWIMMER_KEYS)
    if unknown:
        raise SuperhelixError(f"{where}: unknown key {_shown(', '.join(unknown))[1:-1]}: "
                              f"allowed {', '.join(sorted(_SWIMMER_KEYS))}")
    _short_words(where, entry)
    fields = {name: _number(f"{where}.{name}", entry[name])
              for name in GAIT_FIELDS if name in entry}
    species = entry.get("species")
    if species is not None and not isinstance(species, str):
        raise SuperhelixError(f"{where}.species = {_shown(species)}: allowed a species name")
    missing = Gait.missing_fields(fields) if species is None else []
    if missing:
        raise SuperhelixError(f"{where}: without species give the whole gait: missing "
                              f"{', '.join(missing)}")
    head = {name: _number(f"{where}.{name}", entry[name]) for name in _HEAD_KEYS
            if name in entry}
    if head and "head_radius" not in head:
        verb = "needs" if len(head) == 1 else "need"
        raise SuperhelixError(f"{where}: {' and '.join(head)} {verb} head_radius")
    try:
        chirality = Chirality.parse(entry.get("chirality", "opposite"))
        gait = gait_from(species, chirality, **fields)
        if head:
            gait = gait.replace(head=Head(head["head_radius"], head.get("head_aspect", 1.0),
                                          head.get("head_gap")))
    except (SuperhelixError, ValueError, TypeError) as err:
        raise SuperhelixError(f"{where}: {err}") from None
    position = _vector(f"{where}.position", entry.get("position", [0.0, 0.0, 0.0]))
    q = _vector(f"{where}.orientation", entry.get("orientation", [1.0, 0.0, 0.0, 0.0]), 4)
    norm = float(np.linalg.norm(q))
    if not abs(norm - 1.0) <= 1e-6:
        raise SuperhelixError(f"{where}.orientation = {q.tolist()} has norm {norm:.6g}: "
                              "allowed a unit quaternion (w, x, y, z)")
    phase = _number(f"{where}.phase", entry.get("phase", 0.0), -1e6, 1e6)
    load = None if entry.get("load") is None else _load(f"{where}.load", entry["load"], gait)
    return SwimmerStart(gait, Pose(position, q / norm), phase, load)


def _load(where: str, entry: Any, gait: Gait) -> Load:
    """A swimmer's ``load:`` mapping (module docstring) as a :class:`~.model.loads.Load`."""
    if not isinstance(entry, dict):
        raise SuperhelixError(f"{where} = {_shown(entry)}: allowed a mapping with force, torque, "
                              "frame, at, moment, field, field_frequency")
    unknown = sorted(set(map(str, entry)) - set(_LOAD_KEYS))
    if unknown:
        raise SuperhelixError(f"{where}: unknown key {_shown(', '.join(unknown))[1:-1]}: "
                              f"allowed {', '.join(_LOAD_KEYS)}")
    _short_words(where, entry)
    vectors = {name: _vector(f"{where}.{name}", entry[name])
               for name in ("force", "torque", "moment", "field") if name in entry}
    at = entry.get("at", "origin")
    if at not in ("origin", "head"):
        raise SuperhelixError(f"{where}.at = {_shown(at)}: allowed origin or head")
    if at == "head" and gait.head is None:
        raise SuperhelixError(f"{where}.at = head needs a head (head_radius)")
    if ("moment" in vectors) != ("field" in vectors):
        raise SuperhelixError(f"{where}: a magnetic torque needs both field and moment")
    wrench = "force" in vectors or "torque" in vectors
    idle = [k for k in ("frame", "at") if k in entry and not wrench]
    if "field_frequency" in entry and "field" not in vectors:
        idle.append("field_frequency")
    if idle:  # as the command line's options
        raise SuperhelixError(f"{where}: {', '.join(idle)} would do nothing (frame and at need "
                              "force or torque, field_frequency needs field and moment)")
    rate = _number(f"{where}.field_frequency", entry.get("field_frequency", 0.0))
    try:
        return Load(frame=entry.get("frame", "lab"), at_head=at == "head", field_rate=rate,
                    **vectors)
    except SuperhelixError as err:
        raise SuperhelixError(f"{where}: {err}") from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice in one mapping (it would keep the
    last silently: ``R: 5`` then ``R: 8``). Each mapping's own keys are checked once, before
    merged keys (``<<: *anchor``, which its own keys may override) are flattened into it."""

    def flatten_mapping(self, node):
        checked = self.__dict__.setdefault("_checked", set())
        if id(node) not in checked:
            checked.add(id(node))
            seen: set = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node)
                try:
                    repeated = key in seen
                    seen.add(key)
                except TypeError:  # an unhashable key: construct_mapping says so
                    break
                if repeated:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"key {_shown(key)} given twice: allowed once per mapping",
                        key_node.start_mark)
        super().flatten_mapping(node)


def load_layout(path: str | Path) -> tuple[list[SwimmerStart], Wall | None]:
    """The swimmers and the wall of a layout file (module docstring)."""
    path = Path(path)
    text = read_config_text(path, "the layout")  # a FIFO, a device, over 1 MB: one line
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as err:
        first = str(err).splitlines()[0]
        if isinstance(err, yaml.MarkedYAMLError) and err.problem:
            mark = err.problem_mark
            first = err.problem + (f" (line {mark.line + 1})" if mark is not None else "")
        raise SuperhelixError(f"malformed layout {path}: {first}") from None
    except RecursionError:
        raise SuperhelixError(f"malformed layout {path}: nested too deeply (allowed a mapping "
                              "of swimmers and wall, a few levels deep)") from None
    if not isinstance(data, dict) or "swimmers" not in data:
        raise SuperhelixError(f"layout {path}: allowed a mapping with a list 'swimmers' and an "
                              "optional 'wall'")
    unknown = sorted(set(map(str, data)) - {"swimmers", "wall"})
    if unknown:
        raise SuperhelixError(f"layout {path}: unknown key {', '.join(unknown)}: allowed "
                              "swimmers, wall")
    entries = data["swimmers"]
    if not isinstance(entries, list) or not 1 <= len(entries) <= MAX_SWIMMERS:
        raise SuperhelixError(f"layout {path}: swimmers = {_shown(entries)}: allowed a list of 1 "
                              f"to {MAX_SWIMMERS} swimmers")
    starts = [_swimmer(k, e) for k, e in enumerate(entries)]
    wall = None
    if data.get("wall") is not None:
        spec = data["wall"]
        if not isinstance(spec, dict) or set(map(str, spec)) != {"point", "normal"}:
            raise SuperhelixError(f"layout {path}: wall = {_shown(spec)}: allowed a mapping with "
                                  "point and normal (3 numbers each)")
        normal = _vector("wall.normal", spec["normal"])
        if not np.linalg.norm(normal) > 1e-300:
            raise SuperhelixError(f"wall.normal = {normal.tolist()}: allowed a non-zero vector")
        wall = Wall(_vector("wall.point", spec["point"]), normal)
    return starts, wall
