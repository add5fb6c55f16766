"""rodopt.fast_stability against the bisection of rodopt.stability and well-conditioned references."""

import importlib

import numpy as np
import pytest
import scipy.linalg

import rodopt
from rodopt import energy
from rodopt.bench import reference as ground_truth
from rodopt.statics import eigen as fast_stability

stability_mod = importlib.import_module("rodopt.statics.stability")
MAT = rodopt.Material(EI=0.5, rhoS=0.1)


def shapes():
    rng = np.random.default_rng(11)
    out = {}
    for n in (1, 2, 3, 17, 400):
        s = np.linspace(0.0, 1.0, n + 1)
        lengths = rng.uniform(0.5, 1.5, n)
        out[f"random{n}"] = rodopt.ArcSpline(lengths / lengths.sum(), 3 * rng.standard_normal(n), 1.0)
        out[f"column{n}"] = rodopt.ArcSpline(np.full(n, 1.0 / n), np.zeros(n), np.pi / 2)
        out[f"hanging{n}"] = rodopt.ArcSpline(np.full(n, 1.0 / n), np.zeros(n), -np.pi / 2)
        out[f"arch{n}"] = rodopt.ArcSpline.from_angles(np.diff(s), 1.0 - 2.0 * s)
    decades = 10.0 ** rng.uniform(-6, 0, 300)
    out["decades300"] = rodopt.ArcSpline(decades / decades.sum(), rng.normal(0, 2, 300), 1.2)
    return out


SHAPES = shapes()


@pytest.mark.parametrize("n", [1, 2, 3, 8, 64, 1001])
def test_inertia_of_odd_even_reduction_matches_eigenvalues(n):
    rng = np.random.default_rng(n)
    diag, off = rng.normal(size=n), rng.normal(size=n - 1)
    dense = rodopt.tridiagonal.to_dense(diag, off)
    fac = rodopt.tridiagonal.OddEvenLDL(diag, off)
    assert fac.negatives == int(np.sum(np.linalg.eigvalsh(dense) < 0))
    rhs = rng.normal(size=n)
    x = fac.solve(rhs)
    assert np.max(np.abs(dense @ x - rhs)) <= 1e-9 * np.max(np.abs(rhs)) * np.linalg.cond(dense)


@pytest.mark.parametrize("name", list(SHAPES))
def test_min_eigenvalue_matches_dense_curvature_eigh(name):
    spline = SHAPES[name]
    g = stability_mod.gravity_stiffness(spline, 1.0)
    k = rodopt.energy.elastic_stiffness(spline.lengths)
    mu, info = fast_stability.min_generalized_eigenvalue(*g, *k, lengths=spline.lengths,
                                                         full_output=True)
    ref = ground_truth.dense_min_eigenvalue(spline, 1.0)
    scale = np.max(np.abs(energy.gravity_hessian(spline, 1.0)) / np.outer(spline.lengths, spline.lengths))
    # relative 1e-12, or absolute at the rounding level of the entries (a cluster at zero)
    assert abs(mu - ref) <= 1e-12 * abs(ref) + 1e-14 * scale * spline.length**2, info
    assert info["lower"] <= mu <= info["upper"] + 1e-15 * abs(mu)
    assert info["factorizations"] <= 60


@pytest.mark.parametrize("name", ["random400", "arch400", "column400", "random17"])
def test_min_eigenvalue_agrees_with_bisection(name):
    spline = SHAPES[name]
    g = stability_mod.gravity_stiffness(spline, 1.0)
    k = rodopt.energy.elastic_stiffness(spline.lengths)
    fast = fast_stability.min_generalized_eigenvalue(*g, *k)
    slow = ground_truth.bisection_min_eigenvalue(*g, *k)
    assert fast == pytest.approx(slow, rel=1e-10)


def test_lengths_over_decades_fast_is_accurate_where_bisection_drifts():
    spline = SHAPES["decades300"]
    ref = ground_truth.dense_min_eigenvalue(spline, 1.0)
    assert rodopt.critical_stiffness(spline, 1.0, 1.0) == pytest.approx(-ref, rel=1e-12)
    # the bisection on the node-angle pencil is limited by its conditioning (see the module)
    assert rodopt.critical_stiffness(spline, 1.0, 1.0) == pytest.approx(-ref, rel=1e-6)


def test_closed_form_with_stability_equals_the_separate_calls():
    spline = rodopt.ArcSpline(np.full(200, 1 / 200), 1.5 * np.sin(np.linspace(0, 3, 200)) + 0.5, 0.3)
    k0, report = rodopt.statics.stability.closed_form_with_stability(spline, MAT)
    np.testing.assert_allclose(k0, energy.equilibrium_rest_curvatures(spline, MAT.EI, MAT.q),
                               rtol=0, atol=1e-13)
    ref = stability_mod.stability_report(spline, MAT)
    assert report.stable == ref.stable
    assert report.min_pivot == pytest.approx(ref.min_pivot, rel=1e-12)
    assert report.critical_stiffness == pytest.approx(ref.critical_stiffness, rel=1e-10)
    assert report.min_eigenvalue == pytest.approx(ref.min_eigenvalue, rel=1e-10)
    again = rodopt.stability_report(spline, MAT)
    assert again.stable == report.stable
    assert again.min_eigenvalue == pytest.approx(report.min_eigenvalue, rel=1e-12)


def test_no_gravity_and_bad_input():
    spline = SHAPES["arch17"]
    assert rodopt.critical_stiffness(spline, 0.0) == 0.0
    horizontal = rodopt.ArcSpline(np.full(5, 0.2), np.zeros(5))      # G = 0 exactly
    assert rodopt.critical_stiffness(horizontal, 1.0) == 0.0
    assert rodopt.stability_report(horizontal, MAT).min_eigenvalue == MAT.EI
    with pytest.raises(rodopt.InputError, match="non-finite"):
        fast_stability.min_generalized_eigenvalue(np.array([np.nan, 1.0]), np.array([0.0]),
                                                  np.array([2.0, 1.0]), np.array([-1.0]))
    with pytest.raises(rodopt.InputError, match="material.EI"):
        rodopt.stability_report(spline, rodopt.Material(EI=None, rhoS=1.0))


def test_dense_node_angle_pencil_is_the_same_problem():
    spline = SHAPES["random17"]
    g = rodopt.tridiagonal.to_dense(*stability_mod.gravity_stiffness(spline, 2.0))
    k = rodopt.tridiagonal.to_dense(*rodopt.energy.elastic_stiffness(spline.lengths))
    ref = scipy.linalg.eigh(g, k, eigvals_only=True)[0]
    assert rodopt.critical_stiffness(spline, 2.0, 1.0) == pytest.approx(max(0, -ref), rel=1e-11)
