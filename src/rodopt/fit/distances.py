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

__all__ = ["arc_distance", "segment_distance", "arc_points", "localized_hausdorff"]


def arc_points(start, theta, phi, length, u):
    """Points at fractions ``u`` of arcs.

    The chord to fraction ``u`` has length ``u l sin(h) / h`` and direction
    ``theta + h``, ``h = u phi / 2`` (exact, and accurate for every ``h``).

    Parameters
    ----------
    start : ndarray, shape (..., 2)
    theta, phi, length, u : ndarray, broadcastable to ``start.shape[:-1]``

    Returns
    -------
    ndarray, shape (..., 2)
    """
    half = 0.5 * (u * phi)
    chord = u * length * _sinc(half)
    angle = theta + half
    return start + np.stack((chord * np.cos(angle), chord * np.sin(angle)), axis=-1)


def _sinc(h):
    """``sin(h) / h``, 1 at 0."""
    h = np.asarray(h, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(h == 0.0, 1.0, np.sin(h) / h)


def arc_distance(q, start, theta, phi, length, end=None, cos_sin=None):
    """Distance from points ``q`` to arcs, and the footpoint fraction.

    Parameters
    ----------
    q, start : ndarray, shape (..., 2)
    theta, phi, length : ndarray, shape (...)
        Start angle, turning (|phi| < 2 pi) and length (> 0) of each arc.
    end : ndarray, shape (..., 2), optional
        The arcs' end points, when known (else computed by :func:`arc_points`).
    cos_sin : (ndarray, ndarray), optional
        ``cos(theta), sin(theta)``, when known.

    Returns
    -------
    dist : ndarray, shape (...)
    u : ndarray, shape (...)
        Fraction of the arc length at the nearest point, in [0, 1].
    """
    c, s = (np.cos(theta), np.sin(theta)) if cos_sin is None else cos_sin
    if end is None:
        end = arc_points(start, theta, phi, length, np.ones_like(phi / length))
    qx, qy, ex, ey = q[..., 0], q[..., 1], end[..., 0], end[..., 1]
    dx, dy = qx - start[..., 0], qy - start[..., 1]
    x = c * dx + s * dy
    y = c * dy - s * dx
    k = phi / length
    psi = np.arctan2(k * x, 1.0 - k * y)
    # the turning from the start to the projection, on the arc's side, modulo 2 pi
    side = np.mod(np.where(phi >= 0, psi, -psi), 2.0 * np.pi)
    # below |phi| = 1e-12 the arc is straight to 1e-12 of its length, and side / phi
    # would overflow for subnormal phi (found by the fuzz test)
    straight = np.abs(phi) < 1e-12
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        u = np.where(straight, x / length, side / np.where(straight, 1.0, np.abs(phi)))
    on = (u >= 0.0) & (u <= 1.0)
    d0 = dx * dx + dy * dy
    d1 = (qx - ex) ** 2 + (qy - ey) ** 2
    dist = np.where(on, _radial(x, y, k), np.sqrt(np.minimum(d0, d1)))
    return dist, np.where(on, u, np.where(d0 <= d1, 0.0, 1.0))


def _radial(x, y, k):
    """Distance from ``(x, y)`` (arc frame) to the arc's circle, free of cancellation."""
    return np.abs(k * (x * x + y * y) - 2.0 * y) / (np.sqrt((k * x) ** 2 + (k * y - 1.0) ** 2) + 1.0)


class _Arcs:
    """Per-arc constants of a spline for :meth:`distance` (computed once, gathered per pair)."""

    def __init__(self, nodes, theta, phi, lengths):
        self.ax, self.ay = nodes[:-1, 0], nodes[:-1, 1]
        self.ex, self.ey = nodes[1:, 0], nodes[1:, 1]
        self.c, self.s = np.cos(theta), np.sin(theta)
        turn = np.abs(phi)
        self.sign = np.where(phi >= 0, 1.0, -1.0)
        self.k = turn / lengths
        self.lsinc = lengths * _sinc(turn)
        self.cos_turn = np.cos(turn)
        self.big = turn > np.pi
        self.full = turn >= 2.0 * np.pi      # covers its whole circle (given tangents may)

    def distance(self, qx, qy, j):
        """Distance from points ``(qx, qy)`` to arcs ``j`` (same shape; no arctangent).

        In the frame of a left-turning arc (mirrored when it turns right), the
        projection on the circle lies on the arc when it is turned by ``psi`` in
        ``[0, |phi|]`` from the start: ``x >= 0`` (``psi <= pi``) and
        ``sin(|phi| - psi) >= 0``, i.e. ``l sinc|phi| (1 - k y) - x cos|phi| >= 0``
        (which tends to ``x <= l`` on a straight arc); either one for arcs that
        turn by more than pi, and always for those that turn by a full circle or more.
        """
        dx, dy = qx - self.ax[j], qy - self.ay[j]
        c, s = self.c[j], self.s[j]
        x = c * dx + s * dy
        y = self.sign[j] * (c * dy - s * dx)
        k = self.k[j]
        ahead = x >= 0.0
        before_end = self.lsinc[j] * (1.0 - k * y) >= x * self.cos_turn[j]
        on = np.where(self.big[j], ahead | before_end | self.full[j], ahead & before_end)
        d2 = np.minimum(dx * dx + dy * dy, (qx - self.ex[j]) ** 2 + (qy - self.ey[j]) ** 2)
        return np.where(on, _radial(x, y, k), np.sqrt(d2))


def segment_distance(q, a, b):
    """Distance from points ``q`` (..., 2) to segments ``[a, b]`` (..., 2)."""
    abx, aby = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    den = abx * abx + aby * aby
    inv = 1.0 / np.where(den > 0, den, 1.0)
    return np.sqrt(_segment_distance2(q[..., 0], q[..., 1], a[..., 0], a[..., 1], abx, aby, inv))


def _segment_distance2(qx, qy, ax, ay, abx, aby, inv):
    """Squared distance to segments from ``a`` along ``ab`` (``inv = 1 / |ab|^2``; broadcast)."""
    dx, dy = qx - ax, qy - ay
    t = (dx * abx + dy * aby) * inv
    np.clip(t, 0.0, 1.0, out=t)
    dx -= t * abx
    dy -= t * aby
    dx *= dx
    dy *= dy
    dx += dy
    return dx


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
    arcs = _Arcs(nodes, theta[:-1], phi, lengths)
    xs, ys = sketch_points[:, 0], sketch_points[:, 1]

    # sketch -> spline: even samples of the sketch plus its vertices, against the
    # arc fitted to each, then its neighbours where they may be nearer: no point of
    # an arc is farther than half its length from its chord's midpoint, so a
    # neighbour is evaluated only where that bound is below the distance found (the
    # same minimum as evaluating all of them, for a few per cent of the pairs)
    frac = (np.arange(per_arc) + 0.5) / per_arc
    even_s = (gate_s[:-1, None] + frac[None, :] * np.diff(gate_s)[:, None]).ravel()
    q_s = np.concatenate((even_s, sketch_s))
    idx = np.searchsorted(sketch_s[1:-1], q_s, side="right")      # segment, in [0, M - 2]
    t = np.minimum(np.maximum((q_s - sketch_s[idx]) / (sketch_s[idx + 1] - sketch_s[idx]), 0.0), 1.0)
    qx = xs[idx] * (1.0 - t) + xs[idx + 1] * t
    qy = ys[idx] * (1.0 - t) + ys[idx + 1] * t
    owner = np.searchsorted(gate_s[1:-1], q_s, side="right")        # arc, in [0, N - 1]
    best = arcs.distance(qx, qy, owner)
    mx, my = 0.5 * (arcs.ax + arcs.ex), 0.5 * (arcs.ay + arcs.ey)
    radius = (0.5 + 1e-9) * lengths
    for shift in range(-reach, reach + 1):
        j = np.minimum(np.maximum(owner + shift, 0), n - 1)
        below = np.hypot(qx - mx[j], qy - my[j]) - radius[j]
        sel = np.flatnonzero((below < best) & (j != owner))
        if sel.size:
            best[sel] = np.minimum(best[sel], arcs.distance(qx[sel], qy[sel], j[sel]))
    rms_sketch = float(np.sqrt(np.mean(best[:even_s.size] ** 2)))
    to_spline = float(best.max())

    # spline -> sketch: the largest over samples on every arc of the distance to the
    # sketch segments of the arc's window (squared distances). Upper bounds first: the
    # distance to the segment at the sample's own arc length; the whole window then
    # only for the samples of largest bound, and for any whose bound exceeds the
    # largest exact distance found (no other sample can hold the maximum), so the
    # value is the full search's, at a fraction of its pairs.
    samples = per_arc + 1
    u = np.linspace(0.0, 1.0, samples)
    pts = arc_points(nodes[:-1, None, :], theta[:-1, None], phi[:, None], lengths[:, None],
                     u[None, :])
    px, py = pts[..., 0].ravel(), pts[..., 1].ravel()
    abx, aby = np.diff(xs), np.diff(ys)
    den = abx * abx + aby * aby
    inv = 1.0 / np.where(den > 0, den, 1.0)
    lo, hi = _windows(gate_s, sketch_s, n, reach)
    lo_p, hi_p = np.repeat(lo, samples), np.repeat(hi, samples)
    at = (gate_s[:-1, None] + u[None, :] * np.diff(gate_s)[:, None]).ravel()
    own = np.minimum(np.maximum(np.searchsorted(sketch_s[1:-1], at, side="right"), lo_p), hi_p - 1)

    def to_segments(sel, k):
        return _segment_distance2(px[sel], py[sel], xs[k], ys[k], abx[k], aby[k], inv[k])

    width = int((hi - lo).max())

    def exact(sel):
        k = lo_p[sel, None] + np.arange(width)[None, :]
        k = np.where(k < hi_p[sel, None], k, lo_p[sel, None])
        return to_segments(sel[:, None], k).min(axis=1)

    bound = to_segments(slice(None), own)
    top = np.argpartition(bound, -32)[-32:] if bound.size > 32 else np.arange(bound.size)
    worst = float(exact(top).max())
    rows = max(1, chunk // max(1, width))
    above = np.flatnonzero(bound > worst)
    for start in range(0, above.size, rows):
        worst = max(worst, float(exact(above[start:start + rows]).max()))
    return max(to_spline, float(np.sqrt(worst))), rms_sketch
