"""Dynamics of the clamped super-circle: the rod held, pulled, shaken, released.

:func:`simulate` integrates the same discrete model as statics (exactly the
same ``E_p``, the arcs' exact kinetic energy) with the midpoint variational
integrator; :class:`Trajectory` holds the frames. :mod:`.kinetic` is the arcs' exact
kinetic energy, :mod:`.model` the Lagrangian in local coordinates and the
compiled step, :mod:`.modes` the consistent mass matrix and the linearised
natural frequencies, :mod:`.elastica` the export to PyElastica (imported
only when a rod is settled there).
"""

from .elastica import ElasticaRod, to_pyelastica
from .modes import mass_matrix, natural_frequencies
from .simulate import INTEGRATORS, reference_frequency, simulate
from .trajectory import Trajectory

__all__ = ["simulate", "Trajectory", "reference_frequency", "INTEGRATORS", "mass_matrix",
           "natural_frequencies", "to_pyelastica", "ElasticaRod"]
