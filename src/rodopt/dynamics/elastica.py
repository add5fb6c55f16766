"""Export of an inverse-statics rod to PyElastica (a Cosserat rod that hangs in the sketch).

:func:`to_pyelastica` turns an :class:`~rodopt.statics.inverse.InverseResult`
into an :class:`ElasticaRod`: every argument of PyElastica's
``CosseratRod.straight_rod(...)`` plus its ``position`` and ``rest_kappa``,
and :meth:`ElasticaRod.script` writes a standalone script (numpy and
PyElastica only) that builds the rod, clamps it, lets it settle under gravity
and prints how far it lands from the sketch. PyElastica is imported only by
:func:`settle_in_pyelastica` and :meth:`ElasticaRod.build`, never by
``import rodopt``.

Conventions (read in PyElastica 1.0's source, ``rod/factory_function.py``,
``rod/cosserat_rod.py``, ``_rotations.py``, and checked numerically)
------------------------------------------------------------------------
* The rod lies in the plane z = 0 of PyElastica's 3-D space: rodopt's (x, y)
  are PyElastica's (x, y), gravity is ``(0, -g, 0)``.
* Directors: ``straight_rod`` sets ``d1 = normal``, ``d3 = tangent`` of each
  element (from the node positions), ``d2 = d3 x d1``. The export passes
  ``normal = (0, 0, 1)``: ``d1 = e_z`` (out of the plane) and ``d2`` lies in
  the plane, to the right of the tangent.
* ``kappa`` (shape ``(3, n_elements - 1)``, one column per interior node, the
  "Voronoi" nodes) is the rotation vector from element ``i`` to ``i + 1`` in
  the local frame, divided by the rest Voronoi length
  ``(l_i + l_{i+1}) / 2`` with ``l_i = |x_{i+1} - x_i|`` at construction.
  In-plane bending is a rotation about ``d1 = e_z``, hence row 0; rows 1 and 2
  (out-of-plane bending, twist) are zero. Sign: row 0 is positive when the rod
  turns left (counter-clockwise), the same sign as rodopt's curvature. Evidence:
  nodes on a counter-clockwise circle of curvature 2 give ``kappa[0] = +2.0008``
  (the angle between chords over the chord-based Voronoi length), rows 1 and 2
  zero; with ``normal = (0, 0, -1)`` row 0 flips to -2.0008.
* Rest curvature: PyElastica's bending couple is ``B (kappa - rest_kappa)``,
  so ``rest_kappa[0, j] * voronoi_lengths[j]`` is the stress-free turning angle
  at interior node ``j + 1``. The export sets it to the exact integral of
  rodopt's piecewise-constant ``k0`` over that node's Voronoi domain in arc
  length, ``[s_j + h/2, s_{j+1} + h/2]`` (``s_j = j h``, ``h = L / n``): the
  resampled rest angles add up to ``int k0 ds`` over ``[h/2, L - h/2]``. The
  two end half-elements carry no curvature in PyElastica: the first element is
  clamped, and at the free end the moment vanishes.
* Clamp: ``OneEndFixedBC`` fixes node 0 and the directors of element 0, so
  the clamp holds the first element along its chord on the sketch (angle
  ``theta0 + k_0 h / 2`` when the first element lies on the first arc).
* Section: ``I = pi r^4 / 4``, ``A = pi r^2``; PyElastica's bending stiffness
  about d1 is ``E I`` and its mass per length ``density * A``. The export
  picks ``E = 4 EI / (pi r^4)`` and ``density = rhoS / (pi r^2)`` so that both
  match rodopt's material exactly, for a radius ``r`` (default ``L / 100``:
  slender, so that stretching and shear, which rodopt's rod does not have,
  stay small) or a radius implied by a given density or Young's modulus.
  Shear modulus: PyElastica's default ``E / 3`` (Poisson ratio 0.5).
* Nodes: ``n_elements + 1`` points of the equilibrium evenly spaced in arc
  length; PyElastica's rest lengths are their chords, so its rod is shorter
  than ``L`` by about ``sum k^2 h^3 / 24``.
"""

import inspect
import json
import math
from dataclasses import dataclass

import numpy as np

from .. import _validate as V
from .._version import __version__
from ..errors import InputError, SolverError
from .modes import natural_frequencies
from .simulate import reference_frequency

__all__ = ["ElasticaRod", "to_pyelastica", "settle_in_pyelastica", "voronoi_rest_angles",
           "DEFAULT_RADIUS", "TIME_STEP_FACTOR"]

#: Default section radius as a fraction of the rod length.
DEFAULT_RADIUS = 0.01
#: Default time step as a fraction of ``min(h, r) / sqrt(E / density)``: the
#: axial wave crossing an element and the shear-rotation mode of a section
#: (frequency about ``2 sqrt(G / density) / r``) both limit Position Verlet.
TIME_STEP_FACTOR = 0.5


def voronoi_rest_angles(lengths, rest_curvatures, n_elements):
    """Integrals of a piecewise-constant curvature over the Voronoi domains of a uniform grid.

    Parameters
    ----------
    lengths : ndarray, shape (N,)
        Arc lengths (m).
    rest_curvatures : ndarray, shape (N,)
        Curvature on each arc (1/m).
    n_elements : int
        Elements of the grid, ``h = L / n_elements``.

    Returns
    -------
    ndarray, shape (n_elements - 1,)
        ``int k0 ds`` over ``[(j + 1/2) h, (j + 3/2) h]``, j = 0..n-2 (rad): exact,
        the primitive of ``k0`` is piecewise linear.
    """
    edges = np.concatenate(([0.0], np.cumsum(lengths)))
    primitive = np.concatenate(([0.0], np.cumsum(rest_curvatures * lengths)))
    h = edges[-1] / n_elements
    bounds = np.clip((np.arange(n_elements) + 0.5) * h, 0.0, edges[-1])
    return np.diff(np.interp(bounds, edges, primitive))


def _readonly(array):
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class ElasticaRod:
    """Everything PyElastica needs to build the exported rod (SI units).

    Attributes
    ----------
    n_elements : int
        Elements of the Cosserat rod.
    start, direction, normal : ndarray, shape (3,)
        Arguments of ``CosseratRod.straight_rod``: first node, first element's
        unit tangent, and the normal ``(0, 0, 1)`` (becomes director d1).
    base_length : float
        Arc length ``L`` of the equilibrium (m). PyElastica only checks it is
        positive when ``position`` is given; its rest lengths are the chords.
    base_radius : float
        Section radius ``r`` (m).
    density : float
        ``rhoS / (pi r^2)`` (kg/m^3).
    youngs_modulus : float
        ``4 EI / (pi r^4)`` (Pa).
    position : ndarray, shape (3, n_elements + 1)
        Initial nodes, on the equilibrium at arc lengths ``arc_lengths``, z = 0.
    rest_kappa : ndarray, shape (3, n_elements - 1)
        Rest curvature per interior node in PyElastica's convention (module
        docstring): row 0 the in-plane bending, rows 1 and 2 zero (1/m).
    arc_lengths : ndarray, shape (n_elements + 1,)
        Arc length of each node along the equilibrium (m).
    voronoi_lengths : ndarray, shape (n_elements - 1,)
        PyElastica's rest Voronoi lengths, the means of neighbouring chords (m).
    gravity : ndarray, shape (3,)
        ``(0, -g, 0)`` (m/s^2).
    damping : float
        Default uniform damping rate for settling (1/s): ``2 omega_1``, critical
        for the first mode, with ``omega_1`` the lowest natural frequency of
        rodopt's rod (:func:`rodopt.dynamics.natural_frequencies`; Southwell's
        :func:`rodopt.dynamics.reference_frequency` if the equilibrium is unstable).
    time_step : float
        Default Position Verlet step (s), ``TIME_STEP_FACTOR min(h, r) / c``
        with ``c = sqrt(E / density)``.
    """

    n_elements: int
    start: np.ndarray
    direction: np.ndarray
    normal: np.ndarray
    base_length: float
    base_radius: float
    density: float
    youngs_modulus: float
    position: np.ndarray
    rest_kappa: np.ndarray
    arc_lengths: np.ndarray
    voronoi_lengths: np.ndarray
    gravity: np.ndarray
    damping: float
    time_step: float

    @property
    def rest_angles(self):
        """ndarray, shape (n_elements - 1,): ``rest_kappa[0] * voronoi_lengths`` (rad)."""
        return self.rest_kappa[0] * self.voronoi_lengths

    @property
    def settle_time(self):
        """float: default longest settling time (s), 20 decay times ``2 / damping``."""
        return 40.0 / self.damping

    def straight_rod_kwargs(self):
        """Keyword arguments of ``elastica.CosseratRod.straight_rod`` (fresh writable arrays)."""
        return {"n_elements": self.n_elements, "start": self.start.copy(),
                "direction": self.direction.copy(), "normal": self.normal.copy(),
                "base_length": self.base_length, "base_radius": self.base_radius,
                "density": self.density, "youngs_modulus": self.youngs_modulus,
                "position": self.position.copy(), "rest_kappa": self.rest_kappa.copy()}

    def build(self):
        """A PyElastica ``CosseratRod`` of this rod (imports elastica)."""
        import elastica

        return elastica.CosseratRod.straight_rod(**self.straight_rod_kwargs())

    def settle(self, *, final_time=None, damping=None, time_step=None, settle_speed=None):
        """Let PyElastica settle the rod from its initial shape (see :func:`settle_in_pyelastica`).

        Defaults: ``settle_time``, ``damping``, ``time_step`` and
        ``settle_speed = 1e-6 L damping``.

        Returns
        -------
        position : ndarray, shape (3, n_elements + 1)
            The nodes at the end (m).
        time : float
            Simulated time (s): when the largest node speed fell below
            ``settle_speed``, else ``final_time``.

        Raises
        ------
        SolverError
            The motion blew up (non-finite speeds, or a node farther from the clamp
        than 1.5 rod lengths): the time step is too long.
        """
        options = self._run_options(final_time, damping, time_step, settle_speed)
        try:
            return settle_in_pyelastica(self.straight_rod_kwargs(), self.gravity, **options)
        except RuntimeError as err:  # the script's own divergence message, as rodopt's error
            if str(err).startswith("PyElastica diverged"):
                raise SolverError(str(err)) from None
            raise

    def _run_options(self, final_time, damping, time_step, settle_speed):
        damping = self.damping if damping is None else V.real_scalar("damping", damping,
                                                                     nonnegative=True)
        return {
            "final_time": self.settle_time if final_time is None else
            V.real_scalar("final_time", final_time, positive=True),
            "damping": damping,
            "time_step": self.time_step if time_step is None else
            V.real_scalar("time_step", time_step, positive=True),
            "settle_speed": 1e-6 * self.base_length * max(damping, self.damping)
            if settle_speed is None else V.real_scalar("settle_speed", settle_speed,
                                                       nonnegative=True),
        }

    def script(self, *, final_time=None, damping=None, time_step=None, settle_speed=None):
        """A standalone Python script (numpy and PyElastica) that builds and settles this rod.

        It clamps the first node and element (``OneEndFixedBC``), adds
        ``GravityForces`` and an ``AnalyticalLinearDamper``, integrates with
        ``PositionVerlet`` until the rod settles (or ``final_time``) and prints
        ``max distance to the sketch: <m>``, the largest distance of a node to
        its starting point on the sketch. Options as in :meth:`settle`.

        Returns
        -------
        str
        """
        options = self._run_options(final_time, damping, time_step, settle_speed)
        rod = {key: (value.tolist() if isinstance(value, np.ndarray) else value)
               for key, value in self.straight_rod_kwargs().items()}
        lines = [
            f'"""PyElastica rod exported by rodopt {__version__}: it hangs in the sketch.',
            "",
            "Plane z = 0, gravity (0, -g, 0), directors d1 = normal = e_z, d3 = tangent,",
            "d2 = d3 x d1; rest_kappa[0] is the in-plane rest curvature (positive turning",
            "left), the integral of rodopt's rest curvature over each Voronoi domain",
            'divided by its length (rodopt.dynamics.elastica)."""',
            "",
            "import numpy as np",
            "",
            "ROD = {key: np.array(value) if isinstance(value, list) else value",
            f"       for key, value in {json.dumps(rod)}.items()}}",
            f"GRAVITY = np.array({json.dumps(self.gravity.tolist())})",
            f"OPTIONS = {json.dumps(options)}",
            "",
            "",
            inspect.getsource(settle_in_pyelastica).rstrip(),
            "",
            "",
            'if __name__ == "__main__":',
            "    sketch = ROD[\"position\"].copy()",
            "    position, time = settle_in_pyelastica(ROD, GRAVITY, **OPTIONS)",
            "    distance = np.linalg.norm(position - sketch, axis=0).max()",
            '    print(f"settled for {time:.4g} s; max distance to the sketch: {distance:.6e} m")',
            "",
        ]
        return "\n".join(lines)


def settle_in_pyelastica(rod_kwargs, gravity, *, final_time, damping, time_step,
                         settle_speed=0.0):
    """Build a clamped Cosserat rod under gravity in PyElastica and let it settle.

    Self-contained (it imports numpy and elastica itself): its source is
    copied into :meth:`ElasticaRod.script`.

    Parameters
    ----------
    rod_kwargs : dict
        Arguments of ``CosseratRod.straight_rod`` (``ElasticaRod.straight_rod_kwargs()``).
    gravity : array_like, shape (3,)
        Gravitational acceleration (m/s^2).
    final_time : float
        Longest simulated time (s).
    damping : float
        Uniform damping rate of ``AnalyticalLinearDamper`` on node velocities
        and element angular velocities (1/s).
    time_step : float
        Position Verlet step (s).
    settle_speed : float, optional
        Stop once the largest node speed is below this (m/s); checked every
        1000 steps. 0 runs to ``final_time``.

    Raises
    ------
    RuntimeError
        Non-finite speeds, or a node farther from the clamp than 1.5 rod
        lengths (checked with the speed): the time step is too long.

    Returns
    -------
    position : ndarray, shape (3, n_elements + 1)
        Final node positions (m).
    time : float
        Simulated time (s).
    """
    import numpy as np
    import elastica as ea

    class Simulator(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
        pass

    simulator = Simulator()
    rod = ea.CosseratRod.straight_rod(**rod_kwargs)
    simulator.append(rod)
    simulator.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,),
                                   constrained_director_idx=(0,))
    simulator.add_forcing_to(rod).using(ea.GravityForces,
                                        acc_gravity=np.asarray(gravity, dtype=float))
    simulator.dampen(rod).using(ea.AnalyticalLinearDamper, uniform_damping_constant=damping,
                                time_step=time_step)
    simulator.finalize()
    stepper = ea.PositionVerlet()
    steps = max(1, int(np.ceil(final_time / time_step)))
    length = rod.rest_lengths.sum()
    time = 0.0
    for step in range(1, steps + 1):
        time = stepper.step(simulator, time, time_step)
        if step % 1000 == 0 or step == steps:
            speed = np.linalg.norm(rod.velocity_collection, axis=0).max()
            reach = np.linalg.norm(rod.position_collection - rod.position_collection[:, :1],
                                   axis=0).max()
            # an unstable step blows up, or stretches the rod far beyond its length
            if not (np.isfinite(speed) and reach < 1.5 * length):
                raise RuntimeError(f"PyElastica diverged at t = {time:.4g} s: "
                                   f"reduce time_step (was {time_step:.3g} s)")
            if speed < settle_speed:
                break
    return rod.position_collection.copy(), float(time)


def _radius(L, material, radius, density, youngs_modulus):
    """The section radius from whichever of radius, density, Young's modulus is given."""
    implied = {}
    if radius is not None:
        implied["radius"] = V.real_scalar("radius", radius, positive=True)
    if density is not None:
        density = V.real_scalar("density", density, positive=True)
        implied["density"] = math.sqrt(material.rhoS / (math.pi * density))
    if youngs_modulus is not None:
        youngs_modulus = V.real_scalar("youngs_modulus", youngs_modulus, positive=True)
        implied["youngs_modulus"] = (4.0 * material.EI / (math.pi * youngs_modulus)) ** 0.25
    if not implied:
        return DEFAULT_RADIUS * L
    values = list(implied.values())
    if max(values) > min(values) * (1 + 1e-9):
        given = ", ".join(f"{k} -> r = {v:.6g} m" for k, v in implied.items())
        raise InputError(f"to_pyelastica: radius, density and youngs_modulus disagree with "
                         f"EI = {material.EI} and rhoS = {material.rhoS} ({given}); give one")
    return values[0]


def to_pyelastica(result, n_elements=None, *, radius=None, density=None, youngs_modulus=None):
    """A PyElastica Cosserat rod with the rest curvatures of an inverse-statics result.

    Parameters
    ----------
    result : InverseResult
        From :func:`rodopt.inverse_statics`: the equilibrium, its rest
        curvatures and material (``rhoS > 0``).
    n_elements : int, optional
        Elements of the Cosserat rod (>= 2); default ``max(40, 2 N)``.
    radius, density, youngs_modulus : float, optional
        At most one is needed: with ``EI = E pi r^4 / 4`` and
        ``rhoS = density pi r^2`` any one fixes the other two (several must
        agree). Default radius ``DEFAULT_RADIUS * L``.

    Returns
    -------
    ElasticaRod
    """
    from ..statics.inverse import InverseResult

    if not isinstance(result, InverseResult):
        raise InputError(f"result: expected an InverseResult, got {type(result).__name__}")
    material, eq = result.material, result.equilibrium
    if not material.rhoS > 0:
        raise InputError(f"material.rhoS: PyElastica needs a positive density, got {material.rhoS}")
    n = 2 * eq.n_segments if n_elements is None else V.integer("n_elements", n_elements,
                                                               minimum=2)
    n = max(n, 40) if n_elements is None else n
    L = eq.length
    r = _radius(L, material, radius, density, youngs_modulus)
    E, rho = 4.0 * material.EI / (math.pi * r**4), material.rhoS / (math.pi * r**2)

    s = np.linspace(0.0, L, n + 1)
    position = np.zeros((3, n + 1))
    position[:2] = eq.evaluate(s)[0].T
    chords = np.linalg.norm(np.diff(position, axis=1), axis=0)
    voronoi = 0.5 * (chords[1:] + chords[:-1])
    rest_kappa = np.zeros((3, n - 1))
    rest_kappa[0] = voronoi_rest_angles(eq.lengths, result.rest_curvatures, n) / voronoi
    first = position[:, 1] - position[:, 0]
    omega = natural_frequencies(eq, material)[0]
    damping = 2.0 * (omega if omega > 0 else reference_frequency(L, material))
    step = TIME_STEP_FACTOR * min(L / n, r) / math.sqrt(E / rho)
    return ElasticaRod(
        n_elements=n, start=_readonly(position[:, 0]), direction=_readonly(first / chords[0]),
        normal=_readonly([0.0, 0.0, 1.0]), base_length=float(L), base_radius=float(r),
        density=float(rho), youngs_modulus=float(E), position=_readonly(position),
        rest_kappa=_readonly(rest_kappa), arc_lengths=_readonly(s),
        voronoi_lengths=_readonly(voronoi), gravity=_readonly([0.0, -material.g, 0.0]),
        damping=float(damping), time_step=float(step))
