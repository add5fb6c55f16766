"""ArcSpline geometry and Material: exact shapes, round trips, and one message per bad input."""

import json
import math

import mpmath as mp
import numpy as np
import pytest

import rodopt
from rodopt import ArcSpline, Material
from rodopt.errors import InputError


def test_full_circle_closes_and_quarter_circle_lands_exactly():
    n = 16
    circle = rodopt.ArcSpline(np.full(n, 2 * np.pi / n), np.ones(n))
    nodes = circle.nodes()
    np.testing.assert_allclose(nodes[-1], nodes[0], atol=1e-14)
    # all nodes on the unit circle centred at (0, 1) (turning left from +x)
    np.testing.assert_allclose(np.hypot(nodes[:, 0], nodes[:, 1] - 1.0), 1.0, rtol=1e-14)
    quarter = rodopt.ArcSpline([np.pi / 2], [1.0])
    np.testing.assert_allclose(quarter.nodes()[-1], [1.0, 1.0], atol=1e-15)
    assert quarter.angles()[-1] == pytest.approx(np.pi / 2, abs=1e-15)


@pytest.mark.parametrize("phi", [0.0, 1e-14, 1e-9, 1e-5, 0.3, 3.0])
def test_chord_matches_mpmath_for_every_turning(phi):
    spline = rodopt.ArcSpline([0.7], [phi / 0.7], theta0=0.25)
    with mp.workdps(40):
        th, l, k = mp.mpf(0.25), mp.mpf(0.7), mp.mpf(phi) / mp.mpf(0.7)
        x = mp.quad(lambda u: mp.cos(th + k * u), [0, l])
        y = mp.quad(lambda u: mp.sin(th + k * u), [0, l])
    got = spline.nodes()[-1]
    assert abs(got[0] - x) < 2e-16 and abs(got[1] - y) < 2e-16


def test_straight_rod_is_exact():
    spline = rodopt.ArcSpline([0.5, 0.25, 0.25], [0.0, 0.0, 0.0], theta0=np.pi / 2, origin=(1.0, 2.0))
    np.testing.assert_allclose(spline.nodes(), [[1, 2], [1, 2.5], [1, 2.75], [1, 3]], atol=1e-15)


def test_sample_is_even_in_arc_length():
    spline = rodopt.ArcSpline([1.0, 0.5, 2.0], [1.3, -2.0, 0.0], theta0=0.1)
    pts = spline.sample(7)
    assert pts.shape == (7, 2)
    s = np.linspace(0, spline.length, 7)
    np.testing.assert_allclose(pts, spline.evaluate(s)[0])
    np.testing.assert_allclose(pts[0], spline.origin)
    np.testing.assert_allclose(pts[-1], spline.nodes()[-1], atol=1e-14)
    # a dense sampling has equal steps (chords of equal sub-arcs are equal on a circle,
    # and close to the arc length everywhere)
    dense = spline.sample(20001)
    steps = np.hypot(*np.diff(dense, axis=0).T)
    np.testing.assert_allclose(steps, spline.length / 20000, rtol=1e-7)


def test_evaluate_hits_nodes_and_angles():
    spline = rodopt.ArcSpline([1.0, 0.5, 2.0], [1.3, -2.0, 1e-10], theta0=-0.4)
    pts, ang = spline.evaluate(spline.arclengths())
    np.testing.assert_allclose(pts, spline.nodes(), atol=1e-14)
    np.testing.assert_allclose(ang, spline.angles(), atol=1e-14)
    with pytest.raises(rodopt.InputError, match=r"s: expected values in \[0, 3\.5\]"):
        spline.evaluate([4.0])


def test_dict_and_json_round_trip_is_exact():
    spline = rodopt.ArcSpline([0.1, 0.2 / 3], [np.pi, -1e-300], theta0=1 / 3, origin=(0.1, -2.0))
    assert rodopt.ArcSpline.from_json(spline.to_json()) == spline
    assert rodopt.ArcSpline.from_dict(json.loads(json.dumps(spline.to_dict()))) == spline
    with pytest.raises(rodopt.InputError, match="missing field 'curvatures'"):
        rodopt.ArcSpline.from_dict({"lengths": [1.0]})
    with pytest.raises(rodopt.InputError, match="invalid JSON"):
        rodopt.ArcSpline.from_json("{lengths")


def test_from_angles_round_trip_and_read_only_fields():
    spline = rodopt.ArcSpline([1.0, 2.0, 0.5], [0.3, -0.1, 2.0], theta0=0.7)
    back = rodopt.ArcSpline.from_angles(spline.lengths, spline.angles(), spline.origin)
    np.testing.assert_allclose(back.curvatures, spline.curvatures, rtol=1e-14)
    with pytest.raises(ValueError):
        spline.lengths[0] = 3.0
    with pytest.raises(ValueError):
        spline.nodes()[0, 0] = 3.0
    assert spline.n_segments == 3 and spline.length == 3.5


# ---------------------------------------------------------------------------
# bad input


def test_sample_rejects_bad_count():
    spline = rodopt.ArcSpline([1.0], [0.0])
    with pytest.raises(rodopt.InputError, match="n: expected an integer >= 2, got 1"):
        spline.sample(1)


@pytest.mark.parametrize("bad, match", [
    (dict(lengths=[1.0, -1.0]), r"lengths: expected positive values, got -1\.0"),
    (dict(lengths=[1.0, 0.0]), r"lengths: expected positive values, got 0\.0"),
    (dict(lengths=[1.0, np.nan]), r"lengths: expected finite values, got nan"),
    (dict(curvatures=[np.inf, 1.0]), r"curvatures: expected finite values, got inf"),
    (dict(curvatures=[1.0, 2.0, 3.0]), r"curvatures: expected shape \(2,\)"),
    (dict(lengths=[]), r"lengths: expected at least 1 entries, got 0"),
    (dict(theta0=np.nan), r"theta0: expected a finite number, got nan"),
    (dict(origin=(0.0, 1.0, 2.0)), r"origin: expected shape \(2,\)"),
    (dict(lengths="abc"), r"lengths: expected an array of real numbers"),
])
def test_bad_spline_input_names_the_field(bad, match):
    args = dict(lengths=[1.0, 2.0], curvatures=[0.0, 1.0], theta0=0.0, origin=(0.0, 0.0))
    args.update(bad)
    with pytest.raises(rodopt.RodoptError, match=match):
        rodopt.ArcSpline(**args)


@pytest.mark.parametrize("make", [
    lambda: ArcSpline([True, True], [0.0, 0.0]),
    lambda: ArcSpline([1.0, 1.0], np.array([False, True])),
    lambda: rodopt.fit_arcs(np.array([[False, False], [True, False], [True, True]]), segments=2),
])
def test_boolean_arrays_are_not_numbers(make):
    with pytest.raises(InputError, match="expected an array of real numbers, got booleans"):
        make()


# ---------------------------------------------------------------------------
# Material


def test_material_from_section_and_weight():
    mat = rodopt.Material.from_section(young=2e9, radius=1e-3, density=1200.0, g=9.8)
    assert mat.EI == pytest.approx(2e9 * math.pi * 1e-12 / 4, rel=1e-15)
    assert mat.rhoS == pytest.approx(1200.0 * math.pi * 1e-6, rel=1e-15)
    assert mat.q == pytest.approx(mat.rhoS * 9.8, rel=1e-15)
    with pytest.raises(rodopt.InputError, match="radius: expected a positive number, got -1.0"):
        rodopt.Material.from_section(young=1.0, radius=-1.0, density=1.0)
    with pytest.raises(Exception):
        mat.EI = 3.0  # frozen


@pytest.mark.parametrize("kwargs, match", [
    (dict(EI=0.0, rhoS=1.0), r"EI: expected a positive number, got 0\.0"),
    (dict(EI=-2.0, rhoS=1.0), r"EI: expected a positive number, got -2\.0"),
    (dict(EI=1.0, rhoS=np.nan), r"rhoS: expected a finite number, got nan"),
    (dict(EI=1.0, rhoS=-1.0), r"rhoS: expected a non-negative number, got -1\.0"),
    (dict(EI="stiff", rhoS=1.0), r"EI: expected a real number, got 'stiff'"),
])
def test_bad_material_names_the_field(kwargs, match):
    with pytest.raises(rodopt.InputError, match=match):
        rodopt.Material(**kwargs)


def test_from_section_overflow_is_an_input_error():
    with pytest.raises(InputError, match="EI: expected a finite number"):
        Material.from_section(1e300, 1e100, 1.0)
