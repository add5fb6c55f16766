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

__all__ = ["gravity_gradient_terms", "gradient", "hessian", "rest_curvatures"]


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
