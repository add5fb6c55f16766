"""Projected Newton on the rest curvatures (rodopt.statics.projected) and the energy pieces
it needs: derivatives against finite differences, the box QP against its optimality
conditions, answers against nlp-angles and the project's verification."""

import dataclasses

import numpy as np
import pytest

import rodopt
from rodopt import energy
from rodopt.bench import battery, battery_run
from rodopt.geometry import ArcSpline
from rodopt.statics import boxqp, projected
from rodopt.statics.objective import objective
from rodopt.statics.problem import InverseProblem

DEFAULTS = {"rest_curvature_bounds": None, "curvature_bounds": None, "stability": "check",
            "stiffness": "given", "method": "auto", "stiffness_bounds": None, "smoothness": 0.0,
            "tangent_weight": 1.0, "stability_margin": 0.01, "shape_tolerance": 0.0,
            "options": None}


def make_problem(spline, material, **kwargs):
    return InverseProblem.from_arguments(spline, material, **dict(DEFAULTS, **kwargs))


def random_rod(rng, n):
    """Lengths, node angles (about a third of the arcs straight: zero curvature) and k0."""
    lengths = rng.uniform(0.05, 0.3, n)
    turning = np.where(rng.random(n) < 0.3, 0.0, rng.normal(size=n) * 0.8)
    angles = np.cumsum(np.concatenate(([rng.normal()], turning)))
    return lengths, angles, rng.normal(size=n)


@pytest.mark.parametrize("n", [1, 2, 7, 40])
def test_fused_terms_equal_the_separate_functions(n):
    rng = np.random.default_rng(n)
    lengths, angles, k0 = random_rod(rng, n)
    e, g, d, o = energy.terms_angles(lengths, angles, k0, 0.7, 9.81)
    assert e == energy.potential_angles(lengths, angles, k0, 0.7, 9.81)
    np.testing.assert_array_equal(g, energy.gradient_angles(lengths, angles, k0, 0.7, 9.81))
    d2, o2 = energy.hessian_angles(lengths, angles, 0.7, 9.81)
    np.testing.assert_array_equal(d, d2)
    np.testing.assert_array_equal(o, o2)


@pytest.mark.parametrize("n", [1, 3, 25])
def test_hessian_derivative_against_finite_differences(n):
    rng = np.random.default_rng(10 + n)
    lengths, angles, _ = random_rod(rng, n)
    direction = rng.normal(size=n)
    w_d, w_o = energy.hessian_derivative_angles(lengths, angles, 9.81, direction)
    h = 1e-5
    plus, minus = angles.copy(), angles.copy()
    plus[1:] += h * direction
    minus[1:] -= h * direction
    dp, op = energy.hessian_angles(lengths, plus, 1.0, 9.81)
    dm, om = energy.hessian_angles(lengths, minus, 1.0, 9.81)
    scale = np.abs(w_d).max()
    np.testing.assert_allclose(w_d, (dp - dm) / (2 * h), atol=1e-8 * scale)
    np.testing.assert_allclose(w_o, (op - om) / (2 * h), atol=1e-8 * scale)


def test_reduced_derivatives_against_finite_differences(wave):
    """grad F and hess F (through dtheta/dk0 and the Hessian's derivative along the
    adjoint) against central differences of F and grad F over settled equilibria."""
    sketch = wave(9, theta0=0.4)
    mat = rodopt.Material(EI=0.8, rhoS=1.0)
    k0c = energy.equilibrium_rest_curvatures(sketch, mat.EI, mat.q)
    problem = make_problem(sketch, mat, smoothness=0.01,
                           rest_curvature_bounds=(-0.5 * np.abs(k0c).max(), np.inf))
    ctx = projected._Context(problem)
    k0, theta = start_of(problem)
    start = ctx.point(k0, theta)
    assert start is not None
    # the objective of the point is the NLPs' objective
    assert start.value == pytest.approx(objective(ctx.data, start.theta, k0), rel=1e-13)
    n, h = k0.size, 1e-6
    fd_grad, fd_hess = np.zeros(n), np.zeros((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        a, b = ctx.point(k0 + e, start.theta), ctx.point(k0 - e, start.theta)
        fd_grad[j] = (a.value - b.value) / (2 * h)
        fd_hess[:, j] = (a.grad - b.grad) / (2 * h)
    np.testing.assert_allclose(start.grad, fd_grad, atol=1e-8 * np.abs(fd_grad).max())
    np.testing.assert_allclose(start.hess, fd_hess, atol=1e-7 * np.abs(fd_hess).max())
    np.testing.assert_allclose(start.hess, start.hess.T, atol=1e-12 * np.abs(start.hess).max())


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("conditioning", [1e-1, 1e-6])
def test_box_qp_meets_its_optimality_conditions(seed, conditioning):
    """The minimiser of a convex box QP is where the projected gradient vanishes."""
    rng = np.random.default_rng(seed)
    n = [3, 8, 30, 60, 5, 12][seed]
    U, _ = np.linalg.qr(rng.normal(size=(n, n)))
    H = (U * np.logspace(0, np.log10(conditioning), n)) @ U.T
    g = rng.normal(size=n)
    lo, hi = -rng.uniform(0, 1, n), rng.uniform(0, 1, n)
    lo[rng.random(n) < 0.2] = -np.inf
    d, model, _ = projected.box_qp(H, g, lo, hi)
    assert np.all(d >= lo) and np.all(d <= hi)
    grad = g + H @ d
    assert np.max(np.abs(d - np.clip(d - grad, lo, hi))) <= 1e-7 * np.abs(g).max()
    assert model == pytest.approx(g @ d + 0.5 * d @ H @ d, rel=1e-12)
    assert model <= 0.0


@pytest.mark.parametrize("seed", range(8))
def test_primal_active_set_reaches_the_box_minimiser_from_any_face(seed):
    """The fallback for cycling active sets: from a random face (entries held on random
    bounds), it ends at the KKT point, the same as gradient projection run to its end."""
    rng = np.random.default_rng(100 + seed)
    n = [4, 10, 30, 60, 100, 7, 20, 45][seed]
    U, _ = np.linalg.qr(rng.normal(size=(n, n)))
    H = (U * np.logspace(0, -rng.uniform(1, 8), n)) @ U.T
    g = rng.normal(size=n) * 10 ** rng.uniform(-3, 3)
    lo, hi = -rng.uniform(0, 1, n), rng.uniform(0, 1, n)
    lo[rng.random(n) < 0.1] = -np.inf
    hi[rng.random(n) < 0.1] = np.inf
    held = rng.random(n) < 0.5
    d0 = np.where(held, np.where(rng.random(n) < 0.5, lo, hi), 0.0)
    d0 = np.where(np.isfinite(d0), d0, 0.0)
    d, settled = boxqp._primal_active_set(H, g, lo, hi, d0, ~(held & np.isfinite(d0)),
                                              4 * n + 10)
    assert settled
    assert np.all(d >= lo) and np.all(d <= hi)
    grad = g + H @ d
    assert np.max(np.abs(d - np.clip(d - grad, lo, hi))) <= 1e-9 * np.abs(g).max()
    ref = boxqp._gradient_projection_qp(H, g, lo, hi, np.zeros(n), max_iter=500)
    model = g @ d + 0.5 * d @ H @ d
    assert model <= g @ ref + 0.5 * ref @ H @ ref + 1e-12 * abs(model)


def test_box_qp_nonconvex_model_still_descends():
    H = np.diag([1.0, -2.0, 0.5])
    g = np.array([1.0, 0.1, -1.0])
    d, model, _ = projected.box_qp(H, g, -np.ones(3), np.ones(3))
    assert g @ d < 0 and model < 0


def battery_problem(index):
    p = battery.problem(index)
    return p, make_problem(p.spline, p.material, **p.kwargs)


def start_of(problem):
    k0 = np.clip(energy.equilibrium_rest_curvatures(problem.spline, problem.material.EI,
                                                    problem.q), *problem.rest)
    theta = rodopt.statics.bounded.settle(problem.spline.lengths, k0, problem.material.EI,
                                          problem.q, problem.spline.angles())
    return k0, theta


@pytest.mark.parametrize("index", [36, 3, 51])
def test_converges_to_the_nlp_optimum(index):
    """Stiff rods with active bounds (a wave at 0.3 of its rest curvatures, N = 32; a rising
    rod, N = 116, and one at 0.3, N = 108): the answer is verified independently
    and its objective is nlp-angles' to 1e-7."""
    p, problem = battery_problem(index)
    k0, theta = start_of(problem)
    res = projected.solve_projected(problem, k0, theta)
    assert res.converged and res.stats["status"] == "converged"
    eq = ArcSpline.from_angles(p.spline.lengths, res.angles, p.spline.origin)
    verdict = battery_run.check_answer(p, eq, res.rest_curvatures)
    assert verdict.ok, verdict.reason
    ref = rodopt.inverse_statics(p.spline, p.material, method="nlp-angles", **p.kwargs)
    data = problem.data(problem.material.EI)
    f_ref = objective(data, ref.equilibrium.angles(), ref.rest_curvatures)
    assert res.objective <= f_ref * (1 + 1e-7)
    assert res.objective == pytest.approx(objective(data, res.angles, res.rest_curvatures),
                                          rel=1e-13)
    # never worse than where it started
    start = objective(data, theta, k0)
    assert res.objective <= start


def test_auto_answers_with_projected_and_is_deterministic():
    p36, _ = battery_problem(36)
    first = rodopt.inverse_statics(p36.spline, p36.material, **p36.kwargs)
    assert first.stats["answer_source"] in ("projected", "polished")
    assert first.stats["method"] == "projected"
    for other in (3, 98, 2):
        q, _ = battery_problem(other)
        rodopt.inverse_statics(q.spline, q.material, **q.kwargs)
    again = rodopt.inverse_statics(p36.spline, p36.material, **p36.kwargs)
    np.testing.assert_array_equal(first.rest_curvatures, again.rest_curvatures)
    np.testing.assert_array_equal(first.equilibrium.angles(), again.equilibrium.angles())


def test_enforced_margin_is_met_by_the_projected_answer():
    """stability="enforce" (margin 0.01 or 0.1): the iterates keep H - m/(1+m) EI K positive
    definite, so the converged answer meets the margin (checked independently)."""
    for index in (1, 13):
        p, _ = battery_problem(index)
        assert p.kwargs["stability"] == "enforce"
        res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
        assert res.stats["answer_source"] in ("projected", "polished")
        verdict = battery_run.check_answer(p, res.equilibrium, res.rest_curvatures)
        assert verdict.ok, verdict.reason
        margin = p.kwargs["stability_margin"]
        assert res.critical_stiffness * (1 + margin) <= p.material.EI * (1 + 1e-9)


def test_the_polish_minimises_the_ranking_score():
    """The optimum at the NLPs' node-angle weight 1 trades node distance for angle error;
    ``auto`` polishes by projected Newton at weight 1e-3 (continued from that optimum, and
    from the baseline, which is closer here): the answer is 3 times closer to the sketch
    than the weight-1 optimum, and it is a local minimum of the polish objective: no small
    admissible change of k0 (each settled by forward statics from the answer) lowers it."""
    p, problem_one = battery_problem(244)     # hanging rod, per-arc rest bounds, N = 11
    res = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert res.stats["answer_source"] == "polished"
    weight_one = projected.solve_projected(problem_one, *start_of(problem_one))
    assert weight_one.converged
    assert (np.sqrt(np.mean(np.sum((ArcSpline.from_angles(p.spline.lengths, weight_one.angles,
                                                          p.spline.origin).nodes()
                                     - p.spline.nodes()) ** 2, axis=1)))
            > 3.0 * res.stats["shape_rms"])
    problem = make_problem(p.spline, p.material, tangent_weight=1e-3, **{
        k: v for k, v in p.kwargs.items() if k != "stability"})
    data = problem.data(p.material.EI)
    lo, hi = problem.rest
    k0, angles = res.rest_curvatures, res.equilibrium.angles()
    value = objective(data, angles, k0)
    rng = np.random.default_rng(5)
    step = 1e-5 * np.max(np.abs(k0))
    for _ in range(20):
        trial = np.clip(k0 + step * rng.normal(size=k0.size), lo, hi)
        settled = rodopt.forward_statics(p.spline.lengths, trial, p.material, p.spline.theta0,
                                         p.spline.origin, initial=res.equilibrium)
        assert objective(data, settled.angles(), trial) >= value * (1 - 1e-10)


def test_the_polish_continues_a_converged_run_and_only_then():
    """``polish_weight``: the run at w_t = 1 hands over once nearly converged, the polish
    converges at its own weight from there, closer to the sketch in node distance; a box QP
    that fails (a zero step where the projected gradient is not zero) is no KKT point: the
    run reports the polish stalled and the run not converged."""
    p, problem = battery_problem(36)
    k0, theta = start_of(problem)
    plain = projected.solve_projected(problem, k0, theta)
    polished = projected.solve_projected(problem, k0, theta, polish_weight=1e-3)
    assert plain.converged and polished.converged and polished.stats["polished"]
    assert polished.stats["polish_status"] == "converged" and polished.stats["first_stage_kkt"]
    data = problem.data(problem.material.EI)
    score = [objective(data, r.angles, r.rest_curvatures, tangent=False) for r in (plain, polished)]
    assert score[1] < score[0]
    assert polished.stats["first_stage_score"] >= score[1]
    real = projected.box_qp
    try:
        projected.box_qp = lambda H, g, lo, hi, **kw: (np.zeros_like(g), 0.0, False)
        failed = projected.solve_projected(problem, k0, theta, polish_weight=1e-3)
    finally:
        projected.box_qp = real
    assert not failed.converged and failed.stats["status"] == "stalled"
    assert failed.stats["polish_status"] == "stalled" and not failed.stats["first_stage_kkt"]


@pytest.mark.parametrize("n", [1, 6, 40])
def test_gradient_and_gravity_hessian_are_the_separate_functions(n):
    """What verification evaluates once equals the gradient and gravity Hessian of their own
    (the gradient to rounding: its moments come from a series of one more order)."""
    rng = np.random.default_rng(10 + n)
    lengths, angles, k0 = random_rod(rng, n)
    grad, g_diag, g_off = energy.gradient_and_gravity_hessian(lengths, angles, k0, 0.7, 9.81)
    alone = energy.gradient_angles(lengths, angles, k0, 0.7, 9.81)
    np.testing.assert_allclose(grad, alone, rtol=1e-14, atol=1e-14 * np.max(np.abs(alone)))
    diag, off = energy.hessian_angles(lengths, angles, 0.0, 9.81)
    np.testing.assert_array_equal(g_diag, diag)
    np.testing.assert_array_equal(g_off, off)


def test_a_run_that_reaches_an_earlier_end_stops_there():
    """``joins``: a polish from near the end of an earlier one (the end's rest curvatures
    moved by 0.5 % of the box, settled) stops as ``"joined"`` with that end's index, not
    converged; without ``joins`` it converges to that end (what joining takes for granted),
    and an end at other node-angle targets is not joined."""
    p, problem = battery_problem(36)
    light = dataclasses.replace(problem, tangent_weight=1e-3)
    first = projected.solve_projected(light, *start_of(light), rtol=projected.POLISH_RTOL)
    assert first.converged
    lo, hi = light.rest
    k0 = np.clip(first.rest_curvatures + 0.005 * (hi - lo) * np.sin(np.arange(lo.size)), lo, hi)
    theta = rodopt.statics.bounded.settle(light.spline.lengths, k0, light.material.EI,
                                          light.q, first.angles)
    assert 0.0 < np.max(np.abs(theta - first.angles)) < projected.JOIN_ATOL
    alone = projected.solve_projected(light, k0, theta, rtol=projected.POLISH_RTOL)
    assert alone.converged
    assert np.max(np.abs(alone.angles - first.angles)) < 1e-6
    other = (first.angles, first.objective, first.target_angles + 2.0 * np.pi)
    joined = projected.solve_projected(light, k0, theta, rtol=projected.POLISH_RTOL,
                                       joins=[other, first.end()])
    assert joined.stats["status"] == "joined" and joined.stats["joined"] == 1
    assert not joined.converged and joined.objective >= first.objective
    apart = projected.solve_projected(light, k0, theta, rtol=projected.POLISH_RTOL,
                                      joins=[other])
    np.testing.assert_array_equal(apart.angles, alone.angles)
