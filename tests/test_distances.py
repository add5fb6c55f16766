"""Fit error measures: point-to-arc distances and the localized Hausdorff distance, against
brute-force references written from their definitions; the noise estimate against least squares."""

import math

import numpy as np
import pytest

import rodopt
from rodopt.fit import distances as D
from rodopt.fit.sketch import Sketch, clean_polyline, estimate_noise
from rodopt.moments import rotated_moments


def random_arc(rng, kind):
    phi = [rng.uniform(-6.2, 6.2), 0.0, rng.choice([-1, 1]) * 10 ** rng.uniform(-16, -9),
           rng.uniform(-math.pi, math.pi), rng.choice([-1, 1]) * rng.uniform(3.1, 3.2),
           rng.choice([-1, 1]) * rng.uniform(2 * math.pi, 4 * math.pi)][kind]
    length = 10 ** rng.uniform(-3, 3)
    return rng.uniform(-7, 7), phi, length, rng.normal(size=2) * length


def sampled_arc_distance(q, start, theta, phi, length, samples=200_001):
    """Distance to a dense sampling of the arc (its error is below length^2 / samples^2)."""
    u = np.linspace(0.0, 1.0, samples)
    pts = D.arc_points(np.broadcast_to(start, (samples, 2)), theta, phi, length, u)
    return np.array([np.min(np.hypot(*(pts - p).T)) for p in q])


@pytest.mark.parametrize("kind", range(6))
def test_arc_distance_without_arctangent_equals_the_footpoint_form(kind):
    """Kinds: any turning, straight, subnormal to 1e-9, up to pi, near pi, beyond a full circle
    (given tangent angles may turn an arc by more; it then covers its whole circle)."""
    rng = np.random.default_rng(kind)
    for _ in range(200):
        theta, phi, length, a = random_arc(rng, kind)
        nodes = np.array([a, D.arc_points(a, theta, phi, length, 1.0)])
        arcs = D._Arcs(nodes, np.array([theta]), np.array([phi]), np.array([length]))
        q = a + rng.normal(size=(100, 2)) * length * rng.choice([0.01, 0.3, 1.0, 3.0])
        ref, u = D.arc_distance(q, a, theta, phi, length)
        got = arcs.distance(q[:, 0], q[:, 1], np.zeros(100, int))
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-15 * length)
        assert np.all((0.0 <= u) & (u <= 1.0))


def test_arc_distance_matches_a_dense_sampling_of_the_arc():
    rng = np.random.default_rng(7)
    for kind in (0, 3, 4, 5):
        theta, phi, length, a = random_arc(rng, kind)
        q = a + rng.normal(size=(20, 2)) * length
        ref = sampled_arc_distance(q, a, theta, phi, length)
        got, _ = D.arc_distance(q, a, theta, phi, length)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * length)


def test_arc_points_equal_the_moment_series():
    rng = np.random.default_rng(3)
    theta, phi = rng.uniform(-7, 7, 500), rng.uniform(-6.2, 6.2, 500)
    phi[:5] = [0.0, 1e-300, -1e-12, 1e-6, np.pi]
    length, u = 10 ** rng.uniform(-3, 3, 500), rng.uniform(0, 1, 500)
    start = rng.normal(size=(500, 2))
    (p0, q0), = rotated_moments(theta, u * phi, 0)
    ref = start + np.stack((u * length * q0, u * length * p0), axis=-1)
    got = D.arc_points(start, theta, phi, length, u)
    assert np.max(np.abs(got - ref).max(axis=1) / (length + 1.0)) < 4e-15


def reference_hausdorff(spline, points, s, gate_s, per_arc=16, reach=1):
    """The localized Hausdorff distance by its definition: every point against every arc and
    segment in its window, one arc at a time."""
    n = spline.n_segments
    theta, nodes = spline.angles(), spline.nodes()
    phi = np.diff(theta)
    frac = (np.arange(per_arc) + 0.5) / per_arc
    even = (gate_s[:-1, None] + frac[None, :] * np.diff(gate_s)[:, None]).ravel()
    q_s = np.concatenate((even, s))
    q = np.column_stack((np.interp(q_s, s, points[:, 0]), np.interp(q_s, s, points[:, 1])))
    owner = np.clip(np.searchsorted(gate_s, q_s, side="right") - 1, 0, n - 1)
    best = np.full(q_s.size, np.inf)
    for i in range(n):
        near = np.abs(owner - i) <= reach
        d, _ = D.arc_distance(q[near], nodes[i], theta[i], phi[i], spline.lengths[i])
        best[near] = np.minimum(best[near], d)
    lo, hi = D._windows(gate_s, s, n, reach)
    u = np.linspace(0.0, 1.0, per_arc + 1)
    to_sketch = 0.0
    for i in range(n):
        pts = D.arc_points(np.broadcast_to(nodes[i], (u.size, 2)), theta[i], phi[i],
                           spline.lengths[i], u)
        a, b = points[lo[i]:hi[i]], points[lo[i] + 1:hi[i] + 1]
        d = D.segment_distance(pts[:, None, :], a[None], b[None]).min(axis=1)
        to_sketch = max(to_sketch, float(d.max()))
    return max(float(best.max()), to_sketch), float(np.sqrt(np.mean(best[:even.size] ** 2)))


@pytest.mark.parametrize("seed", range(6))
def test_localized_hausdorff_equals_its_definition(seed):
    rng = np.random.default_rng(seed)
    for _ in range(8):
        m, n = int(rng.integers(5, 500)), int(rng.integers(1, 80))
        t = np.linspace(0, 1, m)
        noise = rng.choice([0.0, 1e-3, 3e-2])
        pts = np.c_[t * rng.uniform(0.5, 3), rng.uniform(-1, 1) * np.sin(rng.uniform(1, 12) * t)
                    + noise * rng.normal(size=m)]
        sketch = Sketch(pts)
        if sketch.corners:
            continue
        gs, gp, ga = sketch.gates(n)
        fit = rodopt.fit_arcs(pts, segments=n)
        args = (fit.spline, sketch.raw_points, sketch.raw_s, sketch.to_raw(gs))
        got, ref = D.localized_hausdorff(*args), reference_hausdorff(*args)
        np.testing.assert_allclose(got, ref, rtol=1e-12)
        # a spline from other gates (errors far from uniform) and a memory bound of one row
        bent = rodopt.ArcSpline(fit.spline.lengths, fit.spline.curvatures
                                * (1 + 0.3 * rng.normal(size=n)), fit.spline.theta0,
                                fit.spline.origin)
        args = (bent, sketch.raw_points, sketch.raw_s, sketch.to_raw(gs))
        np.testing.assert_allclose(D.localized_hausdorff(*args, chunk=1), reference_hausdorff(*args),
                                   rtol=1e-12)


def test_fit_of_an_arc_turning_more_than_a_circle_measures_its_error():
    """A coarse fit of a spiral (one arc, 1.3 turns): the error measure against the distance to
    a dense sampling of the spline, both ways."""
    t = np.linspace(0.0, 2.6 * math.pi, 400)
    pts = np.c_[(1 + 0.05 * t) * np.cos(t), (1 + 0.05 * t) * np.sin(t)]
    fit = rodopt.fit_arcs(pts, segments=1)
    assert abs(fit.spline.turning[0]) > 2 * math.pi
    sp = fit.spline
    u = np.linspace(0.0, 1.0, 100_001)
    dense = D.arc_points(np.broadcast_to(sp.origin, (u.size, 2)), sp.theta0, sp.turning[0],
                         sp.lengths[0], u)
    to_spline = max(np.min(np.hypot(*(dense - p).T)) for p in pts)
    to_sketch = float(np.max(D.segment_distance(dense[::50, None, :], pts[None, :-1],
                                                pts[None, 1:]).min(axis=1)))
    # (an arc over a full circle classed as open gave 2.11 here)
    assert fit.max_error == pytest.approx(to_spline, rel=1e-6)
    assert to_sketch <= 1.01 * fit.max_error


def test_noise_estimate_equals_cubic_least_squares_residuals():
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(0, 1, 300))
    pts = np.c_[3 * t, np.sin(7 * t)] + 1e-3 * rng.normal(size=(300, 2))
    pts, s = clean_polyline(pts)
    rms = []
    for g in range(s.size - 4):
        tt = s[g:g + 5] - s[g + 2]
        basis = np.vander(tt / np.abs(tt).max(), 4)
        x = pts[g:g + 5] - pts[g + 2]
        res = x - basis @ np.linalg.lstsq(basis, x, rcond=None)[0]
        rms.append(math.sqrt(np.sum(res * res) / 2.0))
    assert estimate_noise(pts, s) == pytest.approx(1.8 * np.median(rms), rel=1e-9)


def test_noise_estimate_of_a_subsample_that_goes_back_and_forth():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(40, 2))
    p[2], p[10], p[12] = p[0], p[8], p[8]
    sub = p[0::2]        # repeated consecutive points: runs through them fit exactly
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(sub, axis=0).T))))
    est = estimate_noise(sub, s)
    assert math.isfinite(est) and est > 0
