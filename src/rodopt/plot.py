"""Pictures of a scene result; plotting only reads results.

Every function takes the JSON-ready result dict of
:func:`rodopt.io.pipeline.solve_scene` (or a ``result.json`` loaded back) and
returns a matplotlib ``Figure``. Matplotlib is imported lazily and figures
are drawn on the Agg canvas without pyplot, so this works headless and in
worker processes. Shapes use equal aspect; axes carry SI units.

* :func:`overview`: sketch, fitted arcs, rest shape (no gravity), equilibrium
  (and the forward-statics check when the scene asked for one);
* :func:`curvature`: ``k`` and ``k0`` against arc length with the bounds;
* :func:`stability_margin`: ``lambda_min / EI`` against ``EI`` with the
  critical stiffness marked.
"""

from pathlib import Path

import numpy as np

from .geometry import ArcSpline

__all__ = ["overview", "curvature", "stability_margin", "draw", "PICTURES"]

_COLORS = {"sketch": "0.35", "fit": "tab:blue", "rest": "tab:orange", "eq": "tab:green",
           "forward": "black", "k": "tab:blue", "k0": "tab:orange"}


def _figure(size=(6.4, 4.8)):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _spline(data):
    return ArcSpline(data["lengths"], data["curvatures"], data["theta0"], data["origin"])


def _curve(data, per_arc=24):
    spline = _spline(data)
    return spline.sample(max(200, per_arc * spline.n_segments))


def _fmt(value, unit=""):
    if value is None:
        return "n/a"
    text = f"{value:.3g}"
    return f"{text} {unit}".strip()


def _status(result):
    if result.get("stable") is None:
        return "stability not analysed"
    state = "stable" if result["stable"] else "UNSTABLE"
    return (f"{state}, EI = {_fmt(result['material']['EI'], 'N m²')}, "
            f"EI_c = {_fmt(result['critical_stiffness'], 'N m²')}")


def overview(result):
    """Sketch, fitted arcs, rest shape without gravity and equilibrium (x, y in m)."""
    fig = _figure((6.4, 6.4))
    ax = fig.add_subplot()
    pts = np.asarray(result["sketch"]["points"], dtype=float)
    fit = result["fit"]["spline"]
    for i, line in enumerate(result["sketch"].get("context") or []):
        line = np.asarray(line, dtype=float)
        ax.plot(line[:, 0], line[:, 1], "-", lw=1.5, color="0.75", zorder=1,
                label="drawing around the rod" if i == 0 else None)
    ax.plot(pts[:, 0], pts[:, 1], "o", ms=3.5, color=_COLORS["sketch"], zorder=3,
            label=f"sketch ({len(pts)} points)")
    eq = _curve(result["equilibrium"])
    ax.plot(eq[:, 0], eq[:, 1], "-", lw=6, alpha=0.35, color=_COLORS["eq"], solid_capstyle="round",
            label="equilibrium under gravity")
    f = _curve(fit)
    nodes = np.asarray(fit["nodes"])
    ax.plot(f[:, 0], f[:, 1], "-", lw=1.4, color=_COLORS["fit"],
            label=f"fitted arcs (N = {len(fit['lengths'])})")
    ax.plot(nodes[:, 0], nodes[:, 1], "|", ms=7, mew=1.2, color=_COLORS["fit"], zorder=4)
    rest = _curve(result["rest_shape"])
    ax.plot(rest[:, 0], rest[:, 1], "--", lw=1.4, color=_COLORS["rest"],
            label="rest shape (k0, no gravity)")
    verify = result.get("verify")
    if verify and verify.get("equilibrium"):
        fw = _curve(verify["equilibrium"])
        ax.plot(fw[:, 0], fw[:, 1], ":", lw=1.6, color=_COLORS["forward"],
                label=f"forward statics from the {verify.get('start', 'rest')} shape "
                      f"(max dev. {_fmt(verify['max_error'], 'm')})")
    x0, y0 = result["origin"]
    ax.plot([x0], [y0], "ks", ms=7, zorder=5, label="clamp")
    span = max(np.ptp(np.concatenate([eq, rest, pts])[:, 0]),
               np.ptp(np.concatenate([eq, rest, pts])[:, 1]), 1e-12)
    th = result["theta0"]
    ax.annotate("", xy=(x0 + 0.08 * span * np.cos(th), y0 + 0.08 * span * np.sin(th)),
                xytext=(x0, y0), arrowprops={"arrowstyle": "->", "color": "k", "lw": 1.2})
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{result['scene']}: {_status(result)}", fontsize=10)
    ax.annotate("g", xy=(0.96, 0.80), xytext=(0.96, 0.95), xycoords="axes fraction",
                ha="center", va="bottom", arrowprops={"arrowstyle": "-|>", "color": "0.3"})
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2, fontsize=8,
              frameon=False)
    return fig


def _steps(s, values):
    return np.asarray(s), np.append(values, values[-1])


def curvature(result):
    """``k`` and ``k0`` (1/m) against arc length (m), with the bounds drawn."""
    fig = _figure((6.4, 4.0))
    ax = fig.add_subplot()
    s = np.concatenate([[0.0], np.cumsum(result["lengths"])])
    statics = result["statics"]
    fit_k = np.asarray(result["fit"]["spline"]["curvatures"], dtype=float)
    k = np.asarray(result["curvatures"], dtype=float)
    k0 = np.asarray(result["rest_curvatures"], dtype=float)
    if not np.allclose(fit_k, k, rtol=1e-9, atol=1e-12):
        ax.step(*_steps(s, fit_k), where="post", color="0.6", lw=1,
                label="k of the sketch (fitted arcs)")
    ax.step(*_steps(s, k), where="post", color=_COLORS["k"], lw=1.8, label="k (equilibrium)")
    ax.step(*_steps(s, k0), where="post", color=_COLORS["k0"], lw=1.8, ls="--",
            label="k0 (rest curvature)")
    for key, color, name, ls in (("curvature_bounds", _COLORS["k"], "k bounds", "-."),
                                 ("rest_curvature_bounds", _COLORS["k0"], "k0 bounds", ":")):
        bounds = statics.get(key)
        if not bounds:
            continue
        finite = [b for b in bounds if b is not None and np.isfinite(b)]
        for i, b in enumerate(finite):
            ax.axhline(b, color=color, ls=ls, lw=1.2, alpha=0.9, label=name if i == 0 else None)
    ax.axhline(0.0, color="0.8", lw=0.8, zorder=0)
    ax.set_xlabel("arc length s (m)")
    ax.set_ylabel("curvature (1/m)")
    ax.set_xlim(0.0, s[-1])
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{result['scene']}: curvature profiles", fontsize=10)
    ax.legend(loc="best", fontsize=8, framealpha=0.85)
    return fig


def stability_margin(result):
    """Relative margin ``lambda_min / EI`` against ``EI`` (log axis), ``EI_c`` marked.

    ``lambda_min`` is the smallest eigenvalue of the Hessian in the elastic
    metric (N m^2); the rest curvatures are re-solved for each ``EI`` so the
    shape stays an equilibrium. Marker colour: the ``LDL^T`` pivot test.
    """
    sweep = result.get("stability_sweep")
    if not sweep:
        raise ValueError("stability_margin: the result has no stability_sweep")
    fig = _figure((6.4, 4.0))
    ax = fig.add_subplot()
    EI = np.asarray(sweep["EI"], dtype=float)
    lam = np.asarray(sweep["min_eigenvalue"], dtype=float)
    stable = np.asarray(sweep["stable"], dtype=bool)
    margin = lam / EI
    ax.plot(EI, margin, "-", color="0.4", lw=1.2, label="λ_min / EI")
    ax.plot(EI[stable], margin[stable], "o", ms=4, color="tab:green", label="stable (LDLᵀ pivots > 0)")
    if (~stable).any():
        ax.plot(EI[~stable], margin[~stable], "o", ms=4, color="tab:red", label="unstable")
    ax.axhline(0.0, color="k", lw=0.8)
    EI_c = result["critical_stiffness"]
    used = result["material"]["EI"]
    if EI_c > 1e-6 * used:
        ax.axvline(EI_c, color="tab:red", ls="--", lw=1.2, label=f"EI_c = {_fmt(EI_c, 'N m²')}")
    else:
        ax.text(0.02, 0.95, f"EI_c = {_fmt(EI_c, 'N m²')}: stable for every EI > 0",
                transform=ax.transAxes, fontsize=8, va="top")
    ax.plot([used], [result["min_eigenvalue"] / used], "*", ms=13, color="tab:blue", zorder=5,
            label=f"scene EI = {_fmt(used, 'N m²')}")
    ax.set_xscale("log")
    top = max(1.5, min(float(np.max(margin)), 10.0)) * 1.05
    bottom = max(float(np.min(margin)), -10.0)
    ax.set_ylim(min(bottom * 1.05, -0.1), top)
    ax.set_xlabel("bending stiffness EI (N m²)")
    ax.set_ylabel("stability margin λ_min / EI (–)")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(f"{result['scene']}: stability against stiffness", fontsize=10)
    ax.legend(loc="lower right", fontsize=8, framealpha=0.85)
    return fig


PICTURES = {"overview": overview, "curvature": curvature, "stability": stability_margin}


def draw(result, folder, plots, formats=("png",), *, dpi=120):
    """Save the requested pictures into ``folder``; returns the file names."""
    folder = Path(folder)
    names = []
    for name in plots:
        if name == "stability" and not result.get("stability_sweep"):
            continue
        fig = PICTURES[name](result)
        for fmt in formats:
            file = f"{name}.{fmt}"
            fig.savefig(folder / file, dpi=dpi, metadata=_metadata(fmt))
            names.append(file)
    return names


def _metadata(fmt):
    # reproducible files: no creation dates
    if fmt == "png":
        return {"Software": None}
    if fmt == "svg":
        return {"Date": None}
    if fmt == "pdf":
        return {"CreationDate": None}
    return None
