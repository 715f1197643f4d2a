"""Certified free swimming: the mean velocity and efficiency of a gait to a tolerance, with the
error estimate that certifies them (docs/model.md §3.7, "Certified accuracy").

Two certificates share the refinement loop of :func:`swim`. The **residual** one (the
default, :data:`DEFAULT_CERTIFICATE`) judges each resolution from its own solve: its modes
component is the one-solve estimate of :mod:`.residual` (covering the quadrature), its first
guess :func:`~.resolution.staircase_resolution`, its time component the probe described below;
a gait it cannot judge is handed to the levels certificate (``Accuracy.handed_over``). The
**levels** one, described in the rest of this docstring, judges a resolution by solving coarser
ones.

:func:`swim` (levels) starts from the first-guess resolution of
:func:`~.resolution.default_resolution` and estimates the error of the result in three
independent directions, each the relative change of Ũ and η (the larger) when only that
direction is coarsened or refined:

- **modes**: the Galerkin system truncated to each of ``COARSE_MODES`` × M modes on the same
  nodes, the largest change counting (the modes converge in steps and with overshoot, so one
  close truncation can agree on a plateau). A truncated system is a leading block of the
  assembled one and shares its block factorisation (:mod:`.blocklu`): no assembly and no
  extra factorisation flops.
- **panels**: the quadrature coarsened to ``COARSE_PANELS`` × the panels, same modes, on
  ``PANEL_SAMPLES`` × the time samples (every other one: the quadrature error varies slowly
  over the period and a coarse solve costs nearly a fine one). A coarse quadrature so short
  that its system is ill-conditioned counts as an infinite change (the panels are refined).
- **time**: the period sampled at 2n instead of n times (the n samples are reused), on a
  cheaper probe resolution (``PROBE`` × modes and panels) when the probe agrees with the
  result to ``PROBE_AGREEMENT``, else on the result's own resolution.

A component above the tolerance refines its direction (modes ×``REFINE_MODES`` with the panels
that keep the nodes per mode, panels ×``REFINE_PANELS``, time samples ×2) and the whole estimate
is made again, reusing every solve already done at an unchanged resolution. The reported result
is the finest level; its estimate is the change to a coarser one, so for a converging method it
bounds the error from above. If the tolerance is not reached within ``MAX_LEVELS`` resolutions
or the bounds of :mod:`.resolution`, the result says so (``Accuracy.reason``).

An explicit resolution (or explicit modes / panels / time samples) is not refined in those
directions; the estimate is still computed and reported.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace
from fractions import Fraction

import numpy as np

from .accuracy import TOLERANCE, Accuracy, check_tolerance, relative_change
from .errors import ResolutionError, SuperhelixError
from .filament import FilamentSolver, Solution
from .gait import Gait
from .residual import SWEEPS, corrected_solutions, fine_resolution
from .resolution import (
    MAX_MODES,
    MAX_NODES,
    MAX_TIME_SAMPLES,
    Resolution,
    default_resolution,
    definiteness_limit,
    panels_for,
    staircase_resolution,
)
from .solvers import make_solver, solver_class
from .swimming import PERIOD, PeriodMeans, SwimResult, body_mean_velocity, period_means, signals_of

__all__ = ["swim", "COARSE_MODES", "COARSE_PANELS", "MAX_LEVELS", "CERTIFICATES",
           "DEFAULT_CERTIFICATE", "ResidualLevel", "reference_means"]

COARSE_MODES = (0.85, 0.7)
COARSE_PANELS = 0.85
PANEL_SAMPLES = 0.5
REFINE_MODES = 1.25
MAX_JUMP = 1.28
JUMP_GAIN = 0.12
REFINE_PANELS = 1.4
PROBE = 0.5
PROBE_AGREEMENT = 0.1
MAX_LEVELS = 10
#: A level within this tolerance is offered to ``swim(provisional=…)`` while refining on.
PROVISIONAL_TOLERANCE = 1e-2
#: Velocities below this fraction of the instantaneous body speed count as zero (a gait that
#: does not swim has no relative error).
SPEED_FLOOR = 1e-9

#: The certificates: ``residual`` judges each level from its own solve (:mod:`.residual`),
#: ``levels`` by solving coarser ones (the module docstring).
CERTIFICATES = ("residual", "levels")
DEFAULT_CERTIFICATE = "residual"
#: The residual estimate fell below the true error on a plateau by up to 1/0.75 on the gaits
#: it was measured on (docs/model.md §3.7): it is reported multiplied by this.
RESIDUAL_SAFETY = 1.3
#: The sweeps contract when each changes the result at most this fraction of the one before
#: (above tol/40); a gait whose sweeps contract more slowly goes to the levels certificate.
MAX_SWEEP_RATIO = 0.8
#: A sweep that changes the result by less than this (relative) is at round-off: its ratio to
#: the one before says nothing (on Tenebrio's staircase the sweeps stop contracting there).
SWEEP_NOISE = 1e-8

Progress = Callable[[str], None]


class _Unreliable(Exception):
    """The residual estimate cannot judge this gait (its sweeps do not contract or move the
    result by more than itself, or the bounds cut its fine space): the levels certificate
    takes over."""


class _Level:
    """One spatial resolution: its solver and every solve made with it, by period fraction."""

    def __init__(self, gait: Gait, model: str, res: Resolution, truncate: bool) -> None:
        self.res = res
        self.solver: FilamentSolver = make_solver(gait, model=model, resolution=res)
        has_modes = model == "sbt"
        #: distinct truncations below M (none for M < 3: then the modes cannot be estimated)
        self.truncations = tuple(sorted({max(2, int(f * res.modes)) for f in COARSE_MODES}
                                        - {res.modes}, reverse=True)) \
            if truncate and has_modes else ()
        self.has_modes = has_modes
        self._sols: dict[Fraction, list[Solution]] = {}

    def solutions(self, n: int, progress: Progress | None) -> list[list[Solution]]:
        """Solutions at ``t_k = 2πk/n``: ``[full, *truncated]`` per sample."""
        out = []
        for k in range(n):
            key = Fraction(k, n)
            if key not in self._sols:
                self._sols[key] = self.solver.solve_levels(PERIOD * float(key),
                                                           self.truncations)
                if progress is not None:
                    res = self.res
                    progress(f"modes {res.modes} panels {res.panels}: t {k + 1}/{n}")
            out.append(self._sols[key])
        return out

    def means(self, n: int, which: int, progress: Progress | None) -> PeriodMeans:
        """Period means of the full (``which`` 0) or the ``which``-th truncated solutions at n
        samples."""
        sols = [s[which] for s in self.solutions(n, progress)]
        return period_means(signals_of(sols), self.solver.xi_par, self.solver.length0)


class _Certifier:
    """The refinement loop of :func:`swim` (see the module docstring)."""

    def __init__(self, gait: Gait, model: str, tol: float, progress: Progress | None) -> None:
        self.gait, self.model, self.tol, self.progress = gait, model, tol, progress
        self._levels: dict[tuple[int, int, bool], _Level] = {}
        self.limit = definiteness_limit(gait.epsilon) if model == "sbt" else MAX_MODES

    def level(self, res: Resolution, truncate: bool = True) -> _Level:
        key = (res.modes, res.panels, truncate)
        if key not in self._levels:
            self._levels[key] = _Level(self.gait, self.model, res, truncate)
        return self._levels[key]

    def change(self, a: PeriodMeans, b: PeriodMeans, speed: float) -> float:
        """The larger relative change of Ũ and η between two results."""
        floor = SPEED_FLOOR * speed
        eta_floor = a.eta * (floor / a.U_tilde) ** 2 if a.U_tilde > 0 else 0.0
        return max(relative_change(a.U_tilde, b.U_tilde, floor),
                   relative_change(a.eta, b.eta, eta_floor))

    def estimate(self, res: Resolution, skip: frozenset[str], early: bool,
                 previous: tuple[PeriodMeans, int] | None = None
                 ) -> tuple[Resolution, PeriodMeans, dict[str, float | None], float]:
        """Result and error components at ``res``; with ``early`` stop at the first component
        above the tolerance that may be refined (not in ``skip``), leaving the rest None.
        Beyond the definiteness limit (modes refined), the modes component also counts the
        change from ``previous`` (the means and time samples of the last level with fewer
        modes; infinite without one), on those time samples: a solution may drift slowly with
        M while its truncations agree."""
        n = res.time_samples
        level = self.level(res)
        fine = level.means(n, 0, self.progress)
        sols = level.solutions(n, None)
        speed = float(np.sqrt(np.mean([s[0].U @ s[0].U for s in sols])))
        rcond = min(s[0].rcond for s in sols)
        comps: dict[str, float | None] = {"modes": None, "panels": None, "time": None}
        if level.has_modes and not level.truncations:
            comps["modes"] = math.inf  # too few modes to truncate: nothing bounds their error
        if level.truncations:
            comps["modes"] = max(self.change(fine, level.means(n, k, self.progress), speed)
                                 for k in range(1, len(level.truncations) + 1))
            if res.modes > self.limit and "modes" not in skip:
                drift = math.inf
                if previous is not None:  # compared on the time samples they share
                    before, samples = previous
                    drift = self.change(level.means(samples, 0, None), before, 0.0)
                comps["modes"] = max(comps["modes"], drift)
            if early and "modes" not in skip and comps["modes"] > self.tol:
                return res, fine, comps, rcond
        comps["panels"] = self.panels_change(level, res, speed)
        if res.modes > self.limit and comps["panels"] is not None and "panels" not in skip:
            # beyond the limit the system is less well conditioned and a quadrature error is
            # amplified: coarsening alone can agree by chance, so also refine (×REFINE_PANELS)
            comps["panels"] = max(comps["panels"],
                                  self.panels_change(level, res, speed, REFINE_PANELS) or 0.0)
        if early and "panels" not in skip and (comps["panels"] or 0.0) > self.tol:
            return res, fine, comps, rcond
        res, fine, comps["time"] = self.time_change(res, fine, speed, "time" in skip)
        return res, fine, comps, rcond

    def panels_change(self, level: _Level, res: Resolution, speed: float,
                      factor: float = COARSE_PANELS) -> float | None:
        """The change when the panels of ``res`` are scaled by ``factor`` (default coarsened to
        ``COARSE_PANELS`` ×; same modes), on every other time sample (``PANEL_SAMPLES`` × an
        even n, reused from ``level``: the quadrature error varies slowly over the period, and
        the other solves cost as much as the result's); infinite when that system is too
        ill-conditioned to solve, None when there is no other quadrature within the bounds."""
        panels = max(1, int(factor * res.panels)) if factor < 1 else math.ceil(factor * res.panels)
        try:
            coarse = replace(res, panels=panels)
        except ResolutionError:
            return None
        if coarse.panels == res.panels:
            return None
        n = res.time_samples
        n = round(PANEL_SAMPLES * n) if n % 2 == 0 else n  # a subset of the result's samples
        try:
            other = self.level(coarse, truncate=False).means(n, 0, self.progress)
        except ResolutionError:
            return math.inf
        return self.change(level.means(n, 0, None), other, speed)

    def time_change(self, res: Resolution, fine: PeriodMeans, speed: float, fixed: bool
                    ) -> tuple[Resolution, PeriodMeans, float]:
        """The change from n to 2n samples, on the probe if it agrees with ``fine``, else on
        ``res`` itself (then the result moves to 2n samples, unless the time samples are
        ``fixed`` by the caller)."""
        n = res.time_samples
        if 2 * n > MAX_TIME_SAMPLES:  # no doubling within the bounds: nothing bounds it
            return res, fine, math.inf
        if self.model == "sbt" and res.modes <= self.limit:
            probe = Resolution(max(2, math.ceil(PROBE * res.modes)),
                               max(1, math.ceil(PROBE * res.panels)), res.order, n)
            level = self.level(probe, truncate=False)
            try:
                double = level.means(2 * n, 0, self.progress)
                if self.change(fine, double, speed) <= PROBE_AGREEMENT:
                    return res, fine, self.change(double, level.means(n, 0, None), speed)
            except ResolutionError:
                pass  # the probe is too coarse to say anything: use the result's resolution
        double = self.level(res).means(2 * n, 0, self.progress)
        if fixed:
            return res, fine, self.change(double, fine, speed)
        return replace(res, time_samples=2 * n), double, self.change(double, fine, speed)


class ResidualLevel:
    """One spatial resolution under the residual certificate: its solver, the fine solver
    that judges it, and per period fraction the solve (with its corrected sweeps where the
    modes were judged on it)."""

    has_modes = True
    truncations = ()

    def __init__(self, gait: Gait, res: Resolution) -> None:
        fine = fine_resolution(res, gait.minor_waves)
        if fine is None:
            raise _Unreliable(f"the bounds ({MAX_MODES} modes, {MAX_NODES} nodes) cut the fine "
                              f"space that would judge {res.modes} modes")
        self.res = res
        self.solver: FilamentSolver = make_solver(gait, resolution=res)
        self.fine = make_solver(gait, resolution=fine)
        self._plain: dict[Fraction, Solution] = {}
        self._corrected: dict[Fraction, object] = {}
        #: the time samples the modes were first judged on (None before)
        self.judged_on: int | None = None

    def _note(self, progress: Progress | None, k: int, n: int, judged: bool) -> None:
        if progress is not None:
            judge = f" (judged on {self.fine.resolution.modes})" if judged else ""
            progress(f"modes {self.res.modes} panels {self.res.panels}{judge}: t {k + 1}/{n}")

    def corrected(self, n: int, progress: Progress | None) -> list:
        """The :class:`~.residual.Corrected` solves at ``t_k = 2πk/n``."""
        if self.judged_on is None:
            self.judged_on = n
        out = []
        for k in range(n):
            key = Fraction(k, n)
            if key not in self._corrected:
                self._corrected[key] = corrected_solutions(self.solver, self.fine,
                                                           PERIOD * float(key))
                self._plain[key] = self._corrected[key].solution
                self._note(progress, k, n, True)
            out.append(self._corrected[key])
        return out

    def solutions(self, n: int, progress: Progress | None) -> list[list[Solution]]:
        """The solutions at ``t_k = 2πk/n``, as ``[solution]`` per sample (as :class:`_Level`);
        samples not judged are plain solves."""
        out = []
        for k in range(n):
            key = Fraction(k, n)
            if key not in self._plain:
                self._plain[key] = self.solver.solve(PERIOD * float(key))
                self._note(progress, k, n, False)
            out.append([self._plain[key]])
        return out

    def means(self, n: int, which: int, progress: Progress | None) -> PeriodMeans:
        """Period means of the solutions (``which`` 0) or of the ``which``-th sweep's."""
        sols = ([s[0] for s in self.solutions(n, progress)] if which == 0 else
                [c.sweeps[which - 1] for c in self.corrected(n, progress)])
        return period_means(signals_of(sols), self.solver.xi_par, self.solver.length0)

    def modes_estimate(self, n: int, change: Callable[[PeriodMeans, PeriodMeans], float],
                       progress: Progress | None = None) -> tuple[float, bool, PeriodMeans]:
        """(estimate, contracts, the result's means) on n samples. With ``d_k`` the change
        made by sweep k and ``ρ = d_3 / d_2``: the estimate is ``RESIDUAL_SAFETY ×
        (|result − it₃| + max(1, ρ/(1 − ρ)) d_3)``, what the sweeps changed plus a bound of
        what a geometric continuation would still change (infinite for ρ ≥ 1;
        :mod:`.residual`). The sweeps contract when ``ρ <= MAX_SWEEP_RATIO`` and
        ``d_3 <= |result − it₃| / 2``."""
        self.corrected(n, progress)
        means = [self.means(n, k, None) for k in range(SWEEPS + 1)]
        before, step = change(means[-3], means[-2]), change(means[-2], means[-1])
        ratio = step / before if before > 0 else (0.0 if step == 0 else math.inf)
        if step <= SWEEP_NOISE:  # round-off: no rate to read from it
            rest = step
        else:
            rest = math.inf if ratio >= 1 else max(1.0, ratio / (1.0 - ratio)) * step
        total = change(means[0], means[-1])
        contracts = step <= SWEEP_NOISE or (ratio <= MAX_SWEEP_RATIO and step <= 0.5 * total)
        return RESIDUAL_SAFETY * (total + rest), contracts, means[0]


class _ResidualCertifier(_Certifier):
    """The refinement loop of :func:`swim` with the residual certificate: the modes component
    is the one-solve estimate of :mod:`.residual` (it covers the quadrature too: the residual
    is taken on a finer quadrature), the time component as the levels certificate's."""

    def level(self, res: Resolution, truncate: bool = True):
        if not truncate:  # the time probe: plain solves
            return super().level(res, truncate)
        key = (res.modes, res.panels, True)
        if key not in self._levels:
            self._levels[key] = ResidualLevel(self.gait, res)
        return self._levels[key]

    def estimate(self, res: Resolution, skip: frozenset[str], early: bool,
                 previous: tuple[PeriodMeans, int] | None = None
                 ) -> tuple[Resolution, PeriodMeans, dict[str, float | None], float]:
        n = res.time_samples
        level = self.level(res)
        # the modes are judged on the samples they were first judged on: a refinement of the
        # time samples alone adds plain solves (the modes error is the same function of t)
        judged = level.judged_on or n
        first = level.corrected(judged, self.progress)
        speed = float(np.sqrt(np.mean([c.solution.U @ c.solution.U for c in first])))
        estimate, contracts, judged_means = level.modes_estimate(
            judged, lambda a, b: self.change(a, b, speed))
        fine = judged_means if judged == n else level.means(n, 0, self.progress)
        sols = level.solutions(n, None)
        rcond = min(s[0].rcond for s in sols)
        if not contracts and estimate > self.tol / 40:
            raise _Unreliable(f"its two-level sweeps do not contract (estimate {estimate:.1e})")
        if estimate > 1.0 and "modes" not in skip:  # no converging method is that far off
            raise _Unreliable(f"its sweeps move the result by more than itself ({estimate:.1e})")
        comps: dict[str, float | None] = {"modes": estimate, "panels": None, "time": None}
        if early and "modes" not in skip and comps["modes"] > self.tol:
            return res, fine, comps, rcond
        res, fine, comps["time"] = self.time_change(res, fine, speed, "time" in skip)
        return res, fine, comps, rcond


def reference_means(gait: Gait, res: Resolution) -> PeriodMeans:
    """A much finer fixed solve than ``res``, to measure a certified result's true error
    (tests and benchmarks; values only, no estimate): the larger of 1.3× the modes and the
    modes plus 2πw (the next two harmonics of the minor wave), 1.5× the panels and at least
    2.5 nodes per mode, twice the time samples."""
    modes = min(MAX_MODES, max(math.ceil(1.3 * res.modes),
                               res.modes + math.ceil(2 * math.pi * gait.minor_waves)))
    panels = min(MAX_NODES // res.order, max(math.ceil(1.5 * res.panels),
                                             math.ceil(2.5 * modes / res.order)))
    solver = make_solver(gait, resolution=Resolution(modes, panels, res.order))
    n = 2 * res.time_samples
    sols = [solver.solve(PERIOD * k / n) for k in range(n)]
    return period_means(signals_of(sols), solver.xi_par, solver.length0)


def _coarser_modes(history: list[dict], modes: int) -> tuple[PeriodMeans, int] | None:
    """The result and time samples of the last level with fewer modes than ``modes`` (None if
    there is none): what a drift in M is measured against."""
    for entry in reversed(history):
        if entry["resolution"]["modes"] < modes:
            return entry["means"], entry["resolution"]["time_samples"]
    return None


def _refined(res: Resolution, direction: str, minor_waves: float, excess: float,
             fixed: frozenset[str] = frozenset()) -> Resolution:
    """The next resolution in one direction: modes ×REFINE_MODES × ``min(MAX_JUMP, 1 +
    JUMP_GAIN · log10(excess))`` for a modes change ``excess`` × the tolerance (the modes
    converge algebraically near the ends, so a change 100× too large needs about 1.5× the
    modes, one 2× too large about 1.3×), with the panels of :func:`~.resolution.panels_for`
    (at least as many more as modes), or the same panels when they are ``fixed``; panels
    ×REFINE_PANELS; or twice the time samples.
    ResolutionError beyond the bounds of :class:`~.resolution.Resolution`."""
    if direction == "modes":
        jump = min(MAX_JUMP, 1.0 + JUMP_GAIN * math.log10(max(1.0, excess)))
        factor = REFINE_MODES * jump
        modes = math.ceil(factor * res.modes)
        panels = res.panels if "panels" in fixed else max(panels_for(modes, minor_waves),
                                                          math.ceil(factor * res.panels))
        return Resolution(modes, panels, res.order, res.time_samples)
    if direction == "panels":
        return replace(res, panels=math.ceil(REFINE_PANELS * res.panels))
    return replace(res, time_samples=2 * res.time_samples)


_NOT_DISSIPATIVE = "the discretised operator is not dissipative"


def _not_dissipative(cert: _Certifier, res: Resolution) -> str | None:
    """Why the solves at ``res`` cannot be trusted (one that is not dissipative: a resistance
    matrix that is not positive definite or a negative power), or None."""
    sols = cert.level(res).solutions(res.time_samples, None)
    lossless = sum(not s[0].dissipative for s in sols)
    if not lossless:
        return None
    return (f"{_NOT_DISSIPATIVE} at {lossless} of {len(sols)} instants (a resistance "
            "matrix that is not positive definite or a negative power): at eps = "
            f"{cert.gait.epsilon:.3g}, "
            + (f"{res.modes} modes are beyond the definiteness limit {cert.limit} and slender "
               "body theory does not describe this filament" if res.modes > cert.limit else
               f"{res.modes} modes on {res.panels} panels are too coarse for it"))


def swim(gait: Gait, *, model: str = "sbt", resolution: Resolution | None = None,
         modes: int | None = None, panels: int | None = None, time_samples: int | None = None,
         tol: float = TOLERANCE, progress: Progress | None = None,
         provisional: Callable[[SwimResult], None] | None = None,
         certificate: str | None = None) -> SwimResult:
    """Mean swimming of a gait (docs/model.md §4) certified to the relative tolerance ``tol``
    in Ũ and η (docs/model.md §3): the c = 0 period sampled and solved, the lab screw ``g_T``
    integrated with Magnus steps, its exact long-time mean velocity, ``η = ξ∥ L Ũ² / ⟨P⟩``, and
    the :class:`~.accuracy.Accuracy` of the result (see the module docstring).

    ``resolution`` fixes all three directions; ``modes``, ``panels``, ``time_samples`` fix one
    each; the others are refined until the estimate is at most ``tol``. ``progress`` is called
    with a short note after every solve. ``provisional`` is called once, with the result of
    the first level whose known components are within :data:`PROVISIONAL_TOLERANCE` when that
    level is not yet the answer (its accuracy gives the reason "provisional, refining to …";
    nothing is solved twice). ``certificate``: one of :data:`CERTIFICATES` (default
    :data:`DEFAULT_CERTIFICATE`); the residual certificate hands a gait it cannot judge (its
    sweeps do not contract, or move the result by more than itself, or its fine space is cut
    by the bounds) to the levels certificate; the accuracy's ``handed_over`` says why.
    """
    tol = check_tolerance(tol)
    solver_class(model)
    certificate = DEFAULT_CERTIFICATE if certificate is None else certificate
    if certificate not in CERTIFICATES:
        raise SuperhelixError(f"certificate = {certificate!r:.60}: allowed "
                              f"{', '.join(CERTIFICATES)}")
    args = dict(model=model, resolution=resolution, modes=modes, panels=panels,
                time_samples=time_samples, tol=tol, progress=progress,
                start=time.perf_counter())
    if provisional is not None:  # once, also when the residual certificate hands over
        offer, offered = provisional, []

        def provisional(result: SwimResult) -> None:
            if not offered:
                offered.append(True)
                offer(result)
    if certificate == "residual" and model == "sbt":
        try:
            return _swim(gait, certificate="residual", provisional=provisional, **args)
        except _Unreliable as why:
            result = _swim(gait, certificate="levels", provisional=provisional, **args)
            return replace(result, accuracy=replace(
                result.accuracy, handed_over=f"the residual estimate cannot judge this gait: "
                                             f"{why}"))
    return _swim(gait, certificate="levels", provisional=provisional, **args)


def _swim(gait: Gait, *, model: str, resolution: Resolution | None, modes: int | None,
          panels: int | None, time_samples: int | None, tol: float, progress: Progress | None,
          provisional: Callable[[SwimResult], None] | None, certificate: str, start: float
          ) -> SwimResult:
    """:func:`swim` with one certificate (``_Unreliable`` from the residual one); ``start``:
    when the whole call began (its wall time counts a certificate that handed over)."""
    if resolution is not None:
        fixed = frozenset({"modes", "panels", "time"})
        res = resolution
    else:
        fixed = frozenset(name for name, value in
                          (("modes", modes), ("panels", panels), ("time", time_samples))
                          if value is not None)
        if certificate == "residual":
            res = staircase_resolution(gait.minor_waves, gait.r * gait.R, modes=modes,
                                       panels=panels, time_samples=time_samples)
        else:
            res = default_resolution(gait.minor_waves, gait.steepness, modes=modes,
                                     panels=panels, time_samples=time_samples)
    cert = (_ResidualCertifier if certificate == "residual" else _Certifier)(
        gait, model, tol, progress)
    history: list[dict] = []
    reason = None
    for count in range(1, MAX_LEVELS + 1):
        try:
            previous = _coarser_modes(history, res.modes)
            res, means, comps, rcond = cert.estimate(res, fixed, early=True, previous=previous)
        except ResolutionError:
            if "panels" in fixed or count == MAX_LEVELS:
                raise
            res = replace(res, panels=math.ceil(REFINE_PANELS * res.panels))  # short quadrature
            continue
        history.append({"resolution": res.as_dict(), **comps, "rcond": rcond, "means": means})
        reason = _not_dissipative(cert, res)
        if reason is not None:
            break
        todo = [k for k in ("modes", "panels", "time")
                if comps[k] is not None and comps[k] > tol]
        if not todo:
            break
        wild = len(history) >= 2 and res.modes > cert.limit and any(  # inf: a short quadrature
            v is not None and (math.isnan(v) or math.isfinite(v) and v > 1.0)
            for v in comps.values())
        if wild or (len(history) >= 3 and history[-3]["resolution"]["modes"] > cert.limit
                    and history[-1]["modes"] >= 0.5 * history[-3]["modes"] > tol):
            how = ("changes by more than itself between resolutions" if wild
                   else "drifts with M instead of converging")
            reason = (f"the solution {how}; {res.modes} modes are beyond the definiteness "
                      f"limit {cert.limit} at eps = {gait.epsilon:.3g}, where this gait does "
                      "not converge in M")
            break
        free = [k for k in todo if k not in fixed]
        if not free:
            reason = f"{', '.join(todo)} fixed by the caller"
            break
        direction = free[0]
        try:
            following = _refined(res, direction, gait.minor_waves,
                                 (comps[direction] or tol) / tol, fixed)
        except ResolutionError as err:
            reason = f"the next resolution is out of bounds ({err})"
            break
        if provisional is not None and all(v is None or v <= PROVISIONAL_TOLERANCE
                                           for v in comps.values()):
            unknown = [k for k, v in comps.items() if v is None]
            note = (f"provisional, refining to {tol:g}"
                    + (f" ({', '.join(unknown)} not yet estimated)" if unknown else ""))
            accuracy = Accuracy(tol, comps["modes"], comps["panels"], comps["time"],
                                levels=len(history), adaptive=True, reason=note,
                                certificate=certificate)
            provisional(_result(gait, model, cert.level(res), res, means, accuracy, start))
            provisional = None
        if count == MAX_LEVELS:  # the result stays the last level estimated
            reason = f"not reached within {MAX_LEVELS} resolutions"
            break
        res = following
    if reason is not None and any(v is None for v in comps.values()):
        # the components an early stop left out, at the same resolution (the time samples
        # may double: those are checked too)
        previous = _coarser_modes(history, res.modes)
        res, means, comps, rcond = cert.estimate(res, fixed, early=False, previous=previous)
        lossless = _not_dissipative(cert, res)
        if lossless is not None:  # replaces the loop's count on fewer samples, if that was it
            reason = (lossless if reason.startswith(_NOT_DISSIPATIVE)
                      else f"{lossless}; and {reason}")
    if reason is not None:
        reason = f"{reason} (best at modes {res.modes}, panels {res.panels}, " \
                 f"time samples {res.time_samples})"
    accuracy = Accuracy(tol, comps["modes"], comps["panels"], comps["time"],
                        levels=len(history), adaptive=len(fixed) < 3, reason=reason,
                        history=tuple({k: v for k, v in e.items() if k != "means"}
                                      for e in history), certificate=certificate)
    return _result(gait, model, cert.level(res), res, means, accuracy, start)


def _result(gait: Gait, model: str, level: _Level, res: Resolution, means: PeriodMeans,
            accuracy: Accuracy, start: float) -> SwimResult:
    """The SwimResult of ``level``'s solutions at ``res.time_samples`` and their means."""
    signals = signals_of([s[0] for s in level.solutions(res.time_samples, None)])
    solver = level.solver
    return SwimResult(gait, model, means.U_mean, means.U_tilde, float(means.U_mean[2]),
                      body_mean_velocity(gait, signals), means.eta, means.power,
                      solver.length0, solver.epsilon, solver.c0, res, signals, means.screw,
                      accuracy, time.perf_counter() - start, solver)
