r"""Potential energy of a super-circle under gravity, its gradient and Hessian.

.. math::

    E_p = \sum_i \frac{EI}{2} (k_i - k^0_i)^2 l_i
        + q \sum_i \int_0^{l_i} (a_i - u) \sin(\theta_i + k_i u)\, du,
    \qquad a_i = L - s_i,\; q = \rho S g .

Two coordinate systems (design.md section 3):

* **curvatures** ``k`` (the paper's): gradient by suffix sums in O(N), Hessian dense;
* **node angles** ``theta_1 .. theta_N`` (``theta_0`` clamped): each arc's energy
  depends only on its two end angles, so the Hessian is tridiagonal. The map
  ``theta_{1:N} = theta_0 + M k`` with ``M = T diag(l)`` (``T`` lower-triangular
  ones) is a linear bijection, hence ``grad_k = M^T grad_theta`` and
  ``H_k = M^T H_theta M`` (congruent: same inertia).

With ``phi = k l`` and the moments ``P_n, Q_n`` of :mod:`rodopt.moments`, one
arc's gravity energy per unit ``q`` and its partials in ``(theta, phi)`` are::

    g      =  l (a P0 - l P1)        g_t  =  l (a Q0 - l Q1)    g_p = l (a Q1 - l Q2)
    g_tt   = -g                      g_tp = -l (a P1 - l P2)    g_pp = -l (a P2 - l P3)

All builders here are pure and backend-generic: numpy arrays in, numpy out;
CasADi ``SX``/``MX`` in, expressions out (the NLPs reuse them).
"""

import numpy as np

from . import _validate as V
from .errors import InputError
from .geometry import ArcSpline, node_angles
from .material import check_material
from .moments import rotated_moments
from .tridiagonal import to_dense

__all__ = [
    "lever_arms",
    "segment_gravity",
    "potential",
    "gradient",
    "hessian",
    "gravity_gradient",
    "gravity_hessian",
    "potential_angles",
    "gradient_angles",
    "hessian_angles",
    "terms_angles",
    "gradient_and_gravity_hessian",
    "hessian_derivative_angles",
    "elastic_stiffness",
    "gravity_hessian_angles",
    "curvature_map",
    "curvatures_from_angles",
    "gradient_to_curvatures",
    "hessian_to_curvatures",
    "potential_curvatures_expr",
    "gradient_curvatures_expr",
    "gradient_curvatures_of",
    "equilibrium_rest_curvatures",
    "rest_curvatures_of_angles",
]


# ---------------------------------------------------------------------------
# per-segment building blocks (backend-generic)

def lever_arms(lengths):
    """``a_i = L - s_i``: length of rod from the start of arc i to the free end.

    Works for numpy arrays and CasADi column vectors.
    """
    if isinstance(lengths, np.ndarray):
        return np.cumsum(lengths[::-1])[::-1].copy()
    import casadi

    return casadi.cumsum(lengths[::-1])[::-1]


def segment_gravity(theta, phi, length, lever, order=2, moments=None):
    """Gravity energy of arcs per unit weight ``q``, with partials in (theta, phi).

    Parameters
    ----------
    theta, phi, length, lever : array_like or casadi.SX/MX, shape (N,)
        Start angle, turning angle ``k l``, arc length and lever ``a = L - s``.
    order : {0, 1, 2}
        Highest derivative returned.
    moments : list, optional
        ``rotated_moments(theta, phi, n)`` with ``n >= order + 1``, when the caller
        has them already.

    Returns
    -------
    dict
        ``g`` and, by order, ``g_t``, ``g_p``, ``g_tt``, ``g_tp``, ``g_pp``
        (units: length^2 per radian^order).
    """
    m = rotated_moments(theta, phi, order + 1) if moments is None else moments
    l, a = length, lever
    out = {"g": l * (a * m[0][0] - l * m[1][0])}
    if order >= 1:
        out["g_t"] = l * (a * m[0][1] - l * m[1][1])
        out["g_p"] = l * (a * m[1][1] - l * m[2][1])
    if order >= 2:
        out["g_tt"] = -out["g"]
        out["g_tp"] = -l * (a * m[1][0] - l * m[2][0])
        out["g_pp"] = -l * (a * m[2][0] - l * m[3][0])
    return out


def _suffix_after(x):
    """``S_j = sum_{i > j} x_i`` (numpy or CasADi)."""
    if isinstance(x, np.ndarray):
        out = np.zeros_like(x)
        out[:-1] = np.cumsum(x[::-1])[::-1][1:]
        return out
    import casadi

    rev = casadi.cumsum(x[::-1])[::-1]
    return casadi.vertcat(_column(rev[1:]), 0)


def _pad_end(x):
    if isinstance(x, np.ndarray):
        return np.concatenate((x, [0.0]))
    import casadi

    return casadi.vertcat(_column(x), 0)


def _pad_start(x):
    if isinstance(x, np.ndarray):
        return np.concatenate(([0.0], x))
    import casadi

    return casadi.vertcat(0, _column(x))


def _column(x):
    """CasADi slices of a length-1 vector are 1x0, which vertcat rejects: make it 0x1."""
    import casadi

    return casadi.reshape(x, x.numel(), 1)


# ---------------------------------------------------------------------------
# node-angle coordinates

def potential_angles(lengths, angles, rest_curvatures, EI, q, moments=None):
    """E_p from node angles.

    Parameters
    ----------
    lengths : shape (N,)
    angles : shape (N+1,)
        Node angles, ``angles[0] = theta_0`` (the clamp).
    rest_curvatures : shape (N,)
    EI, q : float or symbol
        Bending stiffness and weight per unit length.
    moments : list, optional
        ``rotated_moments`` of the arcs (any order >= 1), when the caller has them.

    Returns
    -------
    float or expression
    """
    u, v = angles[:-1], angles[1:]
    phi = v - u
    t = segment_gravity(u, phi, lengths, lever_arms(lengths), order=0, moments=moments)
    return _sum(_arc_energies(t, phi, lengths, rest_curvatures, EI, q))


def gradient_angles(lengths, angles, rest_curvatures, EI, q, moments=None):
    """dE_p/dtheta_m for m = 1..N, shape (N,) (``moments``: the arcs' ``rotated_moments``
    up to order 2 or more, if at hand)."""
    u, v = angles[:-1], angles[1:]
    phi = v - u
    t = segment_gravity(u, phi, lengths, lever_arms(lengths), order=1, moments=moments)
    return _gradient_of(t, phi, lengths, rest_curvatures, EI, q)


def hessian_angles(lengths, angles, EI, q, moments=None):
    """Tridiagonal Hessian of E_p in node angles theta_1..theta_N (``moments``: the arcs'
    ``rotated_moments`` up to order 3 or more, if at hand).

    Returns
    -------
    diag : shape (N,)
    off : shape (N-1,)
        ``off[m] = d2E/dtheta_{m+1} dtheta_{m+2}``.
    """
    u, v = angles[:-1], angles[1:]
    t = segment_gravity(u, v - u, lengths, lever_arms(lengths), order=2, moments=moments)
    return _hessian_of(t, lengths, EI, q)


def terms_angles(lengths, angles, rest_curvatures, EI, q, moments=None):
    """``E_p``, its gradient and tridiagonal Hessian in node angles from one
    evaluation of the moments (numpy only): what one Newton step needs.
    ``moments``: ``rotated_moments`` of the arcs up to order 3 or more, if at hand.

    Returns
    -------
    energy : float
    grad : ndarray, shape (N,)
    diag : ndarray, shape (N,)
    off : ndarray, shape (N-1,)
        As :func:`potential_angles`, :func:`gradient_angles` and :func:`hessian_angles`
        (the same expressions, so the same rounding).
    """
    u, v = angles[:-1], angles[1:]
    phi = v - u
    t = segment_gravity(u, phi, lengths, lever_arms(lengths), order=2, moments=moments)
    energy = float(_sum(_arc_energies(t, phi, lengths, rest_curvatures, EI, q)))
    diag, off = _hessian_of(t, lengths, EI, q)
    return energy, _gradient_of(t, phi, lengths, rest_curvatures, EI, q), diag, off


def gradient_and_gravity_hessian(lengths, angles, rest_curvatures, EI, q):
    """The node-angle gradient of ``E_p`` (as :func:`gradient_angles`) and the gravity part
    of its Hessian (as :func:`rodopt.statics.stability.gravity_stiffness`), from one
    evaluation of the moments (numpy only): what verifying a candidate answer needs.

    Returns
    -------
    grad : ndarray, shape (N,)
    g_diag : ndarray, shape (N,)
    g_off : ndarray, shape (N-1,)
    """
    u, v = angles[:-1], angles[1:]
    phi = v - u
    t = segment_gravity(u, phi, lengths, lever_arms(lengths), order=2)
    g_diag, g_off = gravity_hessian_angles(t, q)
    return _gradient_of(t, phi, lengths, rest_curvatures, EI, q), g_diag, g_off


def _arc_energies(t, phi, lengths, rest_curvatures, EI, q):
    """Each arc's E_p from its :func:`segment_gravity` terms (backend-generic)."""
    strain = phi - rest_curvatures * lengths
    return 0.5 * EI * strain * strain / lengths + q * t["g"]


def _gradient_of(t, phi, lengths, rest_curvatures, EI, q):
    """Node-angle gradient from the arcs' :func:`segment_gravity` terms (order >= 1)."""
    moment = EI * (phi / lengths - rest_curvatures)
    e_u = -moment + q * (t["g_t"] - t["g_p"])
    e_v = moment + q * t["g_p"]
    return e_v + _pad_end(e_u[1:])


def _hessian_of(t, lengths, EI, q):
    """Tridiagonal node-angle Hessian from the arcs' :func:`segment_gravity` terms (order 2)."""
    stiff = EI / lengths
    h_uu = stiff + q * (t["g_tt"] - 2.0 * t["g_tp"] + t["g_pp"])
    h_uv = -stiff + q * (t["g_tp"] - t["g_pp"])
    h_vv = stiff + q * t["g_pp"]
    return h_vv + _pad_end(h_uu[1:]), h_uv[1:]


def hessian_derivative_angles(lengths, angles, q, direction, moments=None):
    r"""Derivative of the node-angle Hessian along ``direction``: tridiagonal.

    ``W[b, c] = sum_a direction_a d^3 E_p / (dtheta_a dtheta_b dtheta_c)``; only
    gravity contributes (the elastic energy is quadratic). With one arc's third
    partials ``g_ttt = -g_t``, ``g_ttp = -g_p``, ``g_tpp = -l (a Q2 - l Q3)``,
    ``g_ppp = -l (a Q3 - l Q4)`` and ``d/du = d/dtheta - d/dphi``, ``d/dv = d/dphi``.

    Backend-generic: numpy arrays, or CasADi column vectors (the structured derivatives
    of ``nlp-angles``, :meth:`rodopt.statics.formulations.angles.AngleNLP._derivatives`).

    Parameters
    ----------
    lengths : ndarray or casadi column, shape (N,)
    angles : ndarray or casadi column, shape (N+1,)
    q : float or casadi scalar
    direction : ndarray or casadi column, shape (N,)
        For ``theta_1 .. theta_N`` (the clamp does not move).
    moments : list, optional
        ``rotated_moments`` of the arcs up to order 4 or more, if at hand.

    Returns
    -------
    diag : ndarray or casadi column, shape (N,)
    off : ndarray or casadi column, shape (N-1,)
    """
    u, v = angles[:-1], angles[1:]
    m = rotated_moments(u, v - u, 4) if moments is None else moments
    l, a = lengths, lever_arms(lengths)
    g_t = l * (a * m[0][1] - l * m[1][1])
    g_p = l * (a * m[1][1] - l * m[2][1])
    g_tpp = -l * (a * m[2][1] - l * m[3][1])
    g_ppp = -l * (a * m[3][1] - l * m[4][1])
    f_vvv = g_ppp
    f_uvv = g_tpp - g_ppp
    f_uuv = -g_p - 2.0 * g_tpp + g_ppp
    f_uuu = -g_t + 3.0 * g_p + 3.0 * g_tpp - g_ppp
    lam_v = np.asarray(direction, dtype=float) if isinstance(l, np.ndarray) else direction
    lam_u = _pad_start(lam_v[:-1])                   # the clamp's angle is fixed
    w_uu = q * (lam_u * f_uuu + lam_v * f_uuv)
    w_uv = q * (lam_u * f_uuv + lam_v * f_uvv)
    w_vv = q * (lam_u * f_uvv + lam_v * f_vvv)
    return w_vv + _pad_end(w_uu[1:]), w_uv[1:]


def elastic_stiffness(lengths):
    """Elastic part ``K`` of the node-angle Hessian per unit EI, tridiagonal.

    ``K = D^T diag(1/l) D`` (``D`` the difference operator with ``theta_0``
    clamped): positive definite, the metric of the stability measures.

    Returns
    -------
    diag : ndarray, shape (N,)
    off : ndarray, shape (N-1,)
    """
    inv = 1.0 / np.asarray(lengths, dtype=float)
    diag = inv.copy()
    diag[:-1] += inv[1:]
    return diag, -inv[1:]


def gravity_hessian_angles(t, q):
    """Node-angle gravity Hessian ``(diag, off)`` from :func:`segment_gravity` terms.

    ``t`` holds ``g_tt, g_tp, g_pp`` (order 2) of the arcs; numpy only.
    """
    h_uu = q * (t["g_tt"] - 2.0 * t["g_tp"] + t["g_pp"])
    h_uv = q * (t["g_tp"] - t["g_pp"])
    diag = q * t["g_pp"]
    diag[:-1] += h_uu[1:]
    return diag, h_uv[1:]


# ---------------------------------------------------------------------------
# the linear map between curvatures and node angles

def curvature_map(lengths):
    """``M`` with ``theta_{1:N} = theta_0 + M k``: ``M[m, j] = l_j`` for ``j <= m``.

    Returns
    -------
    ndarray, shape (N, N), lower triangular.
    """
    lengths = np.asarray(lengths, dtype=float)
    return np.tril(np.broadcast_to(lengths, (lengths.size, lengths.size)))


def curvatures_from_angles(lengths, angles):
    """Inverse of the map: ``k_i = (theta_{i+1} - theta_i) / l_i``."""
    return np.diff(angles) / lengths


def gradient_to_curvatures(lengths, grad_angles):
    """``M^T g``: a node-angle gradient as a curvature gradient, O(N)."""
    return lengths * np.cumsum(grad_angles[::-1])[::-1]


def hessian_to_curvatures(lengths, diag, off):
    """``M^T H M`` for tridiagonal ``H``: dense (N, N), O(N^2).

    ``(T^T H T)[j, m] = sum_{r >= j, c >= m} H[r, c]`` is a 2-d suffix sum.
    """
    dense = to_dense(diag, off)
    suffix = np.cumsum(np.cumsum(dense[::-1, ::-1], axis=0), axis=1)[::-1, ::-1]
    return lengths[:, None] * suffix * lengths[None, :]


# ---------------------------------------------------------------------------
# curvature coordinates (the paper's)

def _gravity_terms(spline, order):
    angles = spline.angles()
    return segment_gravity(angles[:-1], spline.turning, spline.lengths,
                           lever_arms(spline.lengths), order=order)


def gravity_gradient(spline, q):
    """dE_g/dk, shape (N,): ``q l_j (g_p[j] + sum_{i>j} g_t[i])``."""
    t = _gravity_terms(spline, 1)
    return q * spline.lengths * (t["g_p"] + _suffix_after(t["g_t"]))


def gravity_hessian(spline, q):
    """d2E_g/dk2, dense (N, N).

    ``H[j, m] = q l_j l_m (g_tp[m] + S_tt[m])`` for ``j < m`` (symmetric),
    ``H[j, j] = q l_j^2 (g_pp[j] + S_tt[j])``, ``S_tt[m] = sum_{i>m} g_tt[i]``.
    """
    t = _gravity_terms(spline, 2)
    s_tt = _suffix_after(t["g_tt"])
    off = t["g_tp"] + s_tt
    n = spline.n_segments
    idx = np.maximum.outer(np.arange(n), np.arange(n))
    core = off[idx]
    core[np.diag_indices(n)] = t["g_pp"] + s_tt
    # np.outer(l, l) is bitwise symmetric, so the result is too
    return q * core * np.outer(spline.lengths, spline.lengths)


def _check(spline, rest_curvatures=None, material=None, need_EI=True):
    if not isinstance(spline, ArcSpline):
        raise InputError(f"spline: expected an ArcSpline, got {type(spline).__name__}")
    out = []
    if rest_curvatures is not None:
        out.append(V.real_array("rest_curvatures", rest_curvatures, shape=(spline.n_segments,)))
    if material is not None:
        check_material(material, need_EI=need_EI)
    return out


def potential(spline, rest_curvatures, material):
    """Potential energy E_p of ``spline`` with rest curvatures ``k0`` (J).

    Parameters
    ----------
    spline : ArcSpline
        The current shape.
    rest_curvatures : array_like, shape (N,)
        Rest curvatures ``k0`` (1/length).
    material : Material

    Returns
    -------
    float
    """
    (k0,) = _check(spline, rest_curvatures, material)
    return float(potential_angles(spline.lengths, spline.angles(), k0, material.EI, material.q))


def gradient(spline, rest_curvatures, material):
    """dE_p/dk, shape (N,), O(N) by suffix sums (J m)."""
    (k0,) = _check(spline, rest_curvatures, material)
    lengths = spline.lengths
    return (material.EI * (spline.curvatures - k0) * lengths
            + gravity_gradient(spline, material.q))


def hessian(spline, material):
    """d2E_p/dk2, shape (N, N), dense; independent of the rest curvatures."""
    _check(spline, None, material)
    out = gravity_hessian(spline, material.q)
    out[np.diag_indices(spline.n_segments)] += material.EI * spline.lengths
    return out


def equilibrium_rest_curvatures(spline, EI, q):
    """Closed-form inverse statics: ``k0_j = k_j + (q/EI)(g_p[j] + sum_{i>j} g_t[i])``.

    The ``l_j`` of ``dE_g/dk_j`` cancels against the elastic ``EI l_j``, so no
    division by a length occurs. O(N).
    """
    t = _gravity_terms(spline, 1)
    return spline.curvatures + (q / EI) * (t["g_p"] + _suffix_after(t["g_t"]))


def rest_curvatures_of_angles(lengths, angles, EI, q):
    """:func:`equilibrium_rest_curvatures` of the shape with node angles ``angles``.

    Backend-generic (the ``nlp-reduced`` formulation eliminates ``k0`` with it).

    Parameters
    ----------
    lengths : shape (N,)
    angles : shape (N+1,)
        Node angles, ``angles[0] = theta_0``.
    EI, q : float or symbol

    Returns
    -------
    shape (N,), 1/length.
    """
    u = angles[:-1]
    phi = angles[1:] - u
    t = segment_gravity(u, phi, lengths, lever_arms(lengths), order=1)
    return phi / lengths + (q / EI) * (t["g_p"] + _suffix_after(t["g_t"]))


# ---------------------------------------------------------------------------
# CasADi builders in curvature coordinates (O(N) graphs)

def potential_curvatures_expr(k, k0, lengths, theta0, EI, q):
    """E_p as an expression of curvatures ``k`` (CasADi column vectors)."""
    import casadi

    angles = casadi.vertcat(theta0, theta0 + casadi.cumsum(k * lengths))
    return potential_angles(lengths, angles, k0, EI, q)


def gradient_curvatures_expr(k, k0, lengths, theta0, EI, q):
    """dE_p/dk as an expression, O(N) nodes (suffix sums, no N^2 graph)."""
    import casadi

    phi = k * lengths
    theta = theta0 + casadi.vertcat(0, _column(casadi.cumsum(phi)[:-1]))
    return gradient_curvatures_of(theta, phi, k, k0, lengths, EI, q)


def gradient_curvatures_of(start, phi, k, k0, lengths, EI, q, moments=None):
    """dE_p/dk from each arc's start angle and turning ``phi = k l``, shape (N,).

    The arcs' own terms and suffix sums, in whatever coordinates ``start`` and
    ``phi`` are written (node angles: ``start = theta_{0:N-1}``, ``phi`` their
    differences), numpy or CasADi; ``moments`` as in :func:`hessian_angles`."""
    t = segment_gravity(start, phi, lengths, lever_arms(lengths), order=1, moments=moments)
    return lengths * (EI * (k - k0) + q * (t["g_p"] + _suffix_after(t["g_t"])))


def _sum(x):
    if isinstance(x, np.ndarray):
        return x.sum()
    import casadi

    return casadi.sum1(x)


def _angles_of(spline):
    return node_angles(spline.lengths, spline.curvatures, spline.theta0)
