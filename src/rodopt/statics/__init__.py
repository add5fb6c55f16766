"""Statics of the super-circle: inverse (rest curvatures), forward (equilibrium), stability."""

from .forward import ForwardResult, forward_statics
from .inverse import InverseResult, inverse_statics
from .stability import StabilityReport, critical_stiffness, stability_report

__all__ = ["inverse_statics", "InverseResult", "forward_statics", "ForwardResult", "stability_report",
           "critical_stiffness", "StabilityReport"]
