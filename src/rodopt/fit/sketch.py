r"""Polyline analysis for the arc fit: arc length, noise, gates, tangents, corners.

A sketch is a polyline ``(M, 2)`` in the plane, y up, as drawn (dense or
coarse, possibly noisy or integer-quantised). :class:`Sketch` parametrises it
by arc length and provides what :func:`rodopt.fit_arcs` needs from it:

* **noise**: estimated from cubic fits to runs of five vertices
  (:func:`estimate_noise`); noisy input (:func:`is_noisy`) is smoothed before
  it is parametrised, since its raw arc length is inflated by the zig-zag;
* **gates** evenly spaced in arc length, with positions and tangents from a
  local weighted quadratic fit (tricube weights over a window of half-width
  ``window`` in arc length, :func:`default_window`; the polyline is integrated
  continuously, so coarse polylines are handled as well as dense ones);
* **turning** unwrapped along the curve (against the directions of chords half
  a window long), so sketches that turn by more than pi (spirals, loops)
  keep their winding;
* **corners**: vertices where the direction turns by more than ``corner_angle``
  within one window (cusps, sharp zig-zags). A G1 spline cannot follow them:
  they are reported, no tangent window straddles one (the tangents on either
  side are estimated from that side only), and by default each gets two gates
  on its vertex with the incoming and the outgoing tangent, so the fit turns
  the corner on one short arc (as short as the length bounds allow: with
  ``max_curvature`` the corner is rounded at that curvature).
"""

import math

import numpy as np

from .. import _validate as V
from ..errors import InputError
from .quadratic import interp, local_quadratic, tricube, weighted_quadratic

__all__ = [
    "decimate",
    "check_tangent_directions",
    "DEFAULT_CORNER_ANGLE",
    "Sketch",
    "clean_polyline",
    "default_window",
    "estimate_noise",
    "is_noisy",
]

#: Default threshold (radians) of the direction change within one window
#: above which a vertex is reported as a corner: 100 degrees.
DEFAULT_CORNER_ANGLE = math.radians(100.0)
# fewest samples of the polyline per tangent window
_WINDOW_SAMPLES = 33
# median direction change per vertex below which a polyline counts as dense
_DENSE_TURN = 0.05


def clean_polyline(points, name="points"):
    """Validate a polyline and return it with its arc-length parametrisation.

    Parameters
    ----------
    points : array_like, shape (M, 2)
        At least two points, finite, no two consecutive points equal.
    name : str
        Field name used in error messages.

    Returns
    -------
    points : ndarray, shape (M, 2)
    s : ndarray, shape (M,)
        Cumulative chord length, ``s[0] = 0``.

    Raises
    ------
    InputError
        Fewer than two points, non-finite values, a zero-length sketch, or
        repeated consecutive points (the message names the indices).
    """
    pts = V.real_array(name, points, ndim=2, shape=(None, 2), min_size=2)
    span = float(np.max(np.abs(pts)))
    if span > 1e150:
        raise InputError(f"{name}: expected coordinates within 1e150 (float64 squares them), "
                         f"got {span:.3g}; give the sketch in other units")
    seg = np.hypot(*np.diff(pts, axis=0).T)
    if not seg.any():
        raise InputError(f"{name}: expected a sketch of positive length, got a zero-length "
                         f"sketch (all {pts.shape[0]} points equal {tuple(pts[0].tolist())})")
    if (seg == 0).any():
        i = int(np.argmax(seg == 0))
        raise InputError(f"{name}: expected distinct consecutive points, got the repeated point "
                         f"{tuple(pts[i].tolist())} at indices {i} and {i + 1}; remove duplicates")
    near = seg < 1e-14 * float(seg.sum())
    if near.any():
        i = int(np.argmax(near))
        raise InputError(f"{name}: expected distinct consecutive points, got points {i} and "
                         f"{i + 1} {seg[i]:.3g} apart, below 1e-14 of the sketch length "
                         f"{float(seg.sum()):.3g} (float64 cannot tell them apart in the fit); "
                         "remove near-duplicates")
    s = np.zeros(pts.shape[0])
    np.cumsum(seg, out=s[1:])
    return pts, s


def estimate_noise(points, s):
    """Robust estimate of the noise (length units) on the vertices of a polyline.

    A cubic in arc length is fitted by least squares to every run of five
    consecutive vertices; the estimate is the median over runs of the residual
    RMS (one degree of freedom per coordinate), times 1.8, calibrated on
    Gaussian noise on a densely sampled circle (the median of so few degrees of
    freedom, and the noise in the arc-length parameter itself, both bias it
    low). Smooth dense curves give nearly 0, integer-quantised ones about 0.4,
    coarse polylines some of their curvature variation.

    Parameters
    ----------
    points : ndarray, shape (M, 2)
    s : ndarray, shape (M,)
        Arc length at the vertices.

    Returns
    -------
    float
        0 when there are fewer than five vertices.
    """
    m = points.shape[0]
    if m < 5:
        return 0.0
    idx = np.arange(m - 4)[:, None] + np.arange(5)[None, :]
    t = s[idx] - s[idx[:, 2:3]]
    scale = np.maximum(t[:, 4], -t[:, 0])      # s increases along the run
    keep = scale > 0           # a run of repeated vertices (a subsample of one) has none
    if not keep.any():
        return 0.0
    idx, t = idx[keep], t[keep] / scale[keep, None]
    # the residual of a cubic through five points is their projection on the one
    # vector orthogonal to all cubics: the weights of the fourth divided difference,
    # w_k = 1 / prod_{j != k} (t_k - t_j), |w_k| in [1/16, 1e56] for t in [-1, 1]
    # (no normal equations to solve, none singular)
    gap = t[:, :, None] - t[:, None, :]
    gap[:, np.arange(5), np.arange(5)] = 1.0
    # equal parameters are equal points (a subsample that went back and forth): a
    # cubic then passes through the run's four distinct points, residual 0
    repeated = np.zeros(t.shape[0], bool)
    if not np.all(np.diff(s) > 0):
        repeated = (gap == 0.0).any(axis=(1, 2))
        gap[repeated] = 1.0
    w = 1.0 / (gap[:, :, 0] * gap[:, :, 1] * gap[:, :, 2] * gap[:, :, 3] * gap[:, :, 4])
    x = points[idx] - points[idx[:, 2:3]]      # relative to the run's middle vertex
    wx = np.einsum("gk,gkd->gd", w, x)
    rss = np.einsum("gd,gd->g", wx, wx) / np.einsum("gk,gk->g", w, w)
    rss[repeated] = 0.0
    return 1.8 * float(np.median(np.sqrt(rss / 2.0)))


def is_noisy(points, s, noise, spacing):
    """Whether the vertices carry measurement noise (rather than being a clean or coarse sampling).

    Never for fewer than 20 vertices (the median over so few runs does not
    ignore a corner). Otherwise true when ``noise > 0.3 spacing``, or when
    ``noise > 0.02 spacing`` and the noise is white: :func:`estimate_noise` of every other vertex is less than
    1.5 times that of all vertices. White noise does not depend on the
    sampling, whereas the part of the estimate that comes from the curve's
    shape grows like ``spacing^4``; coarse drawn polylines (for example the
    Quick, Draw! strokes) grow by 2 to 5 times.
    """
    if points.shape[0] < 20:   # too few runs for the median to ignore corners
        return False
    if noise > 0.3 * spacing:
        return True
    if noise <= 0.02 * spacing:
        return False
    sub = []
    for start in (0, 1):
        p = points[start::2]
        sub.append(estimate_noise(p, np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))))))
    return 0.5 * (sub[0] + sub[1]) < 1.5 * noise


def default_window(spacing, noise, noisy):
    """Default tangent window half-width for a polyline.

    Clean or coarse polylines get ``1.5 spacing``: the tangent follows the
    directions of the neighbouring segments. Noisy ones (:func:`is_noisy`) get
    ``max(1.5 spacing, 20 (noise^2 spacing)^(1/3))``, which makes the
    least-squares slope's standard deviation about 0.015 rad (a slope fitted
    over ``2 w / spacing`` points with noise ``sigma`` has deviation
    ``~ sigma sqrt(spacing) / (0.8 w^1.5)``, doubled for the tricube weights
    and the quadratic term).

    Parameters
    ----------
    spacing : float
        Median distance between consecutive vertices.
    noise : float
        Noise estimate (:func:`estimate_noise`).
    noisy : bool
        Result of :func:`is_noisy`.
    """
    if not noisy:
        return 1.5 * spacing
    return max(1.5 * spacing, 20.0 * (noise * noise * spacing) ** (1.0 / 3.0))


def _wrap(angle):
    return np.angle(np.exp(1j * angle))


def _window_samples(window, spacing):
    """Polyline samples per window: several per vertex, so no vertex is skipped."""
    return int(np.clip(2 * math.ceil(4.0 * window / spacing) + 1,
                       _WINDOW_SAMPLES, 4 * _WINDOW_SAMPLES + 1))


class Sketch:
    """A drawn polyline parametrised by arc length, ready for gate sampling.

    Parameters
    ----------
    points : array_like, shape (M, 2)
        The polyline, y up (see :func:`clean_polyline` for the checks).
    window : float or None
        Half-width (length units) of the tangent-estimation window. Default:
        :func:`default_window` of the median segment length and the estimated
        noise (:func:`estimate_noise`), so dense noisy or pixel-quantised
        input is smoothed over many vertices and clean input hardly at all.
    corner_angle : float or None
        Corner threshold in radians, in (0, pi]; None disables corner detection.
    denoise : bool
        Allow smoothing noisy input first (see Notes); False keeps the
        vertices as given (for gates given with their tangents).

    Notes
    -----
    When the vertices are noisy (:func:`is_noisy`), the arc length of the raw
    polyline is inflated by the noise's zig-zag (several times over when the
    noise exceeds the spacing). The vertices are then first replaced by local
    quadratic fits over :func:`default_window`, twice: parametrised by the raw
    arc length, then by the arc length of the first smoothing (nearly the
    true one). Gates, tangents and corners are taken on that smoothed
    polyline with at least the same window; errors are still measured
    against the raw one (:attr:`raw_points`).

    Attributes
    ----------
    points : ndarray, shape (K, 2)
        The working polyline (the input, or its smoothed version).
    s : ndarray, shape (K,)
        Arc length at each working vertex.
    length : float
    raw_points : ndarray, shape (M, 2)
        The input polyline.
    raw_s : ndarray, shape (M,)
    noise : float
        Estimated noise on the input vertices (:func:`estimate_noise`).
    denoised : bool
        Whether the working polyline was smoothed.
    window : float
    dense : bool
        Whether tangents are fitted through the vertices (see :meth:`local_fit`).
    corners : list of dict
        One per corner: ``index`` (input vertex), ``point`` (x, y), ``s`` (arc
        length), ``angle`` (signed direction change within the window, radians).
    """

    def __init__(self, points, *, window=None, corner_angle=DEFAULT_CORNER_ANGLE, denoise=True):
        self.raw_points, self.raw_s = clean_polyline(points)
        if window is not None:
            window = V.real_scalar("smoothing", window, positive=True)
        if corner_angle is not None:
            corner_angle = V.real_scalar("corner_angle", corner_angle, positive=True)
            if corner_angle > math.pi:
                raise InputError(f"corner_angle: expected a value in (0, pi], got {corner_angle}")
        pts, s = self.raw_points, self.raw_s
        index = np.arange(pts.shape[0])
        w0 = 0.0
        spacing = float(np.median(np.diff(s)))
        self.noise = noise = estimate_noise(pts, s)
        self.denoised = denoise and is_noisy(pts, s, noise, spacing)
        if self.denoised:
            # Two passes: the first, parametrised by the raw (noise-inflated) arc
            # length, yields a nearly true arc length; the second smooths the raw
            # vertices again in that parameter, with a window in true length.
            raw, param = pts, s
            for _ in range(2):
                w0 = window if window is not None else default_window(spacing, noise, True)
                smooth, _, _ = local_quadratic(raw, param, param, np.maximum(param - w0, 0.0),
                                                np.minimum(param + w0, param[-1]), w0,
                                                _window_samples(w0, spacing))
                keep = np.concatenate(([True], np.hypot(*np.diff(smooth, axis=0).T)
                                       > 1e-12 * param[-1]))
                raw, smooth, index = raw[keep], smooth[keep], index[keep]
                param = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(smooth, axis=0).T))))
                spacing = float(np.median(np.diff(param)))
            pts, s = smooth, param
        self.points, self.s, self.length = pts, s, float(s[-1])
        self._raw_at = self.raw_s[index]
        # after smoothing the residual noise is correlated over the smoothing
        # window, invisible to estimate_noise: never use a smaller window
        self.window = window if window is not None else max(1.5 * spacing, w0)
        self._samples = _window_samples(self.window, spacing)
        # dense polylines (smoothed ones included) are fitted through their
        # vertices: their chords' own direction errors then do not enter
        d = np.diff(pts, axis=0)
        heading = np.arctan2(d[:, 1], d[:, 0])
        self.dense = bool(self.denoised or (pts.shape[0] >= 8 and float(
            np.median(np.abs(_wrap(np.diff(heading))))) < _DENSE_TURN))
        # reference heading for unwrapping: chords of half a window, robust to noise
        count = min(math.ceil(2.0 * self.length / self.window) + 1, 4 * len(pts) + 200000)  # fuzz
        grid = np.linspace(0.0, self.length, max(2, count))
        d = np.diff(self.at(grid), axis=0)
        chord = np.arctan2(d[:, 1], d[:, 0])
        self._grid = grid
        self._heading = chord[0] + np.concatenate(([0.0], np.cumsum(_wrap(np.diff(chord)))))
        self.corners = self._find_corners(corner_angle, index) if corner_angle is not None else []
        self._corner_s = np.array([c["s"] for c in self.corners])

    # -- polyline evaluation ------------------------------------------------
    def at(self, s):
        """Points of the working polyline at arc lengths ``s`` (any shape), clipped to [0, L]."""
        return interp(self.points, self.s, s)

    def to_raw(self, s):
        """Arc length along the raw polyline of the point at ``s`` on the working one."""
        return np.interp(s, self.s, self._raw_at)

    def raw_at(self, s):
        """Points of the raw polyline at working arc lengths ``s``."""
        return interp(self.raw_points, self.raw_s, self.to_raw(s))

    def heading(self, s, right=None):
        """Unwrapped direction of the curve at arc lengths ``s``, for unwrapping tangents.

        The direction of the chord (half a window long) containing ``s``,
        unwrapped along the curve; at a chord end the incoming chord is used,
        or the outgoing one where ``right`` (boolean, same shape) is set.
        """
        s = np.asarray(s, dtype=float)
        i = np.searchsorted(self._grid, s, side="left") - 1
        if right is not None:
            i = np.where(right, np.searchsorted(self._grid, s, side="right") - 1, i)
        return self._heading[np.clip(i, 0, self._heading.size - 1)]

    def _find_corners(self, threshold, index):
        m = self.points.shape[0]
        if m < 3:
            return []
        idx = np.arange(1, m - 1)
        here = self.points[idx]
        before = here - self.at(self.s[idx] - self.window)
        after = self.at(self.s[idx] + self.window) - here
        turn = np.arctan2(before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0],
                          np.einsum("ij,ij->i", before, after))
        order = np.argsort(-np.abs(turn), kind="stable")
        cand = [int(i) for i in order[np.abs(turn[order]) >= threshold]]
        kept = []
        for i in cand:  # strongest first; suppress weaker ones within one window
            if all(abs(self.s[idx[i]] - self.s[idx[j]]) > self.window for j in kept):
                kept.append(i)
        kept.sort()
        return [{"index": int(index[idx[i]]), "point": tuple(self.points[idx[i]].tolist()),
                 "s": float(self.s[idx[i]]), "angle": float(turn[i])} for i in kept]

    # -- gates ----------------------------------------------------------------
    def min_segments(self, split_corners=True):
        """Fewest arcs :meth:`gates` accepts: one per corner and per piece between corners."""
        return 2 * len(self.corners) + 1 if split_corners else 1

    def gate_arclengths(self, segments, split_corners=True):
        """Gate arc lengths, and which gates start the piece after a corner.

        Without corners (or ``split_corners=False``): ``segments + 1`` values
        evenly spaced over ``[0, L]``. With corners split: each corner gets
        two gates at its vertex (an arc of zero chord that turns by the
        corner's angle), and the other arcs are shared among the corner-free
        pieces in proportion to their lengths (at least one each, largest
        remainders first), evenly spaced within each piece.

        Returns
        -------
        s : ndarray, shape (N+1,)
        right : ndarray of bool, shape (N+1,)
            True for the second gate of each corner.
        corner_arcs : ndarray of int
            Index of the arc at each corner.
        """
        if not (split_corners and self.corners):
            return np.linspace(0.0, self.length, segments + 1), np.zeros(segments + 1, bool), \
                np.zeros(0, int)
        need = self.min_segments()
        if segments < need:
            raise InputError(f"segments: the sketch has {len(self.corners)} corner(s); splitting "
                             f"them needs at least {need} segments, got {segments} (or set "
                             f"FitOptions(corners='round'))")
        ends = np.concatenate(([0.0], self._corner_s, [self.length]))
        piece = np.diff(ends)
        free = segments - len(self.corners) - piece.size
        share = free * piece / piece.sum()
        count = 1 + np.floor(share).astype(int)
        extra = free - int(np.floor(share).sum())
        count[np.argsort(-(share - np.floor(share)), kind="stable")[:extra]] += 1
        s, right, corner_arcs = [], [], []
        for k, n in enumerate(count):
            s.append(np.linspace(ends[k], ends[k + 1], n + 1))
            flags = np.zeros(n + 1, bool)
            flags[0] = k > 0
            right.append(flags)
            if k + 1 < count.size:
                corner_arcs.append(sum(c.size for c in s) - 1)
        return np.concatenate(s), np.concatenate(right), np.array(corner_arcs, int)

    def local_fit(self, s, right=None):
        """Smoothed positions and unwrapped tangent angles at arc lengths ``s``.

        Each value comes from a weighted least-squares quadratic fit over
        ``[s - window, s + window]``, cut at the ends and at corners, with
        tricube weights: of the polyline as a continuous curve when it is
        coarse, of its vertices when it is dense (median direction change per
        vertex below 0.05 rad, or smoothed), where the chords' own direction
        errors would otherwise bias the one-sided fits at ends and corners.

        Parameters
        ----------
        s : ndarray, shape (G,)
        right : ndarray of bool, shape (G,), optional
            At a corner, fit the side after it (default: the side before it).

        Returns
        -------
        points : ndarray, shape (G, 2)
        angles : ndarray, shape (G,)
            Tangent angles, unwrapped consistently with the polyline's turning.
        """
        s = np.asarray(s, dtype=float)
        w = self.window
        lo = np.maximum(s - w, 0.0)
        hi = np.minimum(s + w, self.length)
        if self._corner_s.size:
            k = np.searchsorted(self._corner_s, s, side="left")
            if right is not None:
                k = np.where(right, np.searchsorted(self._corner_s, s, side="right"), k)
            prev = np.where(k > 0, self._corner_s[np.maximum(k - 1, 0)], -np.inf)
            nxt = np.where(k < self._corner_s.size,
                           self._corner_s[np.minimum(k, self._corner_s.size - 1)], np.inf)
            lo, hi = np.maximum(lo, prev), np.minimum(hi, nxt)
        if self.dense:
            points, slope, scale = self._vertex_quadratic(s, lo, hi)
        else:
            points, slope, scale = local_quadratic(self.points, self.s, s, lo, hi, w,
                                                    self._samples)
        norm = np.hypot(slope[:, 0], slope[:, 1])
        raw = np.arctan2(slope[:, 1], slope[:, 0])
        ref = self.heading(s, right)
        # a window whose fit has no direction (a reversal inside it): use the chord's
        raw = np.where(norm > 1e-6 * scale, raw, ref)
        angles = raw + 2.0 * np.pi * np.round((ref - raw) / (2.0 * np.pi))
        return points, angles

    def _vertex_quadratic(self, s, lo, hi):
        """Weighted least-squares quadratics through the vertices around each ``s``.

        Vectorised over the gates. Uses the vertices in the gate's corner-free
        piece within ``max(window, r5)`` of ``s``, ``r5`` the distance to the
        fifth nearest one, with tricube weights over 1.5 times that radius.
        Same returns as :func:`rodopt.fit.quadratic.local_quadratic`.
        """
        w = self.window
        m = self.s.size
        piece_lo = np.where(lo > s - w, lo, 0.0)
        piece_hi = np.where(hi < s + w, hi, self.length)
        if self._corner_s.size:
            k = np.searchsorted(self._corner_s, lo, side="right") - 1
            piece_lo = np.maximum(piece_lo, np.where(k >= 0, self._corner_s[np.maximum(k, 0)], 0.0))
            k = np.searchsorted(self._corner_s, hi, side="left")
            piece_hi = np.minimum(piece_hi, np.where(k < self._corner_s.size,
                                                     self._corner_s[np.minimum(k, self._corner_s.size - 1)],
                                                     self.length))
        tol = 1e-12 * self.length
        first = np.searchsorted(self.s, piece_lo - tol, side="left")
        last = np.searchsorted(self.s, piece_hi + tol, side="right")      # exclusive
        centre = np.searchsorted(self.s, s)
        reach = max(3, int(np.ceil(w / max(float(np.min(np.diff(self.s))), 1e-300))) + 1)
        reach = min(reach, m)
        idx = centre[:, None] + np.arange(-reach - 2, reach + 3)[None, :]
        valid = (idx >= first[:, None]) & (idx < last[:, None])
        idx = np.clip(idx, 0, m - 1)
        t = self.s[idx] - s[:, None]
        dist = np.where(valid, np.abs(t), np.inf)
        fifth = np.partition(dist, min(4, dist.shape[1] - 1), axis=1)[:, min(4, dist.shape[1] - 1)]
        radius = np.maximum(w, np.where(np.isfinite(fifth), fifth, dist.min(axis=1)))
        radius = np.where(np.isfinite(radius), radius, w)
        tau = t / radius[:, None]
        weight = np.where(valid, tricube(np.abs(tau) / 1.5), 0.0)
        ref = self.points[np.clip(centre, 0, m - 1)]  # relative fit, as in local_quadratic
        value, slope = weighted_quadratic(weight, tau, self.points[idx, 0] - ref[:, 0:1],
                                           self.points[idx, 1] - ref[:, 1:2])
        return value + ref, slope, radius

    def gates(self, segments, split_corners=True):
        """Gate arc lengths, positions and unwrapped tangent angles for N = ``segments``.

        Gates at a corner sit exactly on its vertex (see :meth:`gate_arclengths`).

        Returns
        -------
        s : ndarray, shape (N+1,)
        points : ndarray, shape (N+1, 2)
        angles : ndarray, shape (N+1,)
        """
        s, right, corner_arcs = self.gate_arclengths(segments, split_corners)
        points, angles = self.local_fit(s, right)
        for arc, corner in zip(corner_arcs, self.corners):
            points[arc] = points[arc + 1] = corner["point"]
        return s, points, angles


def decimate(points, max_points):
    """Block means of a raw sketch longer than ``max_points`` (ends kept): (points, counts or None)."""
    pts = V.real_array("points", points, ndim=2, shape=(None, 2), min_size=2)
    m = pts.shape[0]
    if m <= max_points:
        return pts, None
    block = -(-(m - 2) // (max_points - 2))
    inner = pts[1:-1]
    starts = np.arange(0, inner.shape[0], block)
    sums = np.add.reduceat(inner, starts, axis=0)
    sizes = np.diff(np.append(starts, inner.shape[0]))[:, None]
    out = np.vstack((pts[:1], sums / sizes, pts[-1:]))
    return out, {"points": int(m), "kept": int(out.shape[0]), "block": int(block)}


def check_tangent_directions(points, angles):
    """Given tangents must point along the stroke, from the first point to the last.

    An arc from gate i to gate i+1 leaves along ``t_i`` and arrives along
    ``t_{i+1}``, its chord half-way between: each tangent makes at most 90 degrees
    with its chord unless the arc turns by more than half a circle. Tangents
    against the stroke on most arcs (all reversed, say) would give a rod of
    almost zero length that is meaningless, so they are refused; a few arcs
    against it (swapped points) are left to the fit's length bounds.
    """
    chord = np.diff(points, axis=0)
    length = np.hypot(chord[:, 0], chord[:, 1])
    ok = length > 0
    if not ok.any():
        return
    ux, uy = np.cos(angles), np.sin(angles)
    start = (ux[:-1] * chord[:, 0] + uy[:-1] * chord[:, 1])
    end = (ux[1:] * chord[:, 0] + uy[1:] * chord[:, 1])
    against = np.flatnonzero(ok & ((start < 0) | (end < 0)))
    if 2 * against.size > int(ok.sum()):
        i = int(against[0])
        which, dot = (i, start[i]) if start[i] < 0 else (i + 1, end[i])
        angle = math.degrees(math.acos(max(-1.0, min(1.0, dot / length[i]))))
        raise InputError(
            f"tangents: the tangent at point {which} makes {angle:.0f} degrees with the chord "
            f"from point {i} to point {i + 1} (at most 90 expected); tangents must point along "
            f"the stroke, from the first point to the last ({against.size} of "
            f"{int(ok.sum())} arcs affected)")
