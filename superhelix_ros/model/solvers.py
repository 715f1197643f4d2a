"""The registry of hydrodynamic models: the one place that maps a model name to its solver.

``sbt``: Johnson's non-local slender body theory (:class:`~.sbt.SbtSolver`); ``rft``: resistive
force theory, its local part only (:class:`~.rft.RftSolver`). Both share the interface of
:class:`~.filament.FilamentSolver` (docs/model.md §3).
"""

from __future__ import annotations

from .errors import SuperhelixError
from .filament import FilamentSolver
from .gait import Gait
from .geometry import Centreline
from .head import head_centre
from .resolution import Resolution, default_resolution
from .rft import RftSolver
from .sbt import SbtSolver

__all__ = ["MODELS", "solver_class", "make_solver"]

MODELS: dict[str, type[FilamentSolver]] = {"sbt": SbtSolver, "rft": RftSolver}


def solver_class(model: str) -> type[FilamentSolver]:
    """The solver class of a model name (SuperhelixError naming the allowed names)."""
    try:
        return MODELS[model]
    except (KeyError, TypeError):
        raise SuperhelixError(f"model = {model!r} is not known: allowed "
                              f"{', '.join(MODELS)}") from None


def make_solver(gait: Gait | Centreline, *, model: str = "sbt",
                resolution: Resolution | None = None, modes: int | None = None
                ) -> FilamentSolver:
    """Solver of ``model`` for a gait's shape with c = 0 (the c ≠ 0 shape is that shape
    rotated about z, docs/model.md §2) or for any other centreline, at the default resolution
    of the gait unless one is given (``modes`` overrides only the modes). A gait's head is
    placed behind the filament (:func:`~.head.head_centre`) and spins at Kc about z in the
    c = 0 frame (docs/model.md §8)."""
    cls = solver_class(model)
    if isinstance(gait, Gait):
        if resolution is None:
            resolution = default_resolution(gait.minor_waves, gait.steepness, modes=modes)
        curve = gait.replace(c=0.0).superhelix
        if gait.head is None:
            solver = cls(curve, resolution)
        else:
            centre = head_centre(gait.head, curve.lowest_point, gait.a)
            solver = cls(curve, resolution, gait.head, centre, gait.K * gait.c)
        solver.frame_spin = gait.K * gait.c
        return solver
    if resolution is None:
        raise SuperhelixError("a centreline other than a gait needs an explicit resolution")
    return cls(gait, resolution)
