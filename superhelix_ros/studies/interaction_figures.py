"""The figures of several swimmers and a wall (docs/model.md §9), for ``superhelix figures``.

* ``wall``: Culicoides and Tenebrio started beside a no-slip wall at several heights, heading
  parallel to it or towards or away from it: the distance of the body origin from the wall and
  the heading to it over the run (attracted, escaping, or neither);
* ``pair``: two Culicoides side by side at several imposed phase differences: their separation
  and the angle between their axes over the run (the beat is prescribed, so the phase
  difference itself stays what it was set to: the figure shows what it does to the pair).

Each run is a :class:`~..model.interaction.CoupledMotion` with its error estimate in the CSV.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..model.certify import swim
from ..model.interaction import CoupledMotion, InteractionRun, SwimmerStart
from ..model.kinematics import Pose, quat_to_matrix
from ..model.species import preset
from ..model.wall import Wall
from ..pyplot import pyplot

__all__ = ["TEXTS", "MAKERS"]

TEXTS = {
    "wall": (
        "Swimmers beside a no-slip wall (SBT with Blake's images)",
        ("Each line is one start: height h₀ of the body origin above the wall (in body lengths "
         "L) and heading of the swimming direction towards (−) or away from (+) the wall. Top: "
         "height of the body origin (dotted: the same start without the wall); bottom: heading "
         "to the wall plane, against time in beat periods (docs/model.md §9). Opposite "
         "chirality, the presets' beat; the wobble within a period is the helical path of the "
         "body.")),
    "pair": (
        "Two swimmers side by side: separation and relative orientation",
        ("Two Culicoides (opposite chirality) started side by side at 0.3 L, axes parallel, "
         "with the phase of the second ahead by Δφ. Top: distance between the body origins "
         "over its start value (dotted: the same two swimmers each alone, the wobble of their "
         "helical paths; the gap between solid and dotted is the fluid's coupling); bottom: "
         "angle between the body axes. The beats are "
         "prescribed, so Δφ itself does not evolve (docs/model.md §9.4).")),
}


def _tilted(angle_deg: float) -> np.ndarray:
    """A unit quaternion turning the body z axis by ``angle_deg`` about y (towards +x: away
    from a wall of normal +x)."""
    half = math.radians(angle_deg) / 2
    return np.array([math.cos(half), 0.0, math.sin(half), 0.0])


def _heading_to_wall(q: np.ndarray, normal: np.ndarray, sense: float) -> float:
    """Angle (deg) of the swimming direction (the body z axis times ``sense``, the sign of
    the free swimmer's mean U_z) to the wall plane: + heading away from the wall."""
    axis = sense * quat_to_matrix(q)[:, 2]
    return math.degrees(math.asin(max(-1.0, min(1.0, float(axis @ normal)))))


def _rows(label: dict[str, Any], run: InteractionRun, value: Callable[[int], dict[str, float]]
          ) -> list[dict[str, Any]]:
    return [{**label, "time_periods": float(run.times[k] / (2 * math.pi)), **value(k),
             "error_estimate": run.error + run.far_error, "closest": run.closest}
            for k in range(len(run.times))]


def _wall(ctx) -> Path:
    species = ("culicoides_melleus", "tenebrio_molitor")
    starts = ([(0.2, 0.0), (0.2, -10.0)] if ctx.reduced else
              [(0.1, 0.0), (0.2, 0.0), (0.5, 0.0), (0.2, -10.0), (0.2, 10.0)])
    periods = 2.0 if ctx.reduced else 30.0
    rows: list[dict[str, Any]] = []
    normal = np.array([1.0, 0.0, 0.0])
    total, done = len(species) * len(starts), 0
    for name in species:
        gait = preset(name, "opposite")
        result = swim(gait, tol=ctx.tol)
        L = result.solver.length0
        sense = 1.0 if result.Uz_mean >= 0 else -1.0  # it swims along +z or -z
        free: dict[float, Any] = {}  # the same start without the wall: by heading only
        for h0, tilt in starts:
            wall = Wall(np.array([-h0 * L, 0.0, 0.0]), normal)
            start = SwimmerStart(gait, Pose(np.zeros(3), _tilted(sense * tilt)))
            run = CoupledMotion([start], wall, solvers={gait: result.solver}).run(periods)
            if tilt not in free:
                free[tilt] = CoupledMotion([start], solvers={gait: result.solver}).run(periods)
            alone = free[tilt]
            rows += _rows({"species": name, "start_height_L": h0, "start_tilt_deg": tilt,
                           "body_length": L}, run,
                          lambda k, run=run, alone=alone, wall=wall, L=L, sense=sense: {
                              "height_L": float(wall.height(run.positions[0][k])) / L,
                              "height_without_wall_L":
                                  float(wall.height(alone.positions[0][k])) / L,
                              "heading_deg": _heading_to_wall(run.quaternions[0][k], normal,
                                                              sense)})
            done += 1
            if ctx.progress is not None:
                ctx.progress("wall", done, total)
    ctx.write_csv("wall", rows)
    plt = pyplot("figures")
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex="col")
    for col, name in enumerate(species):
        for h0, tilt in starts:
            mine = [r for r in rows if r["species"] == name and r["start_height_L"] == h0
                    and r["start_tilt_deg"] == tilt]
            t = [r["time_periods"] for r in mine]
            label = f"h₀ {h0:g} L, heading {tilt:+g}°"
            line, = axes[0, col].plot(t, [r["height_L"] for r in mine], label=label)
            axes[0, col].plot(t, [r["height_without_wall_L"] for r in mine], ls=":",
                              color=line.get_color())
            axes[1, col].plot(t, [r["heading_deg"] for r in mine], label=label)
        axes[0, col].set(title=name.replace("_", " ").capitalize(),
                         ylabel="height of the body origin / L")
        axes[1, col].set(xlabel="time / beat periods",
                         ylabel="heading to the wall plane (deg, + away)")
        axes[0, col].legend(frameon=False, fontsize=8)
    return ctx.finish(fig, "wall", bottom=0.08)


def _pair(ctx) -> Path:
    gait = preset("culicoides_melleus", "opposite")
    result = swim(gait, tol=ctx.tol)
    L = result.solver.length0
    shifts = (0.0, math.pi) if ctx.reduced else (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)
    periods = 2.0 if ctx.reduced else 30.0
    rows: list[dict[str, Any]] = []
    for n, shift in enumerate(shifts):
        starts = [SwimmerStart(gait),
                  SwimmerStart(gait, Pose(np.array([0.3 * L, 0.0, 0.0]),
                                          np.array([1.0, 0.0, 0.0, 0.0])), phase=shift)]
        run = CoupledMotion(starts, solvers={gait: result.solver}).run(periods)
        alone = [CoupledMotion([s], solvers={gait: result.solver}).run(periods) for s in starts]
        gap0 = float(np.linalg.norm(run.positions[1][0] - run.positions[0][0]))

        def value(k: int, run=run, alone=alone, gap0=gap0) -> dict[str, float]:
            a = quat_to_matrix(run.quaternions[0][k])[:, 2]
            b = quat_to_matrix(run.quaternions[1][k])[:, 2]
            gap = float(np.linalg.norm(run.positions[1][k] - run.positions[0][k]))
            apart = float(np.linalg.norm(alone[1].positions[0][k] - alone[0].positions[0][k]))
            return {"separation_over_start": gap / gap0,
                    "uncoupled_separation_over_start": apart / gap0,
                    "axes_angle_deg": math.degrees(math.acos(max(-1.0, min(1.0, a @ b))))}

        rows += _rows({"phase_difference": shift, "start_separation_L": 0.3,
                       "body_length": L}, run, value)
        if ctx.progress is not None:
            ctx.progress("pair", n + 1, len(shifts))
    ctx.write_csv("pair", rows)
    plt = pyplot("figures")
    fig, axes = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for shift in shifts:
        mine = [r for r in rows if r["phase_difference"] == shift]
        t = [r["time_periods"] for r in mine]
        label = f"Δφ = {shift / math.pi:g}π"
        line, = axes[0].plot(t, [r["separation_over_start"] for r in mine], label=label)
        axes[0].plot(t, [r["uncoupled_separation_over_start"] for r in mine], ls=":",
                     color=line.get_color())
        axes[1].plot(t, [r["axes_angle_deg"] for r in mine], label=label)
    axes[0].set(ylabel="separation / start separation")
    axes[1].set(xlabel="time / beat periods", ylabel="angle between the axes (deg)")
    axes[0].legend(frameon=False)
    return ctx.finish(fig, "pair", bottom=0.1)


MAKERS = {"wall": _wall, "pair": _pair}
