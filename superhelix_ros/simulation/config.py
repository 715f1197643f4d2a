"""The swimmer's settings: one table of every parameter (name, type, default, range, meaning),
and the whole-set validation that turns a parameter set into a gait, a resolution and run
settings (or one error naming the value and the allowed range).

The node declares its ROS parameters from :data:`PARAMETERS`; nothing here imports ROS, so the
validation tests without a ROS graph.

Species semantics: the gait fields R, K, r, c, N, a are the *simulated* values (after the
2-D → 3-D conversion of the preset, model.md §6). When ``species`` or ``chirality`` changes,
every gait field not changed in the same request is taken from the new preset
(:func:`preset_fields`); ``species = "custom"`` uses the fields as given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..model.errors import GaitError, SuperhelixError
from ..model.gait import Gait
from ..model.resolution import Resolution, check_modes, default_resolution
from ..model.species import gait_from, preset, species_names
from ..model.swimming import MODELS
from ..model.units import Scales

__all__ = [
    "CUSTOM",
    "GAIT_FIELDS",
    "ParamSpec",
    "PARAMETERS",
    "RunSettings",
    "SwimmerConfig",
    "ConfigError",
    "defaults",
    "preset_fields",
    "validate",
]

#: ``species`` value for a gait given field by field (no preset, no physical scales).
CUSTOM = "custom"
GAIT_FIELDS = ("R", "K", "r", "c", "N", "a")
#: Changing one of these re-derives the gait fields from the preset.
PRESET_KEYS = ("species", "chirality")


class ConfigError(SuperhelixError):
    """A parameter set that cannot run (the message names the value and the allowed range)."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: its default (whose Python type is the parameter type), inclusive range
    ``[low, high]`` for numbers, allowed ``choices`` for strings, the unit and what it does."""

    name: str
    default: bool | int | float | str
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    unit: str = ""

    @property
    def kind(self) -> type:
        """bool, int, float or str."""
        return type(self.default)

    def check(self, value: Any) -> Any:
        """The value if it has this parameter's type and range, else ConfigError."""
        kind = self.kind
        ok_type = isinstance(value, kind) and not (kind is not bool and isinstance(value, bool))
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            ok_type, value = True, float(value)
        if not ok_type:
            raise ConfigError(f"{self.name} = {value!r} has the wrong type: allowed "
                              f"{kind.__name__}")
        if kind in (int, float):
            if not math.isfinite(value) or not self.low <= value <= self.high:
                raise ConfigError(f"{self.name} = {value!r} is out of range: allowed "
                                  f"{self.low:g} <= {self.name} <= {self.high:g}")
        if self.choices is not None and value not in self.choices:
            raise ConfigError(f"{self.name} = {value!r} is not allowed: allowed "
                              f"{', '.join(self.choices)}")
        return value


_CULICOIDES = preset("culicoides_melleus", "opposite")
_SPECIES_CHOICES = (*species_names(), CUSTOM)

PARAMETERS: dict[str, ParamSpec] = {p.name: p for p in [
    # the gait (model.md §1, dimensionless); defaults are replaced by the species preset
    ParamSpec("species", "culicoides_melleus", "species preset (model.md §6) or 'custom'",
              choices=_SPECIES_CHOICES),
    ParamSpec("chirality", "opposite", "minor vs major helix handedness",
              choices=("same", "opposite")),
    ParamSpec("R", _CULICOIDES.R, "major amplitude A_M k_m (> 0)", 0.0, 100.0),
    ParamSpec("K", _CULICOIDES.K, "wavenumber ratio k_M/k_m (> 0)", 0.0, 10.0),
    ParamSpec("r", _CULICOIDES.r, "amplitude ratio A_m/A_M", 0.0, 1.0),
    ParamSpec("c", _CULICOIDES.c, "wave-speed ratio c_M/c_m", -10.0, 10.0),
    ParamSpec("N", _CULICOIDES.N, "major wavelengths on the body (> 0)", 0.0, 20.0),
    ParamSpec("a", _CULICOIDES.a, "filament radius a_r k_m (> 0, eps = a/L <= 0.05)", 0.0, 10.0),
    ParamSpec("model", "sbt", "hydrodynamic model", choices=tuple(MODELS)),
    ParamSpec("modes", 0, "Legendre modes M (0: default resolution)", 0, 1000),
    ParamSpec("panels", 0, "quadrature panels (0: default resolution)", 0, 1000),
    ParamSpec("time_samples", 8, "solves per period (body twist and force density)", 3, 64),
    # physical scales (REP-103 SI output)
    ParamSpec("length_scale", 0.0, "1/k_m in m (0: from the species)", 0.0, 1.0, unit="m"),
    ParamSpec("time_scale", 0.0, "1/(c_m k_m) in s (0: from the species)", 0.0, 1000.0,
              unit="s"),
    ParamSpec("viscosity", 1e-3, "fluid viscosity for the force density", 1e-6, 100.0,
              unit="Pa s"),
    # the run
    ParamSpec("publish_rate", 200.0, "pose, twist, odometry (and /clock, /tf) rate", 1.0,
              1000.0, unit="Hz"),
    ParamSpec("cloud_rate", 30.0, "flagellum point cloud and marker rate (0: off)", 0.0, 200.0,
              unit="Hz"),
    ParamSpec("path_rate", 10.0, "trail (nav_msgs/Path) rate (0: off)", 0.0, 200.0, unit="Hz"),
    ParamSpec("path_length", 500, "poses kept in the trail (one per path message)", 0, 100000),
    ParamSpec("real_time_factor", 1.0, "simulated seconds per wall-clock second", 1e-3, 1e3),
    ParamSpec("steps_per_period", 8, "smallest number of integration steps per beat period "
              "(sub-steps per tick as needed)", 4, 4096),
    ParamSpec("publish_clock", False, "publish simulation time on /clock"),
    ParamSpec("world_frame", "odom", "world-fixed frame (REP-105)"),
    ParamSpec("body_frame", "base_link", "body frame (REP-105)"),
    ParamSpec("cloud_stride", 1, "publish every n-th quadrature node in the cloud", 1, 100),
    ParamSpec("marker_points", 100, "points of the LINE_STRIP marker", 2, 5000),
    ParamSpec("diagnostics_rate", 1.0, "/diagnostics rate", 0.1, 10.0, unit="Hz"),
    ParamSpec("bag_path", "", "record every published message to this MCAP file (.mcap) or "
              "rosbag2 directory ('' = off)"),
]}


def defaults() -> dict[str, Any]:
    """Parameter name → default value."""
    return {name: spec.default for name, spec in PARAMETERS.items()}


def preset_fields(species: str, chirality: str) -> dict[str, float]:
    """The simulated gait fields of a species preset (empty for 'custom')."""
    if species == CUSTOM:
        return {}
    gait = preset(species, chirality)
    return {name: getattr(gait, name) for name in GAIT_FIELDS}


@dataclass(frozen=True)
class RunSettings:
    """Everything of a parameter set that is not the gait (see :data:`PARAMETERS`)."""

    publish_rate: float
    cloud_rate: float
    path_rate: float
    path_length: int
    real_time_factor: float
    steps_per_period: int
    publish_clock: bool
    world_frame: str
    body_frame: str
    cloud_stride: int
    marker_points: int
    diagnostics_rate: float
    viscosity: float
    bag_path: str


@dataclass(frozen=True)
class SwimmerConfig:
    """A validated parameter set: gait, model, resolution, physical scales and run settings.
    ``dimensionless`` is True when no physical scales are known (then ``scales`` is 1, 1)."""

    gait: Gait
    model: str
    resolution: Resolution
    scales: Scales
    dimensionless: bool
    run: RunSettings
    values: Mapping[str, Any]

    @property
    def solve_key(self) -> tuple:
        """What the period solve depends on: equal keys share one preparation."""
        return (self.gait, self.model, self.resolution)


def _scales(values: Mapping[str, Any], gait: Gait) -> tuple[Gait, Scales, bool]:
    k_m, c_m = gait.k_m, gait.c_m
    if values["length_scale"] > 0:
        k_m = 1.0 / values["length_scale"]
    if values["time_scale"] > 0:
        if k_m is None:
            raise ConfigError(f"time_scale = {values['time_scale']:g} s needs a length scale: "
                              "set length_scale > 0 (m)")
        c_m = 1.0 / (k_m * values["time_scale"])
    gait = gait.replace(k_m=k_m, c_m=c_m)
    if gait.has_scales:
        return gait, Scales.from_wave(gait.k_m, gait.c_m), False
    return gait, Scales(1.0, 1.0), True


def validate(values: Mapping[str, Any]) -> SwimmerConfig:
    """Check a whole parameter set (types, ranges, then cross-field: the gait, ε, the
    resolution) and build the configuration; raises ConfigError naming the value and limit."""
    missing = set(PARAMETERS) - set(values)
    if missing:
        raise ConfigError(f"parameters missing: {', '.join(sorted(missing))}")
    unknown = set(values) - set(PARAMETERS)
    if unknown:
        raise ConfigError(f"unknown parameters: {', '.join(sorted(unknown))}: allowed "
                          f"{', '.join(PARAMETERS)}")
    vals = {name: PARAMETERS[name].check(value) for name, value in values.items()}
    try:
        species = None if vals["species"] == CUSTOM else vals["species"]
        gait = gait_from(species, vals["chirality"], **{k: vals[k] for k in GAIT_FIELDS})
        gait, scales, dimensionless = _scales(vals, gait)
        resolution = _resolution(vals, gait)
    except ConfigError:
        raise
    except SuperhelixError as err:
        raise ConfigError(str(err)) from None
    run = RunSettings(**{name: vals[name] for name in RunSettings.__dataclass_fields__})
    return SwimmerConfig(gait, vals["model"], resolution, scales, dimensionless, run, vals)


def _resolution(vals: Mapping[str, Any], gait: Gait) -> Resolution:
    modes = vals["modes"] or None
    if modes is not None and vals["model"] == "sbt":
        check_modes(modes, gait.epsilon)
    res = default_resolution(gait.minor_waves, gait.epsilon, gait.steepness, modes=modes,
                             panels=vals["panels"] or None, time_samples=vals["time_samples"])
    if res.modes < 2:
        raise GaitError(f"modes = {res.modes} is too few: allowed modes >= 2")
    return res
