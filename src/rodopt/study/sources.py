"""Sources of sketches for a study: Hershey fonts, scene files, folders of CSV/SVG strokes.

Every source becomes a list of :class:`Sketch` (polyline in metres, y up, the
rod clamped at its first point). Rules, the same for every run so that the
table's keys are stable:

* ``hershey``: the Hershey vector fonts of the ``hershey-fonts`` package. Each
  stroke of each glyph is one sketch, in the font's order (glyphs in the
  package's order, strokes as digitised). The package's coordinates are
  integers, y down (cap line -12, base line 9), so y is negated; ``scale``
  gives metres per unit. Repeated consecutive points are merged; a stroke
  with fewer than ``min_points`` distinct points (default 3: two-point strokes
  are plain straight bars) is left out and counted as skipped.
* ``scenes``: the sketch of each scene file (read by the scene pipeline: CSV,
  SVG or inline points, flip, scale, reverse); the scene's fit, material and
  statics settings are the defaults of the grid parameters that the study
  does not set. Given tangents are not used (the grid may change N); a scene whose
  points were gates (tangents given) keeps its N = points - 1 unless the grid sets one.
* ``folder``: every ``*.csv`` and ``*.svg`` file directly in the folder, in
  name order, one sketch each (an SVG file must hold one path). A file that
  cannot be read is still a sketch: its cases become error rows.
"""

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RodoptError, StudyError

__all__ = ["Sketch", "LoadedSource", "load_source", "hershey_fonts", "hershey_strokes"]


@dataclass(frozen=True)
class Sketch:
    """One sketch of a source.

    Attributes
    ----------
    source : str
        The ``source`` column: ``hershey:FONT``, ``scene``, ``folder:NAME``.
    sketch : str
        Identifier, unique within the study: ``FONT/CODE/STROKE`` for Hershey
        (CODE the glyph's character code), the scene's name, the file name.
    points : ndarray, shape (M, 2), or None
        Metres, y up; None when it could not be read (then ``error`` says why).
    glyph : str
        The glyph's character (Hershey), else "".
    defaults : dict
        Grid parameters taken from a scene file.
    error : str
    """

    source: str
    sketch: str
    points: object
    glyph: str = ""
    defaults: dict = field(default_factory=dict)
    error: str = ""


@dataclass(frozen=True)
class LoadedSource:
    """The sketches of one source and how many strokes the filter left out."""

    sketches: tuple
    skipped: int = 0


def _hershey():
    try:
        from HersheyFonts import HersheyFonts
    except ImportError:
        raise StudyError("hershey sources need the hershey-fonts package: "
                         "pip install 'rodopt[study]'") from None
    return HersheyFonts


@functools.lru_cache(maxsize=1)
def hershey_fonts():
    """Names of the fonts shipped by ``hershey-fonts`` (32 of them), in its order."""
    return tuple(_hershey()().default_font_names)


@functools.lru_cache(maxsize=64)
def hershey_strokes(font):
    """``(code, char, index, points)`` of every stroke of ``font``, in font units, y down.

    ``points`` is an integer array of shape (M, 2) exactly as the package gives it.
    """
    reader = _hershey()()
    reader.load_default_font(font)
    out = []
    for char, glyph in reader.all_glyphs.items():
        for j, stroke in enumerate(glyph.strokes):
            out.append((ord(char), char, j, np.array(stroke, dtype=np.int64).reshape(-1, 2)))
    return tuple(out)


def _distinct(points):
    """Points with repeated consecutive points merged."""
    if len(points) < 2:
        return points
    keep = np.ones(len(points), dtype=bool)
    keep[1:] = np.any(points[1:] != points[:-1], axis=1)
    return points[keep]


def _take(spec, sketches, skipped=0):
    if spec.max_sketches is not None:
        sketches = sketches[:spec.max_sketches]
    return LoadedSource(tuple(sketches), skipped)


def _load_hershey(spec):
    sketches, skipped = [], 0
    for font in spec.items:
        for code, char, j, raw in hershey_strokes(font):
            pts = _distinct(raw)
            if len(pts) < spec.min_points:
                skipped += 1
                continue
            xy = pts.astype(float) * [spec.scale, -spec.scale]
            sketches.append(Sketch(f"hershey:{font}", f"{font}/{code}/{j}", xy, glyph=char))
    return _take(spec, sketches, skipped)


def _scene_defaults(scene):
    d = {"EI": scene.material.EI, "rhoS": scene.material.rhoS, "g": scene.material.g,
         "segments": scene.fit.segments, "tolerance": scene.fit.tolerance,
         "smoothing": scene.fit.smoothing, "corner_angle": scene.fit.corner_angle,
         "max_curvature": scene.fit.max_curvature, "min_length": scene.fit.min_length,
         "fit_method": scene.fit.method,
         "rest_curvature_bounds": scene.statics.rest_curvature_bounds,
         "curvature_bounds": scene.statics.curvature_bounds,
         "method": scene.statics.method,
         "stability": "check" if scene.statics.stability == "none" else scene.statics.stability,
         "stiffness": scene.statics.stiffness}
    if scene.statics.stability_margin is not None:
        d["stability_margin"] = scene.statics.stability_margin
    if scene.material.section:
        d.update(scene.material.section)
    return {k: v for k, v in d.items() if v is not None}


def _load_scenes(spec, study_source):
    from ..io.pipeline import read_sketch
    from ..io.scene import load_scene

    sketches = []
    for path in spec.items:
        try:
            scene = load_scene(path)
            points, _ = read_sketch(scene.sketch, scene.source)
        except RodoptError as exc:
            raise StudyError(f"{study_source}: [source].scenes: {exc}") from None
        defaults = _scene_defaults(scene)
        if scene.sketch.tangents is not None and "segments" not in defaults:
            defaults["segments"] = len(points) - 1     # the scene's N: its points were gates
        sketches.append(Sketch("scene", scene.name, points, defaults=defaults))
    return _take(spec, sketches)


def _load_file(path, spec):
    from ..io import loaders

    if path.suffix.lower() == ".csv":
        pts = loaders.load_csv(path, flip_y=spec.flip_y, scale=spec.scale)
    else:
        pts = loaders.load_svg(path, scale=spec.scale)
    return _distinct(np.asarray(pts, dtype=float))


def _load_folder(spec):
    folder = Path(spec.items[0])
    label = spec.label
    files = sorted(p for p in folder.iterdir()
                   if p.is_file() and p.suffix.lower() in (".csv", ".svg"))
    sketches, skipped = [], 0
    for path in files:
        try:
            pts = _load_file(path, spec)
        except RodoptError as exc:
            sketches.append(Sketch(label, path.name, None, error=" ".join(str(exc).split())))
            continue
        if len(pts) < spec.min_points:
            skipped += 1
            continue
        sketches.append(Sketch(label, path.name, pts))
    return _take(spec, sketches, skipped)


def load_source(spec, study_source="study"):
    """The sketches of one :class:`~rodopt.study.spec.SourceSpec`.

    Raises
    ------
    StudyError
        A scene file of the source is invalid, or a package is missing.
    """
    if spec.kind == "hershey":
        return _load_hershey(spec)
    if spec.kind == "scenes":
        return _load_scenes(spec, study_source)
    return _load_folder(spec)
