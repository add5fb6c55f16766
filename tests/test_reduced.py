"""The ``nlp-reduced`` formulation (k0 eliminated, dense SQP) and the small-N dense eigenvalue."""

import numpy as np
import pytest
import scipy.linalg

import rodopt
from rodopt import energy
from rodopt.statics import eigen as fast_stability
from rodopt.statics import formulations as nlp
from rodopt.energy import equilibrium_rest_curvatures
from rodopt.errors import InfeasibleError, InputError, SolverError
from rodopt.energy import elastic_stiffness
from rodopt.statics.stability import gravity_stiffness

MAT = rodopt.Material(EI=0.5, rhoS=0.1)          # q = 0.981 N/m, L = 1 m


def wave(n=24, theta0=0.3, nonuniform=False):
    lengths = np.full(n, 1.0 / n)
    if nonuniform:
        lengths = np.random.default_rng(7).uniform(0.5, 1.5, n)
        lengths /= lengths.sum()
    mid = np.cumsum(lengths) - 0.5 * lengths
    return rodopt.ArcSpline(lengths, 1.5 * np.sin(3 * mid) + 0.5, theta0=theta0, origin=(0.2, -0.1))


def stem(n=20):
    """Upright stem bending over, with exactly straight arcs."""
    k = np.linspace(-2.0, 1.0, n)
    k[::5] = 0.0
    return rodopt.ArcSpline(np.full(n, 1.0 / n), k, theta0=np.pi / 2)


def bounds(spline, mat=MAT):
    k0 = equilibrium_rest_curvatures(spline, mat.EI, mat.q)
    k = spline.curvatures
    return {"rest": (k0.min() + 0.3, k0.max() - 0.3), "curvature": (k.min() + 0.2, k.max() - 0.3)}


CASES = {
    "rest": lambda b: dict(rest_curvature_bounds=b["rest"]),
    "curvature+smooth": lambda b: dict(curvature_bounds=b["curvature"], smoothness=1e-3),
    "both": lambda b: dict(rest_curvature_bounds=b["rest"], curvature_bounds=b["curvature"]),
    "plain-objective": lambda b: dict(rest_curvature_bounds=b["rest"], tangent_weight=0.0),
}
SKETCHES = {"wave": wave(), "nonuniform": wave(30, nonuniform=True), "stem": stem()}


@pytest.mark.parametrize("sketch", list(SKETCHES))
@pytest.mark.parametrize("case", list(CASES))
def test_reduced_agrees_with_nlp_angles(sketch, case):
    spline = SKETCHES[sketch]
    kw = CASES[case](bounds(spline))
    red = rodopt.inverse_statics(spline, MAT, method="nlp-reduced", **kw)
    ang = rodopt.inverse_statics(spline, MAT, method="nlp-angles", **kw)
    assert red.stats["method"] == "nlp-reduced" and red.stats["status"] == "Solve_Succeeded"
    assert np.max(np.abs(red.equilibrium.nodes() - ang.equilibrium.nodes())) <= 1e-6
    scale = 1.0 + np.max(np.abs(ang.rest_curvatures))
    assert np.max(np.abs(red.rest_curvatures - ang.rest_curvatures)) <= 1e-6 * scale
    # equal or better objective (both stop at their KKT tolerances)
    assert red.stats["objective"] <= ang.stats["objective"] * (1 + 1e-10)
    # the equilibrium is exact by construction; rest bounds hold exactly after the snap
    qL2 = MAT.q * spline.length**2
    assert red.stats["moment_residual"] <= 1e-13 * qL2
    if "rest_curvature_bounds" in kw:
        lo, hi = kw["rest_curvature_bounds"]
        assert np.all(red.rest_curvatures >= lo) and np.all(red.rest_curvatures <= hi)
        assert np.any(red.rest_curvatures == lo) or np.any(red.rest_curvatures == hi)
    if "curvature_bounds" in kw:
        lo, hi = kw["curvature_bounds"]
        k = red.equilibrium.curvatures
        assert np.all(k >= lo - 1e-13) and np.all(k <= hi + 1e-13)
    # round trip: forward statics from the returned shape stays there
    eq = red.equilibrium
    fw = rodopt.forward_statics(eq.lengths, red.rest_curvatures, MAT, eq.theta0, eq.origin,
                                initial=eq)
    assert np.max(np.linalg.norm(fw.nodes() - eq.nodes(), axis=1)) <= 1e-10


def test_reduced_objective_matches_scipy_at_its_best():
    """An independent solver (SLSQP with exact derivatives) finds no better point."""
    spline = wave(12)
    kw = dict(rest_curvature_bounds=bounds(spline)["rest"])
    red = rodopt.inverse_statics(spline, MAT, method="nlp-reduced", **kw)
    ref = rodopt.inverse_statics(spline, MAT, method="scipy", **kw)
    assert red.stats["objective"] <= ref.stats["objective"] * (1 + 1e-11)
    assert np.max(np.abs(red.equilibrium.nodes() - ref.equilibrium.nodes())) <= 1e-6


def test_auto_keeps_nlp_angles():
    """nlp-reduced is asked for by name only (it can find worse local optima)."""
    spline = wave(20)
    for extra in ({}, {"stability": "enforce"}):
        res = rodopt.inverse_statics(spline, MAT, rest_curvature_bounds=bounds(spline)["rest"], **extra)
        assert res.stats["method"] == "nlp-angles"


def test_explicit_reduced_reports_infeasibility_as_a_solver_failure():
    spline = rodopt.ArcSpline(np.full(12, 1 / 12), np.ones(12), theta0=0.3)
    kw = dict(rest_curvature_bounds=(5, 5), curvature_bounds=(-1, 1))
    with pytest.raises(InfeasibleError, match="nlp-angles: ipopt reports Infeasible_Problem_Detected"):
        rodopt.inverse_statics(spline, MAT.with_EI(50.0), **kw)
    # the SQP has no infeasibility detection: its failure is reported as such, never as a result
    with pytest.raises(SolverError, match="nlp-reduced: sqpmethod/qpoases did not converge"):
        rodopt.inverse_statics(spline, MAT.with_EI(50.0), method="nlp-reduced", **kw)


def test_reduced_refuses_stability_and_softest():
    spline = wave(10)
    with pytest.raises(InputError, match="method='nlp-reduced': supports stability='check' and "
                                         "stiffness='given' only, got stability='enforce'"):
        rodopt.inverse_statics(spline, MAT, method="nlp-reduced", stability="enforce",
                               rest_curvature_bounds=(0, 1))
    with pytest.raises(InputError, match="got stability='check', stiffness='softest'"):
        rodopt.inverse_statics(spline, MAT, method="nlp-reduced", stiffness="softest",
                               shape_tolerance=0.01)
    with pytest.raises(InputError, match="use method='nlp-angles'"):
        nlp.ReducedNLP(5, nlp.Flags(stability=True))


@pytest.mark.parametrize("n", [1, 2])
def test_reduced_one_and_two_arcs(n):
    spline = rodopt.ArcSpline(np.full(n, 1.0 / n), np.ones(n), theta0=0.3)
    k0 = rodopt.inverse_statics(spline, MAT).rest_curvatures
    kw = dict(rest_curvature_bounds=(None, k0.max() - 0.1))
    red, ang = (rodopt.inverse_statics(spline, MAT, method=m, **kw) for m in ("nlp-reduced", "nlp-angles"))
    np.testing.assert_allclose(red.rest_curvatures, ang.rest_curvatures, atol=1e-8)
    assert red.rest_curvatures.max() <= k0.max() - 0.1


def test_reduced_build_prints_nothing(capsys):
    form = nlp.ReducedNLP(7, nlp.Flags(curvature_bounds=True))     # a fresh build
    out = capsys.readouterr()
    assert form.dimensions() == (7, 14, 37)
    assert "qpOASES" not in out.out and "qpOASES" not in out.err


def test_rest_curvatures_of_angles_is_the_closed_form():
    for spline in (wave(), stem(), wave(5, nonuniform=True)):
        a = equilibrium_rest_curvatures(spline, MAT.EI, MAT.q)
        b = energy.rest_curvatures_of_angles(spline.lengths, spline.angles(), MAT.EI, MAT.q)
        assert np.max(np.abs(a - b)) <= 1e-13 * (1 + np.max(np.abs(a)))


# ---------------------------------------------------------------------------
# dense smallest eigenvalue (used up to DENSE_MAX_N arcs)

def _shape(n, seed, theta0=np.pi / 2):
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.5, 1.5, n)
    return rodopt.ArcSpline(lengths / lengths.sum(), 3 * rng.standard_normal(n), theta0=theta0)


@pytest.mark.parametrize("spline", [_shape(1, 0), _shape(2, 1), _shape(17, 2), _shape(64, 3, 0.2),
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


def test_dense_and_iterative_paths_meet_at_the_threshold():
    """The report switches method at DENSE_MAX_N; both sides agree with the dense reference."""
    for n in (fast_stability.DENSE_MAX_N, fast_stability.DENSE_MAX_N + 1):
        spline = _shape(n, 11)
        rep = rodopt.stability_report(spline, MAT)
        hk = energy.hessian(spline, MAT)
        lam = scipy.linalg.eigh(hk, np.diag(spline.lengths), eigvals_only=True)[0]
        assert rep.min_eigenvalue == pytest.approx(lam, rel=1e-10, abs=1e-12)


# ---------------------------------------------------------------------------
# the assembled derivatives against CasADi's AD of the same expressions

@pytest.mark.parametrize("n", [1, 2, 3, 9, 31])
@pytest.mark.parametrize("curvature_bounds", [False, True])
def test_structured_derivatives_equal_automatic_differentiation(n, curvature_bounds):
    import casadi as ca

    spline = wave(n, nonuniform=n > 3)
    k0 = equilibrium_rest_curvatures(spline, MAT.EI, MAT.q)
    data = nlp.ProblemData(lengths=spline.lengths, target=spline.nodes(),
                           target_angles=spline.angles(), theta0=spline.theta0, EI=MAT.EI,
                           q=MAT.q, rest_bounds=(np.full(n, k0.min()), np.full(n, k0.max())),
                           curvature_bounds=(np.full(n, -np.inf), np.full(n, np.inf)),
                           smoothness=0.37, tangent_weight=0.6)
    form = nlp.ReducedNLP(n, nlp.Flags(curvature_bounds=curvature_bounds))
    x, f, g = form._build()
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.numel())
    auto_hess = ca.Function("h", [x, form._p, lam_f, lam_g],
                            [ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0]])
    auto_jac = ca.Function("j", [x, form._p], [f, ca.gradient(f, x), g, ca.jacobian(g, x)])
    rng = np.random.default_rng(n)
    p = form._parameters(data)
    for _ in range(3):
        theta = spline.angles()[1:] + 0.3 * rng.standard_normal(n)
        lf, lg = rng.uniform(0.5, 2.0), rng.standard_normal(g.numel())
        mine = np.array(form._hess_lag(theta, p, lf, lg))
        ref = np.array(auto_hess(theta, p, lf, lg))
        assert np.max(np.abs(mine - ref)) <= 1e-13 * np.max(np.abs(ref))
        np.testing.assert_array_equal(mine, mine.T)
        for a, b in zip(form._jac_fg(theta, p), auto_jac(theta, p)):
            a, b = np.array(a), np.array(b)
            assert np.max(np.abs(a - b)) <= 1e-13 * max(np.max(np.abs(b)), 1e-300)


def test_hessian_cost_is_far_below_automatic_differentiation():
    form = nlp.ReducedNLP(30, nlp.Flags())
    assert form._hess_lag.n_instructions() < 30_000        # AD of |r|^2: ~148k


def test_reduced_solve_without_smoothness_warns_nothing(capfd):
    spline = wave(13)
    rodopt.inverse_statics(spline, MAT, method="nlp-reduced", rest_curvature_bounds=bounds(spline)["rest"])
    out = capfd.readouterr()
    assert "NaN" not in out.err and "WARNING" not in out.err and "qpOASES" not in out.out


def _soft_case(EI, frac=0.1):
    """Wave sketch with q = 1: at EI = 1e-6 q L^3 no solver converges (both raise)."""
    spline = wave(30)
    mat = rodopt.Material(EI=EI, rhoS=1.0, g=1.0)
    k0 = equilibrium_rest_curvatures(spline, mat.EI, mat.q)
    span = k0.max() - k0.min()
    return spline, mat, (k0.min() + frac * span, k0.max() - frac * span)


def test_a_failed_solve_does_not_poison_the_next():
    """qpOASES hot-starts across solves; after a failure the solver starts afresh."""
    spline, mat, b = _soft_case(1.0)
    first = rodopt.inverse_statics(spline, mat, method="nlp-reduced", rest_curvature_bounds=b)
    soft_spline, soft_mat, soft_b = _soft_case(1e-6)
    with pytest.raises(SolverError, match="nlp-reduced: sqpmethod/qpoases did not converge"):
        rodopt.inverse_statics(soft_spline, soft_mat, method="nlp-reduced", rest_curvature_bounds=soft_b)
    again = rodopt.inverse_statics(spline, mat, method="nlp-reduced", rest_curvature_bounds=b)
    assert again.stats["iterations"] == first.stats["iterations"]
    assert np.max(np.abs(again.equilibrium.nodes() - first.equilibrium.nodes())) <= 1e-13


def test_earlier_solves_change_a_single_optimum_only_at_rounding_level():
    """On the wave problem (one optimum); multimodal problems can land elsewhere (docs)."""
    spline = wave(24)

    def solve(EI, frac):
        mat = MAT.with_EI(EI)
        k0 = equilibrium_rest_curvatures(spline, mat.EI, mat.q)
        span = k0.max() - k0.min()
        return rodopt.inverse_statics(spline, mat, method="nlp-reduced",
                                      rest_curvature_bounds=(k0.min() + frac * span,
                                                             k0.max() - frac * span))

    a = solve(0.5, 0.1)
    for EI, frac in ((2.0, 0.3), (0.3, 0.05), (5.0, 0.4)):
        solve(EI, frac)
    b = solve(0.5, 0.1)
    assert np.max(np.abs(a.equilibrium.nodes() - b.equilibrium.nodes())) <= 1e-13
    assert np.max(np.abs(a.rest_curvatures - b.rest_curvatures)) <= 1e-11


# ---------------------------------------------------------------------------
# scales float64 cannot carry are refused with one clear message, never a wrong answer

@pytest.mark.parametrize("scale", [1e-300, 1e-200, 1e100, 1e150, 1e300])
def test_unrepresentable_scales_are_refused(scale):
    spline = rodopt.ArcSpline(np.full(8, 0.1 * scale), np.linspace(-2, 3, 8) / scale, theta0=0.5)
    mat = rodopt.Material(EI=1.0, rhoS=0.1)
    with pytest.raises(InputError, match="lengths, material: the stiffness scale EI/l_min = .* must "
                                         "stay below 1e\\+152"):
        rodopt.inverse_statics(spline, mat)
    with pytest.raises(InputError, match="lengths, material"):
        rodopt.forward_statics(spline.lengths, spline.curvatures, mat, 0.5)


@pytest.mark.parametrize("scale", [1e-300, 1e150, 1e300])
def test_stability_report_refuses_overflow(scale, recwarn):
    spline = rodopt.ArcSpline(np.full(8, 0.1 * scale), np.linspace(-2, 3, 8) / scale, theta0=0.5)
    with pytest.raises(InputError, match="lengths, material: the stiffness scale"):
        rodopt.stability_report(spline, rodopt.Material(EI=1.0, rhoS=0.1))
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


@pytest.mark.parametrize("scale", [1e-90, 1e-40, 1e50])
def test_extreme_but_representable_scales_agree_with_unit_scale(scale):
    """Lengths x s, curvatures / s, EI fixed, q x s^-3: the same dimensionless problem."""
    ref_spline = rodopt.ArcSpline(np.full(8, 0.1), np.linspace(-2, 3, 8), theta0=0.5)
    ref = rodopt.inverse_statics(ref_spline, rodopt.Material(EI=1.0, rhoS=0.1))
    spline = rodopt.ArcSpline(np.full(8, 0.1 * scale), np.linspace(-2, 3, 8) / scale, theta0=0.5)
    res = rodopt.inverse_statics(spline, rodopt.Material(EI=1.0, rhoS=0.1 / scale**3))
    np.testing.assert_allclose(res.rest_curvatures * scale, ref.rest_curvatures, rtol=1e-12)
    assert res.stable == ref.stable
    assert res.critical_stiffness == pytest.approx(ref.critical_stiffness, rel=1e-12)


def test_clear_solver_caches_forces_a_rebuild():
    spline = wave(11)
    kw = dict(rest_curvature_bounds=bounds(spline)["rest"])
    rodopt.inverse_statics(spline, MAT, **kw)
    assert rodopt.inverse_statics(spline, MAT, **kw).stats["build_time"] == 0.0
    assert rodopt.clear_solver_caches() >= 1
    assert rodopt.inverse_statics(spline, MAT, **kw).stats["build_time"] > 0.0


# ---------------------------------------------------------------------------
# review findings: solver noise after failures, per-side snapping, ratio check, CasADi errors

def test_failed_solves_in_a_row_print_nothing(capfd):
    spline = rodopt.ArcSpline(np.full(12, 1 / 12), np.ones(12), theta0=0.3)
    kw = dict(rest_curvature_bounds=(5, 5), curvature_bounds=(-1, 1), method="nlp-reduced")
    for _ in range(3):
        with pytest.raises(SolverError):
            rodopt.inverse_statics(spline, MAT.with_EI(50.0), **kw)
    good = wave(12)
    rodopt.inverse_statics(good, MAT, rest_curvature_bounds=bounds(good)["rest"], method="nlp-reduced")
    out = capfd.readouterr()
    assert "ERROR" not in out.out and "ERROR" not in out.err and "qpOASES" not in out.out


def test_snap_uses_each_bounds_own_allowance():
    from rodopt.statics.inverse import _snap

    n, L = 3, 1.0
    lo, hi = np.full(n, -1e9), np.full(n, 1.0)
    k0 = np.array([0.5, 1.0 + 5e-4, 1.0 + 5e-13])
    out = _snap(k0, (lo, hi), L)
    assert out[1] == 1.0 + 5e-4          # a real violation stays (and is reported)
    assert out[2] == 1.0                 # rounding is snapped
    # an infinite side has no allowance and does not remove the other's
    big = np.full(n, 1000.0)
    out = _snap(np.array([0.0, 1000.0 * (1 + 3e-15), 5.0]), (np.full(n, -np.inf), big), L)
    assert out[1] == 1000.0


def test_weight_to_stiffness_ratio_is_checked():
    spline = rodopt.ArcSpline(np.full(5, 0.2), np.ones(5), theta0=0.3)
    with pytest.raises(InputError, match="material: the weight-to-stiffness ratio q L\\^3/EI"):
        rodopt.inverse_statics(spline, rodopt.Material(EI=1e-300, rhoS=1.0))


def test_casadi_runtime_errors_become_solver_errors(monkeypatch):
    form = nlp.ReducedNLP(6, nlp.Flags())

    class Broken:
        def __call__(self, **kw):
            raise RuntimeError("Error in Function::call for 'x' [Sqpmethod]\nconic process failed")

    monkeypatch.setattr(form, "_solver", Broken())
    spline = wave(6)
    data = nlp.ProblemData(lengths=spline.lengths, target=spline.nodes(), target_angles=spline.angles(),
                           theta0=spline.theta0, EI=MAT.EI, q=MAT.q,
                           rest_bounds=(np.full(6, -1.0), np.full(6, 1.0)),
                           curvature_bounds=(np.full(6, -np.inf), np.full(6, np.inf)))
    with pytest.raises(SolverError, match="nlp-reduced: sqpmethod/qpoases stopped with an error: "
                                          "conic process failed"):
        form.solve(data, {"angles": spline.angles()})
