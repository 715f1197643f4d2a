"""Several swimmers and a wall in one fluid (issue 12, docs/model.md §9): Blake's image system,
the coupled SBT solve (iterative against dense), the free limits, the far field and the drag of
a rod near a wall against the asymptotics of Katz, Blake & Paveri-Fontana (1975)."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from superhelix_ros.model import SuperhelixError, swim
from superhelix_ros.model.coupling import (
    ContactError,
    FarRule,
    PhaseResponse,
    Placement,
    Suspension,
    dipole_flow,
)
from superhelix_ros.model.geometry import StraightRod
from superhelix_ros.model.head import Head, head_flow_fields
from superhelix_ros.model.interaction import (
    CoupledMotion,
    InteractionRun,
    SwimmerStart,
    run_to_tolerance,
)
from superhelix_ros.model.kinematics import Pose, quat_to_matrix
from superhelix_ros.model.loads import Load
from superhelix_ros.model.resolution import Resolution
from superhelix_ros.model.sbt import SbtSolver
from superhelix_ros.model.solvers import make_solver
from superhelix_ros.model.species import preset
from superhelix_ros.model.swimming import Swimmer, SwimmerState, integrate
from superhelix_ros.model.wall import Wall, blake_image, stokeslet


@pytest.fixture(scope="module")
def culicoides():
    return make_solver(preset("culicoides_melleus", "opposite"))


def _tilted() -> np.ndarray:
    q = np.array([0.9, 0.1, -0.3, 0.2])
    return quat_to_matrix(q / np.linalg.norm(q))


@pytest.mark.parametrize("normal", [[0, 0, 1.0], [1.0, 0, 0], [0.3, -0.5, 0.8]])
def test_blake_tensor_vanishes_on_the_wall_is_divergence_free_and_reciprocal(normal):
    rng = np.random.default_rng(1)
    wall = Wall(np.array([0.5, -1.0, 2.0]), np.array(normal))
    tangents = wall.basis[:2]

    def above(n, spread, lo, hi):
        return (wall.point + rng.normal(size=(n, 2)) @ tangents * spread
                + np.outer(rng.uniform(lo, hi, n), wall.normal))

    def green(x, y):
        return stokeslet(x, y) + blake_image(x, y, wall)

    sources = above(5, 2.0, 0.5, 3.0)
    on_wall = above(7, 3.0, 0.0, 0.0)
    assert np.abs(green(on_wall, sources)).max() < 1e-14  # no slip, exactly
    assert np.abs(stokeslet(on_wall, sources)).max() > 0.5  # which the free kernel breaks
    targets = above(4, 1.0, 0.5, 3.0)
    h = 1e-5
    div = sum((green(targets + h * e, sources)[a] - green(targets - h * e, sources)[a])
              / (2 * h) for a, e in enumerate(np.eye(3)))
    assert np.abs(div).max() < 1e-8
    assert np.allclose(green(targets, sources),
                       green(sources, targets).transpose(1, 0, 3, 2), atol=1e-15)


def test_far_neighbours_and_a_far_wall_reproduce_the_free_swimmer_to_1e_6(culicoides):
    free = culicoides.solve(0.3)
    far = 1e4 * free.L
    pair = Suspension([Placement(culicoides, 0.3),
                       Placement(culicoides, 0.3, position=np.array([far, 0.0, 0.0]))])
    walled = Suspension([Placement(culicoides, 0.3, position=np.array([far, 0.0, 0.0]))],
                        wall=Wall(np.zeros(3), np.array([1.0, 0.0, 0.0])))
    for result in (pair.solve(), pair.solve_direct(), walled.solve(), walled.solve_direct()):
        for sol in result.solutions:
            assert np.abs(sol.U - free.U).max() < 1e-6 * np.abs(free.U).max()
            assert np.abs(sol.Omega - free.Omega).max() < 1e-6 * np.abs(free.Omega).max()
    near = Suspension([Placement(culicoides, 0.3),
                       Placement(culicoides, 0.3, position=np.array([0.3 * free.L, 0, 0]))])
    assert np.abs(near.solve().solutions[0].U - free.U).max() > 1e-4 * np.abs(free.U).max()


def test_iterative_coupled_solve_matches_the_dense_direct_solve(culicoides):
    L = culicoides.solve(0.0).L
    suspension = Suspension(
        [Placement(culicoides, 0.3),
         Placement(culicoides, 1.1, rotation=_tilted(), position=np.array([0.8, 0.1, 0.2]) * L),
         Placement(culicoides, 4.0, position=np.array([0.0, 0.9, 0.0]) * L,
                   load=np.array([0.0, 0.0, 50.0, 0.0, 0.0, 0.0]))],
        wall=Wall(np.array([-0.4 * L, 0.0, 0.0]), np.array([1.0, 0.1, 0.0])))
    iterative, direct = suspension.solve(), suspension.solve_direct()
    assert iterative.iterations >= 3 and iterative.residual < 1e-9
    for a, b in zip(iterative.solutions, direct.solutions, strict=True):
        scale = np.abs(b.U).max() + np.abs(b.Omega).max()
        assert np.abs(a.U - b.U).max() + np.abs(a.Omega - b.Omega).max() < 1e-8 * scale
        assert np.abs(a.f - b.f).max() < 1e-8 * np.abs(b.f).max()


def test_a_far_rule_keeps_the_total_force_and_interpolates_polynomials_exactly(culicoides):
    response = PhaseResponse(culicoides, 0.3)
    rule = FarRule(culicoides, response.snap, 48)
    f = response.free_force
    total = (response.snap.w[:, None] * f).sum(axis=0)
    assert np.abs(rule.gather(f).sum(axis=0) - total).max() < 1e-12 * np.abs(total).max()
    half = 0.5 * culicoides.disc.length
    coefficients = np.random.default_rng(3).normal(size=48)  # degree 47 < 48 nodes
    u = np.polynomial.legendre.leggauss(48)[0]
    values = rule.spread @ np.polynomial.legendre.legval(u, coefficients)
    exact = np.polynomial.legendre.legval(response.snap.sp / half - 1.0, coefficients)
    assert np.abs(values - exact).max() < 1e-10 * np.abs(exact).max()
    assert np.abs(rule.X - culicoides.curve.evaluate(half * (u + 1.0), 0.3)[0]).max() == 0


def _layout(species: str, spacing: float | None, height: float | None):
    """A swimmer at the origin (t = 0); a second one (t = 0.9) ``spacing`` L along x, or a
    Drosophila ``-spacing`` L along z (end to end); a wall ``height`` L away along -x, or tilted
    (normal (1, 0, 1)) when height is negative."""
    solver = make_solver(preset(species, "opposite"))
    L = solver.length0
    placements = [Placement(solver, 0.0)]
    if spacing is not None and spacing > 0:
        placements.append(Placement(solver, 0.9, position=np.array([spacing * L, 0.0, 0.0])))
    elif spacing is not None:
        placements.append(Placement(make_solver(preset("drosophila_obscura", "opposite")), 0.0,
                                    position=np.array([0.0, 0.0, -spacing * L])))
    wall = None
    if height is not None:
        normal = np.array([1.0, 0, 0]) if height > 0 else np.array([1.0, 0, 1.0]) / math.sqrt(2)
        lowest = float((solver.snapshot(0.0).X @ normal).min())
        wall = Wall(normal * (lowest - abs(height) * L), normal)
    return solver, placements, wall


@pytest.mark.parametrize("species, spacing, height", [
    ("culicoides_melleus", 0.3, 0.3), ("culicoides_melleus", 1.0, 0.5),
    ("culicoides_melleus", None, 0.1), ("culicoides_melleus", 0.2, None),
    ("tenebrio_molitor", 0.3, 0.3), ("tenebrio_molitor", -1.2, None),
    ("ceratitis_capitata", None, -0.3)])
def test_far_rules_change_the_coupled_twists_by_less_than_5e_6_of_their_size(species, spacing,
                                                                             height):
    solver, placements, wall = _layout(species, spacing, height)
    fast = Suspension(placements, wall)
    used = [b.rows.nodes for row in fast.coupling for b in row
            if b is not None and b.rows is not None]
    assert used and max(used) <= 0.6 * solver.disc.size  # coarse rules did the work
    full = Suspension(placements, wall, far_field=False).solve().solutions
    effects = []
    for a, b, p in zip(fast.solve().solutions, full, placements, strict=True):
        twist, reference = np.r_[a.U, a.Omega], np.r_[b.U, b.Omega]
        assert np.linalg.norm(twist - reference) < 5e-6 * np.linalg.norm(reference)
        alone = Suspension([p]).solve().solutions[0]
        effects.append(np.linalg.norm(reference - np.r_[alone.U, alone.Omega])
                       / np.linalg.norm(reference))
    assert max(effects) > 1e-4  # of a coupling that is there


def test_near_contact_the_full_rule_is_kept(culicoides):
    L = culicoides.length0
    near = Suspension([Placement(culicoides, 0.0),
                       Placement(culicoides, 0.9, position=np.array([0.05 * L, 0, 0]))])
    assert near.closest < 0.05 * L  # a few filament radii
    assert near.coupling[0][1].rows is None and near.coupling[0][1].cols is None


@pytest.fixture(scope="module")
def headed():
    return make_solver(preset("culicoides_melleus", "opposite").replace(head=Head(3.0, 1.5)))


def test_a_head_s_sources_carry_its_flow_and_read_its_faxen_terms(headed):
    """The point forces ``C h`` at the head's sources have the head's own flow (a sphere's in
    closed form) from near its surface outwards, to the fit's slip; and ``Cᵀ`` of a linear
    flow there is its Faxén terms (the velocity at the centre, half the vorticity)."""
    sphere = Head(3.0)
    sources = sphere.sources()
    rng = np.random.default_rng(5)
    h = rng.normal(size=6)
    directions = rng.normal(size=(20, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    for distance in (3.1, 6.0, 40.0):
        x = distance * directions
        exact = head_flow_fields(x, np.zeros(3), sphere) @ h
        fitted = sources.flow(x) @ h
        assert np.abs(fitted - exact).max() < 1e-3 * np.abs(exact).max()
    head = PhaseResponse(headed, 0.0).head  # a spheroid, aspect 1.5
    W, U = rng.normal(size=(3, 3)), rng.normal(size=3)
    W -= 0.5 * (W + W.T)  # a rigid rotation: the head moves with it
    a = head.cluster.T @ (head.points @ W.T + U).reshape(-1)
    vorticity = np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
    assert np.allclose(a[:3], U + W @ head.centre, rtol=1e-4, atol=1e-4 * np.abs(U).max())
    assert np.allclose(a[3:], 0.5 * vorticity, rtol=1e-4, atol=1e-4 * np.abs(W).max())


def test_swimmers_with_heads_iterative_matches_direct_and_alone_matches_the_solver(headed,
                                                                                  culicoides):
    L = headed.length0
    alone = headed.solve(0.3)
    far = Suspension([Placement(headed, 0.3), Placement(headed, 0.3, position=np.array(
        [1e4 * L, 0, 0]))], wall=Wall(np.array([-1e4 * L, 0, 0]), np.array([1.0, 0, 0])))
    for result in (far.solve(), far.solve_direct()):
        sol = result.solutions[0]
        assert np.abs(sol.U - alone.U).max() < 1e-6 * np.abs(alone.U).max()
        assert np.abs(sol.Omega - alone.Omega).max() < 1e-6 * np.abs(alone.Omega).max()
        assert np.abs(sol.head_load - alone.head_load).max() < 1e-6 * np.abs(
            alone.head_load).max()
    near = Suspension([Placement(headed, 0.3),
                       Placement(culicoides, 1.1, rotation=_tilted(),
                                 position=np.array([0.3, 0.1, 0.2]) * L)],
                      wall=Wall(np.array([-0.2 * L, 0.0, 0.0]), np.array([1.0, 0.1, 0.0])))
    iterative, direct = near.solve(), near.solve_direct()
    for a, b in zip(iterative.solutions, direct.solutions, strict=True):
        scale = np.abs(b.U).max() + np.abs(b.Omega).max()
        assert np.abs(a.U - b.U).max() + np.abs(a.Omega - b.Omega).max() < 1e-8 * scale
    head = iterative.solutions[0].head_load
    assert np.abs(head - direct.solutions[0].head_load).max() < 1e-8 * np.abs(head).max()
    # the neighbour and the wall do act on the head
    assert np.abs(head - alone.head_load).max() > 1e-4 * np.abs(head).max()
    R = near.resistance()
    assert np.abs(R - R.T).max() < 1e-8 * np.abs(R).max()


def test_coupled_grand_resistance_is_symmetric_and_positive_definite(culicoides):
    """Lorentz reciprocity holds for the coupled filaments and their images as for one."""
    L = culicoides.solve(0.0).L
    R = Suspension([Placement(culicoides, 0.3),
                    Placement(culicoides, 1.1, rotation=_tilted(),
                              position=np.array([0.8, 0.1, 0.2]) * L)],
                   wall=Wall(np.array([-0.4 * L, 0.0, 0.0]), np.array([1.0, 0.1, 0.0]))
                   ).resistance()
    assert np.abs(R - R.T).max() < 1e-8 * np.abs(R).max()
    assert np.linalg.eigvalsh(0.5 * (R + R.T))[0] > 0
    coupled = R[:6, 6:]
    assert np.abs(coupled).max() > 1e-3 * np.abs(R[:6, :6]).max()  # the blocks do couple


@pytest.mark.parametrize("species", ["culicoides_melleus", "tenebrio_molitor"])
def test_far_flow_of_a_swimmer_is_its_force_dipole_decaying_as_inverse_square(species):
    solver = make_solver(preset(species, "opposite"))
    suspension = Suspension([Placement(solver, 0.0)])
    result = suspension.solve()
    L = result.solutions[0].L
    centre, moment = suspension.force_dipole(0, result)
    directions = np.random.default_rng(0).normal(size=(20, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    errors = []
    for d in (5.0, 10.0, 20.0):
        points = centre + d * L * directions
        exact, dipole = suspension.flow_at(points, result), dipole_flow(points, centre, moment)
        errors.append(np.linalg.norm(exact - dipole) / np.linalg.norm(dipole))
    # the next multipole falls off one power faster: the relative error halves with d
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.02)
    assert errors[1] / errors[2] == pytest.approx(2.0, rel=0.02)
    if species == "tenebrio_molitor":  # a strong dipole: a few % from 5 body lengths on
        assert errors[0] < 0.07 and errors[2] < 0.02


def test_rod_near_a_wall_has_the_katz_blake_paveri_fontana_drag_per_length():
    """A rod of radius a parallel to the wall at height h, a << h << L: per length 2πμ/ln(2h/a)
    along it, 4πμ/ln(2h/a) across it parallel to the wall, 4πμ/(ln(2h/a) - 1) towards the
    wall (at mid-length; the ends lower the total drag by a few per cent)."""
    L, a = 1.0, 1e-4
    solver = SbtSolver(StraightRod(L, a), Resolution(modes=40, panels=60))
    along_x = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # body z → lab x
    for ratio in (50.0, 100.0):
        h = ratio * a
        suspension = Suspension([Placement(solver, 0.0, rotation=along_x,
                                           position=np.array([0.0, 0.0, h]))],
                                wall=Wall(np.zeros(3), np.array([0.0, 0.0, 1.0])))
        system, _, _, total, tables = suspension._system()  # the rod translating
        coef = np.linalg.solve(system[:total, :total], -system[:total, total:total + 3])
        f = np.einsum("qn,nak->qak", tables[0], coef.reshape(-1, 3, 3))
        member = suspension.members[0]
        mid = int(np.argmin(np.abs(member.snap.s - L / 2)))
        log = math.log(2 * h / a)
        assert -f[mid, 2, 2] == pytest.approx(2 * math.pi / log, rel=1e-3)  # along the rod
        assert -f[mid, 1, 1] == pytest.approx(4 * math.pi / log, rel=1e-3)  # across, parallel
        assert -f[mid, 0, 0] == pytest.approx(4 * math.pi / (log - 1), rel=1e-3)  # to the wall
        total = suspension.resistance()[2, 2] / L
        assert 0.9 < total / (2 * math.pi / log) < 1.0


def test_contact_with_a_neighbour_or_the_wall_is_refused_with_the_gap_and_the_minimum(
        culicoides, headed):
    radius = culicoides.curve.radius
    with pytest.raises(ContactError, match=r"swimmers 0 and 1 come within .* allowed >= 5 "
                                           r"filament radii"):
        Suspension([Placement(culicoides, 0.3), Placement(culicoides, 0.3,
                                                          position=np.array([radius, 0, 0]))])
    lowest = culicoides.snapshot(0.3).X[:, 0].min()
    with pytest.raises(ContactError, match="swimmer 0 comes within .* of the wall"):
        Suspension([Placement(culicoides, 0.3)],
                   wall=Wall(np.array([lowest - radius, 0, 0]), np.array([1.0, 0, 0])))
    below = headed.head_centre[2] - headed.head.polar  # the head's bottom, under the filament
    with pytest.raises(ContactError, match="swimmer 0's head comes within .* of the wall"):
        Suspension([Placement(headed, 0.3)],
                   wall=Wall(np.array([0, 0, below - radius]), np.array([0, 0, 1.0])))
    with pytest.raises(ContactError, match="swimmers 0 and 1 come within"):  # head to head
        Suspension([Placement(headed, 0.3), Placement(headed, 0.3, position=np.array(
            [2 * headed.head.polar + radius, 0, 0]))])


# ---------------------------------------------------------------------------- time stepping
def _culicoides_gait():
    return preset("culicoides_melleus", "opposite")


def test_far_swimmers_and_a_far_wall_move_as_the_free_swimmer_to_1e_6():
    gait = _culicoides_gait()
    far = 1e6
    starts = [SwimmerStart(gait), SwimmerStart(gait, Pose(np.array([far, 0.0, 0.0]),
                                                          np.array([1.0, 0.0, 0.0, 0.0])))]
    run = CoupledMotion(starts, Wall(np.array([-far, 0, 0]), np.array([1.0, 0, 0])),
                        steps_per_period=8).run(1.0)
    _, poses, _ = integrate(make_solver(gait), 2 * math.pi, 8)  # Magnus, a solve per stage
    travel = np.linalg.norm(poses[-1].x)
    for k, offset in enumerate((0.0, far)):
        end = run.positions[k][-1] - np.array([offset, 0.0, 0.0])
        assert np.abs(end - poses[-1].x).max() < 1e-6 * travel
        assert np.abs(run.quaternions[k][-1] - poses[-1].q).max() < 1e-6
    assert run.error < 1e-4 * travel and run.closest > 0.9 * far


def test_far_loaded_swimmers_move_as_the_single_swimmer_under_the_same_load():
    """A lab-frame force, a body-frame torque and a rotating field on a moment: far apart,
    every stage coupled, the coupled motion is the single swimmer's (integrate: the same load
    in the force balance of every stage); once a step within its estimate."""
    gait = _culicoides_gait()
    load = Load(force=[3.0, 0.0, 1.0], torque=[20.0, 0.0, 50.0], frame="body",
                moment=[0.0, 10.0, 0.0], field=[0.0, 0.0, 5.0], field_rate=0.3)
    far = 1e8  # a loaded swimmer's Stokeslet decays as 1/d only
    starts = [SwimmerStart(gait, load=load),
              SwimmerStart(gait, Pose(np.array([far, 0.0, 0.0]), np.array([1.0, 0, 0, 0])),
                           load=load)]
    run = CoupledMotion(starts, steps_per_period=8, coupling="stage").run(1.0)
    _, poses, _ = integrate(make_solver(gait), 2 * math.pi, 8, load=load)
    _, free, _ = integrate(make_solver(gait), 2 * math.pi, 8)
    travel = np.linalg.norm(poses[-1].x)
    for k, offset in enumerate((0.0, far)):
        end = run.positions[k][-1] - np.array([offset, 0.0, 0.0])
        assert np.abs(end - poses[-1].x).max() < 1e-6 * travel
        assert np.abs(run.quaternions[k][-1] - poses[-1].q).max() < 1e-6
    assert np.abs(poses[-1].x - free[-1].x).max() > 0.05 * travel  # the load does act
    step = CoupledMotion(starts, steps_per_period=8).run(1.0)
    assert np.abs(step.positions[0][-1] - poses[-1].x).max() < 3 * step.error + 1e-6 * travel


def test_a_loaded_swimmer_whose_body_turns_moves_as_the_node_s_swimmer():
    """c ≠ 0: the body frame turns against the solve frame, and the moment is fixed in the
    body (as for swimming.Swimmer, the node's stepper, on the same certified gait)."""
    gait = _culicoides_gait().replace(c=0.2)
    load = Load(force=[3.0, 0.0, 1.0], torque=[20.0, 0.0, 0.0], frame="body",
                moment=[0.0, 10.0, 0.0], field=[0.0, 0.0, 5.0])
    result = swim(gait)
    swimmer = Swimmer(gait, result.signals)
    ends = []
    for given in (load, None):
        run = CoupledMotion([SwimmerStart(gait, load=given)], steps_per_period=16,
                            coupling="stage", solvers={gait: result.solver}).run(1.0)
        state = SwimmerState(0.0, Pose.identity())
        for _ in range(400):
            state = swimmer.step(state, 2 * math.pi / 400, given)
        ends.append((run.positions[0][-1], state.pose.x))
        assert np.abs(run.quaternions[0][-1] - state.pose.q).max() < 1e-5
    # what the load does (the swimmer's interpolated signals differ from solves by ~1e-4)
    coupled, node = ends[0][0] - ends[1][0], ends[0][1] - ends[1][1]
    assert np.linalg.norm(node) > 0.1 * np.linalg.norm(ends[1][1])
    assert np.abs(coupled - node).max() < 1e-3 * np.linalg.norm(node)


def test_a_load_beyond_the_limits_is_refused_with_its_size():
    gait = _culicoides_gait()
    with pytest.raises(SuperhelixError, match=r"swimmer 0: the load \|E\| = 1e\+06 would drive"):
        CoupledMotion([SwimmerStart(gait, load=Load(force=[1e6, 0, 0]))])
    with pytest.raises(SuperhelixError, match=r"swimmer 0: the load turns it by up to .* rad "
                                              r"per step at 8 steps per period: allowed <= 0.5"):
        CoupledMotion([SwimmerStart(gait, load=Load(moment=[0, 1.0, 0], field=[0, 0, 1.0],
                                                    field_rate=9.0))])


def _pair_by_a_wall(height: float | None, spacing: float = 0.3, phase: float = 0.0
                    ) -> tuple[list[SwimmerStart], Wall | None]:
    """Two Culicoides ``spacing`` L apart, at ``phase`` and a phase of 1 ahead, the wall
    ``height`` L from the first (None: no wall)."""
    gait = _culicoides_gait()
    L = make_solver(gait).length0
    starts = [SwimmerStart(gait, phase=phase),
              SwimmerStart(gait, Pose(np.array([spacing * L, 0, 0]), np.array([1.0, 0, 0, 0])),
                           phase=phase + 1.0)]
    return starts, (None if height is None else
                    Wall(np.array([-height * L, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])))


def test_coupling_once_per_step_agrees_with_every_stage_within_its_error_estimate():
    starts, wall = _pair_by_a_wall(0.1)
    step = CoupledMotion(starts, wall, steps_per_period=8, coupling="step").run(1.0)
    stage = CoupledMotion(starts, wall, steps_per_period=8, coupling="stage").run(1.0)
    free = CoupledMotion(starts[:1], steps_per_period=8).run(1.0)
    for k in range(2):
        gap = np.abs(step.positions[k][-1] - stage.positions[k][-1]).max()
        assert gap <= step.error + stage.error
    # the wall and the neighbour do change the motion, by far more than the estimates
    assert np.abs(step.positions[0][-1] - free.positions[0][-1]).max() > 100 * step.error
    assert step.solves < stage.solves


@pytest.mark.parametrize("height, spacing, phase", [(0.2, 0.3, 0.0), (None, 0.2, 2.356)])
def test_a_run_bounds_what_the_far_rules_move_the_end_positions_by(height, spacing, phase):
    """Also where the start and the end are on the full rule and only the steps between use
    far rules (the second layout, from an adversarial pass: the bound was 0 there)."""
    starts, wall = _pair_by_a_wall(height, spacing, phase)
    fast = CoupledMotion(starts, wall, steps_per_period=8).run(1.0)
    full = CoupledMotion(starts, wall, steps_per_period=8, far_field=False).run(1.0)
    assert full.far_error == 0.0 and fast.far_error > 0.0
    for k in range(2):
        moved = np.abs(fast.positions[k][-1] - full.positions[k][-1]).max()
        assert moved <= fast.far_error
    travel = np.abs(full.positions[0][-1] - full.positions[0][0]).max()
    assert fast.far_error < 1e-4 * travel


def test_error_control_doubles_the_steps_until_the_end_positions_meet_the_tolerance():
    gait = _culicoides_gait()
    L = make_solver(gait).length0
    starts = [SwimmerStart(gait)]
    wall = Wall(np.array([-0.2 * L, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    once, met = run_to_tolerance(starts, wall, 1.0, None)
    assert met and once.steps_per_period == 8
    travel = np.linalg.norm(once.positions[0][-1] - once.positions[0][0])
    tol = 0.3 * once.error / travel  # 8 steps do not meet it
    run, met = run_to_tolerance(starts, wall, 1.0, tol)
    assert met and run.steps_per_period >= 16
    assert run.error <= tol * travel * 1.01

    assert run.solves > once.solves  # every run counted
    with pytest.raises(SuperhelixError, match=r"position tolerance = 0: allowed 1e-12 to 0.5"):
        run_to_tolerance(starts, wall, 1.0, 0)


def test_error_control_stops_before_a_doubled_run_that_would_be_too_long(monkeypatch):
    """20 000 periods are allowed at 8 steps a period, not at 16: the control stops unmet
    after the first run instead of refusing the second after it (a stand-in for the run)."""
    runs = []

    def fake_run(self, periods, samples=200, progress=None):
        runs.append(self.steps_per_period)
        path = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        return InteractionRun(np.array([0.0, 1.0]), [path], [np.zeros((2, 4))],
                              [np.zeros(3)], 1.0, self.steps_per_period, 1, 0.0, 1.0)

    monkeypatch.setattr(CoupledMotion, "run", fake_run)
    run, met = run_to_tolerance([SwimmerStart(_culicoides_gait())], None, 20000.0, 1e-6)
    assert not met and runs == [8] and run.steps_per_period == 8


def test_coupled_motion_refuses_bad_settings_and_a_start_in_contact():
    gait = _culicoides_gait()
    with pytest.raises(SuperhelixError, match="steps_per_period = 5: allowed an even integer 4"):
        CoupledMotion([SwimmerStart(gait)], steps_per_period=5)
    with pytest.raises(SuperhelixError, match="coupling = 'often': allowed 'step' or 'stage'"):
        CoupledMotion([SwimmerStart(gait)], coupling="often")
    with pytest.raises(SuperhelixError, match=r"c = 10: the body spins .* allowed <= 0.5"):
        CoupledMotion([SwimmerStart(gait.replace(c=10.0))])
    with pytest.raises(SuperhelixError, match=r"periods = 0.01: allowed 0.25 to 25000 at 8"):
        CoupledMotion([SwimmerStart(gait)]).run(0.01)
    touching = [SwimmerStart(gait), SwimmerStart(gait)]  # the same place
    with pytest.raises(ContactError, match="swimmers 0 and 1 touch or overlap: allowed >= 5"):
        CoupledMotion(touching).run(1.0)


def test_interact_command_reports_every_swimmer_and_refuses_bad_layouts(tmp_path, capsys):
    from superhelix_ros import cli

    code = cli.main(["interact", "--species", "culicoides_melleus", "--count", "2",
                     "--spacing", "160", "--wall-distance", "80", "--periods", "0.5",
                     "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    data = json.loads(out)
    assert len(data["swimmers"]) == 2 and data["wall"]["normal"] == [1.0, 0.0, 0.0]
    first, second = data["swimmers"]
    assert first["start"] == [0.0, 0.0, 0.0] and second["start"] == [160.0, 0.0, 0.0]
    assert first["U_mean"][2] < 0 and data["accuracy"]["converged"]
    assert 0 < data["error"] < 1e-3 and data["closest"] < 80
    code = cli.main(["interact", "--species", "culicoides_melleus", "--count", "2",
                     "--spacing", "160", "--wall-distance", "80", "--force", "3,0,1",
                     "--periods", "0.5", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    pushed = json.loads(out)["swimmers"]
    for a, b in zip(pushed, data["swimmers"], strict=True):  # the force does push them
        assert abs(a["U_mean"][0] - b["U_mean"][0]) > 1e-3
    layout = tmp_path / "pair.yaml"
    layout.write_text("swimmers:\n  - species: tenebrio_molitor\n    chirality: same\n"
                      "  - species: culicoides_melleus\n    position: [900, 0, 0]\n"
                      "    orientation: [0.7071067811865476, 0.7071067811865476, 0, 0]\n"
                      "    phase: 1.5\n    head_radius: 3\n"
                      "    load: {force: [0, 0, 1], at: head, moment: [0, 1, 0],"
                      " field: [1, 0, 0]}\n"
                      "wall: {point: [0, -300, 0], normal: [0, 1, 0]}\n")
    assert cli.main(["interact", "--config", str(layout), "--periods", "0.25"]) == 0
    out = capsys.readouterr().out
    assert "swimmer 1" in out and "wall through (0, -300, 0) normal (0, 1, 0)" in out
    assert "accuracy     end positions to" in out
    bad = {
        "swimmers: []\n": "allowed a list of 1 to 16 swimmers",
        "swimmers:\n  - species: culicoides_melleus\n    phase: .nan\n":
            r"swimmers\[0\].phase = nan is out of range",
        "swimmers:\n  - species: culicoides_melleus\n    orientation: [1, 1, 0, 0]\n":
            "allowed a unit quaternion",
        "swimmers:\n  - R: 7\n": r"swimmers\[0\]: without species give the whole gait",
        "swimmers:\n  - species: culicoides_melleus\n    colour: red\n":
            r"swimmers\[0\]: unknown key colour",
        "swimmers:\n  - species: culicoides_melleus\n    head_aspect: 2\n":
            r"swimmers\[0\]: head_aspect needs head_radius",
        "swimmers:\n  - species: culicoides_melleus\n    head_radius: -1\n":
            r"swimmers\[0\]: head_radius = -1 is out of range: allowed 0 < head_radius",
        "swimmers:\n  - species: culicoides_melleus\n    load: {force: [1, 0]}\n":
            r"swimmers\[0\].load.force = \[1, 0\]: allowed a list of 3 numbers",
        "swimmers:\n  - species: culicoides_melleus\n    load: {weight: 1}\n":
            r"swimmers\[0\].load: unknown key weight",
        "swimmers:\n  - species: " + "x" * 5000 + "\n":  # the message stays short
            r"swimmers\[0\].species = 'x+\.\.\.x+': allowed a name of at most 64 characters$",
        "swimmers:\n  - [" + "[1, " * 300 + "1" + "]" * 300 + "]\n":
            r"swimmers\[0\] = \[\[.*: allowed a mapping",
        "swimmers:\n  - species: culicoides_melleus\n    load: {force: [1, 0, 0], at: head}\n":
            r"swimmers\[0\].load.at = head needs a head",
        "swimmers:\n  - species: culicoides_melleus\n    load: {field: [1, 0, 0]}\n":
            r"swimmers\[0\].load: a magnetic torque needs both field and moment",
        "swimmers:\n  - species: culicoides_melleus\n    load: {force: [1e6, 0, 0]}\n":
            r"swimmer 0: the load \|E\| = 1e\+06 would drive it",
        "swimmers:\n  - species: culicoides_melleus\nwall: {point: [0, 0, 0]}\n":
            "allowed a mapping with point and normal",
        "swimmers: [\n": "malformed layout",
        "swimmers:\n  - species: culicoides_melleus\n    R: 5.0\n    R: 8.0\n":
            r"malformed layout .*: key 'R' given twice: allowed once per mapping \(line 4\)",
        "swimmers:\n  - species: culicoides_melleus\nswimmers: []\n":
            r"key 'swimmers' given twice",
        "swimmers:\n  - species: culicoides_melleus\n    position: [1.0e2, x, 0]\n":
            r"swimmers\[0\].position\[1\] = 'x' is not a number",
    }
    for text, message in bad.items():
        layout.write_text(text)
        assert cli.main(["interact", "--config", str(layout)]) == 2
        err = capsys.readouterr().err
        assert re.search(message, err) and len(err.strip().splitlines()) == 1, (text, err)
        assert len(err) < 300, err  # however long the file's values
    assert cli.main(["interact", "--species", "culicoides_melleus", "--periods", "0.25",
                     "--json"]) == 0  # alone: no gap to report
    assert json.loads(capsys.readouterr().out)["closest"] is None
    for args, message in (
            (["--config", str(layout), "--head-radius", "1"], "--head-radius would do nothing"),
            (["--steps-per-period", "3"], "steps_per_period = 3: allowed an even integer 4"),
            (["--count", "3"], "--count = 3 needs --spacing"),
            (["--count", "17", "--spacing", "100"], "--count = 17: allowed 1 to 16"),
            (["--count", "2", "--spacing", "0.1"], "swimmers 0 and 1 come within"),
            (["--wall-distance", "-5"], "--wall-distance = -5.0 is out of range: allowed 0 to"),
            (["--config", str(layout), "--count", "2"], "--config gives the whole layout"),
            (["--config", str(layout), "--force", "1,0,0"], "--force would do nothing"),
            (["--field", "0,0,1"], "a magnetic torque needs both --field and --moment")):
        assert cli.main(["interact", "--species", "culicoides_melleus", *args]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, (args, err)


def test_a_layout_may_override_a_merged_anchor_without_counting_as_a_repeated_key(tmp_path):
    from superhelix_ros.layouts import load_layout

    layout = tmp_path / "merged.yaml"
    layout.write_text("swimmers:\n  - &s {species: culicoides_melleus, position: [0, 0, 0]}\n"
                      "  - <<: *s\n    position: [200, 0, 0]\n")
    starts, wall = load_layout(layout)
    assert wall is None and [s.pose.x.tolist() for s in starts] == [[0, 0, 0], [200, 0, 0]]
    assert starts[0].gait == starts[1].gait
    # an anchor that merges and overrides itself, used twice (its node is flattened once)
    layout.write_text("swimmers:\n  - {<<: &s {<<: {species: culicoides_melleus},"
                      " position: [0, 0, 0]}, position: [300, 0, 0]}\n  - *s\n")
    starts, _ = load_layout(layout)
    assert [s.pose.x.tolist() for s in starts] == [[300, 0, 0], [0, 0, 0]]
