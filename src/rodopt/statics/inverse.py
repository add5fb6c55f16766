r"""Inverse statics: rest curvatures whose (stable) equilibrium is the sketch.

Without bounds the answer is the O(N) closed form
``k0_j = k_j + (1/(EI l_j)) dE_g/dk_j`` and the equilibrium is the sketch; with
bounds, the stable equilibrium closest to the sketch, an NLP of
:mod:`rodopt.statics.formulations`. ``stiffness="softest"`` looks for the least
stiffness instead.

:func:`inverse_statics` is a straight line: validate once into an
:class:`~rodopt.statics.problem.InverseProblem`, choose the strategy (closed
form, exact softest stiffness, or an NLP), solve, verify once, build the result.

Stability margin ``m`` (keyword ``stability_margin``): an equilibrium is
"stable with margin m" when ``EI >= (1 + m) EI_c``, ``EI_c`` its critical
stiffness; equivalently ``min_eigenvalue >= m/(1+m) EI``.
"""

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..energy import equilibrium_rest_curvatures
from ..errors import InfeasibleError, InputError, SolverError
from ..geometry import ArcSpline
from ..material import Material
from .acceptance import check_reachable, verify
from .bounded import clipped_angles, equilibrium_start, polish, solve_bounded
from .forward import moment_scales, moments
from .formulations.base import Flags, Formulation, Method
from .instability import check_stable_reachable
from .problem import InverseProblem, violation
from .stability import closed_form_with_stability, critical_stiffness, stability_report

__all__ = ["InverseResult", "inverse_statics"]

@dataclass(frozen=True)
class InverseResult:
    """Outcome of :func:`inverse_statics`.

    Attributes
    ----------
    rest_curvatures : ndarray, shape (N,)
        Rest curvatures ``k0`` (1/length).
    equilibrium : ArcSpline
        The equilibrium shape (the sketch itself when no bound is active).
    residual : float
        ``max_j |dE_p/dk_j|`` at ``(equilibrium, rest_curvatures)`` (N m^2).
    stable : bool or None
        Hessian of ``E_p`` positive definite at the equilibrium (None with
        ``stability="none"``: not analysed).
    min_eigenvalue : float or None
        Smallest eigenvalue of the curvature Hessian in the elastic metric
        (N m^2, see :mod:`rodopt.statics.stability`); ``EI - critical_stiffness``.
    critical_stiffness : float or None
        Least EI for which the equilibrium shape is stable (N m^2).
    shape_error : float
        Largest node distance between equilibrium and sketch (length).
    material : Material
        The material used (its ``EI`` is the result when ``stiffness="softest"``).
    alternatives : tuple of dict
        Bounded ``method="auto"`` solves: the distinct verified equilibria found
        (``source``, ``shape_rms``, ``shape_error``, ``objective``,
        ``min_eigenvalue``, ``critical_stiffness``), best first; the answer is
        the first. Empty otherwise.
    stats : dict
        The keys every rodopt result has: ``method``, ``solver``, ``status``,
        ``success``, ``iterations``, ``build_time``, ``solve_time``,
        ``wall_time`` (s); then ``shape_rms``, ``moment_residual`` (N m,
        ``max |dE/dk_j|/l_j``), ``relative_moment_residual`` (the largest ratio of an
        arc's imbalance to its moment scale ``q L^2 + EI (1/L + |k_j| + |k0_j|)``), ``min_pivot``,
        ``bounded``, and for NLPs ``nlp_moment_residual`` (before the
        closed-form polish of ``k0``), ``polish_change``, ``bound_violation``,
        ``objective`` and the solver's numbers.
    """

    rest_curvatures: np.ndarray
    equilibrium: ArcSpline
    residual: float
    stable: bool
    min_eigenvalue: float
    critical_stiffness: float
    shape_error: float
    material: Material
    stats: dict = field(default_factory=dict)
    alternatives: tuple = ()

    def __post_init__(self):
        k0 = np.array(self.rest_curvatures, dtype=float)
        k0.flags.writeable = False
        object.__setattr__(self, "rest_curvatures", k0)

    def to_dict(self):
        """JSON-ready plain-Python representation."""
        return {
            "rest_curvatures": self.rest_curvatures.tolist(),
            "equilibrium": self.equilibrium.to_dict(),
            "residual": self.residual, "stable": self.stable,
            "min_eigenvalue": self.min_eigenvalue,
            "critical_stiffness": self.critical_stiffness,
            "shape_error": self.shape_error, "material": self.material.to_dict(),
            "stats": {k: v for k, v in self.stats.items()
                      if isinstance(v, (str, int, float, bool, type(None)))},
            "alternatives": [dict(a) for a in self.alternatives],
        }


# ---------------------------------------------------------------------------
# the result, verified once

def _finish(problem, equilibrium, k0, material, stats, tic, report=None, alternatives=()):
    """Verify ``(equilibrium, k0)`` once and build the result.

    One node-angle gradient gives both the curvature residual and the moment
    residual; the stability report is reused when the strategy already has it.
    """
    spline = problem.spline
    lengths, angles = equilibrium.lengths, equilibrium.angles()
    imbalance = moments(lengths, angles, k0, material.EI, material.q)     # dE_p/dk_j / l_j
    moment = float(np.max(np.abs(imbalance)))
    if problem.stability == "none":
        report = None
    elif report is None:
        report = stability_report(equilibrium, material)
    dist = np.linalg.norm(equilibrium.nodes() - spline.nodes(), axis=1)
    out = {"success": True, "solve_time": 0.0}
    out.update(stats)
    out.update(shape_rms=float(np.sqrt(np.mean(dist**2))), moment_residual=moment,
               relative_moment_residual=float(np.max(np.abs(imbalance) / moment_scales(
                   lengths, angles, k0, material.EI, material.q))),
               bounded=problem.bounded, wall_time=time.perf_counter() - tic)
    if report is not None:
        out["min_pivot"] = report.min_pivot
    return InverseResult(
        rest_curvatures=k0, equilibrium=equilibrium,
        residual=float(np.max(np.abs(lengths * imbalance))),
        stable=None if report is None else report.stable,
        min_eigenvalue=None if report is None else report.min_eigenvalue,
        critical_stiffness=None if report is None else report.critical_stiffness,
        shape_error=float(dist.max()), material=material, stats=out,
        alternatives=tuple(alternatives))


def _closed_stats(status="closed form"):
    return {"method": Method.CLOSED_FORM.value, "solver": "closed-form", "status": status,
            "success": True, "iterations": 0, "build_time": 0.0, "solve_time": 0.0}


_NO_SOFTEST = ("stiffness='softest': {what} is a stable equilibrium for every EI > 0 within "
               "the bounds (critical stiffness 0); give stiffness_bounds=(EI_min, EI_max) "
               "with EI_min > 0")


def _softest_exact(spline, q, rest, curv, ei_bounds, margin):
    """Least EI keeping the sketch itself a stable equilibrium within the bounds.

    ``k0(EI) = k + c / EI`` is linear in ``t = 1/EI``; each rest bound is an
    interval of ``t``; stability with margin is ``t <= 1/((1+m) EI_c)``.
    """
    k = spline.curvatures
    bad = np.flatnonzero((k < curv[0]) | (k > curv[1]))
    if bad.size:
        j = int(bad[0])
        raise InfeasibleError(
            f"curvature_bounds: the sketch's curvature {k[j]:.6g} at index {j} lies outside "
            f"[{curv[0][j]:.6g}, {curv[1][j]:.6g}]; with stiffness='softest' and "
            "shape_tolerance=0 the sketch must stay the equilibrium (give shape_tolerance > 0)")
    c = equilibrium_rest_curvatures(spline, 1.0, q) - k
    ec = critical_stiffness(spline, 1.0, q) if q > 0 else 0.0
    t_lo = 0.0 if ei_bounds[1] == np.inf else 1.0 / ei_bounds[1]
    t_hi = np.inf if ei_bounds[0] == 0.0 else 1.0 / ei_bounds[0]
    if ec > 0:
        t_hi = min(t_hi, 1.0 / ((1.0 + margin) * ec))
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (rest[0] - k) / c, (rest[1] - k) / c
    pos, neg, zero = c > 0, c < 0, c == 0
    if np.any(zero & ((k < rest[0]) | (k > rest[1]))):
        j = int(np.flatnonzero(zero & ((k < rest[0]) | (k > rest[1])))[0])
        raise InfeasibleError(f"rest_curvature_bounds: index {j} needs k0 = {k[j]:.6g} "
                              "for every EI, outside the bounds")
    lows = np.concatenate((a[pos], b[neg], [t_lo]))
    highs = np.concatenate((b[pos], a[neg], [t_hi]))
    lo, hi = float(np.max(lows)), float(np.min(highs))
    if hi == np.inf:
        raise InputError(_NO_SOFTEST.format(what="the sketch"))
    if hi < lo * (1.0 - 1e-12) or hi <= 0.0:
        raise InfeasibleError(
            "stiffness='softest': no EI within stiffness_bounds keeps the sketch a stable "
            f"equilibrium with rest curvatures in bounds (1/EI must lie in [{lo:.6g}, {hi:.6g}]); "
            "widen the bounds or give shape_tolerance > 0")
    return 1.0 / hi, ec


# ---------------------------------------------------------------------------
# inverse statics

def inverse_statics(spline, material, *, rest_curvature_bounds=None, curvature_bounds=None,
                    stability="check", stiffness="given", method="auto",
                    stiffness_bounds=None, smoothness=0.0, tangent_weight=1.0,
                    stability_margin=0.01, shape_tolerance=0.0, options=None):
    """Rest curvatures whose stable equilibrium is (closest to) the sketch.

    Parameters
    ----------
    spline : ArcSpline
        The sketch (N >= 1 arcs).
    material : Material
        ``EI`` is used with ``stiffness="given"``; ignored (may be None) when softest.
    rest_curvature_bounds, curvature_bounds : (lo, hi), optional
        Bounds on ``k0`` and on the equilibrium's curvatures ``k`` (1/length):
        scalars or shape (N,) arrays, None or +-inf for open sides.
    stability : {"check", "enforce", "any", "none"}
        ``"check"``: a bounded solve answers with a stable equilibrium (an
        unstable rod falls over: it is no answer to "hang in this shape"); the
        closed form without bounds is the sketch itself, its stability reported.
        ``"enforce"``: stable with the margin, ``EI >= (1+m) EI_c``.
        ``"any"``: the nearest equilibrium regardless of stability (reported).
        ``"none"``: the closed form without any stability analysis (no bounds,
        ``stiffness="given"``; ``stable`` and the eigenvalues are None).
    stiffness : {"given", "softest"}
        ``"softest"``: the least EI in ``stiffness_bounds`` whose equilibrium is
        stable with margin ``m`` (always enforced). With ``shape_tolerance = 0``
        the sketch must stay the equilibrium (O(N) closed form: ``(1+m) EI_c``
        without bounds); with ``shape_tolerance > 0`` an NLP minimises EI subject
        to ``rms node error <= shape_tolerance``.
    method : {"auto", "closed-form", "nlp-angles", "nlp-curvature", "nlp-reduced", "scipy"}
        ``"auto"``: the closed form when it satisfies every bound (and the
        stability requirement); else, for a given EI, the best verified
        candidate of :mod:`rodopt.statics.bounded` (the settled clipped closed
        form, ``nlp-angles`` from it, its settled iterate, ``nlp-angles`` with
        the stability constraint): it never fails where an answer exists;
        for the softest EI, ``"nlp-angles"``. An explicit NLP method runs that
        formulation alone and raises when it does not converge (or, with
        ``stability="check"`` and bounds, when its optimum is unstable).
        ``"nlp-reduced"`` (rest curvatures eliminated, dense SQP; ``stability``
        ``"check"`` or ``"any"`` and ``stiffness="given"`` only: no stability
        constraint) is the fastest for small N but is not
        chosen automatically: on some sketches it finds a worse local optimum
        than ``"nlp-angles"`` (docs/statics.md). ``"scipy"``: the problem of
        ``"nlp-curvature"`` solved by scipy.optimize (the baseline; same
        restrictions as ``"nlp-reduced"``; needs scipy).
    stiffness_bounds : (float, float), optional
        ``(EI_min, EI_max)`` for ``stiffness="softest"``; default ``(0, inf)``.
    smoothness : float
        Weight ``w >= 0`` of ``sum (L (k0_{i+1} - k0_i))^2`` in the NLP objective.
    tangent_weight : float
        Weight ``w_t >= 0`` of the node-angle term ``sum ((h_i/L)(theta_i - theta^_i))^2``
        of the NLP's shape error, ``h_i`` the length per node. The default 1
        regularises the mode that node positions cannot see (see :mod:`rodopt.statics.formulations.base`);
        0 gives the plain sum of squared node distances.
    stability_margin : float
        ``m >= 0``: see the module docstring.
    shape_tolerance : float
        rms node error allowed with ``stiffness="softest"`` (length units).
    options : SolverOptions, optional
        Overrides of the solvers' options (part of the solver cache key).

    Returns
    -------
    InverseResult

    Raises
    ------
    InputError
        Bad arguments (the message names the field and the value).
    InfeasibleError
        Inverted or contradictory bounds; curvature bounds that no equilibrium can meet
        (:func:`rodopt.statics.acceptance.check_reachable`), or, with ``"check"`` or
        ``"enforce"``, under which every shape is unstable
        (:func:`rodopt.statics.instability.check_stable_reachable`), both before any
        solve; with curvature bounds, ``auto`` found no stable answer; the solver found
        the NLP infeasible.
    SolverError
        The solver did not converge; or a formulation by name, with
        ``stability="check"`` on a bounded problem, converged to an unstable
        equilibrium (no answer: ``method="auto"`` finds a stable one).
    """
    tic = time.perf_counter()
    problem = InverseProblem.from_arguments(
        spline, material, rest_curvature_bounds=rest_curvature_bounds,
        curvature_bounds=curvature_bounds, stability=stability, stiffness=stiffness,
        method=method, stiffness_bounds=stiffness_bounds, smoothness=smoothness,
        tangent_weight=tangent_weight, stability_margin=stability_margin,
        shape_tolerance=shape_tolerance, options=options)
    if problem.stiffness == "given":
        direct, nlp = _given(problem)
    else:
        direct, nlp = _softest(problem)
    if direct is not None:
        k0, mat, stats, report = direct
        return _finish(problem, problem.spline, k0, mat, stats, tic, report)
    if problem.method == "auto" and problem.stiffness == "given":
        best, alternatives, stats = solve_bounded(problem, nlp[1], tic)
        return _finish(problem, best.equilibrium, best.rest_curvatures, problem.material, stats,
                       tic, best.report, [c.summary(problem.spline) for c in alternatives])
    return _solve_nlp(problem, *nlp, tic)


def _given(problem):
    """The closed form when it meets every requirement, else the NLP to solve."""
    spline, material, meth = problem.spline, problem.material, problem.method
    rest, curv = problem.rest, problem.curvature
    # bounded: the report only when the closed form meets the bounds (else it is no answer
    # whatever its stability); method="closed-form" names every violation in its error
    later = problem.bounded and meth != Method.CLOSED_FORM.value
    if problem.stability == "none" or later:
        k0, report = equilibrium_rest_curvatures(spline, material.EI, material.q), None
    else:
        # k0 and the stability report from one evaluation of the moments
        k0, report = closed_form_with_stability(spline, material)
    violations = []
    if violation(k0, *rest) > 0:
        violations.append("the closed-form rest curvatures violate rest_curvature_bounds")
    if violation(spline.curvatures, *curv) > 0:
        violations.append("the sketch's curvatures violate curvature_bounds")
    if later and problem.stability != "none" and not violations:
        report = stability_report(spline, material)
    if report is None:
        pass                         # (no stability test asked, or bounds already missed)
    elif problem.stability == "check" and problem.bounded and not report.stable:
        violations.append(f"the sketch is not a stable equilibrium (EI = {material.EI:.6g} < "
                          f"EI_c = {report.critical_stiffness:.6g}), and a bounded solve "
                          "answers with a stable one (stability='any' for any equilibrium)")
    elif problem.stability == "enforce":
        ec, m = report.critical_stiffness, problem.margin
        if not material.EI >= (1.0 + m) * ec or ec == np.inf:
            violations.append(f"the sketch is not stable with margin {m} "
                              f"(EI = {material.EI:.6g} < (1+m) EI_c = {(1 + m) * ec:.6g})")
    if meth == Method.CLOSED_FORM.value and violations:
        raise InfeasibleError(f"method='closed-form': {'; '.join(violations)}; "
                              "use method='auto' or an NLP formulation")
    if meth in ("auto", Method.CLOSED_FORM.value) and not violations:
        return (k0, material, _closed_stats(), report), None
    _check_supported(problem)
    check_reachable(problem)         # curvature bounds no equilibrium can meet: no solve
    check_stable_reachable(problem)  # ... or none that is stable
    flags = Flags(stability=problem.stability == "enforce",
                  curvature_bounds=problem.curvature_bounded)
    start = {"angles": clipped_angles(spline, curv), "EI": material.EI,
             "rest_curvatures": np.clip(k0, *rest)}
    return None, (flags, start, material.EI)


def _softest(problem):
    """The least stiffness: closed form when the sketch is kept, else the NLP."""
    spline, material, meth = problem.spline, problem.material, problem.method
    rest, curv, tol, ei_bounds = (problem.rest, problem.curvature, problem.shape_tolerance,
                                  problem.stiffness_bounds)
    q, margin = problem.q, problem.margin
    if tol == 0.0:
        EI, _ = _softest_exact(spline, q, rest, curv, ei_bounds, margin)
        if meth in ("auto", Method.CLOSED_FORM.value):
            mat = material.with_EI(EI)
            k0, report = closed_form_with_stability(spline, mat)
            return (k0, mat, _closed_stats("softest, sketch kept"), report), None
        # NLP with the shape fixed: start from the plain critical stiffness
        ec = critical_stiffness(spline, material.rhoS, material.g)
        guess = min(max((1.0 + margin) * ec, ei_bounds[0], 1e-300), ei_bounds[1])
    else:
        if meth == Method.CLOSED_FORM.value:
            raise InputError("method='closed-form': shape_tolerance > 0 needs an NLP "
                             f"formulation, got shape_tolerance={tol}")
        try:
            guess, _ = _softest_exact(spline, q, rest, curv, ei_bounds, margin)
        except (InfeasibleError, InputError):
            ec = critical_stiffness(spline, material.rhoS, material.g)
            guess = (1.0 + margin) * ec if ec > 0 else max(ei_bounds[0], 1.0)
            guess = min(max(guess, ei_bounds[0]), ei_bounds[1])
    if not guess > 0:
        raise InputError("stiffness='softest': no positive reference stiffness; give "
                         "stiffness_bounds=(EI_min, EI_max) with EI_min > 0")
    flags = Flags(stability=True, softest=True, shape_constraint=tol > 0,
                  curvature_bounds=problem.curvature_bounded and tol > 0)
    start = {"angles": spline.angles() if tol == 0 else clipped_angles(spline, curv),
             "EI": guess, "rest_curvatures": np.clip(
                 equilibrium_rest_curvatures(spline, guess, q), *rest)}
    _check_supported(problem)
    return None, (flags, start, guess)


def _verify_stall(problem, form, data, equilibrium, k0, material, stats):
    """A solve returned as a stall next to an optimum
    (:meth:`~rodopt.statics.formulations.base.Formulation.stalled_near_optimum`) is an
    answer when its polished iterate passes the project's verification: inside the bounds,
    equilibrium residual, and with ``stability="enforce"`` the margin (with ``"check"``
    stability is tested after, as for a converged solve); ``stats["success"]`` then True.
    Otherwise the error a strict solve raises, with the reason.
    """
    judged = problem if problem.stability == "enforce" else replace(problem, stability="any")
    ok, reason, _ = verify(judged, equilibrium, k0, material)
    if not ok:
        raise form.failure(stats, data, detail=f"its last iterate does not verify: {reason}")
    stats["success"] = True


def _check_supported(problem):
    """InputError when the formulation by name cannot take the stability or stiffness asked
    for: with a given EI before any certificate or solve (an argument error comes first),
    with the softest EI once its start is chosen (:func:`_given`, :func:`_softest`)."""
    name = problem.method
    if name in (Method.NLP_REDUCED.value, Method.SCIPY.value) and (
            problem.stability == "enforce" or problem.stiffness == "softest"):
        raise InputError(f"method={name!r}: supports stability='check' or 'any' and "
                         f"stiffness='given' only, got stability={problem.stability!r}, "
                         f"stiffness={problem.stiffness!r}; use method='nlp-angles'")


def _solve_nlp(problem, flags, start, data_EI, tic):
    """Build (or reuse) the formulation, solve, polish ``k0``, verify, build the result."""
    from .formulations import get_formulation

    meth = problem.method
    # auto keeps nlp-angles: nlp-reduced is faster at small N but finds worse local
    # optima on some sketches and depends on earlier solves (docs/statics.md)
    name = Method.NLP_ANGLES.value if meth == "auto" else meth
    q, spline, rest, curv = problem.q, problem.spline, problem.rest, problem.curvature
    data = problem.data(data_EI)
    form, built = get_formulation(name, problem.n, flags, problem.options)
    if name != Method.NLP_REDUCED.value and not flags.softest:
        start = equilibrium_start(spline, start, q)
    # (given EI, CasADi's solvers: a stall at rounding level is judged by the project's
    # verification below; the softest problem's EI is a variable the verification does
    # not cover, and scipy's statuses carry no such stall)
    if flags.softest or not isinstance(form, Formulation):
        sol = form.solve(data, start)
    else:
        sol = form.solve(data, start, accept_stall=True)
    mat = problem.material.with_EI(sol.EI)
    equilibrium, k0, stats = polish(problem, sol, form.build_time if built else 0.0)
    stats["bound_violation"] = max(violation(k0, *rest), violation(equilibrium.curvatures, *curv))
    if sol.stats.get("stalled"):
        _verify_stall(problem, form, data, equilibrium, k0, mat, stats)
    result = _finish(problem, equilibrium, k0, mat, stats, tic)
    if (problem.stability == "check" and problem.bounded and not flags.softest
            and result.stable is False):
        # an unstable rod falls over: no answer to a bounded solve unless stability="any"
        enforce = ("" if name in (Method.NLP_REDUCED.value, Method.SCIPY.value) else
                   "stability='enforce' (the stability constraint in this formulation), ")
        raise SolverError(
            f"method={name!r}: its optimum is an unstable equilibrium (least eigenvalue "
            f"{result.min_eigenvalue:.3g} N m^2, EI = {mat.EI:.6g} <= EI_c = "
            f"{result.critical_stiffness:.6g}), and stability='check' answers with a stable "
            f"one: use method='auto' (the best verified stable equilibrium), {enforce}or "
            "stability='any' for this equilibrium",
            dict(result.stats, status="unstable optimum", success=False))
    if flags.softest and problem.stiffness_bounds[0] == 0.0 and result.critical_stiffness == 0.0:
        # the NLP only drove EI towards 0: no least EI exists (as with shape_tolerance = 0)
        raise InputError(_NO_SOFTEST.format(what="a shape within shape_tolerance of the sketch"))
    return result
