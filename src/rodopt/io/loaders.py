r"""Sketches: reading drawn curves.

Loaders return a polyline ``(M, 2)`` as float64, y up by the conventions of
rodopt: :func:`load_csv` (rows ``x, y``, optionally ``tx, ty``),
:func:`load_svg` (one path of an SVG file, by id, transforms applied) and
:func:`load_svg_path` (an SVG path ``d`` string). The SVG ones need the
optional dependency ``svgpathtools`` (``pip install rodopt[svg]``) and flip y
by default, since SVG is y-down; all take a ``scale``.

The analysis of a polyline for the fit (arc length, noise, gates, tangents,
corners) is :class:`rodopt.fit.sketch.Sketch`, re-exported here.
"""

import math
from pathlib import Path

import numpy as np

from .. import _validate as V
from ..errors import InputError
from ..fit.sketch import Sketch

__all__ = ["Sketch", "load_csv", "load_svg", "load_svg_path"]


# ---------------------------------------------------------------------------
# loaders


def _finish(points, flip_y, scale):
    scale = V.real_scalar("scale", scale, positive=True)
    pts = np.array(points, dtype=float)
    if flip_y:
        pts[:, 1] = -pts[:, 1]
    return pts * scale


def load_csv(path, *, flip_y=False, scale=1.0, with_tangents=False):
    """Read a sketch from a CSV file of rows ``x, y`` (optionally ``x, y, tx, ty``).

    Commas, semicolons, tabs or spaces separate the columns; ``#`` starts a
    comment; one header line of non-numbers is allowed. A file whose rows are
    separated by semicolons with decimal commas (``0,0103;0,0107``, as some
    spreadsheets write) is read as such: with a semicolon in its first data row,
    commas are decimal points.

    Parameters
    ----------
    path : str or Path
    flip_y : bool
        Negate y (for y-down data such as screen or image coordinates).
    scale : float
        Multiply the coordinates (for example to convert to metres).
    with_tangents : bool
        Also return the tangent columns (None when the file has only two).

    Returns
    -------
    points : ndarray, shape (M, 2)
    tangents : ndarray, shape (M, 2) or None
        Only when ``with_tangents``.

    Raises
    ------
    InputError
        Naming the file and line of the first malformed row.
    """
    path = Path(path)
    rows = []
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"path: cannot read {str(path)!r} ({exc})") from None
    data_lines = [ln.split("#", 1)[0] for ln in text.splitlines()]
    first = next((ln for ln in data_lines if any(ch.isdigit() for ch in ln)), "")
    decimal_comma = ";" in first and "," in first
    for lineno, line in enumerate(text.splitlines(), 1):
        body = line.split("#", 1)[0]
        if decimal_comma:
            body = body.replace(",", ".").replace(";", " ").split()
        else:
            body = body.replace(",", " ").replace(";", " ").split()
        if not body:
            continue
        try:
            values = [float(c) for c in body]
        except ValueError:
            if not rows:
                continue
            raise InputError(f"{path.name}: line {lineno}: expected numbers, got {line.strip()!r}") from None
        if len(values) not in (2, 4) or (rows and len(values) != len(rows[0])):
            raise InputError(f"{path.name}: line {lineno}: expected 2 columns (x, y) or 4 "
                             f"(x, y, tx, ty), got {len(values)}")
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"{path.name}: line {lineno}: expected finite numbers, got {line.strip()!r}")
        rows.append(values)
    if not rows:
        raise InputError(f"{path.name}: expected rows x, y, got no data")
    arr = np.array(rows)
    points = _finish(arr[:, :2], flip_y, scale)
    if not with_tangents:
        return points
    tangents = None
    if arr.shape[1] == 4:
        tangents = arr[:, 2:].copy()
        if flip_y:
            tangents[:, 1] = -tangents[:, 1]
    return points, tangents


def _svgpathtools():
    try:
        import svgpathtools
    except ImportError:
        raise InputError("svg: reading SVG needs the optional dependency svgpathtools; "
                         "install it with `pip install rodopt[svg]`") from None
    return svgpathtools


def _sample_path(path, samples):
    """Points along an svgpathtools Path: evenly in arc length, or per segment."""
    segs = [seg for seg in path if seg.length() > 0]
    if not segs:
        raise InputError("svg: expected a path of positive length, got a zero-length path")
    for a, b in zip(segs[:-1], segs[1:]):
        if abs(a.end - b.start) > 1e-9 * (1.0 + abs(a.end)):
            raise InputError(f"svg: expected one continuous stroke, got a jump from "
                             f"{a.end} to {b.start}; split the path into separate paths")
    lengths = np.array([seg.length() for seg in segs])
    total = float(lengths.sum())
    # dense table of (segment, t) -> arc length, for inversion by interpolation
    table_t = np.linspace(0.0, 1.0, 257)
    tables = []
    for seg in segs:
        pts = np.asarray(seg.point(table_t))
        tables.append(np.concatenate(([0.0], np.cumsum(np.abs(np.diff(pts))))))
    if samples is None:
        out = [np.asarray(segs[0].point(np.array([0.0])))]
        for seg, length, tab in zip(segs, lengths, tables):
            if type(seg).__name__ == "Line":
                n = 1
            else:
                n = max(8, int(math.ceil(256 * length / total)))
            t = np.interp(np.linspace(0.0, tab[-1], n + 1)[1:], tab, table_t)
            out.append(np.asarray(seg.point(t)))
        z = np.concatenate(out)
    else:
        if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
            raise InputError(f"samples: expected an integer >= 2, got {samples!r}")
        starts = np.concatenate(([0.0], np.cumsum(lengths)))
        s = np.linspace(0.0, total, int(samples))
        k = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(segs) - 1)
        z = np.empty(s.size, dtype=complex)
        for j, (seg, length, tab) in enumerate(zip(segs, lengths, tables)):
            sel = k == j
            if sel.any():
                local = (s[sel] - starts[j]) / length * tab[-1]
                z[sel] = np.asarray(seg.point(np.interp(local, tab, table_t)))
    z = z[np.concatenate(([True], np.abs(np.diff(z)) > 0))]
    return np.column_stack((z.real, z.imag))


def load_svg_path(d, *, samples=None, flip_y=True, scale=1.0):
    """Points along an SVG path ``d`` string (one continuous stroke).

    Parameters
    ----------
    d : str
        Path data, for example ``"M 0 0 C 10 0, 20 10, 20 20"``.
    samples : int or None
        Number of points evenly spaced in arc length; None keeps every line
        vertex and samples curved segments densely (256 points per path length).
    flip_y : bool
        Negate y (SVG is y-down; rodopt is y-up).
    scale : float
        Multiply the coordinates (SVG user units to your length unit).

    Returns
    -------
    ndarray, shape (M, 2)
    """
    sp = _svgpathtools()
    if not isinstance(d, str) or not d.strip():
        raise InputError(f"d: expected SVG path data, got {d!r}")
    try:
        path = sp.parse_path(d)
    except Exception as exc:  # svgpathtools raises assorted types on bad syntax
        raise InputError(f"d: cannot parse SVG path data {d[:40]!r} ({exc})") from None
    return _finish(_sample_path(path, samples), flip_y, scale)


def load_svg(source, path_id=None, *, samples=None, flip_y=True, scale=1.0):
    """Points along one path of an SVG file (transforms applied).

    Parameters
    ----------
    source : str or Path
        The SVG file.
    path_id : str or None
        The ``id`` of the element to read; None requires the file to hold
        exactly one path-like element.
    samples, flip_y, scale
        As in :func:`load_svg_path`.

    Returns
    -------
    ndarray, shape (M, 2)
    """
    sp = _svgpathtools()
    source = Path(source)
    if not source.is_file():
        raise InputError(f"source: expected an SVG file, got {str(source)!r} (not found)")
    try:
        doc = sp.Document(str(source))
        ids = []
        doc.paths(path_filter=lambda e: ids.append(e.get("id")) or False)
        paths = doc.paths(path_filter=lambda e: path_id is None or e.get("id") == path_id)
    except Exception as exc:  # XML and SVG parsing errors
        raise InputError(f"source: cannot read SVG {source.name} ({exc})") from None
    if path_id is not None and not paths:
        known = ", ".join(repr(i) for i in ids if i) or "none"
        raise InputError(f"path_id: expected the id of a path in {source.name} "
                         f"(ids: {known}), got {path_id!r}")
    if len(paths) != 1:
        raise InputError(f"path_id: {source.name} holds {len(paths)} paths; name one by id")
    return _finish(_sample_path(paths[0], samples), flip_y, scale)
