"""Benchmark of the floating-tangents fit: time and error against N for each formulation.

Not a test. Run from the repository root::

    python3 benchmarks/bench_fit.py             # N up to 10^4
    python3 benchmarks/bench_fit.py --quick     # N up to 2000

The sketch is a dense polyline (``--points``, default 200 001 vertices) of a
clothoid, curvature ``k = s`` over ``s in [0, 3]`` (4.5 rad of turning), the
same for every N. Two timings per formulation and N, each the best of
``--repeat`` runs after one warm-up call (so the cached IPOPT solver is built
before timing; its build time is reported separately):

* ``fit``: :func:`rodopt.fit_arcs` end to end (sketch analysis, gates and
  tangents, the solve, the error measurement): what a user waits for;
* ``solve``: the formulation alone at fixed gates and tangents
  (:func:`rodopt.fit.arcs.solve_closed_form`, :func:`rodopt.paper.fit_normal_equations`,
  :func:`rodopt.fit.nlp.solve_bounded_linear`, the refinement NLP).

Errors: ``max_error`` (localized Hausdorff distance to the sketch polyline)
and ``rms_distance`` (RMS distance from the sketch to the spline), both
relative to the curve's length. Prints a markdown table and the ratio
``time(8000) / time(1000)`` per formulation (the O(N) claim: at most 16);
writes ``benchmarks/results_fit.json``. OpenBLAS runs single-threaded
unless ``OPENBLAS_NUM_THREADS`` is set.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # steadier timings on a shared machine

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

import rodopt
from rodopt import paper
from rodopt.fit.arcs import arc_directions, solve_closed_form
from rodopt.fit.nlp import solve_bounded_linear

from _timing import best  # benchmarks/_timing.py, beside this script

TOTAL = 3.0   # clothoid arc length


def clothoid_polyline(m):
    """``m`` points of the clothoid ``theta = s^2/2``, by the trapezoid rule on 16 m steps."""
    s = np.linspace(0.0, TOTAL, 16 * (m - 1) + 1)
    v = np.exp(0.5j * s * s)
    z = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(s))))[::16]
    return np.column_stack((z.real, z.imag))


def run(sizes, points, repeat, paper_max, refine_max):
    sketch = clothoid_polyline(points)
    rows = []
    for n in sizes:
        for method in ("closed-form", "paper", "nlp", "refine"):
            if (method == "paper" and n > paper_max) or (method == "refine" and n > refine_max):
                continue
            reps = 1 if method in ("paper", "refine") and n > 1000 else repeat
            t_build = time.perf_counter()
            first = rodopt.fit_arcs(sketch, segments=n, method=method)
            t_build = time.perf_counter() - t_build
            t_fit, fit = best(lambda: rodopt.fit_arcs(sketch, segments=n, method=method), reps)
            gates, angles = fit.stats["gates"], fit.stats["angles"]
            if method == "closed-form":
                solve = lambda: solve_closed_form(gates, angles)
            elif method == "paper":
                t = np.column_stack((np.cos(angles), np.sin(angles)))
                solve = lambda: paper.fit_normal_equations(gates, t)
            elif method == "nlp":
                c = arc_directions(angles)
                lengths = solve_closed_form(gates, angles)[1]
                lower = np.full(n, 1e-6 * fit.stats["sketch_length"] / n)
                solve = lambda: solve_bounded_linear(gates, c, lower, lengths)
            else:
                solve = None
            if solve is not None:
                t_solve, _ = best(solve, reps)
            else:  # the refinement's own IPOPT time, from its stats
                t_solve = fit.stats["solve_time"]
            length = fit.stats["sketch_length"]
            rows.append({
                "N": n, "method": method, "fit_s": t_fit, "solve_s": t_solve,
                "first_call_s": t_build, "build_s": first.stats.get("build_time"),
                "iterations": fit.stats.get("iterations"),
                "max_error_rel": fit.max_error / length,
                "rms_distance_rel": fit.stats["rms_distance"] / length,
            })
            r = rows[-1]
            print(f"N={n:6d} {method:12s} fit {t_fit:8.4f} s  solve {t_solve:9.5f} s  "
                  f"max {r['max_error_rel']:.2e}  rms {r['rms_distance_rel']:.2e}  "
                  f"it {r['iterations']}", flush=True)
    return rows


def table(rows):
    lines = ["| N | method | fit (s) | solve (s) | iterations | max_error / L | rms_distance / L |",
             "| ---: | --- | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        lines.append(f"| {r['N']} | {r['method']} | {r['fit_s']:.4f} | {r['solve_s']:.5f} | "
                     f"{r['iterations']} | {r['max_error_rel']:.2e} | {r['rms_distance_rel']:.2e} |")
    return "\n".join(lines)


def ratios(rows, small=1000, large=8000):
    out = {}
    for method in ("closed-form", "paper", "nlp", "refine"):
        got = {r["N"]: r for r in rows if r["method"] == method}
        if small in got and large in got:
            out[method] = {key: got[large][key] / got[small][key] for key in ("fit_s", "solve_s")}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="N up to 2000, fewer points")
    ap.add_argument("--points", type=int, default=200_001, help="vertices of the sketch")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--paper-max", type=int, default=2000, help="largest N for the dense paper system")
    ap.add_argument("--refine-max", type=int, default=10_000, help="largest N for the refinement")
    ap.add_argument("--out", default=str(Path(__file__).with_name("results_fit.json")))
    args = ap.parse_args()
    sizes = [125, 250, 500, 1000, 2000] if args.quick else [125, 250, 500, 1000, 2000, 4000, 8000, 10_000]
    points = 50_001 if args.quick else args.points
    rows = run(sizes, points, args.repeat, args.paper_max, args.refine_max)
    print()
    print(table(rows))
    rat = ratios(rows)
    for method, r in rat.items():
        verdict = "ok" if r["fit_s"] <= 16 else "OVER 16"
        print(f"time(8000)/time(1000) {method:12s} fit {r['fit_s']:.2f} ({verdict})  "
              f"solve {r['solve_s']:.2f}")
    Path(args.out).write_text(json.dumps({
        "machine": platform.platform(), "python": platform.python_version(),
        "sketch": f"clothoid k = s, s in [0, {TOTAL}], {points} vertices",
        "rows": rows, "ratio_8000_1000": rat}, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
