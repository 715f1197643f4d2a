"""The residual certificate (docs/model.md §3.7): the operator it applies is the Galerkin
matrix's, its sweeps converge to the finer Galerkin solution, its estimate bounds the error
along the staircase of the modes, and a gait it cannot judge goes to the levels certificate."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_bag import run_cli

from superhelix_ros.model import (
    TOLERANCE,
    Resolution,
    SuperhelixError,
    make_solver,
    preset,
    swim,
)
from superhelix_ros.model.certify import ResidualLevel
from superhelix_ros.model.residual import NodeOperator, corrected_solutions, fine_resolution
from superhelix_ros.model.resolution import panels_for
from superhelix_ros.model.swimming import PERIOD, period_means, signals_of


def _means(solver, sols):
    return period_means(signals_of(sols), solver.xi_par, solver.length0)


def _rel(a, b) -> float:
    return max(abs(a.U_tilde / b.U_tilde - 1), abs(a.eta / b.eta - 1))


def test_the_node_operator_is_the_galerkin_matrix_applied_as_a_product(culicoides_same):
    solver = make_solver(culicoides_same, resolution=Resolution(40, panels_for(40, 16.3)))
    snap = solver.snapshot(0.7)
    A, P = solver.galerkin_matrix(snap)
    coef = np.random.default_rng(3).standard_normal((40, 3, 2))
    values = NodeOperator(solver, snap, snap.L, 40).apply(coef)
    Pw = P * snap.w[:, None]
    projected = (Pw.T @ values.reshape(-1, 6)).reshape(120, 2)
    direct = A @ coef.reshape(120, 2)
    assert np.allclose(projected, direct, rtol=0, atol=1e-12 * np.abs(direct).max())


def test_the_two_level_sweeps_converge_to_the_finer_galerkin_solution(culicoides_same):
    """Each sweep brings the swimming twist of the coarse solve closer to that of a direct
    solve on the fine discretisation that judges it."""
    coarse_res = Resolution(70, panels_for(70, culicoides_same.minor_waves))
    fine_res = fine_resolution(coarse_res, culicoides_same.minor_waves)
    coarse = make_solver(culicoides_same, resolution=coarse_res)
    fine = make_solver(culicoides_same, resolution=fine_res)
    t = 0.3 * PERIOD
    got = corrected_solutions(coarse, fine, t)
    exact = fine.solve(t)
    errors = [np.linalg.norm(np.r_[s.U - exact.U, s.Omega - exact.Omega])
              for s in (got.solution, *got.sweeps)]
    assert errors[0] > 0 and all(b < a for a, b in zip(errors, errors[1:], strict=False))
    assert errors[-1] < 0.05 * errors[0]


@pytest.mark.slow
def test_the_residual_estimate_bounds_the_error_on_every_step_of_the_staircase(
        culicoides_same):
    """From below one harmonic to three (docs/model.md §3.7): the estimate is never below a
    third of the true error (a finer fixed solve), on the steps and on the plateaus."""
    gait = culicoides_same
    band = math.pi * gait.minor_waves
    top = math.ceil(4.5 * band)
    ref_solver = make_solver(gait, resolution=Resolution(top, math.ceil(2.5 * top / 12)))
    reference = _means(ref_solver, [ref_solver.solve(PERIOD * k / 4) for k in range(4)])
    for ratio in (0.8, 1.3, 1.9, 2.4, 3.0):
        modes = math.ceil(ratio * band)
        res = Resolution(modes, panels_for(modes, gait.minor_waves))
        level = ResidualLevel(gait, res)
        estimate = level.modes_estimate(4, _rel)[0]
        err = _rel(level.means(4, 0, None), reference)
        assert err <= 3 * estimate or (err <= TOLERANCE / 4 and estimate <= TOLERANCE / 4), \
            (modes, err, estimate)


def test_the_residual_certificate_judges_a_preset_from_its_own_solves(culicoides_same):
    result = swim(culicoides_same)
    acc = result.accuracy
    assert acc.certificate == "residual" and acc.converged
    assert acc.panels is None  # the residual is taken on a finer quadrature: modes covers it
    assert acc.modes is not None and acc.time is not None


def test_a_gait_the_residual_estimate_cannot_judge_goes_to_the_levels_certificate():
    """Lygaeus (opposite): its definiteness limit is below 2πw; the sweeps do not contract."""
    acc = swim(preset("lygaeus", -1)).accuracy
    assert acc.certificate == "levels"
    assert acc.handed_over.startswith("the residual estimate cannot judge this gait")
    assert acc.as_dict()["handed_over"] == acc.handed_over
    assert acc.converged and acc.panels is not None  # the levels certificate's components


def test_the_levels_certificate_is_kept_for_comparison(culicoides_same, capsys):
    levels = swim(culicoides_same, certificate="levels")
    assert levels.accuracy.certificate == "levels" and levels.accuracy.converged
    with pytest.raises(SuperhelixError, match="certificate = 'bogus': allowed residual, levels"):
        swim(culicoides_same, certificate="bogus")
    code, out, _ = run_cli(capsys, "simulate", "--species", "culicoides_melleus", "--chirality",
                           "same", "--certificate", "levels", "--json")
    assert code == 0 and json.loads(out)["accuracy"]["certificate"] == "levels"
