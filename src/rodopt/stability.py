r"""Stability of an equilibrium and the critical bending stiffness.

In node-angle coordinates the Hessian of the potential energy is the
tridiagonal pencil ``H = EI K + G``: ``K`` the elastic stiffness per unit
``EI`` (``K = D^T diag(1/l) D``, positive definite since the rod is clamped)
and ``G`` the gravity Hessian. The curvature Hessian is congruent to it, so
both have the same inertia and the same generalised eigenvalues against the
elastic metric:

* ``stable``: ``H`` positive definite, tested by the pivots of ``LDL^T``;
* ``min_eigenvalue``: the smallest ``lambda`` with ``H_k x = lambda diag(l) x``
  (curvature coordinates, measured in the elastic metric). It has the units
  of ``EI`` (N m^2) and equals ``EI + mu_min``, ``mu_min`` the smallest
  generalised eigenvalue of ``(G, K)``: the rod is stable iff it is positive,
  and lowering ``EI`` by exactly ``min_eigenvalue`` makes it critical;
* ``critical_stiffness``: ``EI_c = max(0, -mu_min)``, the least stiffness for
  which the shape is a stable equilibrium (0 when gravity alone stabilises it,
  as for a rod hanging straight down).

``mu_min`` is found by LAPACK on the dense curvature form for up to
``rodopt.fast_stability.DENSE_MAX_N`` arcs, else by inverse iteration whose
shifts are certified by Sylvester's inertia of ``G - mu K``
(:mod:`rodopt.fast_stability`: vectorised odd-even reduction, a handful of
O(N) factorisations). The bisection of
:func:`min_generalized_eigenvalue` (CasADi's sparse ``ldl``, about 50 inertia
tests) is kept as an independent reference.
"""

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import _validate as V
from .energy import hessian_angles
from .errors import InputError
from .geometry import ArcSpline
from ._quiet import LineFilter

__all__ = [
    "StabilityReport",
    "stability",
    "critical_stiffness",
    "elastic_stiffness",
    "gravity_stiffness",
    "ldl_pivots",
    "min_generalized_eigenvalue",
]


@dataclass(frozen=True)
class StabilityReport:
    """Stability of a shape as an equilibrium.

    Attributes
    ----------
    stable : bool
        Hessian positive definite (strict local minimum of E_p).
    min_eigenvalue : float
        Smallest eigenvalue of the curvature Hessian in the elastic metric
        (N m^2); ``EI - critical_stiffness`` whenever the latter is positive.
    critical_stiffness : float
        Least EI making the shape stable (N m^2), 0 if gravity stabilises it.
    min_pivot : float
        Smallest ``LDL^T`` pivot of the node-angle Hessian (N m).
    """

    stable: bool
    min_eigenvalue: float
    critical_stiffness: float
    min_pivot: float

    def to_dict(self):
        return {"stable": self.stable, "min_eigenvalue": self.min_eigenvalue,
                "critical_stiffness": self.critical_stiffness, "min_pivot": self.min_pivot}


def elastic_stiffness(lengths):
    """Tridiagonal ``K`` (per unit EI) in node angles theta_1..theta_N.

    Returns
    -------
    diag : ndarray, shape (N,)
    off : ndarray, shape (N-1,)
    """
    inv = 1.0 / np.asarray(lengths, dtype=float)
    diag = inv.copy()
    diag[:-1] += inv[1:]
    return diag, -inv[1:]


def gravity_stiffness(spline, q):
    """Tridiagonal gravity Hessian ``G`` in node angles (diag, off)."""
    return hessian_angles(spline.lengths, spline.angles(), 0.0, q)


def ldl_pivots(diag, off):
    """Pivots ``d`` of ``H = L D L^T`` for a symmetric tridiagonal ``H``.

    Returns
    -------
    ndarray, shape (N,)
        All pivots; ``H`` is positive definite iff all are positive. A zero
        pivot is followed by ``-inf`` (the factorisation breaks down there).
    """
    diag = np.asarray(diag, dtype=float).tolist()
    off2 = (np.asarray(off, dtype=float) ** 2).tolist()
    out = [0.0] * len(diag)
    d = diag[0]
    out[0] = d
    for j in range(1, len(diag)):
        d = diag[j] - off2[j - 1] / d if d != 0.0 else -np.inf
        out[j] = d
    return np.array(out)


@lru_cache(maxsize=16)
def _inertia_solver(n):
    import casadi

    sparsity = casadi.Sparsity.banded(n, 1)
    return sparsity, casadi.Linsol(f"tridiag_{n}", "ldl", sparsity)


def _tridiagonal_nonzeros(diag, off):
    """Nonzeros of a symmetric tridiagonal matrix in CasADi's column-major order."""
    n = diag.size
    nz = np.empty(3 * n - 2)
    # column j holds rows j-1, j, j+1 (first and last column: two entries)
    nz[0] = diag[0]
    if n > 1:
        nz[1] = off[0]
        body = np.column_stack((off[:-1], diag[1:-1], off[1:])).ravel() if n > 2 else np.empty(0)
        nz[2:2 + body.size] = body
        nz[-2:] = (off[-1], diag[-1])
    return nz


#: CasADi's ``ldl`` warns when a trial matrix of the bisection, which factorises
#: ``G - mu K`` arbitrarily close to ``mu_min``, is exactly singular; harmless
#: (only the inertia is used).
_LDL_NOISE = ("LDL factorization has zeros in D", "linsol_ldl.cpp")


class _Pencil:
    """``G - mu K`` for tridiagonal G, K, with a positive-definiteness test.

    The matrices are converted to CasADi once; each test forms ``G - mu K``
    in C++ and counts negative pivots of its sparse LDL^T (O(N)).
    """

    def __init__(self, g_diag, g_off, k_diag, k_off):
        import casadi

        self.n = g_diag.size
        self._dense = None
        if self.n <= 2:
            self._dense = (g_diag, g_off, k_diag, k_off)
            return
        sparsity, self._solver = _inertia_solver(self.n)
        self._g = casadi.DM(sparsity, _tridiagonal_nonzeros(g_diag, g_off))
        self._k = casadi.DM(sparsity, _tridiagonal_nonzeros(k_diag, k_off))
        self._solver.sfact(self._g)

    def positive_definite(self, mu):
        if self._dense is not None:
            g_diag, g_off, k_diag, k_off = self._dense
            return bool(np.all(ldl_pivots(g_diag - mu * k_diag, g_off - mu * k_off) > 0))
        matrix = self._g - mu * self._k
        self._solver.nfact(matrix)
        return int(self._solver.neig(matrix)) == 0


def min_generalized_eigenvalue(g_diag, g_off, k_diag, k_off, rtol=1e-14):
    """Smallest ``mu`` with ``G - mu K`` singular (``K`` positive definite).

    Bisection on "``G - mu K`` is positive definite", bracketed above by
    Rayleigh quotients (which bound ``mu_min`` from above) and below by
    stepping down until the test passes. It stops at a relative width
    ``rtol``: 1e-14 is well inside the accuracy of the matrices themselves and
    keeps the trial matrices away from exact singularity (where CasADi's
    ``ldl`` would warn about zero pivots).

    Returns
    -------
    float
    """
    g_diag, g_off = np.asarray(g_diag, float), np.asarray(g_off, float)
    k_diag, k_off = np.asarray(k_diag, float), np.asarray(k_off, float)
    if not (np.all(np.isfinite(g_diag)) and np.all(np.isfinite(g_off))):
        raise InputError("stability: the gravity Hessian has non-finite entries")
    if not (g_diag.any() or g_off.any()):
        return 0.0  # G = 0 (a horizontal straight rod): exactly 0, not a bisection's -5e-324
    with LineFilter("stderr", _LDL_NOISE):
        return _bisect(_Pencil(g_diag, g_off, k_diag, k_off), g_diag, g_off, k_diag, k_off, rtol)


def _bisect(pencil, g_diag, g_off, k_diag, k_off, rtol):
    ones_g = g_diag.sum() + 2.0 * g_off.sum()
    ones_k = k_diag.sum() + 2.0 * k_off.sum()
    hi = min(float(np.min(g_diag / k_diag)), ones_g / ones_k)
    step = max(float(np.max(np.abs(g_diag) / k_diag)), abs(hi), np.finfo(float).tiny)
    lo = hi - step
    while not pencil.positive_definite(lo):
        hi, step = lo, 2.0 * step
        lo = hi - step
    # absolute floor: mu_min within ~1e-15 of the scale of G/K counts as found
    atol = 1e-15 * max(float(np.max(np.abs(g_diag) / k_diag)), np.finfo(float).tiny)
    while hi - lo > rtol * max(abs(lo), abs(hi)) + atol:
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if pencil.positive_definite(mid):
            lo = mid
        else:
            hi = mid
    return float(0.5 * (lo + hi))


def _spline_and_q(spline, rhoS, g):
    if not isinstance(spline, ArcSpline):
        raise InputError(f"spline: expected an ArcSpline, got {type(spline).__name__}")
    rhoS = V.real_scalar("rhoS", rhoS, nonnegative=True)
    g = V.real_scalar("g", g, nonnegative=True)
    return rhoS * g


def _mu_min(spline, q):
    # dense LAPACK for small N, else inverse iteration with pivot-certified shifts
    # (rodopt.fast_stability): exact to the rounding floor and ~10x faster than
    # the bisection of min_generalized_eigenvalue, which stays as the reference.
    from .fast_stability import smallest_eigenvalue

    g_diag, g_off = gravity_stiffness(spline, q)
    return smallest_eigenvalue(g_diag, g_off, spline.lengths)


def critical_stiffness(spline, rhoS, g=9.81):
    """Smallest EI for which ``spline`` is a stable equilibrium (N m^2).

    The rest curvatures are whatever makes the shape an equilibrium (inverse
    statics); the Hessian does not depend on them, so stability depends on
    EI alone and is monotone in it.

    Parameters
    ----------
    spline : ArcSpline
    rhoS : float
        Mass per unit length (kg/m).
    g : float, optional
        Gravity (m/s^2).

    Returns
    -------
    float
        ``max(0, -mu_min)``; 0 when gravity alone keeps the shape stable.
    """
    q = _spline_and_q(spline, rhoS, g)
    if q == 0.0:
        return 0.0
    V.scales(spline.lengths, None, q)
    return float(max(0.0, -_mu_min(spline, q)))


def stability(spline, material):
    """Stability report of ``spline`` as an equilibrium of ``material``.

    Parameters
    ----------
    spline : ArcSpline
    material : Material
        ``material.EI`` must be set.

    Returns
    -------
    StabilityReport
    """
    if not hasattr(material, "EI") or not hasattr(material, "rhoS"):
        raise InputError(f"material: expected a rodopt.Material, got {type(material).__name__}")
    q = _spline_and_q(spline, material.rhoS, material.g)
    if material.EI is None:
        raise InputError("material.EI: expected a positive bending stiffness, got None")
    V.scales(spline.lengths, material.EI, q)
    # one gravity Hessian serves both the pivots of EI K + G and mu_min
    from .fast_stability import _report

    g_diag, g_off = gravity_stiffness(spline, q)
    return _report(spline.lengths, g_diag, g_off, material.EI, q)
