"""Stability: the report and the critical stiffness, and the smallest generalised eigenvalue of
the pencil (G, K) behind them (statics.eigen: certified iteration and dense path) against the
bisection reference of rodopt.bench.reference and dense scipy eigensolvers."""

import importlib

import numpy as np
import pytest
import scipy.linalg

import rodopt
from rodopt import ArcSpline, Material, energy
from rodopt.errors import InputError
from rodopt.bench import reference as ground_truth
# the bisection reference; statics.eigen's is fast_stability.min_generalized_eigenvalue
from rodopt.bench.reference import bisection_min_eigenvalue as min_generalized_eigenvalue
from rodopt.energy import elastic_stiffness
from rodopt.statics import eigen as fast_stability
from rodopt.statics.stability import gravity_stiffness

stability_mod = importlib.import_module("rodopt.statics.stability")


# two families of shapes: SPLINES (a list, with IDS) and SHAPES (a dict by name)
def shape(n, seed=0, theta0=np.pi / 2, spread=3.0):
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.5, 1.5, n)
    lengths /= lengths.sum()
    return rodopt.ArcSpline(lengths, spread * rng.standard_normal(n), theta0=theta0)


SPLINES = [shape(1), shape(2, 1), shape(3, 2), shape(17, 3), shape(60, 4, theta0=0.2),
          rodopt.ArcSpline(np.full(12, 1 / 12), np.zeros(12), theta0=np.pi / 2)]
IDS = ["n1", "n2", "n3", "n17", "n60", "column"]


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


def dense_generalized(spline, q):
    g = rodopt.tridiagonal.to_dense(*gravity_stiffness(spline, q))
    k = rodopt.tridiagonal.to_dense(*elastic_stiffness(spline.lengths))
    return scipy.linalg.eigh(g, k, eigvals_only=True)


# ---------------------------------------------------------------------------
# stability report and critical stiffness


@pytest.mark.parametrize("spline", SPLINES, ids=IDS)
def test_min_generalized_eigenvalue_matches_dense(spline):
    q = 2.0
    mu = min_generalized_eigenvalue(*gravity_stiffness(spline, q),
                                    *elastic_stiffness(spline.lengths))
    ref = dense_generalized(spline, q)[0]
    assert mu == pytest.approx(ref, rel=1e-10, abs=1e-12 * np.max(np.abs(dense_generalized(spline, q))))


@pytest.mark.parametrize("spline", SPLINES, ids=IDS)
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


@pytest.mark.parametrize("spline", SPLINES[1:], ids=IDS[1:])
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


@pytest.mark.parametrize("n", [1, 2, 3, 10])
def test_horizontal_straight_rod_has_zero_critical_stiffness(n):
    spline = ArcSpline([1.0] * n, [0.0] * n)
    assert rodopt.critical_stiffness(spline, 1.0) == 0.0
    report = rodopt.stability_report(spline, Material(EI=1.0, rhoS=1.0))
    assert report.critical_stiffness == 0.0 and report.min_eigenvalue == 1.0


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


def test_closed_form_with_stability_equals_the_separate_calls(material):
    spline = rodopt.ArcSpline(np.full(200, 1 / 200), 1.5 * np.sin(np.linspace(0, 3, 200)) + 0.5, 0.3)
    k0, report = rodopt.statics.stability.closed_form_with_stability(spline, material)
    np.testing.assert_allclose(k0, energy.equilibrium_rest_curvatures(spline, material.EI, material.q),
                               rtol=0, atol=1e-13)
    ref = stability_mod.stability_report(spline, material)
    assert report.stable == ref.stable
    assert report.min_pivot == pytest.approx(ref.min_pivot, rel=1e-12)
    assert report.critical_stiffness == pytest.approx(ref.critical_stiffness, rel=1e-10)
    assert report.min_eigenvalue == pytest.approx(ref.min_eigenvalue, rel=1e-10)
    again = rodopt.stability_report(spline, material)
    assert again.stable == report.stable
    assert again.min_eigenvalue == pytest.approx(report.min_eigenvalue, rel=1e-12)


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


def test_no_gravity_and_bad_input(material):
    spline = SHAPES["arch17"]
    assert rodopt.critical_stiffness(spline, 0.0) == 0.0
    horizontal = rodopt.ArcSpline(np.full(5, 0.2), np.zeros(5))      # G = 0 exactly
    assert rodopt.critical_stiffness(horizontal, 1.0) == 0.0
    assert rodopt.stability_report(horizontal, material).min_eigenvalue == material.EI
    with pytest.raises(rodopt.InputError, match="non-finite"):
        fast_stability.min_generalized_eigenvalue(np.array([np.nan, 1.0]), np.array([0.0]),
                                                  np.array([2.0, 1.0]), np.array([-1.0]))
    with pytest.raises(rodopt.InputError, match="material.EI"):
        rodopt.stability_report(spline, rodopt.Material(EI=None, rhoS=1.0))


@pytest.mark.parametrize("scale", [1e-300, 1e150, 1e300])
def test_stability_report_refuses_overflow(scale, recwarn):
    spline = rodopt.ArcSpline(np.full(8, 0.1 * scale), np.linspace(-2, 3, 8) / scale, theta0=0.5)
    with pytest.raises(InputError, match="lengths, material: the stiffness scale"):
        rodopt.stability_report(spline, rodopt.Material(EI=1.0, rhoS=0.1))
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


# ---------------------------------------------------------------------------
# smallest generalised eigenvalue (statics.eigen)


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
    bisected = min_generalized_eigenvalue(*gravity_stiffness(spline, 1.0),
                                          *elastic_stiffness(spline.lengths))
    assert -bisected == pytest.approx(-ref, rel=1e-6)


def test_dense_node_angle_pencil_is_the_same_problem():
    spline = SHAPES["random17"]
    g = rodopt.tridiagonal.to_dense(*stability_mod.gravity_stiffness(spline, 2.0))
    k = rodopt.tridiagonal.to_dense(*rodopt.energy.elastic_stiffness(spline.lengths))
    ref = scipy.linalg.eigh(g, k, eigvals_only=True)[0]
    assert rodopt.critical_stiffness(spline, 2.0, 1.0) == pytest.approx(max(0, -ref), rel=1e-11)


# dense smallest eigenvalue (used up to DENSE_MAX_N arcs)


@pytest.mark.parametrize("spline", [shape(1, 0), shape(2, 1), shape(17, 2), shape(64, 3, 0.2),
                                    rodopt.ArcSpline(np.full(12, 1 / 12), np.zeros(12), theta0=-np.pi / 2)],
                         ids=["n1", "n2", "n17", "n64", "hanging"])
def test_dense_eigenvalue_matches_generalized_eigh_and_certified(spline):
    q = 2.0
    g_diag, g_off = gravity_stiffness(spline, q)
    k_diag, k_off = elastic_stiffness(spline.lengths)
    ref = scipy.linalg.eigh(rodopt.tridiagonal.to_dense(g_diag, g_off),
                            rodopt.tridiagonal.to_dense(k_diag, k_off), eigvals_only=True)
    scale = np.max(np.abs(ref))
    dense = fast_stability.dense_min_eigenvalue(g_diag, g_off, spline.lengths)
    certified = fast_stability.min_generalized_eigenvalue(g_diag, g_off, k_diag, k_off,
                                                          lengths=spline.lengths)
    assert abs(dense - ref[0]) <= 1e-12 * scale
    assert abs(dense - certified) <= 1e-12 * scale
    assert fast_stability.smallest_eigenvalue(g_diag, g_off, spline.lengths) == dense


def test_horizontal_straight_rod_has_exactly_zero_eigenvalue():
    spline = rodopt.ArcSpline(np.full(9, 1 / 9), np.zeros(9), theta0=0.0)
    assert rodopt.critical_stiffness(spline, 0.1) == 0.0
    g_diag, g_off = gravity_stiffness(spline, 0.981)
    assert fast_stability.dense_min_eigenvalue(g_diag, g_off, spline.lengths) == 0.0


def test_dense_and_iterative_paths_meet_at_the_threshold(material):
    """The report switches method at DENSE_MAX_N; both sides agree with the dense reference."""
    for n in (fast_stability.DENSE_MAX_N, fast_stability.DENSE_MAX_N + 1):
        spline = shape(n, 11)
        rep = rodopt.stability_report(spline, material)
        hk = energy.hessian(spline, material)
        lam = scipy.linalg.eigh(hk, np.diag(spline.lengths), eigvals_only=True)[0]
        assert rep.min_eigenvalue == pytest.approx(lam, rel=1e-10, abs=1e-12)
