"""High-precision reference values by mpmath quadrature of the definitions.

Independent of rodopt's closed forms: the energy, its gradient and its
Hessian in curvature coordinates are integrals of the continuous rod,

    E_g      = q sum_i int_0^{l_i} (a_i - u) sin(theta(s)) du
    dE_g/dk_j = q int (L - s) cos(theta(s)) dtheta(s)/dk_j ds
    d2E_g/dk_j dk_m = -q int (L - s) sin(theta(s)) dtheta/dk_j dtheta/dk_m ds

with dtheta(s)/dk_j = l_j on arcs after j, u on arc j, 0 before; evaluated
with mpmath's tanh-sinh quadrature on each arc, from the exact binary values
of the float64 inputs.


mpmath is imported when a function runs (the ``test`` extra installs it).
"""

import numpy as np

from ..errors import InputError
from ..geometry import ArcSpline

__all__ = ["mixed_rod", "energy", "gravity_gradient", "gravity_gradient_coiled", "gravity_hessian",
           "rest_curvatures_mp", "relative_error"]


def _mp():
    try:
        import mpmath
    except ImportError:  # pragma: no cover - depends on the environment
        raise InputError("rodopt.bench.oracle: needs mpmath (pip install mpmath)") from None
    return mpmath


def mixed_rod(seed, n=7):
    """Random rod mixing ordinary, near-straight (|k l| in 1e-12..1e-3) and straight arcs."""
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.05, 0.6, n)
    kinds = rng.permutation(np.resize(["ordinary", "near", "straight"], n))
    phi = np.where(kinds == "ordinary", rng.uniform(-2.5, 2.5, n),
                   np.where(kinds == "near", rng.choice([-1, 1], n) * 10.0 ** rng.uniform(-12, -3, n), 0.0))
    return ArcSpline(lengths, phi / lengths, theta0=rng.uniform(-np.pi, np.pi),
                     origin=rng.normal(size=2))


def _arcs(lengths, curvatures, theta0):
    mp = _mp()
    lengths = [mp.mpf(float(x)) for x in lengths]
    curvatures = [mp.mpf(float(x)) for x in curvatures]
    total = mp.fsum(lengths)
    theta, s, out = mp.mpf(float(theta0)), mp.mpf(0), []
    for l, k in zip(lengths, curvatures):
        out.append((l, k, theta, total - s))
        theta += k * l
        s += l
    return out


def energy(lengths, curvatures, rest, theta0, EI, q, dps=34):
    mp = _mp()
    with mp.workdps(dps):
        arcs = _arcs(lengths, curvatures, theta0)
        EI, q = mp.mpf(float(EI)), mp.mpf(float(q))
        total = mp.mpf(0)
        for (l, k, th, a), k0 in zip(arcs, rest):
            total += EI / 2 * (k - mp.mpf(float(k0))) ** 2 * l
            total += q * mp.quad(lambda u: (a - u) * mp.sin(th + k * u), [0, l])
        return total


def _dtheta(j, i, arcs, u):
    if i < j:
        return 0
    return u if i == j else arcs[j][0]


def gravity_gradient(lengths, curvatures, theta0, q, dps=34):
    mp = _mp()
    with mp.workdps(dps):
        arcs = _arcs(lengths, curvatures, theta0)
        q = mp.mpf(float(q))
        out = []
        for j in range(len(arcs)):
            acc = mp.mpf(0)
            for i in range(j, len(arcs)):
                l, k, th, a = arcs[i]
                acc += mp.quad(lambda u: (a - u) * mp.cos(th + k * u) * _dtheta(j, i, arcs, u), [0, l])
            out.append(q * acc)
        return out


def _weighted_cosines(l, k, theta, a, mp):
    """``int_0^l (a - u) cos(theta + k u) du`` and ``int_0^l u (a - u) cos(theta + k u) du``:
    by quadrature where the arc turns less than a radian, else by the antiderivatives
    ``p sin/k + p' cos/k^2 - p'' sin/k^3`` (``p`` the polynomial weight), whose
    cancellation costs ``3 log10(1/|k l|)`` digits at most there."""
    if abs(k * l) < 1:
        return (mp.quad(lambda u: (a - u) * mp.cos(theta + k * u), [0, l]),
                mp.quad(lambda u: u * (a - u) * mp.cos(theta + k * u), [0, l]))

    def prim(u):
        c, s = mp.cos(theta + k * u), mp.sin(theta + k * u)
        first = (a - u) * s / k - c / k**2
        second = u * (a - u) * s / k + (a - 2 * u) * c / k**2 + 2 * s / k**3
        return first, second

    (f1, s1), (f0, s0) = prim(l), prim(0)
    return f1 - f0, s1 - s0


def gravity_gradient_coiled(lengths, curvatures, theta0, q, dps=50):
    """``dE_g/dk_j`` as :func:`gravity_gradient`, for arcs turning any number of times.

    ``dE_g/dk_j = q (int_j u (a_j - u) cos + l_j sum_{i > j} int_i (a_i - u) cos)``, each
    arc's integrals by :func:`_weighted_cosines` (tanh-sinh quadrature of an integrand
    that oscillates thousands of times on an arc, a soft coiled rod's, is wrong in every
    digit; the closed antiderivatives are not), O(N) integrals in all.

    Returns
    -------
    list of mpmath.mpf, length N
    """
    mp = _mp()
    with mp.workdps(dps):
        arcs = _arcs(lengths, curvatures, theta0)
        q = mp.mpf(float(q))
        pairs = [_weighted_cosines(l, k, th, a, mp) for l, k, th, a in arcs]
        out, after = [None] * len(arcs), mp.mpf(0)
        for j in range(len(arcs) - 1, -1, -1):
            out[j] = q * (pairs[j][1] + arcs[j][0] * after)
            after += pairs[j][0]
        return out


def gravity_hessian(lengths, curvatures, theta0, q, dps=34):
    mp = _mp()
    with mp.workdps(dps):
        arcs = _arcs(lengths, curvatures, theta0)
        q = mp.mpf(float(q))
        n = len(arcs)
        out = [[None] * n for _ in range(n)]
        for j in range(n):
            for m in range(j, n):
                acc = mp.mpf(0)
                for i in range(m, n):
                    l, k, th, a = arcs[i]
                    acc += mp.quad(lambda u: (a - u) * mp.sin(th + k * u)
                                   * _dtheta(j, i, arcs, u) * _dtheta(m, i, arcs, u), [0, l])
                out[j][m] = out[m][j] = -q * acc
        return out


def relative_error(value, reference):
    """Norm-wise relative error max|value - ref| / max|ref|, computed in mpmath."""
    mp = _mp()
    value = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    if isinstance(reference, list) and reference and isinstance(reference[0], list):
        reference = [x for row in reference for x in row]
    reference = reference if isinstance(reference, list) else [reference]
    scale = max(abs(r) for r in reference)
    return float(max(abs(mp.mpf(float(v)) - r) for v, r in zip(value, reference)) / scale)


def rest_curvatures_mp(lengths, curvatures, theta0, EI, q, dps=30):
    """Closed-form-free rest curvatures by mpmath quadrature of the definitions (O(N) quadratures).

    ``dE_g/dk_j = q int (L - s) cos(theta(s)) dtheta(s)/dk_j ds`` with
    ``dtheta/dk_j = u`` on arc j (local arc length u) and ``l_j`` beyond it, so
    ``dE_g/dk_j = q (B_j + l_j sum_{i > j} A_i)``, ``A_i = int_0^{l_i} (a_i - u)
    cos(theta_i + k_i u) du``, ``B_j = int_0^{l_j} u (a_j - u) cos(theta_j + k_j u) du``
    (tanh-sinh quadrature from the exact binary values of the inputs), and
    ``k0_j = k_j + (dE_g/dk_j) / (EI l_j)``.

    Returns
    -------
    ndarray, shape (N,)
    """
    mp = _mp()

    with mp.workdps(dps):
        ls = [mp.mpf(float(x)) for x in lengths]
        ks = [mp.mpf(float(x)) for x in curvatures]
        total = mp.fsum(ls)
        theta, s, a_int, b_int = mp.mpf(float(theta0)), mp.mpf(0), [], []
        for l, k in zip(ls, ks):
            a = total - s
            a_int.append(mp.quad(lambda u: (a - u) * mp.cos(theta + k * u), [0, l]))
            b_int.append(mp.quad(lambda u: u * (a - u) * mp.cos(theta + k * u), [0, l]))
            theta += k * l
            s += l
        out, tail = [], mp.mpf(0)
        for j in range(len(ls) - 1, -1, -1):
            grad = mp.mpf(float(q)) * (b_int[j] + ls[j] * tail)
            out.append(ks[j] + grad / (mp.mpf(float(EI)) * ls[j]))
            tail += a_int[j]
        return np.array([float(x) for x in reversed(out)])
