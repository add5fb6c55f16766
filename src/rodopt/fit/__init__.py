"""Fitting a sketch with G1 piecewise circular arcs (the paper's floating tangents)."""

from .arcs import FitOptions, FitResult, fit_arcs

__all__ = ["fit_arcs", "FitOptions", "FitResult"]
