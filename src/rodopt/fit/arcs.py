r"""Floating-tangents fit of a G1 arc spline to a sketch (paper section 5.2, supplement section 1).

With the tangent angle ``theta_i`` fixed at each of N+1 gates ``p_i``, the arc
from gate ``i`` to gate ``i+1`` turns by ``Delta_i = theta_{i+1} - theta_i``
and, whatever its length ``l_i``, its chord is ``l_i c_i`` with the fixed
direction ``c_i = R(theta_i) E1(Delta_i)`` (:mod:`rodopt.moments`, exact for
``Delta_i = 0``). Fitting the spline is then a linear least-squares problem in
the start point ``x_0`` and the lengths::

    minimise  sum_{i=0}^{N} |x_i - p_i|^2,   x_{i+1} = x_i + l_i c_i.

Formulations (all return a :class:`FitResult` and agree where they overlap):

``closed-form``
    Write ``r_i = x_i - p_i``. The constraints say exactly that
    ``r_{i+1} - r_i + (p_{i+1} - p_i)`` is parallel to ``c_i``, i.e.
    ``n_i . (r_{i+1} - r_i) = -n_i . (p_{i+1} - p_i)`` with ``n_i`` the unit
    normal of ``c_i``: the fit is the minimum-norm solution of N banded
    equations in the residuals, ``r = B^T lambda`` with ``(B B^T) lambda = b``.
    ``B B^T`` is tridiagonal, ``2`` on the diagonal and ``-n_i . n_{i+1}`` off it,
    symmetric positive definite (condition number at most about ``0.4 N^2``), and
    is solved by cyclic reduction in O(N) work with O(log N) vectorised steps.
    Then ``l_i = c_i . (p_{i+1} - p_i + r_{i+1} - r_i) / |c_i|^2``. Nothing
    divides by the turning, so straight arcs are regular.
``paper``
    The supplement's dense normal equations in ``(x_0, alpha)``
    (:func:`rodopt.paper.fit_normal_equations`), ``l_i = alpha_i Delta_i``;
    O(N^3), singular for straight arcs. For validation.
``nlp``
    CasADi/IPOPT with bounds ``l_i >= max(min_length, |Delta_i| / max_curvature)``
    (:mod:`rodopt.fit.nlp`).
``refine``
    Starts from the linear fit and also floats the tangent angles to minimise
    the squared distance to the whole sketch (:mod:`rodopt.fit.nlp`).
``auto``
    ``closed-form`` when its lengths satisfy the bounds (and are positive),
    otherwise ``nlp``.

The spline starts at the fitted ``x_0`` (not at the first gate) with tangent
``theta_0``. Gates of a raw sketch, their tangents, the unwrapping of the
turning and corners are described in :mod:`rodopt.fit.sketch`.
"""

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import _validate as V
from .. import paper, tridiagonal
from .distances import arc_distance, localized_hausdorff
from ..errors import InfeasibleError, InputError
from .nlp import solve_bounded_linear, solve_refinement
from ..geometry import ArcSpline
from ..moments import rotated_moments
from ..options import SolverOptions, thaw
from .sketch import DEFAULT_CORNER_ANGLE, Sketch, check_tangent_directions, decimate

__all__ = [
    "METHODS",
    "FitOptions",
    "FitResult",
    "fit_arcs",
    "arc_directions",
    "solve_closed_form",
]

#: Accepted values of ``method``.
METHODS = ("auto", "closed-form", "paper", "nlp", "refine")
#: Stats keys every result carries, with their values for a fit without a solver.
_STATS_DEFAULTS = {"solver": "closed-form", "status": "solved", "success": True,
                   "iterations": 0, "build_time": 0.0, "solve_time": 0.0}
#: Largest number of arcs (the bounded fit NLP needs gigabytes beyond it).
MAX_SEGMENTS = 1 << 14
# largest N for the supplement's dense normal equations (0.13 GB)
_PAPER_MAX = 4096


@dataclass(frozen=True)
class FitOptions:
    """Settings of :func:`fit_arcs` beyond the contract's arguments.

    Attributes
    ----------
    smoothing : float or None
        Half-width (length units) of the tangent-estimation window; None picks
        it from the sketch (see :class:`rodopt.fit.sketch.Sketch`).
    corner_angle : float or None
        Direction change (radians, within one window) above which a sketch
        vertex is a corner; None disables corner detection.
    corners : {"split", "round"}
        ``"split"``: two gates on each corner's vertex, with the incoming and
        the outgoing tangent, so one short arc turns the corner (needs
        ``segments >= 2 * corners + 1``). ``"round"``: gates evenly spaced
        regardless; the arcs across a corner round it off.
    refine_samples : int
        Sketch samples per arc in the ``refine`` objective.
    length_floor : float
        Lower bound on every length when lengths must be kept positive and no
        ``min_length`` is given, relative to the mean arc length ``L / N``.
    max_segments : int
        Largest N accepted as ``segments`` and tried when searching for
        ``tolerance`` (beyond it the bounded NLP needs gigabytes).
    error_samples : int
        Samples per arc (and per gate interval) when measuring ``max_error``.
    max_points : int
        A raw sketch with more points is first decimated to about this many:
        means of consecutive blocks of ``ceil(M / max_points)`` points, the two end
        points kept exactly (``stats["decimated"]`` records both counts). A block
        mean moves a smooth curve by about ``kappa (block length)^2 / 8`` and
        divides white noise by ``sqrt(block)``; the fit and its errors are then
        measured on the decimated sketch, at a cost proportional to ``max_points``,
        not to ``M`` (1e6 drawn points cost minutes and gigabytes otherwise).
    ipopt : dict
        IPOPT options overriding :data:`rodopt.fit.nlp.DEFAULT_IPOPT` (copied).
    """

    smoothing: float | None = None
    corner_angle: float | None = DEFAULT_CORNER_ANGLE
    corners: str = "split"
    refine_samples: int = 6
    length_floor: float = 1e-6
    max_segments: int = MAX_SEGMENTS
    error_samples: int = 16
    max_points: int = 20000
    ipopt: dict = field(default_factory=dict)

    def __post_init__(self):
        V.real_scalar("smoothing", self.smoothing, positive=True, allow_none=True)
        V.real_scalar("length_floor", self.length_floor, positive=True)
        V.choice("corners", self.corners, ("split", "round"))
        for name in ("refine_samples", "max_segments", "error_samples"):
            _integer(name, getattr(self, name), 1)
        _integer("max_points", self.max_points, 100)
        if not isinstance(self.ipopt, dict):
            raise InputError(f"ipopt: expected a dict of IPOPT options, got {self.ipopt!r}")
        object.__setattr__(self, "ipopt", dict(self.ipopt))


@dataclass(frozen=True)
class FitResult:
    """Result of :func:`fit_arcs`.

    Attributes
    ----------
    spline : ArcSpline
        The fitted G1 arc spline (N arcs, starting at the fitted start point).
    rms_error : float
        Root mean square distance between the N+1 spline nodes and their gates
        (the linear fits' objective; the refinement lets nodes slide along
        the sketch, so there it is no measure of quality: see ``rms_distance``).
    max_error : float
        Localized two-sided Hausdorff distance between the spline and the
        sketch polyline (see :mod:`rodopt.fit.distances`): each arc is compared with
        the sketch between the neighbouring gates and vice versa.
    stats : dict
        ``method`` (formulation used), ``requested_method``, ``segments``,
        the keys every rodopt result has (``method``, ``solver``, ``status``,
        ``success``, ``iterations``, ``build_time``, ``solve_time``,
        ``wall_time`` in s), ``timings`` (per phase), ``gates`` (N+1, 2), ``tangents`` (N+1, 2),
        ``angles`` (N+1,), ``gate_s`` (N+1,), ``rms_distance`` (RMS distance
        from the sketch to the spline), ``sketch_length``, ``window``,
        ``corners`` (list of dict), ``warnings`` (list of str),
        ``lower_bounds`` (N,) or None, ``active_bounds`` (count),
        ``start_method``
        (refinement: the linear fit it started from),
        ``tolerance_search`` (list of (N, max_error)) when ``tolerance`` was given.
    """

    spline: ArcSpline
    rms_error: float
    max_error: float
    stats: dict

    def to_dict(self):
        """JSON-ready plain-Python representation (scalar stats only)."""
        return {"spline": self.spline.to_dict(), "rms_error": self.rms_error,
                "max_error": self.max_error,
                "stats": {k: v for k, v in self.stats.items()
                          if isinstance(v, (str, int, float, bool, type(None)))}}


class _TooMuchTurning(InputError):
    """An arc would turn by a full circle: more segments are needed."""


def _integer(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InputError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


# ---------------------------------------------------------------------------
# closed form


def arc_directions(angles):
    """Chord per unit length of each arc, ``c_i = R(theta_i) E1(Delta_i)``.

    Parameters
    ----------
    angles : ndarray, shape (N+1,)
        Unwrapped gate tangent angles.

    Returns
    -------
    ndarray, shape (N, 2)
    """
    (p0, q0), = rotated_moments(angles[:-1], np.diff(angles), 0)
    return np.column_stack((q0, p0))


def solve_closed_form(gates, angles):
    """Least-squares start point and arc lengths for fixed gate tangents, in O(N).

    Parameters
    ----------
    gates : ndarray, shape (N+1, 2)
    angles : ndarray, shape (N+1,)
        Unwrapped tangent angles (radians); every ``|Delta_i|`` below 2 pi.

    Returns
    -------
    origin : ndarray, shape (2,)
        Fitted start point ``x_0``.
    lengths : ndarray, shape (N,)
        Signed lengths (a non-positive value is a reversed arc).
    residuals : ndarray, shape (N+1, 2)
        ``x_i - p_i`` at the optimum.
    """
    c = arc_directions(angles)
    nc = np.hypot(c[:, 0], c[:, 1])
    u = c / nc[:, None]
    nrm = np.column_stack((-u[:, 1], u[:, 0]))
    dp = np.diff(gates, axis=0)
    b = -np.einsum("ij,ij->i", nrm, dp)
    off = -np.einsum("ij,ij->i", nrm[:-1], nrm[1:])
    # the normal matrix 2 I + off-diagonals of modulus <= 1 is positive definite (its
    # quadratic form is at least that of |x| under tridiag(-1, 2, -1))
    lam = tridiagonal.spd_solve(np.full(b.size, 2.0), off, b)
    r = np.zeros_like(gates)
    r[:-1] -= lam[:, None] * nrm
    r[1:] += lam[:, None] * nrm
    lengths = np.einsum("ij,ij->i", dp + np.diff(r, axis=0), u) / nc
    return gates[0] + r[0], lengths, r


# ---------------------------------------------------------------------------
# one fit at fixed gates


@dataclass(frozen=True)
class _Gates:
    s: np.ndarray        # (N+1,) arc length along the sketch
    points: np.ndarray   # (N+1, 2)
    angles: np.ndarray   # (N+1,)


def _angles_from_tangents(tangents, m):
    try:
        ndim = np.ndim(tangents)
    except ValueError:  # ragged nesting: let real_array report it
        ndim = 2
    if ndim == 1:
        return V.real_array("tangents", tangents, shape=(m,))
    t = V.real_array("tangents", tangents, ndim=2, shape=(m, 2))
    norm = np.hypot(t[:, 0], t[:, 1])
    if not (norm > 0).all():
        i = int(np.argmin(norm))
        raise InputError(f"tangents: expected non-zero vectors, got {t[i].tolist()} at index {i}")
    raw = np.arctan2(t[:, 1], t[:, 0])
    turn = np.angle(np.exp(1j * np.diff(raw)))
    return raw[0] + np.concatenate(([0.0], np.cumsum(turn)))


def _lower_bounds(turning, min_length, max_curvature):
    if min_length is None and max_curvature is None:
        return None
    lb = np.zeros_like(turning)
    if min_length is not None:
        lb = np.maximum(lb, min_length)
    if max_curvature is not None:
        lb = np.maximum(lb, np.abs(turning) / max_curvature)
    return lb


def _check_feasible(lb, turning, n, length_ref, min_length, max_curvature):
    need = float(lb.sum())
    if need <= length_ref:
        return
    if min_length is not None and min_length * n > length_ref:
        raise InfeasibleError(
            f"min_length: {n} arcs of length >= {min_length:.6g} total {min_length * n:.6g}, "
            f"longer than the sketch ({length_ref:.6g}); no spline along the sketch meets it: "
            f"use fewer segments or min_length <= {length_ref / n:.6g}")
    total_turn = float(np.abs(turning).sum())
    if max_curvature is not None and total_turn / max_curvature > length_ref:
        raise InfeasibleError(
            f"max_curvature: the tangents turn by {total_turn:.6g} rad in total, which needs "
            f"arcs of total length >= {total_turn / max_curvature:.6g} at |curvature| <= "
            f"{max_curvature:.6g}, but the sketch is only {length_ref:.6g} long; no spline "
            f"along the sketch meets it: use max_curvature >= {total_turn / length_ref:.6g}")
    raise InfeasibleError(
        f"min_length={min_length!r} and max_curvature={max_curvature!r} together need arcs of "
        f"total length >= {need:.6g}, longer than the sketch ({length_ref:.6g})")


def _reject_reversed(lengths, lb, method):
    floor = np.zeros_like(lengths) if lb is None else lb
    bad = np.flatnonzero((lengths <= 0) | (lengths < floor * (1 - 1e-12)))
    if bad.size:
        i = int(bad[0])
        what = "a non-positive length" if lengths[i] <= 0 else f"a length below its bound {floor[i]:.6g}"
        raise InfeasibleError(
            f"method: {method!r} gives arc {i} {what} (l = {lengths[i]:.6g}); it cannot keep "
            f"lengths positive or honour bounds: use method='auto' or 'nlp'")


def _fit_gates(gates, sketch, *, min_length, max_curvature, method, options, refine_ok):
    """One fit at fixed gates; returns a FitResult (stats without tolerance_search)."""
    t_start = time.perf_counter()
    if method == "refine" and not refine_ok:
        raise InputError("method: 'refine' needs a raw sketch; with tangents given the "
                         "points are the gates and there is no sketch between them")
    n = gates.points.shape[0] - 1
    turning = np.diff(gates.angles)
    c = arc_directions(gates.angles)
    nc = np.hypot(c[:, 0], c[:, 1])
    if (nc < 1e-8).any():
        i = int(np.argmin(nc))
        raise _TooMuchTurning(
            f"segments: arc {i} would turn by {turning[i]:.6g} rad (a full circle), so its chord "
            f"vanishes and its length is undetermined; use more segments")
    length_ref = max(sketch.length, float((np.hypot(*np.diff(gates.points, axis=0).T) / nc).sum()))
    lb = _lower_bounds(turning, min_length, max_curvature)
    if lb is not None:
        _check_feasible(lb, turning, n, length_ref, min_length, max_curvature)
    floor = options.length_floor * length_ref / n
    lower = np.maximum(floor, lb) if lb is not None else np.full(n, floor)
    warnings = []
    stats = {"requested_method": method, "segments": n, "solver": "closed-form", "status": "solved",
             "success": True, "iterations": 0}

    if method == "paper":
        if n > _PAPER_MAX:
            raise InputError(f"method: 'paper' builds a dense ({n + 2})^2 system "
                             f"({8 * (n + 2) ** 2 / 1e9:.2g} GB, O(N^3) to solve); it is kept for "
                             f"validation up to N = {_PAPER_MAX}: use 'closed-form' (same result)")
        t = np.column_stack((np.cos(gates.angles), np.sin(gates.angles)))
        origin, alpha = paper.fit_normal_equations(gates.points, t)
        lengths = alpha * turning
        stats.update(method="paper", solver="numpy.linalg.solve")
        _reject_reversed(lengths, lb, method)
    else:
        origin, lengths, _ = solve_closed_form(gates.points, gates.angles)
        stats["method"] = "closed-form"
        ok = (lengths > 0).all() and (lb is None or (lengths >= lb).all())
        if method == "closed-form":
            _reject_reversed(lengths, lb, method)
        elif method == "nlp" or not ok:
            if not ok:
                bad = np.flatnonzero(lengths < lower)
                warnings.append(f"closed form violates the length bounds at {bad.size} arc(s) "
                                f"(first: arc {int(bad[0])}, l = {lengths[bad[0]]:.6g}); "
                                f"solved the bounded NLP")
            origin, lengths, st = solve_bounded_linear(gates.points, c, lower, lengths,
                                                       ipopt=options.ipopt)
            stats.update(st, method="nlp")
    angles = gates.angles
    if method == "refine":
        stats["start_method"] = stats["method"]
        angles, lengths, origin, st = _refine(gates, sketch, angles, lengths, origin, lower,
                                              max_curvature, options)
        stats.update(st, method="refine")
    curv = np.diff(angles) / lengths
    if max_curvature is not None:  # clip solver-tolerance excess (<= constr_viol_tol)
        lengths = np.maximum(lengths, np.abs(np.diff(angles)) / max_curvature)
        curv = np.diff(angles) / lengths
    spline = ArcSpline(lengths, curv, angles[0], origin)
    t_solve = time.perf_counter()
    rms = float(np.sqrt(np.mean(np.sum((spline.nodes() - gates.points) ** 2, axis=1))))
    max_err, rms_dist = localized_hausdorff(spline, sketch.raw_points, sketch.raw_s,
                                            sketch.to_raw(gates.s), per_arc=options.error_samples)
    t_end = time.perf_counter()
    if sketch.corners:
        how = ("each is turned on one short arc between two gates on its vertex"
               if options.corners == "split" else "the arcs across them round them off")
        warnings.append(f"{len(sketch.corners)} corner(s) in the sketch (vertices "
                        f"{[c['index'] for c in sketch.corners]}) turn by more than corner_angle "
                        f"within one window, which no G1 curve follows; {how}")
    active = 0 if lb is None else int(np.sum(lengths <= lb * (1 + 1e-7)))
    stats.update(
        gates=gates.points, tangents=np.column_stack((np.cos(gates.angles), np.sin(gates.angles))),
        angles=gates.angles, gate_s=gates.s, rms_distance=rms_dist, sketch_length=sketch.length,
        window=getattr(sketch, "window", None), corners=list(sketch.corners), warnings=warnings,
        lower_bounds=lb, active_bounds=active,
        timings={"solve": t_solve - t_start, "errors": t_end - t_solve})
    return FitResult(spline=spline, rms_error=rms, max_error=float(max_err), stats=stats)


def _refine(gates, sketch, angles, lengths, origin, lower, max_curvature, options):
    m = options.refine_samples
    frac = (np.arange(m) + 0.5) / m
    s = gates.s[:-1, None] + frac[None, :] * np.diff(gates.s)[:, None]
    samples = sketch.raw_at(s)
    start = ArcSpline(lengths, np.diff(angles) / lengths, angles[0], origin)
    nodes = start.nodes()
    _, u = arc_distance(samples, nodes[:-1, None, :], angles[:-1, None],
                        np.diff(angles)[:, None], lengths[:, None])
    ends = sketch.raw_points[[0, -1]]
    return solve_refinement(samples, ends, angles, lengths, origin, u, lower,
                            max_curvature=max_curvature, ipopt=options.ipopt)


# ---------------------------------------------------------------------------
# public entry point


def fit_arcs(points, tangents=None, segments=None, *, tolerance=None, max_curvature=None,
             min_length=None, method="auto", options=None, solver_options=None):
    """Fit a G1 arc spline to a sketch by floating tangents interpolation.

    Parameters
    ----------
    points : array_like, shape (M, 2)
        Without ``tangents``: the sketch, a polyline (dense or coarse, y up).
        With ``tangents``: the gates themselves.
    tangents : array_like, shape (M, 2) or (M,), optional
        Tangent vectors (non-zero; normalised, turning between consecutive
        ones taken in (-pi, pi]) or tangent angles in radians (used as given,
        so an arc may turn by more than pi). None estimates them.
    segments : int, optional
        Number of arcs N (gates evenly spaced in arc length). With ``tangents``
        it must be ``M - 1`` or None.
    tolerance : float, optional
        Instead of ``segments``: the smallest N (searched by doubling, then
        bisection) whose spline stays within this distance of the sketch
        (``max_error``). Not allowed with ``tangents``.
    max_curvature : float, optional
        Bound on ``|k_i|`` (1/length), > 0.
    min_length : float, optional
        Bound on every arc length, > 0.
    method : {"auto", "closed-form", "paper", "nlp", "refine"}
        Formulation (module docstring).
    options : FitOptions, optional
    solver_options : SolverOptions, optional
        Its ``ipopt`` overrides are applied over ``options.ipopt`` (the ``nlp``
        and ``refine`` fits); they are part of the solver cache key.

    Returns
    -------
    FitResult

    Raises
    ------
    InputError
        Malformed points or tangents, bad arguments, an arc turning a full circle.
    InfeasibleError
        Bounds that no spline along the sketch meets, a tolerance not reached
        within ``options.max_segments``, or a closed form asked to honour bounds.
    SolverError
        IPOPT did not converge.
    """
    t0 = time.perf_counter()
    method = V.choice("method", method, METHODS)
    options = FitOptions() if options is None else options
    if not isinstance(options, FitOptions):
        raise InputError(f"options: expected a FitOptions, got {type(options).__name__}")
    if solver_options is not None:
        if not isinstance(solver_options, SolverOptions):
            raise InputError(f"solver_options: expected a rodopt.SolverOptions, "
                             f"got {type(solver_options).__name__}")
        options = dataclasses.replace(options, ipopt={**options.ipopt, **thaw(solver_options.ipopt)})
    max_curvature = V.real_scalar("max_curvature", max_curvature, positive=True, allow_none=True)
    min_length = V.real_scalar("min_length", min_length, positive=True, allow_none=True)
    tolerance = V.real_scalar("tolerance", tolerance, positive=True, allow_none=True)
    if segments is not None:
        segments = _integer("segments", segments, 1)
        if segments > options.max_segments:
            raise InputError(f"segments: expected an integer <= {options.max_segments} "
                             f"(FitOptions.max_segments), got {segments}")
    kw = dict(min_length=min_length, max_curvature=max_curvature, method=method, options=options)

    if tangents is not None:
        sketch = Sketch(points, corner_angle=None, denoise=False)
        angles = _angles_from_tangents(tangents, sketch.points.shape[0])
        n = sketch.points.shape[0] - 1
        if segments is not None and segments != n:
            raise InputError(f"segments: with tangents given the points are the gates, so N = "
                             f"{n}; expected segments=None or {n}, got {segments}")
        if tolerance is not None:
            raise InputError("tolerance: not allowed with tangents (the points are the gates, "
                             "so N is fixed); give a raw sketch instead")
        check_tangent_directions(sketch.points, angles)
        result = _fit_gates(_Gates(sketch.s, sketch.points, angles), sketch, refine_ok=False, **kw)
        history = None
    else:
        if (segments is None) == (tolerance is None):
            raise InputError(f"segments, tolerance: expected exactly one for a raw sketch, got "
                             f"segments={segments!r}, tolerance={tolerance!r}")
        t_sk = time.perf_counter()
        points, decimated = decimate(points, options.max_points)
        sketch = Sketch(points, window=options.smoothing, corner_angle=options.corner_angle)
        t_sketch = time.perf_counter() - t_sk

        split = options.corners == "split"

        def fit_n(n):
            return _fit_gates(_Gates(*sketch.gates(n, split)), sketch, refine_ok=True, **kw)

        if segments is not None:
            result, history = fit_n(segments), None
        else:
            result, history = _search(fit_n, tolerance, sketch.min_segments(split),
                                      options.max_segments)
    stats = dict(result.stats)
    if tangents is None:
        stats["timings"] = dict(stats["timings"], sketch=t_sketch)
        stats["decimated"] = decimated
    if history is not None:
        stats["tolerance_search"] = history
    for key, value in _STATS_DEFAULTS.items():
        stats.setdefault(key, value)
    stats["wall_time"] = time.perf_counter() - t0
    for key in ("gates", "tangents", "angles", "gate_s", "lower_bounds"):
        if isinstance(stats.get(key), np.ndarray):
            stats[key] = stats[key].copy()
            stats[key].flags.writeable = False
    return dataclasses.replace(result, stats=stats)


def _search(fit_n, tolerance, first, max_segments):
    """Smallest N >= ``first`` with ``max_error <= tolerance``: doubling, then bisection."""
    history = []

    def attempt(n):
        try:
            res = fit_n(n)
        except _TooMuchTurning:
            history.append((n, math.inf))
            return None
        history.append((n, res.max_error))
        return res

    fail, n, best = first - 1, max(first, 1), None
    while True:
        try:
            res = attempt(n)
        except InfeasibleError as exc:
            raise InfeasibleError(f"tolerance: no N up to {n} meets tolerance={tolerance:.6g} "
                                  f"within the bounds (tried {history}); at N={n}: {exc}") from None
        if res is not None and res.max_error <= tolerance:
            best = res
            break
        fail = n
        if n >= max_segments:
            done = [e for _, e in history if math.isfinite(e)]
            reached = f"{min(done):.6g}" if done else "none"
            raise InfeasibleError(f"tolerance: {tolerance:.6g} not reached with up to "
                                  f"max_segments={max_segments} arcs (smallest error {reached}); "
                                  f"raise FitOptions.max_segments or the tolerance")
        n = min(2 * n, max_segments)
    hi = n
    while hi - fail > 1:
        mid = (hi + fail) // 2
        try:
            res = attempt(mid)
        except InfeasibleError:
            res = None
        if res is not None and res.max_error <= tolerance:
            hi, best = mid, res
        else:
            fail = mid
    return best, history
