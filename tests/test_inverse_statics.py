"""inverse_statics: the closed form and its round trip, the choice of method and the solver
cache, softest stiffness, bad input and infeasibility, scales float64 cannot carry.

(The constrained formulations themselves, and their agreement, are in test_formulations.py.)
"""

import numpy as np
import pytest

import rodopt
from rodopt import ArcSpline, Material
from rodopt.statics import formulations as nlp
from rodopt.energy import equilibrium_rest_curvatures, potential
from rodopt.errors import InfeasibleError, InputError, RodoptError

FORMULATIONS = ("nlp-angles", "nlp-curvature")
ARC = ArcSpline([0.1] * 10, [0.5] * 10)
UNIT_EI = Material(EI=1.0, rhoS=0.1)


# ---------------------------------------------------------------------------
# closed form and round trips


@pytest.fixture(scope="module")
def round_trip_sketches(wave, stem):
    return {"wave": wave(), "nonuniform": wave(200, nonuniform=True), "stem": stem,
            "short": wave(7, theta0=-2.0)}


@pytest.mark.parametrize("sketch", ["wave", "nonuniform", "stem", "short"])
@pytest.mark.parametrize("EI", [0.5, 5.0])
def test_closed_form_round_trip(round_trip_sketches, material, sketch, EI):
    spline = round_trip_sketches[sketch]
    mat = material.with_EI(EI)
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


def test_closed_form_residual_against_finite_differences(wave, material):
    spline, mat = wave(), material
    k0 = rodopt.inverse_statics(spline, mat).rest_curvatures
    h = 1e-6
    for j in (0, 7, 23):
        dk = np.zeros(spline.n_segments)
        dk[j] = h
        up = potential(spline.with_curvatures(spline.curvatures + dk), k0, mat)
        down = potential(spline.with_curvatures(spline.curvatures - dk), k0, mat)
        # an equilibrium: the central difference is O(h^2) of the energy scale
        assert abs(up - down) / (2 * h) <= 1e-8 * mat.q


def test_result_to_dict_is_plain(wave, material):
    import json

    res = rodopt.inverse_statics(wave(6), material)
    text = json.dumps(res.to_dict())
    assert "rest_curvatures" in text and res.rest_curvatures.flags.writeable is False


# ---------------------------------------------------------------------------
# the choice of method and the solver cache


@pytest.mark.parametrize("method", FORMULATIONS)
def test_inactive_bounds_give_the_closed_form(wave, material, method):
    spline, mat = wave(), material
    k0 = equilibrium_rest_curvatures(spline, mat.EI, mat.q)
    kw = dict(rest_curvature_bounds=(k0.min() - 1, k0.max() + 1),
              curvature_bounds=(None, spline.curvatures.max() + 1), stability="enforce")
    auto = rodopt.inverse_statics(spline, mat, **kw)
    assert auto.stats["method"] == "closed-form"
    res = rodopt.inverse_statics(spline, mat, method=method, **kw)
    assert res.stats["method"] == method
    assert res.shape_error <= 1e-8
    assert np.max(np.abs(res.rest_curvatures - k0)) <= 1e-6 * np.max(np.abs(k0))


def test_auto_answers_without_nlp_reduced(wave, material, clipped_bounds):
    """nlp-reduced is asked for by name only (it can find worse local optima); with rest
    bounds on a stiff wave auto's projected Newton converges and no NLP is built."""
    spline = wave(20)
    for extra in ({}, {"stability": "enforce"}):
        before = nlp._cached.cache_info().misses
        res = rodopt.inverse_statics(spline, material,
                                     rest_curvature_bounds=clipped_bounds(spline, material)["rest"], **extra)
        assert res.stats["method"] == "projected"
        assert res.stats["solver"] == "projected-newton" and res.stats["build_time"] == 0.0
        assert nlp._cached.cache_info().misses == before


def test_no_bounds_builds_no_solver(wave, material):
    before = nlp._cached.cache_info().misses
    rodopt.inverse_statics(wave(31), material, stability="enforce")
    rodopt.inverse_statics(wave(31), material, stiffness="softest")
    assert nlp._cached.cache_info().misses == before


def test_solver_is_reused(wave, material, clipped_bounds):
    spline = wave(19)
    b = clipped_bounds(spline, material)
    first = rodopt.inverse_statics(spline, material, rest_curvature_bounds=b["rest"],
                                   method="nlp-angles")
    second = rodopt.inverse_statics(spline, material.with_EI(0.7), rest_curvature_bounds=b["rest"],
                                    method="nlp-angles")
    assert second.stats["build_time"] == 0.0
    assert first.stats["method"] == second.stats["method"] == "nlp-angles"


def test_clear_solver_caches_forces_a_rebuild(wave, material, clipped_bounds):
    spline = wave(11)
    kw = dict(rest_curvature_bounds=clipped_bounds(spline, material)["rest"], method="nlp-angles")
    rodopt.inverse_statics(spline, material, **kw)
    assert rodopt.inverse_statics(spline, material, **kw).stats["build_time"] == 0.0
    assert rodopt.clear_solver_caches() >= 1
    assert rodopt.inverse_statics(spline, material, **kw).stats["build_time"] > 0.0


def test_snap_uses_each_bounds_own_allowance():
    from rodopt.statics.acceptance import snap as _snap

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


# ---------------------------------------------------------------------------
# softest stiffness


def test_softest_without_bounds_is_critical_times_margin(wave, material):
    spline = wave()
    ec = rodopt.critical_stiffness(spline, material.rhoS, material.g)
    res = rodopt.inverse_statics(spline, rodopt.Material(EI=None, rhoS=0.1), stiffness="softest",
                                 stability_margin=0.05)
    assert res.material.EI == pytest.approx(1.05 * ec, rel=1e-14)
    assert res.stable and res.shape_error == 0.0
    assert not rodopt.stability_report(spline, material.with_EI(ec * (1 - 1e-9))).stable


@pytest.mark.parametrize("method", FORMULATIONS)
def test_softest_with_rest_bounds_keeps_the_sketch(wave, material, method):
    spline = wave()
    kw = dict(stiffness="softest", rest_curvature_bounds=(-3, 3))
    exact = rodopt.inverse_statics(spline, material, **kw)
    assert exact.stats["method"] == "closed-form"
    k0 = exact.rest_curvatures
    assert np.max(np.abs(k0)) == pytest.approx(3.0, rel=1e-12)     # a rest bound is active
    assert exact.material.EI > 1.01 * exact.critical_stiffness
    res = rodopt.inverse_statics(spline, material, method=method, **kw)
    assert res.material.EI == pytest.approx(exact.material.EI, rel=1e-8)
    assert res.shape_error <= 1e-12


def test_softest_stiffness_bounds(wave, material):
    spline = wave()
    ec = rodopt.critical_stiffness(spline, material.rhoS, material.g)
    res = rodopt.inverse_statics(spline, material, stiffness="softest", stiffness_bounds=(2 * ec, None))
    assert res.material.EI == pytest.approx(2 * ec, rel=1e-14)
    with pytest.raises(InfeasibleError, match="no EI within stiffness_bounds"):
        rodopt.inverse_statics(spline, material, stiffness="softest", stiffness_bounds=(0, 0.5 * ec))
    hanging = rodopt.ArcSpline(np.full(10, 0.1), np.zeros(10), theta0=-np.pi / 2)
    with pytest.raises(InputError, match="stable equilibrium for every EI > 0"):
        rodopt.inverse_statics(hanging, material, stiffness="softest")


@pytest.mark.parametrize("spline, rhoS", [
    (ARC, 0.0),                                                      # weightless
    (ArcSpline([0.1] * 10, [0.0] * 10, theta0=-np.pi / 2), 1.0),    # hanging straight down
])
def test_softest_with_shape_tolerance_and_no_critical_stiffness(spline, rhoS):
    # every EI > 0 is stable: there is no softest EI, as with shape_tolerance = 0
    for tol in (0.0, 0.01):
        with pytest.raises(InputError, match="stable equilibrium for every EI > 0"):
            rodopt.inverse_statics(spline, Material(EI=None, rhoS=rhoS), stiffness="softest",
                                   shape_tolerance=tol)


def test_softest_exact_shape_outside_curvature_bounds(wave, material):
    with pytest.raises(InfeasibleError, match="give shape_tolerance > 0"):
        rodopt.inverse_statics(wave(), material, stiffness="softest", curvature_bounds=(-0.5, 1.0))


# ---------------------------------------------------------------------------
# bad input and infeasibility


def test_bad_input_messages(wave, material):
    spline = wave(5)
    with pytest.raises(InfeasibleError, match=r"rest_curvature_bounds: lower bound 2.0 exceeds "
                                              r"upper bound 1.0 at index 0 \(inverted bounds\)"):
        rodopt.inverse_statics(spline, material, rest_curvature_bounds=(2, 1))
    with pytest.raises(InfeasibleError, match="curvature_bounds: lower bound 1.0 exceeds upper "
                                              "bound 0.0 at index 3"):
        rodopt.inverse_statics(spline, material, curvature_bounds=(np.array([0, 0, 0, 1, 0.]), 0))
    with pytest.raises(InputError, match=r"rest_curvature_bounds\[1\]: expected numbers or \+-inf, "
                                         "got nan at index 2"):
        rodopt.inverse_statics(spline, material, rest_curvature_bounds=(None, [1, 1, np.nan, 1, 1]))
    with pytest.raises(InputError, match=r"curvature_bounds\[0\]: expected a scalar or shape \(5,\)"):
        rodopt.inverse_statics(spline, material, curvature_bounds=(np.zeros(4), None))
    with pytest.raises(InputError, match="curvature_bounds: expected a \\(lower, upper\\) pair"):
        rodopt.inverse_statics(spline, material, curvature_bounds=3.0)
    with pytest.raises(InputError, match="material.EI: expected a positive bending stiffness "
                                         "with stiffness='given', got None"):
        rodopt.inverse_statics(spline, rodopt.Material(EI=None, rhoS=1.0))
    with pytest.raises(InputError, match="EI: expected a positive number, got -1.0"):
        rodopt.inverse_statics(spline, rodopt.Material(EI=-1.0, rhoS=1.0))
    with pytest.raises(InputError, match="EI: expected a positive number, got 0.0"):
        rodopt.Material(EI=0.0, rhoS=1.0)
    with pytest.raises(InputError, match="lengths: expected at least 1 entries, got 0"):
        rodopt.inverse_statics(rodopt.ArcSpline([], []), material)
    with pytest.raises(InputError, match="spline: expected an ArcSpline, got ndarray"):
        rodopt.inverse_statics(np.zeros((1, 2)), material)
    with pytest.raises(InputError, match="method: .* got 'nlp-angle'; did you mean 'nlp-angles'"):
        rodopt.inverse_statics(spline, material, method="nlp-angle")
    with pytest.raises(InputError, match="stability: expected one of"):
        rodopt.inverse_statics(spline, material, stability="yes")
    with pytest.raises(InputError, match="stiffness_bounds: only meaningful with stiffness='softest'"):
        rodopt.inverse_statics(spline, material, stiffness_bounds=(1, 2))
    with pytest.raises(InfeasibleError, match="stiffness_bounds: lower bound 2.0 exceeds upper bound 1.0"):
        rodopt.inverse_statics(spline, material, stiffness="softest", stiffness_bounds=(2, 1))
    with pytest.raises(InputError, match="smoothness: expected a non-negative number, got -1.0"):
        rodopt.inverse_statics(spline, material, smoothness=-1)
    assert issubclass(InfeasibleError, RodoptError)


@pytest.mark.parametrize("bounds", [{"a": 1, "b": 2}, {0, 1}, (False, True), ([True] * 10, None)])
def test_bounds_of_the_wrong_kind(bounds):
    with pytest.raises(InputError, match="rest_curvature_bounds"):
        rodopt.inverse_statics(ARC, UNIT_EI, rest_curvature_bounds=bounds)


def test_stiffness_bounds_of_the_wrong_kind():
    with pytest.raises(InputError, match="stiffness_bounds"):
        rodopt.inverse_statics(ARC, Material(EI=None, rhoS=1.0), stiffness="softest",
                               stiffness_bounds={"lo": 1, "hi": 2})


def test_closed_form_method_refuses_violated_bounds(wave, material):
    spline = wave(8)
    with pytest.raises(InfeasibleError, match="method='closed-form': the closed-form rest "
                                              "curvatures violate rest_curvature_bounds"):
        rodopt.inverse_statics(spline, material, rest_curvature_bounds=(0, 0.1), method="closed-form")
    with pytest.raises(InfeasibleError, match="not stable with margin"):
        rodopt.inverse_statics(spline, material.with_EI(0.01), stability="enforce", method="closed-form")


@pytest.mark.parametrize("method", FORMULATIONS)
def test_contradictory_bounds_are_infeasible(material, method):
    """Refused before any solve by the reachable-curvature certificate (IPOPT's own
    detection of the same problem is tested in test_formulations.py)."""
    spline = rodopt.ArcSpline(np.full(12, 1 / 12), np.ones(12), theta0=0.3)
    with pytest.raises(InfeasibleError, match=r"no equilibrium exists .*arc 0 needs k in \[-1, 1\]"):
        rodopt.inverse_statics(spline, material.with_EI(50.0), rest_curvature_bounds=(5, 5),
                               curvature_bounds=(-1, 1), method=method)


def test_weight_to_stiffness_ratio_is_checked():
    spline = rodopt.ArcSpline(np.full(5, 0.2), np.ones(5), theta0=0.3)
    with pytest.raises(InputError, match="material: the weight-to-stiffness ratio q L\\^3/EI"):
        rodopt.inverse_statics(spline, rodopt.Material(EI=1e-300, rhoS=1.0))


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
