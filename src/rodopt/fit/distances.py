r"""Distances between an arc spline and a sketch polyline (used by :mod:`rodopt.fit.arcs`).

All functions are vectorised numpy and cost O(number of pairs evaluated).

Distance to one arc
    An arc starts at ``a`` with tangent angle ``theta``, turns by ``phi`` over
    length ``l`` (curvature ``k = phi / l``). In the arc's frame (origin ``a``,
    x along the tangent) a point ``(x, y)`` projects onto the arc's circle at
    turning ``psi = atan2(k x, 1 - k y)``; the projection lies on the arc when
    ``psi`` (taken on the arc's side modulo 2 pi) is within ``[0, phi]``, and
    then the distance is ``|k (x^2 + y^2) - 2 y| / (sqrt((k x)^2 + (k y - 1)^2) + 1)``,
    a form free of cancellation that tends to ``|y|`` as ``k -> 0``. Otherwise
    the nearest point is an end of the arc.

Localized Hausdorff distance
    Each part of the sketch is compared with the arcs fitted to it and their
    neighbours only, and each arc with the stretch of sketch between the gates
    of its neighbours. This is an upper bound on the plain Hausdorff distance,
    and it is the right measure for sketches that pass close to themselves
    (loops, spirals): a spline that cut across to another turn of the sketch
    is not following it.
"""

import numpy as np

from ..moments import rotated_moments

__all__ = ["arc_distance", "segment_distance", "arc_points", "localized_hausdorff"]


def arc_points(start, theta, phi, length, u):
    """Points at fractions ``u`` of arcs.

    Parameters
    ----------
    start : ndarray, shape (..., 2)
    theta, phi, length, u : ndarray, broadcastable to ``start.shape[:-1]``

    Returns
    -------
    ndarray, shape (..., 2)
    """
    (p0, q0), = rotated_moments(theta, u * phi, 0)
    ul = u * length
    return start + np.stack((ul * q0, ul * p0), axis=-1)


def arc_distance(q, start, theta, phi, length, end=None, cos_sin=None):
    """Distance from points ``q`` to arcs, and the footpoint fraction.

    Parameters
    ----------
    q, start : ndarray, shape (..., 2)
    theta, phi, length : ndarray, shape (...)
        Start angle, turning (|phi| < 2 pi) and length (> 0) of each arc.
    end : ndarray, shape (..., 2), optional
        The arcs' end points, when known (else computed from the moments).
    cos_sin : (ndarray, ndarray), optional
        ``cos(theta), sin(theta)``, when known.

    Returns
    -------
    dist : ndarray, shape (...)
    u : ndarray, shape (...)
        Fraction of the arc length at the nearest point, in [0, 1].
    """
    d = q - start
    c, s = (np.cos(theta), np.sin(theta)) if cos_sin is None else cos_sin
    x = c * d[..., 0] + s * d[..., 1]
    y = -s * d[..., 0] + c * d[..., 1]
    k = phi / length
    psi = np.arctan2(k * x, 1.0 - k * y)
    two_pi = 2.0 * np.pi
    side = np.where(phi >= 0, np.mod(psi, two_pi), -np.mod(-psi, two_pi))
    # below |phi| = 1e-12 the arc is straight to 1e-12 of its length, and side / phi
    # would overflow for subnormal phi (found by the fuzz test)
    straight = np.abs(phi) < 1e-12
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        u = np.where(straight, x / length, side / np.where(straight, 1.0, phi))
    on = (u >= 0.0) & (u <= 1.0)
    radial = np.abs(k * (x * x + y * y) - 2.0 * y) / (np.sqrt((k * x) ** 2 + (k * y - 1.0) ** 2) + 1.0)
    if end is None:
        end = arc_points(start, theta, phi, length, np.ones_like(k))
    d0 = np.hypot(d[..., 0], d[..., 1])
    d1 = np.hypot(q[..., 0] - end[..., 0], q[..., 1] - end[..., 1])
    dist = np.where(on, radial, np.minimum(d0, d1))
    u = np.where(on, u, np.where(d0 <= d1, 0.0, 1.0))
    return dist, u


def segment_distance(q, a, b):
    """Distance from points ``q`` (..., 2) to segments ``[a, b]`` (..., 2)."""
    return _segment_distance(q[..., 0], q[..., 1], a[..., 0], a[..., 1], b[..., 0], b[..., 1])


def _segment_distance(qx, qy, ax, ay, bx, by):
    """:func:`segment_distance` on coordinate arrays (broadcast; contiguous, so fast)."""
    abx, aby = bx - ax, by - ay
    aqx, aqy = qx - ax, qy - ay
    den = abx * abx + aby * aby
    t = np.clip((aqx * abx + aqy * aby) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    return np.hypot(aqx - t * abx, aqy - t * aby)


def _windows(gate_s, sketch_s, n_arcs, reach):
    """Index ranges ``[lo, hi)`` of sketch segments between gates ``i - reach`` and ``i + 1 + reach``."""
    i = np.arange(n_arcs)
    s_lo = gate_s[np.clip(i - reach, 0, n_arcs)]
    s_hi = gate_s[np.clip(i + 1 + reach, 0, n_arcs)]
    m = sketch_s.size
    lo = np.clip(np.searchsorted(sketch_s, s_lo, side="right") - 1, 0, m - 2)
    hi = np.clip(np.searchsorted(sketch_s, s_hi, side="left"), lo + 1, m - 1)
    return lo, hi


def localized_hausdorff(spline, sketch_points, sketch_s, gate_s, *, per_arc=16, reach=1,
                        chunk=2_000_000):
    """Two-sided distance between a fitted spline and the sketch it was fitted to.

    Parameters
    ----------
    spline : ArcSpline
        N arcs; arc ``i`` was fitted to the sketch between gates ``i`` and ``i+1``.
    sketch_points : ndarray, shape (M, 2)
        The sketch polyline.
    sketch_s : ndarray, shape (M,)
        Arc length of the polyline at its vertices (increasing).
    gate_s : ndarray, shape (N+1,)
        Arc length along the sketch of each gate.
    per_arc : int
        Samples per arc and per gate interval.
    reach : int
        How many neighbouring arcs / gate intervals are searched on each side.
    chunk : int
        Largest number of point-segment pairs evaluated at once (memory bound).

    Returns
    -------
    max_dist : float
        Largest distance in either direction.
    rms_sketch : float
        Root mean square distance from the sketch (sampled evenly in arc length)
        to the spline.
    """
    n = spline.n_segments
    theta = spline.angles()
    phi = np.diff(theta)
    lengths = spline.lengths
    nodes = spline.nodes()

    # sketch -> spline: even samples of the sketch plus its vertices
    frac = (np.arange(per_arc) + 0.5) / per_arc
    even_s = (gate_s[:-1, None] + frac[None, :] * np.diff(gate_s)[:, None]).ravel()
    q_s = np.concatenate((even_s, sketch_s))
    idx = np.clip(np.searchsorted(sketch_s, q_s, side="right") - 1, 0, sketch_s.size - 2)
    seg = sketch_s[idx + 1] - sketch_s[idx]
    t = np.clip((q_s - sketch_s[idx]) / seg, 0.0, 1.0)[:, None]
    q = sketch_points[idx] * (1.0 - t) + sketch_points[idx + 1] * t
    owner = np.clip(np.searchsorted(gate_s, q_s, side="right") - 1, 0, n - 1)
    best = np.full(q_s.size, np.inf)
    cos, sin = np.cos(theta[:-1]), np.sin(theta[:-1])     # per arc, not per point
    for shift in range(-reach, reach + 1):
        j = np.clip(owner + shift, 0, n - 1)
        dist, _ = arc_distance(q, nodes[j], theta[j], phi[j], lengths[j], end=nodes[j + 1],
                               cos_sin=(cos[j], sin[j]))
        best = np.minimum(best, dist)
    rms_sketch = float(np.sqrt(np.mean(best[:even_s.size] ** 2)))
    to_spline = float(best.max())

    # spline -> sketch: samples on every arc against the nearby sketch segments
    u = np.linspace(0.0, 1.0, per_arc + 1)
    pts = arc_points(nodes[:-1, None, :], theta[:-1, None], phi[:, None], lengths[:, None],
                     u[None, :])
    px, py = np.ascontiguousarray(pts[..., 0]), np.ascontiguousarray(pts[..., 1])
    xs = np.ascontiguousarray(sketch_points[:, 0])
    ys = np.ascontiguousarray(sketch_points[:, 1])
    lo, hi = _windows(gate_s, sketch_s, n, reach)
    width = int((hi - lo).max())
    to_sketch = 0.0
    rows = max(1, chunk // max(1, width * (per_arc + 1)))
    for start in range(0, n, rows):
        sl = slice(start, min(n, start + rows))
        k = lo[sl, None] + np.arange(width)[None, :]
        valid = k < hi[sl, None]
        k = np.where(valid, k, lo[sl, None])
        ax, ay = xs[k][:, None, :], ys[k][:, None, :]
        bx, by = xs[k + 1][:, None, :], ys[k + 1][:, None, :]
        dist = _segment_distance(px[sl, :, None], py[sl, :, None], ax, ay, bx, by)
        dist = np.where(valid[:, None, :], dist, np.inf).min(axis=2)
        to_sketch = max(to_sketch, float(dist.max()))
    return max(to_spline, to_sketch), rms_sketch
