"""Gait validation and the geometry of docs/model.md §2."""

from __future__ import annotations

import math

import numpy as np
import pytest

from superhelix_ros.model import Gait, GaitError, get_species, preset
from superhelix_ros.model.geometry import Superhelix, arc_length
from superhelix_ros.model.kinematics import rotation_z

BASE = dict(R=1.5, K=0.16, r=0.38, c=0.0, N=3, a=0.28, chirality=1)


@pytest.mark.parametrize(
    "change, words",
    [
        ({"R": -1.0}, ["R = -1", "0.001 <= R <= 100"]),
        ({"K": 0.0}, ["K = 0", "0.001 <= K <= 10"]),
        ({"r": float("nan")}, ["r = nan", "finite"]),
        ({"N": 0}, ["N = 0", "0 < N <= 20"]),
        ({"a": 30.0}, ["eps", "0.05"]),
        ({"a": -0.1}, ["a = -0.1", "0 < a <= 1e+06"]),
        # a straight rod to rounding (a singular system), lengths that overflow, a huge integer
        ({"R": 1e-200}, ["R = 1e-200", "0.001 <= R <= 100"]),
        ({"R": 1e300}, ["R = 1e+300", "0.001 <= R <= 100"]),
        ({"c": 1e10}, ["c = 1e+10", "-10 <= c <= 10"]),
        ({"R": 10**400}, ["R = an integer of about 401 digits", "0.001 <= R <= 100"]),
        ({"r": 1.5}, ["r = 1.5", "0 <= r <= 1"]),
        ({"c": float("inf")}, ["c = inf", "finite"]),
        ({"chirality": 0}, ["chirality", "same"]),
        ({"R": "abc"}, ["R = 'abc'", "not a number"]),
    ],
)
def test_bad_gait_raises_typed_error_naming_value_and_range(change, words):
    with pytest.raises(GaitError) as err:
        Gait(**{**BASE, **change})
    for word in words:
        assert word in str(err.value)


def test_gait_is_immutable_and_replace_revalidates():
    g = Gait(**BASE)
    with pytest.raises(AttributeError):
        g.R = 2.0  # type: ignore[misc]
    with pytest.raises(GaitError):
        g.replace(R=-2.0)


def test_culicoides_preset_matches_model_md_reference_geometry():
    g = preset("culicoides_melleus", "same")
    assert g.param_length == pytest.approx(102.31, abs=0.005)
    assert g.length == pytest.approx(117.62, abs=0.005)
    assert g.epsilon == pytest.approx(2.010e-3, rel=5e-4)
    assert g.c0 == pytest.approx(11.419, abs=5e-4)
    assert g.alpha == pytest.approx(0.97239, abs=1e-5)
    # physical scales: k_m = 0.603 / um, time unit 20.7 ms (docs/model.md §6)
    assert g.k_m * 1e-6 == pytest.approx(0.603, abs=5e-4)
    assert 1.0 / (g.k_m * g.c_m) == pytest.approx(20.7e-3, abs=5e-5)


def test_preset_conversion_applies_chirality_factor_and_keeps_alpha():
    sp = get_species("tenebrio_molitor")
    for chi in (1, -1):
        g = preset(sp.name, chi)
        alpha_s = 1 / math.sqrt(1 + (sp.R_s * sp.K_s) ** 2)
        f = 1 - chi * alpha_s * sp.K_s
        assert g.K == pytest.approx(sp.K_s / f)
        assert g.R == pytest.approx(sp.R_s * f)
        assert g.a == pytest.approx(sp.a_s * f)
        assert (g.r, g.N, g.c) == (sp.r, sp.N, sp.c)
        assert g.alpha == pytest.approx(alpha_s)


def test_preset_overrides_are_used_as_given():
    g = preset("culicoides_melleus", "opposite", R=2.0, K=0.2)
    assert (g.R, g.K) == (2.0, 0.2)
    assert g.a == pytest.approx(0.28 * (1 + 0.97239 * 0.16), rel=1e-4)


def test_species_without_wave_speed_have_no_time_scale():
    for name in ("lygaeus", "megaselia_scalaris"):
        assert preset(name, 1).c_m is None
    assert preset("lygaeus", 1).k_m is None


def test_centreline_derivatives_match_finite_differences():
    shape = Superhelix(2.0, 0.3, 0.3, 0.4, 2, 0.2, -1)
    sp = np.linspace(0.0, shape.param_length, 57)
    t, h = 0.7, 1e-6
    X, dX, Xt = shape.evaluate(sp, t)
    fd_s = (shape.evaluate(sp + h, t)[0] - shape.evaluate(sp - h, t)[0]) / (2 * h)
    fd_t = (shape.evaluate(sp, t + h)[0] - shape.evaluate(sp, t - h)[0]) / (2 * h)
    assert np.allclose(dX, fd_s, atol=1e-8)
    assert np.allclose(Xt, fd_t, atol=1e-8)


def test_major_helix_has_unit_speed_and_spans_n_wavelengths():
    shape = Superhelix(2.0, 0.3, 0.0, 0.0, 2, 0.2, 1)
    X, dX, _ = shape.evaluate(np.linspace(0, shape.param_length, 11), 0.0)
    assert np.allclose(np.linalg.norm(dX, axis=1), 1.0)
    assert X[-1, 2] - X[0, 2] == pytest.approx(2 * 2 * np.pi / 0.3)
    assert arc_length(shape) == pytest.approx(shape.param_length, rel=1e-13)


def test_travelling_major_wave_is_the_c0_shape_rotated_about_z():
    g = Superhelix(1.3, 0.19, 0.38, 0.4, 3, 0.24, 1)
    g0 = Superhelix(1.3, 0.19, 0.38, 0.0, 3, 0.24, 1)
    sp = np.linspace(0, g.param_length, 101)
    t = 2.3
    rot = rotation_z(-g.K * g.c * t)
    assert np.allclose(g.evaluate(sp, t)[0], g0.evaluate(sp, t)[0] @ rot.T, atol=1e-12)


def test_length_changes_in_time_unless_whole_minor_waves():
    g = preset("culicoides_melleus", 1).superhelix
    lengths = [arc_length(g, t) for t in np.linspace(0, 2 * np.pi, 7)]
    assert np.ptp(lengths) > 1e-3  # extensible kinematics (docs/model.md §2)


def test_the_radius_is_bounded_by_the_slenderness_not_by_a_fixed_cap():
    # Tenebrio's long body: eps = 0.02 needs a = 13.9, refused once by a cap of 10
    gait = preset("tenebrio_molitor", "opposite")
    thick = gait.replace(a=0.02 * gait.length)
    assert thick.epsilon == pytest.approx(0.02)
    with pytest.raises(GaitError, match="eps = a/L"):
        gait.replace(a=0.06 * gait.length)
