"""Stress cases for the core numerics and the solvers: extreme turning, lengths over decades,
large N, stiffness over twelve decades, stiffness within 1e-6 of critical, noisy sketches and
real strokes, nearly coincident gates.

Each case compares against a reference that is exact for its geometry (mpmath quadrature,
or a closed form of the continuum that the super-circle matches exactly) or independent of
the code it checks, and requires finite output; where a solver may fail it must raise a
RodoptError: none may return NaN or a wrong answer silently. (The slowest sweeps are in
``rodopt bench``.)
"""

import numpy as np
import pytest

import rodopt
from rodopt import energy
from rodopt.bench import reference as ground_truth
from rodopt.energy import equilibrium_rest_curvatures
from rodopt.errors import RodoptError
from rodopt.statics.stability import critical_stiffness, stability_report as stability

from rodopt.bench import oracle


MAT = rodopt.Material(EI=1.0, rhoS=1.0, g=1.0)       # q = 1: EI in units of q L^3 for L = 1


def oracle_rest_curvatures(spline, EI, q):
    grad = oracle.gravity_gradient(spline.lengths, spline.curvatures, spline.theta0, q)
    return spline.curvatures + np.array([float(g) for g in grad]) / (EI * spline.lengths)


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)))


def finite_result(res):
    assert np.all(np.isfinite(res.rest_curvatures))
    assert np.all(np.isfinite(res.equilibrium.nodes()))
    assert np.isfinite(res.critical_stiffness) and np.isfinite(res.min_eigenvalue)


# ---------------------------------------------------------------------------
# turning per arc from 0 to 2 pi


@pytest.mark.parametrize("phi", [0.0, 1e-16, 1e-12, 1e-8, 1e-4, 1e-1, 1.0, 2 * np.pi - 1e-6, 2 * np.pi,
                                 2 * np.pi + 1e-6, -2 * np.pi])
def test_single_turning_value_against_oracle(phi):
    lengths = np.array([0.4, 0.35, 0.25])
    spline = rodopt.ArcSpline(lengths, np.full(3, phi) / lengths, theta0=-1.1)
    ref_g = oracle.gravity_gradient(spline.lengths, spline.curvatures, spline.theta0, MAT.q)
    ref_h = oracle.gravity_hessian(spline.lengths, spline.curvatures, spline.theta0, MAT.q)
    assert oracle.relative_error(energy.gravity_gradient(spline, MAT.q), ref_g) < 1e-13
    assert oracle.relative_error(energy.gravity_hessian(spline, MAT.q), ref_h) < 1e-13


def _split_quadrature_gradient(lengths, curvatures, theta0, q, dps=40):
    """dE_g/dk by tanh-sinh quadrature on pieces of at most a radian of each arc."""
    import mpmath as mp
    with mp.workdps(dps):
        arcs = oracle._arcs(lengths, curvatures, theta0)
        first, second = [], []
        for l, k, th, a in arcs:
            n = int(abs(k * l)) + 2
            pieces = [l * i / n for i in range(n + 1)]
            first.append(mp.quad(lambda u: (a - u) * mp.cos(th + k * u), pieces))
            second.append(mp.quad(lambda u: u * (a - u) * mp.cos(th + k * u), pieces))
        return [q * (second[j] + arcs[j][0] * mp.fsum(first[j + 1:])) for j in range(len(arcs))]


@pytest.mark.parametrize("turning", [(300.0, -120.0, 0.5, 1e-9), (-40.0, 2 * np.pi, 0.0, 7.0)])
def test_gravity_gradient_of_coiled_arcs(turning):
    """Arcs turning hundreds of radians (a soft rod's coils): the closed-form oracle agrees
    with quadrature on pieces of a radian, and rodopt's gradient with both."""
    lengths = np.random.default_rng(3).uniform(0.1, 0.4, 4)
    spline = rodopt.ArcSpline(lengths, np.array(turning) / lengths, theta0=0.7)
    ref = _split_quadrature_gradient(lengths, spline.curvatures, 0.7, 2.0)
    closed = oracle.gravity_gradient_coiled(lengths, spline.curvatures, 0.7, 2.0)
    assert max(abs((c - r) / r) for c, r in zip(closed, ref)) < 1e-30
    assert oracle.relative_error(energy.gravity_gradient(spline, 2.0), ref) < 1e-12


@pytest.mark.parametrize("phi", [0.0, 1e-16, 1e-12, 1e-8, 1e-4, 1e-1, 1.0, 2 * np.pi - 1e-6, 2 * np.pi])
def test_inverse_statics_at_extreme_turning_against_oracle(phi):
    lengths = np.array([0.2, 0.15, 0.25, 0.1, 0.3])
    spline = rodopt.ArcSpline(lengths, np.full(5, phi) / lengths, theta0=-1.1)
    mat = MAT.with_EI(10.0)
    ref = oracle_rest_curvatures(spline, mat.EI, mat.q)
    closed = rodopt.inverse_statics(spline, mat)
    assert rel(closed.rest_curvatures, ref) < 1e-13
    assert closed.stable
    back = rodopt.forward_statics(lengths, closed.rest_curvatures, mat, spline.theta0)
    assert np.max(np.abs(back.nodes() - spline.nodes())) < 1e-12
    for res in (rodopt.inverse_statics(spline, mat, method="nlp-angles"),
                rodopt.inverse_statics(spline, mat, method="scipy")):
        finite_result(res)
        assert rel(res.rest_curvatures, ref) < 1e-12
        assert res.shape_error < 1e-12


# ---------------------------------------------------------------------------
# lengths spanning six decades, and large N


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


def test_lengths_over_six_decades():
    lengths = np.array([1e-6, 1.0, 3e-5, 0.2, 1e-3, 2e-6, 0.05])
    spline = rodopt.ArcSpline(lengths, np.array([3e5, 0.7, -2e4, 1e-9, 0.0, -1e6, 2.0]), theta0=0.9)
    mat = MAT.with_EI(5.0)
    ref = oracle_rest_curvatures(spline, mat.EI, mat.q)
    res = rodopt.inverse_statics(spline, mat)
    # entry-wise against each arc's own scale: |k0_j - ref_j| <= 1e-12 (|k_j| + q L^2 / EI)
    scale = np.abs(spline.curvatures) + mat.q * spline.length**2 / mat.EI
    assert np.all(np.abs(res.rest_curvatures - ref) <= 1e-12 * scale)
    back = rodopt.forward_statics(lengths, res.rest_curvatures, mat, spline.theta0, initial=spline)
    assert np.max(np.abs(back.nodes() - spline.nodes())) < 1e-12 * spline.length
    res = rodopt.inverse_statics(spline, mat, method="nlp-angles")
    finite_result(res)
    assert res.shape_error < 1e-9 * spline.length
    # SLSQP does not converge here (the rows scale with 1/l_j): it must say so
    with pytest.raises(rodopt.SolverError, match="SLSQP did not converge"):
        rodopt.inverse_statics(spline, mat, method="scipy", options=rodopt.SolverOptions(scipy_max_iter=200))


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


def test_straight_rod_with_lengths_over_decades_is_exact():
    rng = np.random.default_rng(3)
    lengths = 10.0 ** rng.uniform(-6, 0, 3000)
    rod = rodopt.ArcSpline(lengths / lengths.sum(), np.zeros(3000))
    exact = ground_truth.horizontal_rod_rest_curvatures(rod.lengths, MAT.EI, MAT.q)
    k0, report = rodopt.statics.stability.closed_form_with_stability(rod, MAT)
    assert rel(k0, exact) < 1e-12
    assert rel(rodopt.inverse_statics(rod, MAT).rest_curvatures, exact) < 1e-12
    assert np.isfinite(report.critical_stiffness)


def test_critical_stiffness_with_lengths_over_decades_against_dense():
    rng = np.random.default_rng(8)
    lengths = 10.0 ** rng.uniform(-6, 0, 400)
    spline = rodopt.ArcSpline(lengths / lengths.sum(), rng.normal(0, 2, 400), theta0=1.2)
    ref = -ground_truth.dense_min_eigenvalue(spline, MAT.q)
    assert rodopt.critical_stiffness(spline, 1.0, 1.0) == pytest.approx(ref, rel=1e-12)
    # the bisection reference on the node-angle pencil drifts with its conditioning
    g = rodopt.statics.stability.gravity_stiffness(spline, 1.0)
    bisected = ground_truth.bisection_min_eigenvalue(*g, *energy.elastic_stiffness(spline.lengths))
    assert -bisected == pytest.approx(ref, rel=1e-6)


def test_critical_stiffness_matches_dense_generalised_eigenproblem():
    scipy_linalg = pytest.importorskip("scipy.linalg")
    rng = np.random.default_rng(4)
    lengths = rng.uniform(0.01, 0.1, 30)
    spline = rodopt.ArcSpline(lengths, rng.normal(0, 5, 30), theta0=1.0)
    g_hess = energy.gravity_hessian(spline, MAT.q)
    mu = scipy_linalg.eigh(g_hess, np.diag(lengths), eigvals_only=True)[0]
    assert critical_stiffness(spline, 1.0, 1.0) == pytest.approx(max(0.0, -mu), rel=1e-10)


# ---------------------------------------------------------------------------
# stiffness over twelve decades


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


@pytest.mark.parametrize("scale", [1e-6, 1e-3, 1.0, 1e3, 1e6])
def test_closed_form_and_forward_statics_across_stiffness_decades(wave, scale):
    mat = MAT.with_EI(scale)
    rod = rodopt.ArcSpline(np.full(50, 0.02), np.zeros(50))
    exact = ground_truth.horizontal_rod_rest_curvatures(rod.lengths, mat.EI, mat.q)
    assert rel(rodopt.inverse_statics(rod, mat).rest_curvatures, exact) < 1e-12
    sketch = wave(40, origin=(0.0, 0.0))
    res = rodopt.inverse_statics(sketch, mat)
    finite_result(res)
    assert res.stats["relative_moment_residual"] < 1e-13
    # stability: EI_c does not depend on EI
    assert res.critical_stiffness == pytest.approx(rodopt.critical_stiffness(sketch, 1.0, 1.0), rel=1e-12)
    assert res.stable == (mat.EI > res.critical_stiffness)
    try:
        back = rodopt.forward_statics(sketch.lengths, res.rest_curvatures, mat, sketch.theta0)
    except RodoptError:
        return
    assert np.all(np.isfinite(back.nodes()))
    if res.stable and scale >= 1.0:
        assert np.max(np.abs(back.nodes() - sketch.nodes())) < 1e-10


def test_stiff_cantilever_matches_linear_beam_theory():
    # EI = 1e6 q L^3: tip deflection q L^4 / (8 EI), nonlinear corrections O(deflection^3)
    mat = MAT.with_EI(1e6)
    n = 400
    eq = rodopt.forward_statics(np.full(n, 1.0 / n), np.zeros(n), mat)
    tip = eq.nodes()[-1]
    assert tip[1] == pytest.approx(-1.0 / (8 * mat.EI), rel=1e-4)    # O(N^-2) discretisation


def test_soft_cantilever_hangs_down():
    mat = MAT.with_EI(1e-6)
    n = 200
    eq = rodopt.forward_statics(np.full(n, 1.0 / n), np.zeros(n), mat)
    assert np.all(np.isfinite(eq.nodes()))
    assert eq.nodes()[-1][1] < -0.9          # nearly vertical
    assert np.cos(eq.angles()[-1]) < 0.05


def test_hanging_rod_needs_no_stiffness():
    spline = rodopt.ArcSpline(np.full(50, 0.02), np.zeros(50), theta0=-np.pi / 2)
    assert critical_stiffness(spline, 1.0, 9.81) == 0.0
    report = stability(spline, rodopt.Material(EI=1e-12, rhoS=1.0))
    assert report.stable


@pytest.mark.parametrize("scale", [1e-6, 1e-3, 1e3, 1e6])
def test_bounded_solve_at_extreme_stiffness_answers_stable(wave, scale):
    """Rest bounds only: a stable answer exists at every stiffness, and auto returns one."""
    mat = MAT.with_EI(scale)
    sketch = wave(30, origin=(0.0, 0.0))
    k0 = equilibrium_rest_curvatures(sketch, mat.EI, mat.q)
    span = k0.max() - k0.min()
    bounds = (k0.min() + 0.1 * span, k0.max() - 0.1 * span)
    res = rodopt.inverse_statics(sketch, mat, rest_curvature_bounds=bounds)
    finite_result(res)
    assert res.stable and res.min_eigenvalue > 0
    assert np.all(res.rest_curvatures >= bounds[0]) and np.all(res.rest_curvatures <= bounds[1])
    sigma = mat.q * sketch.length**2 + mat.EI / sketch.length
    assert res.stats["moment_residual"] <= 1e-8 * sigma
    # never worse than the clipped closed form settled by forward statics (from the
    # sketch or from the rest shape: for the softest rod only the latter converges)
    base = np.inf
    for start in (sketch, None):
        try:
            settled = rodopt.forward_statics(sketch.lengths, np.clip(k0, *bounds), mat,
                                             sketch.theta0, initial=start)
        except RodoptError:
            continue
        base = min(base, np.sqrt(np.mean(np.sum((settled.nodes() - sketch.nodes()) ** 2, axis=1))))
    assert np.isfinite(base)
    assert res.stats["shape_rms"] <= base * (1 + 1e-9) + 1e-15


# ---------------------------------------------------------------------------
# stiffness within 1e-6 of critical


@pytest.mark.parametrize("offset", [-1e-6, 1e-6])
def test_stability_report_within_1e6_of_critical(offset):
    spline = rodopt.ArcSpline(np.full(200, 0.005), np.full(200, -1.5), theta0=0.2)
    ei_c = critical_stiffness(spline, 1.0, 1.0)
    report = stability(spline, rodopt.Material(EI=ei_c * (1 + offset), rhoS=1.0, g=1.0))
    assert report.stable == (offset > 0)
    assert np.sign(report.min_eigenvalue) == np.sign(offset)


@pytest.mark.parametrize("offset", [-1e-6, 1e-6])
def test_stiffness_within_1e6_of_critical(offset):
    sketch = rodopt.ArcSpline(np.full(200, 0.005), np.full(200, -1.5), theta0=0.2)
    ec = rodopt.critical_stiffness(sketch, 1.0, 1.0)
    assert ec == pytest.approx(-ground_truth.dense_min_eigenvalue(sketch, 1.0), rel=1e-12)
    mat = MAT.with_EI(ec * (1 + offset))
    res = rodopt.inverse_statics(sketch, mat)
    fast_k0, fast_report = rodopt.statics.stability.closed_form_with_stability(sketch, mat)
    assert res.stable == fast_report.stable == (offset > 0)
    assert np.sign(res.min_eigenvalue) == np.sign(offset)
    assert res.min_eigenvalue == pytest.approx(offset * ec, rel=1e-6)
    eq = rodopt.forward_statics(sketch.lengths, res.rest_curvatures, mat, sketch.theta0,
                                initial=sketch, full_output=True).equilibrium
    dist = np.max(np.abs(eq.nodes() - sketch.nodes()))
    if offset > 0:
        assert dist == 0.0            # the sketch is a (barely) stable equilibrium: Newton stays
    else:
        assert dist > 1e-3            # not a minimum: Newton leaves it for a stable equilibrium
        assert rodopt.stability_report(eq, mat).stable


# ---------------------------------------------------------------------------
# noisy sketches and real strokes


@pytest.mark.parametrize("sigma", [1e-4, 1e-3, 1e-2])
def test_fit_of_noisy_sketch_stays_near_the_clean_curve(sigma):
    t = np.linspace(-0.25 * np.pi, 0.75 * np.pi, 400)
    clean = np.column_stack((np.cos(t), 0.5 * np.sin(t)))
    noisy = clean + np.random.default_rng(1).normal(0.0, sigma, clean.shape)
    base = rodopt.fit_arcs(clean, segments=20)
    base_err = ground_truth.ellipse_distance(base.spline.sample(800)).max()
    res = rodopt.fit_arcs(noisy, segments=20)
    assert np.all(np.isfinite(res.spline.curvatures)) and np.all(res.spline.lengths > 0)
    err = ground_truth.ellipse_distance(res.spline.sample(800)).max()
    assert err <= base_err + 5 * sigma, (err, base_err)
    inv = rodopt.inverse_statics(res.spline, rodopt.Material(EI=1.0, rhoS=0.1))
    finite_result(inv)


def test_quickdraw_strokes_fit_and_statics_finite_or_raise(quickdraw_strokes):
    for name, stroke in quickdraw_strokes.items():
        points = stroke * [1, -1] / 256.0
        try:
            fit = rodopt.fit_arcs(points, segments=max(4, len(stroke) // 2))
        except RodoptError:
            continue
        assert np.all(np.isfinite(fit.spline.curvatures)) and np.all(fit.spline.lengths > 0), name
        mat = rodopt.Material(EI=1.0, rhoS=0.05)
        res = rodopt.inverse_statics(fit.spline, mat)
        finite_result(res)
        k0 = res.rest_curvatures
        span = max(np.ptp(k0), 1e-9)
        try:
            bounded = rodopt.inverse_statics(fit.spline, mat, rest_curvature_bounds=(
                k0.min() + 0.1 * span, k0.max() - 0.1 * span))
        except RodoptError:
            continue
        finite_result(bounded)


# ---------------------------------------------------------------------------
# nearly coincident gates


@pytest.mark.parametrize("gap", [1e-3, 1e-6, 1e-9, 1e-12])
def test_nearly_coincident_gates(gap):
    points, tangents = ground_truth.ellipse_gates(12)
    points = np.insert(points, 6, points[6] + gap * tangents[6], axis=0)
    tangents = np.insert(tangents, 6, tangents[6], axis=0)
    for kwargs in ({"tangents": tangents}, {"segments": 12}):
        res = rodopt.fit_arcs(points, **kwargs)
        assert np.all(np.isfinite(res.spline.curvatures)) and np.all(res.spline.lengths > 0)
        assert res.rms_error < 1e-2
        assert np.isfinite(res.max_error)


def test_coincident_gates_raise():
    points, tangents = ground_truth.ellipse_gates(12)
    points = np.insert(points, 6, points[6], axis=0)
    with pytest.raises(rodopt.InputError, match="distinct"):
        rodopt.fit_arcs(points, segments=12)
