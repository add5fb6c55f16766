"""G1 piecewise circular arcs ("super-circles") in the plane.

Conventions (design.md section 2): y up, angles counter-clockwise from +x,
curvature ``k = dtheta/ds`` positive when turning left. Segment ``i`` starts
at node ``p_i`` with tangent angle ``theta_i`` and has chord
``p_{i+1} - p_i = l_i R(theta_i) E1(k_i l_i)``, ``E1(phi) = (sin phi/phi,
(1 - cos phi)/phi)``, evaluated through :mod:`rodopt.moments` so that straight
and near-straight arcs are exact.
"""

import json

import numpy as np

from . import _validate as V
from .errors import InputError
from .moments import rotated_moments

__all__ = ["ArcSpline", "node_angles", "chords"]


def node_angles(lengths, curvatures, theta0):
    """Tangent angles at the N+1 nodes, ``theta_i = theta0 + sum_{j<i} k_j l_j``.

    Returns
    -------
    ndarray, shape (N+1,), radians.
    """
    out = np.empty(len(lengths) + 1)
    out[0] = theta0
    np.cumsum(curvatures * lengths, out=out[1:])
    out[1:] += theta0
    return out


def chords(lengths, angles):
    """Chord vectors of the arcs joining consecutive node angles.

    Parameters
    ----------
    lengths : ndarray, shape (N,)
        Arc lengths.
    angles : ndarray, shape (N+1,)
        Node tangent angles; arc ``i`` turns by ``angles[i+1] - angles[i]``.

    Returns
    -------
    ndarray, shape (N, 2)
    """
    (p0, q0), = rotated_moments(angles[:-1], np.diff(angles), 0)
    return np.column_stack((lengths * q0, lengths * p0))


class ArcSpline:
    """A G1 chain of N circular arcs, clamped at ``origin`` with tangent ``theta0``.

    Parameters
    ----------
    lengths : array_like, shape (N,)
        Arc lengths, positive (length units).
    curvatures : array_like, shape (N,)
        Signed curvatures (1/length), zero for a straight arc.
    theta0 : float, optional
        Tangent angle at the first node (radians, counter-clockwise from +x).
    origin : array_like, shape (2,), optional
        Position of the first node.

    Notes
    -----
    Instances are immutable: the arrays exposed as attributes are read-only
    copies. Equality compares all four fields exactly.
    """

    __slots__ = ("_lengths", "_curvatures", "_theta0", "_origin", "_nodes", "_angles")

    def __init__(self, lengths, curvatures, theta0=0.0, origin=(0.0, 0.0)):
        lengths = V.real_array("lengths", lengths, min_size=1, positive=True)
        curvatures = V.real_array("curvatures", curvatures)
        if curvatures.shape != lengths.shape:
            raise InputError(
                f"curvatures: expected shape {lengths.shape} to match lengths, got {curvatures.shape}")
        self._theta0 = V.real_scalar("theta0", theta0)
        origin = V.point2("origin", origin)
        for arr in (lengths, curvatures, origin):
            arr.flags.writeable = False
        self._lengths, self._curvatures, self._origin = lengths, curvatures, origin
        self._nodes = None
        self._angles = None

    # -- constructors -----------------------------------------------------
    @classmethod
    def from_angles(cls, lengths, angles, origin=(0.0, 0.0)):
        """Build from arc lengths and the N+1 node tangent angles."""
        lengths = V.real_array("lengths", lengths, min_size=1, positive=True)
        angles = V.real_array("angles", angles, shape=(lengths.size + 1,))
        return cls(lengths, np.diff(angles) / lengths, angles[0], origin)

    @classmethod
    def from_dict(cls, data):
        """Inverse of :meth:`to_dict`."""
        if not isinstance(data, dict):
            raise InputError(f"spline: expected a dict, got {type(data).__name__}")
        missing = [k for k in ("lengths", "curvatures") if k not in data]
        if missing:
            raise InputError(f"spline: missing field {missing[0]!r}")
        return cls(data["lengths"], data["curvatures"], data.get("theta0", 0.0),
                   data.get("origin", (0.0, 0.0)))

    @classmethod
    def from_json(cls, text):
        """Inverse of :meth:`to_json`."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"spline: invalid JSON ({exc})") from None
        return cls.from_dict(data)

    # -- fields -----------------------------------------------------------
    @property
    def lengths(self):
        """ndarray, shape (N,): arc lengths."""
        return self._lengths

    @property
    def curvatures(self):
        """ndarray, shape (N,): signed curvatures."""
        return self._curvatures

    @property
    def theta0(self):
        """float: tangent angle at the clamp (radians)."""
        return self._theta0

    @property
    def origin(self):
        """ndarray, shape (2,): clamp position."""
        return self._origin

    @property
    def n_segments(self):
        """int: number of arcs N."""
        return self._lengths.size

    @property
    def length(self):
        """float: total arc length L."""
        return float(self._lengths.sum())

    @property
    def turning(self):
        """ndarray, shape (N,): turning angle ``k_i l_i`` of each arc."""
        return self._curvatures * self._lengths

    def arclengths(self):
        """ndarray, shape (N+1,): arc length ``s_i`` at each node."""
        out = np.zeros(self.n_segments + 1)
        np.cumsum(self._lengths, out=out[1:])
        return out

    # -- geometry ---------------------------------------------------------
    def angles(self):
        """ndarray, shape (N+1,): tangent angle at each node (radians)."""
        if self._angles is None:
            angles = node_angles(self._lengths, self._curvatures, self._theta0)
            angles.flags.writeable = False
            self._angles = angles
        return self._angles

    def nodes(self):
        """ndarray, shape (N+1, 2): node positions."""
        if self._nodes is None:
            nodes = np.empty((self.n_segments + 1, 2))
            nodes[0] = self._origin
            np.cumsum(chords(self._lengths, self.angles()), axis=0, out=nodes[1:])
            nodes[1:] += self._origin
            nodes.flags.writeable = False
            self._nodes = nodes
        return self._nodes

    def evaluate(self, s):
        """Points and tangent angles at arc lengths ``s``.

        Parameters
        ----------
        s : array_like, shape (M,)
            Arc lengths in ``[0, L]``.

        Returns
        -------
        points : ndarray, shape (M, 2)
        angles : ndarray, shape (M,)
        """
        s = V.real_array("s", s)
        total = self.length
        if s.size and (s.min() < -1e-12 * total or s.max() > total * (1 + 1e-12)):
            raise InputError(f"s: expected values in [0, {total}], got range [{s.min()}, {s.max()}]")
        s = np.clip(s, 0.0, total)
        starts = self.arclengths()
        seg = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, self.n_segments - 1)
        u = s - starts[seg]
        theta = self.angles()[seg]
        (p0, q0), = rotated_moments(theta, self._curvatures[seg] * u, 0)
        points = self.nodes()[seg] + np.column_stack((u * q0, u * p0))
        return points, theta + self._curvatures[seg] * u

    def sample(self, n):
        """``n`` points evenly spaced in arc length, ends included.

        Returns
        -------
        ndarray, shape (n, 2)
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            raise InputError(f"n: expected an integer >= 2, got {n!r}")
        return self.evaluate(np.linspace(0.0, self.length, int(n)))[0]

    # -- I/O --------------------------------------------------------------
    def to_dict(self):
        """Plain-Python representation (lists and floats), JSON-ready."""
        return {
            "lengths": self._lengths.tolist(),
            "curvatures": self._curvatures.tolist(),
            "theta0": self._theta0,
            "origin": self._origin.tolist(),
        }

    def to_json(self, **kwargs):
        """JSON text; floats are written with round-trip precision."""
        return json.dumps(self.to_dict(), **kwargs)

    def with_curvatures(self, curvatures):
        """Same lengths, clamp and origin with other curvatures."""
        return ArcSpline(self._lengths, curvatures, self._theta0, self._origin)

    def __eq__(self, other):
        if not isinstance(other, ArcSpline):
            return NotImplemented
        return (self._theta0 == other._theta0
                and np.array_equal(self._lengths, other._lengths)
                and np.array_equal(self._curvatures, other._curvatures)
                and np.array_equal(self._origin, other._origin))

    __hash__ = None

    def __repr__(self):
        return (f"ArcSpline(N={self.n_segments}, length={self.length:.6g}, "
                f"theta0={self._theta0:.6g}, origin=({self._origin[0]:.6g}, {self._origin[1]:.6g}))")
