"""Convergence report: how much U, Ω (one instant) and Ũ, η (a period) change when the modes,
the quadrature and the time samples grow beyond a resolution."""

from __future__ import annotations

from typing import Any

import numpy as np

from .gait import Gait
from .resolution import Resolution, definiteness_limit
from .solvers import make_solver
from .swimming import swim

__all__ = ["convergence_report"]


def _rel(a: np.ndarray | float, b: np.ndarray | float) -> float:
    a, b = np.atleast_1d(a), np.atleast_1d(b)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def convergence_report(gait: Gait, *, model: str = "sbt", resolution: Resolution | None = None,
                       factor: float = 1.3) -> dict[str, Any]:
    """Relative changes of (U, Ω) at t = 0 and of Ũ, η when modes (capped at the definiteness
    limit), panels and time samples are refined by ``factor`` (modes and panels) and +2."""
    base_solver = make_solver(gait, model=model, resolution=resolution)
    base = base_solver.resolution
    limit = definiteness_limit(base_solver.epsilon)
    finer = {
        "modes": base.refined(modes=factor, panels=factor),
        "quadrature": base.refined(panels=factor),
        "time": base.refined(time=2),
    }
    if finer["modes"].modes > limit and model == "sbt":
        finer["modes"] = Resolution(limit, finer["modes"].panels, base.order, base.time_samples)
    ref_sol = base_solver.solve(0.0)
    ref_swim = swim(gait, model=model, resolution=base)
    report: dict[str, Any] = {"resolution": base.as_dict(), "definiteness_limit": limit,
                              "changes": {}}
    for key, res in finer.items():
        if key == "modes" and res.modes == base.modes:
            report["changes"][key] = None
            continue
        sol = make_solver(gait, model=model, resolution=res).solve(0.0)
        sw = swim(gait, model=model, resolution=res)
        report["changes"][key] = {
            "resolution": res.as_dict(),
            "U": _rel(sol.U, ref_sol.U),
            "Omega": _rel(sol.Omega, ref_sol.Omega),
            "U_tilde": _rel(sw.U_tilde, ref_swim.U_tilde),
            "eta": _rel(sw.eta, ref_swim.eta),
        }
    worst = [max(v["U_tilde"], v["eta"]) for v in report["changes"].values() if v]
    report["estimate"] = max(worst) if worst else None
    return report
