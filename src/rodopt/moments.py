r"""Entire functions of the turning angle ``phi = k l`` of one arc.

Every per-segment quantity of a super-circle (chord, gravity energy and its
derivatives) is a combination of the moments

.. math:: C_n(\phi) = \int_0^1 t^n e^{i \phi t}\, dt = R_n(\phi) + i J_n(\phi),

which are entire in ``phi``. The closed forms divide by powers of ``phi`` and
cancel catastrophically as ``phi -> 0``; here ``|phi| < SERIES_RADIUS`` uses the
Taylor series (truncated far below float64 rounding, also after two
derivatives), elsewhere the closed form with ``phi`` replaced by a safe value
in the unused branch, so neither the value nor CasADi's AD through the chosen
branch ever sees a division by zero.

The builders are *pure* and backend-generic: given numpy arrays they return
numpy arrays, given CasADi ``SX``/``MX`` symbols they return expressions.
"""

import math

import numpy as np

__all__ = ["SERIES_RADIUS", "backend", "moments", "rotated_moments"]

#: Below this |phi| the Taylor series is used.
SERIES_RADIUS = 1.5
# Terms j = 0 .. _TERMS-1 of the even/odd series; the first omitted term is
# below 1.5**26/26! ~ 1e-22 relative for |phi| <= 1.5, and two derivatives
# later still below 1e-19.
_TERMS = 13


class _NumpyOps:
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    fabs = staticmethod(np.abs)
    where = staticmethod(np.where)


class _CasadiOps:
    def __init__(self):
        import casadi

        self.sin = casadi.sin
        self.cos = casadi.cos
        self.fabs = casadi.fabs
        self.where = casadi.if_else


_NUMPY = _NumpyOps()
_CASADI = None


def backend(*values):
    """Return the math namespace for ``values``: CasADi if any is symbolic."""
    global _CASADI
    for value in values:
        mod = type(value).__module__
        if mod.startswith("casadi"):
            if _CASADI is None:
                _CASADI = _CasadiOps()
            return _CASADI
    return _NUMPY


def _series_coefficients(n):
    """Coefficients of R_n and J_n/phi as polynomials in phi**2."""
    even = [(-1) ** j / (math.factorial(2 * j) * (n + 2 * j + 1)) for j in range(_TERMS)]
    odd = [(-1) ** j / (math.factorial(2 * j + 1) * (n + 2 * j + 2)) for j in range(_TERMS)]
    return even, odd


_COEFFS = [_series_coefficients(n) for n in range(6)]


def _horner(coeffs, x):
    acc = coeffs[-1]
    for c in reversed(coeffs[:-1]):
        acc = acc * x + c
    return acc


def moments(phi, nmax):
    r"""Real and imaginary parts of :math:`C_0 .. C_{nmax}` at ``phi``.

    Parameters
    ----------
    phi : array_like or casadi.SX/MX
        Turning angles ``k l`` (radians), any shape.
    nmax : int
        Highest moment, ``0 <= nmax <= 5``.

    Returns
    -------
    list of (R_n, J_n)
        ``R_n = int_0^1 t^n cos(phi t) dt``, ``J_n = int_0^1 t^n sin(phi t) dt``,
        same shape as ``phi``; relative accuracy better than 1e-14 for every
        ``phi`` (measured against mpmath; worst just above ``SERIES_RADIUS``,
        where the upward recurrence of the closed form amplifies rounding).
    """
    ops = backend(phi)
    if ops is _NUMPY:
        return _moments_numpy(np.asarray(phi, dtype=float), nmax)
    small = ops.fabs(phi) < SERIES_RADIUS
    x = phi * phi
    # Closed-form branch evaluated at a safe argument where the series is used.
    safe = ops.where(small, SERIES_RADIUS, phi)
    sin_s, cos_s = ops.sin(safe), ops.cos(safe)
    half = ops.sin(0.5 * safe)
    r_closed = sin_s / safe
    j_closed = 2.0 * half * half / safe
    out = []
    for n in range(nmax + 1):
        if n > 0:
            r_closed, j_closed = (sin_s - n * j_closed) / safe, (n * r_closed - cos_s) / safe
        even, odd = _COEFFS[n]
        r_series = _horner(even, x)
        j_series = phi * _horner(odd, x)
        out.append((ops.where(small, r_series, r_closed), ops.where(small, j_series, j_closed)))
    return out


def _series_terms(phi_max):
    """Fewest series terms whose first omitted one is below 1e-20 at ``phi_max``."""
    term, j = 1.0, 0
    x = phi_max * phi_max
    while j < _TERMS and term > 1e-20:
        j += 1
        term *= x / ((2 * j - 1) * (2 * j))
    return max(j, 1)


def _series_matrix():
    """Series coefficients as one matrix: row j multiplies ``phi**(2j)``; columns
    ``2n`` and ``2n+1`` give ``R_n`` and ``J_n / phi``."""
    out = np.zeros((_TERMS, 2 * len(_COEFFS)))
    for n, (even, odd) in enumerate(_COEFFS):
        out[:, 2 * n], out[:, 2 * n + 1] = even, odd
    return out


_SERIES = _series_matrix()


def _series_numpy(p, nmax):
    """``(R, J)``, each shape ``(nmax+1, p.size)``, of ``|p| < SERIES_RADIUS`` by one
    product of :data:`_SERIES` with the powers of ``p**2`` (a few numpy calls instead
    of one Horner chain per moment: the cost of small N is the number of calls)."""
    terms = _series_terms(float(np.max(np.abs(p))))
    powers = np.vander(p * p, terms, increasing=True)
    rows = _SERIES[:terms, :2 * nmax + 2].T @ powers.T
    return rows[0::2], p * rows[1::2]


def _closed_numpy(p, nmax):
    """``(R, J)``, each shape ``(nmax+1, p.size)``, of ``|p| >= SERIES_RADIUS`` by the
    upward recurrence."""
    sin_p, cos_p, half = np.sin(p), np.cos(p), np.sin(0.5 * p)
    r, j = sin_p / p, 2.0 * half * half / p
    rs, js = [r], [j]
    for n in range(1, nmax + 1):
        r, j = (sin_p - n * j) / p, (n * r - cos_p) / p
        rs.append(r)
        js.append(j)
    return np.array(rs), np.array(js)


def _moment_rows(phi, nmax):
    """``(R, J)`` of a 1-d ``phi``, each shape ``(nmax+1, phi.size)``: the series where
    ``|phi| < SERIES_RADIUS`` (truncated at the accuracy the largest ``|phi|`` of that
    part needs; the symbolic path keeps every term so that AD of any order stays
    exact), the closed form elsewhere, each branch evaluated only where it is used."""
    small = np.abs(phi) < SERIES_RADIUS
    if phi.size == 0:
        return np.zeros((nmax + 1, 0)), np.zeros((nmax + 1, 0))
    if small.all():
        return _series_numpy(phi, nmax)
    if not small.any():
        return _closed_numpy(phi, nmax)
    R, J = np.empty((nmax + 1, phi.size)), np.empty((nmax + 1, phi.size))
    R[:, small], J[:, small] = _series_numpy(phi[small], nmax)
    large = ~small
    R[:, large], J[:, large] = _closed_numpy(phi[large], nmax)
    return R, J


def _moments_numpy(phi, nmax):
    """The same values as the symbolic path, as a list of ``(R_n, J_n)``."""
    R, J = _moment_rows(phi.ravel(), nmax)
    if phi.ndim == 1:
        return list(zip(R, J))
    return [(r.reshape(phi.shape), j.reshape(phi.shape)) for r, j in zip(R, J)]


def rotated_moments(theta, phi, nmax):
    r"""``P_n = Im(e^{i theta} C_n(phi))`` and ``Q_n = Re(e^{i theta} C_n(phi))``.

    With these, one arc that starts at angle ``theta`` and turns by ``phi``
    over length ``l`` has chord ``l (Q_0, P_0)``, and
    ``d/dtheta P_n = Q_n``, ``d/dtheta Q_n = -P_n``, ``d/dphi P_n = Q_{n+1}``,
    ``d/dphi Q_n = -P_{n+1}``.

    Returns
    -------
    list of (P_n, Q_n) for n = 0 .. nmax.
    """
    ops = backend(theta, phi)
    if (ops is _NUMPY and isinstance(theta, np.ndarray) and isinstance(phi, np.ndarray)
            and theta.ndim == 1 and theta.shape == phi.shape):
        # all orders at once on (nmax+1, N) rows: six numpy calls
        R, J = _moment_rows(phi.astype(float, copy=False), nmax)
        c, s = np.cos(theta), np.sin(theta)
        return list(zip(s * R + c * J, c * R - s * J))
    c, s = ops.cos(theta), ops.sin(theta)
    return [(s * r + c * j, c * r - s * j) for r, j in moments(phi, nmax)]
