"""rodopt: stable inverse dynamic curves.

Data flow::

    sketch (points / CSV / SVG)
      -> fitting.fit_arcs        floating-tangents G1 arc fit      -> ArcSpline
      -> statics.inverse_statics rest curvatures k0 (closed form or NLP with bounds)
      -> stability               Hessian PD? critical stiffness EI_c
      -> statics.forward_statics verification: k0 -> equilibrium shape
      -> scene / plot / cli      TOML scenes, JSON results, pictures

Conventions: y up, gravity (0, -g), angles counter-clockwise from +x,
curvature positive when turning left, rod clamped at its first node.
"""

from . import energy, errors, paper
from .errors import InfeasibleError, InputError, RodoptError, SceneError, SolverError
from .geometry import ArcSpline
from .material import Material
from .fitting import FitOptions, FitResult, fit_arcs
from .sketch import load_csv, load_svg, load_svg_path
from .stability import StabilityReport, critical_stiffness
from .stability import stability as stability_report
from . import stability  # the module; the function is stability_report
from .statics import InverseResult, forward_statics, inverse_statics
from .scene import Scene, load_scene
from .pipeline import run_scene, solve_scene

__all__ = [
    "ArcSpline",
    "Material",
    "energy",
    "paper",
    "errors",
    "RodoptError",
    "InputError",
    "InfeasibleError",
    "SolverError",
    "SceneError",
    "Scene",
    "load_scene",
    "solve_scene",
    "run_scene",
    "inverse_statics",
    "forward_statics",
    "critical_stiffness",
    "InverseResult",
    "StabilityReport",
    "stability",
    "stability_report",
    "fit_arcs",
    "FitResult",
    "FitOptions",
    "load_csv",
    "load_svg",
    "load_svg_path",
]

__version__ = "0.1.0"
