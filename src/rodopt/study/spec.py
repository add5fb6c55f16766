"""Study files: TOML in, a validated :class:`StudySpec` and its grid of cases out.

A study (``models/studies/*.toml``, documented in ``docs/studies.md``) names
sources of sketches and a grid of parameters; every sketch is solved at every
grid point. Every problem raises :class:`rodopt.errors.StudyError` with one
line of the form ``FILE: [table].field: expected ..., got ...``, before
anything is computed or written.
"""

import itertools
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from .. import _validate as V
from ..errors import SceneError, StudyError
from ..fit.arcs import MAX_SEGMENTS
from ..fit.arcs import METHODS as FIT_METHODS
from ..io.toml_table import Table
from ..statics.problem import METHODS as STATICS_METHODS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised only on Python 3.10
    import tomli as tomllib

__all__ = ["SourceSpec", "StudySpec", "parse_study", "load_study", "grid_size", "expand_grid",
           "GRID_KEYS", "MAX_CASES", "SOURCE_KINDS", "HERSHEY_SCALE"]

#: Metres per Hershey font unit unless a source says otherwise: from the cap line to the
#: base line (21 units) a capital letter is 0.105 m tall.
HERSHEY_SCALE = 0.005
#: A study of more cases than this needs ``force=True`` (``--force``).
MAX_CASES = 1_000_000
#: Source kinds: the key that names them in a ``[[source]]`` table.
SOURCE_KINDS = ("hershey", "scenes", "folder")
#: Grid parameters, in the order they vary (the last fastest).
GRID_KEYS = ("EI", "young", "radius", "density", "rhoS", "g", "segments", "tolerance",
             "corners", "smoothing", "corner_angle", "max_curvature", "min_length",
             "fit_method", "rest_curvature_bounds", "curvature_bounds", "method", "stability", "stiffness",
             "stability_margin", "pull", "settle", "damping")
_SECTION = ("young", "radius", "density")
_STABILITY = ("check", "enforce", "any")
_STIFFNESS = ("given", "softest")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class SourceSpec:
    """One ``[[source]]`` table: where sketches come from.

    Attributes
    ----------
    kind : {"hershey", "scenes", "folder"}
    items : tuple of str or Path
        Font names (``hershey``), scene files (``scenes``) or one folder.
    scale : float
        Metres per input unit (``hershey`` and ``folder``; scenes carry their own).
    flip_y : bool
        Negate y on import (``folder``: CSV files are y up unless set; SVG files
        are always flipped, being y down).
    min_points : int
        Strokes with fewer distinct points are left out (``hershey``, ``folder``).
    max_sketches : int or None
        Only the first this many sketches of the source (after the filter).
    """

    kind: str
    items: tuple
    scale: float = 1.0
    flip_y: bool = False
    min_points: int = 3
    max_sketches: int | None = None

    @property
    def label(self):
        """The source column of the table: ``hershey:futural``, ``scene``, ``folder:NAME``."""
        if self.kind == "hershey":
            return "hershey"
        if self.kind == "scenes":
            return "scene"
        return f"folder:{Path(self.items[0]).name}"


@dataclass(frozen=True)
class StudySpec:
    """A validated study file.

    Attributes
    ----------
    name, description, source : str
    sources : tuple of SourceSpec
    grid : dict
        Parameter name (one of :data:`GRID_KEYS`) -> tuple of values; bounds are
        ``(lo, hi)`` tuples or None (no bound).
    chunk : int
        Cases per task sent to a worker (and per part file on disk).
    plots : tuple of (x, y) column-name pairs
    gallery : int
        Sketches drawn on each side of the gallery picture (0: none).
    """

    name: str
    description: str
    source: str
    sources: tuple
    grid: dict
    chunk: int = 64
    plots: tuple = ()
    gallery: int = 0


def _values(t, key, parse):
    """A grid entry: a scalar or a non-empty list of values, each checked by ``parse``."""
    raw = t.data[key]
    many = isinstance(raw, list) and not (key.endswith("_bounds") and _is_pair(raw))
    items = raw if many else [raw]
    if not items:
        raise t.error(key, "expected at least one value, got [] (an empty grid has no case)")
    out = []
    for i, item in enumerate(items):
        one = Table(t.source, t.name, {key: item}, (key,))
        value = parse(one, key)
        if value in out:
            raise t.error(key, f"expected distinct values, got {V.short(item, 40)} twice")
        out.append(value)
    return tuple(out)


def _is_pair(value):
    return (len(value) == 2 and all(not isinstance(v, (list, str, bool)) for v in value))


def _bounds(t, key):
    if t.data[key] == "none":
        return None
    return t.bounds(key, "1/m")


_PARSERS = {
    "EI": lambda t, k: t.real(k, positive=True),
    "young": lambda t, k: t.real(k, positive=True),
    "radius": lambda t, k: t.real(k, positive=True),
    "density": lambda t, k: t.real(k, nonnegative=True),
    "rhoS": lambda t, k: t.real(k, nonnegative=True),
    "g": lambda t, k: t.real(k, nonnegative=True),
    "segments": lambda t, k: t.integer(k, minimum=1, maximum=MAX_SEGMENTS),
    "tolerance": lambda t, k: t.real(k, positive=True),
    "corners": lambda t, k: t.string(k, options=("split", "round")),
    "smoothing": lambda t, k: t.real(k, positive=True),
    "corner_angle": lambda t, k: t.real(k, positive=True, maximum=180.0, unit=" (degrees)"),
    "max_curvature": lambda t, k: t.real(k, positive=True),
    "min_length": lambda t, k: t.real(k, positive=True),
    "fit_method": lambda t, k: t.string(k, options=FIT_METHODS),
    "rest_curvature_bounds": _bounds,
    "curvature_bounds": _bounds,
    "method": lambda t, k: t.string(k, options=STATICS_METHODS),
    "stability": lambda t, k: t.string(k, options=_STABILITY),
    "stiffness": lambda t, k: t.string(k, options=_STIFFNESS),
    "stability_margin": lambda t, k: t.real(k, nonnegative=True),
    "pull": lambda t, k: t.real(k, nonnegative=True),
    "settle": lambda t, k: t.real(k, positive=True, maximum=60.0, unit=" s"),
    "damping": lambda t, k: t.real(k, nonnegative=True),
}


def _grid(source, data, only_scenes):
    raw = data.get("grid")
    if raw is None:
        raise StudyError(f"{source}: [grid]: missing table (the parameters to vary)")
    if not isinstance(raw, dict):
        raise StudyError(f"{source}: [grid]: expected a table, got {V.short(raw, 40)}")
    t = Table(source, "grid", raw, GRID_KEYS)
    if not raw:
        raise t.error(None, "expected at least one parameter, got an empty table "
                            "(an empty grid has no case)")
    grid = {key: _values(t, key, _PARSERS[key]) for key in GRID_KEYS if key in raw}
    section = [k for k in _SECTION if k in grid]
    if section and ("EI" in grid or "rhoS" in grid):
        raise t.error(None, f"expected EI and rhoS, or young, radius and density, got "
                            f"{' and '.join([k for k in ('EI', 'rhoS') if k in grid] + section)}")
    if section and len(section) != 3:
        missing = [k for k in _SECTION if k not in grid][0]
        raise t.error(missing, "missing (a section needs young, radius and density)")
    if "segments" in grid and "tolerance" in grid:
        raise t.error(None, "expected segments or tolerance, got both")
    for key in ("settle", "damping"):
        if key in grid and "pull" not in grid:
            raise t.error(key, "only with pull (the dynamics run only for a pulled rod)")
    if not only_scenes:
        softest = grid.get("stiffness") == ("softest",)
        if not section and "rhoS" not in grid:
            raise t.error("rhoS", "missing (give EI and rhoS, or young, radius and density; "
                                  "only scene sources bring their own material)")
        if not section and "EI" not in grid and not softest:
            raise t.error("EI", "missing (required unless stiffness = \"softest\")")
        if "segments" not in grid and "tolerance" not in grid:
            raise t.error(None, "expected segments or tolerance, got neither (only scene "
                                "sources bring their own)")
    return grid


def _source_table(source, i, data, base):
    where = f"source.{i}" if i is not None else "source"
    if not isinstance(data, dict):
        raise StudyError(f"{source}: [{where}]: expected a table or a string, got "
                         f"{V.short(data, 40)}")
    allowed = SOURCE_KINDS + ("scale", "flip_y", "min_points", "max_sketches")
    t = Table(source, where, data, allowed)
    kinds = [k for k in SOURCE_KINDS if k in data]
    if len(kinds) != 1:
        raise t.error(None, f"expected exactly one of {', '.join(SOURCE_KINDS)}, got "
                            f"{' and '.join(kinds) if kinds else 'none'}")
    kind = kinds[0]
    common = dict(scale=t.real("scale", 1.0, positive=True),
                  flip_y=t.boolean("flip_y", False),
                  min_points=t.integer("min_points", 3, minimum=2),
                  max_sketches=t.integer("max_sketches", None, minimum=1))
    if kind == "hershey":
        from .sources import hershey_fonts

        fonts = t.strings("hershey", None, options=("*",) + hershey_fonts())
        if not fonts:
            raise t.expected("hershey", "a font name, a list of them or \"*\"", [])
        fonts = hershey_fonts() if "*" in fonts else fonts
        common["scale"] = t.real("scale", HERSHEY_SCALE, positive=True)
        return SourceSpec("hershey", tuple(fonts), **common)
    if kind == "scenes":
        names = data["scenes"]
        names = [names] if isinstance(names, str) else names
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            raise t.expected("scenes", "a scene file or a non-empty list of them", names)
        files = []
        for name in names:
            path = base / name
            if not path.is_file():
                raise t.error("scenes", f"no such scene file {name!r} (looked for {path})")
            files.append(path)
        return SourceSpec("scenes", tuple(files), **common)
    folder = data["folder"]
    if not isinstance(folder, str) or not folder:
        raise t.expected("folder", "a folder name", folder)
    path = base / folder
    if not path.is_dir():
        raise t.error("folder", f"no such folder {folder!r} (looked for {path})")
    return SourceSpec("folder", (path,), **common)


def _shorthand(source, i, text, base):
    """``"hershey:FONT"``, ``"hershey:*"`` (scale :data:`HERSHEY_SCALE`), ``"scene.toml"``
    or ``"folder/"``."""
    if not isinstance(text, str):
        return _source_table(source, i, text, base)
    if text.startswith("hershey:"):
        return _source_table(source, i, {"hershey": text[len("hershey:"):]}, base)
    if text.endswith(".toml"):
        return _source_table(source, i, {"scenes": text}, base)
    if (base / text).is_dir():
        return _source_table(source, i, {"folder": text}, base)
    raise StudyError(f"{source}: [source.{i}]: unknown source {text!r} (expected a scene file "
                     f"*.toml, a folder of CSV/SVG strokes, or a table with one of "
                     f"{', '.join(SOURCE_KINDS)})")


def _table(source, data, name, allowed):
    raw = data.get(name, {})
    if not isinstance(raw, dict):
        raise StudyError(f"{source}: [{name}]: expected a table, got {V.short(raw, 40)}")
    return Table(source, name, raw, allowed)


def _output(source, data):
    t = _table(source, data, "output", ("plots", "gallery"))
    raw = t.data
    plots = raw.get("plots", [])
    if (not isinstance(plots, list)
            or not all(isinstance(p, list) and len(p) == 2 and all(isinstance(c, str) for c in p)
                       for p in plots)):
        raise t.expected("plots", "a list of [x, y] column names", plots)
    from .table import column_names

    known = column_names()
    for pair in plots:
        for name in pair:
            if name not in known:
                raise t.error("plots", f"unknown column {name!r}{V.did_you_mean(name, known)}")
    return tuple(tuple(p) for p in plots), t.integer("gallery", 0, minimum=0, maximum=50)


def parse_study(data, source, folder=None):
    """Validate a parsed TOML document into a :class:`StudySpec`.

    Parameters
    ----------
    data : dict
        The TOML document.
    source : str
        Name used in error messages (the study file).
    folder : path-like, optional
        Folder that relative paths are resolved against (default: that of ``source``).
    """
    source = str(source)
    base = Path(folder) if folder is not None else Path(source).resolve().parent
    top = ("name", "description", "source", "grid", "run", "output")
    for key in data:
        if key not in top:
            raise StudyError(f"{source}: [{key}]: unknown table or key"
                             f"{V.did_you_mean(key, top)} (expected {', '.join(top)})")
    name = data.get("name", _stem_name(Path(source).stem))
    if not isinstance(name, str) or not _NAME.match(name):
        raise StudyError(f"{source}: name: expected letters, digits, '_', '.', '-', got "
                         f"{V.short(name, 40)}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise StudyError(f"{source}: description: expected a string, got "
                         f"{V.short(description, 40)}")
    raw = data.get("source")
    if raw is None or raw == []:
        raise StudyError(f"{source}: [source]: missing (where the sketches come from)")
    raw = raw if isinstance(raw, list) else [raw]
    sources = tuple(_shorthand(source, i, item, base) for i, item in enumerate(raw))
    grid = _grid(source, data, all(s.kind == "scenes" for s in sources))
    rt = _table(source, data, "run", ("chunk",))
    plots, gallery = _output(source, data)
    return StudySpec(name=name, description=description, source=source, sources=sources,
                     grid=grid, chunk=rt.integer("chunk", 64, minimum=1, maximum=100_000),
                     plots=plots, gallery=gallery)


def _stem_name(stem):
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", stem).strip("-.") or "study"


def load_study(path):
    """Read and validate a study file (relative paths: against its folder).

    Raises
    ------
    StudyError
        One line naming the file, the field and the problem.
    """
    source = str(path)
    p = Path(path)
    if not p.is_file():
        raise StudyError(f"{source}: no such study file")
    try:
        data = tomllib.loads(p.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise StudyError(f"{source}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{source}: invalid TOML: {exc}") from None
    except OSError as exc:
        raise StudyError(f"{source}: cannot read ({exc.strerror})") from None
    try:
        return parse_study(data, source, p.resolve().parent)
    except SceneError as exc:
        if isinstance(exc, StudyError):
            raise
        raise StudyError(str(exc)) from None


def grid_size(spec):
    """Number of grid points (without expanding them)."""
    return math.prod(len(v) for v in spec.grid.values())


def expand_grid(spec):
    """Grid points in a fixed order, each a dict of the parameters the grid sets.

    A section (``young``, ``radius``, ``density``) adds ``EI = E pi r^4/4`` and
    ``rhoS = density pi r^2``; the section values stay in the point.
    """
    keys = [k for k in GRID_KEYS if k in spec.grid]
    out = []
    for values in itertools.product(*(spec.grid[k] for k in keys)):
        point = dict(zip(keys, values))
        if "young" in point:
            r = point["radius"]
            point["EI"] = point["young"] * math.pi * r**4 / 4.0
            point["rhoS"] = point["density"] * math.pi * r**2
        out.append(point)
    return out
