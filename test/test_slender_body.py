"""SBT and RFT operators: prolate spheroid (docs/model.md §5.1), convergence, definiteness,
rigid-body resistance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from superhelix_ros.model import (
    Gait,
    Resolution,
    ResolutionError,
    RftSolver,
    SbtSolver,
    StraightRod,
    definiteness_limit,
    helix_resistance,
    swim,
)
from superhelix_ros.model.quadrature import Discretisation, legendre_table, log_eigenvalues
from superhelix_ros.model.swimming import PERIOD, period_means, signals_of


def spheroid_drag(length: float, eps: float) -> tuple[float, float]:
    """Exact Stokes drag (axial, transverse) of a prolate spheroid, semi-axes L/2 and εL."""
    a, b = length / 2, eps * length
    e = math.sqrt(1 - (b / a) ** 2)
    lg = math.log((1 + e) / (1 - e))
    axial = 16 * math.pi * a * e**3 / ((1 + e**2) * lg - 2 * e)
    transverse = 32 * math.pi * a * e**3 / ((3 * e**2 - 1) * lg + 2 * e)
    return axial, transverse


def test_log_eigenvalues_are_the_legendre_finite_part_eigenvalues():
    # ∫ (P_n(y) - P_n(x)) / |y - x| dy = -L_n P_n(x), checked by brute-force quadrature
    x = 0.3
    y, w = np.polynomial.legendre.leggauss(400)
    ln = log_eigenvalues(8)
    for n in range(8):
        total = 0.0
        for lo, hi in ((-1.0, x), (x, 1.0)):
            yy = lo + (hi - lo) * (y + 1) / 2
            pn = legendre_table(yy, n + 1)[:, n]
            px = legendre_table(np.array([x]), n + 1)[0, n]
            total += (hi - lo) / 2 * np.sum(w * (pn - px) / np.abs(yy - x))
        assert total == pytest.approx(-ln[n] * legendre_table(np.array([x]), n + 1)[0, n],
                                      abs=1e-9)


def test_straight_rod_drag_is_the_sbt_closed_form_and_force_is_uniform():
    L, eps = 10.0, 1e-3
    solver = SbtSolver(StraightRod(L, eps * L), Resolution(modes=12, panels=6))
    R = solver.resistance()
    c0 = solver.c0
    assert R[2, 2] == pytest.approx(4 * math.pi * L / c0, rel=1e-12)
    assert R[0, 0] == pytest.approx(8 * math.pi * L / (2 + c0), rel=1e-12)
    assert R[1, 1] == pytest.approx(R[0, 0], rel=1e-12)
    # force density of a translating rod: uniform, opposite to the motion
    snap = solver.snapshot(0.0)
    op = solver.force_operator(snap)
    v = np.zeros((snap.X.shape[0], 3, 2))
    v[:, 2, 0] = 1.0
    v[:, 0, 1] = 1.0
    f = op(v)
    assert np.allclose(f[:, 2, 0], -4 * math.pi / c0, rtol=1e-12)
    assert np.allclose(f[:, 0, 1], -8 * math.pi / (2 + c0), rtol=1e-12)
    assert np.abs(f[:, :2, 0]).max() < 1e-12


def test_spheroid_drag_converges_to_exact_at_order_eps_squared():
    L = 1.0
    errors = []
    for eps in (0.02, 0.01, 0.005, 0.0025):
        R = SbtSolver(StraightRod(L, eps * L), Resolution(modes=8, panels=6)).resistance()
        axial, transverse = spheroid_drag(L, eps)
        errors.append((abs(R[2, 2] / axial - 1), abs(R[0, 0] / transverse - 1)))
    errors = np.array(errors)
    assert errors[-1].max() < 1e-4
    ratios = errors[:-1] / errors[1:]  # halving ε divides an O(ε²) error by about 4
    assert np.all(ratios > 3.5) and np.all(ratios < 5.0)  # (a log factor on the transverse one)
    assert np.all(errors / np.array([0.02, 0.01, 0.005, 0.0025])[:, None] ** 2 < 5.0)


def test_rft_drag_coefficients_are_the_local_part_of_sbt():
    L = 10.0
    R = RftSolver(StraightRod(L, 0.01 * L), Resolution(modes=4, panels=6)).resistance()
    c0 = -math.log(1e-4 * math.e)
    assert R[2, 2] == pytest.approx(4 * math.pi * L / c0, rel=1e-12)
    assert R[0, 0] == pytest.approx(8 * math.pi * L / (2 + c0), rel=1e-12)


def test_definiteness_limit_is_where_the_tangential_eigenvalue_changes_sign():
    for eps in (1e-2, 2e-3, 4e-4):
        c0 = -math.log(eps**2 * math.e)
        m = definiteness_limit(eps)
        ln = log_eigenvalues(m + 1)
        assert ln[m - 1] < c0 <= ln[m]
        assert m == pytest.approx(0.34 / eps, rel=0.05)


def test_thick_filament_converges_beyond_the_definiteness_limit():
    """ε ≈ 0.015: the limit is 23 modes. The residual certificate judges its modes on a fine
    space beyond the limit; the levels certificate goes beyond it itself. Both agree
    with a solve at twice their modes, panels and time samples (docs/model.md §3)."""
    gait = Gait.from_fields("same", R=1.10, K=0.327, r=0.0737, N=1, a=0.307, c=0)
    limit = definiteness_limit(gait.epsilon)
    for certificate in ("residual", "levels"):
        result = swim(gait, certificate=certificate)
        res = result.resolution
        assert result.accuracy.converged and result.accuracy.certificate == certificate
        assert res.modes > limit or certificate == "residual"
        _agrees_with_twice_the_resolution(gait, result)


def _agrees_with_twice_the_resolution(gait, result):
    res = result.resolution
    fine = swim(gait, resolution=Resolution(2 * res.modes, 2 * res.panels,
                                            time_samples=2 * res.time_samples))
    assert result.U_tilde == pytest.approx(fine.U_tilde, rel=1e-4)
    assert result.eta == pytest.approx(fine.eta, rel=1e-4)


def test_a_gait_beyond_the_limit_with_strong_harmonics_is_certified_on_more_time_samples():
    """ε ≈ 0.0039 (limit 88 modes). On 4 time samples its Ũ seemed to drift with M by ~5e-4;
    that was aliasing of strong harmonics of the body twist. The certifier refines the time
    samples and, compared on the samples levels share, the modes converge: the result agrees
    with 400 modes, 100 panels and 32 samples (docs/model.md §3.6)."""
    gait = Gait.from_fields("same", R=7.12493, K=0.26966, r=0.0297888, N=2, a=0.398931, c=0)
    result = swim(gait)
    res = result.resolution
    assert result.accuracy.converged and res.modes > definiteness_limit(gait.epsilon)
    assert res.time_samples >= 16
    solver = SbtSolver(gait.superhelix, Resolution(400, 100))
    sols = [solver.solve(PERIOD * k / 32) for k in range(32)]
    fine = period_means(signals_of(sols), solver.xi_par, solver.length0)
    assert result.U_tilde == pytest.approx(fine.U_tilde, rel=1e-4)
    assert result.eta == pytest.approx(fine.eta, rel=1e-4)


def test_a_gait_whose_operator_does_not_dissipate_beyond_the_limit_is_never_certified():
    """ε ≈ 0.040, 12 times beyond its definiteness limit of 9 modes: at one instant the
    resistance matrix is not positive definite (or the power negative), which Stokes flow
    forbids; the result says so instead of being certified (its values of η were 0 or 12 %
    for neighbouring thick gaits, "converged" in M)."""
    for fields in (dict(R=1, K=0.16, r=0.3, N=3, a=5), dict(R=1, K=0.16, r=0.3, N=1, a=2)):
        acc = swim(Gait.from_fields("same", c=0, **fields), tol=1e-2).accuracy
        assert not acc.converged and "not dissipative" in acc.reason, fields
        assert "definiteness limit" in acc.reason


def test_a_dissipative_gait_has_positive_definite_resistance_and_positive_power(culicoides_same):
    sol = SbtSolver(culicoides_same.superhelix, Resolution(99, 17)).solve(0.7)
    R = SbtSolver(culicoides_same.superhelix, Resolution(99, 17)).resistance(0.7)
    assert sol.dissipative and sol.power > 0 and np.linalg.eigvalsh(R + R.T).min() > 0


def test_a_quadrature_too_coarse_for_the_modes_is_refused_as_ill_conditioned(culicoides_same):
    with pytest.raises(ResolutionError) as err:
        SbtSolver(culicoides_same.superhelix, Resolution(modes=160, panels=8)).solve(0.0)
    assert "ill-conditioned" in str(err.value) and "allowed >= 1e-11" in str(err.value)


def test_spectral_convergence_in_modes_for_culicoides(culicoides_same):
    """Error in (U, Ω) falls geometrically with M (reference at the definiteness limit)."""
    shape = culicoides_same.superhelix
    limit = definiteness_limit(culicoides_same.epsilon)

    def solve(m):
        res = Resolution(modes=m, panels=max(26, int(2.5 * m / 12) + 1))
        sol = SbtSolver(shape, res).solve(0.4)
        return np.concatenate([sol.U, sol.Omega])

    ref = solve(limit)
    ms = [30, 50, 70, 90, 110]
    err = [np.linalg.norm(solve(m) - ref) / np.linalg.norm(ref) for m in ms]
    assert err[-1] < 1e-3 * err[0]
    slope = np.polyfit(ms, np.log(err), 1)[0]
    assert slope < -0.05  # geometric: at least a factor e every 20 modes
    assert err[1] < err[0] and err[3] < err[1]


def test_quadrature_is_converged_at_the_default_panels(culicoides_same):
    shape = culicoides_same.superhelix
    a = SbtSolver(shape, Resolution(modes=99, panels=21)).solve(1.0)
    b = SbtSolver(shape, Resolution(modes=99, panels=42)).solve(1.0)
    assert np.allclose(a.U, b.U, rtol=0, atol=1e-8)
    assert np.allclose(a.Omega, b.Omega, rtol=0, atol=1e-8)


def test_graded_panels_reach_the_requested_end_width():
    d = Discretisation.build(100.0, 10, 12, 0.05)
    widths = np.diff(d.breaks)
    assert widths[0] <= 0.05 and widths[-1] <= 0.05 and widths.max() == pytest.approx(10.0)
    assert d.weights.sum() == pytest.approx(100.0)


def test_chebyshev_panels_follow_the_cosine_and_keep_the_end_grading():
    d = Discretisation.build(100.0, 10, 12, 0.05, chebyshev=True)
    widths = np.diff(d.breaks)
    assert widths[0] <= 0.05 and widths[-1] <= 0.05
    assert np.allclose(widths, widths[::-1])  # symmetric about the middle
    mid = 100.0 * (np.cos(np.pi * 4 / 10) - np.cos(np.pi * 5 / 10)) / 2
    assert widths.max() == pytest.approx(mid)  # the widest panels are the central ones
    assert d.weights.sum() == pytest.approx(100.0)


def test_chebyshev_panels_keep_high_modes_well_conditioned_where_equal_panels_do_not():
    """Tenebrio (same) at 300 modes on 38 panels (1.5 nodes per mode): Chebyshev panels give
    nearly the reciprocal condition number of a quadrature twice as fine, equal panels a
    system four orders of magnitude closer to singular (docs/model.md §3.5)."""
    gait = Gait.from_preset("tenebrio_molitor", "same")
    modes, panels = 300, 38

    def solve(panels: int, chebyshev: bool):
        solver = SbtSolver(gait.superhelix, Resolution(modes, panels))
        lp = solver.curve.param_length
        solver.disc = Discretisation.build(lp, panels, 12, 64 * lp / modes**2, chebyshev)
        return solver.solve(0.0)

    fine = solve(2 * panels, True)
    cheb, equal = solve(panels, True), solve(panels, False)
    assert cheb.rcond > 0.3 * fine.rcond and equal.rcond < 1e-3 * fine.rcond
    assert abs(cheb.U[2] / fine.U[2] - 1) < 1e-5
    assert abs(cheb.U[2] / fine.U[2] - 1) < abs(equal.U[2] / fine.U[2] - 1)


def test_one_block_factorisation_solves_every_leading_block():
    from superhelix_ros.model.blocklu import LeadingBlockLU

    rng = np.random.default_rng(3)
    A = rng.normal(size=(60, 60)) + 8 * np.eye(60)
    b = rng.normal(size=(60, 7))
    lu = LeadingBlockLU(A, [60, 30, 45])
    for n in (30, 45, 60):
        exact = np.linalg.solve(A[:n, :n], b[:n])
        assert np.allclose(lu.solve(n, b[:n]), exact, rtol=1e-12, atol=1e-12)
        inverse = np.linalg.inv(A[:n, :n])
        true = 1 / (np.abs(A[:n, :n]).sum(0).max() * np.abs(inverse).sum(0).max())
        assert 0.999999 * true <= lu.rcond(n) <= 3 * true  # the norm estimate is a lower bound


def test_a_singular_leading_block_has_zero_reciprocal_condition_number():
    from superhelix_ros.model.blocklu import LeadingBlockLU

    A = np.eye(6)
    A[3:, 3:] = 0.0
    with np.errstate(all="ignore"), pytest.warns(Warning):
        lu = LeadingBlockLU(A, [3, 6])
    assert lu.rcond(3) == pytest.approx(1.0) and lu.rcond(6) == 0.0


@pytest.mark.parametrize("model", ["sbt", "rft"])
def test_helix_resistance_is_symmetric_positive_definite(model):
    R, _, _ = helix_resistance(3, 30.0, 0.005, model=model)
    asym = np.abs(R - R.T).max() / np.abs(R).max()
    assert asym < 1e-10  # symmetric to round-off (measured ~1e-16)
    assert np.linalg.eigvalsh((R + R.T) / 2).min() > 0
    # axisymmetric-on-average structure: translation along the axis couples to axial rotation
    assert abs(R[2, 5]) > 1e-3 * abs(R[2, 2])


def test_helix_resistance_rejects_bad_geometry():
    from superhelix_ros.model import GaitError

    with pytest.raises(GaitError, match="pitch angle = 95"):
        helix_resistance(3, 95.0, 0.005)
