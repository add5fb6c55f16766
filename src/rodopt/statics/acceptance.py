r"""What a candidate answer of bounded inverse statics must meet, checked independently of
the solver that produced it, and the certificate that refuses curvature bounds no
equilibrium can meet.

* :func:`verify`: rest curvatures inside their bounds, equilibrium curvatures inside
  theirs (each with a rounding allowance), every arc's moment imbalance at most
  ``RESIDUAL_TOL`` of its moment scale, the Hessian positive definite (and the margin
  with ``stability="enforce"``);
* :func:`snap`: rounding-level bound violations of a polished ``k0`` put on the bound;
* :func:`reachable_curvatures`, :func:`check_reachable`: the interval of curvatures an
  equilibrium can have on each arc, whatever its shape, and the InfeasibleError when the
  curvature bounds miss it.

Used by :mod:`rodopt.statics.bounded` (``auto``) and :mod:`rodopt.statics.inverse`.
"""

import numpy as np

from ..energy import gradient_and_gravity_hessian
from ..errors import InfeasibleError
from .forward import RESIDUAL_TOL, ratio_of_gradient
from .stability import report as stability_report_of

__all__ = ["BOUND_RTOL", "CURVATURE_RTOL", "snap", "snap_curvatures", "verify", "reachable_curvatures",
           "check_reachable", "allowance_by_entry", "excess_by_entry", "excess"]

#: Relative allowance on bounds for rounding (of ``max(1/L, |bound|)``).
BOUND_RTOL = 1e-12
#: Relative allowance on curvature bounds (the curvatures are differences of node
#: angles over lengths, rounded far above the rest curvatures' 1e-12).
CURVATURE_RTOL = 1e-9


def snap(k0, rest, length):
    """``k0`` with entries outside a bound by at most ``1e-12 max(1/L, |bound|)`` put on it.

    The polished ``k0`` is evaluated in floating point and the formulations meet
    their rows to a tolerance: both leave violations at rounding level. Each
    side has its own allowance (an infinite side none). Moving ``k0`` by that
    much changes the equilibrium residual by ``EI l 1e-12 max(1/L, |bound|)``.
    """
    lo, hi = rest[0], rest[1]
    with np.errstate(invalid="ignore"):
        slack_lo = BOUND_RTOL * np.maximum(1.0 / length, np.abs(lo))
        slack_hi = BOUND_RTOL * np.maximum(1.0 / length, np.abs(hi))
        out = np.where(np.isfinite(lo) & (k0 < lo) & (k0 >= lo - slack_lo), lo, k0)
        return np.where(np.isfinite(hi) & (out > hi) & (out <= hi + slack_hi), hi, out)


def snap_curvatures(spline, curvature):
    """``spline`` with curvatures outside a ``curvature`` bound by at most
    ``CURVATURE_RTOL max(1/L, |that bound|)`` put on it: an answer's curvatures then lie
    inside the bounds exactly, as its rest curvatures do (:func:`snap`). The NLPs meet
    the curvature rows to their constraint tolerance, and an equilibrium's curvatures
    are differences of node angles over lengths (0425 of the seed-3 battery, a drawn
    cusp: ``k = 2.6e7`` 1/m, 2.5e-12 of it above its bound). Moving ``k_j`` by that much
    changes arc j's moment imbalance by at most ``CURVATURE_RTOL`` of its moment scale
    (which holds ``EI |k_j|``), a tenth of the residual tolerance; the caller verifies the
    snapped spline (:class:`rodopt.statics.candidates.Collector` keeps the unsnapped one
    when only that verifies). The same object when nothing moves."""
    k = spline.curvatures
    lo, hi = curvature
    L = spline.length
    with np.errstate(invalid="ignore"):
        slack_lo = CURVATURE_RTOL * np.maximum(1.0 / L, np.abs(lo))
        slack_hi = CURVATURE_RTOL * np.maximum(1.0 / L, np.abs(hi))
        below = np.isfinite(lo) & (k < lo) & (k >= lo - slack_lo)
        above = np.isfinite(hi) & (k > hi) & (k <= hi + slack_hi)
    if not (below.any() or above.any()):
        return spline
    out = np.where(below, lo, np.where(above, hi, k))
    return type(spline)(spline.lengths, out, spline.theta0, spline.origin)


def reachable_curvatures(lengths, rest, EI, q):
    """Bounds on the curvature of every equilibrium with rest curvatures in ``rest``.

    At equilibrium ``EI (k_i - k0_i)`` is minus the gravity moment averaged over arc
    ``i`` (the closed form, :func:`rodopt.energy.equilibrium_rest_curvatures`), and
    the moment at arc length ``s`` of the rod beyond it is at most ``q (L - s)^2 / 2``
    (no point is farther than its arc length away), whatever the shape. So
    ``|k_i - k0_i| <= (q / EI) ((L - s_i)^3 - (L - s_{i+1})^3) / (6 l_i)``.

    Returns
    -------
    lo, hi : ndarray, shape (N,)
        ``rest[0] - spread`` and ``rest[1] + spread`` (infinite where the rest bound is).
    """
    a = np.cumsum(lengths[::-1])[::-1]
    b = a - lengths
    # (a^3 - b^3) / (6 l) without the cancellation of short arcs far from the end
    spread = (q / EI) * (a * a + a * b + b * b) / 6.0
    return rest[0] - spread, rest[1] + spread


def check_reachable(problem):
    """InfeasibleError when a curvature bound excludes every equilibrium on some arc.

    A certificate (:func:`reachable_curvatures`), not a search: arcs where the
    interval of curvatures an equilibrium can have misses the curvature bounds by
    more than the allowance of :func:`excess_by_entry` at ``1e-6`` (of
    ``max(1/L, |bound|)``: far above rounding and the verification's tolerances, so
    only clear infeasibility is refused unsolved).
    """
    if not problem.curvature_bounded:
        return
    lengths = problem.spline.lengths
    lo, hi = reachable_curvatures(lengths, problem.rest, problem.material.EI, problem.q)
    klo, khi = problem.curvature
    L, inf = problem.spline.length, np.full(lengths.size, np.inf)
    bad = np.flatnonzero((excess_by_entry(hi, (klo, inf), 1e-6, L) > 0)
                         | (excess_by_entry(lo, (-inf, khi), 1e-6, L) > 0))
    if not bad.size:
        return
    shown = ", ".join(f"arc {j} needs k in [{klo[j]:.6g}, {khi[j]:.6g}] but its equilibria "
                      f"have k in [{lo[j]:.6g}, {hi[j]:.6g}]" for j in bad[:4])
    more = f" and {bad.size - 4} more arcs" if bad.size > 4 else ""
    raise InfeasibleError(
        f"curvature_bounds: no equilibrium exists with rest curvatures in "
        f"rest_curvature_bounds ({shown}{more}: a rest curvature bound plus the largest "
        f"gravity moment of the rod beyond, q (L - s)^2 / 2 over EI, cannot reach the "
        f"curvature bound); widen one of the two bounds, or lower EI (a softer rod bends "
        f"farther from its rest shape)")


def verify(problem, equilibrium, k0, material):
    """Check a candidate on the project's own terms.

    Returns
    -------
    (bool, str, StabilityReport or None)
        Verified, the reason if not, and the stability report.
    """
    L = equilibrium.length
    rest, curv = problem.rest, problem.curvature
    over = excess(k0, rest, BOUND_RTOL, L)
    if over > 0:
        return False, f"rest curvatures leave their bounds by {over:.3g} 1/m", None
    over = excess(equilibrium.curvatures, curv, CURVATURE_RTOL, L)
    if over > 0:
        return False, f"curvatures leave curvature_bounds by {over:.3g} 1/m", None
    # the residual and the stability report from one evaluation of the arcs' moments
    lengths, angles, EI, q = equilibrium.lengths, equilibrium.angles(), material.EI, material.q
    grad, g_diag, g_off = gradient_and_gravity_hessian(lengths, angles, k0, EI, q)
    ratio = ratio_of_gradient(grad, lengths, angles, k0, EI, q)
    if not ratio <= RESIDUAL_TOL:
        return False, f"moment residual {ratio:.3g} of its scale > {RESIDUAL_TOL:g}", None
    report = stability_report_of(lengths, g_diag, g_off, EI, q)
    if problem.stability == "any":
        return True, "", report
    if not report.stable:
        return False, (f"unstable (min eigenvalue {report.min_eigenvalue:.3g} N m^2)"), report
    if problem.stability == "enforce":
        need = problem.margin / (1.0 + problem.margin) * material.EI
        if not report.min_eigenvalue >= need * (1.0 - 1e-9):
            return False, (f"stable but below the margin (min eigenvalue "
                           f"{report.min_eigenvalue:.3g} < {need:.3g} N m^2)"), report
    return True, "", report


def allowance_by_entry(bounds, rtol, length):
    """Each entry's rounding allowance on ``bounds``: ``rtol max(1/L, |lo_j|, |hi_j|)``
    (finite sides only)."""
    lo, hi = bounds
    size = np.maximum(np.where(np.isfinite(lo), np.abs(lo), 0.0),
                      np.where(np.isfinite(hi), np.abs(hi), 0.0))
    return rtol * np.maximum(1.0 / length, size)


def excess_by_entry(values, bounds, rtol, length):
    """Each entry's violation of ``bounds`` beyond its own allowance
    (:func:`allowance_by_entry`; as :func:`snap`); <= 0 within."""
    lo, hi = bounds
    allow = allowance_by_entry(bounds, rtol, length)
    with np.errstate(invalid="ignore"):
        excess = np.maximum(lo - values, values - hi) - allow
    return np.where(np.isnan(excess), -np.inf, excess)


def excess(values, bounds, rtol, length):
    """The largest of :func:`excess_by_entry`, 0 when every entry is within."""
    return float(np.max(excess_by_entry(values, bounds, rtol, length), initial=0.0))
