"""Standard pictures of a study table (matplotlib, imported when drawing).

* :func:`plot_output`: any output column against any input column. Rows are
  grouped by the input's value; a boolean output is drawn as the fraction of
  true among the rows that have it, a number as the median with the
  interquartile range. Numeric inputs are a line (log axis when the values span
  more than two decades), text inputs bars.
* :func:`gallery`: the sketches needing the softest and the stiffest rod to
  hang as drawn, ranked by the median of ``ec_per_weight`` (``EI_c / (rhoS
  g)``, m^3: the critical stiffness per unit weight, a property of the shape
  alone), over the sketch's rows with status ``ok``.
"""

from pathlib import Path

import numpy as np

__all__ = ["plot_output", "gallery", "draw_study"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _columns(table, *names):
    return [table.column(n).to_pylist() for n in names]


def _groups(xs, ys):
    groups = {}
    for x, y in zip(xs, ys):
        if x is not None and y is not None:
            groups.setdefault(x, []).append(y)
    return dict(sorted(groups.items()))


def plot_output(table, x, y, ax=None):
    """Draw output column ``y`` against input column ``x`` of a study table.

    Parameters
    ----------
    table : pyarrow.Table
    x, y : str
        Column names.
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib Axes
    """
    plt = _plt()
    if ax is None:
        ax = plt.figure(figsize=(6.0, 3.6), layout="constrained").add_subplot()
    xs, ys = _columns(table, x, y)
    groups = _groups(xs, ys)
    if not groups:
        ax.text(0.5, 0.5, f"no rows with both {x} and {y}", ha="center", transform=ax.transAxes)
        return ax
    keys = list(groups)
    boolean = all(isinstance(v, bool) for vals in groups.values() for v in vals)
    if boolean:
        mid = [float(np.mean(vals)) for vals in groups.values()]
        lo = hi = None
        label = f"fraction {y}"
    else:
        arrays = [np.asarray(vals, dtype=float) for vals in groups.values()]
        mid = [float(np.median(a)) for a in arrays]
        lo = [float(np.percentile(a, 25)) for a in arrays]
        hi = [float(np.percentile(a, 75)) for a in arrays]
        label = f"{y} (median, IQR)"
    numeric = all(isinstance(k, (int, float)) and not isinstance(k, bool) for k in keys)
    if numeric:
        kx = np.asarray(keys, dtype=float)
        ax.plot(kx, mid, "o-")
        if lo is not None:
            ax.fill_between(kx, lo, hi, alpha=0.25)
        if kx.min() > 0 and kx.max() >= 8 * kx.min():     # a doubling grid or wider
            ax.set_xscale("log")
    else:
        pos = np.arange(len(keys))
        err = None if lo is None else [np.subtract(mid, lo), np.subtract(hi, mid)]
        ax.bar(pos, mid, yerr=err, capsize=2)
        ax.set_xticks(pos, [str(k) for k in keys], rotation=60, ha="right", fontsize=7)
    vals = np.asarray(mid + (hi or []) + (lo or []), dtype=float)
    vals = vals[vals > 0]
    if not boolean and vals.size and vals.max() > 100 * vals.min():
        # values of many decades: log axis over at most six of them (zeros are not drawn)
        ax.set_yscale("log")
        ax.set_ylim(bottom=max(vals.min(), 1e-6 * vals.max()) / 2)
    ax.set(xlabel=x, ylabel=label)
    ax.grid(True, alpha=0.3)
    return ax


def _ranked(table):
    """(sketch id, median ec_per_weight) of every sketch with an ok row, softest first;
    ties (many strokes hang with any rod: EI_c = 0) longest stroke first."""
    ids, status, ec, length = _columns(table, "sketch", "status", "ec_per_weight", "length")
    per, longest = {}, {}
    for i, s, e, n in zip(ids, status, ec, length):
        if s == "ok" and e is not None:
            per.setdefault(i, []).append(e)
            longest[i] = max(longest.get(i, 0.0), n or 0.0)
    ranked = [(k, float(np.median(v))) for k, v in per.items()]
    return sorted(ranked, key=lambda t: (t[1], -longest[t[0]], t[0]))


def gallery(table, sketches, count=5):
    """The ``count`` sketches that hang as drawn with the softest rods, and the ``count``
    needing the stiffest, as drawn (clamp at the dot).

    Parameters
    ----------
    table : pyarrow.Table
    sketches : list of Sketch
        The study's sketches (their points are drawn).
    count : int

    Returns
    -------
    matplotlib Figure
    """
    plt = _plt()
    ranked = _ranked(table)
    points = {s.sketch: s.points for s in sketches}
    count = max(1, min(count, (len(ranked) + 1) // 2))
    rows = [("hang as drawn with the softest rod", ranked[:count]),
            ("need the stiffest rod", ranked[::-1][:count])]
    fig, axes = plt.subplots(2, count, figsize=(1.9 * count, 4.4), layout="constrained",
                             squeeze=False)
    for r, (title, items) in enumerate(rows):
        for c in range(count):
            ax = axes[r][c]
            ax.set_axis_off()
            if c >= len(items):
                continue
            name, value = items[c]
            pts = points.get(name)
            if pts is None:
                continue
            ax.plot(pts[:, 0], pts[:, 1], "-", color="tab:blue" if r == 0 else "tab:red", lw=2)
            ax.plot(pts[0, 0], pts[0, 1], "ko", ms=4)
            ax.set_aspect("equal", adjustable="datalim")
            label = "EI_c = 0: any rod" if value == 0 else f"EI_c/q {value:.2g} m³"
            ax.set_title(f"{name}\n{label}", fontsize=7)
        axes[r][0].text(-0.1, 0.5, title, transform=axes[r][0].transAxes, rotation=90,
                        ha="right", va="center", fontsize=8)
    return fig


def draw_study(spec, table, sketches, folder, dpi=110):
    """Write the pictures a study asks for (``[output]``) into ``folder``; returns the paths."""
    plt = _plt()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files = []
    for x, y in spec.plots:
        ax = plot_output(table, x, y)
        ax.set_title(f"{spec.name}: {y} against {x}", fontsize=9)
        path = folder / f"{y}-vs-{x}.png"
        ax.figure.savefig(path, dpi=dpi)
        plt.close(ax.figure)
        files.append(path)
    if spec.gallery and _ranked(table):
        fig = gallery(table, sketches, spec.gallery)
        path = folder / "gallery.png"
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        files.append(path)
    return files
