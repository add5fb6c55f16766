r"""Symmetric tridiagonal matrices: the one home of every banded solve in rodopt.

In node-angle coordinates the Hessian of the potential energy, its elastic
part ``K`` and the gravity part ``G`` are symmetric tridiagonal, stored as
``(diag, off)`` with shapes ``(n,)`` and ``(n-1,)``. This module holds the
linear algebra on them:

* :func:`ldl_factor`, :func:`ldl_solve`, :func:`ldl_pivots`: the natural-order
  ``L D L^T`` (pivots in order, the stability test; Newton steps);
* :func:`negative_direction`: a direction of negative curvature from the pivots;
* :class:`OddEvenLDL`, :func:`inertia`: a vectorised block ``L D L^T`` by
  odd-even reduction (inertia and solves in ``log2 n`` numpy steps, for large n);
* :func:`solve`: a general (non-symmetric) tridiagonal solve by cyclic reduction;
* :func:`spd_solve`: a symmetric positive definite solve, by whichever of the two is
  faster at its size;
* :func:`matvec`, :func:`to_dense`.
"""

import math

import numpy as np

__all__ = ["ldl_factor", "ldl_solve", "ldl_pivots", "negative_direction", "OddEvenLDL",
           "inertia", "solve", "spd_solve", "matvec", "to_dense"]

_TINY = np.finfo(float).tiny


def matvec(diag, off, x):
    """``A x`` for the symmetric tridiagonal ``A = (diag, off)``."""
    y = diag * x
    if off.size:
        y[:-1] += off * x[1:]
        y[1:] += off * x[:-1]
    return y


def to_dense(diag, off):
    """Dense symmetric matrix from its diagonal and first off-diagonal."""
    return np.diag(diag) + np.diag(off, 1) + np.diag(off, -1)


def ldl_factor(diag, off, *, floor=None):
    """Natural-order ``L D L^T`` of a symmetric tridiagonal matrix.

    Parameters
    ----------
    diag : array_like, shape (n,)
    off : array_like, shape (n-1,)
    floor : float, optional
        When given, every pivot below ``floor`` is raised to ``floor`` before
        the elimination continues (a positive-definite surrogate: the
        interior-point start of the stability pivots).

    Returns
    -------
    d : list of float, length n
        Pivots; ``A`` is positive definite iff all are positive. Without a
        floor a zero pivot stops the factorisation: the rest are ``-inf``.
    m : list of float, length n-1
        Sub-diagonal of the unit lower factor ``L``.
    """
    diag = np.asarray(diag, dtype=float).tolist()
    off = np.asarray(off, dtype=float).tolist()
    n = len(diag)
    d, m = [0.0] * n, [0.0] * (n - 1)
    prev = diag[0] if floor is None else max(diag[0], floor)
    d[0] = prev
    for j in range(1, n):
        if prev == 0.0:
            d[j:] = [-math.inf] * (n - j)
            break
        mj = off[j - 1] / prev
        m[j - 1] = mj
        if floor is None:
            prev = diag[j] - mj * off[j - 1]
        else:
            # (the same pivot, rounded as the interior-point start has always been: IPOPT's
            # path on hard problems follows rounding-level changes of its start)
            prev = max(diag[j] - off[j - 1] ** 2 / prev, floor)
        d[j] = prev
    return d, m


def ldl_pivots(diag, off, *, floor=None):
    """Pivots of :func:`ldl_factor` as an array, shape (n,)."""
    return np.array(ldl_factor(diag, off, floor=floor)[0])


def ldl_solve(d, m, rhs):
    """Solve ``L D L^T x = rhs`` from :func:`ldl_factor`'s output; O(n)."""
    b = np.asarray(rhs, dtype=float).tolist()
    n = len(b)
    for j in range(1, n):
        b[j] -= m[j - 1] * b[j - 1]
    x = [0.0] * n
    x[-1] = b[-1] / d[-1]
    for j in range(n - 2, -1, -1):
        x[j] = b[j] / d[j] - m[j] * x[j + 1]
    return np.array(x)


def negative_direction(d, m, j):
    """``v`` with ``L^T v = e_j``, so that ``v^T (L D L^T) v = d_j``.

    With ``d_j < 0`` (the first non-positive pivot) ``v`` is a direction of
    negative curvature.
    """
    n = len(d)
    v = np.zeros(n)
    v[j] = 1.0
    for i in range(j - 1, -1, -1):
        v[i] = -m[i] * v[i + 1]
    return v


class OddEvenLDL:
    """Block ``LDL^T`` of a symmetric tridiagonal matrix by odd-even reduction.

    Parameters
    ----------
    diag : ndarray, shape (n,)
    off : ndarray, shape (n-1,)
    pivmin : float
        Pivots with ``|d| < pivmin`` are replaced by ``-pivmin``.

    Attributes
    ----------
    negatives : int
        Number of negative pivots = number of negative eigenvalues.
    """

    def __init__(self, diag, off, pivmin=_TINY):
        a = np.array(diag, dtype=float)
        b = np.array(off, dtype=float)
        self._levels = []
        neg = 0
        while a.size > 1:
            p = a[1::2].copy()                       # pivots: the odd unknowns
            small = np.abs(p) < pivmin
            if small.any():
                p[small] = -pivmin
            neg += int(np.count_nonzero(p < 0))
            left = b[0::2]                           # couples even 2j to odd 2j+1
            right = b[1::2]                          # couples odd 2j+1 to even 2j+2
            ml = left / p
            mr = right / p[:right.size]
            even = a[0::2].copy()
            even[:ml.size] -= left * ml
            even[1:1 + mr.size] -= right * mr
            self._levels.append((p, left, right, ml, mr))
            a, b = even, -mr * left[:mr.size]
        last = float(a[0])
        if abs(last) < pivmin:
            last = -pivmin
        self._last = last
        self.negatives = neg + int(last < 0)

    def solve(self, rhs):
        """Solve ``A x = rhs`` with the stored factors, O(n)."""
        r = np.array(rhs, dtype=float)
        odd_parts = []
        for p, left, right, ml, mr in self._levels:
            ro = r[1::2]
            re = r[0::2].copy()
            re[:ml.size] -= ml * ro
            re[1:1 + mr.size] -= mr * ro[:mr.size]
            odd_parts.append(ro)
            r = re
        x = r / self._last
        for (p, left, right, _, _), ro in zip(reversed(self._levels), reversed(odd_parts)):
            xo = ro - left * x[:ro.size]
            xo[:right.size] -= right * x[1:1 + right.size]
            xo /= p
            out = np.empty(x.size + xo.size)
            out[0::2], out[1::2] = x, xo
            x = out
        return x


#: Up to this size :func:`spd_solve` runs the natural-order LDL (Python floats: 26
#: against 128 microseconds for cyclic reduction at n = 101, 140 against 166 at 500,
#: 585 against 225 at 2000; 2026-12-15).
SPD_LOOP_MAX_N = 500


def spd_solve(diag, off, rhs):
    """Solve ``A x = rhs`` for a symmetric positive definite tridiagonal ``A = (diag, off)``.

    No pivoting is needed (positive definite); shapes (n,), (n-1,), (n,).
    """
    diag = np.asarray(diag, dtype=float)
    off = np.asarray(off, dtype=float)
    if diag.size <= SPD_LOOP_MAX_N:
        return ldl_solve(*ldl_factor(diag, off), rhs)
    return solve(np.concatenate(([0.0], off)), diag, np.concatenate((off, [0.0])), rhs)


def inertia(diag, off):
    """Number of negative eigenvalues of a symmetric tridiagonal matrix."""
    return OddEvenLDL(diag, off).negatives


def solve(sub, diag, sup, rhs):
    """Solve a tridiagonal system by cyclic reduction (O(n) work, O(log n) steps).

    Stable for symmetric positive definite or diagonally dominant matrices
    (it is Gaussian elimination without pivoting in odd-even order).

    Parameters
    ----------
    sub, diag, sup, rhs : ndarray, shape (n,)
        Row ``i`` reads ``sub[i] x[i-1] + diag[i] x[i] + sup[i] x[i+1] = rhs[i]``;
        ``sub[0]`` and ``sup[-1]`` are ignored.

    Returns
    -------
    ndarray, shape (n,)
    """
    n = diag.size
    if n == 1:
        return rhs / diag
    a = np.array(sub, dtype=float)
    c = np.array(sup, dtype=float)
    b = np.array(diag, dtype=float)
    d = np.array(rhs, dtype=float)
    a[0] = 0.0
    c[-1] = 0.0
    if n % 2:
        a, b, c, d = (np.append(a, 0.0), np.append(b, 1.0), np.append(c, 0.0), np.append(d, 0.0))
    ae, be, ce, de = a[0::2], b[0::2], c[0::2], d[0::2]
    ao, bo, co, do = a[1::2], b[1::2], c[1::2], d[1::2]
    alpha = np.zeros_like(be)
    alpha[1:] = -ae[1:] / bo[:-1]
    gamma = -ce / bo
    nb = be + gamma * ao
    nb[1:] += alpha[1:] * co[:-1]
    na = np.zeros_like(be)
    na[1:] = alpha[1:] * ao[:-1]
    nd = de + gamma * do
    nd[1:] += alpha[1:] * do[:-1]
    xe = solve(na, nb, gamma * co, nd)
    xo = (do - ao * xe - co * np.append(xe[1:], 0.0)) / bo
    x = np.empty(b.size)
    x[0::2], x[1::2] = xe, xo
    return x[:n]
