r"""A battery of generated bounded inverse-statics problems and the solvers measured on it.

Every problem is a sketch (an :class:`rodopt.ArcSpline`), a material and the
keyword arguments of one bounded :func:`rodopt.inverse_statics` call. The
battery is deterministic: problem ``i`` of ``generate(count, seed)`` draws all
its numbers from ``numpy.random.default_rng([seed, i])``, so one problem can be
rebuilt alone with :func:`problem` (``problem(i, seed)``), without the others.

* :func:`generate` builds the problems: six shape families (``wave``, ``arch``,
  ``curl``, ``rising``, ``hanging``, and ``stroke``: the real strokes in
  ``models/data/*.csv`` fitted with :func:`rodopt.fit_arcs`), N from 4 to 2000,
  ``EI/(q L^3)`` from 1e-5 to 10, and ten kinds of bounds (:data:`BOUND_KINDS`),
  a third of them with ``stability="enforce"`` (margins 0, 0.01, 0.1).
* :mod:`rodopt.bench.battery_run` verifies, times and summarises the answers.

Only the public API of :mod:`rodopt` is used.

Examples
--------
>>> from rodopt.bench import battery, battery_run          # doctest: +SKIP
>>> rows = battery_run.run(battery.generate(50))          # doctest: +SKIP
>>> print(battery_run.format_summary(battery_run.summarize(rows)))  # doctest: +SKIP
"""

from __future__ import annotations

import csv
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import rodopt

__all__ = ["FAMILIES", "BOUND_KINDS", "METHODS", "VARIANTS", "N_BUCKETS", "MAX_N", "Problem",
           "problem", "generate", "load_rows", "write_csv"]

#: Shape families, assigned round-robin (problem ``i`` is ``FAMILIES[i % 6]``).
FAMILIES = ("wave", "arch", "curl", "rising", "hanging", "stroke")

#: Bound kinds and their probabilities. ``k0c`` is the closed-form rest curvature
#: of the sketch, ``M = max |k0c|``, ``K = max |k|`` the sketch's largest curvature.
#:
#: * ``loose``: rest bounds ``+-1.5 M`` (inactive: the exact answer is the sketch);
#: * ``sym-0.3``, ``sym-0.5``, ``sym-0.8``: rest bounds ``+-f M``;
#: * ``one-sided``: only an upper (or only a lower) rest bound, cutting 20-70 % of
#:   the range of ``k0c``;
#: * ``per-arc``: per-arc arrays ``c_i +- w_i``, ``c_i`` in ``[0.3, 1] k0c_i``,
#:   ``w_i`` in ``[0.05, 0.5] M``;
#: * ``zero-excluding``: ``k0 >= kappa > 0`` (or ``k0 <= -kappa``) on a block of
#:   30-100 % of the arcs, ``kappa`` in ``[0.05, 0.5] M``;
#: * ``curvature``: curvature bounds ``+-f K`` (``f`` in 0.3-0.9) on the equilibrium;
#: * ``curvature-rest``: the same plus rest bounds ``+-0.5 M``;
#: * ``infeasible``: ``k >= kappa`` on every arc with ``k0 <= kappa - q L^2/EI - 0.5/L``:
#:   provably infeasible, since at an equilibrium ``|k_j - k0_j| <= q L^2/(2 EI)``.
BOUND_KINDS = {
    "loose": 0.06, "sym-0.3": 0.10, "sym-0.5": 0.10, "sym-0.8": 0.10, "one-sided": 0.12,
    "per-arc": 0.12, "zero-excluding": 0.12, "curvature": 0.12, "curvature-rest": 0.08,
    "infeasible": 0.06,
}

#: Methods measured by default.
METHODS = ("auto", "nlp-angles", "nlp-reduced", "nlp-curvature")

#: Battery methods that are ``method="auto"`` with :class:`rodopt.SolverOptions` fields set:
#: ``auto-wide`` asks for the wide search (eight random starts on every bounded problem,
#: the fast path's too; docs/statics.md, "Random starts"). Run beside ``auto`` it is the
#: reference the default's gap should be measured against: the best answer of the
#: formulations by name alone misses the basins that only starts far from the sketch's
#: closed form reach.
VARIANTS = {"auto-wide": ("auto", {"random_starts": 8})}

#: Largest N each method is run at (beyond: status ``skipped``).
MAX_N = {"nlp-curvature": 200, "nlp-reduced": 300}

#: N buckets of the summary: ``(label, lowest N, highest N)``.
N_BUCKETS = (("N<=30", 1, 30), ("31-100", 31, 100), ("101-500", 101, 500),
             (">500", 501, 10**9))

#: Stability margins drawn for ``stability="enforce"``.
MARGINS = (0.0, 0.01, 0.1)

_ENFORCE_PROBABILITY = 0.35
_STROKE_SEGMENTS = (8, 16, 32, 64, 128)
#: ``(file stem, flip_y, scale)``: Quick, Draw! strokes are y-down integer boxes (mm).
_STROKES = (("apple-body", True, 1e-3), ("apple-stem", True, 1e-3), ("fiddlehead", False, 1.0),
            ("shaky-arch", False, 1.0), ("tornado", True, 1e-3))

#: Relative tolerance of the bound checks (``x max(|bound|, 1/L)``).
BOUND_RTOL = 1e-12
#: Moment residual allowed: ``max_j |dE_p/dk_j| / l_j <= RESIDUAL_TOL (q L^2 + EI/L)``.
RESIDUAL_TOL = 1e-8
#: Stability margin shortfall allowed, relative to EI (IPOPT meets the pivot rows
#: to its constraint tolerance only).
MARGIN_TOL = 1e-6
#: Relative tolerances of "worse than the baseline" and "gap to the best".
BASELINE_RTOL = 1e-6
GAP_RTOL = 0.01
#: Absolute floor of both comparisons, times L: answers that reach the sketch
#: (rms ~ 1e-12 L) are not "worse" than one at 1e-15 L.
RMS_FLOOR = 1e-9


# ---------------------------------------------------------------------------
# problems

@dataclass(frozen=True)
class Problem:
    """One bounded inverse-statics problem.

    Attributes
    ----------
    name : str
        ``"<index>-<family>-<bound kind>-N<N>"``, unique within a battery.
    family : str
        One of :data:`FAMILIES`.
    spline : rodopt.ArcSpline
        The sketch.
    material : rodopt.Material
        ``EI = EI_ratio q L^3``, ``q = rhoS g``, ``g = 9.81``.
    kwargs : dict
        Keyword arguments of :func:`rodopt.inverse_statics`:
        ``rest_curvature_bounds``, ``curvature_bounds``, ``stability``,
        ``stability_margin``.
    seed : int
        Index of the problem in its battery; ``problem(seed, battery_seed)``
        rebuilds it.
    bound_kind : str
        One of :data:`BOUND_KINDS`.
    expected : {"feasible", "infeasible", "unknown"}
        With ``stability="check"``: ``"feasible"`` when the bounds provably
        admit a *stable* equilibrium: rest bounds only (the settled rod of any
        admissible ``k0``). ``"infeasible"``: provably no equilibrium (kind
        ``infeasible``). ``"unknown"`` otherwise: curvature bounds admit an
        equilibrium (the clipped sketch with its closed-form ``k0``) but not
        always a stable one (a soft rod rising from its clamp that the bounds
        keep from bending over), and always with ``stability="enforce"``.
    battery_seed : int
        The ``seed`` of :func:`generate`.
    EI_ratio : float
        ``EI/(q L^3)``.
    """

    name: str
    family: str
    spline: rodopt.ArcSpline
    material: rodopt.Material
    kwargs: dict = field(default_factory=dict)
    seed: int = 0
    bound_kind: str = ""
    expected: str = "unknown"
    battery_seed: int = 0
    EI_ratio: float = float("nan")

    @property
    def n(self):
        """int: number of arcs N."""
        return self.spline.n_segments

    @property
    def stability(self):
        """str: ``"check"`` or ``"enforce m=<margin>"``."""
        if self.kwargs.get("stability") == "enforce":
            return f"enforce m={self.kwargs.get('stability_margin', 0.01):g}"
        return "check"

    def describe(self):
        """dict: the parameters that identify and reproduce the problem."""
        sp = self.spline
        return {"problem": self.name, "index": self.seed, "battery_seed": self.battery_seed,
                "family": self.family, "N": sp.n_segments, "L": sp.length,
                "theta0": sp.theta0, "EI": self.material.EI, "rhoS": self.material.rhoS,
                "EI_ratio": self.EI_ratio, "bound_kind": self.bound_kind,
                "stability": self.stability, "expected": self.expected}


def _log_uniform(rng, lo, hi):
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _draw_n(rng):
    u = rng.random()
    if u < 0.90:
        return int(round(_log_uniform(rng, 4, 200)))
    if u < 0.96:
        return int(round(_log_uniform(rng, 201, 500)))
    return int(round(_log_uniform(rng, 500, 2000)))


def _lengths(rng, n, total):
    if rng.random() < 0.5:
        return np.full(n, total / n)
    raw = rng.uniform(1.0, 3.0, n)
    return raw * (total / raw.sum())


def _synthetic(rng, family, n):
    """Lengths, curvatures (at arc midpoints) and clamp angle of a synthetic sketch."""
    total = _log_uniform(rng, 0.1, 2.0)
    lengths = _lengths(rng, n, total)
    x = (np.cumsum(lengths) - 0.5 * lengths) / total        # arc midpoints in [0, 1]
    if family == "wave":
        a, w = rng.uniform(0.5, 8.0), rng.uniform(0.5, 4.0) * 2 * np.pi
        p, c = rng.uniform(0, 2 * np.pi), rng.uniform(-3.0, 3.0)
        k = a * np.sin(w * x + p) + c
        theta0 = rng.uniform(-np.pi, np.pi)
    elif family == "arch":
        turning = rng.uniform(0.6, 1.4) * np.pi
        e, p = rng.uniform(0.0, 0.5), rng.uniform(0, 2 * np.pi)
        k = -turning * (1.0 + e * np.cos(2 * np.pi * x + p))
        theta0 = turning / 2 + rng.uniform(-0.2, 0.2)
        if rng.random() < 0.5:                 # mirror about the vertical
            k, theta0 = -k, np.pi - theta0
    elif family == "curl":
        turning = rng.uniform(1.5, 4.0) * np.pi
        power = rng.uniform(1.0, 4.0)
        k = turning * (power + 1.0) * x**power + rng.uniform(-0.5, 0.5)
        theta0 = rng.uniform(0.0, np.pi)
        if rng.random() < 0.5:
            k, theta0 = -k, np.pi - theta0
    elif family == "rising":
        a, w = rng.uniform(0.0, 2.0), rng.uniform(0.5, 3.0) * 2 * np.pi
        k = rng.uniform(-1.5, 1.5) + a * np.sin(w * x + rng.uniform(0, 2 * np.pi))
        theta0 = rng.uniform(np.pi / 2, 3 * np.pi / 4)
    elif family == "hanging":
        a, w = rng.uniform(0.5, 6.0), rng.uniform(1.0, 6.0) * 2 * np.pi
        k = a * np.sin(w * x + rng.uniform(0, 2 * np.pi))
        theta0 = -np.pi / 2 + rng.uniform(-0.3, 0.3)
    else:
        raise ValueError(f"family: expected a synthetic family, got {family!r}")
    origin = rng.uniform(-1.0, 1.0, 2)
    return rodopt.ArcSpline(lengths, k / total, theta0=float(theta0), origin=origin)


def _default_data_dir():
    """``models/data`` of the checkout holding this file (searched upwards)."""
    here = Path(__file__).resolve().parent
    for folder in (here, *here.parents):
        candidate = folder / "models" / "data"
        if candidate.is_dir():
            return candidate
    return None


@functools.lru_cache(maxsize=64)
def _stroke_fit(data_dir, stem, flip_y, scale, segments):
    """The fitted stroke, or None when the fitter refuses this N (corners)."""
    points = rodopt.load_csv(Path(data_dir) / f"{stem}.csv", flip_y=flip_y, scale=scale)
    try:
        return rodopt.fit_arcs(points, segments=segments).spline
    except rodopt.RodoptError:
        return None


def _stroke(rng, data_dir):
    if data_dir is None:
        raise FileNotFoundError("stroke family: models/data not found; pass data_dir")
    stem, flip_y, scale = _STROKES[int(rng.integers(len(_STROKES)))]
    for segments in rng.permutation(_STROKE_SEGMENTS):
        spline = _stroke_fit(str(data_dir), stem, flip_y, scale, int(segments))
        if spline is not None:
            return spline, stem
    raise rodopt.InputError(f"stroke {stem!r}: no segment count of {_STROKE_SEGMENTS} fits")


def _bounds(rng, kind, spline, material):
    """``(rest_curvature_bounds, curvature_bounds, expected)`` of one bound kind."""
    n, total = spline.n_segments, spline.length
    k = spline.curvatures
    k0c = rodopt.energy.equilibrium_rest_curvatures(spline, material.EI, material.q)
    big = float(np.max(np.abs(k0c)))
    big = big if big > 0 else 1.0 / total
    rest = curv = None
    if kind == "loose":
        rest = (-1.5 * big, 1.5 * big)
    elif kind.startswith("sym-"):
        f = float(kind[4:])
        rest = (-f * big, f * big)
    elif kind == "one-sided":
        lo, hi = float(k0c.min()), float(k0c.max())
        span = max(hi - lo, 0.1 * big)
        f = rng.uniform(0.2, 0.7)
        rest = (None, hi - f * span) if rng.random() < 0.5 else (lo + f * span, None)
    elif kind == "per-arc":
        centre = rng.uniform(0.3, 1.0, n) * k0c
        half = rng.uniform(0.05, 0.5, n) * big
        rest = (centre - half, centre + half)
    elif kind == "zero-excluding":
        size = max(1, int(round(rng.uniform(0.3, 1.0) * n)))
        first = int(rng.integers(0, n - size + 1))
        kappa = rng.uniform(0.05, 0.5) * big
        side = np.full(n, -np.inf if rng.random() < 0.5 else np.inf)
        if side[0] < 0:
            side[first:first + size] = kappa           # k0 >= kappa on the block
            rest = (side, None)
        else:
            side[first:first + size] = -kappa          # k0 <= -kappa on the block
            rest = (None, side)
    elif kind in ("curvature", "curvature-rest"):
        kmax = float(np.max(np.abs(k)))
        kmax = kmax if kmax > 0 else 1.0 / total
        f = rng.uniform(0.3, 0.9)
        curv = (-f * kmax, f * kmax)
        if kind == "curvature-rest":
            rest = (-0.5 * big, 0.5 * big)
    elif kind == "infeasible":
        kappa = rng.uniform(0.5, 2.0) / total
        curv = (kappa, None)
        rest = (None, kappa - material.q * total**2 / material.EI - 0.5 / total)
    else:
        raise ValueError(f"bound kind: expected one of {tuple(BOUND_KINDS)}, got {kind!r}")
    if kind == "infeasible":
        expected = "infeasible"
    elif curv is None:
        expected = "feasible"          # "unknown" with stability="enforce" (the caller)
    else:
        expected = "unknown"
    return rest, curv, expected


def problem(index, seed=0, *, data_dir=None):
    """Problem ``index`` of the battery ``generate(count, seed)`` (any ``count > index``).

    Parameters
    ----------
    index : int
        Position in the battery, >= 0.
    seed : int
        Seed of the battery.
    data_dir : str or Path, optional
        Folder of the stroke CSV files; default ``models/data`` of this checkout.

    Returns
    -------
    Problem
    """
    rng = np.random.default_rng([int(seed), int(index)])
    family = FAMILIES[index % len(FAMILIES)]
    if family == "stroke":
        spline, stem = _stroke(rng, data_dir if data_dir is not None else _default_data_dir())
        family_label = f"stroke:{stem}"
    else:
        spline = _synthetic(rng, family, _draw_n(rng))
        family_label = family
    ratio = _log_uniform(rng, 1e-5, 10.0)
    rhoS = _log_uniform(rng, 0.01, 1.0)
    q = rhoS * 9.81
    material = rodopt.Material(EI=ratio * q * spline.length**3, rhoS=rhoS, g=9.81)
    weights = np.array(list(BOUND_KINDS.values()))
    kind = str(rng.choice(list(BOUND_KINDS), p=weights / weights.sum()))
    rest, curv, expected = _bounds(rng, kind, spline, material)
    enforce = kind != "infeasible" and rng.random() < _ENFORCE_PROBABILITY
    margin = float(MARGINS[int(rng.integers(len(MARGINS)))]) if enforce else 0.01
    if enforce and expected == "feasible":
        expected = "unknown"
    kwargs = {"rest_curvature_bounds": rest, "curvature_bounds": curv,
              "stability": "enforce" if enforce else "check", "stability_margin": margin}
    name = f"{index:04d}-{family_label}-{kind}-N{spline.n_segments}"
    return Problem(name=name, family=family, spline=spline, material=material, kwargs=kwargs,
                   seed=int(index), bound_kind=kind, expected=expected,
                   battery_seed=int(seed), EI_ratio=ratio)


def generate(count=500, seed=0, *, data_dir=None):
    """The battery: ``count`` problems, problem ``i`` from ``default_rng([seed, i])``.

    Parameters
    ----------
    count : int
        Number of problems.
    seed : int
        Seed of the battery.
    data_dir : str or Path, optional
        Folder of the stroke CSV files (default ``models/data`` of this checkout).

    Returns
    -------
    tuple of Problem
    """
    return tuple(problem(i, seed, data_dir=data_dir) for i in range(int(count)))


# ---------------------------------------------------------------------------
# rows on disk

_TEXT = {"problem", "family", "bound_kind", "stability", "expected", "method", "status",
         "reason", "solver", "first_status", "timed", "k0_digest", "answer_source"}
_FLAGS = {"reported_stable", "stable_flag_wrong"}


def load_rows(path):
    """Rows written by ``main --csv``, with their numbers and flags restored.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    list of dict
        As from :func:`run`.
    """
    rows = []
    with open(path, newline="", encoding="utf-8") as fh:
        for raw in csv.DictReader(fh):
            row = {}
            for key, value in raw.items():
                if key in _TEXT:
                    row[key] = value
                elif key in _FLAGS:
                    row[key] = {"True": True, "False": False}.get(value, "")
                elif key in ("N", "index", "battery_seed"):
                    row[key] = int(value)
                else:
                    row[key] = float(value) if value not in ("", None) else float("nan")
            rows.append(row)
    return rows


def write_csv(rows, path):
    """Write rows of :func:`rodopt.bench.battery_run.run` as CSV (one per problem and method)."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
