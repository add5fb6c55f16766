"""The main job: a scene in, a JSON-ready result and pictures out.

Stages, each run only when the scene asks for it, each timed::

    sketch     read points (inline, CSV, SVG path), y-flip, scale, reverse
    fit        rodopt.fit_arcs              (tangents given: none estimated)
    inverse    rodopt.inverse_statics       (no bounds: closed form, no NLP built;
                                             [statics].stability = "none": no Hessian)
    sweep      stability against EI         (only for the "stability" picture)
    verify     rodopt.forward_statics       (only with a [verify] table)
    plots      rodopt.plot                  (only the pictures in [output].plots)

Solvers are built by the fitting and statics modules once per problem shape
and cached for the process, so the next scene of the same shape reuses them.

:func:`solve_scene` computes; :func:`write_outputs` writes
``DIR/<name>/result.json`` and the pictures into a temporary folder inside
``DIR`` and renames it into place, so an interrupted or failed scene leaves
nothing half-written.
"""

import json
import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, RodoptError, SceneError, SolverError
from ..geometry import ArcSpline
from .motion import animate_stage, animation_summary, write_motion
from .scene import Scene, load_scene

__all__ = ["SceneRun", "solve_scene", "write_outputs", "run_scene", "to_json_value",
           "read_sketch", "result_document"]


@dataclass(frozen=True)
class SceneRun:
    """What :func:`solve_scene` computed.

    Attributes
    ----------
    scene : Scene
    result : dict
        JSON-ready result (see ``docs/scenes.md``); plain lists, floats, None.
    fit, inverse, forward, trajectory
        The API result objects (``FitResult``, ``InverseResult``, forward
        equilibrium ``ArcSpline`` or None, ``Trajectory`` of ``[animate]`` or
        None).
    """

    scene: Scene
    result: dict
    fit: object
    inverse: object
    forward: object
    trajectory: object = None


def to_json_value(value):
    """Plain JSON data: numpy to lists and floats, NaN and infinities to None."""
    if isinstance(value, dict):
        return {str(k): to_json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        if all(type(v) is float and v - v == 0.0 for v in value):   # finite floats only
            return list(value)
        return [to_json_value(v) for v in value]
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "biu" or (value.dtype.kind == "f" and np.isfinite(value).all()):
            return value.tolist()       # plain bools, ints, finite floats: nothing to map
        return to_json_value(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, str):
        return value
    if hasattr(value, "to_dict"):
        return to_json_value(value.to_dict())
    return str(value)


def _rewrap(exc, prefix):
    """The same error class with ``prefix`` in front of its message."""
    text = f"{prefix}: {exc}"
    if isinstance(exc, SolverError):
        return SolverError(text, getattr(exc, "stats", None))
    try:
        return type(exc)(text)
    except TypeError:  # pragma: no cover - subclass with another signature
        return RodoptError(text)


# ---------------------------------------------------------------------------
# sketch


def read_context(spec, source="scene"):
    """Polylines of the ``[sketch].context`` paths (m, y up), for the overview picture."""
    from . import loaders as loaders

    out = []
    for path_id in spec.context:
        try:
            out.append(loaders.load_svg(spec.svg, path_id, flip_y=spec.flip_y, scale=spec.scale))
        except RodoptError as exc:
            text = str(exc)
            if text.startswith("path_id: "):
                text = text[len("path_id: "):]
            raise SceneError(f"{source}: [sketch].context: {text}") from None
    return out


def read_sketch(spec, source="scene"):
    """Points (n, 2) and tangents (n, 2) or None of a ``[sketch]`` table, in metres, y up.

    Raises
    ------
    SceneError
        Naming the scene, the field and the file.
    """
    from . import loaders as loaders

    tangents = spec.tangents
    try:
        if spec.points is not None:
            points = np.array(spec.points, dtype=float)
            if spec.flip_y:
                points[:, 1] *= -1.0
                if tangents is not None:
                    tangents = tangents * [1.0, -1.0]
            points *= spec.scale
        elif spec.file is not None:
            field = "file"
            points, tangents = loaders.load_csv(spec.file, flip_y=spec.flip_y, scale=spec.scale,
                                                with_tangents=True)
        else:
            field = "path" if spec.path is not None else "svg"
            points = loaders.load_svg(spec.svg, spec.path, samples=spec.samples,
                                      flip_y=spec.flip_y, scale=spec.scale)
    except RodoptError as exc:
        text = str(exc)
        for prefix in ("path_id: ", "source: ", "path: ", "svg: "):
            if text.startswith(prefix):
                text = text[len(prefix):]
        raise SceneError(f"{source}: [sketch].{field}: {text}") from None
    points = np.array(points, dtype=float)
    tangents = None if tangents is None else np.array(tangents, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or points.shape[0] < 2:
        raise SceneError(f"{source}: [sketch]: expected at least 2 points, got {len(points)}")
    if spec.reverse:
        points = points[::-1].copy()
        if tangents is not None:
            tangents = -tangents[::-1]
    if tangents is not None:
        norm = np.hypot(tangents[:, 0], tangents[:, 1])
        if not np.all(norm > 0):
            i = int(np.argmin(norm))
            raise SceneError(f"{source}: [sketch].tangents: expected non-zero vectors, got "
                             f"{tangents[i].tolist()} at row {i}")
        tangents = tangents / norm[:, None]
    return points, tangents


# ---------------------------------------------------------------------------
# stages


class _Clock:
    def __init__(self, name, progress):
        self.name, self.progress, self.timings = name, progress, {}

    def stage(self, stage, fn, describe=None):
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        self.timings[stage] = dt
        if self.progress is not None:
            self.progress(self.name, stage, dt, describe(out) if describe else "")
        return out


def _stats(obj):
    stats = getattr(obj, "stats", None)
    if stats is None:
        return None
    if hasattr(stats, "to_dict"):
        return stats.to_dict()
    if isinstance(stats, dict):
        return dict(stats)
    return {k: getattr(stats, k) for k in dir(stats) if not k.startswith("_")
            and not callable(getattr(stats, k))}


def _spline_dict(spline):
    data = spline.to_dict()
    data["nodes"] = spline.nodes()      # arrays: to_json_value converts each in one call
    data["angles"] = spline.angles()
    return data


def _fit_stage(scene, points, tangents):
    from ..fit.arcs import fit_arcs

    f = scene.fit
    try:
        return fit_arcs(points, tangents, f.segments, tolerance=f.tolerance,
                        max_curvature=f.max_curvature, min_length=f.min_length, method=f.method,
                        options=f.options())
    except RodoptError as exc:
        raise _rewrap(exc, f"{scene.source}: [fit]") from None


def _inverse_stage(scene, spline, material):
    from ..statics.inverse import inverse_statics

    try:
        return inverse_statics(spline, material, **scene.statics.options())
    except RodoptError as exc:
        raise _rewrap(exc, f"{scene.source}: [statics]") from None


def _used_EI(inverse, material):
    """EI of the result (found by the solver with ``stiffness = "softest"``)."""
    mat = getattr(inverse, "material", None)
    if mat is not None and getattr(mat, "EI", None):
        return float(mat.EI)
    return material.EI


def _animate(scene, inverse, material, progress):
    try:
        return animate_stage(scene, inverse, material, progress)
    except RodoptError as exc:
        raise _rewrap(exc, f"{scene.source}: [animate]") from None


def _sweep(spline, material, EI, EI_c, count):
    """Stability of ``spline`` (its rest curvatures re-solved) for a range of EI."""
    from ..statics.stability import stability_report as stability

    # an EI_c far below EI (gravity nearly neutral) is drawn as 0, not over 300 decades
    has_c = EI_c > 1e-6 * EI
    ref = EI_c if has_c else EI
    lo = min(ref, EI) / 10.0
    hi = max(ref, EI) * 10.0
    grid = np.unique(np.concatenate([np.geomspace(lo, hi, count), [EI] + ([EI_c] if has_c else [])]))
    rows = []
    for value in grid:
        rep = stability(spline, material.with_EI(float(value)))
        rows.append((float(value), rep.min_eigenvalue, rep.min_pivot, rep.stable))
    cols = list(zip(*rows))
    return {"EI": list(cols[0]), "min_eigenvalue": list(cols[1]), "min_pivot": list(cols[2]),
            "stable": list(cols[3])}


#: At most this many sketch points are stored in result.json (evenly by index, the ends
#: kept): the file stays proportional to the arcs, not to a dense input.
MAX_STORED_POINTS = 5000


def _stored_sketch(points, tangents):
    total = len(points)
    if total <= MAX_STORED_POINTS:
        return {"points": points, "tangents": tangents, "points_total": total}
    keep = np.unique(np.linspace(0, total - 1, MAX_STORED_POINTS).round().astype(int))
    return {"points": points[keep], "tangents": None if tangents is None else tangents[keep],
            "points_total": total, "points_stored": int(keep.size)}


def _one_line(exc):
    return " ".join(str(exc).split())


def _verify_stage(scene, spline, rest, material):
    """Forward statics from the scene's start; a failure to converge is a verification
    result (not verified, with the reason), not the end of the scene."""
    from ..statics import forward_statics

    initial = spline if scene.verify.start == "equilibrium" else None
    try:
        return forward_statics(spline.lengths, rest, material, theta0=spline.theta0,
                               origin=spline.origin, initial=initial, full_output=True)
    except SolverError as exc:
        return exc
    except RodoptError as exc:
        raise _rewrap(exc, f"{scene.source}: [verify]") from None


def _describe_fit(r):
    text = (f"{r.stats.get('method', '?')}, {r.spline.n_segments} arcs, rms error "
            f"{r.rms_error:.3g} m, max error {r.max_error:.3g} m")
    corners = r.stats.get("corners") or []
    if corners:
        text += (f"; {len(corners)} corner(s) in the sketch, which no G1 curve follows "
                 "(see the fit warnings)")
    return text


def _describe_inverse(r):
    text = f"{r.stats.get('method', '?')}, residual {r.residual:.3g}"
    if r.stats.get("iterations"):
        text += f", {r.stats['iterations']} iterations"
    if str(r.stats.get("method", "")).startswith("nlp"):
        built = r.stats.get("build_time") or 0.0
        text += f", solver built in {built:.2f} s" if built else ", solver reused"
    if r.stable is not None:
        text += (", stable" if r.stable else ", UNSTABLE") + \
            f", EI {r.material.EI:.4g}, EI_c {r.critical_stiffness:.4g} N m^2"
    if r.shape_error:
        text += f", shape error {r.shape_error:.3g} m"
    return text


def solve_scene(scene, *, progress=None):
    """Run the stages a scene asks for.

    Parameters
    ----------
    scene : Scene or path-like
        A validated scene, or a scene file to load.
    progress : callable, optional
        ``progress(scene_name, stage, seconds, text)`` after every stage.

    Returns
    -------
    SceneRun

    Raises
    ------
    SceneError, InputError, InfeasibleError, SolverError
        Messages start with the scene file and the table concerned.
    """
    from .._version import __version__

    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    clock = _Clock(scene.name, progress)
    t_start = time.perf_counter()
    points, tangents, context = clock.stage(
        "sketch", lambda: read_sketch(scene.sketch, scene.source)
        + (read_context(scene.sketch, scene.source),),
        lambda r: f"{len(r[0])} points" + (", tangents given" if r[1] is not None else "")
        + (f", {len(r[2])} context paths" if r[2] else ""))
    fit = clock.stage(
        "fit", lambda: _fit_stage(scene, points, tangents),
        _describe_fit)
    spline = fit.spline
    try:
        material = scene.material.material()
    except RodoptError as exc:
        raise _rewrap(exc, f"{scene.source}: [material]") from None
    inverse = clock.stage(
        "inverse", lambda: _inverse_stage(scene, spline, material),
        _describe_inverse)
    EI = _used_EI(inverse, material)
    used = material.with_EI(EI)
    equilibrium = inverse.equilibrium
    rest = np.asarray(inverse.rest_curvatures, dtype=float)
    want_stability = inverse.stable is not None

    sweep = None
    if want_stability and "stability" in scene.output.plots:
        sweep = clock.stage(
            "sweep", lambda: _sweep(equilibrium, used, EI, float(inverse.critical_stiffness),
                                    scene.output.sweep),
            lambda r: f"{len(r['EI'])} stiffness values")

    forward, verify = None, None
    if scene.verify is not None and scene.verify.forward:
        tol = scene.verify.tolerance or 1e-6 * equilibrium.length

        def describe(fw):
            if isinstance(fw, SolverError):
                return f"NOT VERIFIED: {_one_line(fw)}"
            err = float(np.max(np.hypot(*(fw.equilibrium.nodes() - equilibrium.nodes()).T)))
            return (f"forward statics lands {err:.3g} m from the inverse equilibrium"
                    + ("" if err <= tol else f" (more than the tolerance {tol:.3g} m)"))

        fw = clock.stage("verify", lambda: _verify_stage(scene, equilibrium, rest, used),
                         describe)
        if isinstance(fw, SolverError):
            verify = {"max_error": None, "rms_error": None, "tolerance": tol, "verified": False,
                      "start": scene.verify.start, "equilibrium": None,
                      "error": _one_line(fw), "stats": to_json_value(fw.stats or {})}
        else:
            forward, fstats = fw.equilibrium, fw.stats
            err = np.hypot(*(forward.nodes() - equilibrium.nodes()).T)
            verify = {"max_error": float(err.max()), "rms_error": float(np.sqrt(np.mean(err**2))),
                      "tolerance": tol, "verified": bool(err.max() <= tol),
                      "start": scene.verify.start, "equilibrium": _spline_dict(forward),
                      "stats": fstats}

    trajectory, animation = None, None
    if scene.animate is not None:
        trajectory = clock.stage(
            "animate", lambda: _animate(scene, inverse, used, progress),
            lambda tr: (f"{tr.t[-1]:g} s in {tr.stats['iterations']} steps of "
                        f"{tr.stats['dt']:.3g} s ({scene.animate.perturbation})"))
        animation = animation_summary(scene, trajectory, equilibrium)

    result = {
        "scene": scene.name,
        "source": str(scene.source),
        "description": scene.description,
        "rodopt_version": __version__,
        "lengths": spline.lengths,
        "curvatures": equilibrium.curvatures,
        "rest_curvatures": rest,
        "theta0": spline.theta0,
        "origin": spline.origin,
        "material": {"EI": EI, "rhoS": used.rhoS, "g": used.g, "EI_given": material.EI,
                     "section": scene.material.section},
        "stable": (bool(inverse.stable) if want_stability else None),
        "critical_stiffness": (float(inverse.critical_stiffness) if want_stability else None),
        "min_eigenvalue": (float(inverse.min_eigenvalue) if want_stability else None),
        "residual": float(inverse.residual),
        "shape_error": float(getattr(inverse, "shape_error", 0.0) or 0.0),
        "sketch": dict(_stored_sketch(points, tangents), tangents_given=tangents is not None,
                       context=context),
        "fit": {"segments": spline.n_segments, "rms_error": float(fit.rms_error),
                "rms_distance": float(fit.stats["rms_distance"]),
                "max_error": float(fit.max_error), "spline": _spline_dict(spline),
                "stats": _stats(fit)},
        "equilibrium": _spline_dict(equilibrium),
        "rest_shape": _spline_dict(ArcSpline(spline.lengths, rest, spline.theta0, spline.origin)),
        "statics": dict(scene.statics.options(), stability=scene.statics.stability),
        "stability_sweep": sweep,
        "verify": verify,
        "animation": animation,
        "solver": _stats(inverse),
        "timings": clock.timings,
    }
    result["timings"]["total"] = time.perf_counter() - t_start
    return SceneRun(scene=scene, result=to_json_value(result), fit=fit, inverse=inverse,
                    forward=forward, trajectory=trajectory)


# ---------------------------------------------------------------------------
# writing


#: The file that marks a folder as written by rodopt (only such a folder is replaced).
MARKER = ".rodopt"


def check_target(out_dir, name):
    """Why ``out_dir/<name>`` cannot receive a scene's outputs, or None.

    It may not exist yet, or be a folder that rodopt wrote (it holds
    :data:`MARKER`); anything else belongs to the user and is never replaced.
    ``out_dir`` must be writable (checked before any scene is solved).
    """
    final = Path(out_dir) / name
    if final.is_symlink() or (final.exists() and not final.is_dir()):
        return (f"{str(final)!r} exists and is not a folder rodopt wrote; remove it or choose "
                "another --out")
    if final.is_dir() and not (final / MARKER).is_file() and not _older_result(final):
        return (f"{str(final)!r} exists and was not written by rodopt (no {MARKER} marker in "
                "it); remove it or choose another --out")
    probe = Path(out_dir)
    while not probe.exists():
        probe = probe.parent
    if not os.access(probe, os.W_OK | os.X_OK):
        return f"cannot write in {str(probe)!r} (permission denied)"
    return None


def _older_result(folder):
    """A folder of a rodopt version before the marker: its result.json names the version."""
    try:
        return "rodopt_version" in json.loads((folder / "result.json").read_text(encoding="utf-8"))
    except (OSError, ValueError, TypeError):
        return False


def remove_stale(out_dir, name):
    """Remove the temporary folders of this scene left by a killed run (``.<name>.*.tmp|.old``)."""
    if not Path(out_dir).is_dir():
        return
    for path in Path(out_dir).glob(f".{name}.*"):
        if path.is_dir() and path.suffix in (".tmp", ".old"):
            shutil.rmtree(path, ignore_errors=True)


def write_outputs(run, out_dir, *, plots=True, progress=None):
    """Write ``out_dir/<name>/result.json`` and the pictures, atomically.

    Everything goes to a temporary folder inside ``out_dir`` first, which is
    renamed to ``<name>`` once complete, replacing an earlier result only if
    rodopt wrote it (:func:`check_target`). An interruption (KeyboardInterrupt,
    or SIGTERM under ``rodopt solve``) removes the temporary folder, so either
    the old result or the new one is there; temporary folders of killed runs
    are removed by the next run of the same scene.

    Returns
    -------
    Path
        The scene's output folder.
    """
    out_dir = Path(out_dir)
    final = out_dir / run.scene.name
    problem = check_target(out_dir, run.scene.name)
    if problem:
        raise InputError(f"--out: {problem}")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        remove_stale(out_dir, run.scene.name)
        tmp = Path(tempfile.mkdtemp(prefix=f".{run.scene.name}.", suffix=".tmp", dir=out_dir))
    except OSError as exc:
        raise InputError(f"--out: cannot create an output folder in {str(out_dir)!r} "
                         f"({exc.strerror or exc})") from None
    try:
        files, timings = [], {}
        if plots and run.scene.output.plots:
            from .. import plot

            t0 = time.perf_counter()
            files = plot.draw(run.result, tmp, run.scene.output.plots, run.scene.output.formats,
                              dpi=run.scene.output.dpi)
            timings["plots"] = dt = time.perf_counter() - t0
            if progress is not None:
                progress(run.scene.name, "plots", dt, ", ".join(files))
        if run.trajectory is not None:
            files += write_motion(run, tmp, plots, timings, progress)
        result = result_document(run, files, timings)
        text = json.dumps(result, indent=1, allow_nan=False)
        (tmp / "result.json").write_text(text + "\n", encoding="utf-8")
        (tmp / MARKER).write_text(f"written by rodopt {result.get('rodopt_version', '')}\n",
                                  encoding="utf-8")
        os.chmod(tmp, 0o755)
        old = None
        if final.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{run.scene.name}.", suffix=".old", dir=out_dir))
            os.replace(final, old / "previous")
        os.replace(tmp, final)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise InputError(f"--out: cannot write {str(final)!r} ({exc.strerror or exc})") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def result_document(run, files=(), timings=None):
    """The dict written as ``result.json``: ``run.result`` with its ``outputs``.

    Parameters
    ----------
    run : SceneRun
    files : sequence of str
        Pictures written beside ``result.json`` (listed after it in ``outputs``).
    timings : dict, optional
        Extra stage times (s) added to ``timings`` (the plots).
    """
    result = dict(run.result)
    if timings:
        result["timings"] = dict(result["timings"], **timings)
    result["outputs"] = ["result.json"] + list(files)
    return result


def run_scene(scene, out_dir, *, plots=True, progress=None):
    """Solve one scene and write its outputs; returns the result dict."""
    run = solve_scene(scene, progress=progress)
    folder = write_outputs(run, out_dir, plots=plots, progress=progress)
    return dict(run.result, folder=str(folder))
