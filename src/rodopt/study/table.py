"""The study's table on disk: part files per chunk, one Parquet and one CSV at the end.

Layout of the output folder ``DIR``::

    DIR/table.parquet     every case of the study, one row each (pyarrow)
    DIR/table.csv         the same rows
    DIR/parts/*.parquet   chunks finished since the last consolidation

Each finished chunk is written to a temporary file and renamed into
``parts/``, so a kill (even SIGKILL) loses at most the chunks in flight and
never leaves a half-written part. :func:`done_keys` reads the keys of the
table and of the parts; :func:`consolidate` merges them into the table
(rows ordered as the study's cases) and removes the parts.
"""

import os
import uuid
from pathlib import Path

from .case import INPUT_COLUMNS, OUTPUT_COLUMNS, TIMING_COLUMNS

__all__ = ["COLUMNS", "schema", "column_names", "write_part", "done_keys", "consolidate",
           "read_table", "TABLE", "CSV", "PARTS"]

TABLE, CSV, PARTS = "table.parquet", "table.csv", "parts"

_TYPES = {"points": "int64", "segments": "int64", "n_arcs": "int64",
          "fit_corners": "int64", "iterations": "int64", "index": "int64", "stable": "bool",
          "returns": "bool",
          **{c: "string" for c in ("source", "sketch", "glyph", "corners", "fit_method",
                                   "method", "stability", "stiffness", "status", "error",
                                   "method_used", "key", "rodopt_version")}}
#: Every column, in table order.
COLUMNS = (("index", "key") + INPUT_COLUMNS + OUTPUT_COLUMNS + TIMING_COLUMNS
           + ("rodopt_version",))


def column_names():
    """The table's column names (tuple of str)."""
    return COLUMNS


def schema():
    """The pyarrow schema of the table (float64 unless listed in ``_TYPES``)."""
    import pyarrow as pa

    kinds = {"int64": pa.int64(), "bool": pa.bool_(), "string": pa.string()}
    return pa.schema([(c, kinds.get(_TYPES.get(c), pa.float64())) for c in COLUMNS])


def _pa():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        from ..errors import StudyError

        raise StudyError("studies need pyarrow: pip install 'rodopt[study]'") from None
    return pa, pq


def write_part(out_dir, rows):
    """Write one chunk's rows as ``DIR/parts/part-<first index>-<id>.parquet``, atomically."""
    pa, pq = _pa()
    parts = Path(out_dir) / PARTS
    parts.mkdir(parents=True, exist_ok=True)
    names = schema().names
    # column lists, not from_pylist: ten times faster on rows of ~50 keys
    table = pa.Table.from_pydict({c: [r[c] for r in rows] for c in names}, schema=schema())
    first = min(r["index"] for r in rows)
    name = f"part-{first:09d}-{uuid.uuid4().hex[:8]}.parquet"
    tmp = parts / f".{name}.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, parts / name)
    return parts / name


def _part_files(out_dir):
    parts = Path(out_dir) / PARTS
    if not parts.is_dir():
        return []
    for stale in parts.glob(".*.tmp"):     # a chunk being written when the run was killed
        stale.unlink(missing_ok=True)
    return sorted(parts.glob("part-*.parquet"))


def _read(paths, columns=None):
    """The rows of several Parquet files as one table (read in parallel by pyarrow)."""
    _pa()
    import pyarrow.dataset as ds

    if not paths:
        return schema().empty_table().select(columns) if columns else schema().empty_table()
    data = ds.dataset([str(p) for p in paths], schema=schema(), format="parquet")
    return data.to_table(columns=columns)


def _files(out_dir):
    table = Path(out_dir) / TABLE
    return ([table] if table.is_file() else []) + _part_files(out_dir)


def done_keys(out_dir):
    """Keys of the rows already in ``DIR`` (table and parts): a set of str."""
    return set(_read(_files(out_dir), ["key"]).column("key").to_pylist())


def read_table(out_dir):
    """The consolidated table of ``DIR`` as a pyarrow Table."""
    return _read([Path(out_dir) / TABLE])


def consolidate(out_dir, order):
    """Merge the table and the parts into ``table.parquet`` and ``table.csv``.

    Parameters
    ----------
    out_dir : path-like
    order : dict
        Key -> case index of the study; rows of other keys (an earlier grid or
        rodopt version) are dropped, the rest sorted by index (its column
        rewritten to the current numbering).

    Returns
    -------
    pyarrow.Table
    """
    pa, pq = _pa()
    import pyarrow.compute as pc
    import pyarrow.csv as pcsv

    out_dir = Path(out_dir)
    parts = _part_files(out_dir)
    # the old table first: a key found twice keeps its first row
    merged = _read(([out_dir / TABLE] if (out_dir / TABLE).is_file() else []) + parts)
    keys = merged.column("key").to_pylist()
    seen, keep, index = set(), [], []
    for i, key in enumerate(keys):
        if key in order and key not in seen:
            seen.add(key)
            keep.append(i)
            index.append(order[key])
    merged = merged.take(pa.array(keep, pa.int64()))
    merged = merged.set_column(0, "index", pa.array(index, pa.int64()))
    merged = merged.take(pc.sort_indices(merged, [("index", "ascending")]))
    for name, write in ((TABLE, lambda t, p: pq.write_table(t, p)),
                        (CSV, lambda t, p: pcsv.write_csv(t, p))):
        tmp = out_dir / f".{name}.tmp"
        write(merged, tmp)
        os.replace(tmp, out_dir / name)
    for part in parts:
        part.unlink(missing_ok=True)
    try:
        (out_dir / PARTS).rmdir()
    except OSError:     # absent, or a part written by a concurrent run
        pass
    return merged
