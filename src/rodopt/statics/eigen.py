r"""The smallest generalised eigenvalue ``mu_min`` of the pencil ``(G, K)``.

``G`` is the gravity Hessian and ``K`` the elastic stiffness in node angles
(both tridiagonal, :mod:`rodopt.energy`); ``mu_min`` decides stability and the
critical stiffness (:mod:`rodopt.statics.stability`). Two ideas make the
large-N path about ten times faster than a bisection:

1. **Inertia by odd-even reduction.** Eliminating the odd-numbered unknowns of
   a symmetric tridiagonal matrix leaves a tridiagonal Schur complement on the
   even ones (half the size); repeating gives a block ``LDL^T`` factorisation
   of a symmetric permutation of the matrix in ``log2 N`` vectorised steps.
   By Haynsworth's inertia additivity (Sylvester's law for the congruence) the
   number of negative pivots is the number of negative eigenvalues, exactly
   as for the natural-order pivots; the stored multipliers solve systems in
   O(N). No Python loop runs over the N unknowns, and no CasADi matrix is
   built (converting 3N numbers to a ``casadi.DM`` alone costs ~20 ms at
   N = 1e5). Pivots smaller than ``pivmin`` are replaced by ``-pivmin``, as in
   LAPACK's ``dstebz``.
2. **Inverse iteration with certified shifts** instead of ~50 bisection steps.
   From a shift ``sigma`` at which ``G - sigma K`` is positive definite (a
   certified lower bound of ``mu_min``), inverse iteration
   ``x <- (G - sigma K)^{-1} K x`` converges to the eigenvector of ``mu_min``
   (every eigenvalue lies above the shift, ``mu_min`` nearest), and the
   Rayleigh quotient ``rho = x^T G x / x^T K x`` is an upper bound of
   ``mu_min``. The residual ``r = G x - rho K x`` puts an eigenvalue within
   ``eta = ||r||_{K^{-1}} / ||x||_K`` of ``rho``; the next shift is
   ``rho - eta`` when the pivots say it is still below ``mu_min``. Once
   ``eta`` is at the rounding floor ``delta``, positive pivots at
   ``rho - delta`` certify ``mu_min`` in ``[rho - delta, rho]``. Near
   ``mu_min`` the error falls by the factor ``eta / (mu_2 - mu_min)`` per
   solve, so a handful of factorisations suffice; when that stalls (a
   cluster at the bottom of the spectrum, as for a rod hanging straight down)
   the method finishes by bisection with the same fast inertia counts.

Accuracy. The node-angle pencil is ill-conditioned for fine rods: ``K`` has
condition number about ``N^2`` and ``G - mu K`` is formed entry by entry, so a
relative rounding of the entries moves ``mu_min`` by up to about
``eps (|x|^T |G| |x| + |mu| |x|^T |K| |x|) / x^T K x``, which grows like
``eps N^2`` (``~1e-6`` relative at N = 1e5 in the worst case; observed
differences are ~1e-9, the errors partly cancel). No method working on these
matrices, bisection included, resolves ``mu_min`` below that floor; this one
returns the floor as ``delta`` (``full_output=True``) and stops there.
"""

import numpy as np

from ..energy import elastic_stiffness
from ..errors import InputError
from ..tridiagonal import OddEvenLDL, matvec, to_dense

__all__ = ["min_generalized_eigenvalue", "dense_min_eigenvalue", "smallest_eigenvalue",
           "DENSE_MAX_N"]

_EPS = np.finfo(float).eps
_TINY = np.finfo(float).tiny


class _Pencil:
    def __init__(self, g_diag, g_off, k_diag, k_off, lengths):
        self.g = (g_diag, g_off)
        self.k = (k_diag, k_off)
        self.lengths = lengths
        self.inv = 1.0 / lengths
        self.abs_g = (np.abs(g_diag), np.abs(g_off))
        self.abs_k_off = np.abs(k_off)
        self.scale = max(float(np.max(self.abs_g[0] / k_diag)), _TINY)
        self.factorizations = 0
        self.solves = 0

    def factor(self, mu):
        self.factorizations += 1
        return OddEvenLDL(self.g[0] - mu * self.k[0], self.g[1] - mu * self.k[1])

    def k_times(self, x):
        """``K x = D^T (diag(1/l) D x)`` through differences (no large entries cancel)."""
        z = np.diff(x, prepend=0.0) * self.inv
        out = z.copy()
        out[:-1] -= z[1:]
        return out, z

    def rayleigh(self, x):
        """Rayleigh quotient, residual bound ``eta`` and rounding floor of ``x``."""
        kx, z = self.k_times(x)
        gx = matvec(*self.g, x)
        xkx = float(np.sum(z * z * self.lengths))      # sum (x_i - x_{i-1})^2 / l_i
        xgx = x * gx
        rho = float(np.sum(xgx)) / xkx
        self.noise = 8.0 * _EPS * (float(np.sum(np.abs(xgx))) / xkx + abs(rho))
        r = gx - rho * kx
        # ||r||_{K^-1}^2 = sum_i l_i (sum_{j >= i} r_j)^2
        suffix = np.cumsum(r[::-1])[::-1]
        eta = float(np.sqrt(max(float(np.sum(self.lengths * suffix * suffix)), 0.0) / xkx))
        # rounding floor: each entry of G - rho K carries a relative error ~eps; the
        # errors are independent, so their effects on x^T A x add in quadrature
        ax = np.abs(x)
        diag_terms = (self.abs_g[0] + abs(rho) * self.k[0]) * ax * ax
        off_terms = 2.0 * (self.abs_g[1] + abs(rho) * self.abs_k_off) * ax[:-1] * ax[1:]
        spread = np.sqrt(float(np.sum(diag_terms * diag_terms)) + float(np.sum(off_terms * off_terms)))
        return rho, eta, 4.0 * _EPS * spread / xkx


def _lengths_from_k(k_diag, k_off):
    """Recover ``l`` from ``K`` (``off_m = -1/l_{m+1}``, ``diag_{N-1} = 1/l_{N-1}``)."""
    inv = np.empty(k_diag.size)
    inv[1:] = -k_off
    inv[0] = k_diag[0] - (inv[1] if k_diag.size > 1 else 0.0)
    return 1.0 / inv


def min_generalized_eigenvalue(g_diag, g_off, k_diag, k_off, rtol=1e-14, *, lengths=None,
                               max_rounds=40, full_output=False):
    """Smallest ``mu`` with ``G - mu K`` singular, for ``K = D^T diag(1/l) D``.

    For the elastic stiffness ``K`` of :func:`rodopt.energy.elastic_stiffness`
    (its structure is used to apply ``K^{-1}`` in O(N)).

    Parameters
    ----------
    g_diag, g_off, k_diag, k_off : ndarray
        Tridiagonal ``G`` and ``K``, shapes (N,) and (N-1,).
    rtol : float
        Relative width of the final bracket (never below the rounding floor).
    lengths : ndarray, shape (N,), optional
        Arc lengths (recovered from ``K`` when omitted).
    max_rounds : int
        Inverse-iteration rounds before falling back to bisection.
    full_output : bool
        Also return a dict: ``lower``, ``upper`` (certified bracket), ``delta``
        (rounding floor), ``factorizations``, ``solves``, ``rounds``, ``method``.

    Returns
    -------
    float, or (float, dict)
    """
    g_diag, g_off = np.asarray(g_diag, float), np.asarray(g_off, float)
    k_diag, k_off = np.asarray(k_diag, float), np.asarray(k_off, float)
    if not (np.all(np.isfinite(g_diag)) and np.all(np.isfinite(g_off))):
        raise InputError("stability: the gravity Hessian has non-finite entries")
    if not (g_diag.any() or g_off.any()):      # G = 0 (a horizontal straight rod): exactly 0
        info = {"method": "exact", "rounds": 0, "lower": 0.0, "upper": 0.0, "delta": 0.0,
                "factorizations": 0, "solves": 0, "certificate_failures": 0}
        return (0.0, info) if full_output else 0.0
    lengths = _lengths_from_k(k_diag, k_off) if lengths is None else np.asarray(lengths, float)
    pen = _Pencil(g_diag, g_off, k_diag, k_off, lengths)
    s = np.cumsum(lengths)
    # lower bound: x^T G x >= -sum c_m x_m^2 (Gershgorin) and x_m^2 <= s_{m+1} x^T K x
    # (Cauchy-Schwarz on x_m = sum_{i<=m} (x_i - x_{i-1})), so mu_min >= -sum c_m s_{m+1}
    spread = pen.abs_g[0].copy()
    spread[:-1] -= pen.abs_g[1]
    spread[1:] -= pen.abs_g[1]
    c = np.maximum(0.0, -(g_diag - (pen.abs_g[0] - spread)))
    lo = -float(np.sum(c * s)) * (1.0 + 1e-6) - 1e-3 * pen.scale - _TINY
    fac = pen.factor(lo)
    while fac.negatives:                     # only rounding could make this happen
        lo = 2.0 * lo - pen.scale
        fac = pen.factor(lo)
    # upper bound: Rayleigh quotient of a smooth trial vector (node angle ~ s (2L - s),
    # the shape of a cantilever's first buckling mode)
    u = s / s[-1]
    x = u * (2.0 - u)
    hi, _, delta = pen.rayleigh(x)
    hi = min(hi, float(np.min(g_diag / k_diag)))
    info = {"method": "inverse-iteration", "rounds": 0, "certificate_failures": 0}
    history, best, mu = [], np.inf, None
    for rnd in range(max_rounds):
        info["rounds"] = rnd + 1
        for _ in range(2):
            x = fac.solve(pen.k_times(x)[0])
            pen.solves += 1
            x /= np.max(np.abs(x))
        rho, eta, delta = pen.rayleigh(x)
        best = min(best, rho)
        hi = max(min(hi, rho), lo)
        margin = max(4.0 * delta, 64.0 * rtol * abs(best))
        history.append(rho)
        # error of the Rayleigh quotient from its last two decrements (geometric rate)
        err = np.inf
        if len(history) >= 3:
            d1, d0 = history[-2] - history[-1], history[-3] - history[-2]
            if d1 <= 0.0 <= d0 or abs(d1) <= 0.5 * rtol * abs(rho):
                err = abs(d1)
            elif 0.0 < d1 < d0:
                err = d1 * (d1 / d0) / (1.0 - d1 / d0)
        if err <= max(rtol * abs(best), pen.noise) or eta == 0.0:
            # certificate: G - (rho - margin) K is positive definite
            shift = best - margin
            if shift <= lo or pen.factor(shift).negatives == 0:
                lo, mu = max(lo, shift), best
                break
            info["certificate_failures"] += 1
            hi = max(shift, lo)
            if info["certificate_failures"] >= 2:
                break
        # next shift: just below the Rayleigh quotient by the residual bound, or the
        # middle of the bracket, whichever is higher; the pivots decide
        # (never closer to the quotient than the pivots can resolve: there the
        # factorisation may be indefinite and inverse iteration loses accuracy)
        shift = min(max(hi - eta, 0.5 * (lo + hi)), best - margin)
        if not lo < shift < hi:
            continue
        trial = pen.factor(shift)
        if trial.negatives == 0:
            lo, fac = shift, trial
        else:
            hi = shift
    if mu is None:
        info["method"] = "bisection"
        while hi - lo > max(delta, rtol * max(abs(lo), abs(hi))):
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            if pen.factor(mid).negatives == 0:
                lo = mid
            else:
                hi = mid
        mu = 0.5 * (lo + hi)
    else:
        hi = mu
    mu = float(mu)
    if not full_output:
        return mu
    info.update(lower=float(lo), upper=float(hi), delta=float(delta),
                factorizations=pen.factorizations, solves=pen.solves)
    return mu, info


#: Up to this many arcs :func:`smallest_eigenvalue` uses the dense symmetric
#: eigensolver (one OpenBLAS thread, 2026-12-15: 0.46 ms against 0.83 ms for
#: inverse iteration at N = 100, 0.80 against 0.85 at N = 128, 0.95 against 0.93
#: at N = 140, where O(N^3) takes over; benchmarks/README.md).
DENSE_MAX_N = 128


def dense_min_eigenvalue(g_diag, g_off, lengths):
    """``mu_min`` of ``(G, K)`` by LAPACK on the curvature form, O(N^3).

    ``K = R^T R`` with ``R = diag(l)^{-1/2} D``, so ``mu_min`` is the smallest
    eigenvalue of ``R^{-T} G R^{-1} = diag(sqrt l) T^T G T diag(sqrt l)`` (``T``
    lower-triangular ones): the curvature Hessian in the elastic metric, a
    bounded operator without the ``N^2`` conditioning of the node-angle pencil.
    Backward stable: the error is ``O(eps ||G_k||)``.
    """
    g_diag, g_off = np.asarray(g_diag, float), np.asarray(g_off, float)
    if not (np.all(np.isfinite(g_diag)) and np.all(np.isfinite(g_off))):
        raise InputError("stability: the gravity Hessian has non-finite entries")
    dense = to_dense(g_diag, g_off)
    root = np.sqrt(np.asarray(lengths, float))
    with np.errstate(over="ignore", invalid="ignore"):
        suffix = np.cumsum(np.cumsum(dense[::-1, ::-1], axis=0), axis=1)[::-1, ::-1]
        scaled = root[:, None] * suffix * root[None, :]
    if not np.all(np.isfinite(scaled)):
        raise InputError("stability: the gravity Hessian in curvature coordinates overflows "
                         "float64 (give lengths and rhoS in other units)")
    try:
        return float(np.linalg.eigvalsh(scaled)[0])
    except np.linalg.LinAlgError as exc:
        raise InputError(f"stability: the eigenvalue solver failed ({exc}) on a matrix of norm "
                         f"{np.max(np.abs(scaled)):.3g}") from None


def smallest_eigenvalue(g_diag, g_off, lengths):
    """``mu_min`` of ``(G, K(lengths))``: dense up to :data:`DENSE_MAX_N` arcs, else
    :func:`min_generalized_eigenvalue` (certified inverse iteration, O(N))."""
    lengths = np.asarray(lengths, float)
    if lengths.size <= DENSE_MAX_N:
        return dense_min_eigenvalue(g_diag, g_off, lengths)
    k_diag, k_off = elastic_stiffness(lengths)
    return min_generalized_eigenvalue(g_diag, g_off, k_diag, k_off, lengths=lengths)
