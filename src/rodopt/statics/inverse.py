r"""Inverse and forward statics of a super-circle under gravity.

* :func:`inverse_statics`: rest curvatures ``k0`` that make a sketch a (stable)
  equilibrium. Without bounds this is the O(N) closed form
  ``k0_j = k_j + (1/(EI l_j)) dE_g/dk_j`` and the equilibrium is the sketch;
  with bounds, the stable equilibrium closest to the sketch, a CasADi/IPOPT
  NLP (:mod:`rodopt.nlp`). ``stiffness="softest"`` looks for the least
  stiffness instead.
* :func:`forward_statics`: the stable equilibrium reached from a starting
  shape, by globalised Newton with tridiagonal systems (:mod:`rodopt._newton`).

Stability margin ``m`` (keyword ``stability_margin``): an equilibrium is
"stable with margin m" when ``EI >= (1 + m) EI_c``, ``EI_c`` its critical
stiffness; equivalently ``min_eigenvalue >= m/(1+m) EI``.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from .. import _validate as V
from .forward import moment_residual, newton_statics
from ..energy import equilibrium_rest_curvatures, gradient
from ..errors import InfeasibleError, InputError, SolverError
from ..geometry import ArcSpline, node_angles
from ..material import Material
from .formulations import Flags, Method, ProblemData, get_formulation
from .stability import critical_stiffness, stability_report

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
    stable : bool
        Hessian of ``E_p`` positive definite at the equilibrium.
    min_eigenvalue : float
        Smallest eigenvalue of the curvature Hessian in the elastic metric
        (N m^2, see :mod:`rodopt.stability`); ``EI - critical_stiffness``.
    critical_stiffness : float
        Least EI for which the equilibrium shape is stable (N m^2).
    shape_error : float
        Largest node distance between equilibrium and sketch (length).
    material : Material
        The material used (its ``EI`` is the result when ``stiffness="softest"``).
    stats : dict
        ``method``, ``solver``, ``status``, ``iterations``, ``wall_time``,
        ``build_time`` (s), ``shape_rms``, ``moment_residual`` (N m, ``max |dE/dk_j|/l_j``),
        and for NLPs ``nlp_moment_residual`` (before the closed-form polish of
        ``k0``), ``bound_violation`` and IPOPT's numbers.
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
        }


# ---------------------------------------------------------------------------
# validation

def _is_pair(value):
    """A list, tuple or array of two entries (not a dict, set or string)."""
    if isinstance(value, np.ndarray):
        return value.ndim >= 1 and len(value) == 2
    return isinstance(value, (list, tuple)) and len(value) == 2


def _bound_side(name, value, n, default):
    if value is None:
        return np.full(n, default)
    if V.has_bool(value):
        raise InputError(f"{name}: expected a number or an array of {n} numbers, "
                         f"got booleans {value!r}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number or an array of {n} numbers, "
                         f"got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise InputError(f"{name}: expected a scalar or shape ({n},), got shape {arr.shape}")
    if np.isnan(arr).any():
        raise InputError(f"{name}: expected numbers or +-inf, got nan at index {int(np.argmax(np.isnan(arr)))}")
    return arr


def _bounds(name, value, n):
    """``(lo, hi)`` arrays from None or a pair of scalars/arrays/None."""
    if value is None:
        return np.full(n, -np.inf), np.full(n, np.inf), False
    if not _is_pair(value):
        raise InputError(f"{name}: expected a (lower, upper) pair, got {value!r}")
    lo = _bound_side(f"{name}[0]", value[0], n, -np.inf)
    hi = _bound_side(f"{name}[1]", value[1], n, np.inf)
    if (lo == np.inf).any() or (hi == -np.inf).any():
        raise InputError(f"{name}: a lower bound of +inf or an upper bound of -inf admits nothing")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        j = int(bad[0])
        raise InfeasibleError(f"{name}: lower bound {lo[j]} exceeds upper bound {hi[j]} "
                              f"at index {j} (inverted bounds)")
    return lo, hi, bool(np.isfinite(lo).any() or np.isfinite(hi).any())


def _stiffness_bounds(value):
    if value is None:
        return 0.0, np.inf
    if not _is_pair(value):
        raise InputError(f"stiffness_bounds: expected a (lower, upper) pair, got {value!r}")
    lo = 0.0 if value[0] is None else V.real_scalar("stiffness_bounds[0]", value[0], nonnegative=True)
    hi = np.inf if value[1] is None or value[1] == np.inf else V.real_scalar(
        "stiffness_bounds[1]", value[1], positive=True)
    if lo > hi:
        raise InfeasibleError(f"stiffness_bounds: lower bound {lo} exceeds upper bound {hi}")
    return lo, hi


def _check_material(material, need_EI):
    if not isinstance(material, Material):
        raise InputError(f"material: expected a rodopt.Material, got {type(material).__name__}")
    if need_EI and material.EI is None:
        raise InputError("material.EI: expected a positive bending stiffness with "
                         "stiffness='given', got None (or use stiffness='softest')")


def _violation(values, lo, hi):
    return float(np.max(np.concatenate((lo - values, values - hi, [0.0]))))


# ---------------------------------------------------------------------------
# results

def _result(spline, equilibrium, k0, material, stats, tic):
    q = material.q
    report = stability_report(equilibrium, material)
    total = equilibrium.length
    moment = moment_residual(equilibrium.lengths, equilibrium.angles(), k0, material.EI, q)
    dist = np.linalg.norm(equilibrium.nodes() - spline.nodes(), axis=1)
    stats = dict(stats)
    stats.update(shape_rms=float(np.sqrt(np.mean(dist**2))), moment_residual=moment,
                 relative_moment_residual=moment / (q * total**2 + material.EI / total),
                 min_pivot=report.min_pivot, wall_time=time.perf_counter() - tic)
    return InverseResult(
        rest_curvatures=k0, equilibrium=equilibrium,
        residual=float(np.max(np.abs(gradient(equilibrium, k0, material)))),
        stable=report.stable, min_eigenvalue=report.min_eigenvalue,
        critical_stiffness=report.critical_stiffness, shape_error=float(dist.max()),
        material=material, stats=stats)


def _closed_stats(status="closed form"):
    return {"method": Method.CLOSED_FORM.value, "solver": "closed-form", "status": status,
            "iterations": 0, "build_time": 0.0}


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
                    stability_margin=0.01, shape_tolerance=0.0):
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
    stability : {"check", "enforce"}
        Report stability, or constrain the NLP to ``EI >= (1+m) EI_c``.
    stiffness : {"given", "softest"}
        ``"softest"``: the least EI in ``stiffness_bounds`` whose equilibrium is
        stable with margin ``m`` (always enforced). With ``shape_tolerance = 0``
        the sketch must stay the equilibrium (O(N) closed form: ``(1+m) EI_c``
        without bounds); with ``shape_tolerance > 0`` an NLP minimises EI subject
        to ``rms node error <= shape_tolerance``.
    method : {"auto", "closed-form", "nlp-angles", "nlp-curvature", "nlp-reduced"}
        ``"auto"``: the closed form when it satisfies every bound (and the
        stability requirement), else ``"nlp-angles"``. ``"nlp-reduced"`` (rest
        curvatures eliminated, dense SQP; ``stability="check"`` and
        ``stiffness="given"`` only) is the fastest for small N but is not
        chosen automatically: on some sketches it finds a worse local optimum
        than ``"nlp-angles"`` (docs/statics.md).
    stiffness_bounds : (float, float), optional
        ``(EI_min, EI_max)`` for ``stiffness="softest"``; default ``(0, inf)``.
    smoothness : float
        Weight ``w >= 0`` of ``sum (L (k0_{i+1} - k0_i))^2`` in the NLP objective.
    tangent_weight : float
        Weight ``w_t >= 0`` of the node-angle term ``sum ((h_i/L)(theta_i - theta^_i))^2``
        of the NLP's shape error, ``h_i`` the length per node. The default 1
        regularises the mode that node positions cannot see (see :mod:`rodopt.nlp`);
        0 gives the plain sum of squared node distances.
    stability_margin : float
        ``m >= 0``: see the module docstring.
    shape_tolerance : float
        rms node error allowed with ``stiffness="softest"`` (length units).

    Returns
    -------
    InverseResult

    Raises
    ------
    InputError
        Bad arguments (the message names the field and the value).
    InfeasibleError
        Inverted or contradictory bounds; the solver found the NLP infeasible.
    SolverError
        The solver did not converge.
    """
    tic = time.perf_counter()
    if not isinstance(spline, ArcSpline):
        raise InputError(f"spline: expected an ArcSpline, got {type(spline).__name__}")
    stab = V.choice("stability", stability, ("check", "enforce"))
    stiff = V.choice("stiffness", stiffness, ("given", "softest"))
    meth = V.choice("method", method, ("auto",) + tuple(m.value for m in Method))
    _check_material(material, need_EI=stiff == "given")
    V.scales(spline.lengths, material.EI if stiff == "given" else None, material.q)
    n = spline.n_segments
    rest = _bounds("rest_curvature_bounds", rest_curvature_bounds, n)
    curv = _bounds("curvature_bounds", curvature_bounds, n)
    w = V.real_scalar("smoothness", smoothness, nonnegative=True)
    wt = V.real_scalar("tangent_weight", tangent_weight, nonnegative=True)
    margin = V.real_scalar("stability_margin", stability_margin, nonnegative=True)
    tol = V.real_scalar("shape_tolerance", shape_tolerance, nonnegative=True)
    if stiff == "given" and stiffness_bounds is not None:
        raise InputError("stiffness_bounds: only meaningful with stiffness='softest'")
    ei_bounds = _stiffness_bounds(stiffness_bounds)
    q = material.q
    k = spline.curvatures
    bounded = rest[2] or curv[2]

    if stiff == "given":
        EI = material.EI
        k0 = equilibrium_rest_curvatures(spline, EI, q)
        violations = []
        if _violation(k0, rest[0], rest[1]) > 0:
            violations.append("the closed-form rest curvatures violate rest_curvature_bounds")
        if _violation(k, curv[0], curv[1]) > 0:
            violations.append("the sketch's curvatures violate curvature_bounds")
        if stab == "enforce":
            ec = critical_stiffness(spline, material.rhoS, material.g)
            if not EI >= (1.0 + margin) * ec or ec == np.inf:
                violations.append(f"the sketch is not stable with margin {margin} "
                                  f"(EI = {EI:.6g} < (1+m) EI_c = {(1 + margin) * ec:.6g})")
        if meth == Method.CLOSED_FORM.value and violations:
            raise InfeasibleError(f"method='closed-form': {'; '.join(violations)}; "
                                  "use method='auto' or an NLP formulation")
        if meth in ("auto", Method.CLOSED_FORM.value) and not violations:
            return _result(spline, spline, k0, material, _closed_stats(), tic)
        flags = Flags(stability=stab == "enforce", curvature_bounds=curv[2])
        start = {"angles": _clipped_angles(spline, curv), "EI": EI,
                 "rest_curvatures": np.clip(k0, rest[0], rest[1])}
        data_EI = EI
    else:
        if tol == 0.0:
            EI, _ = _softest_exact(spline, q, rest, curv, ei_bounds, margin)
            if meth in ("auto", Method.CLOSED_FORM.value):
                k0 = equilibrium_rest_curvatures(spline, EI, q)
                return _result(spline, spline, k0, material.with_EI(EI),
                               _closed_stats("softest, sketch kept"), tic)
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
        data_EI = EI = guess
        flags = Flags(stability=True, softest=True, shape_constraint=tol > 0,
                      curvature_bounds=curv[2] and tol > 0)
        start = {"angles": spline.angles() if tol == 0 else _clipped_angles(spline, curv),
                 "EI": EI, "rest_curvatures": np.clip(
                     equilibrium_rest_curvatures(spline, EI, q), rest[0], rest[1])}
    reducible = not (flags.stability or flags.softest)
    if meth == Method.NLP_REDUCED.value and not reducible:
        raise InputError("method='nlp-reduced': supports stability='check' and stiffness='given' "
                         f"only, got stability={stab!r}, stiffness={stiff!r}; use "
                         "method='nlp-angles'")
    data = ProblemData(lengths=spline.lengths, target=spline.nodes(),
                       target_angles=spline.angles(), theta0=spline.theta0,
                       EI=data_EI, q=q, rest_bounds=rest[:2], curvature_bounds=curv[:2],
                       stiffness_bounds=ei_bounds, smoothness=w, tangent_weight=wt,
                       margin=margin, shape_tolerance=tol)
    # auto keeps nlp-angles: nlp-reduced is faster at small N but finds worse local
    # optima on some sketches and depends on earlier solves (docs/statics.md)
    form_name = Method.NLP_ANGLES.value if meth == "auto" else meth
    form, built, sol = _solve_nlp(form_name, n, flags, data, start, q)
    mat = material.with_EI(sol.EI)
    equilibrium = ArcSpline.from_angles(spline.lengths, sol.angles, spline.origin)
    nlp_res = moment_residual(spline.lengths, sol.angles, sol.rest_curvatures, sol.EI, q)
    # polish: the rest curvatures that make the NLP's shape an exact equilibrium,
    # then rounding-level bound violations (<= 1e-12 relative) snapped onto the bound
    k0 = _snap(equilibrium_rest_curvatures(equilibrium, sol.EI, q), rest, equilibrium.length)
    stats = dict(sol.stats)
    stats.update(build_time=form.build_time if built else 0.0, bounded=bounded,
                 nlp_moment_residual=nlp_res, polish_change=float(np.max(np.abs(k0 - sol.rest_curvatures))),
                 bound_violation=max(_violation(k0, rest[0], rest[1]),
                                     _violation(equilibrium.curvatures, curv[0], curv[1])),
                 objective=sol.objective)
    result = _result(spline, equilibrium, k0, mat, stats, tic)
    if flags.softest and ei_bounds[0] == 0.0 and result.critical_stiffness == 0.0:
        # the NLP only drove EI towards 0: no least EI exists (as with shape_tolerance = 0)
        raise InputError(_NO_SOFTEST.format(what="a shape within shape_tolerance of the sketch"))
    return result


def _solve_nlp(name, n, flags, data, start, q):
    """Build (or reuse) formulation ``name`` and solve; the start as it needs it."""
    form, built = get_formulation(name, n, flags)
    if name != Method.NLP_REDUCED.value and not flags.softest:
        start = _equilibrium_start(data, start, q)
    return form, built, form.solve(data, start)


def _snap(k0, rest, length):
    """``k0`` with entries outside a bound by at most ``1e-12 max(1/L, |bound|)`` put on it.

    The polished ``k0`` is evaluated in floating point, and ``nlp-reduced`` meets
    its rows to the QP's tolerance: both leave violations at rounding level.
    Each side has its own allowance (an infinite side none). Moving ``k0`` by
    that much changes the equilibrium residual by ``EI l 1e-12 max(1/L, |bound|)``.
    """
    lo, hi = rest[0], rest[1]
    with np.errstate(invalid="ignore"):
        slack_lo = 1e-12 * np.maximum(1.0 / length, np.abs(lo))
        slack_hi = 1e-12 * np.maximum(1.0 / length, np.abs(hi))
        out = np.where(np.isfinite(lo) & (k0 < lo) & (k0 >= lo - slack_lo), lo, k0)
        return np.where(np.isfinite(hi) & (out > hi) & (out <= hi + slack_hi), hi, out)


def _equilibrium_start(spline, start, q):
    """Start the NLP from the equilibrium Newton reaches from the clipped sketch.

    The clipped closed-form ``k0`` with the (clipped) sketch shape violates the
    equilibrium rows; their forward-statics equilibrium satisfies them and is
    stable, which matters most when stability is constrained: an interior-point
    method started where the stability pivots are negative crawls (146 against
    16 iterations at N = 40). O(N); if Newton fails the clipped start is kept.
    """
    try:
        angles, _ = newton_statics(spline.lengths, start["rest_curvatures"], start["EI"], q,
                                   start["angles"])
    except SolverError:
        return start
    return dict(start, angles=angles)


def _clipped_angles(spline, curv):
    k = np.clip(spline.curvatures, curv[0], curv[1])
    return node_angles(spline.lengths, k, spline.theta0)
