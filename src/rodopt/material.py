"""Material of a rod: bending stiffness, linear density, gravity."""

import math
from dataclasses import dataclass

import numpy as np

from . import _validate as V

from .errors import InputError

__all__ = ["Material", "check_material"]


@dataclass(frozen=True)
class Material:
    """Bending stiffness, mass per unit length and gravity of a rod.

    Parameters
    ----------
    EI : float or None
        Bending stiffness (N m^2), positive. ``None`` only where the stiffness
        is itself an unknown (``stiffness="softest"``, critical stiffness).
    rhoS : float
        Mass per unit length (kg/m), non-negative.
    g : float, optional
        Gravitational acceleration (m/s^2), non-negative; gravity is (0, -g).
    """

    EI: float | None
    rhoS: float
    g: float = 9.81

    def __post_init__(self):
        object.__setattr__(self, "EI", V.real_scalar("EI", self.EI, positive=True, allow_none=True))
        object.__setattr__(self, "rhoS", V.real_scalar("rhoS", self.rhoS, nonnegative=True))
        object.__setattr__(self, "g", V.real_scalar("g", self.g, nonnegative=True))

    @property
    def q(self):
        """float: weight per unit length ``rhoS * g`` (N/m)."""
        return self.rhoS * self.g

    @classmethod
    def from_section(cls, young, radius, density, g=9.81):
        """A solid circular section: ``I = pi r^4/4``, ``S = pi r^2``.

        Parameters
        ----------
        young : float
            Young's modulus (Pa), positive.
        radius : float
            Section radius (m), positive.
        density : float
            Volumetric mass density (kg/m^3), non-negative.
        """
        young = V.real_scalar("young", young, positive=True)
        radius = V.real_scalar("radius", radius, positive=True)
        density = V.real_scalar("density", density, nonnegative=True)
        # numpy floats overflow to inf (rejected by __post_init__), Python's raise OverflowError
        young, radius, density = np.float64(young), np.float64(radius), np.float64(density)
        with np.errstate(over="ignore"):
            EI, rhoS = young * math.pi * radius**4 / 4.0, density * math.pi * radius**2
        return cls(EI=float(EI), rhoS=float(rhoS), g=g)

    def with_EI(self, EI):
        """A copy with another bending stiffness."""
        return Material(EI=EI, rhoS=self.rhoS, g=self.g)

    def to_dict(self):
        return {"EI": self.EI, "rhoS": self.rhoS, "g": self.g}


def check_material(material, *, need_EI=True, context="", hint=""):
    """The one validation of a ``material`` argument at a public entry point.

    Parameters
    ----------
    material : object
        Must be a :class:`Material` (its fields are validated on construction).
    need_EI : bool
        Also require ``material.EI`` to be set.
    context : str
        Inserted after "stiffness" in the missing-EI message (" with stiffness='given'").
    hint : str
        Appended to the missing-EI message (for example how to do without).

    Returns
    -------
    Material

    Raises
    ------
    InputError
    """
    if not isinstance(material, Material):
        raise InputError(f"material: expected a rodopt.Material, got {type(material).__name__}")
    if need_EI and material.EI is None:
        raise InputError(f"material.EI: expected a positive bending stiffness{context}, "
                         f"got None{hint}")
    return material
