"""One case of a study: a sketch at one grid point, solved into one flat row.

:func:`run_case` never raises on a failed case: the row's ``status`` says
what happened (``ok``, ``infeasible``, ``solver-failed``, ``error``) and
``error`` holds the one-line message. Only an interruption
(KeyboardInterrupt) goes through.

A case's inputs (:func:`case_inputs`) are the grid point merged over the
sketch's defaults (from a scene) and the library defaults; its key is a
hash of those inputs, the sketch's points and the rodopt version, so a rerun
of the same study recognises the cases it already has.
"""

import hashlib
import json
import math
import time

import numpy as np

from .._version import __version__
from ..errors import InfeasibleError, RodoptError, SolverError

__all__ = ["DEFAULTS", "RETURN_TOLERANCE", "INPUT_COLUMNS", "OUTPUT_COLUMNS", "TIMING_COLUMNS", "case_inputs",
           "case_key", "run_case", "run_chunk", "stop_between_cases", "reset_stop"]

#: Values of the parameters that neither the grid nor a scene set.
DEFAULTS = {"g": 9.81, "corners": "split", "fit_method": "auto", "method": "auto",
            "stability": "check", "stiffness": "given", "stability_margin": 0.01,
            "settle": 5.0, "damping": 0.6}
#: A pulled rod "returns" when its final distance to the equilibrium is below this times L.
RETURN_TOLERANCE = 1e-3

#: Input columns, in table order (``rest_lo``/``rest_hi`` are ``rest_curvature_bounds``).
INPUT_COLUMNS = ("source", "sketch", "glyph", "points", "EI", "rhoS", "g", "young", "radius",
                 "density", "segments", "tolerance", "corners", "smoothing", "corner_angle",
                 "max_curvature", "min_length", "fit_method", "rest_lo", "rest_hi",
                 "curvature_lo", "curvature_hi", "method", "stability", "stiffness",
                 "stability_margin", "pull", "settle", "damping")
#: Output columns.
OUTPUT_COLUMNS = ("status", "error", "stable", "EI_used", "critical_stiffness",
                  "stiffness_ratio", "ec_per_weight", "min_eigenvalue", "shape_error",
                  "residual", "k0_min", "k0_max", "n_arcs", "length", "fit_rms", "fit_max",
                  "fit_corners", "method_used", "iterations", "pull_deflection", "returns")
#: Wall times (s): they differ between runs by nature; every other column does not.
TIMING_COLUMNS = ("time_fit", "time_statics", "time_dynamics", "time_case")


def case_inputs(sketch, point):
    """The flat input columns of ``sketch`` at grid ``point`` (dict)."""
    params = dict(DEFAULTS)
    params.update(sketch.defaults)
    if "segments" in point or "tolerance" in point:     # N comes from one place
        params.pop("segments", None)
        params.pop("tolerance", None)
    if ("EI" in point or "rhoS" in point) and "young" not in point:   # replaces a section
        for key in ("young", "radius", "density"):
            params.pop(key, None)
    params.update(point)
    rest = params.get("rest_curvature_bounds")
    curv = params.get("curvature_bounds")
    pts = sketch.points
    return {
        "source": sketch.source, "sketch": sketch.sketch, "glyph": sketch.glyph,
        "points": 0 if pts is None else int(len(pts)),
        "EI": _f(params.get("EI")), "rhoS": _f(params.get("rhoS")), "g": _f(params["g"]),
        "young": _f(params.get("young")), "radius": _f(params.get("radius")),
        "density": _f(params.get("density")),
        "segments": params.get("segments"), "tolerance": _f(params.get("tolerance")),
        "corners": params["corners"], "smoothing": _f(params.get("smoothing")),
        "corner_angle": _f(params.get("corner_angle")),
        "max_curvature": _f(params.get("max_curvature")),
        "min_length": _f(params.get("min_length")), "fit_method": params["fit_method"],
        "rest_lo": None if rest is None else float(rest[0]),
        "rest_hi": None if rest is None else float(rest[1]),
        "curvature_lo": None if curv is None else float(curv[0]),
        "curvature_hi": None if curv is None else float(curv[1]),
        "method": params["method"], "stability": params["stability"],
        "stiffness": params["stiffness"], "stability_margin": _f(params["stability_margin"]),
        # the dynamics settings only matter (and only show) with a pull
        "pull": _f(params.get("pull")),
        "settle": _f(params["settle"]) if params.get("pull") is not None else None,
        "damping": _f(params["damping"]) if params.get("pull") is not None else None,
    }


def _f(value):
    return None if value is None else float(value)


def case_key(inputs, points):
    """16 hex digits: a hash of the inputs, the points (float64 bytes) and the version."""
    h = hashlib.sha256()
    h.update(json.dumps(inputs, sort_keys=True, allow_nan=True).encode())
    if points is not None:
        h.update(np.ascontiguousarray(points, dtype=np.float64).tobytes())
    h.update(__version__.encode())
    return h.hexdigest()[:16]


def _finite(value):
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _bounds(lo, hi):
    return None if lo is None else (lo, hi)


def _solve(inputs, points, row):
    from ..fit.arcs import FitOptions, fit_arcs
    from ..material import Material
    from ..statics.inverse import inverse_statics

    t0 = time.perf_counter()
    extra = {}
    if inputs["corners"] != "split":
        extra["corners"] = inputs["corners"]
    if inputs["smoothing"] is not None:
        extra["smoothing"] = inputs["smoothing"]
    if inputs["corner_angle"] is not None:
        extra["corner_angle"] = math.radians(inputs["corner_angle"])
    fit = fit_arcs(points, segments=inputs["segments"], tolerance=inputs["tolerance"],
                   max_curvature=inputs["max_curvature"], min_length=inputs["min_length"],
                   method=inputs["fit_method"], options=FitOptions(**extra) if extra else None)
    t1 = time.perf_counter()
    row["time_fit"] = t1 - t0
    spline = fit.spline
    row.update(n_arcs=int(spline.n_segments), length=float(spline.length),
               fit_rms=_finite(fit.rms_error), fit_max=_finite(fit.max_error),
               fit_corners=len(fit.stats.get("corners") or []))
    softest = inputs["stiffness"] == "softest"
    material = Material(EI=None if softest else inputs["EI"], rhoS=inputs["rhoS"], g=inputs["g"])
    res = inverse_statics(spline, material,
                          rest_curvature_bounds=_bounds(inputs["rest_lo"], inputs["rest_hi"]),
                          curvature_bounds=_bounds(inputs["curvature_lo"], inputs["curvature_hi"]),
                          stability=inputs["stability"], stiffness=inputs["stiffness"],
                          method=inputs["method"], stability_margin=inputs["stability_margin"])
    row["time_statics"] = time.perf_counter() - t1
    k0 = np.asarray(res.rest_curvatures, dtype=float)
    used = getattr(res, "material", None)
    EI = float(used.EI) if used is not None and used.EI else inputs["EI"]
    ec = _finite(res.critical_stiffness)
    q = inputs["rhoS"] * inputs["g"]
    row.update(
        status="ok", stable=None if res.stable is None else bool(res.stable), EI_used=EI,
        critical_stiffness=ec,
        stiffness_ratio=_finite(EI / ec) if ec and EI is not None else None,
        ec_per_weight=_finite(ec / q) if ec is not None and q > 0 else None,
        min_eigenvalue=_finite(res.min_eigenvalue), shape_error=_finite(res.shape_error),
        residual=_finite(res.residual), k0_min=float(k0.min()), k0_max=float(k0.max()),
        method_used=str(res.stats.get("method", "")),
        iterations=int(res.stats.get("iterations") or 0))
    if inputs["pull"] is not None:
        _pull(inputs, res, row)


def _pull(inputs, res, row):
    """Pull the tip down by ``pull`` times the rod's weight for a tenth of ``settle``, let go,
    and see whether the rod comes back (implicit Euler: it settles, see docs/dynamics.md)."""
    from ..dynamics import simulate

    t0 = time.perf_counter()
    eq = res.equilibrium
    L = float(eq.length)
    weight = res.material.q * L
    traj = simulate(res, duration=inputs["settle"], tip_force=(0.0, -inputs["pull"] * weight),
                    force_until=0.1 * inputs["settle"], damping=inputs["damping"],
                    integrator="euler")
    dev = traj.deviation(eq)
    row.update(pull_deflection=float(dev.max()) / L,
               returns=bool(dev[-1] <= RETURN_TOLERANCE * L))
    row["time_dynamics"] = time.perf_counter() - t0


def run_case(inputs, points, error="", index=None, key=None):
    """Solve one case; returns its row (a flat dict of the table's columns), never raises.

    Parameters
    ----------
    inputs : dict
        From :func:`case_inputs`.
    points : ndarray, shape (M, 2), or None
        The sketch (metres, y up); None with ``error`` for a sketch that could not be read.
    error : str
        Why the sketch could not be read.
    index : int, optional
        The case's position in the study.
    key : str, optional
        :func:`case_key`, computed when not given.
    """
    t0 = time.perf_counter()
    row = dict(inputs)
    row.update({c: None for c in OUTPUT_COLUMNS})
    row.update(time_fit=None, time_statics=None, time_dynamics=None, status="error", error="")
    row["index"] = index
    row["key"] = key or case_key(inputs, points)
    row["rodopt_version"] = __version__
    if points is None:
        row["error"] = error or "no sketch"
    else:
        try:
            _solve(inputs, points, row)
        except InfeasibleError as exc:
            row.update(status="infeasible", error=_line(exc))
        except SolverError as exc:
            row.update(status="solver-failed", error=_line(exc))
        except RodoptError as exc:
            row.update(status="error", error=_line(exc))
        except Exception as exc:  # noqa: BLE001 - a bug in one case must not end the study
            row.update(status="error", error=f"{type(exc).__name__}: {_line(exc)}")
    row["time_case"] = time.perf_counter() - t0
    return row


def _line(exc):
    return " ".join(str(exc).split())


#: Set by :func:`stop_between_cases`: the next case boundary raises KeyboardInterrupt.
_STOP = {"requested": False}


def stop_between_cases(signum=None, frame=None):
    """Signal handler: stop at the next case boundary, never inside a solve.

    IPOPT catches a KeyboardInterrupt raised inside it and reports a failed solve;
    the row of a case interrupted that way would be a wrong ``solver-failed``.
    With this handler the interrupted case's row is dropped and the chunk stops.
    """
    _STOP["requested"] = True


def reset_stop():
    """Forget a stop request (at the start and end of a serial run)."""
    _STOP["requested"] = False


def run_chunk(chunk):
    """Rows of a chunk: a list of ``(index, key, inputs, points, error)`` tuples.

    Returns
    -------
    (rows, seconds) : list of dict, float
        ``seconds`` is the chunk's wall time in the worker (for overhead accounting).

    Raises
    ------
    KeyboardInterrupt
        After :func:`stop_between_cases` was called (the case it interrupted is dropped).
    """
    t0 = time.perf_counter()
    rows = []
    for index, key, inputs, points, error in chunk:
        row = run_case(inputs, points, error, index, key)
        if _STOP["requested"]:
            _STOP["requested"] = False
            raise KeyboardInterrupt
        rows.append(row)
    return rows, time.perf_counter() - t0
