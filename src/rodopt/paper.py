r"""The technical supplement's formulas, implemented literally.

These exist to validate the symbolic derivatives of :mod:`rodopt.energy`
against an independent derivation, and to show how the printed closed forms
behave in float64. They divide by ``k``, ``k^2``, ``k^3`` and ``k^4``: valid
only away from ``k = 0`` (they return NaN at ``k = 0`` and lose all accuracy as
``k l -> 0``; see ``docs/numerics.md`` for the measured drift). Use
:mod:`rodopt.energy` for anything else.

Notation: arc ``i`` starts at arc length ``s_i`` with angle ``theta_i``;
``a_i = L - s_i``; ``c0 = cos theta_i``, ``c1 = cos(theta_i + k_i l_i)`` and
likewise ``s0``, ``s1``; ``q = rho S g``.

Corrections to the printed text (supplement section 2), each re-derived:

* The gravity energy is written ``int_{s_i}^{s_{i+1}} (L - s) sin(theta_i +
  kappa_i s) ds``; the argument must be ``theta_i + kappa_i (s - s_i)``. The
  closed form that follows is correct for the corrected integral.
* Several denominators drop the subscript (``kappa^2``, ``kappa^3``,
  ``kappa^4`` stand for ``kappa_i^2`` ...), and ``rho_g S`` means ``rho g S``.
* ``dE_p/dk_j = dE_el,j/dk_j + sum_{i=1}^{N} dE_g,i/dk_j``: the sum runs over
  ``i = j .. N-1`` (zero-based; terms with ``i < j`` vanish), and likewise the
  rest-curvature formula's ``sum_{i=j}^{N}`` ends at ``N-1``.
* Hessian, case ``m > j``: the printed ``sum_{i=j}^{n-1}`` must start at
  ``i = m``; in general the sum starts at ``max(j, m)``. ``EII_j`` is ``EI l_j``.
* The fitting section (supplement section 1): row ``l`` of the normal
  equations has right-hand side ``2 d_l . sum_{i=l+1}^{N} p_i`` (printed:
  ``sum_{k=0}^{N}``), and ``A_{l,k} = 2 (N - max(l, k)) d_l . d_k`` (the printed
  sums ``sum_{k=l+1}^{N}`` and ``sum_{k=1}^{N-1}`` end and start one off).
"""

import numpy as np

from .energy import _check
from .errors import InputError, SolverError

__all__ = ["gravity_gradient_terms", "gradient", "hessian", "rest_curvatures",
           "fit_normal_equations"]


def _arc_data(spline):
    k, l = spline.curvatures, spline.lengths
    theta = spline.angles()[:-1]
    a = spline.length - spline.arclengths()[:-1]
    t1 = theta + k * l
    return k, l, a, np.cos(theta), np.sin(theta), np.cos(t1), np.sin(t1)


def gravity_gradient_terms(spline, q):
    """``dE_g,i/dk_j`` of the supplement: the matrix ``D[i, j]`` (zero for i < j)."""
    k, l, a, c0, s0, c1, s1 = _arc_data(spline)
    with np.errstate(divide="ignore", invalid="ignore"):
        # i == j
        diag = q * ((a - l) * l * s1 / k
                    - (a * c0 - (a - 2 * l) * c1) / k**2
                    + 2 * (s1 - s0) / k**3)
        # i > j: l_j times this row factor of arc i
        row = q * (((a - l) * s1 - a * s0) / k - (c1 - c0) / k**2)
    n = spline.n_segments
    out = np.tril(row[:, None] * l[None, :], -1)
    out[np.diag_indices(n)] = diag
    return out


def gradient(spline, rest_curvatures, material):
    """dE_p/dk by the supplement's formulas (same signature as energy.gradient)."""
    (k0,) = _check(spline, rest_curvatures, material)
    d = gravity_gradient_terms(spline, material.q)
    elastic = material.EI * (spline.curvatures - k0) * spline.lengths
    return elastic + d.sum(axis=0)


def rest_curvatures(spline, material):
    """The supplement's ``k0_j = k_j + (1/(EI l_j)) sum_{i>=j} dE_g,i/dk_j``."""
    _check(spline, None, material)
    d = gravity_gradient_terms(spline, material.q)
    return spline.curvatures + d.sum(axis=0) / (material.EI * spline.lengths)


def hessian(spline, material):
    """d2E_p/dk2 by the supplement's formulas (same signature as energy.hessian)."""
    _check(spline, None, material)
    q = material.q
    k, l, a, c0, s0, c1, s1 = _arc_data(spline)
    n = spline.n_segments
    with np.errstate(divide="ignore", invalid="ignore"):
        # i = j = m
        same = q * ((a - l) * l**2 * c1 / k
                    - (l * (a - l) * s1 - l**2 * s1 + l * (a - l) * s1) / k**2
                    + 2 * (l * c1 - (a - l) * c1 + a * c0 + l * c1) / k**3
                    + 6 * (s0 - s1) / k**4)
        # i = j > m (and i = m > j): l_m (resp. l_j) times this factor of arc i
        mixed = q * ((a - l) * l * c1 / k
                     + (a * s0 - (a - 2 * l) * s1) / k**2
                     + 2 * (c1 - c0) / k**3)
        # i > j, i > m: l_j l_m times this factor of arc i
        beyond = q * (((a - l) * c1 - a * c0) / k + (s1 - s0) / k**2)
    # sum_{i > max(j, m)} beyond_i, then the i = max(j, m) term
    after = np.zeros(n)
    after[:-1] = np.cumsum(beyond[::-1])[::-1][1:]
    rows = np.arange(n)
    late, early = np.maximum.outer(rows, rows), np.minimum.outer(rows, rows)
    out = after[late] * np.outer(l, l) + mixed[late] * l[early]
    out[np.diag_indices(n)] = same + l**2 * after + material.EI * l
    return out


# ---------------------------------------------------------------------------
# supplement section 1: floating tangents interpolation


def fit_normal_equations(gates, tangents):
    r"""The supplement's normal equations of the floating-tangents fit, solved densely.

    Minimises ``f(p'_0, alpha) = sum_{i=0}^{N} |p'_0 + sum_{k<i} alpha_k d_k - p_i|^2``
    with ``d_k = tbar_{k+1} - tbar_k``, where ``tbar = (t_y, -t_x)`` is the unit
    tangent turned clockwise by a right angle. With this choice the arc from
    gate ``k`` to gate ``k+1`` has its centre at ``p_k - alpha_k tbar_k`` and
    ``alpha_k = 1/kappa_k`` is its signed radius, so its length is
    ``alpha_k Delta_k`` for the turning ``Delta_k`` between the two tangents.

    The matrix is the printed one with the corrections listed in the module
    docstring: row ``l`` has ``A_{l,0:2} = 2 (N - l) d_l``,
    ``A_{l,k} = 2 (N - max(l, k)) d_l . d_k`` and right-hand side
    ``2 d_l . sum_{i=l+1}^{N} p_i``; the first two rows are printed correctly.
    It is dense, (N+2) x (N+2), and solved in O(N^3): the reference, not the
    fast path (:func:`rodopt.fit_arcs` with ``method="closed-form"``).

    Parameters
    ----------
    gates : array_like, shape (N+1, 2)
        The points ``p_i``.
    tangents : array_like, shape (N+1, 2)
        Unit tangents ``t_i`` at the gates (normalised here).

    Returns
    -------
    origin : ndarray, shape (2,)
        The fitted start point ``p'_0``.
    alpha : ndarray, shape (N,)
        Signed radii ``alpha_k``.

    Raises
    ------
    InputError
        Shapes disagree, or two consecutive tangents are parallel (``d_k = 0``:
        the parametrisation is singular for a straight arc).
    SolverError
        The matrix is numerically singular.
    """
    p = np.asarray(gates, dtype=float)
    t = np.asarray(tangents, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2:
        raise InputError(f"gates: expected shape (N+1, 2) with N >= 1, got {p.shape}")
    if t.shape != p.shape:
        raise InputError(f"tangents: expected shape {p.shape} to match gates, got {t.shape}")
    norm = np.hypot(t[:, 0], t[:, 1])
    if not (norm > 0).all():
        raise InputError(f"tangents: expected non-zero vectors, got {t[np.argmin(norm)].tolist()} "
                         f"at index {int(np.argmin(norm))}")
    t = t / norm[:, None]
    tbar = np.column_stack((t[:, 1], -t[:, 0]))
    d = np.diff(tbar, axis=0)
    n = d.shape[0]
    dn = np.hypot(d[:, 0], d[:, 1])
    if (dn <= 1e-15).any():
        k = int(np.argmin(dn))
        raise InputError(f"tangents: the supplement's parametrisation is singular for a straight "
                         f"arc, got parallel tangents at gates {k} and {k + 1}; use the "
                         f"closed form (rodopt.fit_arcs, method='closed-form')")
    rows = np.arange(n)
    weight = n - rows                                   # N - k
    a = np.zeros((n + 2, n + 2))
    a[0, 0] = a[1, 1] = 2.0 * (n + 1)
    a[0, 2:] = 2.0 * weight * d[:, 0]
    a[1, 2:] = 2.0 * weight * d[:, 1]
    a[2:, 0] = 2.0 * weight * d[:, 0]
    a[2:, 1] = 2.0 * weight * d[:, 1]
    a[2:, 2:] = 2.0 * (n - np.maximum.outer(rows, rows)) * (d @ d.T)
    tail = np.cumsum(p[::-1], axis=0)[::-1]             # tail[j] = sum_{i >= j} p_i
    b = np.empty(n + 2)
    b[0:2] = 2.0 * tail[0]
    b[2:] = 2.0 * np.einsum("ij,ij->i", d, tail[1:])
    try:
        z = np.linalg.solve(a, b)
    except np.linalg.LinAlgError as exc:
        raise SolverError(f"paper: the normal equations are singular ({exc})",
                          {"solver": "numpy.linalg.solve", "N": n}) from None
    return z[:2], z[2:]
