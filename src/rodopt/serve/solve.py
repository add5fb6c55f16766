"""A request body (the tables of a scene, as JSON) in, the dict of ``result.json`` out.

Runs in a solver process (:mod:`rodopt.serve.workers`); :func:`answer` never
raises: every outcome is an HTTP status and a JSON body. The checks that need
no solve (size limits, file paths, shapes) are in :func:`check_body`, which
the server also runs before a body reaches a solver.
"""

import dataclasses
import json
import sys
import traceback

from ..errors import RodoptError, SolverError
from ..io.pipeline import result_document, solve_scene
from ..io.scene import FitSpec, parse_scene

__all__ = ["MAX_BODY", "MAX_POINTS", "MAX_ARCS", "RequestError", "TooLarge", "check_body",
           "scene_from_body", "solve_body", "solve_run", "status_of", "answer", "error_body"]

#: Largest request body (bytes).
MAX_BODY = 1 << 20
#: Most sketch points (or tangents) in one request.
MAX_POINTS = 20_000
#: Most arcs in one request: ``[fit].segments``, the gates of given tangents,
#: and the arcs a ``[fit].tolerance`` may need.
MAX_ARCS = 2_000
#: The name of the request in error messages and ``result["source"]``.
SOURCE = "request"

#: ``[sketch]`` keys that name files: a request may not make the server read files.
_FILE_KEYS = ("file", "svg")


class RequestError(RodoptError):
    """A request the server refuses; ``status`` is its HTTP status."""

    status = 400


class TooLarge(RequestError):
    """A request over one of the limits (413)."""

    status = 413


def error_body(text):
    """``{"error": text}`` as JSON bytes, ``text`` collapsed to one line."""
    return json.dumps({"error": " ".join(str(text).split())}).encode()


def _count(value):
    return len(value) if isinstance(value, list) else 0


def check_body(data):
    """Refuse a body before any solve: not an object, file paths, over a limit.

    Parameters
    ----------
    data : object
        The parsed JSON body.

    Raises
    ------
    RequestError
        400 for a body that is not a JSON object or names a file.
    TooLarge
        413 for more than :data:`MAX_POINTS` points or :data:`MAX_ARCS` arcs.
    """
    if not isinstance(data, dict):
        raise RequestError(f"body: expected a JSON object holding the tables of a scene "
                           f"(sketch, fit, material, statics), got {type(data).__name__}")
    sketch = data.get("sketch")
    if isinstance(sketch, dict):
        for key in _FILE_KEYS:
            if key in sketch:
                raise RequestError(f"{SOURCE}: [sketch].{key}: file paths are not accepted by "
                                   f"the server; send the points inline ([sketch].points)")
        for key in ("points", "tangents"):
            n = _count(sketch.get(key))
            if n > MAX_POINTS:
                raise TooLarge(f"{SOURCE}: [sketch].{key}: at most {MAX_POINTS} points per "
                               f"request, got {n}")
        if "tangents" in sketch and _count(sketch.get("points")) - 1 > MAX_ARCS:
            raise TooLarge(f"{SOURCE}: [sketch].tangents: with tangents the points are the gates; "
                           f"at most {MAX_ARCS + 1} points ({MAX_ARCS} arcs) per request, "
                           f"got {_count(sketch.get('points'))}")
    fit = data.get("fit")
    if isinstance(fit, dict):
        segments = fit.get("segments")
        if isinstance(segments, int) and not isinstance(segments, bool) and segments > MAX_ARCS:
            raise TooLarge(f"{SOURCE}: [fit].segments: at most {MAX_ARCS} arcs per request, "
                           f"got {segments}")


@dataclasses.dataclass(frozen=True)
class _CappedFit(FitSpec):
    """``[fit]`` of a request: a tolerance search stops at :data:`MAX_ARCS` arcs."""

    def options(self):
        from ..fit.arcs import FitOptions

        base = super().options() or FitOptions()
        return dataclasses.replace(base, max_segments=MAX_ARCS)


def scene_from_body(data):
    """A validated :class:`rodopt.io.scene.Scene` from a request body.

    Without an ``[output]`` table no picture is planned, so no stability sweep
    runs (``result["stability_sweep"]`` is null); ``[output].plots`` with
    ``"stability"`` asks for the sweep. Nothing is read from files.

    Raises
    ------
    RequestError, TooLarge, SceneError
    """
    check_body(data)
    if "animate" in data:
        # a scene file's [animate] would simulate inside a pointer-rate solve: motion has
        # its own route, which answers the frames
        raise RequestError(f"{SOURCE}: [animate]: not accepted by /api/solve; "
                           f"POST the body to /api/simulate for the motion")
    if "output" not in data:
        data = dict(data, output={"plots": []})
    scene = parse_scene(data, SOURCE, folder=None)
    fit = _CappedFit(**{f.name: getattr(scene.fit, f.name) for f in dataclasses.fields(FitSpec)})
    return dataclasses.replace(scene, fit=fit)


def solve_body(data):
    """The ``result.json`` dict of a request body (see ``docs/serve.md``).

    Raises
    ------
    RodoptError
        Bad input (naming the field), a limit, infeasible bounds, a solver failure.
    """
    return result_document(solve_run(data))


def solve_run(data):
    """The :class:`rodopt.io.pipeline.SceneRun` of a request body (raises as :func:`solve_body`)."""
    scene = scene_from_body(data)
    try:
        run = solve_scene(scene)
    except RodoptError as exc:
        if (scene.fit.tolerance is not None and not isinstance(exc, SolverError)
                and f"max_segments={MAX_ARCS} " in str(exc)):
            raise TooLarge(f"{SOURCE}: [fit].tolerance: {scene.fit.tolerance:g} m needs more "
                           f"than {MAX_ARCS} arcs (the limit per request)") from None
        raise
    return run


def status_of(exc):
    """HTTP status of a rodopt error: 400 bad input, 413 a limit, 422 a solver failure."""
    if isinstance(exc, RequestError):
        return exc.status
    if isinstance(exc, SolverError):
        return 422
    return 400


def answer(data, compute=None):
    """``(status, body bytes)`` for a parsed request body; never raises.

    ``compute`` turns the body into the answer's dict (default
    :func:`solve_body`; ``POST /api/simulate`` gives
    :func:`rodopt.serve.animate.simulate_body`). 200 with the result; 400, 413
    or 422 with ``{"error": "<one line>"}``; 500 (and a traceback on stderr)
    for an error rodopt did not foresee.
    """
    try:
        result = (compute or solve_body)(data)
        return 200, json.dumps(result, allow_nan=False, separators=(",", ":")).encode()
    except RodoptError as exc:
        return status_of(exc), error_body(exc)
    except RecursionError:
        return 400, error_body("body: nested too deeply")
    except Exception as exc:  # a bug: the server answers and says so, the worker lives on
        traceback.print_exc(file=sys.stderr)
        return 500, error_body(f"internal error ({type(exc).__name__}: {exc}); please report it")

