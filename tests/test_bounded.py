"""Bounded inverse statics that always answers (rodopt.statics.bounded): stable answers,
verification independent of the solver's status, alternatives, determinism, soft rods."""

import hashlib

import numpy as np
import pytest

import rodopt
from rodopt.energy import equilibrium_rest_curvatures
from rodopt.statics import acceptance
from rodopt.statics.formulations import ProblemData
from rodopt.statics.objective import unwound


def settled_baseline(sketch, mat, bounds):
    """rms node distance of the clipped closed form settled from the sketch or its rest shape."""
    k0 = np.clip(equilibrium_rest_curvatures(sketch, mat.EI, mat.q), *bounds)
    best = np.inf
    for start in (sketch, None):
        try:
            eq = rodopt.forward_statics(sketch.lengths, k0, mat, sketch.theta0, sketch.origin,
                                        initial=start)
        except rodopt.RodoptError:
            continue
        if rodopt.stability_report(eq, mat).stable:
            best = min(best, np.sqrt(np.mean(np.sum((eq.nodes() - sketch.nodes()) ** 2, axis=1))))
    return best


def assert_verified(res, sketch, mat, bounds):
    assert res.stable and res.min_eigenvalue > 0
    assert np.all(res.rest_curvatures >= bounds[0]) and np.all(res.rest_curvatures <= bounds[1])
    # an independent residual: the curvature gradient of the energy at the answer
    grad = rodopt.energy.gradient(res.equilibrium, res.rest_curvatures, mat)
    scale = mat.q * sketch.length**2 + mat.EI * (1 / sketch.length
                                                  + np.abs(res.equilibrium.curvatures)
                                                  + np.abs(res.rest_curvatures))
    assert np.max(np.abs(grad) / sketch.lengths / scale) <= 1e-8
    # an independent stability test: the dense curvature Hessian is positive definite
    np.linalg.cholesky(rodopt.energy.hessian(res.equilibrium, mat))

def assert_closer_verified(problem, res, other, factor):
    """Both answers pass the battery's independent check, ``res`` ``factor`` times closer."""
    from rodopt.bench import battery_run

    checks = [battery_run.check_answer(problem, r.equilibrium, r.rest_curvatures)
              for r in (res, other)]
    assert all(c.ok for c in checks)
    assert checks[0].rms < checks[1].rms / factor



def test_feasible_but_unstable_closed_form_gives_a_stable_answer(wave):
    """Bounds that the closed form meets, EI below the sketch's EI_c: the exact answer falls
    over, so a bounded solve returns the nearest stable equilibrium instead."""
    sketch = wave(16, theta0=1.2)
    ec = rodopt.critical_stiffness(sketch, 1.0, 9.81)
    mat = rodopt.Material(EI=0.5 * ec, rhoS=1.0)
    k0 = equilibrium_rest_curvatures(sketch, mat.EI, mat.q)
    bounds = (k0.min() - 1.0, k0.max() + 1.0)                 # inactive
    res = rodopt.inverse_statics(sketch, mat, rest_curvature_bounds=bounds)
    assert_verified(res, sketch, mat, bounds)
    assert res.shape_error > 1e-6
    assert res.stats["shape_rms"] <= settled_baseline(sketch, mat, bounds) * (1 + 1e-9)
    # asked for by name: the nearest equilibrium regardless of stability (the sketch itself)
    anyway = rodopt.inverse_statics(sketch, mat, rest_curvature_bounds=bounds, stability="any")
    assert not anyway.stable and anyway.shape_error == 0.0
    # without bounds the closed form is the answer and its stability is reported
    exact = rodopt.inverse_statics(sketch, mat)
    assert not exact.stable and exact.shape_error == 0.0


@pytest.mark.parametrize("scale", [1e-5, 1e-4, 1e-3, 1e-2, 1.0, 10.0])
def test_soft_and_stiff_rods_with_active_bounds_answer(wave, scale):
    mat = rodopt.Material(EI=scale * 0.981, rhoS=0.1)        # EI / (q L^3) = scale
    sketch = wave(24, origin=(0.0, 0.0))
    k0 = equilibrium_rest_curvatures(sketch, mat.EI, mat.q)
    bound = 0.5 * np.max(np.abs(k0))
    res = rodopt.inverse_statics(sketch, mat, rest_curvature_bounds=(-bound, bound))
    assert_verified(res, sketch, mat, (-bound, bound))
    assert res.stats["shape_rms"] <= settled_baseline(sketch, mat, (-bound, bound)) * (1 + 1e-9)


def test_alternatives_are_distinct_verified_and_best_first(wave):
    sketch = wave(20, theta0=1.0)
    mat = rodopt.Material(EI=0.02, rhoS=0.1)
    k0 = equilibrium_rest_curvatures(sketch, mat.EI, mat.q)
    bound = 0.4 * np.max(np.abs(k0))
    res = rodopt.inverse_statics(sketch, mat, rest_curvature_bounds=(-bound, bound))
    alts = res.alternatives
    assert alts and alts[0]["shape_rms"] == pytest.approx(res.stats["shape_rms"], rel=1e-12)
    scores = [a["score"] for a in alts]
    assert scores == sorted(scores)
    assert all(a["min_eigenvalue"] > 0 for a in alts)
    assert res.to_dict()["alternatives"] == [dict(a) for a in alts]


def test_a_stalled_solve_that_verifies_is_an_answer():
    """The wave of the issue at N = 500, IPOPT stopped after 8 iterations (it needs 26):
    its last iterate verifies, so it is the answer (or the NLP's polish from it, stopped
    after 8 iterations too), and the status says how it ended; ``nlp-angles`` by name
    raises instead."""
    n = 500
    lengths = np.full(n, 1.0 / n)
    s = np.cumsum(lengths) - 0.5 * lengths
    sketch = rodopt.ArcSpline(lengths, 2.5 * np.sin(5 * s) + 0.3, theta0=-0.3)
    mat = rodopt.Material(EI=1.5076, rhoS=1.0, g=9.81)
    bounds = (-2.5822, 2.5822)
    stopped = rodopt.SolverOptions(ipopt={"max_iter": 8})
    res = rodopt.inverse_statics(sketch, mat, rest_curvature_bounds=bounds, options=stopped)
    assert_verified(res, sketch, mat, bounds)
    assert res.stats["answer_source"] in ("nlp", "settled nlp", "nlp-polish",
                                          "settled nlp-polish")
    assert res.stats["status"] == "Maximum_Iterations_Exceeded"
    full = rodopt.inverse_statics(sketch, mat, rest_curvature_bounds=bounds)
    assert_verified(full, sketch, mat, bounds)
    assert full.stats["objective"] <= res.stats["objective"]
    with pytest.raises(rodopt.SolverError, match="did not converge"):
        rodopt.inverse_statics(sketch, mat, rest_curvature_bounds=bounds, method="nlp-angles",
                               options=stopped)


def _issue_wave(n):
    lengths = np.full(n, 1.0 / n)
    s = np.cumsum(lengths) - 0.5 * lengths
    sketch = rodopt.ArcSpline(lengths, 2.5 * np.sin(5 * s) + 0.3, theta0=-0.3)
    return sketch, rodopt.Material(EI=1.5076, rhoS=1.0, g=9.81), (-2.5822, 2.5822)


def test_by_name_a_stall_at_rounding_level_that_verifies_is_an_answer():
    """The issue's wave at N = 500: ``nlp-angles`` by name stops with
    Search_Direction_Becomes_Too_Small, its dual infeasibility 1.5e-11 against tol = 1e-11.
    The iterate verifies independently (bounds, residual, stability) and is the optimum
    ``auto`` reaches by another route (its NLP polish), to rounding."""
    sketch, mat, bounds = _issue_wave(500)
    res = rodopt.inverse_statics(sketch, mat, rest_curvature_bounds=bounds, method="nlp-angles")
    assert res.stats["status"] == "Search_Direction_Becomes_Too_Small"
    assert res.stats["stalled"] and res.stats["success"]
    assert res.stats["final_dual_infeasibility"] <= 1e-8
    assert_verified(res, sketch, mat, bounds)
    auto = rodopt.inverse_statics(sketch, mat, rest_curvature_bounds=bounds)
    assert res.stats["objective"] == pytest.approx(auto.stats["objective"], rel=1e-12)
    assert np.max(np.abs(res.equilibrium.nodes() - auto.equilibrium.nodes())) <= 1e-8


def test_stalled_near_optimum_needs_the_stall_and_acceptable_errors():
    from rodopt.statics.formulations import get_formulation
    from rodopt.statics.formulations.base import Flags

    form, _ = get_formulation("nlp-angles", 4, Flags())
    stall = {"status": "Search_Direction_Becomes_Too_Small", "iterations": 20,
             "final_dual_infeasibility": 2e-11, "final_primal_infeasibility": 1e-14}
    assert form.stalled_near_optimum(stall)
    assert not form.stalled_near_optimum(dict(stall, final_dual_infeasibility=1e-6))
    assert not form.stalled_near_optimum(dict(stall, final_primal_infeasibility=1e-6))
    assert not form.stalled_near_optimum(dict(stall, status="Maximum_Iterations_Exceeded"))
    assert not form.stalled_near_optimum({"status": stall["status"], "iterations": 0})
    err = form.failure(dict(stall, status="Maximum_Iterations_Exceeded"), None, detail="why")
    assert isinstance(err, rodopt.SolverError)
    assert str(err) == ("nlp-angles: ipopt did not converge (status "
                        "'Maximum_Iterations_Exceeded', 20 iterations); why")


def test_answers_do_not_depend_on_earlier_solves(wave):
    """The same problem gives bitwise the same answer whatever was solved before."""
    problems = []
    for j, scale in enumerate((1e-3, 0.05, 1.0)):
        sketch = wave(18, theta0=0.2 + 0.4 * j)
        mat = rodopt.Material(EI=scale * 0.981, rhoS=0.1)
        k0 = equilibrium_rest_curvatures(sketch, mat.EI, mat.q)
        b = 0.5 * np.max(np.abs(k0))
        problems.append((sketch, mat, (-b, b)))

    def solve(p):
        return rodopt.inverse_statics(p[0], p[1], rest_curvature_bounds=p[2]).rest_curvatures

    forward = [solve(p) for p in problems]
    backward = [solve(p) for p in problems[::-1]][::-1]
    for a, b in zip(forward, backward):
        np.testing.assert_array_equal(a, b)


def test_conflicting_curvature_bounds_name_the_arcs(wave, material):
    sketch = wave(12)
    with pytest.raises(rodopt.InfeasibleError, match=r"arc \d+ needs k in \["):
        rodopt.inverse_statics(sketch, material.with_EI(50.0), rest_curvature_bounds=(5, 5),
                               curvature_bounds=(-1, 1))


def test_reachable_curvatures_contain_every_equilibrium():
    """The certificate's bound |k - k0| <= (q/EI) mean over the arc of (L - s)^2 / 2 holds for
    the closed form of random shapes (3,000; curvatures up to 50/L), and is nearly attained."""
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(3000):
        n = int(rng.integers(1, 60))
        lengths = rng.dirichlet(np.ones(n)) * rng.uniform(0.1, 3.0)
        sketch = rodopt.ArcSpline(lengths, rng.normal(size=n) * rng.choice([0.1, 1, 10, 50]),
                                  rng.uniform(-7, 7))
        mat = rodopt.Material(EI=10 ** rng.uniform(-3, 1), rhoS=1.0)
        k0 = equilibrium_rest_curvatures(sketch, mat.EI, mat.q)
        lo, hi = acceptance.reachable_curvatures(lengths, (k0, k0), mat.EI, mat.q)
        spread = 0.5 * (hi - lo)
        worst = max(worst, float(np.max(np.abs(sketch.curvatures - k0) / spread)))
    assert 0.99 < worst <= 1.0 + 1e-9


def test_provably_infeasible_bounds_are_refused_without_a_solve():
    """The battery's infeasible problems (k >= kappa, k0 <= kappa - q L^2/EI - 0.5/L): all 24
    refused by the certificate, naming arcs, before any NLP is built."""
    from rodopt.bench import battery

    refused = 0
    for index in range(500):
        p = battery.problem(index)
        if p.bound_kind != "infeasible":
            continue
        with pytest.raises(rodopt.InfeasibleError, match=r"no equilibrium exists .* arc \d+ needs"):
            rodopt.inverse_statics(p.spline, p.material, method="nlp-angles", **p.kwargs)
        refused += 1
    assert refused == 24


def test_curvature_bounds_the_sketch_meets_are_not_refused(wave, material):
    sketch = wave(12)
    k, k0 = sketch.curvatures, equilibrium_rest_curvatures(sketch, material.EI, material.q)
    res = rodopt.inverse_statics(sketch, material, rest_curvature_bounds=(k0.min() + 0.1,
                                                                          k0.max() - 0.1),
                                 curvature_bounds=(k.min() - 0.5, k.max() + 0.5))
    assert res.stable and res.stats["bound_violation"] <= 1e-9


def test_verify_rejects_what_is_not_an_answer(wave, material, clipped_bounds):
    from test_projected import make_problem

    sketch = wave(10)
    problem = make_problem(sketch, material,
                           rest_curvature_bounds=clipped_bounds(sketch, material)["rest"])
    k0 = equilibrium_rest_curvatures(sketch, material.EI, material.q)
    ok, reason, _ = acceptance.verify(problem, sketch, k0, material)
    assert not ok and "rest curvatures leave their bounds" in reason
    clipped = np.clip(k0, *problem.rest)
    ok, reason, _ = acceptance.verify(problem, sketch, clipped, material)
    assert not ok and "moment residual" in reason


def test_forward_statics_reaches_a_very_soft_rod_from_its_rest_shape(wave):
    """EI / (q L^3) = 1e-6: rest turnings of thousands of radians per arc; Newton's step cap
    follows them, and from the rest shape it converges."""
    mat = rodopt.Material(EI=1e-6 * 0.981, rhoS=0.1)
    sketch = wave(30, origin=(0.0, 0.0))
    k0 = equilibrium_rest_curvatures(sketch, mat.EI, mat.q)
    span = k0.max() - k0.min()
    kc = np.clip(k0, k0.min() + 0.1 * span, k0.max() - 0.1 * span)
    fw = rodopt.forward_statics(sketch.lengths, kc, mat, sketch.theta0, full_output=True)
    assert rodopt.stability_report(fw.equilibrium, mat).stable
    assert fw.stats["relative_residual"] <= 1e-8


@pytest.mark.parametrize("method", ["nlp-angles", "nlp-curvature"])
@pytest.mark.parametrize("scale", [1e-5, 1e-4])
def test_soft_rods_converge_by_name(wave, scale, method):
    """The NLPs' rest-curvature variable is ``k0 L / max(1, q L^3 / EI)``: on soft rods
    ``k0 L`` alone is 1e4 to 1e5, and before the scaling nlp-angles ran out of its 500
    iterations at both stiffnesses, nlp-curvature at 1e-5 (at 1e-4 it ended 1.8e-12 outside
    a bound); now each converges to an equilibrium inside the bounds."""
    mat = rodopt.Material(EI=scale * 0.981, rhoS=0.1)
    sketch = wave(24, origin=(0.0, 0.0))
    k0 = equilibrium_rest_curvatures(sketch, mat.EI, mat.q)
    bound = 0.5 * np.max(np.abs(k0))
    res = rodopt.inverse_statics(sketch, mat, rest_curvature_bounds=(-bound, bound),
                                 method=method, stability="any")
    assert res.stats["status"] == "Solve_Succeeded"
    assert np.all(np.abs(res.rest_curvatures) <= bound * (1 + 1e-12))
    grad = rodopt.energy.gradient(res.equilibrium, res.rest_curvatures, mat)
    scale_m = mat.q + mat.EI * (1 + np.abs(res.equilibrium.curvatures) + np.abs(res.rest_curvatures))
    assert np.max(np.abs(grad) / sketch.lengths / scale_m) <= 1e-8


def _angle_data(n=8):
    lengths = np.full(n, 1.0 / n)
    angles = np.linspace(0.3, 2.0, n + 1)
    return ProblemData(lengths=lengths, target=np.zeros((n + 1, 2)), target_angles=angles,
                       theta0=0.3, EI=1.0, q=1.0, rest_bounds=(None, None),
                       curvature_bounds=(None, None))


def test_unwound_measures_the_angle_term_from_the_nearest_turn():
    data = _angle_data()
    # a rod that coils once more from node 4 on: its tangents are the sketch's, 0.01 apart
    coiled = data.target_angles + np.where(np.arange(9) >= 4, 2 * np.pi, 0.0) + 0.01
    out = unwound(data, coiled)
    np.testing.assert_allclose(coiled - out.target_angles, 0.01, atol=1e-14)
    assert out.theta0 == data.theta0 and out.lengths is data.lengths
    # the term from there is the tangents' error: 1e-4 of the wound term (and 0 turns: itself)
    h = data.node_weights
    assert np.sum((h * (coiled - out.target_angles)[1:]) ** 2) < 1e-4 * np.sum(
        (h * (coiled - data.target_angles)[1:]) ** 2)
    assert unwound(data, data.target_angles + 3.0) is data
    # a rod short of the sketch by a little more than half a turn at its tip: the term stays
    assert unwound(data, data.target_angles - np.linspace(0.0, 3.3, 9)) is data


def test_answers_above_the_projected_range_are_polished():
    """A stroke with cusps at N = 128 (the battery's ``0095``: rest bounds at 0.8 of the
    closed form's range), beyond projected Newton's N <= 100: the best candidate,
    polished on the ranking score, is the answer, verified independently and more than
    twice as close to the sketch as every candidate before the polish (measured 2.7 times:
    rms node distance 4.3e-5 against 1.2e-4 L, the NLP's answer)."""
    from rodopt.bench import battery, battery_run
    from rodopt.statics import refine

    p = battery.problem(95)
    assert p.n == 128 and refine.POLISH_MAX_N >= p.n
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert res.stats["answer_source"] == "polished" and "polished" in res.stats["strategy"]
    check = battery_run.check_answer(p, res.equilibrium, res.rest_curvatures)
    assert check.ok
    others = [a["shape_rms"] for a in res.alternatives if a["source"] != "polished"]
    assert others and check.rms < 0.5 * min(others)


def test_random_rest_curvatures_are_admissible_and_repeatable(wave, material):
    """The random starts' draws: inside the box (one-sided, per-arc), the uniform ones up
    to 10 / L beyond the closed form on the infinite side, and the same in every call."""
    from test_projected import make_problem

    from rodopt.statics.candidates import random_rest_curvatures
    from rodopt.statics.refine import RANDOM_SEED

    sketch = wave(12)
    kc = equilibrium_rest_curvatures(sketch, material.EI, material.q)
    lo = np.linspace(-2.0, -1.0, 12)
    problem = make_problem(sketch, material, rest_curvature_bounds=(lo, None))
    kc = np.clip(kc, *problem.rest)
    draws = random_rest_curvatures(problem, kc, 40, RANDOM_SEED)
    assert draws.shape == (40, 12) and np.all(draws >= lo)
    assert np.all(draws[1::2] <= kc + 10.0 / sketch.length)      # (the uniform draws)
    np.testing.assert_array_equal(draws, random_rest_curvatures(problem, kc, 40, RANDOM_SEED))
    assert np.ptp(draws[1::2], axis=0).min() > 0.5 * (kc + 10.0 / sketch.length - lo).min()


def test_blocky_random_starts_hold_stretches_of_the_rod(wave, material):
    """The even draws are piecewise constant fractions of the box (per-arc bounds): at most
    RANDOM_BLOCKS runs along the rod, whole stretches on a side of the box in some, and a
    spread of the total rest turning that does not shrink with N, unlike draws that are
    independent in every arc (the reason for the blocks); inside a box with one infinite
    side too."""
    from test_projected import make_problem

    from rodopt.statics.candidates import RANDOM_BLOCKS, random_rest_curvatures

    spreads = {}
    for n in (10, 160):
        sketch = wave(n)
        kc = equilibrium_rest_curvatures(sketch, material.EI, material.q)
        lo, hi = kc - np.linspace(1.0, 2.0, n), kc + 1.5
        problem = make_problem(sketch, material, rest_curvature_bounds=(lo, hi))
        draws = random_rest_curvatures(problem, kc, 200, 7)
        frac = (draws[0::2] - lo) / (hi - lo)
        assert np.all((frac >= -1e-12) & (frac <= 1 + 1e-12))
        runs = 1 + np.sum(np.abs(np.diff(frac, axis=1)) > 1e-12, axis=1)
        assert runs.max() <= RANDOM_BLOCKS and runs.min() == 1
        assert np.mean(np.all(np.isclose(frac, 0.0) | np.isclose(frac, 1.0), axis=1)) > 0.05
        # the total rest turning's spread (radians) over the draws of each kind
        turn = draws @ sketch.lengths
        spreads[n] = (np.std(turn[0::2]), np.std(turn[1::2]))
    assert spreads[160][0] > 0.5 * spreads[10][0]
    assert spreads[160][1] < 0.5 * spreads[10][1]
    for n in (1, 2, 7):
        sketch = wave(n)
        kc = equilibrium_rest_curvatures(sketch, material.EI, material.q)
        for bounds in ((None, kc + 0.7), (kc - 0.7, None)):
            problem = make_problem(sketch, material, rest_curvature_bounds=bounds)
            draws = random_rest_curvatures(problem, kc, 400, 3)
            lo, hi = problem.rest
            assert np.all((draws >= lo) & (draws <= hi))
            side = hi if np.isfinite(hi).all() else lo
            assert np.any(np.isclose(draws, side, rtol=1e-12, atol=0.0))   # (blocks there)


@pytest.mark.parametrize("n, curvature, fast, asked, count", [
    (12, False, True, None, 2), (12, False, False, None, 8), (100, False, False, None, 8),
    (101, False, False, None, 2), (300, False, False, None, 2), (301, False, False, None, 0),
    (12, True, False, None, 0), (301, False, False, 5, 5), (12, True, True, 0, 0)])
def test_random_start_count_by_path(wave, material, n, curvature, fast, asked, count):
    """Step 7's count: two after the fast path, eight where the NLPs ran up to 100 arcs, two
    above up to 300 (rest bounds only: none with curvature bounds or above 300 arcs), and
    what the caller asks for on any problem."""
    from test_projected import make_problem

    from rodopt.statics import refine

    problem = make_problem(
        wave(n), material, rest_curvature_bounds=(-1.0, 1.0),
        curvature_bounds=(-50.0, 50.0) if curvature else None,
        options=None if asked is None else rodopt.SolverOptions(random_starts=asked))
    assert refine.random_start_count(problem, fast) == count


def test_random_starts_find_a_closer_stable_optimum():
    """A stiff curl (the battery's ``0326``: N = 15, EI = 1.3 q L^3, one-sided rest bounds):
    projected Newton from the sketch's baseline converges to a local optimum (the fast path;
    rms node distance 0.305 L with ``random_starts=0``); two random starts asked for reach
    another basin, 25 % closer (0.227 L); the default's first two do so too, and because
    they paid it draws on to eight, one closer still (0.208 L, as eight asked for), each
    verified independently and the same in a second call."""
    from rodopt.bench import battery, battery_run

    p = battery.problem(326)
    default = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    off = rodopt.inverse_statics(p.spline, p.material, **p.kwargs,
                                 options=rodopt.SolverOptions(random_starts=0))
    asked = rodopt.SolverOptions(random_starts=8)
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs, options=asked)
    two = rodopt.inverse_statics(p.spline, p.material, **p.kwargs,
                                 options=rodopt.SolverOptions(random_starts=2))
    assert "random starts" not in off.stats["strategy"]
    assert "random starts: 4 of 4" in default.stats["strategy"]
    assert "random starts paid: 6 more" in default.stats["strategy"]
    assert "paid" not in two.stats["strategy"] and "paid" not in res.stats["strategy"]
    assert "random starts: 16 of 16" in res.stats["strategy"]
    assert default.stats["polished_from"] == res.stats["polished_from"] == "random start"
    checks = [battery_run.check_answer(p, r.equilibrium, r.rest_curvatures)
              for r in (res, default, two, off)]
    assert all(c.ok for c in checks)
    assert checks[2].rms < 0.8 * checks[3].rms
    assert checks[0].rms < 0.95 * checks[2].rms
    assert abs(checks[1].rms / checks[0].rms - 1.0) < 1e-6
    for r, options in ((res, asked), (default, None)):
        again = rodopt.inverse_statics(p.spline, p.material, **p.kwargs, options=options)
        np.testing.assert_array_equal(again.rest_curvatures, r.rest_curvatures)


def test_random_starts_run_by_default_where_the_nlps_ran():
    """A soft stroke with a stability margin (the battery's ``0017``: N = 8, EI = 9.7e-5
    q L^3, one-sided rest bounds, ``stability="enforce"`` at 0.1): projected Newton stops
    at the stability limit, the NLPs run, the random starts follow by default; the polish
    of one of them stops on the stability limit, ranks first, and step 8's NLP polish of
    it is the answer, 26 % closer than without the starts (rms 0.0725 against 0.0976 L,
    ``random_starts=0``)."""
    from rodopt.bench import battery, battery_run

    p = battery.problem(17)
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    off = rodopt.inverse_statics(p.spline, p.material, **p.kwargs,
                                 options=rodopt.SolverOptions(random_starts=0))
    assert "random starts" in res.stats["strategy"] and "nlp-stable" in res.stats["strategy"]
    assert "random starts" not in off.stats["strategy"]
    assert res.stats["answer_source"] == "nlp-polish"
    assert res.stats["polished_from"] == "polished"
    checks = [battery_run.check_answer(p, r.equilibrium, r.rest_curvatures) for r in (res, off)]
    assert all(c.ok for c in checks)
    assert checks[0].rms < 0.8 * checks[1].rms


def test_random_starts_draw_on_when_the_first_paid(monkeypatch):
    """A hanging rod (the battery's ``0286``: N = 29, EI = 0.66 q L^3, one-sided rest
    bounds): the fast path's first two random starts polish to a closer optimum, so the
    default draws the next six of the same sequence too, and one of those lands 1.19 times
    closer still (rms 0.0036 against 0.0043 L without the rule, ``PAID_RTOL`` infinite);
    both verified independently. Where the first two do not pay (the bench's wave, N = 30)
    no more are drawn."""
    from rodopt.bench import battery
    from rodopt.bench.problems import MAT, bounded_case
    from rodopt.statics import refine

    p = battery.problem(286)
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert "random starts: 4 of 4" in res.stats["strategy"]
    assert "random starts paid: 6 more" in res.stats["strategy"]
    assert res.stats["polished_from"] == "random start"
    monkeypatch.setattr(refine, "PAID_RTOL", np.inf)
    before = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert "paid" not in before.stats["strategy"]
    assert_closer_verified(p, res, before, 1.15)
    monkeypatch.undo()
    spline, bounds = bounded_case(30)
    wave = rodopt.inverse_statics(spline, MAT, rest_curvature_bounds=bounds)
    assert "random starts: 4 of 4" in wave.stats["strategy"]
    assert "paid" not in wave.stats["strategy"]


def test_polishes_that_reach_an_earlier_end_stop_with_the_same_answer(monkeypatch):
    """The bench's wave (N = 30): both random draws settle alike from the sketch and from
    their rest shapes (verified once each) and their polishes reach the fast path's end
    (``"joined"``); the answer is the one without joins (``JOIN_ATOL`` negative: every
    polish runs to its end) to 1e-9 L, and verified independently. ``0219`` (a rising rod,
    N = 81): its random starts' polishes end apart, none joins."""
    from rodopt.bench import battery, battery_run
    from rodopt.bench.problems import MAT, bounded_case
    from rodopt.statics import projected

    spline, bounds = bounded_case(30)
    res = rodopt.inverse_statics(spline, MAT, rest_curvature_bounds=bounds)
    log = res.stats["strategy"]
    assert "random starts: 4 of 4 settled and verified (2 alike)" in log
    assert log.count("polished: joined the end of the polish from baseline") == 2
    assert_verified(res, spline, MAT, bounds)
    monkeypatch.setattr(projected, "JOIN_ATOL", -1.0)
    alone = rodopt.inverse_statics(spline, MAT, rest_curvature_bounds=bounds)
    assert "joined" not in alone.stats["strategy"]
    moved = np.max(np.abs(res.equilibrium.nodes() - alone.equilibrium.nodes()))
    assert moved < 1e-9 * spline.length
    monkeypatch.undo()
    p = battery.problem(219)
    rising = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert "joined" not in rising.stats["strategy"]
    assert battery_run.check_answer(p, rising.equilibrium, rising.rest_curvatures).ok


def test_more_random_starts_asked_for_land_no_farther():
    """Every distinct settled start is polished (no cap), so sixteen starts asked for are a
    superset of eight: on the seed-2 battery's ``0108`` (a wave, N = 9, symmetric bounds)
    sixteen with the earlier cap of 16 polishes answered 1.18 times farther than eight (rms
    0.0533 against 0.0452 L: the best start was left out); now as close, verified."""
    from rodopt.bench import battery, battery_run

    p = battery.problem(108, 2)
    res = {k: rodopt.inverse_statics(p.spline, p.material, **p.kwargs,
                                     options=rodopt.SolverOptions(random_starts=k))
           for k in (8, 16)}
    checks = {k: battery_run.check_answer(p, r.equilibrium, r.rest_curvatures)
              for k, r in res.items()}
    assert all(c.ok for c in checks.values())
    assert " of 32 settled and verified" in res[16].stats["strategy"]
    assert checks[16].rms <= checks[8].rms * (1.0 + 1e-9)


@pytest.mark.parametrize("index", [153, 163])
def test_random_starts_asked_for_run_on_any_problem(index):
    """``random_starts`` asked for is honoured beyond the default's range: ``0153`` (N = 35,
    rest bounds, the fast path's answer at rms 0.177 L without starts, 0.056 L with two
    asked for) 4.4 times closer with four (0.040 L), polished, as the default (whose first
    two paid, so it drew eight); ``0163`` (N = 14,
    curvature bounds: no starts by default) settled and verified against the curvature
    bounds (none passes there; the answer stays the NLP's)."""
    from rodopt.bench import battery, battery_run

    p = battery.problem(index)
    default = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    off = rodopt.inverse_statics(p.spline, p.material, **p.kwargs,
                                 options=rodopt.SolverOptions(random_starts=0))
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs,
                                 options=rodopt.SolverOptions(random_starts=4))
    assert "random starts" not in off.stats["strategy"]
    assert "random starts: " in res.stats["strategy"] and " of 8 settled" in res.stats["strategy"]
    checks = [battery_run.check_answer(p, r.equilibrium, r.rest_curvatures)
              for r in (res, default, off)]
    assert all(c.ok for c in checks)
    if index == 153:
        assert "random starts: 4 of 4" in default.stats["strategy"]
        assert "random starts paid" in default.stats["strategy"]
        assert res.stats["polished_from"] == "random start"
        assert checks[0].rms < 0.3 * checks[2].rms
        assert checks[1].rms <= checks[0].rms * (1.0 + 1e-6)
    else:
        assert "random starts" not in default.stats["strategy"]
        assert checks[0].rms == checks[1].rms == checks[2].rms


def test_random_starts_option_is_checked():
    for bad in (-1, 2.5, True, "8"):
        with pytest.raises(rodopt.InputError, match="random_starts"):
            rodopt.SolverOptions(random_starts=bad)
    assert rodopt.SolverOptions(random_starts=3).to_dict()["random_starts"] == 3


def test_battery_command_passes_random_starts(capsys, tmp_path):
    """``python -m rodopt.bench.battery_run --random-starts K`` solves with
    ``SolverOptions(random_starts=K)`` (``0326``: rms 0.227 L with eight, 0.305 without);
    a negative K is refused, naming the option."""
    from rodopt.bench import battery_run

    rows = {}
    for k in (8, 0):
        path = tmp_path / f"rows{k}.csv"
        assert battery_run.main(["--first", "326", "--count", "1", "--methods", "auto",
                                 "--random-starts", str(k), "--csv", str(path)]) == 0
        assert "1 problems (seed 0, from 326)" in capsys.readouterr().out
        (rows[k],) = battery_run.load_rows(path)
    assert rows[8]["status"] == rows[0]["status"] == "ok"
    assert float(rows[8]["rms"]) < 0.8 * float(rows[0]["rms"])
    with pytest.raises(SystemExit):
        battery_run.main(["--count", "1", "--random-starts", "-1"])
    assert "--random-starts: expected an integer >= 0, got -1" in capsys.readouterr().err


def test_battery_wide_variant_is_auto_with_random_starts(tmp_path):
    """The battery's ``auto-wide`` is ``auto`` with ``SolverOptions(random_starts=8)``: on
    ``0283`` (an arch with zero-excluding bounds, N = 17, where the default's first two
    random starts do not pay) the same answer, bitwise,
    as ``--random-starts 8``, closer than ``auto``'s (rms 0.0307 against 0.0506 L), and
    ``auto``'s is counted in the gap against it."""
    from rodopt.bench import battery, battery_run

    path = tmp_path / "rows.csv"
    assert battery_run.main(["--first", "283", "--count", "1", "--methods", "auto,auto-wide",
                             "--csv", str(path)]) == 0
    auto, wide = battery_run.load_rows(path)
    assert (auto["method"], wide["method"]) == ("auto", "auto-wide")
    assert auto["status"] == wide["status"] == "ok"
    assert float(wide["rms"]) < 0.8 * float(auto["rms"])
    p = battery.problem(283)
    asked = rodopt.inverse_statics(p.spline, p.material, options=rodopt.SolverOptions(
        random_starts=8), **p.kwargs)
    assert wide["k0_digest"] == hashlib.sha1(np.ascontiguousarray(
        asked.rest_curvatures).tobytes()).hexdigest()
    default = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert "random starts: " in default.stats["strategy"]
    assert "paid" not in default.stats["strategy"]
    (rec_auto, rec_wide) = battery_run.summarize([auto, wide])
    assert (rec_auto["gap_over_1pct"], rec_wide["gap_over_1pct"]) == (1, 0)


def test_nlp_polish_moves_along_the_stability_limit():
    """A soft curl with ``stability="enforce"`` (the battery's ``0416``: N = 4, EI = 7.6e-5
    q L^3, rest bounds at half the closed form's range, margin 0, so the NLPs' floor 1e-6
    EI): the NLPs' optima sit on the stability limit, where projected Newton's polish cannot
    move (its trials leave the stable branch). ``nlp-angles`` with the stability constraint
    from the best of them at the polish's node-angle weight moves along the limit: 1.2 times
    closer to the sketch than ``nlp-angles`` by name (rms 0.348 against 0.416 L), verified
    independently, still on the limit. (Random starts off: since all of them are polished,
    one lands 1.05 times closer still (rms 0.332 L), off the limit.)"""
    from rodopt.bench import battery, battery_run

    p = battery.problem(416)
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs,
                                 options=rodopt.SolverOptions(random_starts=0))
    by_name = rodopt.inverse_statics(p.spline, p.material, **dict(p.kwargs, method="nlp-angles"))
    assert res.stats["answer_source"] == "nlp-polish"
    assert res.stats["polished_from"] != "nlp-polish"
    checks = [battery_run.check_answer(p, r.equilibrium, r.rest_curvatures)
              for r in (res, by_name)]
    assert all(c.ok for c in checks)
    assert checks[0].rms < checks[1].rms / 1.15
    floor = 1e-6 / (1.0 + 1e-6) * p.material.EI
    assert abs(checks[0].min_eigenvalue / floor - 1.0) < 1e-4


def test_nlp_curvature_start_beyond_projected_newton(monkeypatch):
    """Above projected Newton's 100 arcs, with rest bounds only, ``nlp-curvature`` from the
    NLPs' start too (the battery's ``0238``: a hanging rod, N = 145, bounds that exclude
    zero): another IPOPT path in curvature coordinates, to an optimum 1.05 times closer to
    the sketch than without it, verified independently (both without random starts, whose
    polish is 2.7 times closer still)."""
    from rodopt.bench import battery
    from rodopt.statics import bounded, refine

    monkeypatch.setattr(refine, "HIGH_RANDOM_STARTS", 0)
    p = battery.problem(238)
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert "nlp-curvature: verified" in res.stats["strategy"]
    monkeypatch.setattr(bounded, "CURVATURE_START_MAX_N", 100)
    without = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert "nlp-curvature" not in without.stats["strategy"]
    assert_closer_verified(p, res, without, 1.04)


def test_nlp_polish_starts_from_a_polish_that_stopped(monkeypatch):
    """The battery's ``0203`` (a fiddlehead stroke with zero-excluding rest bounds, N = 128,
    EI = 5.1 q L^3): polishes stop at their iteration limit (random starts' among them)
    and one that stopped ranks first (score 0.561; the NLPs' answers are farther); step 8
    starts from that polish and its answer is 1.13 times closer to the sketch than the polish itself, verified
    independently. (Until the blocky random starts of 2026-12-25 this was ``0411``.)"""
    from rodopt.bench import battery
    from rodopt.statics import refine

    p = battery.problem(203)
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert "polished: max_iter" in res.stats["strategy"]
    assert res.stats["answer_source"] == "nlp-polish"
    assert res.stats["polished_from"] == "polished"
    monkeypatch.setattr(refine, "stopped_polish", lambda cand: False)
    before = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert before.stats["answer_source"] == "polished"
    assert "nlp-polish" not in before.stats["strategy"]
    assert_closer_verified(p, res, before, 1.1)


def test_nlp_polish_stops_at_its_largest_n(monkeypatch):
    """Step 8 runs only up to ``NLP_POLISH_MAX_N`` arcs: above, the NLP's answer stands."""
    from rodopt.bench import battery
    from rodopt.statics import refine

    monkeypatch.setattr(refine, "NLP_POLISH_MAX_N", 3)
    p = battery.problem(416)                          # N = 4
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert "nlp-polish" not in res.stats["strategy"]
    assert res.stats["answer_source"] != "nlp-polish"


def test_nlp_polish_starts_from_a_close_nlp_answer(monkeypatch):
    """The battery's ``0332`` (a curl, N = 7, curvature and rest bounds): the settled clipped
    sketch ranks first, the NLP's answer scores within 1.25 times of it; step 8 from that
    NLP answer ends 1.08 times closer to the sketch than from nothing (the ratio at 1: the
    earlier rule), verified independently."""
    from rodopt.bench import battery
    from rodopt.statics import refine

    p = battery.problem(332)
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    monkeypatch.setattr(refine, "NLP_POLISH_START_RATIO", 1.0)
    before = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert res.stats["answer_source"] == "nlp-polish"
    assert before.stats["answer_source"] != "nlp-polish"
    assert_closer_verified(p, res, before, 1.05)


@pytest.mark.parametrize("index, gain", [(312, 1.2), (247, 1.05)])
def test_random_starts_all_polished_and_up_to_100_arcs(monkeypatch, index, gain):
    """Every distinct random start is polished, up to 100 arcs where the NLPs ran: ``0312``
    (a wave with per-arc bounds, N = 20) 1.31 times closer to the sketch than with the best
    three polished (the earlier rule), ``0247`` (an arch, N = 41) 1.07 times closer than
    without random starts (the earlier limit, 30 arcs); verified independently."""
    from rodopt.bench import battery
    from rodopt.statics import refine

    p = battery.problem(index)
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    monkeypatch.setattr(refine, "RANDOM_STARTS_MAX_N", 30)
    monkeypatch.setattr(refine, "HIGH_RANDOM_STARTS", 0)
    monkeypatch.setattr(refine, "RANDOM_POLISHES", 3)
    before = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert res.stats["polished_from"] == "random start"
    assert ("random starts" in before.stats["strategy"]) == (p.n <= 30)
    assert_closer_verified(p, res, before, gain)


def test_polishes_join_only_ends_that_converged(monkeypatch):
    """``refine.run_projected`` keeps a polish's end for later polishes to join only when it
    converged and verified (a run passing by an end that stopped short could still go
    lower): the battery's ``0036`` (a wave, N = 32), a polish cut at two iterations leaves no
    end; the full polish from the same start converges and leaves one; a third from that
    start stops on reaching it, with no new candidate."""
    from rodopt.bench import battery
    from rodopt.statics import candidates, refine
    from rodopt.statics.problem import InverseProblem

    p = battery.problem(36)
    defaults = dict(rest_curvature_bounds=None, curvature_bounds=None, stability="check",
                    stiffness="given", method="auto", stiffness_bounds=None, smoothness=0.0,
                    tangent_weight=1.0, stability_margin=0.01, shape_tolerance=0.0,
                    options=None)
    problem = InverseProblem.from_arguments(p.spline, p.material, **{**defaults, **p.kwargs})
    col, log = candidates.Collector(problem), []
    k0 = equilibrium_rest_curvatures(problem.spline, problem.material.EI, problem.q)
    seed = col.settle_and_add("baseline", problem.spline.angles(), k0)
    weight = refine.polish_weight(problem)
    monkeypatch.setattr(refine, "projected_max_iter", lambda n: 2)
    status, cut = refine.run_projected(problem, col, seed, log, "polished", weight=weight)
    assert status == "max_iter" and cut.verified and col.ends == []
    monkeypatch.undo()
    status, full = refine.run_projected(problem, col, seed, log, "polished", weight=weight)
    assert status == "converged" and full.verified and len(col.ends) == 1
    assert full.score < cut.score
    count = len(col.items)
    status, none = refine.run_projected(problem, col, seed, log, "polished", weight=weight)
    assert (status, none) == ("joined", None) and len(col.items) == count
    assert log[-1] == "polished: joined the end of the polish from baseline"


def test_the_answer_is_never_worse_than_the_baseline_from_the_rest_shape():
    """A wave with per-arc rest bounds (the seed-3 battery's ``0162``: N = 36, EI = 0.043
    q L^3): projected Newton from the baseline settled from the sketch converges (the fast
    path) to 0.1155 L rms, while the clipped closed form settled from its own rest shape
    lies at 0.1086 L; that baseline is a candidate on every path, so the answer (its
    polish) is no farther than it (0.064 L), verified independently."""
    from rodopt.bench import battery, battery_run

    p = battery.problem(162, 3)
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    check = battery_run.check_answer(p, res.equilibrium, res.rest_curvatures)
    assert check.ok
    base = battery_run.baseline(p)
    assert base is not None and check.rms <= base
    assert any(a["source"] == "baseline from rest" for a in res.alternatives)
    assert res.stats["polished_from"] == "baseline from rest"


def test_curvatures_at_rounding_level_beyond_a_bound_are_put_on_it():
    """A drawn cusp with curvature bounds (the seed-3 battery's ``0425``: a tornado stroke,
    N = 32, |k| up to 2.6e7 1/m): the NLP meets the curvature rows to its tolerance, 2.5e-12
    of ``k`` beyond the bound; the answer's curvatures are put on it (within the
    verification's allowance, the residual verified after), so they lie inside the bounds
    exactly, and the battery's independent check (allowance 1e-12 of the bound plus the
    rounding of ``diff(theta) / l``) passes."""
    from rodopt.bench import battery, battery_run

    p = battery.problem(425, 3)
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert battery_run.check_answer(p, res.equilibrium, res.rest_curvatures).ok
    lo, hi = p.kwargs["curvature_bounds"]
    k = res.equilibrium.curvatures
    assert np.all(k >= lo) and np.all(k <= hi)
    assert res.stats["bound_violation"] == 0.0


def test_snap_curvatures_moves_only_rounding_level_excesses():
    """Each side's allowance is ``1e-9 max(1/L, |that bound|)`` (L = 1.5 here): entries
    beyond a finite bound by at most that are put on it, from above and from below;
    others, infinite sides and NaN stay; nothing to move returns the same object."""
    spline = rodopt.ArcSpline([0.5] * 6, [1.0 + 1e-11, 2.0, -3.0 - 1e-3, -3.0 - 2e-9,
                                          5.0, -7.0])
    lo = np.array([-3.0, -3.0, -3.0, -3.0, -np.inf, -np.inf])
    hi = np.array([1.0, 1.0, 1.0, 1.0, np.inf, 0.0])
    out = acceptance.snap_curvatures(spline, (lo, hi))
    np.testing.assert_array_equal(out.curvatures, [1.0, 2.0, -3.0 - 1e-3, -3.0, 5.0, -7.0])
    np.testing.assert_array_equal(out.lengths, spline.lengths)
    assert out.theta0 == spline.theta0
    assert acceptance.snap_curvatures(out, (np.full(6, -9.0), np.full(6, 9.0))) is out
    # an asymmetric box: the allowance of the side crossed, not of the wider one (the
    # verification's, which sizes by both, still accepts this entry as it is)
    near_zero = rodopt.ArcSpline([1.0], [5e-6])
    assert acceptance.snap_curvatures(near_zero, (np.array([-1e4]), np.array([0.0]))) \
        is near_zero
    assert acceptance.excess(near_zero.curvatures, (np.array([-1e4]), np.array([0.0])),
                             acceptance.CURVATURE_RTOL, 1.0) == 0.0



@pytest.mark.parametrize("n, scale, curvature, stability", [
    (12, 1.0, False, "check"),        # stiff: projected Newton converges (the fast path)
    (12, 1e-3, False, "check"),       # soft: the rest shape's baseline before the second run
    (16, 1e-2, False, "enforce"),     # a margin: the NLPs
    (120, 1.0, False, "check"),       # above projected Newton's range
    (12, 1.0, True, "check"),         # curvature bounds the sketch misses
])
def test_every_path_settles_both_baselines(wave, monkeypatch, n, scale, curvature, stability):
    """The clipped closed form settled from the sketch and from its own rest shape (and, with
    curvature bounds the sketch misses, from the unclipped sketch) are candidates on every path
    of ``auto``, each exactly once; the answer ranks no lower than any of them."""
    from rodopt.statics import candidates

    settled = []
    original = candidates.Collector.settle_and_add

    def record(self, source, *args, **kwargs):
        cand = original(self, source, *args, **kwargs)
        settled.append((source, cand))
        return cand

    monkeypatch.setattr(candidates.Collector, "settle_and_add", record)
    sketch = wave(n, origin=(0.0, 0.0))
    mat = rodopt.Material(EI=scale * 0.981 * sketch.length**3, rhoS=0.1)
    k0 = equilibrium_rest_curvatures(sketch, mat.EI, mat.q)
    bound = 0.5 * np.max(np.abs(k0))
    kw = {"rest_curvature_bounds": (-bound, bound), "stability": stability}
    if curvature:
        kw["curvature_bounds"] = (-0.8 * np.max(np.abs(sketch.curvatures)),
                                  0.8 * np.max(np.abs(sketch.curvatures)))
    res = rodopt.inverse_statics(sketch, mat, **kw)
    sources = [s for s, _ in settled]
    expected = ["baseline", "baseline from rest"] + (["baseline from sketch"] if curvature else [])
    for name in expected:
        assert sources.count(name) == 1, (name, sources)
    best = res.alternatives[0]["score"]
    assert all(c.score >= best for s, c in settled if s in expected and c is not None
               and c.verified)


def test_a_formulation_by_name_does_not_answer_with_an_unstable_optimum(wave):
    """With ``stability="check"`` (the default) a bounded solve answers only with a stable
    equilibrium, so a formulation by name whose optimum is unstable raises, naming the
    remedies; ``stability="any"`` returns that equilibrium, reported unstable; ``auto`` a
    stable one. Bounds the closed form meets, EI half the sketch's EI_c: ``nlp-reduced``'s
    optimum is the sketch itself. A curl with curvature bounds (the seed-3 battery's
    ``0086``, N = 7): ``nlp-angles`` converges to an unstable equilibrium. A curved arch
    with curvature bounds (seed 3's ``0037``, N = 59), where ``nlp-angles`` converged to an
    unstable equilibrium too, is now refused before any solve: no shape inside its
    curvature bounds is stable (:mod:`rodopt.statics.instability`)."""
    from rodopt.bench import battery

    sketch = wave(16, theta0=1.2)
    ec = rodopt.critical_stiffness(sketch, 1.0, 9.81)
    mat = rodopt.Material(EI=0.5 * ec, rhoS=1.0)
    k0 = equilibrium_rest_curvatures(sketch, mat.EI, mat.q)
    kw = {"rest_curvature_bounds": (k0.min() - 1.0, k0.max() + 1.0)}
    p = battery.problem(37, 3)
    for method in ("auto", "nlp-angles"):
        with pytest.raises(rodopt.InfeasibleError, match="no stable equilibrium exists"):
            rodopt.inverse_statics(p.spline, p.material, **p.kwargs, method=method)
    p = battery.problem(86, 3)
    for spline, material, kwargs, method in ((sketch, mat, kw, "nlp-reduced"),
                                             (p.spline, p.material, p.kwargs, "nlp-angles")):
        with pytest.raises(rodopt.SolverError, match="unstable equilibrium.*method='auto'") as err:
            rodopt.inverse_statics(spline, material, **kwargs, method=method)
        assert err.value.stats["status"] == "unstable optimum"
        assert err.value.stats["success"] is False and "shape_rms" in err.value.stats
        # (the remedies offered are ones the formulation accepts)
        assert ("stability='enforce'" in str(err.value)) == (method == "nlp-angles")
        anyway = rodopt.inverse_statics(spline, material, **dict(kwargs, stability="any"),
                                        method=method)
        assert anyway.stable is False
    assert rodopt.inverse_statics(sketch, mat, **kw).stable
    assert rodopt.inverse_statics(p.spline, p.material, **p.kwargs).stable
