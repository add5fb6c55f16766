r"""The shape objective of constrained inverse statics, in numpy.

``J = sum_i |p_i - p^_i|^2 / L^2 + w_t sum_i (h_i/L)^2 (theta_i - theta^_i)^2`` over
the nodes ``i = 1..N`` (positions relative to the clamp), plus the smoothness term
``w sum_i (L (k0_{i+1} - k0_i))^2``: the objective every NLP formulation
minimises (:mod:`rodopt.statics.formulations.base`), evaluated here for any
candidate answer so that candidates from different solvers compare on one scale.
"""

import dataclasses

import numpy as np

from ..moments import rotated_moments

__all__ = ["objective_angles", "objective", "objective_and_score", "unwound", "UNWOUND_RATIO"]

#: :func:`unwound` measures the node-angle term from the nearest turns when that makes it
#: smaller than this fraction of itself.
UNWOUND_RATIO = 0.1


def _chord_parts(lengths, angles, moments=None):
    """Chords and their first and second partials in the end angles (complex)."""
    m = rotated_moments(angles[:-1], np.diff(angles), 2) if moments is None else moments
    c = [q + 1j * p for p, q in m[:3]]       # e^{i theta} C_n
    l = lengths
    chord = l * c[0]
    d_u = 1j * l * (c[0] - c[1])
    d_v = 1j * l * c[1]
    d_uu = l * (-c[0] + 2.0 * c[1] - c[2])
    d_uv = l * (c[2] - c[1])
    d_vv = -l * c[2]
    return chord, d_u, d_v, d_uu, d_uv, d_vv


def objective_angles(data, angles, order=2, moments=None):
    """Shape error ``J`` of :mod:`rodopt.statics.formulations.base` and its derivatives in node angles.

    Parameters
    ----------
    data : ProblemData
    angles : ndarray, shape (N+1,)
        Node angles, ``angles[0] = theta0``.
    order : {0, 1, 2}
    moments : list, optional
        ``rotated_moments`` of the arcs up to order 2 or more, if at hand.

    Returns
    -------
    J : float
    grad : ndarray, shape (N,)
        ``dJ/dtheta_m``, m = 1..N (order >= 1).
    hess : ndarray, shape (N, N)
        ``d2J/dtheta^2`` (order 2).
    """
    l, L = data.lengths, data.length
    n = l.size
    chord, d_u, d_v, d_uu, d_uv, d_vv = _chord_parts(l, angles, moments)
    r, h, dt = _node_residuals(data, angles, chord)
    wt = data.tangent_weight
    value = float(np.sum(r.real**2 + r.imag**2) + wt * np.sum((h * dt) ** 2))
    if order == 0:
        return value
    rs = np.cumsum(r[::-1])[::-1]           # R_i = sum over nodes m >= i+1 of r_m
    conj = np.conj(rs)
    grad = 2.0 * np.real(conj * d_v) / L
    grad[:-1] += 2.0 * np.real(conj[1:] * d_u[1:]) / L
    grad += 2.0 * wt * h * h * dt
    if order == 1:
        return value, grad
    # D[j, a] = dP_{j+1}/dtheta_{a+1}: d_a on the diagonal, e_a below it
    d = d_v / L
    e = d.copy()
    e[:-1] += d_u[1:] / L
    below = np.arange(n - 1, -1, -1)        # number of rows j > a
    # (D^H D)[a, b] for a < b: conj(e_a) (d_b + below_b e_b)
    col = d + below * e
    gn = np.real(np.conj(e)[:, None] * col[None, :])
    gn = np.triu(gn, 1)
    gn = gn + gn.T
    gn[np.diag_indices(n)] = np.abs(d) ** 2 + below * np.abs(e) ** 2
    hess = 2.0 * gn
    # second derivatives of the chords, weighted by the residual suffix sums
    w_uu = 2.0 * np.real(conj * d_uu) / L
    w_uv = 2.0 * np.real(conj * d_uv) / L
    w_vv = 2.0 * np.real(conj * d_vv) / L
    idx = np.arange(n)
    hess[idx, idx] += w_vv + 2.0 * wt * h * h
    hess[idx[:-1], idx[:-1]] += w_uu[1:]
    hess[idx[:-1], idx[1:]] += w_uv[1:]
    hess[idx[1:], idx[:-1]] += w_uv[1:]
    return value, grad, hess


def _node_residuals(data, angles, chord):
    """Node residuals of ``J`` from the arcs' chords (complex, shape (N,)): the positions
    ``r_i`` relative to the clamp (in L), the node weights ``h_i`` and the angle errors."""
    r = (np.cumsum(chord) - data.relative_target) / data.length
    return r, data.node_weights, angles[1:] - data.target_angles[1:]


def _position_and_tangent_sums(data, angles):
    """``sum |r_i|^2`` and ``sum (h_i dtheta_i)^2`` of ``J`` (the chords alone: no derivatives)."""
    (p0, q0), = rotated_moments(angles[:-1], np.diff(angles), 0)
    r, h, dt = _node_residuals(data, angles, data.lengths * (q0 + 1j * p0))
    return float(np.sum(r.real**2 + r.imag**2)), float(np.sum((h * dt) ** 2))


def _smoothness(data, rest_curvatures):
    if data.smoothness and rest_curvatures.size > 1:
        return data.smoothness * float(np.sum((data.length * np.diff(rest_curvatures)) ** 2))
    return 0.0


def objective(data, angles, rest_curvatures, *, tangent=True):
    """``J + w R`` of the shape ``angles`` (N+1,) with rest curvatures (N,): the NLPs' objective.

    ``tangent=False`` leaves out the node-angle regulariser of ``J``: the sum of
    squared node distances (in L) plus the smoothness term, the measure answers
    are ranked by (:mod:`rodopt.statics.bounded`).
    """
    value, score = objective_and_score(data, angles, rest_curvatures)
    return value if tangent else score


def objective_and_score(data, angles, rest_curvatures):
    """:func:`objective` with and without the node-angle regulariser, from one evaluation.

    Returns
    -------
    (float, float)
        ``J + w R`` and the ranking score (``tangent=False``).
    """
    positions, tangents = _position_and_tangent_sums(data, angles)
    smooth = _smoothness(data, np.asarray(rest_curvatures, dtype=float))
    return positions + data.tangent_weight * tangents + smooth, positions + smooth


def unwound(data, angles):
    """``data`` with each node's target angle moved by whole turns to the nearest of
    ``angles``, when the rod of ``angles`` winds otherwise than the sketch (else ``data``).

    The node-angle term of ``J`` measures ``theta_i - theta^_i``, while the positions see
    the tangent direction only: a candidate whose rod winds once more than the sketch
    (soft rods settled from their rest shape coil) is far from it in that term alone
    (1e4 to 1e6 times its score on the battery), and IPOPT from there spent its 500
    iterations unwinding it. Measured from the nearest turn, the term is an error in the
    tangent's direction. Winding otherwise means: the term from the nearest turns is
    below :data:`UNWOUND_RATIO` of the term itself (a rod whose tip alone turns short of
    the sketch by a little more than half a turn keeps its term; one a turn or more short
    along much of its length, a curl held by its bounds, is measured from the turns).
    """
    target = data.target_angles
    error = np.asarray(angles, float) - target
    turns = np.round(error / (2.0 * np.pi))
    if not np.any(turns):
        return data
    h = data.node_weights
    rest = error - 2.0 * np.pi * turns
    if not np.sum((h * rest[1:]) ** 2) < UNWOUND_RATIO * np.sum((h * error[1:]) ** 2):
        return data
    return dataclasses.replace(data, target_angles=target + 2.0 * np.pi * turns)
