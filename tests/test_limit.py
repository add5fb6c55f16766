"""The stability limit as a constraint of projected Newton (rodopt.statics.limit): the cut's
gradient against finite differences of settled equilibria, the box QP with one cut
(rodopt.statics.boxqp) against enumerated KKT points, and a battery problem whose optimum
lies on the limit."""

import itertools

import numpy as np
import pytest

import rodopt
from rodopt import energy
from rodopt.bench import battery_run
from rodopt.geometry import ArcSpline
from rodopt.statics import boxqp, limit, projected
from rodopt.statics.forward import newton_statics
from rodopt.statics.objective import objective
from rodopt.tridiagonal import to_dense

from test_projected import battery_problem, start_of


def pencil_minimum(lengths, theta, k0, EI, q):
    """Smallest ``nu`` of ``H v = nu K v`` by numpy's general eigenvalue solver."""
    _, _, d, o = energy.terms_angles(lengths, theta, k0, EI, q)
    K = to_dense(*energy.elastic_stiffness(lengths))
    return float(np.min(np.linalg.eigvals(np.linalg.solve(K, to_dense(d, o))).real))


def test_cut_gradient_matches_finite_differences():
    """``grad (nu^2)`` in k0 (through ``Z`` and ``W(v) v``) against central differences of
    ``nu^2`` at equilibria settled by forward statics, on a soft curl (EI = 7.2e-3 q L^3)."""
    _, problem = battery_problem(98)
    k0, theta = start_of(problem)
    ctx = projected._Context(problem)
    point = ctx.point(k0, theta)
    nu, c, grad = point.cut(ctx)
    lengths, EI, q = problem.spline.lengths, problem.material.EI, problem.q
    assert nu == pytest.approx(pencil_minimum(lengths, point.theta, k0, EI, q), rel=1e-9)
    assert nu > ctx.floor * (1 + limit.LIMIT_SLACK)
    assert c == pytest.approx(nu**2 - (ctx.floor * (1 + limit.LIMIT_SLACK))**2, rel=1e-12)
    fd = np.empty_like(grad)
    for j in range(k0.size):
        h = 1e-6 * max(1.0, abs(k0[j]))
        values = []
        for sign in (1.0, -1.0):
            k = k0.copy()
            k[j] += sign * h
            th, _ = newton_statics(lengths, k, EI, q, point.theta)
            values.append(pencil_minimum(lengths, th, k, EI, q) ** 2)
        fd[j] = (values[0] - values[1]) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * np.max(np.abs(fd)))


def brute_force_qp(H, g, lo, hi, a, b):
    """The QP's minimiser by enumerating which entries sit on which bound and whether the
    cut holds with equality (KKT solve each, keep the feasible ones, take the lowest)."""
    n = g.size
    best, best_d = np.inf, None
    for pattern in itertools.product((-1, 0, 1), repeat=n):
        pattern = np.array(pattern)
        fixed = pattern != 0
        d = np.where(pattern < 0, lo, np.where(pattern > 0, hi, 0.0))
        free = ~fixed
        for cut in (False, True):
            m = int(free.sum())
            if cut:
                if m == 0:
                    continue
                A = np.zeros((m + 1, m + 1))
                A[:m, :m] = H[np.ix_(free, free)]
                A[:m, m] = A[m, :m] = -a[free]
                rhs = np.concatenate((-g[free] - H[np.ix_(free, fixed)] @ d[fixed],
                                      [-(b - a[fixed] @ d[fixed])]))
                x = d.copy()
                x[free] = np.linalg.solve(A, rhs)[:m]
            else:
                x = d.copy()
                if m:
                    x[free] = np.linalg.solve(H[np.ix_(free, free)],
                                              -g[free] - H[np.ix_(free, fixed)] @ d[fixed])
            if np.all(x >= lo - 1e-12) and np.all(x <= hi + 1e-12) and a @ x >= b - 1e-12:
                value = g @ x + 0.5 * x @ H @ x
                if value < best:
                    best, best_d = value, x
    return best, best_d


@pytest.mark.parametrize("path", ["active sets", "multiplier search"])
@pytest.mark.parametrize("kind", ["positive", "zero", "negative", "indefinite"])
@pytest.mark.parametrize("seed", range(5))
def test_box_qp_with_a_cut_is_the_enumerated_minimum(seed, kind, path, monkeypatch):
    """Random QPs (n = 5) whose box step violates the cut ``a.d >= b``: ``b > 0``; ``b = 0``
    and ``b < 0`` (the cuts projected Newton makes, ``d = 0`` feasible); an indefinite
    ``H`` (the cut is then solved on the convexified model, the reference too). The
    answer is the enumerated minimum, found in a bounded number of box QPs, by the active
    sets of the box and the cut together and by the multiplier search they fall back on."""
    if path == "multiplier search":
        monkeypatch.setattr(boxqp, "_active_sets_cut", lambda *args, **kw: None)
    rng = np.random.default_rng(seed)
    n = 5
    R = rng.normal(size=(n, n))
    H = R @ R.T + 0.1 * np.eye(n)
    if kind == "indefinite":
        H -= 1.5 * np.eye(n) * np.linalg.eigvalsh(H)[1]
    g = rng.normal(size=n) * 3
    lo, hi = -rng.uniform(0.2, 1.0, n), rng.uniform(0.2, 1.0, n)
    d_box, _, _ = boxqp.box_qp(H, g, lo, hi)
    if kind == "positive":
        a = rng.normal(size=n)
        top = float(np.sum(np.where(a > 0, a * hi, a * lo)))    # max of a.d over the box
        b = 0.5 * (a @ d_box + top)
    else:
        a = -(d_box + 0.1 * rng.normal(size=n))                  # a.d_box < 0
        b = 0.0 if kind == "zero" else 0.5 * float(a @ d_box)
    assert a @ d_box < b
    calls = []
    real = boxqp._box_qp
    monkeypatch.setattr(boxqp, "_box_qp", lambda *args, **kw: calls.append(1) or real(*args, **kw))
    direct = []
    real_cut = boxqp._active_sets_cut
    monkeypatch.setattr(boxqp, "_active_sets_cut",
                        lambda *args, **kw: direct.append(real_cut(*args, **kw)) or direct[-1])
    d, model, eta, met = boxqp.box_qp_cut(H, g, lo, hi, a, b)
    monkeypatch.undo()
    # (the joint sets from the box QP's sets, then from every entry free when those fail)
    assert 1 <= len(direct) <= 2 and (path == "active sets" or direct[-1] is None)
    M = boxqp._convexified(H)
    ref, d_ref = brute_force_qp(M, g, lo, hi, a, b)
    assert met and eta > 0 and len(calls) <= 20
    assert np.all(d >= lo) and np.all(d <= hi)
    assert a @ d >= b - 1e-6 * (abs(b) + np.abs(a) @ np.abs(d))
    value = g @ d + 0.5 * d @ M @ d
    assert value == pytest.approx(ref, rel=1e-5, abs=1e-9)
    np.testing.assert_allclose(d, d_ref, atol=1e-4)
    assert model == pytest.approx(g @ d + 0.5 * d @ H @ d, rel=1e-12, abs=1e-15)


def test_active_sets_of_box_and_cut_are_the_minimum_when_they_settle():
    """The active sets of the box and the cut together (:func:`boxqp._active_sets_cut`) on
    60 random positive-definite QPs (n = 4 to 8) whose box step violates the cut: every
    answer they settle on is the enumerated minimum (to 1e-9), with the cut met as an
    equality and a positive multiplier. They settle on 30 of these 60 (else None: the
    multiplier search answers), on dense random matrices; on 1,040 of 1,080 cuts of six
    soft battery problems."""
    settled = 0
    for seed in range(60):
        rng = np.random.default_rng(100 + seed)
        n = 4 + seed % 5
        R = rng.normal(size=(n, n))
        M = R @ R.T + 0.1 * np.eye(n)
        g = rng.normal(size=n) * 3
        lo, hi = -rng.uniform(0.2, 1.0, n), rng.uniform(0.2, 1.0, n)
        d_box, _, _, _, sets = boxqp._box_qp(M, g, lo, hi)
        a = -(d_box + 0.1 * rng.normal(size=n))
        b = 0.5 * float(a @ d_box)
        assert a @ d_box < b
        out = boxqp._active_sets_cut(M, g, lo, hi, a, b, sets,
                                     lambda s: 1e-6 * (abs(b) + np.abs(a) @ np.abs(s)))
        if out is None:
            continue
        settled += 1
        d, eta = out
        ref, d_ref = brute_force_qp(M, g, lo, hi, a, b)
        assert eta > 0 and a @ d == pytest.approx(b, rel=1e-9, abs=1e-12)
        assert g @ d + 0.5 * d @ M @ d == pytest.approx(ref, rel=1e-9)
        np.testing.assert_allclose(d, d_ref, atol=1e-9)
    assert settled >= 20


def test_box_qp_cut_inactive_returns_the_box_step():
    H, g = np.diag([2.0, 1.0]), np.array([-1.0, 1.0])
    lo, hi = -np.ones(2), np.ones(2)
    d, model, eta, met = boxqp.box_qp_cut(H, g, lo, hi, np.array([1.0, 0.0]), -5.0)
    np.testing.assert_allclose(d, [0.5, -1.0])
    assert eta == 0.0 and met


def test_iterates_reach_the_stability_limit():
    """A soft curl (EI = 7.2e-3 q L^3, per-arc bounds): the best shape lies on the
    stability limit. Projected Newton's trials leave the stable branch, the limit becomes
    a constraint and the iterates reach it: the answer's least pencil eigenvalue is the
    target ``nu_f (1 + LIMIT_SLACK)`` (numpy's eigenvalues; before the cut and the trials
    along the angles the iterates stopped at 1.1e5 nu_f, the objective 14 % higher), it is
    verified independently and lower in the objective than the start. auto continues from
    there with the NLPs and ends at least as close."""
    p, problem = battery_problem(98)
    k0, theta = start_of(problem)
    res = projected.solve_projected(problem, k0, theta)
    assert res.stats["status"] == "stability limit" and not res.converged
    assert res.stats["limit_multiplier"] > 0 and res.stats["limit_iterations"] > 0
    lengths, EI, q = problem.spline.lengths, problem.material.EI, problem.q
    floor = projected._Context(problem).floor
    nu = pencil_minimum(lengths, res.angles, res.rest_curvatures, EI, q)
    assert floor < nu <= floor * (1 + 2 * limit.LIMIT_SLACK)
    eq = ArcSpline.from_angles(p.spline.lengths, res.angles, p.spline.origin)
    verdict = battery_run.check_answer(p, eq, res.rest_curvatures)
    assert verdict.ok, verdict.reason
    data = problem.data(EI)
    assert res.objective < objective(data, theta, k0)
    auto = rodopt.inverse_statics(p.spline, p.material, **p.kwargs)
    assert "(stability cut, nu = 1.01 nu_f)" in auto.stats["strategy"]
    assert "nlp:" in auto.stats["strategy"] and "nlp-stable" in auto.stats["strategy"]
    assert auto.stats["shape_rms"] <= battery_run.shape_rms(p, eq) * (1 + 1e-12)
