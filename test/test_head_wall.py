"""The head's sources (superhelix_ros.model.head_sources): a sphere's five mobility functions
beside a wall against the exact results, a spheroid's drag and surface slip, and a swimmer
with a head beside a wall converged under refinement of the head."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from superhelix_ros.cli import main
from superhelix_ros.model.certify import swim
from superhelix_ros.model.chirality import Chirality
from superhelix_ros.model.coupling import ContactError, Placement, Suspension
from superhelix_ros.model.head import Head
from superhelix_ros.model.head_sources import (
    head_sources,
    sphere_wall_resistance,
    surface_slip,
    wall_resistance,
)
from superhelix_ros.model.kinematics import rotation_z
from superhelix_ros.model.solvers import make_solver
from superhelix_ros.model.species import gait_from
from superhelix_ros.model.swimming import body_twist
from superhelix_ros.model.wall import Wall

#: The exact bipolar-coordinate solutions for a sphere parallel to a wall at centre height
#: h/a (O'Neill 1964 translation, Dean & O'Neill 1963 rotation; the values of those series
#: as tabulated in the public haloless/StupidCFD WallSphereResTab.csv, agreeing with Goldman,
#: Cox & Brenner 1967): F/(6πμaU), the coupling F/(6πμa²Ω) = T/(6πμa²U), T/(8πμa³Ω).
PARALLEL_EXACT = {
    1.5: (1.5957066, 0.022098616, 1.4806607 * 0.75),
    2.0: (1.3827524, 0.006699615, 1.3890447 * 0.75),
    3.0: (1.2271551, 0.001360302, 1.349061 * 0.75),
    4.0: (1.1619561, 0.00044241, 1.3398954 * 0.75),
}


def brenner(h: float) -> float:
    """Brenner (1961): F/(6πμaU) of a sphere moving normal to a wall, centre at h/a, exact
    series with cosh α = h/a."""
    alpha = math.acosh(h)
    n = np.arange(1, 200)
    n = n[(n + 0.5) * alpha < 300]
    terms = n * (n + 1) / ((2 * n - 1) * (2 * n + 3)) * (
        (2 * np.sinh((2 * n + 1) * alpha) + (2 * n + 1) * np.sinh(2 * alpha))
        / (4 * np.sinh((n + 0.5) * alpha) ** 2 - (2 * n + 1) ** 2 * np.sinh(alpha) ** 2) - 1)
    return 4.0 / 3.0 * math.sinh(alpha) * float(terms.sum())


def jeffery(h: float) -> float:
    """Jeffery (1915): T/(8πμa³Ω) of a sphere turning about the wall's normal,
    ``sinh³α Σ 1/sinh³(nα)``."""
    alpha = math.acosh(h)
    n = np.arange(1, 200)
    n = n[n * alpha < 200]
    return float((math.sinh(alpha) ** 3 / np.sinh(n * alpha) ** 3).sum())


def faxen_parallel(h: float) -> tuple[float, float]:
    """The far-field series (Faxén; Goldman, Cox & Brenner 1967), x = a/h:
    ``F/(6πμaU) = 1/(1 - 9x/16 + x³/8 - 45x⁴/256 - x⁵/16)``, ``T/(8πμa³Ω) = 1/(1 - 5x³/16)``,
    each to O(x⁶)."""
    x = 1.0 / h
    return (1.0 / (1 - 9 * x / 16 + x**3 / 8 - 45 * x**4 / 256 - x**5 / 16),
            1.0 / (1 - 5 * x**3 / 16))


WALL = Wall(np.zeros(3), np.array([1.0, 0.0, 0.0]))  # the plane x = 0, the fluid at x > 0


def sphere_beside_wall(h: float, level: int) -> np.ndarray:
    """A unit sphere's 6×6 resistance with its centre at x = h (exact free part plus what the
    wall adds)."""
    head = Head(1.0, level=level)
    return head.resistance() + wall_resistance(head.sources(), np.array([h, 0.0, 0.0]),
                                               np.eye(3), WALL)


def exact_mobility(h: float) -> dict[str, float]:
    """The five mobility functions of a unit sphere at h (normalised by 1/(6πμa),
    1/(8πμa³) and 1/(6πμa²)) from the exact resistances (the parallel 2×2 block inverted)."""
    out = {"normal": 1.0 / brenner(h), "rotation normal": 1.0 / jeffery(h)}
    if h in PARALLEL_EXACT:
        ft, coupling, tr = PARALLEL_EXACT[h]
    else:  # far: the series, and no exact coupling (checked by refinement below)
        (ft, tr), coupling = faxen_parallel(h), None
    if coupling is not None:
        block = np.array([[6 * math.pi * ft, 6 * math.pi * coupling],
                          [6 * math.pi * coupling, 8 * math.pi * tr]])
        M = np.linalg.inv(block)
        out.update({"parallel": M[0, 0] * 6 * math.pi, "rotation parallel": M[1, 1] * 8 * math.pi,
                    "coupling": abs(M[0, 1]) * 6 * math.pi})
    else:
        out.update({"parallel": 1.0 / ft, "rotation parallel": 1.0 / tr})
    return out


def mobility_functions(R: np.ndarray) -> dict[str, float]:
    """The same five from a resistance with the wall's normal along x."""
    M = np.linalg.inv(R)
    return {"normal": M[0, 0] * 6 * math.pi, "rotation normal": M[3, 3] * 8 * math.pi,
            "parallel": M[1, 1] * 6 * math.pi, "rotation parallel": M[5, 5] * 8 * math.pi,
            "coupling": abs(M[1, 5]) * 6 * math.pi}


@pytest.mark.parametrize("h", [1.5, 2.0, 3.0, 4.0, 6.0, 10.0, 20.0])
def test_a_sphere_beside_a_wall_has_the_exact_mobility_functions(h):
    """Normal translation (Brenner 1961) and rotation about the normal (Jeffery 1915) exactly
    at every height; parallel translation, rotation and their coupling against the exact
    bipolar series to 4 radii, beyond against the far-field series (O(x⁶), under 2e-5 there).
    Within 1 % from 3 radii out at the default level, and far closer in fact."""
    got = mobility_functions(sphere_beside_wall(h, 2))
    want = exact_mobility(h)
    for name, value in want.items():
        bound = 1e-4 if h >= 3 else 1e-3
        assert abs(got[name] / value - 1) < bound, (name, got[name], value)
    default = mobility_functions(sphere_beside_wall(h, 1))
    for name, value in want.items():
        if name != "coupling" or h <= 10:  # the coupling is 1e-6 of the drag at 20 radii
            assert abs(default[name] / value - 1) < (1e-2 if h >= 3 else 2e-2), name


def test_the_translation_rotation_coupling_falls_as_the_fourth_power_of_the_height():
    """Goldman, Cox & Brenner (1967): ``Ω = (3/32)(a/h)⁴ F/(6πμa²)`` to leading order; the
    ratio to it approaches 1 as 1 - O(a/h) (the next order), and refining the head's sources
    changes it by under 1 % out to 20 radii."""
    ratios, fine = {}, {}
    for h in (6.0, 10.0, 20.0):
        ratios[h] = mobility_functions(sphere_beside_wall(h, 2))["coupling"] / (
            3 / 32 * h**-4)
        fine[h] = mobility_functions(sphere_beside_wall(h, 3))["coupling"] / (3 / 32 * h**-4)
        assert abs(ratios[h] / fine[h] - 1) < 1e-2
    slopes = [(1 - ratios[h]) * h for h in (6.0, 10.0, 20.0)]  # (1 - ratio)/(a/h)
    assert 0 < ratios[6.0] < ratios[10.0] < ratios[20.0] < 1
    assert max(slopes) - min(slopes) < 0.1 * max(slopes)  # a clean first-order approach
    assert abs(1 - ratios[20.0]) < 0.06


@pytest.mark.parametrize("aspect", [1.0, 1.5, 2.0, 3.0, 5.0])
def test_a_head_s_sources_give_the_exact_spheroid_drag_and_no_slip_on_its_surface(aspect):
    """The fit's own resistance is the exact spheroid's (Kim & Karrila's closed forms), and
    its slip on surface points between the fitted ones is under 1 % of the surface speed at
    the default level, falling at each finer level (slenderer heads than 5 get more slip: the
    points are bounded)."""
    exact = Head(1.0, aspect).resistance()
    slips = []
    for level in (0, 1, 2) if aspect <= 2 else (0, 1):
        sources = head_sources(1.0, aspect, level)
        assert np.abs(sources.resistance - exact).max() < 2e-3 * np.abs(exact).max()
        slips.append(surface_slip(sources))
    assert slips[1] < 1e-2
    assert all(a > b for a, b in zip(slips[:-1], slips[1:], strict=True))


def test_a_head_s_wall_resistance_is_reciprocal_and_vanishes_far_away():
    """What the wall adds is (nearly) symmetric, positive definite and gone far away; for a
    spheroid it depends on the tilt of its axis towards the wall."""
    sources = head_sources(1.0, 2.0, 1)
    tilt = np.array([[math.cos(0.7), 0, math.sin(0.7)], [0, 1, 0],
                     [-math.sin(0.7), 0, math.cos(0.7)]])  # its axis towards the wall
    near = wall_resistance(sources, np.array([3.0, 0, 0]), tilt, WALL)
    assert np.abs(near - near.T).max() < 1e-4 * np.abs(near).max()
    assert np.linalg.eigvalsh(0.5 * (near + near.T))[0] > 0
    upright = wall_resistance(sources, np.array([3.0, 0, 0]), np.eye(3), WALL)
    assert np.abs(near - upright).max() > 1e-2 * np.abs(upright).max()
    far = wall_resistance(sources, np.array([1e5, 0, 0]), tilt, WALL)
    assert np.abs(far).max() < 1e-4 * np.abs(near).max()


def _headed(level: int):
    gait = gait_from(None, Chirality.parse("same"), R=1, K=1, r=0, c=1, N=2, a=0.02)
    return make_solver(gait.replace(head=Head(1.5, level=level)))


def _circling(solver, H: float, phases: int = 8) -> float:
    """The period mean of the body's angular velocity about the wall's normal (x), frozen at
    the start pose beside the wall x = -H: the swimmer's circling rate (c = 1, K = 1: the
    solve frame is the body's turned by R_z(-t))."""
    wall = Wall(np.array([-H, 0, 0]), np.array([1.0, 0, 0]))
    omega = []
    for k in range(phases):
        t = 2 * math.pi * k / phases
        sol = Suspension([Placement(solver, t, rotation_z(-t))], wall).solve().solutions[0]
        omega.append(body_twist(np.concatenate([sol.U, sol.Omega]), 1.0, t)[3])
    return float(np.mean(omega))


def test_a_swimmer_with_a_head_circles_at_a_rate_converged_under_refining_the_head():
    """A regular helix with a spherical head beside a wall (4 model lengths from the axis,
    2.7 head radii): its wall-induced rotation about the normal changes by under 0.5 % from
    level 1 to 2, less than from 0 to 1; far away it is the swimmer's alone."""
    rates = [_circling(_headed(level), 4.0) for level in (0, 1, 2)]
    assert abs(rates[1] - rates[2]) < 5e-3 * abs(rates[2])
    assert abs(rates[1] - rates[2]) < abs(rates[0] - rates[1])
    solver = _headed(1)
    alone = np.mean([body_twist(np.concatenate([sol.U, sol.Omega]), 1.0, t)[3]
                     for t in 2 * math.pi * np.arange(8) / 8 for sol in [solver.solve(t)]])
    far = _circling(solver, 1e6)
    assert abs(far - alone) < 1e-6 * abs(rates[1]) + 1e-12
    assert abs(rates[1] - far) > 1e-2 * abs(far)  # the wall does turn it


def test_superhelix_resistance_beside_a_wall_prints_the_coupled_resistance(capsys):
    """``superhelix resistance --wall-distance H``: the suspension's resistance about the body
    origin (JSON key R); a far wall gives the free one; a rigid helix is refused."""
    args = ["resistance", "--R", "1", "--K", "1", "--r", "0", "--c", "0", "--N", "2", "--a",
            "0.02", "--chirality", "same", "--head-radius", "1.5", "--json"]
    assert main(args + ["--wall-distance", "4"]) == 0
    near = json.loads(capsys.readouterr().out)
    assert main(args + ["--wall-distance", "1e6"]) == 0
    far = np.array(json.loads(capsys.readouterr().out)["R"])
    assert main(args) == 0
    free = np.array(json.loads(capsys.readouterr().out)["R"])
    R = np.array(near["R"])
    assert near["wall_distance"] == 4
    assert np.abs(far - free).max() < 1e-6 * np.abs(free).max()
    assert R[0, 0] > 1.2 * free[0, 0]  # pushing towards the wall is harder
    assert np.abs(R - R.T).max() < 1e-6 * np.abs(R).max()
    assert main(["resistance", "--turns", "2", "--pitch-angle", "40", "--eps", "0.01",
                 "--wall-distance", "3"]) == 2
    assert "--wall-distance needs a gait" in capsys.readouterr().err


def test_a_swimmer_s_speed_with_an_elongated_head_converges_under_refining_the_head():
    """A regular helix (c = 1) behind a spheroidal head of aspect 2 and radius 1, at one fixed
    resolution of the filament: Ũ and η change by under 1e-5 from level 1 to 2, less than from
    level 0 to 1."""
    gait = gait_from(None, Chirality.parse("same"), R=1, K=1, r=0, c=1, N=2, a=0.02)
    base = swim(gait.replace(head=Head(1.0, 2.0)))
    runs = [swim(gait.replace(head=Head(1.0, 2.0, level=level)), resolution=base.resolution)
            for level in (0, 1, 2)]
    for key in ("U_tilde", "eta"):
        values = [getattr(r, key) for r in runs]
        assert abs(values[1] - values[2]) < 1e-5 * values[2]
        assert abs(values[1] - values[2]) < abs(values[0] - values[1])


def test_a_head_near_a_wall_is_judged_by_its_own_surface_and_named_when_it_crosses():
    """The clearance is the spheroid's own (its tilt towards the wall included), not its
    bounding sphere's: an aspect-3 head lying along the wall 1.4 radii clear runs; tilted
    into the wall it is refused; through the wall it is said to cross it."""
    gait = gait_from(None, Chirality.parse("same"), R=1, K=1, r=0, c=0, N=2, a=0.02)
    solver = make_solver(gait.replace(head=Head(0.5, 3.0)))
    centre = solver.head_centre
    # its bounding sphere (radius 1.5) would reach 0.3 through this wall
    along = Suspension([Placement(solver, 0.0)], Wall(np.array([-1.2, 0, 0]),
                                                       np.array([1.0, 0, 0])))
    assert along._head_clearance(along.members[0]) == pytest.approx(0.7)
    tilt = np.array([[math.cos(0.5), 0, math.sin(0.5)], [0, 1, 0],
                     [-math.sin(0.5), 0, math.cos(0.5)]])
    with pytest.raises(ContactError, match="swimmer 0's head c"):
        Suspension([Placement(solver, 0.0, tilt, -tilt @ centre)],
                   Wall(np.array([-1.0, 0, 0]), np.array([1.0, 0, 0])))
    with pytest.raises(ContactError, match=r"swimmer 0's head crosses the wall \(its nearest "
                                           r"point 0.3 behind it\)"):
        Suspension([Placement(solver, 0.0)], Wall(np.array([-0.2, 0, 0]),
                                                   np.array([1.0, 0, 0])))


def test_resistance_says_what_it_cannot_estimate_and_counts_a_spheroid_s_slip(
        capsys):
    """Two modes are too few for an estimate (none is claimed); a spheroid's surface slip is
    in the estimate (its flow is its sources'); RFT is refused with the option named."""
    args = ["resistance", "--R", "1", "--K", "1", "--r", "0", "--c", "0", "--N", "2", "--a",
            "0.02", "--chirality", "same", "--head-radius", "1.5", "--wall-distance", "6"]
    assert main(args + ["--modes", "2"]) == 0
    assert "no error estimate: 2 modes are too few" in capsys.readouterr().out
    free = [a for a in args if a not in ("--wall-distance", "6")]
    assert main(free + ["--head-aspect", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["head_slip"] > 1e-3 and out["error_estimate"] >= out["head_slip"]
    assert main(args + ["--model", "rft"]) == 2
    assert "--wall-distance needs --model sbt" in capsys.readouterr().err


def test_a_sphere_s_wall_resistance_from_its_table_is_the_direct_fit_for_any_wall_and_turn():
    """The table in b/h, turned by the wall's normal and the body axes, against the fit at the
    pose itself (random normals, rotations and heights from 1.5 to 1e5 radii)."""
    sources = head_sources(1.5, 1.0, 2)
    rng = np.random.default_rng(3)
    for h in (1.5, 2.2, 4.0, 30.0, 1e5):
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        turn, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        turn *= np.sign(np.linalg.det(turn))
        centre = rng.normal(size=3)
        direct = wall_resistance(sources, centre, turn, Wall(centre - 1.5 * h * normal, normal))
        table = sphere_wall_resistance(sources, 1.5 * h, normal, turn)
        assert np.abs(table - direct).max() < 1e-5 * np.abs(direct).max()
