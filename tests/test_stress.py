"""Stress cases for the core numerics: extreme turning, lengths, N and stiffness.

Each case compares against a reference that is exact for its geometry (mpmath
quadrature, or a closed form of the continuum that the super-circle matches
exactly) and requires finite output.
"""

import numpy as np
import pytest

import rodopt
from rodopt import energy
from rodopt.statics.stability import critical_stiffness, stability_report as stability

from rodopt.bench import oracle

MAT = rodopt.Material(EI=1.0, rhoS=1.0, g=1.0)


@pytest.mark.parametrize("phi", [0.0, 1e-16, 1e-12, 1e-8, 1e-4, 1e-1, 1.0, 2 * np.pi - 1e-6, 2 * np.pi,
                                 2 * np.pi + 1e-6, -2 * np.pi])
def test_single_turning_value_against_oracle(phi):
    lengths = np.array([0.4, 0.35, 0.25])
    spline = rodopt.ArcSpline(lengths, np.full(3, phi) / lengths, theta0=-1.1)
    ref_g = oracle.gravity_gradient(spline.lengths, spline.curvatures, spline.theta0, MAT.q)
    ref_h = oracle.gravity_hessian(spline.lengths, spline.curvatures, spline.theta0, MAT.q)
    assert oracle.relative_error(energy.gravity_gradient(spline, MAT.q), ref_g) < 1e-13
    assert oracle.relative_error(energy.gravity_hessian(spline, MAT.q), ref_h) < 1e-13


def test_lengths_spanning_six_decades_against_oracle():
    lengths = np.array([1e-6, 1.0, 3e-5, 0.2, 1e-3, 2e-6])
    curvatures = np.array([3e5, 0.7, -2e4, 1e-9, 0.0, -1e6])
    spline = rodopt.ArcSpline(lengths, curvatures, theta0=0.9)
    ref_g = oracle.gravity_gradient(lengths, curvatures, 0.9, MAT.q)
    ref_h = oracle.gravity_hessian(lengths, curvatures, 0.9, MAT.q)
    g = energy.gravity_gradient(spline, MAT.q)
    h = energy.gravity_hessian(spline, MAT.q)
    # entry-wise, relative to each entry's own scale l_j l_m (q L^2 ... q L^3)
    for j in range(lengths.size):
        assert abs(g[j] - ref_g[j]) <= 1e-13 * lengths[j] * spline.length**2
        for m in range(lengths.size):
            assert abs(h[j, m] - ref_h[j][m]) <= 1e-13 * lengths[j] * lengths[m] * spline.length


def _segment_average_moment(lengths):
    """(1/l_j) int over arc j of (L - s)^2 / 2 ds: the exact k0 - k of a straight horizontal rod."""
    a = np.cumsum(lengths[::-1])[::-1]
    b = a - lengths
    return (a**2 + a * b + b**2) / 6.0


@pytest.mark.parametrize("n", [10, 1000, 100000])
def test_closed_form_inverse_statics_of_horizontal_rod_at_large_n(n):
    rng = np.random.default_rng(n)
    lengths = 10.0 ** rng.uniform(-6, 0, n)
    spline = rodopt.ArcSpline(lengths, np.zeros(n), theta0=0.0)
    k0 = energy.equilibrium_rest_curvatures(spline, MAT.EI, MAT.q)
    ref = _segment_average_moment(lengths)
    assert np.all(np.isfinite(k0))
    np.testing.assert_allclose(k0, ref, rtol=1e-11)


@pytest.mark.parametrize("scale", [1e-6, 1e-3, 1.0, 1e3, 1e6])
def test_stability_across_stiffness_decades(scale):
    """EI from 1e-6 to 1e6 q L^3: critical stiffness is EI-free, min eigenvalue = EI - EI_c."""
    spline = rodopt.ArcSpline(np.full(40, 0.025), np.full(40, 2.0), theta0=0.3)
    ei_c = critical_stiffness(spline, 1.0, 1.0)
    assert ei_c > 0
    mat = rodopt.Material(EI=scale * MAT.q * spline.length**3, rhoS=1.0, g=1.0)
    report = stability(spline, mat)
    assert report.critical_stiffness == pytest.approx(ei_c, rel=1e-12)
    assert report.min_eigenvalue == pytest.approx(mat.EI - ei_c, rel=1e-9, abs=1e-12 * ei_c)
    assert report.stable == (mat.EI > ei_c)


@pytest.mark.parametrize("offset", [-1e-6, 1e-6])
def test_stiffness_within_1e6_of_critical(offset):
    spline = rodopt.ArcSpline(np.full(200, 0.005), np.full(200, -1.5), theta0=0.2)
    ei_c = critical_stiffness(spline, 1.0, 1.0)
    report = stability(spline, rodopt.Material(EI=ei_c * (1 + offset), rhoS=1.0, g=1.0))
    assert report.stable == (offset > 0)
    assert np.sign(report.min_eigenvalue) == np.sign(offset)


def test_critical_stiffness_matches_dense_generalised_eigenproblem():
    scipy_linalg = pytest.importorskip("scipy.linalg")
    rng = np.random.default_rng(4)
    lengths = rng.uniform(0.01, 0.1, 30)
    spline = rodopt.ArcSpline(lengths, rng.normal(0, 5, 30), theta0=1.0)
    g_hess = energy.gravity_hessian(spline, MAT.q)
    mu = scipy_linalg.eigh(g_hess, np.diag(lengths), eigvals_only=True)[0]
    assert critical_stiffness(spline, 1.0, 1.0) == pytest.approx(max(0.0, -mu), rel=1e-10)


def test_hanging_rod_needs_no_stiffness():
    spline = rodopt.ArcSpline(np.full(50, 0.02), np.zeros(50), theta0=-np.pi / 2)
    assert critical_stiffness(spline, 1.0, 9.81) == 0.0
    report = stability(spline, rodopt.Material(EI=1e-12, rhoS=1.0))
    assert report.stable
