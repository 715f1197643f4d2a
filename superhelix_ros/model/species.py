"""Species presets (docs/model.md §6): the dimensional table, the published dimensionless inputs and
the 2-D → 3-D minor-wavelength conversion.

Published K, R and a are measured with the two-dimensional minor wavelength λ_s. A preset
loaded with chirality χ simulates ``K = K_s/f``, ``R = R_s f``, ``a = a_s f`` with
``f = 1 - χ α K_s`` and ``α = 1/sqrt(1 + R_s² K_s²)``; r, c and N are unchanged. Physical scales:
``k_m = R / A_M`` with the simulated R, and ``c_m`` from the dimensional table.
"""

from __future__ import annotations

from dataclasses import dataclass

from .chirality import Chirality
from .errors import SpeciesError
from .gait import Gait
from .geometry import alpha
from .units import MICRO

__all__ = ["Species", "SPECIES", "species_names", "get_species", "preset", "gait_from",
           "wavelength_factor"]


@dataclass(frozen=True)
class Species:
    """One row of both tables of docs/model.md §6 (dimensional lengths in µm, rates in Hz, speeds in
    µm/s; None where the table is blank; ``relative`` when only relative lengths are known).
    ``published`` holds the paper's SBT predictions (Ũ+, Ũ−, η+, η−) where given."""

    name: str
    latin: str
    lambda_M: float | None
    A_M: float | None
    f_M: float | None
    c_M: float | None
    lambda_m: str | float | None
    A_m: str | float | None
    f_m: float | None
    c_m: float | None
    diameter: float | None
    V_sperm: float | None
    K_s: float
    R_s: float
    r: float
    c: float
    N: float
    a_s: float
    V: float | None
    relative: bool = False
    published: dict[str, float] | None = None
    converged: dict[str, float] | None = None


SPECIES: dict[str, Species] = {
    s.name: s
    for s in [
        Species("aedes_notoscriptus", "Aedes notoscriptus", 28, 3.67, 3.4, 95.2, 6.8, 1.83, 34,
                231.2, 0.55, None, 0.24, 3.4, 0.5, 0.41, 1, 0.25, None),
        Species("bacillus_rossius", "Bacillus rossius", 40, 12, 12, 480, 17.9, 1.1, 40, 716, 0.74,
                None, 0.45, 4.2, 0.092, 0.67, 1.5, 0.13, None),
        Species("ceratitis_capitata", "Ceratitis capitata", 30, 20, 4, 120, "7-8", "1-2", 20, 150,
                0.68, 16, 0.25, 16.8, 0.075, 0.8, 4, 0.28, 0.11),
        Species("culicoides_melleus", "Culicoides melleus", 54.1, 2.1, None, None, 8.7, 0.8, 8.2,
                80, 0.77, 8.3, 0.16, 1.5, 0.38, 0.0, 3, 0.28, 0.10,
                published={"U+": 0.051, "U-": 0.15, "eta+": 0.0030, "eta-": 0.015},
                converged={"U+": 0.05126, "U-": 0.1501, "eta+": 0.003081, "eta-": 0.01488,
                           "Uz+": -0.05125, "Uz-": -0.1501}),
        Species("drosophila_obscura", "Drosophila obscura", 45, 16, None, None, 13.3, 0.5, 20.4,
                271, 0.76, None, 0.30, 7.6, 0.03, 0.0, 1, 0.18, None),
        Species("lygaeus", "Lygaeus", 1, 0.1, None, None, 0.21, 0.014, 130, None, 0.024, None,
                0.21, 3, 0.14, 0.0, 1, 0.34, None, relative=True),
        Species("megaselia_scalaris", "Megaselia scalaris", 68, 9.3, 3.1, 210.8, 7, 0.5, None,
                None, 0.78, 12.7, 0.10, 8.3, 0.05, 0.0, 1, 0.35, None),
        Species("tenebrio_molitor", "Tenebrio molitor", 25, 12, 1.85, 55, 9, 3.5, 17.5, 170, 0.79,
                58, 0.36, 8.4, 0.29, 0.32, 4, 0.28, 0.34,
                published={"U+": 0.40, "U-": 0.41, "eta+": 0.012, "eta-": 0.0086},
                converged={"U+": 0.4260, "U-": 0.4184, "eta+": 0.01379, "eta-": 0.00895,
                           "Uz+": -0.3649, "Uz-": 0.4182}),
    ]
}


def species_names() -> list[str]:
    """The eight preset names (snake_case of the Latin name)."""
    return list(SPECIES)


def get_species(name: str) -> Species:
    """Species by name (case-insensitive, spaces or hyphens allowed for underscores)."""
    key = name.strip().lower().replace(" ", "_").replace("-", "_")
    if key not in SPECIES:
        raise SpeciesError(f"species = {name!r} is not known: allowed {', '.join(SPECIES)}")
    return SPECIES[key]


def wavelength_factor(species: Species, chirality: Chirality | str | int) -> float:
    """``f = 1 - χ α K_s``: 3-D minor wavelength ``λ_m = λ_s / f`` (α from R_s, K_s)."""
    chi = int(Chirality.parse(chirality))
    return 1.0 - chi * alpha(species.R_s, species.K_s) * species.K_s


def preset(name: str, chirality: Chirality | str | int, **overrides: float) -> Gait:
    """Simulation gait of a species with the 2-D → 3-D conversion applied (docs/model.md §6).

    ``overrides`` (any of R, K, r, c, N, a, k_m, c_m) are simulation values used as given. The
    physical scales are ``k_m = R/A_M`` (simulated R, A_M in µm → 1/m) and ``c_m`` (µm/s → m/s)
    where the table has them; a user-given R changes k_m only if k_m is not given too.
    """
    sp = get_species(name)
    chi = Chirality.parse(chirality)
    f = wavelength_factor(sp, chi)
    values = {"R": sp.R_s * f, "K": sp.K_s / f, "r": sp.r, "c": sp.c, "N": sp.N,
              "a": sp.a_s * f}
    unknown = set(overrides) - set(values) - {"k_m", "c_m"}
    if unknown:
        raise SpeciesError(f"cannot override {sorted(unknown)}: allowed R, K, r, c, N, a, k_m, c_m")
    values.update({k: v for k, v in overrides.items() if k in values and v is not None})
    k_m = overrides.get("k_m")
    if k_m is None and sp.A_M is not None and not sp.relative:
        k_m = values["R"] / (sp.A_M * MICRO)
    c_m = overrides.get("c_m")
    if c_m is None and sp.c_m is not None and not sp.relative:
        c_m = sp.c_m * MICRO
    return Gait(chirality=chi, k_m=k_m, c_m=c_m, **values)


def gait_from(species: str | None, chirality: Chirality | str | int,
              **fields: float | None) -> Gait:
    """:meth:`Gait.from_preset` with ``fields`` as simulation values when a species is given,
    else :meth:`Gait.from_fields` (every field but c needed)."""
    if species:
        return preset(species, chirality, **fields)
    return Gait.from_fields(chirality, **fields)
