r"""Reference answers the benchmarks and stress tests measure errors against.

Each function is independent of the code it checks (different formulation,
different discretisation, or exact):

* :func:`horizontal_rod_rest_curvatures`: a straight horizontal rod is an
  equilibrium iff ``k0 - k`` is the bending moment ``q (L - s)^2 / 2`` over EI;
  the super-circle sees its segment average ``q (a^2 + a b + b^2) / (6 EI)``
  (``a = L - s_j``, ``b = a - l_j``) *exactly*, for every N and every lengths.
* :func:`heavy_cantilever`: the continuum heavy elastica as a boundary-value
  problem (scipy ``solve_bvp``), which the discrete rod approaches at O(N^-2).
* :func:`continuum_critical_stiffness`: the largest ``lambda`` of the
  Sturm-Liouville problem ``-lambda eta'' = q (L - s) sin(theta) eta``,
  ``eta(0) = 0 = eta'(L)``, by shooting and Brent's method.
* :func:`dense_min_eigenvalue`, :func:`lanczos_min_eigenvalue`: the smallest
  generalised eigenvalue of the curvature Hessian in the elastic metric,
  ``H_g x = mu diag(l) x``, by dense ``scipy.linalg.eigh`` (O(N^3)) and by
  ARPACK on the matrix-free operator ``diag(l)^{-1/2} H_g diag(l)^{-1/2}``
  (O(N) per product); both are well conditioned, unlike the node-angle pencil.
* :func:`ellipse_gates`, :func:`ellipse_distance`: exact points, tangents and
  point-to-curve distances of an ellipse, for the fitting benchmarks.
* :func:`richardson`: extrapolation of a sequence converging at a known order.
* :func:`bisection_min_eigenvalue`: ``mu_min`` of the node-angle pencil by
  bisection on CasADi's sparse ``ldl`` inertia (about 50 factorisations).

scipy is imported inside the functions that need it (extra ``rodopt[bench]``).
"""

from functools import lru_cache

import numpy as np

from .._quiet import LineFilter
from ..energy import gravity_hessian, hessian_angles
from ..errors import InputError, SolverError
from ..tridiagonal import ldl_pivots

__all__ = [
    "horizontal_rod_rest_curvatures",
    "heavy_cantilever",
    "continuum_critical_stiffness",
    "dense_min_eigenvalue",
    "lanczos_min_eigenvalue",
    "ellipse_gates",
    "ellipse_distance",
    "richardson",
    "bisection_min_eigenvalue",
]


def _scipy(what):
    try:
        import scipy  # noqa: F401
    except ImportError:  # pragma: no cover - depends on the environment
        raise InputError(f"{what}: needs scipy (pip install 'rodopt[bench]')") from None


def horizontal_rod_rest_curvatures(lengths, EI, q):
    """Exact rest curvatures making a straight horizontal rod (theta0 = 0, k = 0) an equilibrium.

    Parameters
    ----------
    lengths : ndarray, shape (N,)
    EI, q : float

    Returns
    -------
    ndarray, shape (N,)
        ``q (a^2 + a b + b^2) / (6 EI)`` with ``a = L - s_j``, ``b = a - l_j``.
    """
    lengths = np.asarray(lengths, dtype=float)
    a = np.cumsum(lengths[::-1])[::-1]
    b = a - lengths
    return q * (a * a + a * b + b * b) / (6.0 * EI)


def heavy_cantilever(theta0, rest_curvature, EI, q, L=1.0, tol=1e-11, initial=None):
    """Continuum equilibrium of a heavy rod clamped at s = 0 (y up, gravity -y).

    Solves ``theta' = m / EI + k0(s)``, ``m' = q (L - s) cos theta``,
    ``x' = cos theta``, ``y' = sin theta`` with ``theta(0) = theta0``,
    ``m(L) = 0``, ``x(0) = y(0) = 0``.

    Parameters
    ----------
    theta0 : float
    rest_curvature : callable
        ``k0(s)`` vectorised (1/length).
    EI, q, L : float
    tol : float
        ``solve_bvp`` tolerance.
    initial : callable, optional
        A previous result of this function (for continuation in EI: floppy
        rods, EI below ~1e-2 q L^3, need it).

    Returns
    -------
    callable
        ``positions(s) -> ndarray (M, 2)``, with the scipy solution as its
        ``solution`` attribute; raises SolverError if the BVP failed.
    """
    _scipy("heavy_cantilever")
    from scipy.integrate import solve_bvp

    def rhs(s, y):
        theta, m = y[0], y[1]
        return np.vstack((m / EI + rest_curvature(s), q * (L - s) * np.cos(theta),
                          np.cos(theta), np.sin(theta)))

    def bc(ya, yb):
        return np.array([ya[0] - theta0, yb[1], ya[2], ya[3]])

    if initial is None:
        s = np.linspace(0.0, L, 64)
        guess = np.zeros((4, s.size))
        guess[0] = theta0 + np.cumsum(rest_curvature(s)) * (L / s.size)
        guess[2], guess[3] = s * np.cos(theta0), s * np.sin(theta0)
    else:
        s = initial.solution.x
        guess = initial.solution.y
    sol = solve_bvp(rhs, bc, s, guess, tol=tol, max_nodes=200000)
    if not sol.success:
        raise SolverError(f"heavy_cantilever: solve_bvp failed ({sol.message})")

    def positions(t):
        return sol.sol(np.asarray(t, dtype=float))[2:4].T

    positions.solution = sol
    return positions


def continuum_critical_stiffness(theta, q=1.0, L=1.0):
    """Critical stiffness of the continuum rod of tangent angle ``theta(s)``.

    The largest ``lambda`` with ``-lambda eta'' = q (L - s) sin(theta) eta``,
    ``eta(0) = 0``, ``eta'(L) = 0``: shooting from ``eta'(0) = 1``; for
    ``lambda`` above it ``eta'(L) > 0`` (Sturm comparison), so the first sign
    change met while lowering ``lambda`` brackets it. 0 when no positive one exists.

    Parameters
    ----------
    theta : callable
        Tangent angle ``theta(s)`` (radians), vectorised.
    q, L : float

    Returns
    -------
    float
    """
    _scipy("continuum_critical_stiffness")
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    def weight(s):
        return q * (L - s) * np.sin(theta(s))

    def end_slope(lam):
        r = solve_ivp(lambda s, y: [y[1], -weight(s) * y[0] / lam], (0.0, L), [0.0, 1.0],
                      rtol=1e-12, atol=1e-14)
        return r.y[1, -1]

    hi = q * L**3
    while end_slope(hi) <= 0:
        hi *= 2.0
    lo = hi
    while end_slope(lo) > 0:
        hi, lo = lo, lo / 1.1
        if lo < 1e-12 * q * L**3:
            return 0.0
    return float(brentq(end_slope, lo, hi, xtol=1e-15, rtol=1e-14))


def dense_min_eigenvalue(spline, q):
    """``mu_min`` of ``H_g x = mu diag(l) x`` by dense ``scipy.linalg.eigh`` (O(N^3)).

    The curvature-coordinate form: ``diag(l)^{-1/2} H_g diag(l)^{-1/2}`` is a
    bounded operator (no ``N^2`` conditioning), so this is the accurate dense
    reference for :func:`rodopt.statics.eigen.min_generalized_eigenvalue`.
    """
    _scipy("dense_min_eigenvalue")
    import scipy.linalg

    root = np.sqrt(spline.lengths)
    scaled = gravity_hessian(spline, q) / np.outer(root, root)
    return float(scipy.linalg.eigh(scaled, eigvals_only=True, subset_by_index=[0, 0])[0])


def lanczos_min_eigenvalue(spline, q, tol=1e-15):
    """``mu_min`` as :func:`dense_min_eigenvalue`, matrix-free by ARPACK (O(N) per product).

    ``H_g v = M^T G M v`` with ``M = T diag(l)`` (``T`` lower-triangular ones)
    and ``G`` the tridiagonal node-angle gravity Hessian: a cumulative sum, a
    tridiagonal product and a suffix sum.
    """
    _scipy("lanczos_min_eigenvalue")
    from scipy.sparse.linalg import LinearOperator, eigsh

    l = spline.lengths
    root = np.sqrt(l)
    g_diag, g_off = hessian_angles(l, spline.angles(), 0.0, q)

    def matvec(v):
        theta = np.cumsum(l * np.ravel(v) / root)
        w = g_diag * theta
        w[:-1] += g_off * theta[1:]
        w[1:] += g_off * theta[:-1]
        return l * np.cumsum(w[::-1])[::-1] / root

    if l.size <= 3:
        return dense_min_eigenvalue(spline, q)
    op = LinearOperator((l.size, l.size), matvec=matvec, dtype=float)
    value = eigsh(op, k=1, which="SA", tol=tol, ncv=min(l.size, 40),
                  v0=np.sin(np.linspace(0.0, 0.5 * np.pi, l.size)) + 0.1)[0][0]
    return float(value)


def ellipse_gates(n, a=1.0, b=0.5, t0=-0.25 * np.pi, t1=0.75 * np.pi):
    """N+1 points of the ellipse ``(a cos t, b sin t)`` evenly spaced in ``t``, with tangents.

    Returns
    -------
    points : ndarray, shape (N+1, 2)
    tangents : ndarray, shape (N+1, 2)
        Unit tangents in the direction of increasing ``t``.
    """
    t = np.linspace(t0, t1, n + 1)
    points = np.column_stack((a * np.cos(t), b * np.sin(t)))
    d = np.column_stack((-a * np.sin(t), b * np.cos(t)))
    return points, d / np.hypot(d[:, 0], d[:, 1])[:, None]


def ellipse_distance(points, a=1.0, b=0.5, t0=-0.25 * np.pi, t1=0.75 * np.pi, iterations=30):
    """Distance from points near the ellipse arc ``(a cos t, b sin t)``, ``t in [t0, t1]``.

    Newton's method on ``d/dt |e(t) - p|^2 = 0`` from ``t = atan2(y/b, x/a)``,
    clipped to the arc; accurate to rounding for points within a fraction of
    ``b`` of the arc (the fitted curves measured here).

    Returns
    -------
    ndarray, shape (M,)
    """
    p = np.asarray(points, dtype=float)
    t = np.arctan2(p[:, 1] / b, p[:, 0] / a)
    t = np.where(t < t0 - np.pi / 2, t + 2 * np.pi, t)
    t = np.clip(t, t0, t1)
    for _ in range(iterations):
        c, s = np.cos(t), np.sin(t)
        rx, ry = a * c - p[:, 0], b * s - p[:, 1]
        f = -a * s * rx + b * c * ry                     # (1/2) d/dt |e - p|^2
        df = a * a * s * s + b * b * c * c - a * c * rx - b * s * ry
        step = np.where(df > 0, f / np.where(df > 0, df, 1.0), 0.0)
        t = np.clip(t - step, t0, t1)
    return np.hypot(a * np.cos(t) - p[:, 0], b * np.sin(t) - p[:, 1])


def richardson(ns, values, order=2):
    """Extrapolate ``values(N) = v + c N^-order`` from the two finest resolutions.

    Parameters
    ----------
    ns : sequence of int
    values : sequence of float
    order : float

    Returns
    -------
    float
    """
    (n1, v1), (n2, v2) = sorted(zip(ns, values))[-2:]
    r = (n2 / n1) ** order
    return float((r * v2 - v1) / (r - 1.0))


# ---------------------------------------------------------------------------
# the bisection reference of mu_min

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


def bisection_min_eigenvalue(g_diag, g_off, k_diag, k_off, rtol=1e-14):
    """Smallest ``mu`` with ``G - mu K`` singular (``K`` positive definite).

    The reference for :func:`rodopt.statics.eigen.min_generalized_eigenvalue`:
    bisection on "``G - mu K`` is positive definite" (CasADi's sparse ``ldl``), bracketed above by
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
