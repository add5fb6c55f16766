"""Scene files: TOML in, validated frozen dataclasses out.

A scene (``models/*.toml``) describes one job of the pipeline: a sketch, how
to fit arcs to it, the rod's material, the inverse statics to solve, whether
to verify the result by forward statics, and which pictures to draw. Every
table is documented field by field in ``docs/scenes.md``.

Every problem with a scene raises :class:`rodopt.errors.SceneError` with a
one-line message of the form::

    FILE: [table].field: expected ..., got ...

Unknown tables and keys are errors too, with a "did you mean" hint. Paths
in a scene are relative to the scene file. Loading checks that the files a
scene names exist; their content is read by the pipeline's sketch stage.
"""

import math
import re
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .. import _validate as V
from ..errors import SceneError
from .toml_table import Table as _Table
from ..fit.arcs import MAX_SEGMENTS
from ..fit.arcs import METHODS as FIT_METHOD_NAMES
from ..statics.problem import METHODS as STATICS_METHOD_NAMES
from ..statics.problem import STABILITY
from ..dynamics.simulate import INTEGRATORS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised only on Python 3.10
    import tomli as tomllib

__all__ = [
    "Scene",
    "SketchSpec",
    "FitSpec",
    "MaterialSpec",
    "StaticsSpec",
    "VerifySpec",
    "OutputSpec",
    "load_scene",
    "parse_scene",
    "PLOTS",
    "FORMATS",
]

#: Pictures the pipeline can draw (``[output].plots``).
PLOTS = ("overview", "curvature", "stability")
#: Picture formats (``[output].formats``).
FORMATS = ("png", "svg", "pdf")
#: ``[fit].method``, ``[statics].method`` and ``[statics].stability`` accept the
#: library's own lists; ``[fit].segments`` is capped by the fit's own limit.
FIT_METHODS = FIT_METHOD_NAMES
STATICS_METHODS = STATICS_METHOD_NAMES
#: Largest ``[output].sweep`` (one stability analysis per value).
MAX_SWEEP = 1000
STIFFNESS = ("given", "softest")

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


# ---------------------------------------------------------------------------
# one frozen dataclass per table


@dataclass(frozen=True)
class SketchSpec:
    """``[sketch]``: where the drawn curve comes from.

    Exactly one of ``points`` (inline, shape (n, 2)), ``file`` (CSV) or
    ``svg`` (with the id of one of its paths in ``path``) is set.
    Coordinates are multiplied by ``scale`` (to metres) after the optional
    y-flip. ``reverse`` clamps the rod at the last drawn point instead of
    the first. ``tangents`` (shape (n, 2)) skip tangent estimation.
    ``context`` (SVG only): ids of other paths of the drawing, drawn in the
    overview picture behind the rod (the character a tail belongs to).
    """

    points: np.ndarray | None = None
    file: Path | None = None
    svg: Path | None = None
    path: str | None = None
    samples: int | None = None
    tangents: np.ndarray | None = None
    scale: float = 1.0
    flip_y: bool = False
    reverse: bool = False
    context: tuple = ()


@dataclass(frozen=True)
class FitSpec:
    """``[fit]``: arguments of :func:`rodopt.fit_arcs` (lengths in metres).

    ``smoothing`` (m, half-width of the tangent-estimation window) and
    ``corner_angle`` (degrees; direction change reported as a corner) go to
    :class:`rodopt.FitOptions`.
    """

    segments: int | None = None
    tolerance: float | None = None
    max_curvature: float | None = None
    min_length: float | None = None
    method: str = "auto"
    smoothing: float | None = None
    corner_angle: float | None = None

    def options(self):
        """A :class:`rodopt.FitOptions`, or None for the defaults."""
        if self.smoothing is None and self.corner_angle is None:
            return None
        from ..fit.arcs import FitOptions

        kwargs = {}
        if self.smoothing is not None:
            kwargs["smoothing"] = self.smoothing
        if self.corner_angle is not None:
            kwargs["corner_angle"] = math.radians(self.corner_angle)
        return FitOptions(**kwargs)


@dataclass(frozen=True)
class MaterialSpec:
    """``[material]``: ``EI`` (N m^2) and ``rhoS`` (kg/m), or a solid round
    section ``young`` (Pa), ``radius`` (m), ``density`` (kg/m^3); ``g`` (m/s^2).
    ``EI`` may be omitted only with ``[statics].stiffness = "softest"``."""

    EI: float | None
    rhoS: float
    g: float = 9.81
    section: dict | None = None

    def material(self):
        from ..material import Material

        return Material(EI=self.EI, rhoS=self.rhoS, g=self.g)


@dataclass(frozen=True)
class StaticsSpec:
    """``[statics]``: arguments of :func:`rodopt.inverse_statics`.

    ``stability = "none"`` asks for no stability analysis at all (no Hessian).
    ``stability_margin`` (``m``: stable means ``EI >= (1+m) EI_c``),
    ``smoothness`` (weight of the k0 smoothness term of the NLP),
    ``stiffness_bounds`` (``[EI_min, EI_max]`` for softest, N m^2) and
    ``shape_tolerance`` (rms node error allowed with softest, m) are passed on
    when given; ``None`` keeps the library default.
    """

    rest_curvature_bounds: tuple | None = None
    curvature_bounds: tuple | None = None
    stability: str = "check"
    stiffness: str = "given"
    method: str = "auto"
    stability_margin: float | None = None
    smoothness: float | None = None
    stiffness_bounds: tuple | None = None
    shape_tolerance: float | None = None

    def options(self):
        """Keyword arguments for :func:`rodopt.inverse_statics`.

        ``stability = "none"`` skips the analysis where only the closed form runs
        (no bounds, given EI); where an NLP runs it is "check".
        """
        closed = (not self.bounded and self.stiffness == "given"
                  and self.method in ("auto", "closed-form"))
        stability = self.stability if self.stability != "none" or closed else "check"
        out = {"rest_curvature_bounds": self.rest_curvature_bounds,
               "curvature_bounds": self.curvature_bounds,
               "stability": stability,
               "stiffness": self.stiffness, "method": self.method}
        for key in ("stability_margin", "smoothness", "stiffness_bounds", "shape_tolerance"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        return out

    @property
    def bounded(self):
        return self.rest_curvature_bounds is not None or self.curvature_bounds is not None


@dataclass(frozen=True)
class VerifySpec:
    """``[verify]``: forward statics from the rest shape back to the sketch.

    ``tolerance`` (m) is the largest node distance between the forward
    equilibrium and the inverse-statics equilibrium counted as "verified";
    ``None`` means ``1e-6`` times the rod length. ``start``: Newton starts
    from the rest shape (``"rest"``: the rod released under gravity) or from
    the inverse-statics equilibrium (``"equilibrium"``: a fixed-point check).
    """

    forward: bool = True
    tolerance: float | None = None
    start: str = "rest"


#: Perturbations an ``[animate]`` table can ask for.
PERTURBATIONS = ("pull", "shake", "release", "none")


@dataclass(frozen=True)
class AnimateSpec:
    """``[animate]``: move the solved rod and film it.

    ``perturbation``: ``"pull"`` (a tip force ``pull`` in N, default a downward
    ``q L / 2``, until ``until`` s), ``"shake"`` (the clamp shaken sideways by
    ``amplitude`` m, default ``L / 20``, at ``frequency`` Hz until ``until`` s),
    ``"release"`` (from the rest shape, the rod falls into its equilibrium),
    ``"none"`` (the equilibrium held: it must not move). ``damping`` is the
    ratio of :func:`rodopt.simulate`; ``integrator`` and ``dt`` are passed on.
    ``gif``: write ``animation.gif`` (and ``animation.mp4`` when ffmpeg exists
    and ``mp4`` is true).
    """

    duration: float = 4.0
    fps: int = 25
    damping: float = 0.3
    perturbation: str = "pull"
    pull: tuple | None = None
    until: float = 0.5
    amplitude: float | None = None
    frequency: float = 2.0
    integrator: str = "midpoint"
    dt: float | None = None
    gif: bool = True
    mp4: bool = False


@dataclass(frozen=True)
class OutputSpec:
    """``[output]``: which pictures, in which formats, at which resolution."""

    plots: tuple = PLOTS
    formats: tuple = ("png",)
    dpi: int = 120
    sweep: int = 41


@dataclass(frozen=True)
class Scene:
    """A validated scene.

    Attributes
    ----------
    name : str
        Output folder name (``[name]`` key, else the file stem).
    source : str
        The scene file as given (used in messages).
    """

    name: str
    source: str
    description: str
    sketch: SketchSpec
    fit: FitSpec
    material: MaterialSpec
    statics: StaticsSpec
    verify: VerifySpec | None
    output: OutputSpec = field(default_factory=OutputSpec)
    animate: AnimateSpec | None = None

    @property
    def folder(self):
        """Path: folder the scene's relative paths are resolved against."""
        return Path(self.source).resolve().parent


# ---------------------------------------------------------------------------
# parsing

_TOP = ("name", "description", "sketch", "fit", "material", "statics", "verify", "output",
        "animate")
_TABLES = ("sketch", "fit", "material", "statics", "verify", "output", "animate")


def _sketch(t, base):
    sources = [k for k in ("points", "file", "svg") if t.has(k)]
    if len(sources) != 1:
        got = "none" if not sources else " and ".join(sources)
        raise t.error(None, f"expected exactly one of points, file, svg, got {got}")
    points = t.points("points", min_points=2)
    csv = t.file("file", base)
    svg = t.file("svg", base)
    path = t.string("path")
    if path is not None and svg is None:
        raise t.error("path", "only allowed with svg = \"FILE.svg\"")
    samples = t.integer("samples", minimum=2)
    if samples is not None and svg is None:
        raise t.error("samples", "only allowed with svg = \"FILE.svg\"")
    tangents = t.points("tangents", min_points=1)
    if tangents is not None:
        if points is None:
            raise t.error("tangents", "only allowed with inline points (a CSV file gives "
                                      "tangents as columns tx, ty)")
        if tangents.shape != points.shape:
            raise t.error("tangents", f"expected one tangent per point ({points.shape[0]}), "
                                      f"got {tangents.shape[0]}")
        norms = np.hypot(tangents[:, 0], tangents[:, 1])
        if (norms == 0).any():
            raise t.error("tangents", f"expected non-zero vectors, got [0, 0] at "
                                      f"index {int(np.argmax(norms == 0))}")
    context = ()
    if t.has("context"):
        if svg is None:
            raise t.error("context", "only allowed with svg = \"FILE.svg\"")
        value = t.data["context"]
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise t.expected("context", "a list of SVG path ids", value)
        context = tuple(value)
    return SketchSpec(points=points, file=csv, svg=svg, path=path, samples=samples,
                      context=context,
                      tangents=tangents, scale=t.real("scale", 1.0, positive=True),
                      flip_y=t.boolean("flip_y", svg is not None),
                      reverse=t.boolean("reverse", False))


def _fit(t, sketch):
    if t.has("segments") and t.has("tolerance"):
        raise t.error(None, "expected segments or tolerance, got both")
    spec = FitSpec(segments=t.integer("segments", minimum=1, maximum=MAX_SEGMENTS),
                   tolerance=t.real("tolerance", positive=True),
                   max_curvature=t.real("max_curvature", positive=True),
                   min_length=t.real("min_length", positive=True),
                   method=t.string("method", "auto", options=FIT_METHODS),
                   smoothing=t.real("smoothing", positive=True),
                   corner_angle=t.real("corner_angle", positive=True, maximum=180.0,
                                       unit=" (degrees)"))
    if sketch.tangents is not None:
        gates = sketch.tangents.shape[0]
        if spec.tolerance is not None:
            raise t.error("tolerance", "not allowed with [sketch].tangents (the points are the "
                                       "gates, so N is fixed); give segments or nothing")
        if spec.segments is not None and spec.segments != gates - 1:
            raise t.error("segments", f"expected {gates - 1} with [sketch].tangents (the points "
                                      f"are the gates), got {spec.segments}")
    elif sketch.file is None and spec.segments is None and spec.tolerance is None:
        raise t.error(None, "expected segments or tolerance, got neither")
    return spec


def _material(t, softest):
    section_keys = ("young", "radius", "density")
    direct = [k for k in ("EI", "rhoS") if t.has(k)]
    section = [k for k in section_keys if t.has(k)]
    g = t.real("g", 9.81, nonnegative=True)
    if direct and section:
        raise t.error(None, f"expected EI and rhoS, or young, radius and density, "
                            f"got {' and '.join(direct + section)}")
    if section:
        missing = [k for k in section_keys if not t.has(k)]
        if missing:
            raise t.error(missing[0], "missing (a section needs young, radius and density)")
        young = t.real("young", positive=True)
        radius = t.real("radius", positive=True)
        density = t.real("density", nonnegative=True)
        EI = young * math.pi * radius**4 / 4.0
        return MaterialSpec(EI=EI, rhoS=density * math.pi * radius**2, g=g,
                            section={"young": young, "radius": radius, "density": density})
    if not t.has("rhoS"):
        raise t.error("rhoS", "missing (give EI and rhoS, or young, radius and density)")
    if not t.has("EI") and not softest:
        raise t.error("EI", "missing (required unless [statics].stiffness = \"softest\")")
    return MaterialSpec(EI=t.real("EI", positive=True), rhoS=t.real("rhoS", nonnegative=True), g=g)


def _statics(t):
    stiffness = t.string("stiffness", "given", options=STIFFNESS)
    stability = t.string("stability", "check", options=STABILITY)
    for key in ("stiffness_bounds", "shape_tolerance"):
        if t.has(key) and stiffness != "softest":
            raise t.error(key, "only allowed with stiffness = \"softest\"")
    if stiffness == "softest" and stability == "none":
        raise t.error("stability", "expected \"check\" or \"enforce\" with "
                                   "stiffness = \"softest\", got \"none\"")
    ei_bounds = t.bounds("stiffness_bounds", "N m^2")
    if ei_bounds is not None and ei_bounds[0] < 0:
        raise t.expected("stiffness_bounds", "EI_min >= 0", list(ei_bounds))
    return StaticsSpec(
        rest_curvature_bounds=t.bounds("rest_curvature_bounds", "1/m"),
        curvature_bounds=t.bounds("curvature_bounds", "1/m"),
        stability=stability, stiffness=stiffness,
        method=t.string("method", "auto", options=STATICS_METHODS),
        stability_margin=t.real("stability_margin", nonnegative=True),
        smoothness=t.real("smoothness", nonnegative=True),
        stiffness_bounds=ei_bounds,
        shape_tolerance=t.real("shape_tolerance", nonnegative=True))


def _verify(t):
    return VerifySpec(forward=t.boolean("forward", True),
                      tolerance=t.real("tolerance", positive=True),
                      start=t.string("start", "rest", options=("rest", "equilibrium")))


def _animate(t):
    pull = None
    if t.has("pull"):
        pull = V.finite_pair(t.data["pull"])
        if pull is None:
            raise t.expected("pull", "a tip force [fx, fy] of two finite numbers (N)",
                             t.data["pull"])
    perturbation = t.string("perturbation", "pull", options=PERTURBATIONS)
    for key, needs in (("pull", "pull"), ("amplitude", "shake"), ("frequency", "shake")):
        if t.has(key) and perturbation != needs:
            raise t.error(key, f"only allowed with perturbation = \"{needs}\"")
    duration = t.real("duration", 4.0, positive=True, maximum=600.0, unit=" s")
    fps = t.integer("fps", 25, minimum=1, maximum=120)
    dt = t.real("dt", positive=True)
    if dt is not None and dt > duration:
        raise t.expected("dt", f"at most the duration {duration:g} s", dt)
    return AnimateSpec(duration=duration, fps=fps,
                       damping=t.real("damping", 0.3, nonnegative=True),
                       perturbation=perturbation, pull=pull,
                       until=t.real("until", 0.5, nonnegative=True),
                       amplitude=t.real("amplitude", positive=True),
                       frequency=t.real("frequency", 2.0, positive=True),
                       integrator=t.string("integrator", "midpoint", options=INTEGRATORS),
                       dt=dt, gif=t.boolean("gif", True), mp4=t.boolean("mp4", False))


def _output(t, statics):
    default = PLOTS if statics.stability != "none" else ("overview", "curvature")
    plots = t.strings("plots", default, options=PLOTS)
    if "stability" in plots and statics.stability == "none":
        raise t.error("plots", "'stability' needs [statics].stability = \"check\" or \"enforce\", "
                               "got \"none\"")
    dpi = t.integer("dpi", 120, minimum=20)
    if dpi > 1200:
        raise t.expected("dpi", "an integer <= 1200", dpi)
    return OutputSpec(plots=plots, formats=t.strings("formats", ("png",), options=FORMATS),
                      dpi=dpi, sweep=t.integer("sweep", 41, minimum=3, maximum=MAX_SWEEP))


def _name_from_stem(stem):
    """A folder name from a file stem: accents dropped, other characters outside
    letters, digits, '_', '.', '-' replaced by '-' (``my scene é`` -> ``my-scene-e``)."""
    import unicodedata

    ascii_stem = unicodedata.normalize("NFKD", stem).encode("ascii", "ignore").decode()
    name = re.sub(r"[^A-Za-z0-9_.-]+", "-", ascii_stem).strip("-.")
    return name or "scene"


def _sub(source, data, name, allowed):
    value = data.get(name, {})
    if not isinstance(value, dict):
        raise SceneError(f"{source}: [{name}]: expected a table, got {V.short(value, 60)}")
    return _Table(source, name, value, allowed)


_KEYS = {
    "sketch": tuple(f.name for f in fields(SketchSpec)),
    "fit": tuple(f.name for f in fields(FitSpec)),
    "material": ("EI", "rhoS", "young", "radius", "density", "g"),
    "statics": tuple(f.name for f in fields(StaticsSpec)),
    "verify": tuple(f.name for f in fields(VerifySpec)),
    "output": tuple(f.name for f in fields(OutputSpec)),
    "animate": tuple(f.name for f in fields(AnimateSpec)),
}


def parse_scene(data, source, folder=None):
    """Validate a parsed TOML document into a :class:`Scene`.

    Parameters
    ----------
    data : dict
        The TOML document.
    source : str
        Name used in error messages (the scene file).
    folder : path-like, optional
        Folder relative paths are resolved against (default: the folder of
        ``source``).
    """
    source = str(source)
    base = Path(folder) if folder is not None else Path(source).resolve().parent
    for key in data:
        if key not in _TOP:
            kind = "table" if isinstance(data[key], dict) else "key"
            hint = V.did_you_mean(key, _TABLES if kind == "table" else _TOP)
            raise SceneError(f"{source}: [{key}]: unknown {kind}{hint} "
                             f"(expected tables {', '.join(_TABLES)} and keys name, description)")
    for required in ("sketch", "material"):
        if required not in data:
            raise SceneError(f"{source}: [{required}]: missing table")
    top = _Table(source, "scene", {k: v for k, v in data.items() if k in ("name", "description")},
                 ("name", "description"))
    given = "name" in top.data
    name = top.string("name", None) if given else _name_from_stem(Path(source).stem)
    if not _NAME.match(name):
        raise SceneError(f"{source}: name: expected letters, digits, '_', '.', '-' "
                         f"(a folder name), got {name!r}")
    tables = {n: _sub(source, data, n, _KEYS[n]) for n in _TABLES}
    statics = _statics(tables["statics"])
    sketch = _sketch(tables["sketch"], base)
    return Scene(
        name=name,
        source=source,
        description=top.string("description", ""),
        sketch=sketch,
        fit=_fit(tables["fit"], sketch),
        material=_material(tables["material"], statics.stiffness == "softest"),
        statics=statics,
        verify=_verify(tables["verify"]) if "verify" in data else None,
        output=_output(tables["output"], statics),
        animate=_animate(tables["animate"]) if "animate" in data else None,
    )


def load_scene(path):
    """Read and validate a scene file.

    Parameters
    ----------
    path : path-like
        A ``.toml`` file; relative paths inside it are resolved against its folder.

    Returns
    -------
    Scene

    Raises
    ------
    SceneError
        One line naming the file, the field and the problem.
    """
    source = str(path)
    p = Path(path)
    if p.is_dir():
        raise SceneError(f"{source}: expected a scene file, got a folder")
    if not p.is_file():
        raise SceneError(f"{source}: no such scene file")
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(f"{source}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise SceneError(f"{source}: cannot read ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{source}: invalid TOML: {exc}") from None
    return parse_scene(data, source, p.resolve().parent)
