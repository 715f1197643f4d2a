"""The head and external loads (docs/model.md §8): exact resistances, limits of the coupled
solve, the paper's argument about c, Higdon's optima, Jung et al.'s towed superhelix, load
superposition and magnetic step-out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from superhelix_ros.model import Gait, Resolution, make_solver, preset, swim
from superhelix_ros.model.errors import GaitError
from superhelix_ros.model.head import Head, faxen_rows, head_flow_fields, spheroid_coefficients
from superhelix_ros.model.kinematics import Pose, quat_to_matrix, rkmk_step
from superhelix_ros.model.loads import Load, LoadError
from superhelix_ros.model.swimming import PERIOD, Swimmer, integrate


def regular_helix(pitch_deg: float, N: float, head: float | None, c: float = 1.0,
                  R: float = 1.0, a: float = 0.02) -> Gait:
    """A regular helix (r = 0) of the given pitch angle; c ≠ 0 rotates it about its axis."""
    return Gait(R=R, K=math.tan(math.radians(pitch_deg)) / R, r=0.0, c=c, N=N, a=a,
                chirality=1, head=None if head is None else Head(head))


def higdon_efficiency(result, head_radius: float) -> float:
    """Higdon's efficiency: the power to tow the head at the mean speed over the power."""
    return 6.0 * math.pi * head_radius * result.U_tilde**2 / result.power_mean


def test_sphere_alone_has_the_exact_stokes_resistance():
    b = 0.7
    R = Head(b).resistance()
    assert np.allclose(np.diag(R), [6 * math.pi * b] * 3 + [8 * math.pi * b**3] * 3,
                       rtol=1e-15, atol=0)
    assert np.count_nonzero(R - np.diag(np.diag(R))) == 0


def test_spheroid_resistance_is_continuous_at_the_series_switch_and_slender_at_large_aspect():
    switch = 1.0 / math.sqrt(0.75)  # e = 0.5
    below, above = spheroid_coefficients(switch * (1 - 1e-12)), spheroid_coefficients(switch)
    assert np.allclose(below, above, rtol=1e-9)
    assert np.allclose(spheroid_coefficients(1.0 + 1e-9), 1.0, atol=1e-8)
    aspect, b = 1e4, 1.0
    axial = 6 * math.pi * aspect * b * spheroid_coefficients(aspect)[0]
    slender = 8 * math.pi * aspect * b / (2 * math.log(2 * aspect) - 1)  # 4πμℓ/(ln(ℓ/b)-1/2)
    assert axial == pytest.approx(slender, rel=1e-6)
    # a prolate spheroid is harder to move across than along its axis
    R = Head(1.0, 3.0).resistance()
    assert R[0, 0] > R[2, 2] and R[3, 3] > R[5, 5]


def test_the_sphere_s_flow_meets_no_slip_on_its_surface_when_it_translates_and_spins():
    b, centre = 0.7, np.array([0.1, -0.2, 0.3])
    head = Head(b)
    normals = np.random.default_rng(1).normal(size=(50, 3))
    points = centre + b * normals / np.linalg.norm(normals, axis=1)[:, None]
    U, W = np.array([0.3, -0.5, 0.2]), np.array([0.4, 0.1, -0.7])
    load = head.resistance() @ np.concatenate([U, W])  # its force and torque on the fluid
    flow = np.einsum("qaj,j->qa", head_flow_fields(points, centre, head), load)
    assert np.abs(flow - (U + np.cross(W, points - centre))).max() < 1e-13


def test_faxen_rows_give_the_flow_and_half_the_vorticity_of_point_forces_at_the_head():
    head, centre = Head(0.5), np.zeros(3)
    rng = np.random.default_rng(2)
    X, w, f = rng.normal(size=(7, 3)) * 3 + 4, rng.random(7), rng.normal(size=(7, 3))

    def flow(x):  # of the forces -w f (the filament's on the fluid) at X
        r = x - X
        d = np.linalg.norm(r, axis=1)
        G = np.eye(3) / d[:, None, None] + r[:, :, None] * r[:, None, :] / d[:, None, None]**3
        return np.einsum("q,qab,qb->a", w, G, -f) / (8 * math.pi)

    h = 1e-5
    grad = np.array([(flow(centre + h * e) - flow(centre - h * e)) / (2 * h)
                     for e in np.eye(3)]).T  # grad[a, k] = ∂_k u_a
    half_vorticity = 0.5 * np.array([grad[2, 1] - grad[1, 2], grad[0, 2] - grad[2, 0],
                                     grad[1, 0] - grad[0, 1]])
    rows = np.einsum("iqa,qa->i", faxen_rows(X, w, centre, head), f)
    laplacian = sum((flow(centre + h * 100 * e) - 2 * flow(centre) + flow(centre - h * 100 * e))
                    / (h * 100)**2 for e in np.eye(3))
    assert np.allclose(rows[:3], flow(centre) + head.radius**2 / 6 * laplacian, atol=1e-7)
    assert np.allclose(rows[3:], half_vorticity, atol=1e-8)


def test_rkmk_step_is_fourth_order_under_a_pose_dependent_twist():
    def twist(t, pose):
        E = quat_to_matrix(pose.q)
        w = E.T @ np.array([0.3, -0.2, 1.0]) + np.array([0.5 * math.cos(t), 0.2, 0.0])
        u = E.T @ np.array([0.0, 0.4, 0.1]) + np.array([1.0, 0.0, 0.3 * math.sin(t)])
        return np.concatenate([u, w])

    def end(n, T=3.0):
        pose = Pose.identity()
        for i in range(n):
            pose = rkmk_step(pose, twist, i * T / n, T / n)
        return pose.x

    ref = end(2048)
    errors = [np.linalg.norm(end(n) - ref) for n in (16, 32, 64)]
    assert errors[0] / errors[1] > 12 and errors[1] / errors[2] > 13, errors


@pytest.mark.parametrize("field,value", [("head_radius", 0.0), ("head_radius", -1.0),
                                         ("head_radius", math.inf), ("head_aspect", 0.5),
                                         ("head_aspect", 1e3), ("head_gap", 0.0)])
def test_head_out_of_range_is_refused_naming_the_value(field, value):
    kwargs = {"radius": 1.0, field.removeprefix("head_"): value}
    with pytest.raises(GaitError, match=field):
        Head(**kwargs)


def test_a_tiny_head_reproduces_the_headless_swimmer():
    g = preset("culicoides_melleus", "opposite")
    free, tiny = swim(g), swim(g.replace(head=Head(1e-4)))
    assert tiny.U_tilde == pytest.approx(free.U_tilde, rel=1e-4)
    assert tiny.eta == pytest.approx(free.eta, rel=1e-4)
    assert tiny.U_tilde != free.U_tilde


def test_a_far_head_adds_its_resistance_to_the_filament_s():
    g = Gait(R=1.0, K=0.3, r=0.4, c=0.0, N=1.0, a=0.05, chirality=-1)
    filament = make_solver(g).resistance(1.0)
    errors = []
    for gap in (30.0, 300.0):
        solver = make_solver(g.replace(head=Head(0.8, gap=gap)))
        x = solver.head_centre
        T = np.eye(6)
        T[0:3, 3:6] = -np.array([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])
        additive = filament + T.T @ Head(0.8).resistance() @ T
        errors.append(np.abs(solver.resistance(1.0) - additive).max() / np.abs(additive).max())
    assert errors[1] < 0.02 and errors[1] < errors[0] / 5  # the coupling decays like b/d


def test_c_changes_the_speed_with_a_head_and_not_without():
    g = preset("tenebrio_molitor", "same")
    bare = [swim(g.replace(c=c)).U_tilde for c in (0.0, 1.0)]
    assert bare[1] == pytest.approx(bare[0], rel=1e-6)
    head = [swim(g.replace(c=c, head=Head(3.0))) for c in (0.0, 1.0)]
    assert abs(head[1].U_tilde / head[0].U_tilde - 1) > 1e-3
    assert all(r.accuracy.converged for r in head)


def test_a_regular_helix_swims_head_first_with_a_head_and_not_at_all_without():
    bare = swim(regular_helix(45, 2, None))
    assert np.abs(bare.U_mean).max() == 0.0 and bare.eta == 0.0
    headed = swim(regular_helix(45, 2, 1.0))
    assert headed.solver.head_centre[2] < 0  # the head is behind the filament, at -z
    assert headed.Uz_mean < -1e-2 and abs(headed.Uz_mean) > 0.99 * headed.U_tilde
    assert headed.power_mean > 0 and headed.accuracy.converged


def test_higdon_best_helical_wave_has_a_pitch_near_45_degrees():
    pitches = (30, 37.5, 45, 52.5, 60)
    eff = [higdon_efficiency(swim(regular_helix(p, 3, 1.5)), 1.5) for p in pitches]
    best = pitches[int(np.argmax(eff))]
    assert 37.5 <= best <= 52.5, (best, eff)
    assert eff[0] < max(eff) and eff[-1] < max(eff)


def test_higdon_best_flagellum_is_about_ten_head_radii_long():
    radii = (0.75, 1.0, 1.5, 2.0, 3.0, 4.5)
    runs = [swim(regular_helix(45, 2, b)) for b in radii]
    eff = [higdon_efficiency(r, b) for r, b in zip(runs, radii, strict=True)]
    k = int(np.argmax(eff))
    assert 0 < k < len(radii) - 1, eff  # an interior optimum
    assert 6 <= runs[k].L / radii[k] <= 16, (runs[k].L / radii[k], eff)


def towed_rotation(R: float, chirality: int) -> float:
    """Rotation rate about the axis of a frozen superhelix towed along it by a unit force."""
    g = Gait(R=R, K=0.1, r=min(1.0, 0.3 / R), c=0.0, N=2, a=0.03, chirality=chirality)
    return float(np.linalg.inv(make_solver(g).resistance(0.0))[5, 2])


def test_towed_superhelix_of_opposite_chirality_reverses_its_rotation_as_r_grows():
    """Jung, Mareck, Fauci & Shelley (2007): minor amplitude fixed (0.3), major R grows."""
    radii = (0.4, 1.5, 4.0)
    opposite = [towed_rotation(R, -1) for R in radii]
    same = [towed_rotation(R, 1) for R in radii]
    assert opposite[0] < 0 < opposite[1] and opposite[2] > 0
    assert all(w > 0 for w in same)


def test_a_constant_load_superposes_on_the_free_swimming_as_a_direct_solve_predicts():
    g = Gait(R=1.0, K=0.3, r=0.4, c=0.0, N=1.0, a=0.05, chirality=-1, head=Head(0.8))
    res = Resolution(41, 6, 12, 16)
    result = swim(g, resolution=res)
    swimmer = Swimmer(g, result.signals, result.solver.head_centre)
    solver = make_solver(g, resolution=res)
    wrench = np.array([0.3, -0.1, 0.5, 0.02, 0.1, -0.2])
    free, loaded = solver.solve(0.7), solver.solve(0.7, load=wrench)
    drift = np.linalg.solve(solver.resistance(0.7), wrench)
    assert np.allclose(np.concatenate([loaded.U, loaded.Omega]),
                       np.concatenate([free.U, free.Omega]) + drift, rtol=0, atol=1e-12)
    for load in (Load(force=[0.3, 0.0, 0.5], frame="body"),
                 Load(force=[0.5, 0.2, -0.4], torque=[0.0, 0.3, 0.2], at_head=True)):
        steps = 64
        end = swimmer.trajectory(np.linspace(0, PERIOD, steps + 1), load=load)[-1].pose
        direct = integrate(solver, PERIOD, steps, load=load)[1][-1]
        assert np.abs(end.x - direct.x).max() < 1e-6 * np.linalg.norm(direct.x)
        assert np.abs(end.q - direct.q).max() < 1e-6
        assert np.linalg.norm(direct.x - swimmer.trajectory(
            np.linspace(0, PERIOD, steps + 1))[-1].pose.x) > 0.1  # the load matters


def test_with_c_nonzero_integrate_turns_a_body_moment_with_the_body_frame_as_the_stepper():
    """c = 0.4 with a head, a magnetic moment fixed in the body in a rotating field and a
    body-frame torque: integrate on the gait's solver (its c = 0 frame, turned back by
    R_z(-Kct)), integrate on a solver of the c = 0.4 centreline itself (the body frame, the
    head not spinning) and the node's stepper give one trajectory."""
    g = Gait(R=1.0, K=0.3, r=0.4, c=0.4, N=1.0, a=0.05, chirality=-1, head=Head(0.8))
    res = Resolution(41, 6, 12, 16)
    result = swim(g, resolution=res)
    swimmer = Swimmer(g, result.signals, result.solver.head_centre)
    load = Load(torque=[0.0, 0.5, 0.0], frame="body", moment=[2.0, 0.0, 0.0],
                field=[0.0, 1.0, 0.3], field_rate=0.2)
    steps = 64
    c0 = make_solver(g, resolution=res)
    assert c0.frame_spin == pytest.approx(g.K * g.c)
    body = type(c0)(g.superhelix, res, g.head, c0.head_centre)  # the body frame: no spin
    assert body.frame_spin == 0.0
    end = swimmer.trajectory(np.linspace(0, PERIOD, steps + 1), load=load)[-1].pose
    for solver in (c0, body):
        direct = integrate(solver, PERIOD, steps, load=load)[1][-1]
        assert np.abs(end.x - direct.x).max() < 1e-5 * np.linalg.norm(direct.x)
        assert np.abs(end.q - direct.q).max() < 1e-5
    free = integrate(c0, PERIOD, steps)[1][-1]
    assert np.linalg.norm(free.x - end.x) > 0.05 * np.linalg.norm(free.x)  # the load acts


def test_a_rotating_field_is_followed_below_step_out_and_lost_above():
    g = Gait(R=0.5, K=2.0, r=0.0, c=0.0, N=3, a=0.03, chirality=1, head=Head(1.0))
    result = swim(g)
    swimmer = Swimmer(g, result.signals, result.solver.head_centre)
    # m·B times the force-free rotational mobility (R⁻¹)_{Ωz,Tz}, m·B = 1
    step_out = float(np.linalg.inv(swimmer.resistance(0.0))[5, 5])
    rates = []
    for frac in (0.95, 1.05):
        w = frac * step_out
        load = Load(moment=[1.0, 0.0, 0.0], field=[1.0, 0.0, 0.0], field_rate=w)
        times = np.linspace(0.0, 30 * 2 * math.pi / w, 3001)
        states = swimmer.trajectory(times, load=load)
        angle = np.unwrap([math.atan2(m[1, 0], m[0, 0])
                           for m in (quat_to_matrix(s.pose.q) for s in states)])
        half = len(times) // 2
        rates.append((angle[-1] - angle[half]) / (times[-1] - times[half]) / w)
        if frac < 1:
            speed = (states[-1].pose.x[2] - states[half].pose.x[2]) / (times[-1] - times[half])
            assert speed > 0  # a right-handed helix turned counter-clockwise screws forward
    assert rates[0] == pytest.approx(1.0, abs=1e-4)
    assert rates[1] < 0.9


def test_a_huge_field_with_no_moment_is_no_load_and_its_size_never_nan():
    load = Load(force=[1.0, 0.0, 0.0], field=[1e308, 1e308, 1e308])
    assert load.magnitude(None) == 1.0 and load.pose_dependent  # a lab force, no torque
    assert Load(moment=[1e-200, 0, 0], field=[1e200, 0, 0]).magnitude(None) == pytest.approx(1.0)


def test_loads_that_are_not_three_finite_numbers_are_refused():
    for bad in ([1.0, 2.0], [1.0, math.nan, 0.0], "x"):
        with pytest.raises(LoadError, match="force"):
            Load(force=bad)
    with pytest.raises(LoadError, match="frame"):
        Load(frame="world")
