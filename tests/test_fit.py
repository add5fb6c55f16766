"""Floating-tangents arc fitting: exact recovery, convergence, formulations, bounds, bad input.

References are independent of rodopt: dense least squares (numpy.linalg.lstsq),
bounded least squares (scipy.optimize.lsq_linear, BVLS, and the scipy length fit of
``rodopt.bench.problems``), and analytic curves
(ellipse, clothoid through scipy's Fresnel integrals, Archimedean spiral)
whose distance to the fitted spline is measured by Newton projection onto the
curve and, the other way, against a dense sampling of the spline.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import lsq_linear
from scipy.spatial import cKDTree
from scipy.special import fresnel

import rodopt
from rodopt import paper
from rodopt.bench.problems import fit_lengths_scipy
from rodopt.errors import InfeasibleError, InputError, RodoptError
from rodopt.fit.arcs import FitOptions, arc_directions, fit_arcs
from rodopt.fit.nlp import _linear_solver


# ---------------------------------------------------------------------------
# independent references


class Curve:
    """A parametric curve ``c(t)``, ``t in [t0, t1]``, with its first two derivatives."""

    def __init__(self, f, d1, d2, t0, t1):
        self.f, self.d1, self.d2, self.t0, self.t1 = f, d1, d2, t0, t1
        self.length = quad(lambda t: float(np.hypot(*d1(np.array([t]))[0])), t0, t1,
                           epsabs=1e-13, epsrel=1e-13, limit=200)[0]

    def polyline(self, k):
        """``k`` points evenly spaced in arc length."""
        t = np.linspace(self.t0, self.t1, 20 * k)
        speed = np.hypot(*self.d1(t).T)
        s = np.concatenate(([0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))))
        return self.f(np.interp(np.linspace(0.0, s[-1], k), s, t))

    def distance_from(self, q):
        """Distance from points ``q`` to the curve (Newton from the nearest dense sample)."""
        t = np.linspace(self.t0, self.t1, 20001)
        tt = t[cKDTree(self.f(t)).query(q)[1]]
        for _ in range(30):
            r = self.f(tt) - q
            d1, d2 = self.d1(tt), self.d2(tt)
            g = np.sum(r * d1, 1)
            h = np.sum(d1 * d1, 1) + np.sum(r * d2, 1)
            tt = np.clip(tt - g / h, self.t0, self.t1)
        return np.hypot(*(self.f(tt) - q).T)

    def hausdorff(self, spline, n=20000):
        """Two-sided distance between the curve and a spline."""
        pts = spline.sample(n)
        to_curve = self.distance_from(pts).max()
        c = self.f(np.linspace(self.t0, self.t1, 4001))
        j = cKDTree(pts).query(c)[1]
        best = np.full(len(c), np.inf)
        for k in (j - 1, j):  # segments of the dense spline sampling around the nearest sample
            k = np.clip(k, 0, len(pts) - 2)
            a, b = pts[k], pts[k + 1]
            u = np.clip(np.sum((c - a) * (b - a), 1) / np.sum((b - a) ** 2, 1), 0.0, 1.0)
            best = np.minimum(best, np.hypot(*(a + u[:, None] * (b - a) - c).T))
        return max(to_curve, best.max())


def ellipse(a, b, turn):
    return Curve(lambda t: np.c_[a * np.cos(t), b * np.sin(t)],
                 lambda t: np.c_[-a * np.sin(t), b * np.cos(t)],
                 lambda t: np.c_[-a * np.cos(t), -b * np.sin(t)], 0.0, turn)


def clothoid(total):
    """Euler spiral with curvature k = s, s in [0, total]."""
    c = math.sqrt(math.pi)

    def f(t):
        sf, cf = fresnel(t / c)
        return np.c_[c * cf, c * sf]

    return Curve(f, lambda t: np.c_[np.cos(t * t / 2), np.sin(t * t / 2)],
                 lambda t: np.c_[-t * np.sin(t * t / 2), t * np.cos(t * t / 2)], 0.0, total)


def spiral(r0, k, turn):
    """Archimedean spiral r = r0 + k phi, phi in [0, turn]."""
    def f(p):
        r = r0 + k * p
        return np.c_[r * np.cos(p), r * np.sin(p)]

    def d1(p):
        r = r0 + k * p
        return np.c_[k * np.cos(p) - r * np.sin(p), k * np.sin(p) + r * np.cos(p)]

    def d2(p):
        r = r0 + k * p
        return np.c_[-2 * k * np.sin(p) - r * np.cos(p), 2 * k * np.cos(p) - r * np.sin(p)]

    return Curve(f, d1, d2, 0.0, turn)


def dense_design(angles):
    """The fit's least-squares matrix, row blocks (x_i, y_i), columns (x0, y0, l_0..l_{N-1})."""
    c = arc_directions(angles)
    n = c.shape[0]
    a = np.zeros((2 * (n + 1), n + 2))
    a[0::2, 0] = a[1::2, 1] = 1.0
    below = np.tril(np.ones((n + 1, n)), -1)
    a[0::2, 2:] = below * c[:, 0]
    a[1::2, 2:] = below * c[:, 1]
    return a


def random_spline(n, seed, straight=(), max_turn=1.2):
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.2, 1.5, n)
    turning = rng.uniform(-max_turn, max_turn, n)
    turning[list(straight)] = 0.0
    return rodopt.ArcSpline(lengths, turning / lengths, theta0=0.3, origin=(1.0, -2.0))


def y_up(stroke):
    """A Quick, Draw! stroke (pixels, y down) with y up."""
    return stroke * [1, -1]


# ---------------------------------------------------------------------------
# exact recovery and agreement of the formulations


@pytest.mark.parametrize("method", ["auto", "closed-form", "nlp"])
@pytest.mark.parametrize("as_angles", [False, True])
def test_exact_recovery_with_a_straight_arc(method, as_angles):
    # 14 arcs, one exactly straight, turning 8.4 rad in total (more than a full turn)
    spline = random_spline(14, seed=3, straight=[5])
    spline = spline.with_curvatures(np.abs(spline.curvatures))
    theta = spline.angles()
    assert theta[-1] - theta[0] > 2 * math.pi
    tangents = theta if as_angles else np.c_[np.cos(theta), np.sin(theta)] * 3.0
    fit = fit_arcs(spline.nodes(), tangents, method=method)
    got = fit.spline
    np.testing.assert_allclose(got.lengths, spline.lengths, rtol=1e-8)
    np.testing.assert_allclose(got.curvatures, spline.curvatures, rtol=0, atol=1e-6)
    assert got.curvatures[5] == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(got.origin, spline.origin, atol=1e-8)
    assert got.theta0 == pytest.approx(spline.theta0, abs=1e-15)
    assert fit.rms_error < 1e-8
    assert fit.stats["segments"] == 14


def test_exact_recovery_closed_form_is_at_rounding_level():
    spline = random_spline(40, seed=8, straight=[0, 17, 39], max_turn=2.5)
    fit = fit_arcs(spline.nodes(), spline.angles(), method="closed-form")
    assert np.max(np.abs(fit.spline.lengths / spline.lengths - 1)) < 1e-12
    assert np.max(np.abs(fit.spline.curvatures - spline.curvatures)) < 1e-11


def test_closed_form_equals_dense_least_squares_on_noisy_gates():
    spline = random_spline(60, seed=1, max_turn=0.8)
    rng = np.random.default_rng(2)
    gates = spline.nodes() + 0.03 * rng.normal(size=(61, 2))
    theta = spline.angles() + 0.02 * rng.normal(size=61)
    fit = fit_arcs(gates, theta, method="closed-form")
    z = np.linalg.lstsq(dense_design(theta), gates.ravel(), rcond=None)[0]
    np.testing.assert_allclose(fit.spline.origin, z[:2], rtol=0, atol=1e-11)
    np.testing.assert_allclose(fit.spline.lengths, z[2:], rtol=1e-10)
    residual = dense_design(theta) @ z - gates.ravel()
    assert fit.rms_error == pytest.approx(np.sqrt(np.sum(residual ** 2) / 61), rel=1e-10)


def test_all_formulations_agree_where_they_overlap():
    spline = random_spline(30, seed=4, max_turn=0.9)  # no straight arc: the paper's alpha is regular
    rng = np.random.default_rng(5)
    gates = spline.nodes() + 0.01 * rng.normal(size=(31, 2))
    theta = spline.angles()
    fits = {m: fit_arcs(gates, theta, method=m) for m in ("closed-form", "paper", "nlp")}
    ref = fits["closed-form"].spline
    for method, fit in fits.items():
        assert fit.stats["method"] == method
        np.testing.assert_allclose(fit.spline.lengths, ref.lengths, rtol=1e-8, err_msg=method)
        np.testing.assert_allclose(fit.spline.curvatures, ref.curvatures, rtol=1e-7, err_msg=method)
        np.testing.assert_allclose(fit.spline.origin, ref.origin, atol=1e-8, err_msg=method)
    assert fits["nlp"].stats["solver"] == "ipopt" and fits["nlp"].stats["success"]


def test_scipy_fit_matches_closed_form():
    from rodopt.bench import reference as ground_truth

    points, tangents = ground_truth.ellipse_gates(25)
    angles = np.unwrap(np.arctan2(tangents[:, 1], tangents[:, 0]))
    origin, lengths, stats = fit_lengths_scipy(points, angles, np.full(25, 1e-8))
    ref = rodopt.fit_arcs(points, tangents, method="closed-form").spline
    np.testing.assert_allclose(lengths, ref.lengths, rtol=1e-9)
    np.testing.assert_allclose(origin, ref.origin, atol=1e-10)


def test_paper_normal_equations_literal_matrix():
    # the corrected matrix is exactly J^T J of the dense design in (p0, alpha)
    rng = np.random.default_rng(6)
    theta = np.cumsum(rng.uniform(0.2, 0.6, 9))
    gates = rng.normal(size=(9, 2))
    t = np.c_[np.cos(theta), np.sin(theta)]
    origin, alpha = paper.fit_normal_equations(gates, t)
    lengths = alpha * np.diff(theta)
    z = np.linalg.lstsq(dense_design(theta), gates.ravel(), rcond=None)[0]
    np.testing.assert_allclose(origin, z[:2], atol=1e-10)
    np.testing.assert_allclose(lengths, z[2:], rtol=1e-9)
    # alpha is the signed radius: the arc's centre is at p_k - alpha_k tbar_k
    radius = lengths / np.diff(theta)
    np.testing.assert_allclose(alpha, radius, rtol=1e-12)


def test_paper_formulation_is_singular_for_a_straight_arc():
    spline = random_spline(6, seed=2, straight=[2])
    th = spline.angles()
    with pytest.raises(InputError, match="singular for a straight arc.*gates 2 and 3"):
        fit_arcs(spline.nodes(), np.c_[np.cos(th), np.sin(th)], method="paper")


# ---------------------------------------------------------------------------
# raw sketches: convergence on analytic curves with estimated tangents


CURVES = {
    "ellipse 3:2": ellipse(1.5, 1.0, 1.5 * math.pi),
    "ellipse 2:1": ellipse(2.0, 1.0, 1.5 * math.pi),
    "clothoid": clothoid(2.5),
    "spiral, two turns": spiral(0.3, 0.15, 4 * math.pi),
}


@pytest.fixture(scope="module")
def convergence():
    out = {}
    for name, curve in CURVES.items():
        pts = curve.polyline(4000)
        errors = {n: curve.hausdorff(fit_arcs(pts, segments=n).spline) / curve.length
                  for n in (16, 32, 64, 128)}
        refined = curve.hausdorff(fit_arcs(pts, segments=64, method="refine").spline) / curve.length
        out[name] = errors, refined
    return out


@pytest.mark.parametrize("name", list(CURVES))
def test_linear_fit_converges_at_second_order(convergence, name):
    errors, _ = convergence[name]
    n = np.array(sorted(errors))
    order = -np.polyfit(np.log(n), np.log([errors[k] for k in n]), 1)[0]
    assert order >= 1.8, (name, order, errors)


@pytest.mark.parametrize("name", ["ellipse 3:2", "clothoid"])
def test_linear_fit_at_64_arcs_within_1e_4_of_length(convergence, name):
    errors, _ = convergence[name]
    assert errors[64] <= 1e-4, errors


@pytest.mark.parametrize("name", list(CURVES))
def test_refinement_at_64_arcs_within_1e_4_and_beats_the_paper_fit(convergence, name):
    errors, refined = convergence[name]
    assert refined <= 1e-4
    assert refined < errors[64] / 2


def test_measured_max_error_matches_the_independent_distance():
    curve = CURVES["clothoid"]
    pts = curve.polyline(4000)
    fit = fit_arcs(pts, segments=32)
    assert fit.max_error == pytest.approx(curve.hausdorff(fit.spline), rel=0.02)


def test_circle_from_a_dense_polyline_is_nearly_exact():
    curve = ellipse(1.0, 1.0, 1.8 * math.pi)
    fit = fit_arcs(curve.polyline(4000), segments=24)
    # tangents estimated from the polyline; the spline is a circle to ~1e-7
    assert curve.hausdorff(fit.spline) < 1e-6
    np.testing.assert_allclose(fit.spline.curvatures, 1.0, atol=1e-5)


def test_spiral_turning_more_than_two_pi_keeps_its_winding():
    curve = spiral(0.3, 0.15, 4 * math.pi)
    pts = curve.polyline(4000)
    fit = fit_arcs(pts, segments=12)  # about 1 rad per arc, well below pi
    turn = fit.spline.angles()[-1] - fit.spline.angles()[0]
    d = curve.d1(np.array([0.0, 4 * math.pi]))
    exact = 4 * math.pi + np.arctan2(d[1, 1], d[1, 0]) - np.arctan2(d[0, 1], d[0, 0])
    exact -= 2 * math.pi * round((exact - 4 * math.pi) / (2 * math.pi))
    assert turn == pytest.approx(exact, abs=0.02)
    assert np.all(fit.spline.curvatures > 0)


def test_noisy_dense_sketch_is_smoothed():
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 1.5 * math.pi, 2000)
    truth = ellipse(1.0, 1.0, 1.5 * math.pi)
    noisy = truth.f(t) + 0.005 * rng.normal(size=(t.size, 2))
    fit = fit_arcs(noisy, segments=32)
    assert fit.stats["corners"] == []
    assert truth.hausdorff(fit.spline) < 0.01  # two noise deviations
    # turning per arc 0.15 rad, tangent noise ~0.015 rad: curvature to ~15% per arc
    k = fit.spline.curvatures
    assert abs(np.average(k, weights=fit.spline.lengths) - 1.0) < 0.03  # end tangents: one-sided
    assert np.median(np.abs(k - 1.0)) < 0.1


def test_fit_is_translation_invariant():
    s = np.linspace(0, 1, 50)
    pts = np.column_stack((s, 0.3 * np.sin(2 * s)))
    ref = rodopt.fit_arcs(pts, segments=5)
    for offset in (1e6, 1e9):
        moved = rodopt.fit_arcs(pts + offset, segments=5)
        # rounding of the coordinates themselves is ~ offset * 1e-16
        assert moved.max_error == pytest.approx(ref.max_error, abs=1e-6 + offset * 1e-14)
        np.testing.assert_allclose(moved.spline.curvatures, ref.spline.curvatures,
                                   atol=1e-4 + offset * 1e-13)


# ---------------------------------------------------------------------------
# tolerance search


def test_tolerance_gives_the_smallest_n_found():
    curve = CURVES["ellipse 3:2"]
    pts = curve.polyline(2000)
    tol = 2e-3
    fit = fit_arcs(pts, tolerance=tol)
    n = fit.spline.n_segments
    assert fit.max_error <= tol
    history = dict(fit.stats["tolerance_search"])
    assert history[n] == fit.max_error
    assert history[n - 1] > tol  # the bisection ended on a failing neighbour
    assert curve.hausdorff(fit.spline) <= tol * 1.02


def test_unreachable_tolerance_raises():
    pts = CURVES["clothoid"].polyline(500)
    with pytest.raises(InfeasibleError, match="not reached with up to max_segments=8"):
        fit_arcs(pts, tolerance=1e-9, options=FitOptions(max_segments=8))


# ---------------------------------------------------------------------------
# bounds


def test_curvature_and_length_bounds_are_honoured_and_match_bvls():
    curve = CURVES["ellipse 2:1"]  # curvature from 0.25 to 2
    pts = curve.polyline(3000)
    free = fit_arcs(pts, segments=32)
    kmax, lmin = 1.2, 0.12
    fit = fit_arcs(pts, segments=32, max_curvature=kmax, min_length=lmin)
    assert fit.stats["method"] == "nlp" and fit.stats["success"]
    assert fit.stats["active_bounds"] > 0
    assert np.max(np.abs(fit.spline.curvatures)) <= kmax * (1 + 1e-12)
    assert np.min(fit.spline.lengths) >= lmin * (1 - 1e-12)
    assert fit.max_error > free.max_error  # the price of the bound, reported
    # independent bounded least squares on the same gates and tangents
    gates, theta = fit.stats["gates"], fit.stats["angles"]
    lb = np.concatenate(([-np.inf, -np.inf], fit.stats["lower_bounds"]))
    ref = lsq_linear(dense_design(theta), gates.ravel(), bounds=(lb, np.inf), method="bvls",
                     tol=1e-14)
    np.testing.assert_allclose(fit.spline.lengths, ref.x[2:], rtol=1e-7)
    np.testing.assert_allclose(fit.spline.origin, ref.x[:2], atol=1e-7)


def test_auto_uses_the_closed_form_when_no_bound_is_active():
    pts = CURVES["ellipse 3:2"].polyline(2000)
    loose = fit_arcs(pts, segments=16, max_curvature=100.0, min_length=1e-3)
    free = fit_arcs(pts, segments=16)
    assert loose.stats["method"] == "closed-form"
    np.testing.assert_array_equal(loose.spline.lengths, free.spline.lengths)


def test_auto_switches_to_the_nlp_for_reversed_arcs():
    spline = random_spline(10, seed=7, max_turn=0.5)
    theta = spline.angles().copy()
    gates = spline.nodes().copy()
    gates[[5, 6]] = gates[[6, 5]]   # gates 5 and 6 swapped: arc 5 would run backwards
    nlp = fit_arcs(gates, theta, method="nlp")
    with pytest.raises(InfeasibleError, match="non-positive length"):
        fit_arcs(gates, theta, method="closed-form")
    auto = fit_arcs(gates, theta)
    assert auto.stats["method"] == "nlp"
    assert any("violates the length bounds" in w for w in auto.stats["warnings"])
    assert np.all(auto.spline.lengths > 0)
    np.testing.assert_allclose(auto.spline.lengths, nlp.spline.lengths, rtol=1e-9)


def test_bounds_no_spline_along_the_sketch_can_meet():
    pts = ellipse(1.0, 1.0, 1.5 * math.pi).polyline(500)
    with pytest.raises(InfeasibleError, match=r"max_curvature: .* needs arcs of total length >= 5\.23.* use max_curvature >= (0\.99|1\.0)"):
        fit_arcs(pts, segments=16, max_curvature=0.9)
    with pytest.raises(InfeasibleError, match="min_length: 16 arcs"):
        fit_arcs(pts, segments=16, min_length=0.5)
    fit = fit_arcs(pts, segments=16, max_curvature=1.01)  # just feasible: rounded, reported
    assert np.max(np.abs(fit.spline.curvatures)) <= 1.01 * (1 + 1e-12)


def test_refinement_honours_the_curvature_bound():
    pts = CURVES["ellipse 2:1"].polyline(2000)
    fit = fit_arcs(pts, segments=24, max_curvature=1.5, method="refine")
    assert fit.stats["method"] == "refine" and fit.stats["success"]
    assert np.max(np.abs(fit.spline.curvatures)) <= 1.5 * (1 + 1e-9)


def test_nlp_solver_is_built_once_per_shape():
    spline = random_spline(23, seed=9)
    th = spline.angles()
    before = _linear_solver.cache_info()
    fit_arcs(spline.nodes(), th, method="nlp")
    fit_arcs(spline.nodes() + 0.01, th, method="nlp")
    after = _linear_solver.cache_info()
    assert after.hits - before.hits >= 1
    assert after.misses - before.misses <= 1


# ---------------------------------------------------------------------------
# real strokes (Quick, Draw!)


@pytest.mark.parametrize("name", ["apple-body", "apple-stem", "tornado"])
def test_quickdraw_strokes_fit(quickdraw_strokes, name):
    pts = y_up(quickdraw_strokes[name])
    fit = fit_arcs(pts, segments=64)
    assert fit.spline.n_segments == 64
    assert np.all(fit.spline.lengths > 0)
    assert fit.max_error < 0.03 * fit.stats["sketch_length"]
    if name == "tornado":  # the zig-zag's cusps are found, reported, and split
        assert len(fit.stats["corners"]) >= 8
        assert all(abs(c["angle"]) > math.radians(100) for c in fit.stats["corners"])
        assert any("corner" in w for w in fit.stats["warnings"])
        rounded = fit_arcs(pts, segments=64, options=FitOptions(corners="round"))
        assert rounded.max_error > fit.max_error
    else:
        assert fit.stats["corners"] == []


def test_quickdraw_refinement_beats_the_paper_fit(quickdraw_strokes):
    for name in ("apple-body", "apple-stem"):
        pts = y_up(quickdraw_strokes[name])
        linear = fit_arcs(pts, segments=32)
        refined = fit_arcs(pts, segments=32, method="refine")
        assert refined.stats["rms_distance"] < 0.5 * linear.stats["rms_distance"]
        assert refined.max_error < linear.max_error


def test_a_full_reversal_is_one_corner_arc():
    # a coarse stroke that runs out and folds straight back (a 180 degree cusp)
    pts = [[0, 0], [1, 0], [2, 0], [3, 0], [2, 1e-4], [1, 1e-4], [0, 1e-4]]
    fit = fit_arcs(pts, segments=7)
    assert [c["index"] for c in fit.stats["corners"]] == [3]
    np.testing.assert_allclose(np.delete(fit.spline.lengths, 3), 1.0, rtol=1e-6)
    assert fit.spline.lengths[3] < 1e-5 and abs(fit.spline.turning[3]) == pytest.approx(math.pi, abs=1e-3)
    assert fit.max_error < 1e-4


def test_corner_split_needs_enough_segments(quickdraw_strokes):
    pts = y_up(quickdraw_strokes["tornado"])
    with pytest.raises(InputError, match="needs at least 25 segments, got 24"):
        fit_arcs(pts, segments=24)
    assert fit_arcs(pts, segments=24, options=FitOptions(corners="round")).spline.n_segments == 24


# ---------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize("points, tangents, match", [
    ([[0.0, 0.0]], None, "points: expected at least 2 entries, got 1"),
    ([[0.0, 0.0], [1.0, np.nan]], None, "points: expected finite values, got nan"),
    ([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [2.0, 0.0]], None,
     r"repeated point \(1.0, 0.0\) at indices 1 and 2"),
    ([[1.0, 2.0]] * 4, None, "zero-length sketch"),
    ([0.0, 1.0, 2.0], None, "points: expected a 2-d array"),
    ([[0.0, 0.0], [1.0, 0.0]], [[1.0, 0.0]], r"tangents: expected shape \(2, 2\)"),
    ([[0.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [0.0, 0.0]], r"tangents: expected non-zero vectors, got \[0.0, 0.0\] at index 1"),
    ([[0.0, 0.0], [1.0, 0.0]], [0.0, 2 * math.pi], "a full circle"),
    ([[0.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [1.0, np.inf]], "tangents: expected finite values"),
])
def test_bad_points_and_tangents(points, tangents, match):
    with pytest.raises(RodoptError, match=match):
        fit_arcs(points, tangents, segments=None if tangents is not None else 4)


@pytest.mark.parametrize("kwargs, match", [
    ({}, "segments, tolerance: expected exactly one"),
    ({"segments": 4, "tolerance": 0.1}, "segments, tolerance: expected exactly one"),
    ({"segments": 0}, "segments: expected an integer >= 1, got 0"),
    ({"segments": 2.5}, "segments: expected an integer"),
    ({"tolerance": -1.0}, "tolerance: expected a positive number"),
    ({"segments": 4, "min_length": 0.0}, "min_length: expected a positive number, got 0.0"),
    ({"segments": 4, "max_curvature": -2.0}, "max_curvature: expected a positive number"),
    ({"segments": 4, "method": "closed_form"}, "did you mean 'closed-form'"),
    ({"segments": 4, "options": {"smoothing": 1}}, "options: expected a FitOptions"),
])
def test_bad_arguments(kwargs, match):
    pts = ellipse(1.0, 1.0, 1.0).polyline(50)
    with pytest.raises(RodoptError, match=match):
        fit_arcs(pts, **kwargs)


def test_fit_segments_above_max_segments_is_refused_before_any_work():
    pts = np.column_stack((np.linspace(0, 1, 50), np.zeros(50)))
    with pytest.raises(InputError, match=r"segments: expected an integer <= 16384"):
        rodopt.fit_arcs(pts, segments=10**7)
    opts = rodopt.FitOptions(max_segments=8)
    with pytest.raises(InputError, match=r"segments: expected an integer <= 8 .*max_segments"):
        rodopt.fit_arcs(pts, segments=9, options=opts)


def test_paper_formulation_refuses_huge_dense_systems():
    spline = rodopt.ArcSpline(np.full(5000, 1e-3), np.full(5000, 1.0))
    with pytest.raises(InputError, match=r"dense \(5002\)\^2 system"):
        fit_arcs(spline.nodes(), spline.angles(), method="paper")


def test_bad_arguments_with_tangents():
    spline = random_spline(5, seed=1)
    with pytest.raises(InputError, match="expected segments=None or 5, got 4"):
        fit_arcs(spline.nodes(), spline.angles(), 4)
    with pytest.raises(InputError, match="tolerance: not allowed with tangents"):
        fit_arcs(spline.nodes(), spline.angles(), tolerance=0.1)
    with pytest.raises(InputError, match="'refine' needs a raw sketch"):
        fit_arcs(spline.nodes(), spline.angles(), method="refine")


def test_bad_options():
    with pytest.raises(InputError, match="corners: expected one of 'split', 'round'"):
        FitOptions(corners="cut")
    with pytest.raises(InputError, match="smoothing: expected a positive number"):
        FitOptions(smoothing=-1.0)
    with pytest.raises(InputError, match="refine_samples: expected an integer >= 1"):
        FitOptions(refine_samples=0)


def test_result_is_frozen_and_stats_are_complete():
    fit = fit_arcs(ellipse(1.0, 0.5, 2.0).polyline(300), segments=8)
    with pytest.raises(AttributeError):
        fit.max_error = 0.0
    for key in ("method", "segments", "wall_time", "timings", "solver", "status", "iterations",
                "gates", "tangents", "angles", "corners", "warnings", "rms_distance"):
        assert key in fit.stats
    assert fit.stats["gates"].shape == (9, 2) and not fit.stats["gates"].flags.writeable
    np.testing.assert_allclose(np.hypot(*fit.stats["tangents"].T), 1.0)
    assert isinstance(fit, rodopt.FitResult)
