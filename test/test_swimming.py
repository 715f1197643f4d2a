"""Swimming: lab frame, symmetries and the published behaviour of docs/model.md §5."""

from __future__ import annotations

import math

import numpy as np
import pytest

from superhelix_ros.model import (
    Gait,
    Pose,
    Resolution,
    SbtSolver,
    Swimmer,
    SwimmerState,
    integrate,
    make_solver,
    preset,
    swim,
)
from superhelix_ros.model.asymptotics import small_amplitude_speed
from superhelix_ros.model.geometry import Superhelix
from superhelix_ros.model.kinematics import (
    magnus_step,
    matrix_to_quat,
    quat_to_matrix,
    rotation_z,
    screw_mean_velocity,
    se3_exp,
)
from superhelix_ros.model.swimming import PERIOD, TrigInterpolant


def rel(a: float, b: float) -> float:
    """Relative difference |a/b - 1|."""
    return abs(a / b - 1.0)

# ---------------------------------------------------------------- kinematics


def test_se3_exponential_matches_matrix_exponential():
    from scipy.linalg import expm

    twist = np.array([0.3, -0.2, 0.5, 0.4, 1.1, -0.7])
    hat = np.zeros((4, 4))
    u, w = twist[:3], twist[3:]
    hat[:3, :3] = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
    hat[:3, 3] = u
    g = expm(hat)
    dx, dq = se3_exp(twist)
    assert np.allclose(quat_to_matrix(dq), g[:3, :3], atol=1e-13)
    assert np.allclose(dx, g[:3, 3], atol=1e-13)
    assert np.allclose(matrix_to_quat(g[:3, :3]), dq, atol=1e-12)


def test_magnus_step_is_fourth_order_and_keeps_rotations_orthonormal():
    def twist(t):
        return np.array([1 + 0.3 * math.cos(t), 0.2 * math.sin(2 * t), 0.1,
                         0.5 * math.sin(t), 0.4, 0.3 * math.cos(3 * t)])

    def run(steps):
        pose = Pose.identity()
        for i in range(steps):
            pose = magnus_step(pose, twist, i * PERIOD / steps, PERIOD / steps)
        return pose

    ref = run(2048)
    e1 = np.linalg.norm(run(32).x - ref.x)
    e2 = np.linalg.norm(run(64).x - ref.x)
    assert 12 < e1 / e2 < 20  # 2^4 = 16
    rot = ref.rotation
    assert np.allclose(rot @ rot.T, np.eye(3), atol=1e-13)


def test_screw_mean_velocity_is_the_axial_drift_of_a_repeated_screw():
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    dx, dq = se3_exp(np.concatenate([[0.4, -0.1, 0.3], 0.7 * axis]))
    rot = quat_to_matrix(dq)
    mean = screw_mean_velocity(rot, dx, 2.0)
    # brute force: many repeats of the screw
    x, q = np.zeros(3), np.eye(3)
    for _ in range(20000):
        x, q = x + q @ dx, q @ rot
    assert np.allclose(mean, x / (20000 * 2.0), atol=2e-4 * np.linalg.norm(mean))
    assert np.allclose(screw_mean_velocity(np.eye(3), dx, 2.0), dx / 2.0)


def test_trig_interpolant_is_exact_at_samples_and_for_low_harmonics():
    n = 5
    t = PERIOD * np.arange(n) / n
    f = lambda s: 1.0 + 0.5 * np.cos(s) - 0.25 * np.sin(2 * s)  # noqa: E731
    interp = TrigInterpolant(f(t)[:, None])
    for s in (0.1, 1.7, 4.0):
        assert interp(s)[0] == pytest.approx(f(s), abs=1e-13)
    assert interp.mean[0] == pytest.approx(1.0)


# ---------------------------------------------------------------- docs/model.md §5


def test_regular_helix_does_not_swim():
    """r = 0, c = 1: the travelling major wave is a rigid rotation (docs/model.md §5.2)."""
    g = Gait(R=1.5, K=0.2, r=0.0, c=1.0, N=3, a=0.25, chirality=1)
    res = swim(g)
    assert np.linalg.norm(res.U_mean) < 1e-8 * g.c
    assert res.eta == 0.0
    # directly at c = 1 (no reduction): the body counter-rotates, U = 0, Ω = Kc ẑ
    sol = SbtSolver(g.superhelix, res.resolution).solve(0.3)
    assert np.linalg.norm(sol.U) < 1e-10
    assert np.allclose(sol.Omega, [0, 0, g.K * g.c], atol=1e-10)


def test_lab_motion_does_not_depend_on_c_while_body_frame_does(culicoides_same):
    """c = 0 vs c = 0.4 with direct solves at every stage (docs/model.md §5.3)."""
    g0 = culicoides_same
    g4 = g0.replace(c=0.4)
    res0 = swim(g0)
    solver4 = SbtSolver(g4.superhelix, res0.resolution)
    times, poses, twists = integrate(solver4, PERIOD, 48)
    theta = g4.K * g4.c * PERIOD
    # per-period screw of the c = 0.4 run seen in the rotating shape frame (module docstring)
    rot = poses[-1].rotation @ rotation_z(-theta)
    mean4 = screw_mean_velocity(rot, poses[-1].x, PERIOD)
    assert np.linalg.norm(mean4 - res0.U_mean) < 1e-4 * np.linalg.norm(res0.U_mean)
    # and the lab trajectory itself, against the same integrator at c = 0
    _, poses0, _ = integrate(make_solver(g0, resolution=res0.resolution), PERIOD, 48)
    x0 = np.array([p.x for p in poses0])
    x4 = np.array([p.x for p in poses])
    assert np.abs(x4 - x0).max() < 1e-6 * np.abs(x0).max()
    # body-frame signals differ: at t = 0.5 the c = 0.4 body twist is not the c = 0 one
    sol0 = make_solver(g0, resolution=res0.resolution).solve(0.5)
    sol4 = solver4.solve(0.5)
    assert abs(sol4.Omega[2] - sol0.Omega[2]) == pytest.approx(g4.K * g4.c, rel=1e-6)
    assert np.linalg.norm(sol4.U - sol0.U) > 1e-3


def test_swimmer_step_follows_the_general_integrator_for_c_nonzero(culicoides_same):
    g4 = culicoides_same.replace(c=0.4)
    res = swim(g4)
    swimmer = Swimmer(g4, res.signals)
    state = SwimmerState(0.0, Pose.identity())
    for _ in range(200):
        state = swimmer.step(state, PERIOD / 200)
    solver = SbtSolver(g4.superhelix, res.resolution)
    _, poses, _ = integrate(solver, PERIOD, 48)
    assert np.linalg.norm(state.pose.x - poses[-1].x) < 1e-3 * np.linalg.norm(poses[-1].x)
    assert np.allclose(state.pose.rotation, poses[-1].rotation, atol=1e-4)
    assert np.linalg.norm(state.pose.q) == pytest.approx(1.0, abs=1e-14)


def test_mirror_image_gait_swims_as_the_mirror_image():
    """(K, χ) → (−K, −χ) reflects the superhelix in y (docs/model.md §5.4): U → PU, Ω → −PΩ."""
    a = Superhelix(1.4, 0.2, 0.35, 0.0, 2, 0.25, 1)
    b = Superhelix(1.4, -0.2, 0.35, 0.0, 2, 0.25, -1)
    P = np.diag([1.0, -1.0, 1.0])
    sp = np.linspace(0, a.param_length, 41)
    assert np.allclose(b.evaluate(sp, 0.9)[0], a.evaluate(sp, 0.9)[0] @ P, atol=1e-13)
    res = Resolution(modes=60, panels=16)
    sa, sb = SbtSolver(a, res).solve(0.9), SbtSolver(b, res).solve(0.9)
    scale = np.abs(np.concatenate([sa.U, sa.Omega])).max()
    assert np.abs(sb.U - P @ sa.U).max() < 1e-11 * scale
    assert np.abs(sb.Omega + P @ sa.Omega).max() < 1e-11 * scale
    assert sb.power == pytest.approx(sa.power, rel=1e-12)


def test_time_samples_needed_for_c0(culicoides_same):
    """Three samples per period give 1e-3, four give 1e-5 (smooth periodic body frame)."""
    base = make_solver(culicoides_same).resolution
    ref = swim(culicoides_same, resolution=Resolution(base.modes, base.panels, time_samples=8))
    err = {}
    for n in (2, 3, 4):
        r = swim(culicoides_same, resolution=Resolution(base.modes, base.panels, time_samples=n))
        err[n] = max(rel(r.U_tilde, ref.U_tilde), rel(r.eta, ref.eta))
    assert err[3] < 1e-3 and err[4] < 1e-5 and err[2] > err[3]


@pytest.mark.parametrize("R, K, N", [(1.5, 0.16, 3), (3.0, 0.3, 2), (5.0, 0.2, 2), (8.0, 0.36, 4)])
@pytest.mark.parametrize("chi", [1, -1])
def test_rft_matches_small_amplitude_asymptotics(R, K, N, chi):
    g = Gait(R=R, K=K, r=0.01, c=0, N=N, a=1.0, chirality=chi)
    g = g.replace(a=1e-3 * g.length)  # ε = 1e-3
    res = swim(g, model="rft")
    formula = small_amplitude_speed(R, K, 0.01, N, chi, res.c0)
    # the formula is the body-frame period mean of U_z (docs/model.md §4)
    assert rel(res.Ub_mean[2], formula) < 0.02
    assert rel(res.U_tilde, abs(formula)) < 0.02


@pytest.mark.slow
def test_direction_reversal_with_major_amplitude():
    """K = 0.16, a = 0.28, N = 3, opposite, r = 0.4: ⟨U_z⟩ < 0 at R = 7, > 0 at R = 9 (§5.7)."""
    uz = {R: swim(Gait(R=R, K=0.16, r=0.4, c=0, N=3, a=0.28, chirality=-1)).Uz_mean
          for R in (7.0, 9.0)}
    assert uz[7.0] == pytest.approx(-0.016, abs=0.002)
    assert uz[9.0] == pytest.approx(0.25, abs=0.01)


@pytest.mark.slow
@pytest.mark.parametrize("R, r", [(2.0, 0.1), (5.0, 0.3), (9.0, 0.4), (10.0, 0.5)])
def test_same_chirality_swims_against_the_wave(R, r):
    assert swim(Gait(R=R, K=0.16, r=r, c=0, N=3, a=0.28, chirality=1)).Uz_mean < 0


CONVERGED = {
    # docs/model.md §6: (U~, eta, <U_z>) from a converged independent solver
    ("culicoides_melleus", 1): (0.05126, 0.003081, -0.05125),
    ("culicoides_melleus", -1): (0.1501, 0.01488, -0.1501),
    ("tenebrio_molitor", 1): (0.4260, 0.01379, -0.3649),
    ("tenebrio_molitor", -1): (0.4184, 0.00895, 0.4182),
}
PUBLISHED = {
    ("culicoides_melleus", 1): (0.051, 0.0030),
    ("culicoides_melleus", -1): (0.15, 0.015),
    ("tenebrio_molitor", 1): (0.40, 0.012),
    ("tenebrio_molitor", -1): (0.41, 0.0086),
}


@pytest.mark.parametrize("name, chi", list(CONVERGED))
def test_species_reproduce_converged_and_published_values(name, chi):
    res = swim(preset(name, chi))
    U, eta, uz = CONVERGED[name, chi]
    assert rel(res.U_tilde, U) < 0.01
    assert rel(res.eta, eta) < 0.02
    assert res.Uz_mean == pytest.approx(uz, rel=0.01)
    Up, etap = PUBLISHED[name, chi]
    assert rel(res.U_tilde, Up) < 0.08
    # η+ of Tenebrio is published as 1.2 % but the converged reference of docs/model.md is
    # 1.379 % (15 % apart): there the converged value is the one to match (checked above)
    if (name, chi) != ("tenebrio_molitor", 1):
        assert rel(res.eta, etap) < 0.08


def test_tenebrio_opposite_sbt_changes_sign_of_uz_and_rft_does_not():
    """Species preset with r varied: SBT's ⟨U_z⟩ changes sign near r ≈ 0.1, RFT's never (§5.6)."""
    sbt = {r: swim(preset("tenebrio_molitor", -1, r=r)).Uz_mean for r in (0.05, 0.29)}
    assert sbt[0.05] < 0 < sbt[0.29]
    rft = [swim(preset("tenebrio_molitor", -1, r=r), model="rft").Uz_mean
           for r in (0.05, 0.15, 0.29, 0.5)]
    assert all(u < 0 for u in rft) or all(u > 0 for u in rft)


def test_culicoides_rft_close_to_sbt_for_opposite_and_about_double_for_same():
    ratio = {chi: swim(preset("culicoides_melleus", chi), model="rft").U_tilde
             / swim(preset("culicoides_melleus", chi)).U_tilde for chi in (1, -1)}
    assert abs(ratio[-1] - 1) < 0.15
    assert 1.6 < ratio[1] < 2.6


def test_exact_screw_limit_versus_slow_finite_time_average_for_megaselia():
    """docs/model.md §4: for Megaselia (same chirality) |x(t)|/t after 10 periods overestimates the
    speed by tens of percent; the repeated screw converges to the exact limit we report."""
    res = swim(preset("megaselia_scalaris", "same"))
    rot, dx = res.screw.rotation, res.screw.x
    x, q = np.zeros(3), np.eye(3)
    averages = {}
    for n in range(1, 200001):
        x, q = x + q @ dx, q @ rot
        if n in (10, 200000):
            averages[n] = np.linalg.norm(x) / (n * PERIOD)
    assert averages[10] > 1.3 * res.U_tilde
    assert rel(averages[200000], res.U_tilde) < 0.01
