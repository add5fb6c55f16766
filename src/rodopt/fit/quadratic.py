r"""Weighted local quadratic fits of a polyline (tangents and smoothing of a sketch).

:class:`rodopt.fit.sketch.Sketch` estimates positions and tangents, and smooths
noisy strokes, by weighted least-squares quadratics in arc length around each
point of interest: of the polyline sampled evenly over a window
(:func:`local_quadratic`), or of its vertices (``Sketch._vertex_quadratic``). Both
solve their normal equations by :func:`weighted_quadratic`.
"""

import numpy as np

__all__ = ["interp", "tricube", "local_quadratic", "weighted_quadratic"]


def interp(points, s_vertices, s):
    """Points of a polyline at arc lengths ``s`` (any shape), clipped to its ends."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, s_vertices[-1])
    i = np.searchsorted(s_vertices[1:-1], s, side="right")      # segment, in [0, M - 2]
    t = (s - s_vertices[i]) / (s_vertices[i + 1] - s_vertices[i])
    x, y, j = points[:, 0], points[:, 1], i + 1       # one coordinate at a time: 1-D gathers
    return np.stack((x[i] * (1.0 - t) + x[j] * t, y[i] * (1.0 - t) + y[j] * t), axis=-1)


def tricube(u):
    """``(1 - u^3)^3`` for ``0 <= u <= 1``, 0 beyond (``u >= 0``)."""
    r = np.minimum(u, 1.0)
    r = 1.0 - r * r * r
    return r * r * r


def local_quadratic(points, s_vertices, s, lo, hi, window, samples):
    """Weighted least-squares quadratic fits of a polyline around arc lengths ``s``.

    The polyline is sampled at ``samples`` points evenly over ``[lo, hi]``
    (per evaluation point), weighted by the tricube of ``|t - s| / window``
    (plus 1e-3, so a cut window keeps its far samples).

    Returns
    -------
    value : ndarray, shape (G, 2)
        Fitted position at ``s``.
    slope : ndarray, shape (G, 2)
        Fitted derivative at ``s``, per unit of the local scale.
    scale : ndarray, shape (G,)
        ``max(s - lo, hi - s)``, the unit of the slope.
    """
    grid = np.linspace(0.0, 1.0, samples)
    t = lo[:, None] + (hi - lo)[:, None] * grid[None, :]
    x = interp(points, s_vertices, t)
    scale = np.maximum(np.maximum(s - lo, hi - s), 1e-300)
    tau = (t - s[:, None]) / scale[:, None]
    weight = tricube(np.abs(t - s[:, None]) / window) + 1e-3
    # fit relative to a point of each window: the ridge of weighted_quadratic then
    # biases nothing at the scale of the coordinates (translation invariance)
    ref = x[:, samples // 2, :]
    value, slope = weighted_quadratic(weight, tau, x[..., 0] - ref[:, 0:1], x[..., 1] - ref[:, 1:2])
    return value + ref, slope, scale


def weighted_quadratic(weight, tau, dx, dy):
    """Value and slope at ``tau = 0`` of the weighted least-squares quadratics in ``tau``.

    Row ``g`` fits ``(dx, dy)[g, k] ~ c0 + c1 tau + c2 tau^2`` with weights
    ``weight[g, k] >= 0`` (all shapes (G, K)). The normal matrix is the Hankel
    matrix of the weighted moments of ``tau``, plus a relative ``1e-12`` ridge
    (a window whose samples coincide stays defined), solved by a Cholesky
    factorisation written out for 3 x 3 (one vector operation per entry for all
    rows: numpy's batched LAPACK costs far more than the arithmetic on such small
    matrices).

    Returns
    -------
    value, slope : ndarray, shape (G, 2)
        ``(c0, c1)`` of each coordinate.
    """
    w1 = weight * tau
    w2 = w1 * tau
    m0, m1, m2 = weight.sum(axis=1), w1.sum(axis=1), w2.sum(axis=1)
    m3, m4 = np.einsum("gk,gk->g", w2, tau), np.einsum("gk,gk->g", w2, tau * tau)
    ridge = 1e-12 * (m0 + m2 + m4)
    l00 = np.sqrt(m0 + ridge)
    l10, l20 = m1 / l00, m2 / l00
    l11 = np.sqrt(m2 + ridge - l10 * l10)
    l21 = (m3 - l20 * l10) / l11
    l22 = np.sqrt(m4 + ridge - l20 * l20 - l21 * l21)
    out = []
    for d in (dx, dy):
        y0 = np.einsum("gk,gk->g", weight, d) / l00
        y1 = (np.einsum("gk,gk->g", w1, d) - l10 * y0) / l11
        y2 = (np.einsum("gk,gk->g", w2, d) - l20 * y0 - l21 * y1) / l22
        c2 = y2 / l22
        c1 = (y1 - l21 * c2) / l11
        out.append(((y0 - l10 * c1 - l20 * c2) / l00, c1))
    (x0, x1), (y0, y1) = out
    return np.column_stack((x0, y0)), np.column_stack((x1, y1))
