"""Motion under a load over several periods (docs/model.md §8): under a load the lab motion is
not periodic, so the mean is taken over the periods run and the end of the trajectory is
reported, with an estimate of its error from halving the steps and the time samples."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SuperhelixError
from .kinematics import Pose
from .loads import MAX_TURN, Load, LoadError
from .swimming import PERIOD, BodySignals, Swimmer, SwimmerState, SwimResult, signals_of

__all__ = ["LoadedMotion", "loaded_motion", "check_periods", "doubled_signals", "MAX_PERIODS",
           "STEPS_PER_PERIOD"]

#: Steps per period of the loaded trajectory (and half of them for the error estimate).
STEPS_PER_PERIOD = 256
#: Most periods one loaded run may integrate (each costs 3 × STEPS_PER_PERIOD steps or more,
#: about 0.1 s).
MAX_PERIODS = 1000
#: Fewest periods (shorter spans say nothing about a mean).
MIN_PERIODS = 0.01
#: Most steps one trajectory of a loaded run may take (about 40 s; a run integrates 2.5).
MAX_STEPS = 200_000


@dataclass(frozen=True)
class LoadedMotion:
    """``periods`` periods under ``load`` from the identity: the mean lab velocity (end
    position over the time) and the end pose, from the period sampled at twice the result's
    time samples; ``error`` is the larger relative change of the end position when the steps
    are halved (``integration_error``) or the result's own time samples are used
    (``sampling_error``): the estimate of both approximations."""

    load: Load
    periods: float
    U_mean: np.ndarray
    end: Pose
    integration_error: float
    sampling_error: float
    time_samples: int

    @property
    def error(self) -> float:
        """The larger of the two error components."""
        return max(self.integration_error, self.sampling_error)

    @property
    def U_tilde(self) -> float:
        """``|U_mean|``."""
        return float(np.linalg.norm(self.U_mean))


def check_periods(periods: float) -> float:
    """``periods`` as a float in (0, MAX_PERIODS] (SuperhelixError naming it otherwise)."""
    periods = float(periods)
    if not (MIN_PERIODS <= periods <= MAX_PERIODS):
        raise SuperhelixError(f"periods = {periods:g} is out of range: allowed {MIN_PERIODS:g} "
                              f"<= periods <= {MAX_PERIODS}")
    return periods


def doubled_signals(result: SwimResult) -> BodySignals:
    """The result's period signals at twice its time samples: its n samples interleaved with
    n new solves at the midpoints ``t = 2π(k + 1/2)/n``."""
    sig, solver = result.signals, result.solver
    n = len(sig.t)
    mids = [solver.solve(PERIOD * (k + 0.5) / n) for k in range(n)]
    new = signals_of(mids)

    def weave(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        out = np.empty((2 * n, *a.shape[1:]), dtype=float)
        out[0::2], out[1::2] = a, b
        return out

    return BodySignals(*(weave(getattr(sig, f), getattr(new, f))
                         for f in ("t", "U", "Omega", "power", "L", "f", "resistance")))


def _end(swimmer: Swimmer, load: Load, t_end: float, steps: int) -> Pose:
    state, dt = SwimmerState(0.0, Pose.identity()), t_end / steps
    for _ in range(steps):  # not kept: 1000 periods are 256 000 steps
        state = swimmer.step(state, dt, load)
    return state.pose


def loaded_motion(result: SwimResult, load: Load, periods: float,
                  steps_per_period: int = STEPS_PER_PERIOD) -> LoadedMotion:
    """Integrate the swimmer of ``result`` under ``load`` for ``periods`` periods
    (:meth:`~.swimming.Swimmer.step`: free twist plus mobility × load) with the period
    sampled at twice its time samples, and estimate the error (see :class:`LoadedMotion`)."""
    periods = check_periods(periods)
    gait, centre = result.gait, result.solver.head_centre
    if load.at_head and centre is None:
        raise LoadError("a load at the head needs a head (head_radius > 0)")
    coarse = Swimmer(gait, result.signals, centre)
    coarse.check_load(load)
    t_end = periods * PERIOD
    steps = max(4, round(periods * steps_per_period), coarse.load_steps(load, t_end))
    if steps > MAX_STEPS:
        raise SuperhelixError(
            f"this load needs {steps} steps over {periods:g} periods (at most {MAX_TURN:g} rad "
            f"of load-driven turn per step): allowed <= {MAX_STEPS} (fewer periods, a weaker "
            "load or a slower field)")
    fine = Swimmer(gait, doubled_signals(result), centre)
    end = _end(fine, load, t_end, steps)
    half = _end(fine, load, t_end, max(2, steps // 2))
    sampled = _end(coarse, load, t_end, steps)
    travel = float(np.linalg.norm(end.x))

    def change(other: Pose) -> float:
        diff = float(np.linalg.norm(end.x - other.x))
        return diff / travel if travel > 0 else diff

    return LoadedMotion(load, periods, end.x / t_end, end, change(half), change(sampled),
                        2 * len(result.signals.t))
