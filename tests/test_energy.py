"""Energy, gradient and Hessian of the super-circle against independent references; the
moment functions, the supplement's closed forms, and the tridiagonal solvers."""

import casadi as ca
import mpmath as mp
import numpy as np
import pytest

import rodopt
from rodopt import energy, paper
from rodopt.energy import equilibrium_rest_curvatures
from rodopt.moments import moments
from rodopt.tridiagonal import ldl_pivots
from rodopt.tridiagonal import solve as solve_tridiagonal

from rodopt.bench import oracle
from rodopt.bench.oracle import mixed_rod


MAT = rodopt.Material(EI=0.37, rhoS=0.8, g=9.81)


def rest_of(spline, seed):
    return np.random.default_rng(seed + 100).normal(size=spline.n_segments)


@pytest.mark.parametrize("phi", [0.0, 1e-300, 1e-16, 1e-12, 1e-8, 1e-4, 1e-2, 0.3, 1.0, 1.4999999,
                                 1.5, 1.5000001, 2.0, 3.0, 2 * np.pi - 1e-9, 10.0, -0.7, -1.6])
def test_moments_match_quadrature(phi):
    got = moments(np.array(phi), 3)
    with mp.workdps(34):
        for n, (r, j) in enumerate(got):
            ref_r = mp.quad(lambda t: t**n * mp.cos(phi * t), [0, 1])
            # quadrature of sin(phi t)/phi keeps relative accuracy for tiny phi
            ref_j = phi * mp.quad(lambda t: t**n * mp.sin(phi * t) / phi, [0, 1]) if phi else mp.mpf(0)
            assert abs(float(r) - ref_r) <= 2e-14 * abs(ref_r)
            assert abs(float(j) - ref_j) <= 2e-14 * max(abs(ref_j), abs(ref_r) * abs(phi))


@pytest.mark.parametrize("seed", range(4))
def test_energy_gradient_hessian_against_mpmath(seed):
    spline = mixed_rod(seed)
    k0 = rest_of(spline, seed)
    ref_e = oracle.energy(spline.lengths, spline.curvatures, k0, spline.theta0, MAT.EI, MAT.q)
    ref_gg = oracle.gravity_gradient(spline.lengths, spline.curvatures, spline.theta0, MAT.q)
    ref_gh = oracle.gravity_hessian(spline.lengths, spline.curvatures, spline.theta0, MAT.q)

    assert oracle.relative_error(energy.potential(spline, k0, MAT), ref_e) < 1e-12
    assert oracle.relative_error(energy.gravity_gradient(spline, MAT.q), ref_gg) < 1e-11
    assert oracle.relative_error(energy.gravity_hessian(spline, MAT.q), ref_gh) < 1e-11

    # the full gradient and Hessian add the exactly known elastic parts
    with mp.workdps(34):
        elastic = [mp.mpf(MAT.EI) * (mp.mpf(k) - mp.mpf(r)) * mp.mpf(l)
                   for k, r, l in zip(spline.curvatures, k0, spline.lengths)]
        ref_g = [a + b for a, b in zip(elastic, ref_gg)]
        ref_h = [[ref_gh[j][m] + (mp.mpf(MAT.EI) * mp.mpf(spline.lengths[j]) if j == m else 0)
                  for m in range(spline.n_segments)] for j in range(spline.n_segments)]
    assert oracle.relative_error(energy.gradient(spline, k0, MAT), ref_g) < 1e-11
    assert oracle.relative_error(energy.hessian(spline, MAT), ref_h) < 1e-11


def _casadi_functions(n, theta0):
    k, k0, lengths = ca.SX.sym("k", n), ca.SX.sym("k0", n), ca.SX.sym("l", n)
    e = energy.potential_curvatures_expr(k, k0, lengths, theta0, MAT.EI, MAT.q)
    h, g = ca.hessian(e, k)
    return ca.Function("f", [k, k0, lengths], [e, g, h])


@pytest.mark.parametrize("seed", range(3))
def test_casadi_ad_through_series_branch_is_exact(seed):
    """AD of the symbolic energy (series branch near k = 0) matches the oracle."""
    spline = mixed_rod(seed + 10)
    k0 = rest_of(spline, seed)
    f = _casadi_functions(spline.n_segments, spline.theta0)
    e, g, h = (np.array(x) for x in f(spline.curvatures, k0, spline.lengths))
    ref_gg = oracle.gravity_gradient(spline.lengths, spline.curvatures, spline.theta0, MAT.q)
    ref_gh = oracle.gravity_hessian(spline.lengths, spline.curvatures, spline.theta0, MAT.q)
    elastic_g = MAT.EI * (spline.curvatures - k0) * spline.lengths
    assert oracle.relative_error(g.ravel() - elastic_g, ref_gg) < 1e-11
    assert oracle.relative_error(h - np.diag(MAT.EI * spline.lengths), ref_gh) < 1e-11


def _ordinary_rod(seed, n=6):
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.1, 0.5, n)
    phi = rng.choice([-1, 1], n) * rng.uniform(0.05, 2.5, n)
    return rodopt.ArcSpline(lengths, phi / lengths, theta0=rng.uniform(-3, 3))


def _fd_hessian(spline, k0, h=1e-5):
    n = spline.n_segments
    out = np.empty((n, n))
    for j in range(n):
        step = np.zeros(n)
        step[j] = h
        plus = energy.gradient(spline.with_curvatures(spline.curvatures + step), k0, MAT)
        minus = energy.gradient(spline.with_curvatures(spline.curvatures - step), k0, MAT)
        out[:, j] = (plus - minus) / (2 * h)
    return out


@pytest.mark.parametrize("seed", range(4))
def test_ad_paper_and_finite_differences_agree(seed):
    """Away from k = 0 (|k l| >= 0.05): CasADi AD, the supplement, and FD agree to 1e-8."""
    spline = _ordinary_rod(seed)
    k0 = rest_of(spline, seed)
    f = _casadi_functions(spline.n_segments, spline.theta0)
    _, g_ad, h_ad = (np.array(x) for x in f(spline.curvatures, k0, spline.lengths))
    h_paper = paper.hessian(spline, MAT)
    h_fd = _fd_hessian(spline, k0)
    scale = np.abs(h_ad).max()
    assert np.abs(h_ad - h_paper).max() <= 1e-8 * scale
    assert np.abs(h_ad - h_fd).max() <= 1e-8 * scale
    g_paper = paper.gradient(spline, k0, MAT)
    assert np.abs(g_ad.ravel() - g_paper).max() <= 1e-8 * np.abs(g_paper).max()
    np.testing.assert_allclose(paper.rest_curvatures(spline, MAT),
                               energy.equilibrium_rest_curvatures(spline, MAT.EI, MAT.q),
                               rtol=1e-8, atol=1e-8 * np.abs(spline.curvatures).max())


def test_paper_formulas_break_down_at_zero_curvature():
    spline = rodopt.ArcSpline([0.3, 0.4], [0.0, 1.0])
    assert np.isnan(paper.hessian(spline, MAT)).any()
    assert np.isfinite(energy.hessian(spline, MAT)).all()


def test_gradient_matches_finite_differences_of_energy():
    spline = mixed_rod(3)
    k0 = rest_of(spline, 3)
    h = 1e-6
    fd = []
    for j in range(spline.n_segments):
        step = np.zeros(spline.n_segments)
        step[j] = h
        fd.append((energy.potential(spline.with_curvatures(spline.curvatures + step), k0, MAT)
                   - energy.potential(spline.with_curvatures(spline.curvatures - step), k0, MAT)) / (2 * h))
    g = energy.gradient(spline, k0, MAT)
    assert np.abs(g - fd).max() <= 1e-7 * np.abs(g).max()


def test_hessian_is_symmetric_and_independent_of_rest_curvatures():
    spline = mixed_rod(5)
    f = _casadi_functions(spline.n_segments, spline.theta0)
    h1 = np.array(f(spline.curvatures, np.zeros(spline.n_segments), spline.lengths)[2])
    h2 = np.array(f(spline.curvatures, rest_of(spline, 7) * 50, spline.lengths)[2])
    np.testing.assert_array_equal(h1, h2)
    h = energy.hessian(spline, MAT)
    np.testing.assert_array_equal(h, h.T)
    np.testing.assert_allclose(h1, h, rtol=0, atol=1e-13 * np.abs(h).max())


def test_node_angle_hessian_is_tridiagonal_and_congruent():
    spline = mixed_rod(6, n=9)
    n = spline.n_segments
    theta = ca.SX.sym("theta", n)
    angles = ca.vertcat(spline.theta0, theta)
    k0 = rest_of(spline, 6)
    e = energy.potential_angles(spline.lengths, angles, k0, MAT.EI, MAT.q)
    h_sym = ca.hessian(e, theta)[0]
    band = np.abs(np.subtract.outer(np.arange(n), np.arange(n))) <= 1
    pattern = np.array(h_sym.sparsity())
    assert not pattern[~band].any(), "node-angle Hessian must be tridiagonal"
    h_ad = np.array(ca.Function("h", [theta], [h_sym])(spline.angles()[1:]))
    diag, off = energy.hessian_angles(spline.lengths, spline.angles(), MAT.EI, MAT.q)
    h_tri = rodopt.tridiagonal.to_dense(diag, off)
    np.testing.assert_allclose(h_ad, h_tri, rtol=0, atol=1e-13 * np.abs(h_tri).max())
    m = energy.curvature_map(spline.lengths)
    h_k = energy.hessian(spline, MAT)
    np.testing.assert_allclose(m.T @ h_tri @ m, h_k, rtol=0, atol=1e-12 * np.abs(h_k).max())
    np.testing.assert_allclose(energy.hessian_to_curvatures(spline.lengths, diag, off), h_k,
                               rtol=0, atol=1e-12 * np.abs(h_k).max())
    # same inertia (Sylvester) in both coordinates
    assert (np.linalg.eigvalsh(h_tri) < 0).sum() == (np.linalg.eigvalsh(h_k) < 0).sum()


def test_linear_map_between_coordinates_round_trips():
    spline = mixed_rod(8)
    m = energy.curvature_map(spline.lengths)
    np.testing.assert_allclose(spline.theta0 + m @ spline.curvatures, spline.angles()[1:], rtol=1e-14, atol=1e-14)
    k_back = energy.curvatures_from_angles(spline.lengths, spline.angles())
    np.testing.assert_allclose(k_back * spline.lengths, spline.turning, rtol=0, atol=1e-15)
    g_theta = energy.gradient_angles(spline.lengths, spline.angles(), rest_of(spline, 8), MAT.EI, MAT.q)
    np.testing.assert_allclose(energy.gradient_to_curvatures(spline.lengths, g_theta),
                               energy.gradient(spline, rest_of(spline, 8), MAT),
                               rtol=0, atol=1e-13 * np.abs(g_theta).max())


def test_energy_is_invariant_under_moving_the_origin():
    spline = mixed_rod(9)
    moved = rodopt.ArcSpline(spline.lengths, spline.curvatures, spline.theta0, spline.origin + [3.0, -7.5])
    k0 = rest_of(spline, 9)
    assert energy.potential(moved, k0, MAT) == energy.potential(spline, k0, MAT)
    np.testing.assert_array_equal(energy.gradient(moved, k0, MAT), energy.gradient(spline, k0, MAT))


def test_gravity_energy_is_the_weight_potential():
    """E_g = q int (y(s) - y(0)) ds: check against a fine quadrature of the node heights."""
    spline = rodopt.ArcSpline([0.4, 0.3, 0.5], [2.0, -1.0, 0.0], theta0=0.3)
    s = np.linspace(0.0, spline.length, 200001)
    y = spline.evaluate(s)[0][:, 1] - spline.origin[1]
    integral = np.sum((y[1:] + y[:-1]) * np.diff(s)) / 2
    g_only = rodopt.Material(EI=1.0, rhoS=1.0, g=1.0)
    e = energy.potential(spline, spline.curvatures, g_only)
    assert abs(e - integral) < 1e-9


@pytest.mark.parametrize("n", [500, 2000])
def test_casadi_gradient_graph_grows_linearly(n):
    """The symbolic gradient (suffix sums) has O(N) nodes, not O(N^2)."""
    sizes = []
    for size in (n, 2 * n):
        k, k0 = ca.SX.sym("k", size), ca.SX.sym("k0", size)
        g = energy.gradient_curvatures_expr(k, k0, np.full(size, 0.01), 0.0, MAT.EI, MAT.q)
        sizes.append(ca.Function("g", [k, k0], [g]).n_instructions())
    assert sizes[1] < 2.2 * sizes[0]


def test_closed_form_rest_curvatures_make_the_gradient_vanish():
    spline = mixed_rod(11)
    k0 = energy.equilibrium_rest_curvatures(spline, MAT.EI, MAT.q)
    g = energy.gradient(spline, k0, MAT)
    assert np.abs(g).max() <= 1e-14 * MAT.q * spline.length**2


def test_rest_curvatures_of_angles_is_the_closed_form(wave, stem, material):
    for spline in (wave(), stem, wave(5, nonuniform=True)):
        a = equilibrium_rest_curvatures(spline, material.EI, material.q)
        b = energy.rest_curvatures_of_angles(spline.lengths, spline.angles(), material.EI, material.q)
        assert np.max(np.abs(a - b)) <= 1e-13 * (1 + np.max(np.abs(a)))


def test_energy_rejects_mismatched_rest_curvatures_and_missing_stiffness():
    spline = rodopt.ArcSpline([1.0, 2.0], [0.0, 1.0])
    with pytest.raises(rodopt.InputError, match=r"rest_curvatures: expected shape \(2,\), got \(3,\)"):
        energy.potential(spline, [0.0, 0.0, 0.0], MAT)
    with pytest.raises(rodopt.InputError, match="material.EI"):
        energy.gradient(spline, [0.0, 0.0], rodopt.Material(EI=None, rhoS=1.0))
    with pytest.raises(ValueError):  # every input error is a ValueError too
        energy.hessian(spline, "steel")


# ---------------------------------------------------------------------------
# tridiagonal solves


def test_ldl_pivots_match_leading_minors():
    rng = np.random.default_rng(5)
    diag, off = rng.uniform(1, 3, 8), rng.uniform(-1, 1, 7)
    dense = rodopt.tridiagonal.to_dense(diag, off)
    minors = [np.linalg.det(dense[:j, :j]) for j in range(1, 9)]
    expect = np.array(minors) / np.concatenate(([1.0], minors[:-1]))
    np.testing.assert_allclose(ldl_pivots(diag, off), expect, rtol=1e-12)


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


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 16, 33, 100])
def test_cyclic_reduction_matches_dense_solve(n):
    rng = np.random.default_rng(n)
    sub, sup = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    diag = 2.0 + rng.uniform(0, 1, n)
    rhs = rng.normal(size=n)
    dense = np.diag(diag) + np.diag(sub[1:], -1) + np.diag(sup[:-1], 1)
    np.testing.assert_allclose(solve_tridiagonal(sub, diag, sup, rhs), np.linalg.solve(dense, rhs),
                               rtol=1e-12, atol=1e-13)
