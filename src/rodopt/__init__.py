"""rodopt: stable inverse dynamic curves.

Data flow, and the subpackage that owns each stage::

    sketch (points / CSV / SVG)     rodopt.io.loaders        -> points, tangents
      -> fit_arcs                   rodopt.fit               -> ArcSpline (G1 arcs)
      -> inverse_statics            rodopt.statics.inverse   -> rest curvatures k0
           (closed form, or an NLP of rodopt.statics.formulations with bounds)
      -> stability_report,          rodopt.statics.stability -> stable? EI_c
         critical_stiffness
      -> forward_statics            rodopt.statics.forward   -> verification: k0 -> shape
      -> scene / pipeline / plot    rodopt.io, rodopt.plot   -> result.json, pictures
      -> simulate                   rodopt.dynamics          -> the rod in motion (Trajectory)
      -> cli                        rodopt.cli               -> ``rodopt solve``, ``rodopt bench``
    many sketches x a grid          rodopt.study             -> one table (``rodopt study``)

The model core sits at the top: :mod:`rodopt.geometry` (ArcSpline),
:mod:`rodopt.moments`, :mod:`rodopt.energy`, :mod:`rodopt.paper`,
:mod:`rodopt.material`, :mod:`rodopt.tridiagonal`, :mod:`rodopt.options`,
:mod:`rodopt.errors`. :mod:`rodopt.bench` (benchmarks and reference answers)
is imported by nothing in the core.

Conventions: y up, gravity (0, -g), angles counter-clockwise from +x,
curvature positive when turning left, rod clamped at its first node.
"""

from . import energy, errors, paper, plot  # plot imports matplotlib only when it draws
from ._version import __version__
from .errors import InfeasibleError, InputError, RodoptError, SceneError, SolverError
from .geometry import ArcSpline
from .material import Material
from .options import SolverOptions
from .fit import FitOptions, FitResult, fit_arcs
from .io import Scene, load_csv, load_scene, load_svg, load_svg_path, run_scene, solve_scene
from .dynamics import Trajectory, simulate
from .statics import (InverseResult, StabilityReport, critical_stiffness, forward_statics,
                      inverse_statics, stability_report)


def __getattr__(name):
    """``rodopt.study`` (the subpackage) and ``rodopt.Study``, imported on first use."""
    if name in ("study", "Study"):
        import importlib

        # not "from . import study": that looks the name up here first, recursing
        study = importlib.import_module(".study", __name__)
        return study if name == "study" else study.Study
    raise AttributeError(f"module 'rodopt' has no attribute {name!r}")


def clear_solver_caches():
    """Forget every compiled CasADi solver (statics NLPs and fit NLPs).

    Solvers are built once per problem shape and options and kept (LRU caches
    of 8 to 32 entries); clearing frees their memory, and the next solve of
    each shape builds again (``stats["build_time"]`` > 0). Returns the number
    dropped.
    """
    from .fit import nlp as fit_nlp
    from .statics import formulations

    return fit_nlp.clear_cache() + formulations.clear_cache()


__all__ = [
    "simulate",
    "Trajectory",
    "__version__",
    "ArcSpline",
    "Material",
    "SolverOptions",
    "energy",
    "paper",
    "plot",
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
    "stability_report",
    "InverseResult",
    "StabilityReport",
    "fit_arcs",
    "FitResult",
    "FitOptions",
    "load_csv",
    "load_svg",
    "load_svg_path",
    "study",
    "Study",
]
