r"""A certificate that curvature bounds admit no stable equilibrium.

In curvature coordinates the Hessian of ``E_p`` does not depend on the rest curvatures,

.. math:: \nabla^2_k E_p = EI\,\mathrm{diag}(l) + H_g(\theta),\qquad
          v^T H_g v = -q \int_0^L (L - s) \sin\theta(s)\, \delta\theta_v(s)^2\, ds,

with ``delta theta_v(s) = sum_j v_j dtheta(s)/dk_j`` (``l_j`` on arcs after ``j``, ``u`` on
arc ``j``: the angle is linear in ``k``). Curvature bounds confine the angle at arc length
``s`` to ``theta_0 + [Lo(s), Hi(s)]`` (the bounds integrated), whatever the shape, so
``sin theta(s) >= m(s)``, the least sine over that interval, and, the weight
``(L - s) delta theta_v^2`` being nonnegative,

.. math:: v^T H_g(\theta) v \le v^T M v,\qquad
          M = -q \int_0^L (L - s)\, m(s)\, g(s) g(s)^T ds

for every admissible shape and every ``v``. If ``(1 - f) EI diag(l) + M`` has a negative
eigenvalue, its eigenvector is a direction in which every shape inside the curvature
bounds loses stability (with the margin fraction ``f``): no stable equilibrium exists, and
:func:`check_stable_reachable` says so before any solve. This is the case of a soft rod
rising from its clamp that the bounds keep from bending over (a heavy column above its
buckling load: Greenhill's ``EI < q L^3 / 7.837`` for a straight vertical one).

``m(s)`` is bounded from below piecewise (each arc in :data:`PIECES` pieces, the least
sine over the angles the piece can reach), which only weakens the bound; the integrals
of the polynomial weights are exact. The eigenvalue is accepted as negative only beyond
:data:`CERTIFICATE_RTOL` of the problem's stiffness scale.
"""

import numpy as np

from ..errors import InfeasibleError
from .acceptance import CURVATURE_RTOL, allowance_by_entry

__all__ = ["least_sine", "bound_matrix", "instability_certificate", "check_stable_reachable",
           "PIECES", "CERTIFICATE_RTOL"]

#: Pieces of each arc on which the least sine is taken (more: a sharper bound, O(N) work).
PIECES = 8
#: The certificate's eigenvalue must lie below ``-CERTIFICATE_RTOL ((1 - f) EI + q L^3)``
#: (in the curvature-coordinate metric ``diag(l)``): far above the rounding of ``M``.
CERTIFICATE_RTOL = 1e-8


def least_sine(a, b):
    """``min sin(t)`` over ``t`` in ``[a, b]`` (elementwise, ``a <= b``; infinite ends
    allowed)."""
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    out = np.minimum(np.sin(np.where(np.isfinite(a), a, 0.0)),
                     np.sin(np.where(np.isfinite(b), b, 0.0)))
    # a trough 3 pi/2 + 2 pi n inside [a, b]: the first one at or after a
    with np.errstate(invalid="ignore"):
        trough = 1.5 * np.pi + 2.0 * np.pi * np.ceil((a - 1.5 * np.pi) / (2.0 * np.pi))
        inside = ~np.isfinite(a) | ~np.isfinite(b) | (b - a >= 2.0 * np.pi) | (trough <= b)
    return np.where(inside, -1.0, out)


def _weights(a, u0, u1):
    """``int_{u0}^{u1} (a - u) u^p du`` for p = 0, 1, 2."""
    def prim(u):
        return (a * u - u**2 / 2, a * u**2 / 2 - u**3 / 3, a * u**3 / 3 - u**4 / 4)
    return tuple(hi - lo for hi, lo in zip(prim(u1), prim(u0)))


def bound_matrix(lengths, theta0, curvature_bounds, q, pieces=PIECES):
    """``M`` of the module docstring, shape (N, N): ``v^T H_g v <= v^T M v`` for every
    shape whose curvatures lie inside ``curvature_bounds`` (arrays of shape (N,), infinite
    entries allowed) and every ``v`` (curvature coordinates, N m^... per (1/m)^2).
    """
    l = np.asarray(lengths, float)
    n = l.size
    lo, hi = (np.broadcast_to(np.asarray(b, float), (n,)) for b in curvature_bounds)
    L = float(np.sum(l))
    start = np.concatenate(([0.0], np.cumsum(l)[:-1]))
    with np.errstate(invalid="ignore"):
        # reachable angle offsets at each arc's start (inf - inf cannot arise: lo <= hi)
        lo_start = np.concatenate(([0.0], np.cumsum(lo * l)[:-1]))
        hi_start = np.concatenate(([0.0], np.cumsum(hi * l)[:-1]))
    c = np.zeros((3, n))
    for p in range(pieces):
        u0, u1 = l * p / pieces, l * (p + 1) / pieces
        with np.errstate(invalid="ignore"):
            a_lo = np.minimum(lo_start + lo * u0, lo_start + lo * u1)
            a_hi = np.maximum(hi_start + hi * u0, hi_start + hi * u1)
        m = least_sine(theta0 + np.where(np.isnan(a_lo), -np.inf, a_lo),
                       theta0 + np.where(np.isnan(a_hi), np.inf, a_hi))
        c += m * np.array(_weights(L - start, u0, u1))
    c0, c1, c2 = -q * c
    # arc i contributes c0_i e e^T + c1_i (e e_i^T + e_i e^T) + c2_i e_i e_i^T, e = (l_0..l_{i-1}, 0..):
    # entry (j, m), j < m, is l_j (l_m after_m + c1_m), after_m the sum of c0_i over i > m
    after = np.concatenate((np.cumsum(c0[::-1])[::-1][1:], [0.0]))
    M = np.triu(np.outer(l, l * after + c1), k=1)
    M += M.T
    M[np.diag_indices(n)] = l * l * after + c2
    return M


def instability_certificate(lengths, theta0, curvature_bounds, EI, q, fraction=0.0):
    """Whether no shape inside ``curvature_bounds`` is stable with the margin fraction ``f``.

    Parameters
    ----------
    lengths : ndarray, shape (N,)
        Arc lengths (m).
    theta0 : float
        Clamp angle (rad).
    curvature_bounds : (ndarray, ndarray), each shape (N,)
        Per-arc curvature bounds (1/m), infinite entries allowed.
    EI, q : float
        Bending stiffness (N m^2) and weight per length (N/m).
    fraction : float
        ``f`` in ``[0, 1)``: stable with margin means ``(1 - f) EI diag(l) + H_g`` positive
        definite (``f = m / (1 + m)`` for the margin ``m``).

    Returns
    -------
    float or None
        None when ``(1 - f) EI diag(l) + M`` (:func:`bound_matrix`) is positive definite
        in the metric ``diag(l)`` up to the tolerance (no proof: an admissible shape may be
        stable); else its least eigenvalue in that metric (N m^2, below
        ``-CERTIFICATE_RTOL ((1 - f) EI + q L^3) - 1e-9 f EI``): its eigenvector is a
        direction in which every admissible shape is unstable.
    """
    l = np.asarray(lengths, float)
    root = np.sqrt(l)
    scaled = bound_matrix(l, theta0, curvature_bounds, q) / np.outer(root, root)
    # (acceptance.verify accepts a margin 1e-9 of f EI short of it)
    tol = CERTIFICATE_RTOL * ((1.0 - fraction) * EI + q * float(np.sum(l)) ** 3) \
        + 1e-9 * fraction * EI
    diagonal = np.diag_indices(l.size)
    scaled[diagonal] += (1.0 - fraction) * EI
    shifted = scaled.copy()
    shifted[diagonal] += tol
    try:
        np.linalg.cholesky(shifted)          # (the common case, a third of eigh's work)
        return None
    except np.linalg.LinAlgError:
        pass
    least = float(np.linalg.eigvalsh(scaled)[0])
    return least if least < -tol else None


def _with_allowance(bounds, length):
    """The curvature bounds widened by the allowance of :func:`rodopt.statics.acceptance.verify`
    (``CURVATURE_RTOL max(1/L, |lo_j|, |hi_j|)``): the certificate covers every shape that
    verification could accept."""
    lo, hi = (np.asarray(b, float) for b in bounds)
    allow = allowance_by_entry((lo, hi), CURVATURE_RTOL, length)
    return lo - allow, hi + allow


def check_stable_reachable(problem):
    """InfeasibleError when :func:`instability_certificate` proves that no shape inside the
    curvature bounds is a stable equilibrium (with ``stability="enforce"``: stable with its
    margin): a certificate, not a search. Only with curvature bounds, a stable answer
    asked for (``"check"`` or ``"enforce"``) and a given EI."""
    if (not problem.curvature_bounded or problem.stability not in ("check", "enforce")
            or problem.stiffness != "given"):
        return
    spline, EI, q = problem.spline, problem.material.EI, problem.q
    m = problem.margin if problem.stability == "enforce" else 0.0
    fraction = m / (1.0 + m)
    value = instability_certificate(spline.lengths, spline.theta0,
                                    _with_allowance(problem.curvature, spline.length), EI, q,
                                    fraction)
    if value is None:
        return
    what = "stable equilibrium" if m == 0.0 else f"equilibrium stable with margin {m:g}"
    raise InfeasibleError(
        f"curvature_bounds: no {what} exists inside them at EI = {EI:.6g} N m^2, "
        f"whatever the rest curvatures: every shape they allow loses stability in one "
        f"direction (least eigenvalue of an upper bound on the Hessian {value:.3g} N m^2; "
        f"the bounds keep a rising rod from bending over, a heavy column above its buckling "
        f"load); EI must exceed {EI - value / (1.0 - fraction):.6g} N m^2 at least, or the "
        f"curvature bounds let the rod hang")
