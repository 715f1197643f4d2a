"""Rigid-body resistance (propulsion) matrices from the same slender-body operators."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .coupling import Placement, Suspension
from .errors import GaitError
from .gait import Gait
from .geometry import RigidHelix
from .kinematics import rotation_z
from .resolution import Resolution, default_resolution
from .solvers import make_solver
from .wall import Wall

__all__ = ["helix_resistance", "gait_resistance"]


#: The truncation whose change estimates the error of a resistance matrix (as in certify).
ESTIMATE_MODES = 0.85


#: Largest phase a frozen gait may be asked at (beyond, a float keeps too few digits of it).
MAX_PHASE = 1e6
#: Largest distance of a wall (model lengths; as a layout's largest extent).
MAX_WALL_DISTANCE = 1e7


def _estimate(solver, t: float, R: np.ndarray) -> float | None:
    """The change when the Galerkin system is truncated to 0.85 M modes, block by block
    (force–translation, force–rotation, torque–translation, torque–rotation), each relative
    to its block's largest entry, the largest of the four (None for RFT, which has no modes).
    """
    if solver.model != "sbt" or solver.resolution.modes < 3:
        return None
    coarse = solver.resistance(t, modes=max(2, int(ESTIMATE_MODES * solver.resolution.modes)))
    return _block_change(R, coarse)


def _block_change(R: np.ndarray, coarse: np.ndarray) -> float:
    """The largest change of an entry of a 3×3 block, relative to the block's largest."""
    changes = []
    for rows in (slice(0, 3), slice(3, 6)):
        for cols in (slice(0, 3), slice(3, 6)):
            scale = np.abs(R[rows, cols]).max()
            if scale > 0:
                changes.append(np.abs(R[rows, cols] - coarse[rows, cols]).max() / scale)
    return float(max(changes))


def helix_resistance(turns: float, pitch_angle_deg: float, eps: float, *, model: str = "sbt",
                     modes: int | None = None) -> tuple[np.ndarray, Resolution, float | None]:
    """6×6 resistance matrix of the rigid helix of :class:`RigidHelix` (arc length 2, μ = 1):
    (U, Ω) → force and torque about the origin exerted on the fluid; its resolution and
    error estimate (the change at 0.85 × the modes)."""
    for name, value, ok, allowed in (
        ("turns", turns, turns > 0, "turns > 0"),
        ("pitch angle", pitch_angle_deg, 0 < pitch_angle_deg < 90, "0 < DEG < 90"),
        ("eps", eps, 0 < eps <= 0.05, "0 < eps <= 0.05"),
    ):
        if not math.isfinite(value) or not ok:
            raise GaitError(f"{name} = {value:g} is out of range: allowed {allowed}")
    curve = RigidHelix(turns, math.radians(pitch_angle_deg), 2.0 * eps)
    resolution = default_resolution(turns, modes=modes)
    solver = make_solver(curve, model=model, resolution=resolution)
    R = solver.resistance(0.0)
    return R, resolution, _estimate(solver, 0.0, R)


def head_error(gait: Gait, wall: bool) -> float:
    """The head's part of an error estimate that the change of modes (and of its level) can
    miss: its sources' surface slip where its flow comes from them and they are capped by
    :data:`~.head_sources.MAX_POINTS` (the level below is then no coarser), or in free space
    where its flow is theirs (a spheroid; a sphere's is closed-form). 0 without a head."""
    head = gait.head
    if head is None:
        return 0.0
    sources = head.sources()
    if (wall and sources.capped) or (not wall and head.aspect != 1.0):
        return sources.slip
    return 0.0


def gait_resistance(gait: Gait, t: float = 0.0, *, model: str = "sbt",
                    modes: int | None = None, wall_distance: float | None = None
                    ) -> tuple[np.ndarray, Resolution, float | None]:
    """6×6 resistance matrix of a gait (with its head) frozen at the phase t, body frame
    (μ = 1): the c = 0 frame's ``R_0(t)`` turned by the shape rotation ``Q = R_z(-Kct)``,
    ``R = diag(Q, Q) R_0 diag(Q, Q)ᵀ``; its resolution and error estimate. With
    ``wall_distance`` H, beside the no-slip plane x = -H (normal +x; the body axis z parallel
    to it, as ``superhelix interact`` places a swimmer), every image and the head's every
    reflection included (:meth:`~.coupling.Suspension.resistance`); the estimate is then the
    larger change at 0.85 × the modes and with the head's sources a level coarser."""
    if not (math.isfinite(t) and abs(t) <= MAX_PHASE):
        raise GaitError(f"t = {t:g} is out of range: allowed a finite phase, |t| <= "
                        f"{MAX_PHASE:g}")
    solver = make_solver(gait, model=model, modes=modes)
    shape = rotation_z(-gait.K * gait.c * t)  # Q: the c = 0 frame in the body frame
    turn = np.kron(np.eye(2), shape)
    if wall_distance is None:
        R0 = solver.resistance(t)
        estimate = _estimate(solver, t, R0)
        if estimate is not None:
            estimate = max(estimate, head_error(gait, False))
        return turn @ R0 @ turn.T, solver.resolution, estimate
    if not (math.isfinite(wall_distance) and 0 < wall_distance <= MAX_WALL_DISTANCE):
        raise GaitError(f"wall distance = {wall_distance:g} is out of range: allowed "
                        f"0 < H <= {MAX_WALL_DISTANCE:g} model lengths")
    if model != "sbt":
        raise GaitError(f"a wall needs the non-local model: model = {model!r}, allowed 'sbt'")
    wall = Wall(np.array([-wall_distance, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))

    def beside(s) -> np.ndarray:
        return Suspension([Placement(s, t, shape)], wall).resistance()

    R0 = beside(solver)
    if solver.resolution.modes < 3:  # as in free space: too few modes to estimate from
        return turn @ R0 @ turn.T, solver.resolution, None
    coarse = [make_solver(gait, model=model, modes=max(
        2, int(ESTIMATE_MODES * solver.resolution.modes)))]
    if gait.head is not None and gait.head.level > 0:  # the head's sources a level coarser
        coarse.append(make_solver(gait.replace(head=replace(gait.head,
                                                            level=gait.head.level - 1)),
                                  model=model, modes=solver.resolution.modes))
    estimate = max([_block_change(R0, beside(s)) for s in coarse] + [head_error(gait, True)])
    return turn @ R0 @ turn.T, solver.resolution, estimate
