"""Stability report, LDL^T pivots, generalised eigenvalues and the critical stiffness."""

import numpy as np
import pytest
import scipy.linalg

import rodopt
from rodopt import energy
from rodopt.errors import InputError
from rodopt.bench.reference import bisection_min_eigenvalue as min_generalized_eigenvalue
from rodopt.energy import elastic_stiffness
from rodopt.statics.stability import gravity_stiffness
from rodopt.tridiagonal import ldl_pivots


def shape(n, seed=0, theta0=np.pi / 2, spread=3.0):
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.5, 1.5, n)
    lengths /= lengths.sum()
    return rodopt.ArcSpline(lengths, spread * rng.standard_normal(n), theta0=theta0)


SHAPES = [shape(1), shape(2, 1), shape(3, 2), shape(17, 3), shape(60, 4, theta0=0.2),
          rodopt.ArcSpline(np.full(12, 1 / 12), np.zeros(12), theta0=np.pi / 2)]
IDS = ["n1", "n2", "n3", "n17", "n60", "column"]


def dense_generalized(spline, q):
    g = rodopt.tridiagonal.to_dense(*gravity_stiffness(spline, q))
    k = rodopt.tridiagonal.to_dense(*elastic_stiffness(spline.lengths))
    return scipy.linalg.eigh(g, k, eigvals_only=True)


def test_ldl_pivots_match_leading_minors():
    rng = np.random.default_rng(5)
    diag, off = rng.uniform(1, 3, 8), rng.uniform(-1, 1, 7)
    dense = rodopt.tridiagonal.to_dense(diag, off)
    minors = [np.linalg.det(dense[:j, :j]) for j in range(1, 9)]
    expect = np.array(minors) / np.concatenate(([1.0], minors[:-1]))
    np.testing.assert_allclose(ldl_pivots(diag, off), expect, rtol=1e-12)


@pytest.mark.parametrize("spline", SHAPES, ids=IDS)
def test_min_generalized_eigenvalue_matches_dense(spline):
    q = 2.0
    mu = min_generalized_eigenvalue(*gravity_stiffness(spline, q),
                                    *elastic_stiffness(spline.lengths))
    ref = dense_generalized(spline, q)[0]
    assert mu == pytest.approx(ref, rel=1e-10, abs=1e-12 * np.max(np.abs(dense_generalized(spline, q))))


@pytest.mark.parametrize("spline", SHAPES, ids=IDS)
def test_min_eigenvalue_is_curvature_hessian_in_elastic_metric(spline):
    """min_eigenvalue = smallest lambda of H_k x = lambda diag(l) x (curvature coordinates)."""
    mat = rodopt.Material(EI=0.3, rhoS=0.2)
    rep = rodopt.stability_report(spline, mat)
    hk = energy.hessian(spline, mat)
    lam = scipy.linalg.eigh(hk, np.diag(spline.lengths), eigvals_only=True)[0]
    assert rep.min_eigenvalue == pytest.approx(lam, rel=1e-9, abs=1e-12)
    assert rep.stable == bool(lam > 0)
    assert rep.min_eigenvalue == pytest.approx(mat.EI - rep.critical_stiffness, rel=1e-12) \
        or rep.critical_stiffness == 0.0


@pytest.mark.parametrize("spline", SHAPES[1:], ids=IDS[1:])
def test_stable_on_both_sides_of_the_critical_stiffness(spline):
    rhoS, g = 0.5, 9.81
    ec = rodopt.critical_stiffness(spline, rhoS, g)
    assert ec > 0
    above = rodopt.stability_report(spline, rodopt.Material(EI=ec * (1 + 1e-9), rhoS=rhoS, g=g))
    below = rodopt.stability_report(spline, rodopt.Material(EI=ec * (1 - 1e-9), rhoS=rhoS, g=g))
    assert above.stable and not below.stable
    assert above.min_eigenvalue > 0 > below.min_eigenvalue
    assert above.critical_stiffness == pytest.approx(ec, rel=1e-13)
    # the curvature Hessian agrees (dense, independent code path)
    for EI, sign in ((ec * (1 + 1e-6), 1), (ec * (1 - 1e-6), -1)):
        hk = energy.hessian(spline, rodopt.Material(EI=EI, rhoS=rhoS, g=g))
        assert sign * np.linalg.eigvalsh(hk)[0] > 0


def test_critical_stiffness_zero_when_gravity_stabilises():
    hanging = rodopt.ArcSpline(np.full(10, 0.1), np.zeros(10), theta0=-np.pi / 2)
    assert rodopt.critical_stiffness(hanging, 1.0, 9.81) == 0.0
    assert rodopt.critical_stiffness(shape(10), 0.0, 9.81) == 0.0     # weightless
    rep = rodopt.stability_report(hanging, rodopt.Material(EI=1e-9, rhoS=1.0))
    assert rep.stable and rep.critical_stiffness == 0.0 and rep.min_eigenvalue > 1e-9


def test_critical_stiffness_scales_with_weight_and_is_invariant_to_origin():
    s = shape(25, 8)
    ec = rodopt.critical_stiffness(s, 1.0, 1.0)
    assert rodopt.critical_stiffness(s, 3.0, 2.0) == pytest.approx(6 * ec, rel=1e-13)
    moved = rodopt.ArcSpline(s.lengths, s.curvatures, s.theta0, origin=(5.0, -3.0))
    assert rodopt.critical_stiffness(moved, 1.0, 1.0) == pytest.approx(ec, rel=1e-14)
    # uniform scaling by c: EI_c ~ q L^3
    scaled = rodopt.ArcSpline(2 * s.lengths, s.curvatures / 2, s.theta0)
    assert rodopt.critical_stiffness(scaled, 1.0, 1.0) == pytest.approx(8 * ec, rel=1e-12)


def test_large_n_is_finite():
    n = 20000
    s = rodopt.ArcSpline(np.full(n, 1.0 / n), np.full(n, 1.0), theta0=np.pi / 2)
    ec = rodopt.critical_stiffness(s, 1.0, 9.81)
    small = rodopt.ArcSpline(np.full(400, 1.0 / 400), np.full(400, 1.0), theta0=np.pi / 2)
    # O(h^2) convergence: N = 400 is within 1e-4 of N = 20000
    assert ec == pytest.approx(rodopt.critical_stiffness(small, 1.0, 9.81), rel=1e-4)


def test_bad_input():
    with pytest.raises(InputError, match="spline: expected an ArcSpline, got list"):
        rodopt.critical_stiffness([1, 2], 1.0)
    with pytest.raises(InputError, match="rhoS: expected a non-negative number, got -1.0"):
        rodopt.critical_stiffness(shape(3), -1.0)
    with pytest.raises(InputError, match="g: expected a finite number, got nan"):
        rodopt.critical_stiffness(shape(3), 1.0, float("nan"))
    with pytest.raises(InputError, match="material.EI: expected a positive bending stiffness, got None"):
        rodopt.stability_report(shape(3), rodopt.Material(EI=None, rhoS=1.0))
    with pytest.raises(InputError, match="material: expected a rodopt.Material, got dict"):
        rodopt.stability_report(shape(3), {"EI": 1.0})
