"""The motion of a rod: frames of node angles, clamp and energies."""

from dataclasses import dataclass, field

import numpy as np

from ..geometry import ArcSpline, chords
from ..material import Material

__all__ = ["Trajectory"]


@dataclass(frozen=True)
class Trajectory:
    """A simulated motion, sampled at every time step.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Times (s), from 0.
    angles : ndarray, shape (T, N+1)
        Node tangent angles (rad), the clamp's first.
    rates : ndarray, shape (T, N+1)
        Their time derivatives (rad/s).
    origin : ndarray, shape (T, 2)
        Clamp position (m).
    lengths, rest_curvatures : ndarray, shape (N,)
        The rod (m, 1/m).
    material : Material
    kinetic, potential : ndarray, shape (T,)
        Kinetic energy and ``E_p`` (bending plus the weight's potential
        relative to the clamp's initial height), J.
    stats : dict
        ``method``, ``solver``, ``status``, ``success``, ``iterations`` (time
        steps), ``build_time``, ``solve_time``, ``wall_time`` (s), and ``dt``,
        ``substeps`` (steps that Newton needed to split), ``damping_rate``
        (1/s), ``reference_period`` (s).
    """

    t: np.ndarray
    angles: np.ndarray
    rates: np.ndarray
    origin: np.ndarray
    lengths: np.ndarray
    rest_curvatures: np.ndarray
    material: Material
    kinetic: np.ndarray
    potential: np.ndarray
    stats: dict = field(default_factory=dict)

    def __post_init__(self):
        for name in ("t", "angles", "rates", "origin", "lengths", "rest_curvatures",
                     "kinetic", "potential"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    def __len__(self):
        return self.t.size

    @property
    def n_segments(self):
        return self.lengths.size

    def energy(self):
        """Total mechanical energy, kinetic + bending + gravity (J), shape (T,)."""
        return self.kinetic + self.potential

    def nodes(self):
        """Node positions, shape (T, N+1, 2) (m)."""
        out = np.empty((self.t.size, self.lengths.size + 1, 2))
        for k in range(self.t.size):
            out[k, 0] = self.origin[k]
            np.cumsum(chords(self.lengths, self.angles[k]), axis=0, out=out[k, 1:])
            out[k, 1:] += self.origin[k]
        return out

    def tip(self):
        """Free-end positions, shape (T, 2) (m)."""
        return self.nodes()[:, -1]

    def spline(self, k):
        """The rod's shape at frame ``k`` as an :class:`~rodopt.ArcSpline`."""
        return ArcSpline.from_angles(self.lengths, self.angles[k], self.origin[k])

    def splines(self):
        """Every frame's shape, a list of ArcSpline."""
        return [self.spline(k) for k in range(self.t.size)]

    def deviation(self, reference):
        """Largest node distance to ``reference`` (an ArcSpline), per frame, shape (T,)."""
        ref = reference.nodes()
        return np.max(np.linalg.norm(self.nodes() - ref[None], axis=2), axis=1)

    def frames(self, fps):
        """Indices of the frames nearest to ``0, 1/fps, 2/fps, ...``."""
        times = np.arange(0.0, self.t[-1] + 0.5 / fps, 1.0 / fps)
        return np.unique(np.clip(np.searchsorted(self.t, times - 1e-12), 0, self.t.size - 1))

    def save(self, path):
        """Write the frames and the rod to a compressed ``.npz`` file."""
        np.savez_compressed(
            path, t=self.t, angles=self.angles, rates=self.rates, origin=self.origin,
            nodes=self.nodes(), lengths=self.lengths, rest_curvatures=self.rest_curvatures,
            EI=self.material.EI, rhoS=self.material.rhoS, g=self.material.g,
            kinetic=self.kinetic, potential=self.potential)
