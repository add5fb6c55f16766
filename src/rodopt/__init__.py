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


def clear_solver_caches():
    """Forget every compiled CasADi solver (statics NLPs, fit NLPs, inertia solvers).

    Solvers are built once per problem shape and kept (LRU caches of 8 to 32
    entries); clearing frees their memory, and the next solve of each shape
    builds again (``stats["build_time"]`` > 0). Returns the number dropped.
    """
    from . import fitting_nlp, nlp

    caches = (nlp._cached, fitting_nlp._linear_solver, fitting_nlp._refine_solver,
              stability._inertia_solver)
    dropped = sum(c.cache_info().currsize for c in caches)
    for c in caches:
        c.cache_clear()
    return dropped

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
    "clear_solver_caches",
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
