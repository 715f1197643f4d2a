"""The paper's figures (docs/model.md §5–6) from sweeps this module runs or reuses.

Each figure ``NAME.png`` is written with its data beside it, ``NAME.csv`` (for a sweep, the
resumable results file itself: a rerun reuses every finished point). ``reduced`` uses coarse
grids (a quick check; the solver resolution is the default either way).

* ``species``: Ũ± and η± of every preset (SBT) with the measured V = V_sperm / c_m;
* ``kinematics``: Culicoides (same chirality) body- and lab-frame velocities over one period
  for c = 0 and c = 0.4 (the lab frame does not depend on c, the body frame does);
* ``rr_maps``: R–r maps (K = 0.16, a = 0.28, N = 3, no correction) of the body-frame speed
  |⟨U_b⟩|, Ũ and ⟨U_z⟩ with the ⟨U_z⟩ = 0 contour, both chiralities;
* ``sbt_vs_rft``: Culicoides and Tenebrio presets, r from 0 to 0.5, Ũ and ⟨U_z⟩ by SBT and RFT;
* ``asymptotics``: |⟨U_b,z⟩|/r² over (R, K) at r = 0.01, ε = 1e-3 (N = 2): the small-amplitude
  formula (a body-frame mean of U_z), RFT and SBT. Ũ itself is in the CSV: it dips where the
  period screw's axis tilts away from z, which the formula does not describe;
* ``head``: Ũ and η against the head radius for c = 0, 0.4 and 1, Culicoides and Tenebrio,
  both chiralities (docs/model.md §8.1): without a head c does nothing, with one it does;
* ``higdon``: a regular helix (r = 0) rotated behind a spherical head, Higdon's efficiency
  against the pitch angle and against the flagellar length over the head radius;
* ``stepout``: a rigid helix with a head steered by a rotating field, its mean speed against
  the field frequency, with Adler's law (docs/model.md §8.3);
* ``wall`` and ``pair``: swimmers beside a wall and side by side (:mod:`.interaction_figures`,
  docs/model.md §9).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..model.accuracy import TOLERANCE
from ..model.asymptotics import small_amplitude_speed
from ..model.certify import swim
from ..model.chirality import Chirality
from ..model.errors import SuperhelixError
from ..model.gait import Gait
from ..model.head import Head
from ..model.kinematics import quat_to_matrix
from ..model.loads import Load, helical_drive
from ..model.slenderness import log_parameter
from ..model.species import SPECIES, preset
from ..model.swimming import PERIOD, Swimmer
from ..pyplot import pyplot
from .grid import expand, parse_axis
from .interaction_figures import MAKERS as INTERACTION_MAKERS
from .interaction_figures import TEXTS as INTERACTION_TEXTS
from .runner import run_sweep
from .store import ResultStore

__all__ = ["FIGURES", "make_figures"]

FIGURES = ("species", "kinematics", "rr_maps", "sbt_vs_rft", "asymptotics", "head", "higdon",
           "stepout", "wall", "pair")
CHIRALITIES = tuple(c.label for c in Chirality)


#: Title and caption of every figure (what is shown, and how to read it).
TEXTS = {
    "species": (
        "Species presets, SBT (2-D → 3-D minor wavelength applied)",
        ("Mean swimming speed and hydrodynamic efficiency of each preset for both chiralities; "
         "stars: measured sperm speed V_sperm/c_m where known.")),
    "kinematics": (
        "Culicoides melleus (same chirality): velocities over one period",
        ("Top: body-frame velocity U(t). Bottom: lab-frame velocity E(t)U(t). The two lab panels "
         "are identical: the major wave speed c only rotates the shape about z, so it changes "
         "the body-frame signals but not the lab-frame motion (docs/model.md §2).")),
    "rr_maps": (
        "Swimming over the R–r plane: K = 0.16, a = 0.28, N = 3 (simulation inputs)",
        ("Dashed black: ⟨U_z⟩ = 0, across which the swimming direction reverses. Same "
         "chirality: ⟨U_z⟩ < 0 everywhere, so no contour. Right column, red: the cell swims with "
         "the wave (+z); blue: against it.")),
    "sbt_vs_rft": (
        "Non-local effects: SBT vs RFT, presets with r varied",
        ("Blue: slender body theory (non-local); red: resistive force theory (local drag only). "
         "Solid: same chirality, dashed: opposite. ⟨U_z⟩ > 0: the cell swims with the wave.")),
    "asymptotics": (
        "Small amplitude: body-frame mean axial speed / r² at r = 0.01, ε = 1e-3, N = 2",
        ("Left: the small-amplitude RFT formula (docs/model.md §5); middle: finite-amplitude "
         "RFT; right: SBT. All three panels of a row share one colour scale; thin white lines: "
         "every other level.")),
    "head": (
        "A head behind the filament: speed and efficiency against its radius (SBT)",
        ("Colour: major wave speed c; solid: same chirality, dashed: opposite. Grey dotted: the "
         "headless swimmer, the same for every c. A vanishing head recovers it; a larger head "
         "makes c matter, because it spins at Kc against the filament (docs/model.md §8.1). "
         "The dips of Tenebrio (same, c ≠ 0) are physical: there the head's spin nearly "
         "cancels the rotation per period (below 1°), the screw axis swings off the body axis "
         "and Ũ, the long-time mean along it, falls while the body-frame mean stays near 0.48 "
         "(column Ub_z of head.csv; docs/model.md §4.3).")),
    "higdon": (
        "Helical waves with a spherical head (compare Higdon, J. Fluid Mech. 94, 1979)",
        ("Efficiency 6πbŨ²/⟨P⟩ (the power to tow the head at the mean speed over the power) of "
         "a regular helix turned behind a sphere of radius b, N helical wavelengths, filament "
         "radius a = 0.02, helix radius 1. Left: against the pitch angle at b = 1.5; right: "
         "against the length L/b at 45°. Each curve varies one parameter at a fixed N; "
         "Higdon's optimum over both (about 45°, about ten head radii) compares with the "
         "package's joint optimum, 35–40° and 12–15 head radii (docs/model.md §8.1).")),
    "stepout": (
        "Magnetic steering: a rigid helix with a head in a rotating field",
        ("Dots: mean axial speed of the simulated helix (moment across its axis) against the "
         "field's angular frequency, both in units of the step-out frequency m·B (R⁻¹)_ΩzTz "
         "(force-free, from the resistance matrix). Line: Adler's law, the field followed up "
         "to step-out, then the rotation slips, ω − √(ω² − ω_so²) (docs/model.md §8.3).")),
}


TEXTS.update(INTERACTION_TEXTS)


def _caption(fig, text: str) -> None:
    """A caption under the panels (what is shown, and how to read it)."""
    fig.text(0.5, 0.005, text, ha="center", va="bottom", fontsize=8.5, wrap=True)


def _signed_levels(Z: np.ndarray, count: int = 21) -> np.ndarray:
    """Contour levels symmetric about 0 (for a diverging colour map of a signed field)."""
    m = float(np.nanmax(np.abs(Z))) or 1.0
    return np.linspace(-m, m, count)


#: Tolerance of the points of ``superhelix figures --reduced``.
REDUCED_TOLERANCE = 1e-2


class _Context:
    def __init__(self, out: Path, reduced: bool, scheduler: str, workers: int | None,
                 progress: Callable[[str, int, int], None] | None) -> None:
        self.out, self.reduced, self.scheduler, self.workers = out, reduced, scheduler, workers
        self.progress = progress
        self.unconverged: dict[str, int] = {}
        #: every point is certified to this (a looser 1e-2 for the quick ``--reduced`` check)
        self.tol = REDUCED_TOLERANCE if reduced else TOLERANCE

    def sweep(self, name: str, points: list[dict]) -> list[dict[str, Any]]:
        report = None if self.progress is None else (
            lambda done, total: self.progress(name, done, total))
        with ResultStore(self.out / f"{name}.csv") as store:
            rows = run_sweep(points, store, self.scheduler, self.workers, tol=self.tol,
                             progress=report)
        self.unconverged[name] = sum(1 for r in rows if r["status"] == "unconverged")
        failed = [r for r in rows if r["status"] == "error"]
        if failed:
            raise SuperhelixError(f"figure {name}: {len(failed)} points failed, e.g. "
                                  f"{failed[0]['error']} (see {store.path})")
        return rows

    def finish(self, fig, name: str, bottom: float = 0.04) -> Path:
        """Title and caption of :data:`TEXTS` (the caption under the panels, in the lowest
        ``bottom`` of the figure), layout, save."""
        title, caption = TEXTS[name]
        short = sum(self.unconverged.values())
        if short:
            caption += (f" {short} points did not reach the tolerance (status 'unconverged' in "
                        "the CSV).")
        self.unconverged.clear()
        fig.suptitle(title)
        _caption(fig, caption)
        fig.tight_layout(rect=(0, bottom, 1, 1))
        return self.save(fig, name)

    def write_csv(self, name: str, rows: list[dict[str, Any]]) -> None:
        """A figure's data beside it, ``NAME.csv``."""
        _write_csv(self.out / f"{name}.csv", rows)

    def save(self, fig, name: str) -> Path:
        path = self.out / f"{name}.png"
        fig.savefig(path, dpi=110)
        pyplot("figures").close(fig)
        return path


def _species(ctx: _Context) -> Path:
    points = [p for name in SPECIES
              for p in expand([], species=name, chiralities=CHIRALITIES, models=("sbt",))]
    rows = ctx.sweep("species", points)
    plt = pyplot("figures")
    names = list(SPECIES)
    by = {(r["species"], r["chirality"]): r for r in rows}
    x = np.arange(len(names))
    fig, (ax_u, ax_e) = plt.subplots(1, 2, figsize=(13, 4.6))
    for i, chi in enumerate(CHIRALITIES):
        sign = "+" if chi == "same" else "−"
        ax_u.bar(x + (i - 0.5) * 0.38, [by[(n, chi)]["U_tilde"] for n in names], 0.38,
                 label=f"Ũ{sign} ({chi})")
        ax_e.bar(x + (i - 0.5) * 0.38, [100 * by[(n, chi)]["eta"] for n in names], 0.38,
                 label=f"η{sign} ({chi})")
    measured = [(i, SPECIES[n].V) for i, n in enumerate(names) if SPECIES[n].V is not None]
    ax_u.plot([m[0] for m in measured], [m[1] for m in measured], "k*", ms=11,
              label="measured V")
    for ax, label in ((ax_u, "Ũ = |⟨U⟩| (units of the minor wave speed c_m)"),
                      (ax_e, "efficiency η (%)")):
        ax.set_xticks(x, [SPECIES[n].latin.replace(" ", "\n", 1) for n in names], fontsize=8)
        ax.set_ylabel(label)
        ax.legend(frameon=False)
    return ctx.finish(fig, "species")


def _kinematics(ctx: _Context) -> Path:
    samples = 128
    t = PERIOD * np.arange(samples + 1) / samples
    base = preset("culicoides_melleus", "same")
    result = swim(base)
    series: dict[str, np.ndarray] = {"t": t}
    for c in (0.0, 0.4):
        swimmer = Swimmer(base.replace(c=c), result.signals)
        states = swimmer.trajectory(t)
        body = [swimmer.twist(st.t)[:3] for st in states]
        lab = [quat_to_matrix(st.pose.q) @ u for st, u in zip(states, body, strict=True)]
        for frame, values in (("body", body), ("lab", lab)):
            for k, axis in enumerate("xyz"):
                series[f"{frame}_U{axis}_c{c:g}"] = np.array(values)[:, k]
    with open(ctx.out / "kinematics.csv", "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(series)
        writer.writerows(zip(*(v.tolist() for v in series.values()), strict=True))
    plt = pyplot("figures")
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, sharey="row")
    for col, c in enumerate((0.0, 0.4)):
        for row, frame in enumerate(("body", "lab")):
            ax = axes[row, col]
            for axis in "xyz":
                ax.plot(t / PERIOD, series[f"{frame}_U{axis}_c{c:g}"], label=f"$U_{axis}$")
            ax.axhline(0, color="0.7", lw=0.6)
            ax.set_title(f"{frame} frame, c = {c:g}")
            ax.set_ylabel("velocity / c_m")
    axes[0, 1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    for ax in axes[1]:
        ax.set_xlabel("t / beat period")
    return ctx.finish(fig, "kinematics")


def _grid_arrays(rows: list[dict], xs: list[float], ys: list[float], xname: str, yname: str,
                 value: Callable[[dict], float]) -> np.ndarray:
    index = {(round(r[xname], 9), round(r[yname], 9)): r for r in rows}
    return np.array([[value(index[(round(x, 9), round(y, 9))]) for x in xs] for y in ys])


def _rr_maps(ctx: _Context) -> Path:
    R = parse_axis("R=1:9:5" if ctx.reduced else "R=1:10:19")
    r = parse_axis("r=0:0.5:6" if ctx.reduced else "r=0:0.5:11")
    fixed = {"K": 0.16, "a": 0.28, "N": 3.0, "c": 0.0}
    rows = ctx.sweep("rr_maps", expand([R, r], fixed, chiralities=CHIRALITIES))
    plt = pyplot("figures")
    quantities = {
        "|⟨U_b⟩| (body frame)": (lambda q: math.hypot(q["Ub_x"], q["Ub_y"], q["Ub_z"]), False),
        "Ũ = |⟨U⟩| (lab)": (lambda q: q["U_tilde"], False),
        "⟨U_z⟩ (lab, signed)": (lambda q: q["Uz_mean"], True),
    }
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    for i, chi in enumerate(CHIRALITIES):
        sub = [q for q in rows if q["chirality"] == chi]
        uz = _grid_arrays(sub, R[1], r[1], "R", "r", lambda q: q["Uz_mean"])
        for j, (title, (fn, signed)) in enumerate(quantities.items()):
            ax = axes[i, j]
            Z = _grid_arrays(sub, R[1], r[1], "R", "r", fn)
            if signed:
                mesh = ax.contourf(R[1], r[1], Z, levels=_signed_levels(Z), cmap="RdBu_r")
            else:
                mesh = ax.contourf(R[1], r[1], Z, levels=20, cmap="viridis")
            fig.colorbar(mesh, ax=ax, label=f"{title.split(' (')[0]} (units of c_m)")
            if uz.min() < 0 < uz.max():
                ax.contour(R[1], r[1], uz, levels=[0.0], colors="k", linewidths=1.8,
                           linestyles="--")
            ax.set(title=f"{title}, {chi} chirality", xlabel="R (major amplitude A_M k_m)",
                   ylabel="r (amplitude ratio A_m/A_M)")
    return ctx.finish(fig, "rr_maps")


def _sbt_vs_rft(ctx: _Context) -> Path:
    r = parse_axis("r=0:0.5:6" if ctx.reduced else "r=0:0.5:11")
    species = ("culicoides_melleus", "tenebrio_molitor")
    points = [p for s in species
              for p in expand([r], species=s, chiralities=CHIRALITIES, models=("sbt", "rft"))]
    rows = ctx.sweep("sbt_vs_rft", points)
    plt = pyplot("figures")
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    for i, s in enumerate(species):
        for chi, style in zip(CHIRALITIES, ("-", "--"), strict=True):
            for model, color in (("sbt", "tab:blue"), ("rft", "tab:red")):
                sub = sorted((q for q in rows if q["species"] == s and q["chirality"] == chi
                              and q["model"] == model), key=lambda q: q["r"])
                rs = [q["r"] for q in sub]
                label = f"{model.upper()} {chi}"
                axes[0, i].plot(rs, [q["U_tilde"] for q in sub], style, color=color, marker="o",
                                ms=3, label=label)
                axes[1, i].plot(rs, [q["Uz_mean"] for q in sub], style, color=color,
                                marker="o", ms=3, label=label)
        axes[0, i].set(title=SPECIES[s].latin, ylabel="Ũ = |⟨U⟩| / c_m")
        axes[1, i].set(xlabel="r (amplitude ratio)", ylabel="⟨U_z⟩ / c_m (signed)")
        axes[1, i].axhline(0, color="k", lw=0.6)
    axes[0, 1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    return ctx.finish(fig, "sbt_vs_rft")


def _asymptotics(ctx: _Context) -> Path:
    R = parse_axis("R=0.5:4:4" if ctx.reduced else "R=0.5:4:12")
    K = parse_axis("K=0.15:0.6:4" if ctx.reduced else "K=0.15:0.6:10")
    fixed = {"r": 0.01, "N": 2.0, "c": 0.0, "eps": 1e-3}
    rows = ctx.sweep("asymptotics", expand([R, K], fixed, chiralities=CHIRALITIES,
                                           models=("sbt", "rft")))
    plt = pyplot("figures")
    fig, axes = plt.subplots(2, 3, figsize=(14, 8))
    for i, chi in enumerate(CHIRALITIES):
        sign = 1 if chi == "same" else -1
        sbt = [q for q in rows if q["chirality"] == chi and q["model"] == "sbt"]
        rft = [q for q in rows if q["chirality"] == chi and q["model"] == "rft"]

        def formula(q, sign=sign):
            c0 = log_parameter(q["eps"])
            return abs(small_amplitude_speed(q["R"], q["K"], q["r"], q["N"], sign, c0))

        # the formula is the body-frame mean of U_z; Ũ (lab) can dip far below it where the
        # period screw's axis tilts away from z (its rotation per period is O(r²) too)
        panels = (("small-amplitude formula", rft, formula),
                  ("RFT |⟨U_b,z⟩|", rft, lambda q: abs(q["Ub_z"])),
                  ("SBT |⟨U_b,z⟩|", sbt, lambda q: abs(q["Ub_z"])))
        levels = None
        for j, (title, sub, fn) in enumerate(panels):
            Z = _grid_arrays(sub, R[1], K[1], "R", "K", fn) / 0.01**2
            ax = axes[i, j]
            levels = levels if levels is not None else np.linspace(0, Z.max() * 1.05, 15)
            mesh = ax.contourf(R[1], K[1], Z, levels=levels, cmap="magma", extend="max")
            ax.contour(R[1], K[1], Z, levels=levels[::2], colors="w", linewidths=0.5)
            fig.colorbar(mesh, ax=ax, label="|⟨U_b,z⟩| / (r² c_m)")
            ax.set(title=f"{title}, {chi} chirality", xlabel="R (major amplitude)",
                   ylabel="K (wavenumber ratio)")
    return ctx.finish(fig, "asymptotics")


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


#: The head figure's species and major wave speeds.
HEAD_SPECIES = ("culicoides_melleus", "tenebrio_molitor")
HEAD_SPEEDS = (0.0, 0.4, 1.0)


def _screw_angle(screw) -> float:
    """The rotation angle of a period screw, in degrees."""
    cos = (np.trace(screw.rotation) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, cos))))


def _head(ctx: _Context) -> Path:
    radii = np.geomspace(0.1, 30.0, 2 if ctx.reduced else 8)
    speeds = (1.0,) if ctx.reduced else HEAD_SPEEDS
    rows: list[dict[str, Any]] = []
    total = len(HEAD_SPECIES) * len(CHIRALITIES) * len(speeds) * (len(radii) + 1)
    for name in HEAD_SPECIES:
        for chi in CHIRALITIES:
            base = preset(name, chi)
            for c in speeds:
                for b in (0.0, *radii):
                    gait = base.replace(c=c, head=Head(float(b)) if b else None)
                    result = swim(gait, tol=ctx.tol)
                    acc = result.accuracy
                    rows.append({"species": name, "chirality": chi, "c": c, "head_radius": b,
                                 "U_tilde": result.U_tilde, "Uz_mean": result.Uz_mean,
                                 "Ub_z": float(result.Ub_mean[2]),
                                 "rotation_per_period_deg": _screw_angle(result.screw),
                                 "eta": result.eta, "error_estimate": acc.estimate,
                                 "converged": acc.converged})
                    if ctx.progress is not None:
                        ctx.progress("head", len(rows), total)
    ctx.write_csv("head", rows)
    ctx.unconverged["head"] = sum(not r["converged"] for r in rows)
    plt = pyplot("figures")
    fig, axes = plt.subplots(2, 2, figsize=(12, 7.5), sharex=True)
    colours = dict(zip(HEAD_SPEEDS, ("tab:blue", "tab:orange", "tab:green"), strict=True))
    for col, name in enumerate(HEAD_SPECIES):
        for row, (key, label, scale) in enumerate((("U_tilde", "Ũ (units of c_m)", 1.0),
                                                   ("eta", "efficiency η (%)", 100.0))):
            ax = axes[row, col]
            for chi in CHIRALITIES:
                style = "-" if chi == "same" else "--"
                mine = [r for r in rows if r["species"] == name and r["chirality"] == chi]
                bare = next(r for r in mine if r["head_radius"] == 0.0)
                ax.axhline(scale * bare[key], color="0.6", ls=":", lw=1)
                for c in speeds:
                    pts = [r for r in mine if r["c"] == c and r["head_radius"] > 0]
                    ax.plot([r["head_radius"] for r in pts], [scale * r[key] for r in pts],
                            style, color=colours[c], marker="o", ms=3,
                            label=f"c = {c:g}, {chi}")
            ax.set_xscale("log")
            ax.set_ylabel(label)
            ax.set_title(f"{SPECIES[name].latin}")
            if row == 1:
                ax.set_xlabel("head radius (units of 1/k_m)")
    axes[0, 1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=8)
    return ctx.finish(fig, "head", bottom=0.07)


def _regular_helix(pitch_deg: float, N: float, head_radius: float) -> Gait:
    """A regular helix of radius 1 and the given pitch angle, turned by c = 1, with a head."""
    return Gait(R=1.0, K=math.tan(math.radians(pitch_deg)), r=0.0, c=1.0, N=N, a=0.02,
                chirality=1, head=Head(head_radius))


def _higdon(ctx: _Context) -> Path:
    waves = (1.0, 2.0, 3.0)
    pitches = np.arange(20.0, 71.0, 10.0 if ctx.reduced else 5.0)
    radii = np.geomspace(0.5, 8.0, 5 if ctx.reduced else 13)
    rows: list[dict[str, Any]] = []
    cases = [("pitch", N, p, 1.5) for N in waves for p in pitches] + \
            [("length", N, 45.0, b) for N in waves for b in radii]
    for k, (scan, N, pitch, b) in enumerate(cases):
        result = swim(_regular_helix(pitch, N, b), tol=ctx.tol)
        rows.append({"scan": scan, "N": N, "pitch_deg": pitch, "head_radius": b,
                     "L_over_b": result.L / b, "U_tilde": result.U_tilde,
                     "efficiency": 6 * math.pi * b * result.U_tilde**2 / result.power_mean,
                     "error_estimate": result.accuracy.estimate,
                     "converged": result.accuracy.converged})
        if ctx.progress is not None:
            ctx.progress("higdon", k + 1, len(cases))
    ctx.write_csv("higdon", rows)
    ctx.unconverged["higdon"] = sum(not r["converged"] for r in rows)
    plt = pyplot("figures")
    fig, (ax_p, ax_l) = plt.subplots(1, 2, figsize=(12, 4.8))
    for N in waves:
        pts = [r for r in rows if r["scan"] == "pitch" and r["N"] == N]
        ax_p.plot([r["pitch_deg"] for r in pts], [100 * r["efficiency"] for r in pts], "o-",
                  ms=3, label=f"N = {N:g}")
        pts = [r for r in rows if r["scan"] == "length" and r["N"] == N]
        ax_l.plot([r["L_over_b"] for r in pts], [100 * r["efficiency"] for r in pts], "o-",
                  ms=3, label=f"N = {N:g}")
    ax_p.axvline(45.0, color="0.7", lw=0.8, ls="--")
    ax_l.axvline(10.0, color="0.7", lw=0.8, ls="--")
    ax_p.set(xlabel="pitch angle (degrees)", ylabel="efficiency 6πbŨ²/⟨P⟩ (%)")
    ax_l.set(xlabel="flagellar length / head radius", xscale="log",
             ylabel="efficiency 6πbŨ²/⟨P⟩ (%)")
    for ax in (ax_p, ax_l):
        ax.legend(frameon=False)
    return ctx.finish(fig, "higdon", bottom=0.09)


def _stepout(ctx: _Context) -> Path:
    gait = Gait(R=0.5, K=2.0, r=0.0, c=0.0, N=3.0, a=0.03, chirality=1, head=Head(1.0))
    result = swim(gait, tol=ctx.tol)
    swimmer = Swimmer(gait, result.signals, result.solver.head_centre)
    drive = helical_drive(swimmer.resistance(0.0))
    step_out = drive.mobility  # m·B (= 1) × (R⁻¹)_{Ωz,Tz}, force-free
    lock_speed = drive.pitch  # U_z per Ω_z
    fracs = np.linspace(0.2, 3.0, 8 if ctx.reduced else 29)
    rows = []
    for k, frac in enumerate(fracs):
        w = frac * step_out
        load = Load(moment=[1.0, 0.0, 0.0], field=[1.0, 0.0, 0.0], field_rate=w)
        periods = 30
        times = np.linspace(0.0, periods * 2 * math.pi / w, periods * 100 + 1)
        states = swimmer.trajectory(times, load=load)
        angle = np.unwrap([math.atan2(m[1, 0], m[0, 0]) for m in
                           (quat_to_matrix(s.pose.q) for s in states)])
        # average over whole slip cycles (the lag behind the field passing multiples of 2π)
        # in the second half, or over the whole second half when locked
        half = len(times) // 2
        turns = np.floor((w * times - angle) / (2 * math.pi))[half:]
        cross = half + np.flatnonzero(np.diff(turns)) + 1
        i, j = (cross[0], cross[-1]) if len(cross) >= 2 else (half, len(times) - 1)
        span = times[j] - times[i]
        speed = (states[j].pose.x[2] - states[i].pose.x[2]) / span
        rate = (angle[j] - angle[i]) / span
        adler = w if w <= step_out else w - math.sqrt(w * w - step_out**2)
        rows.append({"field_frequency": w, "frequency_over_step_out": frac,
                     "mean_speed": speed, "rotation_rate": rate,
                     "adler_speed": lock_speed * adler, "step_out": step_out})
        if ctx.progress is not None:
            ctx.progress("stepout", k + 1, len(fracs))
    ctx.write_csv("stepout", rows)
    plt = pyplot("figures")
    fig, ax = plt.subplots(figsize=(8, 5.4))
    dense = np.linspace(fracs[0], fracs[-1], 400)
    adler = np.where(dense <= 1, dense, dense - np.sqrt(np.maximum(dense**2 - 1, 0.0)))
    ref = lock_speed * step_out
    ax.plot(dense, adler, "k-", lw=1, label="Adler's law")
    ax.plot(fracs, [r["mean_speed"] / ref for r in rows], "o", color="tab:red",
            label="simulated")
    ax.axvline(1.0, color="0.7", lw=0.8, ls="--")
    ax.set(xlabel="field frequency / step-out frequency",
           ylabel="mean axial speed / speed at step-out")
    ax.legend(frameon=False)
    return ctx.finish(fig, "stepout", bottom=0.1)


_MAKERS = {"species": _species, "kinematics": _kinematics, "rr_maps": _rr_maps,
           "sbt_vs_rft": _sbt_vs_rft, "asymptotics": _asymptotics, "head": _head,
           "higdon": _higdon, "stepout": _stepout, **INTERACTION_MAKERS}


def make_figures(out: str | os.PathLike, reduced: bool = False, only: list[str] | None = None,
                 scheduler: str = "local", workers: int | None = None,
                 progress: Callable[[str, int, int], None] | None = None) -> list[Path]:
    """Write the figures (all, or ``only`` these) into ``out``; returns the PNG paths."""
    names = list(FIGURES) if only is None else only
    unknown = sorted(set(names) - set(FIGURES))
    if unknown:
        raise SuperhelixError(f"unknown figure{'s' if len(unknown) > 1 else ''} "
                              f"{', '.join(unknown)}: allowed {', '.join(FIGURES)}")
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SuperhelixError(f"cannot create {out}: {err.strerror}") from None
    ctx = _Context(out, reduced, scheduler, workers, progress)
    return [_MAKERS[name](ctx) for name in names]
