"""Benchmarks of statics and stability (not tests: numbers for benchmarks/README.md).

Run from the repository root::

    python3 benchmarks/bench_statics.py            # timings and accuracy
    python3 benchmarks/bench_statics.py --quick    # smaller sizes

Prints markdown tables and writes ``benchmarks/results_statics.json``.
Times are wall-clock seconds, best of 3 runs (5 for nlp-angles) after one warm-up call
(so solver construction is excluded from "solve" and reported separately).
"""

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

import rodopt
from rodopt.bench.problems import wave
from rodopt.energy import equilibrium_rest_curvatures

from _timing import best  # benchmarks/_timing.py, beside this script

MAT = rodopt.Material(EI=0.5, rhoS=0.1)          # q = 0.981 N/m


def bench_critical(sizes, repeat):
    rows = []
    for n in sizes:
        s = rodopt.ArcSpline(np.full(n, 1.0 / n), np.full(n, 2.0), theta0=np.pi / 2)
        t0 = time.perf_counter()
        rodopt.critical_stiffness(s, 1.0, 9.81)
        first = time.perf_counter() - t0
        t, ec = best(lambda: rodopt.critical_stiffness(s, 1.0, 9.81), repeat)
        t_cf, _ = best(lambda: rodopt.inverse_statics(s, MAT.with_EI(2 * ec)), repeat)
        rows.append({"N": n, "critical_stiffness_s": t, "first_call_s": first, "EI_c": ec,
                     "closed_form_inverse_with_report_s": t_cf})
    return rows


def bench_forward(sizes, repeat):
    rows = []
    for n in sizes:
        s = wave(n)
        k0 = equilibrium_rest_curvatures(s, MAT.EI, MAT.q)
        t, fw = best(lambda: rodopt.forward_statics(s.lengths, k0, MAT, s.theta0,
                                                    full_output=True), repeat)
        out, info = fw.equilibrium, fw.stats
        err = float(np.max(np.linalg.norm(out.nodes() - s.nodes(), axis=1)))
        rows.append({"N": n, "forward_s": t, "newton_iterations": info["iterations"],
                     "round_trip_error": err, "relative_residual": info["relative_residual"]})
    return rows


def _bounded(n, stability):
    s = wave(n)
    k0 = equilibrium_rest_curvatures(s, MAT.EI, MAT.q)
    return s, dict(rest_curvature_bounds=(k0.min() + 0.3, k0.max() - 0.3), stability=stability)


def bench_nlp(method, sizes, repeat):
    rows = []
    for n in sizes:
        for stability in ("check", "enforce"):
            s, kw = _bounded(n, stability)
            t0 = time.perf_counter()
            first = rodopt.inverse_statics(s, MAT, method=method, **kw)
            build = first.stats["build_time"]
            total_first = time.perf_counter() - t0
            t, res = best(lambda: rodopt.inverse_statics(s, MAT, method=method, **kw), repeat)
            rows.append({"method": method, "N": n, "stability": stability, "build_s": build,
                         "first_call_s": total_first, "solve_s": t,
                         "ipopt_s": res.stats["solve_time"], "iterations": res.stats["iterations"],
                         "per_iteration_ms": 1e3 * res.stats["solve_time"] / max(res.stats["iterations"], 1),
                         "nx": res.stats["nx"], "ng": res.stats["ng"],
                         "shape_error": res.shape_error,
                         "nlp_moment_residual_over_qL2": res.stats["nlp_moment_residual"] / MAT.q})
    return rows


def accuracy():
    """Formulation agreement and residuals at N = 24 (the test problem)."""
    out = {}
    s, kw = _bounded(24, "enforce")
    kw["curvature_bounds"] = (s.curvatures.min() + 0.2, s.curvatures.max() - 0.3)
    res = {m: rodopt.inverse_statics(s, MAT, method=m, **kw) for m in ("nlp-angles", "nlp-curvature")}
    a, b = res["nlp-angles"], res["nlp-curvature"]
    out["agreement_nodes"] = float(np.max(np.abs(a.equilibrium.nodes() - b.equilibrium.nodes())))
    out["agreement_k0"] = float(np.max(np.abs(a.rest_curvatures - b.rest_curvatures)))
    out["nlp_moment_residual_over_qL2"] = {m: r.stats["nlp_moment_residual"] / MAT.q for m, r in res.items()}
    out["bound_violation"] = {m: r.stats["bound_violation"] for m, r in res.items()}
    cf = rodopt.inverse_statics(wave(2000), MAT)
    fw = rodopt.forward_statics(cf.equilibrium.lengths, cf.rest_curvatures, MAT, 0.3)
    out["closed_form_N2000_residual_over_qL2"] = cf.residual / MAT.q
    out["closed_form_N2000_moment_residual_over_qL2"] = cf.stats["moment_residual"] / MAT.q
    out["round_trip_N2000"] = float(np.max(np.linalg.norm(fw.nodes() - cf.equilibrium.nodes(), axis=1)))
    return out


def machine():
    info = {"python": sys.version.split()[0], "platform": platform.platform(),
            "processor": platform.processor(), "numpy": np.__version__}
    import casadi

    info["casadi"] = casadi.__version__
    try:
        info["cpus"] = len(__import__("os").sched_getaffinity(0))
    except AttributeError:
        info["cpus"] = __import__("os").cpu_count()
    return info


def table(rows, keys):
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        cells = []
        for k in keys:
            v = r[k]
            cells.append(f"{v:.3g}" if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes, one repeat")
    args = ap.parse_args(argv)
    repeat = 1 if args.quick else 3
    big = [2000, 20000] if args.quick else [2000, 20000, 200000]
    angles_sizes = [250, 500] if args.quick else [500, 1000, 2000]
    curv_sizes = [25, 50] if args.quick else [25, 50, 100, 200]
    results = {"machine": machine(), "date": time.strftime("%Y-%m-%d %H:%M:%S"),
               "critical_stiffness": bench_critical(big, repeat),
               "forward_statics": bench_forward(big[:2], repeat),
               "nlp_angles": bench_nlp("nlp-angles", angles_sizes, 5 if not args.quick else 1),
               "nlp_curvature": bench_nlp("nlp-curvature", curv_sizes, 1),
               "accuracy": accuracy()}
    rows = {(r["N"], r["stability"]): r for r in results["nlp_angles"]}
    lo, hi = angles_sizes[0], angles_sizes[-1]
    results["nlp_angles_ratio"] = {st: rows[(hi, st)]["solve_s"] / rows[(lo, st)]["solve_s"]
                                   for st in ("check", "enforce")}
    print("machine:", results["machine"], results["date"])
    print("\n### critical_stiffness\n")
    print(table(results["critical_stiffness"], ["N", "critical_stiffness_s", "first_call_s",
                                                "closed_form_inverse_with_report_s", "EI_c"]))
    print("\n### forward_statics (from the closed-form rest curvatures)\n")
    print(table(results["forward_statics"], ["N", "forward_s", "newton_iterations",
                                             "round_trip_error", "relative_residual"]))
    for key in ("nlp_angles", "nlp_curvature"):
        print(f"\n### {key} (rest-curvature bounds)\n")
        print(table(results[key], ["N", "stability", "build_s", "solve_s", "iterations",
                                   "per_iteration_ms", "nx", "ng", "shape_error"]))
    print(f"\nnlp-angles solve time ratio N={hi}/N={lo}:", results["nlp_angles_ratio"])
    print("\naccuracy:", json.dumps(results["accuracy"], indent=1))
    path = Path(__file__).with_name("results_statics.json")
    path.write_text(json.dumps(results, indent=1))
    print("\nwritten", path)


if __name__ == "__main__":
    main()
