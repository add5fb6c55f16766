"""The certificate that curvature bounds admit no stable equilibrium
(:mod:`rodopt.statics.instability`): the bound on the gravity Hessian against the mpmath
oracle and rodopt's own Hessian on random shapes, its convergence as the pieces shrink,
Greenhill's heavy column, and inverse_statics refusing what it proves."""

import numpy as np
import pytest

import rodopt
from rodopt import energy
from rodopt.bench import oracle
from rodopt.energy import equilibrium_rest_curvatures
from rodopt.statics import instability as ins
from rodopt.statics.acceptance import verify
from rodopt.statics.problem import InverseProblem

MAT = rodopt.Material(EI=1.0, rhoS=1.0, g=1.0)       # q = 1


def test_least_sine_against_sampling():
    rng = np.random.default_rng(0)
    a = rng.uniform(-12.0, 12.0, 3000)
    b = a + rng.exponential(2.0, 3000)
    got = ins.least_sine(a, b)
    for x, y, m in zip(a, b, got):
        sampled = np.sin(np.linspace(x, y, 4001)).min()
        assert sampled - 1e-5 <= m <= sampled + 1e-15
    assert ins.least_sine(-np.inf, 0.0) == -1.0 and ins.least_sine(0.3, np.inf) == -1.0
    assert ins.least_sine(0.1, 0.1 + 2 * np.pi) == -1.0
    assert ins.least_sine(0.2, 0.5) == pytest.approx(np.sin(0.2), abs=0)


@pytest.mark.parametrize("seed", [0, 1])
def test_bound_of_an_exact_shape_converges_to_the_oracle_hessian(seed):
    """Zero-width bounds (one admissible shape): M -> H_g at first order in the pieces,
    from above in every direction."""
    rng = np.random.default_rng(seed)
    spline = oracle.mixed_rod(seed, n=5)
    k = spline.curvatures
    ref = np.array(oracle.gravity_hessian(spline.lengths, k, spline.theta0, MAT.q), dtype=float)
    errors = []
    for pieces in (16, 128, 1024):
        M = ins.bound_matrix(spline.lengths, spline.theta0, (k, k), MAT.q, pieces=pieces)
        errors.append(np.abs(M - ref).max() / np.abs(ref).max())
        v = rng.normal(size=(5, 200))
        assert np.all(np.einsum("ij,ik,kj->j", v, M - ref, v) >= -1e-14 * np.abs(ref).max())
    rates = np.log2(np.array(errors[:-1]) / errors[1:]) / 3.0
    assert np.all((rates > 0.9) & (rates < 1.1)), (errors, rates)


def test_bound_holds_for_every_shape_inside_the_bounds():
    rng = np.random.default_rng(7)
    for trial in range(200):
        n = int(rng.integers(1, 12))
        lengths = rng.uniform(0.02, 0.5, n)
        lo = rng.normal(0.0, 3.0, n)
        hi = lo + rng.exponential(2.0, n)
        if trial % 5 == 0:
            lo[rng.integers(n)] = -np.inf
        if trial % 7 == 0:
            hi[rng.integers(n)] = np.inf
        theta0 = rng.uniform(-4.0, 4.0)
        M = ins.bound_matrix(lengths, theta0, (lo, hi), 1.3)
        for _ in range(5):
            k = rng.uniform(np.where(np.isfinite(lo), lo, -30.0), np.where(np.isfinite(hi), hi, 30.0))
            Hg = energy.gravity_hessian(rodopt.ArcSpline(lengths, k, theta0=theta0), 1.3)
            v = rng.normal(size=(n, 20))
            gap = np.einsum("ij,ik,kj->j", v, M - Hg, v) / (v**2).sum(axis=0)
            assert gap.min() >= -1e-13 * np.abs(Hg).max()


def test_bound_against_mpmath_on_a_shape_inside_wide_bounds():
    rng = np.random.default_rng(3)
    lengths = np.array([0.3, 0.2, 0.25, 0.25])
    lo, hi = np.array([-1.0, 0.5, -3.0, -0.2]), np.array([2.0, 1.5, -1.0, 4.0])
    M = ins.bound_matrix(lengths, 0.8, (lo, hi), 2.0)
    for _ in range(3):
        k = rng.uniform(lo, hi)
        ref = np.array(oracle.gravity_hessian(lengths, k, 0.8, 2.0), dtype=float)
        assert np.linalg.eigvalsh(M - ref).min() >= -1e-13 * np.abs(ref).max()


def _column(n, bound):
    """A straight rod rising vertically from its clamp, curvatures within +-bound."""
    spline = rodopt.ArcSpline(np.full(n, 1.0 / n), np.zeros(n), theta0=np.pi / 2)
    return spline, (np.full(n, -bound), np.full(n, bound))


def test_greenhill_column():
    """Tight bounds around the straight vertical rod: the certificate fires just below its
    critical stiffness (the continuum's q L^3 / 7.837, Greenhill 1881) and not above."""
    spline, bounds = _column(200, 1e-7)
    ec = rodopt.critical_stiffness(spline, MAT.rhoS, MAT.g)
    assert ec == pytest.approx(1.0 / 7.8373, rel=2e-3)
    assert ins.instability_certificate(spline.lengths, spline.theta0, bounds, 0.999 * ec, 1.0) is not None
    assert ins.instability_certificate(spline.lengths, spline.theta0, bounds, 1.001 * ec, 1.0) is None
    # with a margin m: stable with margin needs EI > (1 + m) EI_c
    f = 0.5 / 1.5
    for factor, fires in ((0.99, True), (1.01, False)):
        got = ins.instability_certificate(spline.lengths, spline.theta0, bounds, factor * 1.5 * ec, 1.0, f)
        assert (got is not None) == fires
    # wide bounds let the column bend over and hang: no proof
    assert ins.instability_certificate(spline.lengths, spline.theta0,
                                       (np.full(200, -10.0), np.full(200, 10.0)), 0.5 * ec, 1.0) is None


def test_certified_bounds_hold_no_stable_shape():
    """Every shape drawn inside bounds the certificate proves is unstable (dense Hessian)."""
    rng = np.random.default_rng(11)
    spline, bounds = _column(12, 0.8)
    EI = 0.01
    assert ins.instability_certificate(spline.lengths, spline.theta0, bounds, EI, 1.0) is not None
    for _ in range(300):
        k = rng.uniform(*bounds)
        shape = rodopt.ArcSpline(spline.lengths, k, theta0=spline.theta0)
        H = EI * np.diag(shape.lengths) + energy.gravity_hessian(shape, 1.0)
        assert np.linalg.eigvalsh(H).min() < 0


def test_inverse_statics_refuses_what_the_certificate_proves():
    n = 30
    s = (np.arange(n) + 0.5) / n
    sketch = rodopt.ArcSpline(np.full(n, 1.0 / n), 0.8 * np.sin(3 * s), theta0=1.3)
    bounds = (np.full(n, -1.0), np.full(n, 1.0))
    soft = MAT.with_EI(1e-3)
    for method in ("auto", "nlp-angles"):
        with pytest.raises(rodopt.InfeasibleError, match="no stable equilibrium exists") as err:
            rodopt.inverse_statics(sketch, soft, curvature_bounds=bounds, method=method)
        assert "EI must exceed" in str(err.value)
    with pytest.raises(rodopt.InfeasibleError, match="stable with margin 0.5") as margin:
        rodopt.inverse_statics(sketch, soft, curvature_bounds=bounds, stability="enforce",
                               stability_margin=0.5)
    # the battery counts these errors as proven ("inf cert") by these words, in its first 200
    # characters of the message
    from rodopt.bench.battery_run import CERTIFIED
    assert CERTIFIED in str(err.value)[:200] and CERTIFIED in str(margin.value)[:200]
    # stability="any" asks for any equilibrium: the certificate does not apply
    res = rodopt.inverse_statics(sketch, soft, curvature_bounds=bounds, stability="any",
                                 method="nlp-angles")
    assert not res.stable
    # a stiff rod in the same bounds stands: answered, stable
    stiff = rodopt.inverse_statics(sketch, MAT.with_EI(1.0), curvature_bounds=bounds)
    assert stiff.stable


def _problem(spline, EI, bounds, **kwargs):
    args = dict(rest_curvature_bounds=None, curvature_bounds=bounds, stability="check",
                stiffness="given", method="auto", stiffness_bounds=None, smoothness=0.0,
                tangent_weight=1.0, stability_margin=0.0, shape_tolerance=0.0, options=None)
    args.update(kwargs)
    return InverseProblem.from_arguments(spline, MAT.with_EI(EI), **args)


def test_the_least_stiffness_in_the_message_is_where_the_proof_ends():
    spline, bounds = _column(60, 0.3)
    with pytest.raises(rodopt.InfeasibleError) as err:
        ins.check_stable_reachable(_problem(spline, 0.05, bounds))
    needed = float(str(err.value).split("EI must exceed ")[1].split(" ")[0])
    assert 0.05 < needed
    for factor, fires in ((0.9999, True), (1.0001, False)):
        got = ins.instability_certificate(spline.lengths, spline.theta0,
                                          ins._with_allowance(bounds, 1.0), factor * needed, 1.0)
        assert (got is not None) == fires


def test_no_proof_where_verification_accepts_a_shape():
    """Within verification's own allowances (the margin's relative 1e-9, the curvature
    bounds' 1e-9 of their size) the certificate stays silent."""
    # a margin so large that verify's slack on it exceeds the certificate's tolerance
    n = 40
    column, bounds = _column(n, 1e-7)
    ec = rodopt.critical_stiffness(column, MAT.rhoS, MAT.g)
    m = 100.0 / (ec - 5e-8) - 1.0
    problem = _problem(column, 100.0, bounds, stability="enforce", stability_margin=m)
    k0 = equilibrium_rest_curvatures(column, 100.0, MAT.q)
    assert verify(problem, column, k0, problem.material)[0]
    ins.check_stable_reachable(problem)
    # a shape just outside zero-width curvature bounds, within their allowance, is stable
    lengths = np.r_[1e-3, np.full(n, 1.0 / n)]
    k = np.r_[2e3 * np.pi / 1e-3, np.zeros(n)]
    inside = rodopt.ArcSpline(lengths, k, theta0=np.pi / 2 - 0.3)
    outside = rodopt.ArcSpline(lengths, k - 0.99e-9 * np.maximum(1.0 / lengths.sum(), np.abs(k)),
                               theta0=inside.theta0)
    EI = 0.5 * (rodopt.critical_stiffness(inside, 1.0, 1.0) + rodopt.critical_stiffness(outside, 1.0, 1.0))
    problem = _problem(inside, EI, (k, k))
    assert verify(problem, outside, equilibrium_rest_curvatures(outside, EI, MAT.q), problem.material)[0]
    ins.check_stable_reachable(problem)


def test_certificate_applies_only_where_a_stable_answer_is_asked_for():
    spline, bounds = _column(20, 0.3)
    for kwargs in (dict(stability="any"), dict(stiffness="softest")):
        ins.check_stable_reachable(_problem(spline, 1e-3, bounds, **kwargs))
    with pytest.raises(rodopt.InfeasibleError):
        ins.check_stable_reachable(_problem(spline, 1e-3, bounds))
    # an argument error of a formulation by name comes before the certificate
    with pytest.raises(rodopt.InputError, match="nlp-reduced"):
        rodopt.inverse_statics(spline, MAT.with_EI(1e-3), curvature_bounds=bounds,
                               method="nlp-reduced", stability="enforce")
    with pytest.raises(rodopt.InfeasibleError, match="no stable equilibrium exists"):
        rodopt.inverse_statics(spline, MAT.with_EI(1e-3), curvature_bounds=bounds,
                               method="nlp-reduced")
