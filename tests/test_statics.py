"""Inverse and forward statics: closed form, NLP formulations, softest stiffness, errors."""

import numpy as np
import pytest

import rodopt
from rodopt.statics import formulations as nlp
from rodopt.energy import equilibrium_rest_curvatures, potential
from rodopt.errors import InfeasibleError, InputError, RodoptError, SolverError

FORMULATIONS = ("nlp-angles", "nlp-curvature")


def wave(n=24, theta0=0.3, nonuniform=False):
    """A sketch of unit length: curvature 1.5 sin(3 s) + 0.5."""
    lengths = np.full(n, 1.0 / n)
    if nonuniform:
        rng = np.random.default_rng(7)
        lengths = rng.uniform(0.5, 1.5, n)
        lengths /= lengths.sum()
    mid = np.cumsum(lengths) - 0.5 * lengths
    return rodopt.ArcSpline(lengths, 1.5 * np.sin(3 * mid) + 0.5, theta0=theta0, origin=(0.2, -0.1))


def stem(n=20):
    """An upright stem bending over, with straight arcs in it (k = 0 exactly)."""
    lengths = np.full(n, 1.0 / n)
    k = np.linspace(-2.0, 1.0, n)
    k[::5] = 0.0
    return rodopt.ArcSpline(lengths, k, theta0=np.pi / 2)


MAT = rodopt.Material(EI=0.5, rhoS=0.1)          # q = 0.981 N/m, L = 1 m


def moment_scale(spline, mat):
    return mat.q * spline.length**2


# ---------------------------------------------------------------------------
# closed form and round trips

@pytest.mark.parametrize("spline", [wave(), wave(200, nonuniform=True), stem(),
                                    wave(7, theta0=-2.0)], ids=["wave", "nonuniform", "stem", "short"])
@pytest.mark.parametrize("EI", [0.5, 5.0])
def test_closed_form_round_trip(spline, EI):
    mat = MAT.with_EI(EI)
    res = rodopt.inverse_statics(spline, mat)
    assert res.stats["method"] == "closed-form" and res.stats["build_time"] == 0.0
    assert res.equilibrium == spline and res.shape_error == 0.0
    L = spline.length
    assert res.residual <= 1e-10 * mat.q * L**2
    assert res.stats["moment_residual"] <= 1e-10 * mat.q * L**2
    np.testing.assert_array_equal(res.rest_curvatures,
                                  equilibrium_rest_curvatures(spline, EI, mat.q))
    if res.stable:
        fw = rodopt.forward_statics(spline.lengths, res.rest_curvatures, mat,
                                    spline.theta0, spline.origin)
        assert np.max(np.linalg.norm(fw.nodes() - spline.nodes(), axis=1)) <= 1e-8 * L


def test_closed_form_residual_against_finite_differences():
    spline, mat = wave(), MAT
    k0 = rodopt.inverse_statics(spline, mat).rest_curvatures
    h = 1e-6
    for j in (0, 7, 23):
        dk = np.zeros(spline.n_segments)
        dk[j] = h
        up = potential(spline.with_curvatures(spline.curvatures + dk), k0, mat)
        down = potential(spline.with_curvatures(spline.curvatures - dk), k0, mat)
        # an equilibrium: the central difference is O(h^2) of the energy scale
        assert abs(up - down) / (2 * h) <= 1e-8 * mat.q


def test_forward_statics_is_a_minimum():
    spline, mat = wave(), MAT
    k0 = rodopt.inverse_statics(spline, mat).rest_curvatures
    out = rodopt.forward_statics(spline.lengths, k0 + 0.3, mat, spline.theta0)
    e0 = potential(out, k0 + 0.3, mat)
    rng = np.random.default_rng(1)
    for _ in range(5):
        dk = 1e-3 * rng.standard_normal(spline.n_segments)
        assert potential(out.with_curvatures(out.curvatures + dk), k0 + 0.3, mat) > e0
    assert rodopt.stability_report(out, mat).stable


def test_forward_statics_leaves_a_saddle():
    """Upright straight column below the Greenhill load: an exact, unstable equilibrium."""
    n = 30
    up = rodopt.ArcSpline(np.full(n, 1.0 / n), np.zeros(n), theta0=np.pi / 2)
    ec = rodopt.critical_stiffness(up, 1.0, 1.0)
    mat = rodopt.Material(EI=0.5 * ec, rhoS=1.0, g=1.0)
    fw = rodopt.forward_statics(up.lengths, np.zeros(n), mat, np.pi / 2, initial=up,
                                full_output=True)
    out, info = fw.equilibrium, fw.stats
    assert info["saddle_escapes"] >= 1
    assert rodopt.stability_report(out, mat).stable
    assert out.nodes()[-1, 1] < 0.9          # it buckled
    # above the critical stiffness the column is a stable equilibrium and stays
    stiff = mat.with_EI(1.5 * ec)
    same = rodopt.forward_statics(up.lengths, np.zeros(n), stiff, np.pi / 2, initial=up)
    assert np.max(np.abs(same.nodes() - up.nodes())) <= 1e-12


def test_forward_statics_soft_heavy_spring():
    n = 30
    mat = rodopt.Material(EI=0.01, rhoS=1.0)
    fw = rodopt.forward_statics(np.full(n, 1.0 / n), np.full(n, 6.0), mat, full_output=True)
    out, info = fw.equilibrium, fw.stats
    assert info["shifts"] > 0 and info["relative_residual"] <= 1e-12
    assert rodopt.stability_report(out, mat).stable


def test_forward_statics_errors():
    mat = MAT
    with pytest.raises(InputError, match="lengths: expected at least 1 entries"):
        rodopt.forward_statics([], [], mat)
    with pytest.raises(InputError, match=r"rest_curvatures: expected shape \(3,\)"):
        rodopt.forward_statics([1, 1, 1], [0, 0], mat)
    with pytest.raises(InputError, match="rest_curvatures: expected finite values, got nan"):
        rodopt.forward_statics([1, 1], [0, np.nan], mat)
    with pytest.raises(InputError, match="material.EI"):
        rodopt.forward_statics([1, 1], [0, 0], rodopt.Material(EI=None, rhoS=1.0))
    with pytest.raises(InputError, match="initial: expected an ArcSpline with the same 2 lengths"):
        rodopt.forward_statics([1, 1], [0, 0], mat, initial=rodopt.ArcSpline([1, 2], [0, 0]))
    with pytest.raises(SolverError, match="no convergence in 1 iterations"):
        rodopt.forward_statics(np.full(20, 0.05), np.full(20, 6.0),
                               rodopt.Material(EI=0.01, rhoS=1.0), max_iter=1)


# ---------------------------------------------------------------------------
# bounded solves

def _bounds_case(spline, mat):
    k0 = equilibrium_rest_curvatures(spline, mat.EI, mat.q)
    return {"rest": (k0.min() + 0.3, k0.max() - 0.3),
            "curvature": (spline.curvatures.min() + 0.2, spline.curvatures.max() - 0.3)}


CASES = {
    "rest": dict(rest_curvature_bounds="rest"),
    "curvature": dict(curvature_bounds="curvature"),
    "both+enforce": dict(rest_curvature_bounds="rest", curvature_bounds="curvature",
                         stability="enforce"),
    "unstable-enforce": dict(stability="enforce", smoothness=1e-3, EI=0.08),
}


def _solve_case(case, method, spline=None):
    spline = spline or wave()
    kw = dict(CASES[case])
    mat = MAT.with_EI(kw.pop("EI", MAT.EI))
    b = _bounds_case(spline, mat)
    for key in ("rest_curvature_bounds", "curvature_bounds"):
        if key in kw:
            kw[key] = b[kw[key]]
    return spline, mat, kw, rodopt.inverse_statics(spline, mat, method=method, **kw)


@pytest.fixture(scope="module")
def solved():
    return {(case, m): _solve_case(case, m) for case in CASES for m in FORMULATIONS}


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


def test_nonuniform_lengths_formulations_agree():
    spline = wave(30, nonuniform=True)
    res = [_solve_case("both+enforce", m, spline)[3] for m in FORMULATIONS]
    assert np.max(np.abs(res[0].equilibrium.nodes() - res[1].equilibrium.nodes())) <= 1e-6
    assert np.max(np.abs(res[0].rest_curvatures - res[1].rest_curvatures)) <= 1e-5


@pytest.mark.parametrize("method", FORMULATIONS)
def test_inactive_bounds_give_the_closed_form(method):
    spline, mat = wave(), MAT
    k0 = equilibrium_rest_curvatures(spline, mat.EI, mat.q)
    kw = dict(rest_curvature_bounds=(k0.min() - 1, k0.max() + 1),
              curvature_bounds=(None, spline.curvatures.max() + 1), stability="enforce")
    auto = rodopt.inverse_statics(spline, mat, **kw)
    assert auto.stats["method"] == "closed-form"
    res = rodopt.inverse_statics(spline, mat, method=method, **kw)
    assert res.stats["method"] == method
    assert res.shape_error <= 1e-8
    assert np.max(np.abs(res.rest_curvatures - k0)) <= 1e-6 * np.max(np.abs(k0))


def test_no_bounds_builds_no_solver():
    before = nlp._cached.cache_info().misses
    rodopt.inverse_statics(wave(31), MAT, stability="enforce")
    rodopt.inverse_statics(wave(31), MAT, stiffness="softest")
    assert nlp._cached.cache_info().misses == before


def test_solver_is_reused():
    spline = wave(19)
    b = _bounds_case(spline, MAT)
    first = rodopt.inverse_statics(spline, MAT, rest_curvature_bounds=b["rest"])
    second = rodopt.inverse_statics(spline, MAT.with_EI(0.7), rest_curvature_bounds=b["rest"])
    assert second.stats["build_time"] == 0.0
    assert first.stats["method"] == second.stats["method"] == "nlp-angles"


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
# softest stiffness

def test_softest_without_bounds_is_critical_times_margin():
    spline = wave()
    ec = rodopt.critical_stiffness(spline, MAT.rhoS, MAT.g)
    res = rodopt.inverse_statics(spline, rodopt.Material(EI=None, rhoS=0.1), stiffness="softest",
                                 stability_margin=0.05)
    assert res.material.EI == pytest.approx(1.05 * ec, rel=1e-14)
    assert res.stable and res.shape_error == 0.0
    assert not rodopt.stability_report(spline, MAT.with_EI(ec * (1 - 1e-9))).stable


@pytest.mark.parametrize("method", FORMULATIONS)
def test_softest_with_rest_bounds_keeps_the_sketch(method):
    spline = wave()
    kw = dict(stiffness="softest", rest_curvature_bounds=(-3, 3))
    exact = rodopt.inverse_statics(spline, MAT, **kw)
    assert exact.stats["method"] == "closed-form"
    k0 = exact.rest_curvatures
    assert np.max(np.abs(k0)) == pytest.approx(3.0, rel=1e-12)     # a rest bound is active
    assert exact.material.EI > 1.01 * exact.critical_stiffness
    res = rodopt.inverse_statics(spline, MAT, method=method, **kw)
    assert res.material.EI == pytest.approx(exact.material.EI, rel=1e-8)
    assert res.shape_error <= 1e-12


def test_softest_with_shape_tolerance_formulations_agree():
    spline = wave()
    kw = dict(stiffness="softest", rest_curvature_bounds=(-3, 3), shape_tolerance=0.01)
    exact = rodopt.inverse_statics(spline, MAT, stiffness="softest", rest_curvature_bounds=(-3, 3))
    res = [rodopt.inverse_statics(spline, MAT, method=m, **kw) for m in FORMULATIONS]
    for r in res:
        assert r.stable and r.stats["shape_rms"] <= 0.01 * (1 + 1e-7)
        assert r.material.EI < exact.material.EI           # softer by moving the shape
        assert np.all(np.abs(r.rest_curvatures) <= 3 + 1e-8)
    assert res[0].material.EI == pytest.approx(res[1].material.EI, rel=1e-6)
    assert np.max(np.abs(res[0].equilibrium.nodes() - res[1].equilibrium.nodes())) <= 1e-6


def test_softest_stiffness_bounds():
    spline = wave()
    ec = rodopt.critical_stiffness(spline, MAT.rhoS, MAT.g)
    res = rodopt.inverse_statics(spline, MAT, stiffness="softest", stiffness_bounds=(2 * ec, None))
    assert res.material.EI == pytest.approx(2 * ec, rel=1e-14)
    with pytest.raises(InfeasibleError, match="no EI within stiffness_bounds"):
        rodopt.inverse_statics(spline, MAT, stiffness="softest", stiffness_bounds=(0, 0.5 * ec))
    hanging = rodopt.ArcSpline(np.full(10, 0.1), np.zeros(10), theta0=-np.pi / 2)
    with pytest.raises(InputError, match="stable equilibrium for every EI > 0"):
        rodopt.inverse_statics(hanging, MAT, stiffness="softest")


# ---------------------------------------------------------------------------
# bad input and infeasibility

def test_bad_input_messages():
    spline = wave(5)
    with pytest.raises(InfeasibleError, match=r"rest_curvature_bounds: lower bound 2.0 exceeds "
                                              r"upper bound 1.0 at index 0 \(inverted bounds\)"):
        rodopt.inverse_statics(spline, MAT, rest_curvature_bounds=(2, 1))
    with pytest.raises(InfeasibleError, match="curvature_bounds: lower bound 1.0 exceeds upper "
                                              "bound 0.0 at index 3"):
        rodopt.inverse_statics(spline, MAT, curvature_bounds=(np.array([0, 0, 0, 1, 0.]), 0))
    with pytest.raises(InputError, match=r"rest_curvature_bounds\[1\]: expected numbers or \+-inf, "
                                         "got nan at index 2"):
        rodopt.inverse_statics(spline, MAT, rest_curvature_bounds=(None, [1, 1, np.nan, 1, 1]))
    with pytest.raises(InputError, match=r"curvature_bounds\[0\]: expected a scalar or shape \(5,\)"):
        rodopt.inverse_statics(spline, MAT, curvature_bounds=(np.zeros(4), None))
    with pytest.raises(InputError, match="curvature_bounds: expected a \\(lower, upper\\) pair"):
        rodopt.inverse_statics(spline, MAT, curvature_bounds=3.0)
    with pytest.raises(InputError, match="material.EI: expected a positive bending stiffness "
                                         "with stiffness='given', got None"):
        rodopt.inverse_statics(spline, rodopt.Material(EI=None, rhoS=1.0))
    with pytest.raises(InputError, match="EI: expected a positive number, got -1.0"):
        rodopt.inverse_statics(spline, rodopt.Material(EI=-1.0, rhoS=1.0))
    with pytest.raises(InputError, match="EI: expected a positive number, got 0.0"):
        rodopt.Material(EI=0.0, rhoS=1.0)
    with pytest.raises(InputError, match="lengths: expected at least 1 entries, got 0"):
        rodopt.inverse_statics(rodopt.ArcSpline([], []), MAT)
    with pytest.raises(InputError, match="spline: expected an ArcSpline, got ndarray"):
        rodopt.inverse_statics(np.zeros((1, 2)), MAT)
    with pytest.raises(InputError, match="method: .* got 'nlp-angle'; did you mean 'nlp-angles'"):
        rodopt.inverse_statics(spline, MAT, method="nlp-angle")
    with pytest.raises(InputError, match="stability: expected one of"):
        rodopt.inverse_statics(spline, MAT, stability="yes")
    with pytest.raises(InputError, match="stiffness_bounds: only meaningful with stiffness='softest'"):
        rodopt.inverse_statics(spline, MAT, stiffness_bounds=(1, 2))
    with pytest.raises(InfeasibleError, match="stiffness_bounds: lower bound 2.0 exceeds upper bound 1.0"):
        rodopt.inverse_statics(spline, MAT, stiffness="softest", stiffness_bounds=(2, 1))
    with pytest.raises(InputError, match="smoothness: expected a non-negative number, got -1.0"):
        rodopt.inverse_statics(spline, MAT, smoothness=-1)
    assert issubclass(InfeasibleError, RodoptError)


def test_closed_form_method_refuses_violated_bounds():
    spline = wave(8)
    with pytest.raises(InfeasibleError, match="method='closed-form': the closed-form rest "
                                              "curvatures violate rest_curvature_bounds"):
        rodopt.inverse_statics(spline, MAT, rest_curvature_bounds=(0, 0.1), method="closed-form")
    with pytest.raises(InfeasibleError, match="not stable with margin"):
        rodopt.inverse_statics(spline, MAT.with_EI(0.01), stability="enforce", method="closed-form")


@pytest.mark.parametrize("method", FORMULATIONS)
def test_contradictory_bounds_are_infeasible(method):
    spline = rodopt.ArcSpline(np.full(12, 1 / 12), np.ones(12), theta0=0.3)
    with pytest.raises(InfeasibleError, match="Infeasible_Problem_Detected"):
        rodopt.inverse_statics(spline, MAT.with_EI(50.0), rest_curvature_bounds=(5, 5),
                               curvature_bounds=(-1, 1), method=method)


def test_softest_exact_shape_outside_curvature_bounds():
    with pytest.raises(InfeasibleError, match="give shape_tolerance > 0"):
        rodopt.inverse_statics(wave(), MAT, stiffness="softest", curvature_bounds=(-0.5, 1.0))


def test_result_to_dict_is_plain():
    import json

    res = rodopt.inverse_statics(wave(6), MAT)
    text = json.dumps(res.to_dict())
    assert "rest_curvatures" in text and res.rest_curvatures.flags.writeable is False


@pytest.mark.parametrize("n", [1, 2])
def test_one_and_two_arcs(n):
    """CasADi slices of length-1 vectors are 1x0: the builders must cope."""
    spline = rodopt.ArcSpline(np.full(n, 1.0 / n), np.ones(n), theta0=0.3)
    k0 = rodopt.inverse_statics(spline, MAT).rest_curvatures
    kw = dict(rest_curvature_bounds=(None, k0.max() - 0.1), stability="enforce")
    res = [rodopt.inverse_statics(spline, MAT, method=m, **kw) for m in FORMULATIONS]
    np.testing.assert_allclose(res[0].rest_curvatures, res[1].rest_curvatures, atol=1e-7)
    assert res[0].rest_curvatures.max() <= k0.max() - 0.1 + 1e-9 and res[0].stable
    soft = [rodopt.inverse_statics(spline, MAT, stiffness="softest", method=m, shape_tolerance=0.01,
                                   rest_curvature_bounds=(-3, 3)) for m in FORMULATIONS]
    assert soft[0].material.EI == pytest.approx(soft[1].material.EI, rel=1e-7)
