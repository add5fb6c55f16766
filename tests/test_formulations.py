"""The constrained inverse-statics transcriptions (statics.formulations): every formulation on
the same bounded problems and their agreement, the NLP dimensions and derivatives, and what is
particular to nlp-reduced (k0 eliminated, dense SQP) and to scipy."""

import itertools
import sys

import numpy as np
import pytest

import rodopt
from rodopt.statics import formulations as nlp
from rodopt.statics.formulations import ProblemData
from rodopt.statics.formulations import scipy as scipy_nlp
from rodopt.energy import equilibrium_rest_curvatures
from rodopt.errors import InfeasibleError, InputError, SolverError

FORMULATIONS = ("nlp-angles", "nlp-curvature")


def moment_scale(spline, mat):
    return mat.q * spline.length**2


# ---------------------------------------------------------------------------
# every formulation on the same bounded problems


CASES = {
    "rest": dict(rest_curvature_bounds="rest"),
    "curvature": dict(curvature_bounds="curvature"),
    "both+enforce": dict(rest_curvature_bounds="rest", curvature_bounds="curvature",
                         stability="enforce"),
    "unstable-enforce": dict(stability="enforce", smoothness=1e-3, EI=0.08),
}


def _solve_case(case, method, spline, material, clipped_bounds):
    kw = dict(CASES[case])
    mat = material.with_EI(kw.pop("EI", material.EI))
    b = clipped_bounds(spline, mat)
    for key in ("rest_curvature_bounds", "curvature_bounds"):
        if key in kw:
            kw[key] = b[kw[key]]
    return spline, mat, kw, rodopt.inverse_statics(spline, mat, method=method, **kw)


@pytest.fixture(scope="module")
def solved(wave, material, clipped_bounds):
    return {(case, m): _solve_case(case, m, wave(), material, clipped_bounds)
            for case in CASES for m in FORMULATIONS}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("method", FORMULATIONS)
def test_bounded_result_is_a_stable_equilibrium_within_bounds(solved, case, method):
    spline, mat, kw, res = solved[(case, method)]
    qL2 = moment_scale(spline, mat)
    assert res.stats["status"] == "Solve_Succeeded" and res.stats["method"] == method
    assert res.stats["nlp_moment_residual"] <= 1e-8 * qL2      # IPOPT's own answer
    assert res.stats["moment_residual"] <= 1e-10 * qL2         # after the k0 polish
    assert res.stats["polish_change"] <= 1e-7
    for key, values in (("rest_curvature_bounds", res.rest_curvatures),
                        ("curvature_bounds", res.equilibrium.curvatures)):
        if key in kw:
            lo, hi = kw[key]
            assert np.all(values >= lo - 1e-8) and np.all(values <= hi + 1e-8)
            assert np.any(np.isclose(values, lo, atol=1e-6) | np.isclose(values, hi, atol=1e-6))
    assert res.stable and res.shape_error > 1e-3
    if kw.get("stability") == "enforce":
        # stable with margin m: EI >= (1+m) EI_c, to solver tolerance
        assert mat.EI >= 1.01 * res.critical_stiffness * (1 - 1e-7)
    eq = res.equilibrium
    fw = rodopt.forward_statics(eq.lengths, res.rest_curvatures, mat, eq.theta0, eq.origin,
                                initial=eq)
    assert np.max(np.linalg.norm(fw.nodes() - eq.nodes(), axis=1)) <= 1e-8


@pytest.mark.parametrize("case", list(CASES))
def test_formulations_agree(solved, case):
    a, b = solved[(case, "nlp-angles")][3], solved[(case, "nlp-curvature")][3]
    assert np.max(np.abs(a.equilibrium.nodes() - b.equilibrium.nodes())) <= 1e-6
    scale = 1.0 + np.max(np.abs(a.rest_curvatures))
    assert np.max(np.abs(a.rest_curvatures - b.rest_curvatures)) <= 1e-6 * scale
    assert abs(a.stats["objective"] - b.stats["objective"]) <= 1e-9 * (1 + a.stats["objective"])


def test_nonuniform_lengths_formulations_agree(wave, material, clipped_bounds):
    spline = wave(30, nonuniform=True)
    res = [_solve_case("both+enforce", m, spline, material, clipped_bounds)[3] for m in FORMULATIONS]
    assert np.max(np.abs(res[0].equilibrium.nodes() - res[1].equilibrium.nodes())) <= 1e-6
    assert np.max(np.abs(res[0].rest_curvatures - res[1].rest_curvatures)) <= 1e-5


ALL_METHODS = ("nlp-angles", "nlp-curvature", "nlp-reduced", "scipy")


def test_every_formulation_agrees_on_the_same_problem(wave, material, clipped_bounds):
    """12-arc wave, rest curvatures bounded 0.3 inside the closed form's range (the upper
    bound is active): every formulation finds the same equilibrium, inside the bounds."""
    spline = wave(12)
    lo, hi = clipped_bounds(spline, material)["rest"]
    res = {m: rodopt.inverse_statics(spline, material, method=m, rest_curvature_bounds=(lo, hi))
           for m in ALL_METHODS}
    qL2 = material.q * spline.length**2
    for m, r in res.items():
        assert r.stats["method"] == m
        assert np.all(r.rest_curvatures >= lo) and np.all(r.rest_curvatures <= hi), m
        assert hi - np.max(r.rest_curvatures) <= 1e-12, m       # measured <= 2.0e-14
        assert r.residual <= 1e-13 * qL2, m                     # measured <= 1.1e-16 q L^2
    # measured, largest over the pairs (scipy/SLSQP against the three CasADi formulations,
    # which agree with each other to 1e-14 m): nodes 1.0e-11 m, rest curvatures 6.6e-11 and
    # objectives 5.4e-13 relative; the tolerances are about 10 times these
    for (a, ra), (b, rb) in itertools.combinations(res.items(), 2):
        nodes = np.max(np.linalg.norm(ra.equilibrium.nodes() - rb.equilibrium.nodes(), axis=1))
        assert nodes <= 1e-10, (a, b, nodes)
        rest = np.max(np.abs(ra.rest_curvatures - rb.rest_curvatures))
        assert rest <= 1e-9 * np.max(np.abs(rb.rest_curvatures)), (a, b, rest)
        objective = abs(ra.stats["objective"] - rb.stats["objective"])
        assert objective <= 5e-12 * rb.stats["objective"], (a, b, objective)


def test_every_formulation_agrees_with_the_closed_form_without_bounds(wave, material):
    """The same 12-arc wave without bounds: every formulation returns the closed form."""
    spline = wave(12)
    closed = rodopt.inverse_statics(spline, material, method="closed-form")
    qL2 = material.q * spline.length**2
    assert closed.stats["method"] == "closed-form" and closed.residual <= 1e-13 * qL2
    scale = np.max(np.abs(closed.rest_curvatures))
    # measured: nodes 0.0 (each NLP starts at the closed form and stops there), rest curvatures
    # 6.5e-16 relative, objectives 1.6e-32 (a sum of squared node distances: 1e-28 allows
    # 1e-14 m), residuals <= 5.9e-18 q L^2
    for m in ALL_METHODS:
        r = rodopt.inverse_statics(spline, material, method=m)
        assert r.stats["method"] == m
        nodes = np.max(np.linalg.norm(r.equilibrium.nodes() - closed.equilibrium.nodes(), axis=1))
        assert nodes <= 1e-12, (m, nodes)
        rest = np.max(np.abs(r.rest_curvatures - closed.rest_curvatures))
        assert rest <= 1e-14 * scale, (m, rest)
        assert 0.0 <= r.stats["objective"] <= 1e-28, m
        assert r.residual <= 1e-13 * qL2, m


def test_softest_with_shape_tolerance_formulations_agree(wave, material):
    spline = wave()
    kw = dict(stiffness="softest", rest_curvature_bounds=(-3, 3), shape_tolerance=0.01)
    exact = rodopt.inverse_statics(spline, material, stiffness="softest", rest_curvature_bounds=(-3, 3))
    res = [rodopt.inverse_statics(spline, material, method=m, **kw) for m in FORMULATIONS]
    for r in res:
        assert r.stable and r.stats["shape_rms"] <= 0.01 * (1 + 1e-7)
        assert r.material.EI < exact.material.EI           # softer by moving the shape
        assert np.all(np.abs(r.rest_curvatures) <= 3 + 1e-8)
    assert res[0].material.EI == pytest.approx(res[1].material.EI, rel=1e-6)
    assert np.max(np.abs(res[0].equilibrium.nodes() - res[1].equilibrium.nodes())) <= 1e-6


@pytest.mark.parametrize("n", [1, 2])
def test_one_and_two_arcs(material, n):
    """CasADi slices of length-1 vectors are 1x0: the builders must cope."""
    spline = rodopt.ArcSpline(np.full(n, 1.0 / n), np.ones(n), theta0=0.3)
    k0 = rodopt.inverse_statics(spline, material).rest_curvatures
    kw = dict(rest_curvature_bounds=(None, k0.max() - 0.1), stability="enforce")
    res = [rodopt.inverse_statics(spline, material, method=m, **kw) for m in FORMULATIONS]
    np.testing.assert_allclose(res[0].rest_curvatures, res[1].rest_curvatures, atol=1e-7)
    assert res[0].rest_curvatures.max() <= k0.max() - 0.1 + 1e-9 and res[0].stable
    soft = [rodopt.inverse_statics(spline, material, stiffness="softest", method=m, shape_tolerance=0.01,
                                   rest_curvature_bounds=(-3, 3)) for m in FORMULATIONS]
    assert soft[0].material.EI == pytest.approx(soft[1].material.EI, rel=1e-7)


@pytest.mark.parametrize("flags, expect_angles, expect_curv", [
    (nlp.Flags(), (4, 3, 0), (2, 1, 0)),
    (nlp.Flags(curvature_bounds=True), (4, 4, 0), (2, 1, 0)),
    (nlp.Flags(stability=True), (5, 4, 0), (3, 2, 0)),
    (nlp.Flags(stability=True, softest=True), (5, 4, 1), (3, 2, 1)),
    (nlp.Flags(stability=True, softest=True, shape_constraint=True, curvature_bounds=True),
     (5, 5, 1), (3, 2, 1)),
])
def test_nlp_dimensions(flags, expect_angles, expect_curv):
    n = 9
    for method, (per_x, per_g, extra) in (("nlp-angles", expect_angles),
                                          ("nlp-curvature", expect_curv)):
        form, _ = nlp.get_formulation(method, n, flags)
        shape_row = int(flags.softest and flags.shape_constraint)
        assert form.dimensions() == (per_x * n + extra, per_g * n + shape_row, 4 * n + 9)


# ---------------------------------------------------------------------------
# nlp-reduced


REDUCED_CASES = {
    "rest": lambda b: dict(rest_curvature_bounds=b["rest"]),
    "curvature+smooth": lambda b: dict(curvature_bounds=b["curvature"], smoothness=1e-3),
    "both": lambda b: dict(rest_curvature_bounds=b["rest"], curvature_bounds=b["curvature"]),
    "plain-objective": lambda b: dict(rest_curvature_bounds=b["rest"], tangent_weight=0.0),
}


@pytest.fixture(scope="module")
def sketches(wave, stem):
    return {"wave": wave(), "nonuniform": wave(30, nonuniform=True), "stem": stem}


@pytest.mark.parametrize("sketch", ["wave", "nonuniform", "stem"])
@pytest.mark.parametrize("case", list(REDUCED_CASES))
def test_reduced_agrees_with_nlp_angles(sketches, material, clipped_bounds, sketch, case):
    spline = sketches[sketch]
    kw = REDUCED_CASES[case](clipped_bounds(spline, material))
    red = rodopt.inverse_statics(spline, material, method="nlp-reduced", **kw)
    ang = rodopt.inverse_statics(spline, material, method="nlp-angles", **kw)
    assert red.stats["method"] == "nlp-reduced" and red.stats["status"] == "Solve_Succeeded"
    assert np.max(np.abs(red.equilibrium.nodes() - ang.equilibrium.nodes())) <= 1e-6
    scale = 1.0 + np.max(np.abs(ang.rest_curvatures))
    assert np.max(np.abs(red.rest_curvatures - ang.rest_curvatures)) <= 1e-6 * scale
    # equal or better objective (both stop at their KKT tolerances)
    assert red.stats["objective"] <= ang.stats["objective"] * (1 + 1e-10)
    # the equilibrium is exact by construction; rest bounds hold exactly after the snap
    qL2 = material.q * spline.length**2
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
    fw = rodopt.forward_statics(eq.lengths, red.rest_curvatures, material, eq.theta0, eq.origin,
                                initial=eq)
    assert np.max(np.linalg.norm(fw.nodes() - eq.nodes(), axis=1)) <= 1e-10


def test_reduced_objective_matches_scipy_at_its_best(wave, material, clipped_bounds):
    """An independent solver (SLSQP with exact derivatives) finds no better point."""
    spline = wave(12)
    kw = dict(rest_curvature_bounds=clipped_bounds(spline, material)["rest"])
    red = rodopt.inverse_statics(spline, material, method="nlp-reduced", **kw)
    ref = rodopt.inverse_statics(spline, material, method="scipy", **kw)
    assert red.stats["objective"] <= ref.stats["objective"] * (1 + 1e-11)
    assert np.max(np.abs(red.equilibrium.nodes() - ref.equilibrium.nodes())) <= 1e-6


def test_explicit_reduced_reports_infeasibility_as_a_solver_failure(material):
    spline = rodopt.ArcSpline(np.full(12, 1 / 12), np.ones(12), theta0=0.3)
    # a straight rod at 0.3 rad with a straight rest shape is no equilibrium, though within
    # the certificate's reach (acceptance.reachable_curvatures): the solvers find it out
    kw = dict(rest_curvature_bounds=(0, 0), curvature_bounds=(-1e-3, 1e-3))
    with pytest.raises(InfeasibleError, match="nlp-angles: ipopt reports Infeasible_Problem_Detected"):
        rodopt.inverse_statics(spline, material.with_EI(50.0), method="nlp-angles", **kw)
    # auto tries every candidate, then names the arcs and bounds in conflict
    with pytest.raises(InfeasibleError, match=r"curvature_bounds: no stable equilibrium .* "
                                              r"\(arc 0 needs k in \[-0.001, 0.001\]"):
        rodopt.inverse_statics(spline, material.with_EI(50.0), **kw)
    # the SQP has no infeasibility detection: its failure is reported as such, never as a result
    with pytest.raises(SolverError, match="nlp-reduced: sqpmethod/qpoases did not converge"):
        rodopt.inverse_statics(spline, material.with_EI(50.0), method="nlp-reduced", **kw)


def test_reduced_refuses_stability_and_softest(wave, material):
    spline = wave(10)
    with pytest.raises(InputError, match="method='nlp-reduced': supports stability='check' or "
                                         "'any' and stiffness='given' only, got "
                                         "stability='enforce'"):
        rodopt.inverse_statics(spline, material, method="nlp-reduced", stability="enforce",
                               rest_curvature_bounds=(0, 1))
    with pytest.raises(InputError, match="got stability='check', stiffness='softest'"):
        rodopt.inverse_statics(spline, material, method="nlp-reduced", stiffness="softest",
                               shape_tolerance=0.01)
    with pytest.raises(InputError, match="use method='nlp-angles'"):
        nlp.ReducedNLP(5, nlp.Flags(stability=True))


@pytest.mark.parametrize("n", [1, 2])
def test_reduced_one_and_two_arcs(material, n):
    spline = rodopt.ArcSpline(np.full(n, 1.0 / n), np.ones(n), theta0=0.3)
    k0 = rodopt.inverse_statics(spline, material).rest_curvatures
    kw = dict(rest_curvature_bounds=(None, k0.max() - 0.1))
    red, ang = (rodopt.inverse_statics(spline, material, method=m, **kw)
                for m in ("nlp-reduced", "nlp-angles"))
    np.testing.assert_allclose(red.rest_curvatures, ang.rest_curvatures, atol=1e-8)
    assert red.rest_curvatures.max() <= k0.max() - 0.1


def test_reduced_build_prints_nothing(capsys):
    form = nlp.ReducedNLP(7, nlp.Flags(curvature_bounds=True))     # a fresh build
    out = capsys.readouterr()
    assert form.dimensions() == (7, 14, 37)
    assert "qpOASES" not in out.out and "qpOASES" not in out.err


# the assembled derivatives against CasADi's AD of the same expressions


@pytest.mark.parametrize("n", [1, 2, 3, 9, 31])
@pytest.mark.parametrize("curvature_bounds", [False, True])
def test_structured_derivatives_equal_automatic_differentiation(wave, material, n, curvature_bounds):
    import casadi as ca

    spline = wave(n, nonuniform=n > 3)
    k0 = equilibrium_rest_curvatures(spline, material.EI, material.q)
    data = nlp.ProblemData(lengths=spline.lengths, target=spline.nodes(),
                           target_angles=spline.angles(), theta0=spline.theta0, EI=material.EI,
                           q=material.q, rest_bounds=(np.full(n, k0.min()), np.full(n, k0.max())),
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


def _derivative_case(wave, material, n, ratio, curvature):
    """A wave of ``n`` arcs, the material at ``EI = ratio q L^3`` (1e-4: k0 scaled, r > 1),
    its closed form and the NLPs' data (curvature bounds +-``curvature``)."""
    spline = wave(n, nonuniform=n > 3)
    mat = material.with_EI(ratio * material.q * spline.length**3)
    k0 = equilibrium_rest_curvatures(spline, mat.EI, mat.q)
    data = nlp.ProblemData(lengths=spline.lengths, target=spline.nodes(),
                           target_angles=spline.angles(), theta0=spline.theta0, EI=mat.EI,
                           q=mat.q, rest_bounds=(np.full(n, k0.min()), np.full(n, k0.max())),
                           curvature_bounds=(np.full(n, -curvature), np.full(n, curvature)),
                           smoothness=0.37, tangent_weight=0.6, margin=0.2)
    return spline, mat, k0, data


def _automatic_derivatives(form):
    """CasADi's AD of a formulation's own graph: ``(jac_g, full Hessian of the Lagrangian)``."""
    import casadi as ca

    x, p_sym, f, g = (form._recipe[1][key] for key in ("x", "p", "f", "g"))
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
    return (ca.Function("j", [x, p_sym], [g, ca.jacobian(g, x)]),
            ca.Function("h", [x, p_sym, lam_f, lam_g],
                        [ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0]]))


def _check_derivatives(form, wave, material, n, ratio, curvature, straight):
    """``form``'s assembled ``(jac_g, hess_lag)`` (upper triangle) against AD's of its own
    graph, to 1e-12 entry by entry (Hessian: of the largest in its row or column; Jacobian:
    in its row), at three points near the closed form of
    :func:`_derivative_case`'s wave (the third made straight by ``straight(x)``, in place;
    stability pivots kept away from 0, where the rows divide by them): both pairs."""
    import casadi as ca

    spline, mat, k0, data = _derivative_case(wave, material, n, ratio, curvature)
    auto_jac, auto_hess = _automatic_derivatives(form)
    jac_g, hess_lag = form._derivatives()
    rng = np.random.default_rng(n)
    p = form._parameters(data)
    start = {"angles": spline.angles(), "rest_curvatures": k0, "EI": mat.EI}
    x_sketch = form._start(data, start)
    pivots = form.layout.index("dhat") if "dhat" in form.layout else None
    for trial in range(3):
        x0 = x_sketch + 0.3 * rng.standard_normal(x_sketch.size)
        if trial == 2:
            straight(x0)
        if pivots is not None:
            x0[pivots::form._nb] = np.abs(x0[pivots::form._nb]) + 0.1
        lf, lg = rng.uniform(0.5, 2.0), rng.standard_normal(form.ng)
        upper = np.array(ca.densify(hess_lag(x0, p, lf, lg)))
        assert np.all(np.tril(upper, -1) == 0)
        mine = upper + np.triu(upper, 1).T
        ref = np.array(auto_hess(x0, p, lf, lg))
        # entry by entry, against the largest of its row and column: blocks of very
        # different scales (the smoothness block of a soft rod ~1e8, node angles ~1)
        size = np.maximum(np.abs(ref).max(axis=1)[:, None], np.abs(ref).max(axis=0)[None, :])
        assert np.all(np.abs(mine - ref) <= 1e-12 * size)
        for a, b in zip(jac_g(x0, p), auto_jac(x0, p)):
            a, b = np.array(ca.densify(a)), np.array(ca.densify(b))
            size = np.max(np.abs(b), axis=1, keepdims=True)        # per row
            assert np.all(np.abs(a - b) <= 1e-12 * np.maximum(size, 1e-300))
    return (jac_g, hess_lag), (auto_jac, auto_hess)


@pytest.mark.parametrize("n", [1, 2, 3, 9, 31])
@pytest.mark.parametrize("stability", [False, True])
@pytest.mark.parametrize("ratio", [0.3, 1e-4])
def test_curvature_derivatives_equal_automatic_differentiation(wave, material, n, stability, ratio):
    """nlp-curvature's Jacobian and Hessian, assembled from node angles, against CasADi's AD
    of its own (dense) graph; at straight arcs too (turning exactly 0)."""
    form = nlp.CurvatureNLP(n, nlp.Flags(stability=stability))

    def straight(x0):
        x0[0::form._nb][::2] = 0.0                  # every other arc straight

    _check_derivatives(form, wave, material, n, ratio, np.inf, straight)


@pytest.mark.parametrize("n", [1, 2, 3, 9, 31])
@pytest.mark.parametrize("stability", [False, True])
@pytest.mark.parametrize("curvature_bounds", [False, True])
@pytest.mark.parametrize("ratio", [0.3, 1e-4])
def test_angle_derivatives_equal_automatic_differentiation(wave, material, n, stability,
                                                           curvature_bounds, ratio):
    """nlp-angles' Jacobian and Hessian, assembled from the arcs' moments, against CasADi's
    AD of its own graph; with the pivot rows, the curvature rows, soft rods (k0 scaled), and
    at straight arcs (turning exactly 0: the moments' series)."""
    import casadi as ca

    form = nlp.AngleNLP(n, nlp.Flags(stability=stability, curvature_bounds=curvature_bounds))
    nb, theta0 = form._nb, wave(n).theta0

    def straight(x0):
        x0[1::nb] = theta0                          # every arc straight

    (jac_g, hess_lag), (auto_jac, auto_hess) = _check_derivatives(form, wave, material, n,
                                                                   ratio, 50.0, straight)
    # the band: no more structural nonzeros than AD's
    assert hess_lag.sparsity_out(0).nnz() <= ca.triu(auto_hess.sparsity_out(0)).nnz()
    assert jac_g.sparsity_out(1).nnz() <= auto_jac.sparsity_out(1).nnz()


def test_angle_derivatives_cost_far_less_than_automatic_differentiation():
    """The point of nlp-angles' assembled derivatives: AD differentiates the moments' series
    and closed branches once more per order (with the pivot rows: their fourth partials)."""
    form = nlp.AngleNLP(30, nlp.Flags(stability=True))
    auto = _automatic_derivatives(form)[1].expand()
    jac_g, hess_lag = form._derivatives()
    # (the assembled Hessian is an MX function: its scalar cost is that of its expansion)
    assert hess_lag.expand().n_instructions() < auto.n_instructions() / 4
    # and IPOPT is given them (the softest problem, EI a variable, keeps AD)
    assert form._solver.get_function("nlp_hess_l").name() == "hess_lag"
    assert form._solver.get_function("nlp_jac_g").name() == "jac_g"
    softest = nlp.AngleNLP(30, nlp.Flags(softest=True))
    assert softest._solver.get_function("nlp_hess_l").name() != "hess_lag"


def test_curvature_derivatives_cost_far_less_than_automatic_differentiation(material):
    """The point of the structured derivatives: the Hessian in O(N^2) instructions where
    CasADi's AD of the dense graph sweeps it once per variable."""
    form = nlp.CurvatureNLP(30, nlp.Flags(stability=True))
    auto = _automatic_derivatives(form)[1].expand()
    _, hess_lag = form._derivatives()
    assert hess_lag.n_instructions() < auto.n_instructions() / 3


def test_hessian_cost_is_far_below_automatic_differentiation():
    form = nlp.ReducedNLP(30, nlp.Flags())
    assert form._hess_lag.n_instructions() < 30_000        # AD of |r|^2: ~148k


# solver state across solves, and what it prints


def test_reduced_solve_without_smoothness_warns_nothing(wave, material, clipped_bounds, capfd):
    spline = wave(13)
    rodopt.inverse_statics(spline, material, method="nlp-reduced",
                           rest_curvature_bounds=clipped_bounds(spline, material)["rest"])
    out = capfd.readouterr()
    assert "NaN" not in out.err and "WARNING" not in out.err and "qpOASES" not in out.out


def _soft_case(wave, EI, frac=0.1):
    """Wave sketch with q = 1: at EI = 1e-6 q L^3 no solver converges (both raise)."""
    spline = wave(30)
    mat = rodopt.Material(EI=EI, rhoS=1.0, g=1.0)
    k0 = equilibrium_rest_curvatures(spline, mat.EI, mat.q)
    span = k0.max() - k0.min()
    return spline, mat, (k0.min() + frac * span, k0.max() - frac * span)


def test_a_failed_solve_does_not_poison_the_next(wave):
    """qpOASES hot-starts across solves; after a failure the solver starts afresh."""
    spline, mat, b = _soft_case(wave, 1.0)
    first = rodopt.inverse_statics(spline, mat, method="nlp-reduced", rest_curvature_bounds=b)
    soft_spline, soft_mat, soft_b = _soft_case(wave, 1e-6)
    with pytest.raises(SolverError, match="nlp-reduced: sqpmethod/qpoases did not converge"):
        rodopt.inverse_statics(soft_spline, soft_mat, method="nlp-reduced", rest_curvature_bounds=soft_b)
    again = rodopt.inverse_statics(spline, mat, method="nlp-reduced", rest_curvature_bounds=b)
    assert again.stats["iterations"] == first.stats["iterations"]
    assert np.max(np.abs(again.equilibrium.nodes() - first.equilibrium.nodes())) <= 1e-13


def test_earlier_solves_change_a_single_optimum_only_at_rounding_level(wave, material):
    """On the wave problem (one optimum); multimodal problems can land elsewhere (docs)."""
    spline = wave(24)

    def solve(EI, frac):
        mat = material.with_EI(EI)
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


def test_failed_solves_in_a_row_print_nothing(wave, material, clipped_bounds, capfd):
    spline = rodopt.ArcSpline(np.full(12, 1 / 12), np.ones(12), theta0=0.3)
    kw = dict(rest_curvature_bounds=(0, 0), curvature_bounds=(-1e-3, 1e-3), method="nlp-reduced")
    for _ in range(3):
        with pytest.raises(SolverError):
            rodopt.inverse_statics(spline, material.with_EI(50.0), **kw)
    good = wave(12)
    rodopt.inverse_statics(good, material, rest_curvature_bounds=clipped_bounds(good, material)["rest"],
                           method="nlp-reduced")
    out = capfd.readouterr()
    assert "ERROR" not in out.out and "ERROR" not in out.err and "qpOASES" not in out.out


def test_casadi_runtime_errors_become_solver_errors(wave, material, monkeypatch):
    form = nlp.ReducedNLP(6, nlp.Flags())

    class Broken:
        def __call__(self, **kw):
            raise RuntimeError("Error in Function::call for 'x' [Sqpmethod]\nconic process failed")

    monkeypatch.setattr(form, "_solver", Broken())
    spline = wave(6)
    data = nlp.ProblemData(lengths=spline.lengths, target=spline.nodes(), target_angles=spline.angles(),
                           theta0=spline.theta0, EI=material.EI, q=material.q,
                           rest_bounds=(np.full(6, -1.0), np.full(6, 1.0)),
                           curvature_bounds=(np.full(6, -np.inf), np.full(6, np.inf)))
    with pytest.raises(SolverError, match="nlp-reduced: sqpmethod/qpoases stopped with an error: "
                                          "conic process failed"):
        form.solve(data, {"angles": spline.angles()})


# ---------------------------------------------------------------------------
# scipy (SLSQP or trust-constr on the curvature formulation)


def test_scipy_missing_gives_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "scipy", None)
    with pytest.raises(rodopt.InputError, match="needs scipy"):
        scipy_nlp._scipy_optimize()


def test_scipy_derivatives_against_finite_differences(wave, material):
    n = 7
    spline = wave(n)
    inf = (np.full(n, -np.inf), np.full(n, np.inf))
    data = ProblemData(lengths=spline.lengths, target=spline.nodes(), target_angles=spline.angles(),
                       theta0=0.3, EI=material.EI, q=material.q, rest_bounds=inf, curvature_bounds=inf,
                       smoothness=0.3, tangent_weight=0.7)
    fun, hess, cons, jac, chess = scipy_nlp.ScipyCurvatureNLP(n)._functions(data)
    rng = np.random.default_rng(2)
    z = np.concatenate((spline.curvatures + rng.normal(0, 0.3, n),
                        equilibrium_rest_curvatures(spline, material.EI, material.q)))
    eye, h = np.eye(2 * n), 1e-6
    fd_grad = np.array([(fun(z + h * e)[0] - fun(z - h * e)[0]) / (2 * h) for e in eye])
    fd_hess = np.array([(fun(z + h * e)[1] - fun(z - h * e)[1]) / (2 * h) for e in eye])
    fd_jac = np.array([(cons(z + h * e) - cons(z - h * e)) / (2 * h) for e in eye]).T
    v = rng.normal(size=n)
    fd_chess = np.array([(jac(z + h * e) - jac(z - h * e)).T @ v / (2 * h) for e in eye])
    for exact, fd in ((fun(z)[1], fd_grad), (hess(z), fd_hess), (jac(z), fd_jac), (chess(z, v), fd_chess)):
        assert np.max(np.abs(exact - fd)) <= 1e-7 * np.max(np.abs(exact))


@pytest.mark.parametrize("solver", ["SLSQP", "trust-constr"])
def test_scipy_agrees_with_nlp_curvature_on_a_bounded_problem(wave, material, solver):
    spline = wave(12)
    k0 = equilibrium_rest_curvatures(spline, material.EI, material.q)
    kw = dict(rest_curvature_bounds=(k0.min() + 0.3, k0.max() - 0.3))
    ref = rodopt.inverse_statics(spline, material, method="nlp-curvature", **kw)
    res = rodopt.inverse_statics(spline, material, method="scipy", options=rodopt.SolverOptions(scipy_solver=solver), **kw)
    assert res.stats["method"] == "scipy" and res.stats["solver"] == f"scipy-{solver}"
    tol = 1e-6 if solver == "SLSQP" else 1e-3     # trust-constr stops early in the barrier
    assert res.stats["objective"] == pytest.approx(ref.stats["objective"], rel=tol)
    assert np.max(np.abs(res.equilibrium.nodes() - ref.equilibrium.nodes())) < 10 * tol
    assert res.stats["bound_violation"] < 1e-10
    assert res.residual <= 1e-10 * material.q
    assert res.stable == ref.stable


def test_scipy_without_bounds_returns_the_closed_form(wave, material):
    spline = wave(9)
    res = rodopt.inverse_statics(spline, material, method="scipy")
    np.testing.assert_allclose(res.rest_curvatures, equilibrium_rest_curvatures(spline, material.EI, material.q),
                               atol=1e-8)
    assert res.shape_error < 1e-8


def test_scipy_bad_input(wave, material):
    spline = wave(5)
    with pytest.raises(rodopt.InfeasibleError, match="exceeds"):
        rodopt.inverse_statics(spline, material, method="scipy", rest_curvature_bounds=(2.0, 1.0))
    with pytest.raises(rodopt.InputError, match="solver"):
        rodopt.SolverOptions(scipy_solver="nelder-mead")
    with pytest.raises(rodopt.InputError, match="EI"):
        rodopt.inverse_statics(spline, rodopt.Material(EI=None, rhoS=1.0), method="scipy")


class _ReportsInfeasible:
    """A compiled solver whose status says Infeasible_Problem_Detected, whatever it found."""

    def __init__(self, solver):
        self._solver = solver

    def __call__(self, **kw):
        return self._solver(**kw)

    def stats(self):
        return dict(self._solver.stats(), return_status="Infeasible_Problem_Detected",
                    success=False)


@pytest.mark.parametrize("method", FORMULATIONS)
def test_infeasibility_is_proof_only_where_bounds_can_conflict(material, method, monkeypatch):
    """With rest-curvature bounds alone every admissible k0 has equilibria, so IPOPT's
    Infeasible_Problem_Detected is a local verdict (it came after 177 to 484 iterations on
    soft battery problems): SolverError. With curvature bounds (nlp-curvature's are variable
    bounds, no flag) it is InfeasibleError, as before."""
    spline = rodopt.ArcSpline(np.full(10, 0.1), np.ones(10), theta0=0.3)
    for flags, kw, error in (
            (nlp.Flags(), dict(rest_curvature_bounds=(-0.5, 0.5)), SolverError),
            (nlp.Flags(curvature_bounds=True),
             dict(rest_curvature_bounds=(-0.5, 0.5), curvature_bounds=(-3.0, 3.0)),
             InfeasibleError)):
        form, _ = nlp.get_formulation(method, 10, flags)
        monkeypatch.setattr(form, "_solver", _ReportsInfeasible(form._solver))
        match = ("a local infeasibility" if error is SolverError else "admit no equilibrium")
        with pytest.raises(error, match=match) as info:
            rodopt.inverse_statics(spline, material, method=method, **kw)
        assert type(info.value) is error
        monkeypatch.undo()
