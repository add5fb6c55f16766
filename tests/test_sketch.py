"""Sketch loaders (CSV, SVG) and polyline analysis (noise, tangents, unwrapping, corners)."""

import math

import numpy as np
import pytest

import rodopt
from rodopt.errors import InputError
from rodopt.fit.sketch import Sketch, clean_polyline, estimate_noise, is_noisy
from rodopt.io.loaders import load_csv, load_svg, load_svg_path


def bezier(p, t):
    """Cubic Bezier by the Bernstein form (independent of svgpathtools)."""
    t = np.asarray(t)[:, None]
    p = np.asarray(p, float)
    return ((1 - t) ** 3 * p[0] + 3 * (1 - t) ** 2 * t * p[1] + 3 * (1 - t) * t ** 2 * p[2]
            + t ** 3 * p[3])


# ---------------------------------------------------------------------------
# CSV


def test_csv_with_header_comments_and_separators(tmp_path):
    f = tmp_path / "s.csv"
    f.write_text("x, y\n# a comment\n0, 0\n1;2\n3\t4   # trailing\n\n5 6\n")
    np.testing.assert_array_equal(load_csv(f), [[0, 0], [1, 2], [3, 4], [5, 6]])
    np.testing.assert_array_equal(load_csv(f, flip_y=True, scale=0.5),
                                  [[0, 0], [0.5, -1], [1.5, -2], [2.5, -3]])


def test_csv_tangent_columns(tmp_path):
    f = tmp_path / "t.csv"
    f.write_text("x,y,tx,ty\n0,0,1,0\n1,1,0,1\n")
    pts, tan = load_csv(f, with_tangents=True, flip_y=True)
    np.testing.assert_array_equal(pts, [[0, 0], [1, -1]])
    np.testing.assert_array_equal(tan, [[1, 0], [0, -1]])
    two = tmp_path / "two.csv"
    two.write_text("0,0\n1,1\n")
    assert load_csv(two, with_tangents=True)[1] is None


def test_quickdraw_stroke_through_csv_fits(tmp_path, quickdraw_strokes):
    stroke = quickdraw_strokes["apple-stem"]
    f = tmp_path / "stem.csv"
    f.write_text("x,y\n" + "\n".join(f"{x:g},{y:g}" for x, y in stroke))
    pts = load_csv(f, flip_y=True)
    np.testing.assert_array_equal(pts, stroke * [1, -1])
    fit = rodopt.fit_arcs(pts, segments=16)
    assert fit.max_error < 3.0  # pixels, on a 174 px stroke


@pytest.mark.parametrize("text, match", [
    ("0,0\n1,a\n", r"s.csv: line 2: expected numbers, got '1,a'"),
    ("0,0\n1,2,3\n", "line 2: expected 2 columns"),
    ("0,0,1,0\n1,2\n", "line 2: expected 2 columns"),
    ("0,0\n1,inf\n", "line 2: expected finite numbers"),
    ("# nothing\n", "s.csv: expected rows x, y, got no data"),
])
def test_csv_errors_name_file_and_line(tmp_path, text, match):
    f = tmp_path / "s.csv"
    f.write_text(text)
    with pytest.raises(InputError, match=match):
        load_csv(f)


def test_csv_missing_file(tmp_path):
    with pytest.raises(InputError, match="path: cannot read"):
        load_csv(tmp_path / "missing.csv")


# ---------------------------------------------------------------------------
# SVG


def test_svg_lines_keep_their_vertices_and_flip_y():
    pts = load_svg_path("M 0 0 L 10 0 L 10 10", scale=0.5)
    np.testing.assert_allclose(pts, [[0, 0], [5, 0], [5, -5]], atol=1e-12)
    down = load_svg_path("M 0 0 L 10 0 L 10 10", flip_y=False)
    np.testing.assert_allclose(down[-1], [10, 10])


def test_svg_even_samples_in_arc_length():
    pts = load_svg_path("M 0 0 L 10 0 L 10 10", samples=5, flip_y=False)
    np.testing.assert_allclose(pts, [[0, 0], [5, 0], [10, 0], [10, 5], [10, 10]], atol=1e-9)


def test_svg_cubic_samples_lie_on_the_curve_evenly():
    ctrl = [(155, 290), (95, 285), (60, 230), (75, 165)]
    pts = load_svg_path("M 155 290 C 95 285, 60 230, 75 165", samples=30, flip_y=False)
    dense = bezier(ctrl, np.linspace(0, 1, 200001))
    arc = np.concatenate(([0], np.cumsum(np.hypot(*np.diff(dense, axis=0).T))))
    near = np.argmin(np.sum((pts[:, None, :] - dense[None, ::10, :]) ** 2, axis=2), axis=1) * 10
    assert np.max(np.hypot(*(pts - dense[near]).T)) < 0.02   # on the curve (dense grid step)
    np.testing.assert_allclose(np.diff(arc[near]), arc[-1] / 29, rtol=2e-3)
    np.testing.assert_allclose(pts[[0, -1]], [ctrl[0], ctrl[-1]], atol=1e-9)


@pytest.mark.parametrize("d, match", [
    ("M 0 0 L 1 0 M 5 5 L 6 5", "one continuous stroke"),
    ("M 0 0 Q", "cannot parse SVG path data"),
    ("", "expected SVG path data"),
])
def test_svg_path_errors(d, match):
    with pytest.raises(InputError, match=match):
        load_svg_path(d)


SVG = """<?xml version="1.0"?>
<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 200 100">
  <g transform="translate(100, 0)">
    <path id="stroke" d="M 0 10 L 20 10 L 20 30" fill="none"/>
  </g>
  <path id="other" d="M 0 0 C 10 0, 20 10, 20 20" fill="none"/>
</svg>
"""


def test_svg_file_by_id_with_transform(tmp_path):
    f = tmp_path / "drawing.svg"
    f.write_text(SVG)
    pts = load_svg(f, "stroke")
    np.testing.assert_allclose(pts, [[100, -10], [120, -10], [120, -30]], atol=1e-9)
    assert load_svg(f, "other", samples=7).shape == (7, 2)
    with pytest.raises(InputError, match=r"ids: .*'stroke'.*got 'tail'"):
        load_svg(f, "tail")
    with pytest.raises(InputError, match="holds 2 paths; name one by id"):
        load_svg(f)
    with pytest.raises(InputError, match="not found"):
        load_svg(tmp_path / "none.svg", "stroke")


# ---------------------------------------------------------------------------
# polyline analysis


def test_clean_polyline_arc_length():
    pts, s = clean_polyline([[0, 0], [3, 4], [3, 5]])
    np.testing.assert_array_equal(s, [0, 5, 6])
    with pytest.raises(InputError, match="repeated point"):
        clean_polyline([[0, 0], [1, 1], [1, 1]])


def test_dense_circle_tangents_are_exact_to_rounding():
    t = np.linspace(0.0, 1.8 * math.pi, 4000)
    sk = Sketch(np.c_[np.cos(t), np.sin(t)])
    assert sk.dense and not sk.denoised and sk.corners == []
    s, gates, angles = sk.gates(40)
    exact = np.arctan2(gates[:, 1], gates[:, 0]) + math.pi / 2
    exact = np.unwrap(exact)
    assert np.max(np.abs(angles - exact)) < 1e-6
    np.testing.assert_allclose(np.hypot(*gates.T), 1.0, atol=1e-9)
    np.testing.assert_allclose(s, np.linspace(0, sk.length, 41))


def test_coarse_polygon_tangents_average_the_neighbouring_sides():
    # a regular 13-gon: by symmetry the tangent at each vertex is the circle's
    t = np.linspace(0.0, 2 * math.pi, 14)[:-1] + 0.1
    sk = Sketch(np.c_[np.cos(t), np.sin(t)])
    assert not sk.dense and sk.corners == []
    pts, angles = sk.local_fit(sk.s[2:-2])
    exact = np.unwrap(t[2:-2] + math.pi / 2)
    np.testing.assert_allclose(angles, exact, atol=1e-9)


def test_spiral_winding_is_unwrapped():
    phi = np.linspace(0.0, 6 * math.pi, 3000)
    r = 0.2 + 0.1 * phi
    sk = Sketch(np.c_[r * np.cos(phi), r * np.sin(phi)])
    _, _, angles = sk.gates(30)
    assert np.all(np.diff(angles) > 0)
    assert angles[-1] - angles[0] > 5.5 * math.pi


def test_corner_of_a_v_is_found_once_and_split():
    leg = np.linspace(0.0, 1.0, 40)[:, None]
    a = leg * [1.0, 0.0]
    b = [1.0, 0.0] + leg[1:] * [math.cos(2.5), math.sin(2.5)]   # turns by 2.5 rad
    sk = Sketch(np.vstack((a, b)))
    assert len(sk.corners) == 1
    corner = sk.corners[0]
    assert corner["index"] == 39 and corner["angle"] == pytest.approx(2.5, abs=1e-9)
    s, gates, angles = sk.gates(7)
    k = int(np.flatnonzero(np.isclose(s, corner["s"]))[0])
    np.testing.assert_allclose(gates[k], gates[k + 1])
    np.testing.assert_allclose(gates[k], [1.0, 0.0])
    assert angles[k] == pytest.approx(0.0, abs=1e-9)          # incoming side only
    assert angles[k + 1] == pytest.approx(2.5, abs=1e-9)      # outgoing side only
    fit = rodopt.fit_arcs(np.vstack((a, b)), segments=7)
    assert fit.max_error < 1e-3   # two straight legs and one tiny turning arc
    with pytest.raises(InputError, match="needs at least 3 segments, got 2"):
        sk.gates(2)


def test_corner_angle_validation():
    pts = [[0, 0], [1, 0], [2, 0]]
    with pytest.raises(InputError, match="corner_angle: expected a value in"):
        Sketch(pts, corner_angle=4.0)
    with pytest.raises(InputError, match="corner_angle: expected a positive number"):
        Sketch(pts, corner_angle=0.0)


def test_noise_estimate_and_white_noise_test(quickdraw_strokes):
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 2 * math.pi, 3000)
    circle = np.c_[np.cos(t), np.sin(t)]
    _, s = clean_polyline(circle)
    assert estimate_noise(circle, s) < 1e-9
    for sigma in (1e-3, 1e-2):
        noisy = circle + sigma * rng.normal(size=circle.shape)
        pts, s = clean_polyline(noisy)
        est = estimate_noise(pts, s)
        assert 0.7 * sigma < est < 1.3 * sigma
        assert is_noisy(pts, s, est, float(np.median(np.diff(s))))
    for name, stroke in quickdraw_strokes.items():   # coarse drawn strokes are not "noisy"
        pts, s = clean_polyline(stroke)
        est = estimate_noise(pts, s)
        assert not is_noisy(pts, s, est, float(np.median(np.diff(s)))), name


def test_noisy_input_is_smoothed_but_errors_use_the_raw_points():
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, math.pi, 1500)
    raw = np.c_[np.cos(t), np.sin(t)] + 0.01 * rng.normal(size=(t.size, 2))
    sk = Sketch(raw)
    assert sk.denoised and sk.window > 10 * 0.01
    np.testing.assert_array_equal(sk.raw_points, raw)
    assert clean_polyline(raw)[1][-1] > 8 * math.pi               # the raw length is inflated
    assert sk.length == pytest.approx(math.pi, rel=0.02)           # the smoothed one is not
    fit = rodopt.fit_arcs(raw, segments=16)
    assert 0.02 < fit.max_error < 0.06   # against the raw noisy points: about 3 sigma


@pytest.mark.parametrize("samples", [9, 41, 65])
def test_weighted_quadratics_are_the_least_squares_fits(samples):
    """The smoothing's 3 x 3 Cholesky written out equals LAPACK's least squares, row by row,
    including one-sided windows (tau in [0, 1]) and windows of zero weight at some samples."""
    from rodopt.fit.quadratic import weighted_quadratic

    rng = np.random.default_rng(samples)
    g = 300
    weight = rng.random((g, samples)) + 1e-3
    weight[:50, : samples // 3] = 0.0
    tau = np.sort(rng.uniform(-1.0, 1.0, (g, samples)), axis=1)
    tau[100:150] = np.abs(tau[100:150])
    dx, dy = rng.normal(size=(2, g, samples)) * 1e3
    value, slope = weighted_quadratic(weight, tau, dx, dy)
    for row in range(g):
        root = np.sqrt(weight[row])[:, None]
        basis = np.vander(tau[row], 3, increasing=True) * root
        # with the relative 1e-12 ridge, as rows of sqrt(ridge) I
        ridge = 1e-12 * np.sum(basis * basis)
        basis = np.vstack((basis, math.sqrt(ridge) * np.eye(3)))
        rhs = np.vstack((np.c_[dx[row], dy[row]] * root, np.zeros((3, 2))))
        coef = np.linalg.lstsq(basis, rhs, rcond=None)[0]
        np.testing.assert_allclose(value[row], coef[0], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(slope[row], coef[1], rtol=1e-9, atol=1e-9)
