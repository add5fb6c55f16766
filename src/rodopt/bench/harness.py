r"""``rodopt bench``: time against error for every problem and formulation.

::

    rodopt bench [--quick] [--out DIR] [--problems P,...] [--max-n N] [--repeats R]
                 [--time-cap S] [--blas-threads T] [--no-plots] [--battery-seed S]

For each problem (:mod:`rodopt.bench.problems`: ``fit``, ``inverse`` (unbounded inverse
statics), ``bounded``, ``forward``, ``critical``) and each of its formulations, over N from
10 up (10^5 for the O(N) closed forms; the others until one solve exceeds the time cap), it
records the wall time (median of repeats after a first call; solver construction in
``build_s``) and errors against ground truth (:mod:`rodopt.bench.reference`), and writes

* ``DIR/<problem>.csv``: columns ``method, N, time_s, build_s, error_*`` (``bounded`` also
  ``iterations``); ``DIR/ipopt.csv``: IPOPT settings compared on the bounded problem
  (exact Hessian vs limited memory, MX vs SX, MUMPS options, tolerances);
* ``DIR/stress.csv``: the stress suite (:mod:`rodopt.bench.stress`), one row per case and
  solver with its worst error and the solves that failed; ``DIR/battery.csv``: the
  bounded battery (:mod:`rodopt.bench.battery_run`, of seed ``--battery-seed``);
* ``DIR/targets.json``: the headline measurements; ``DIR/img/<problem>-pareto.png``
  (error against time) and ``DIR/img/<problem>-cost.png`` (time against N, slopes).

Timing notes: ``time.perf_counter``; OpenBLAS threads are limited to ``--blas-threads``
(default 1) in every loaded OpenBLAS, because on a shared 2-core machine multithreaded BLAS
made scipy's SLSQP 100x slower (0.25 s -> 93 s at N = 60); ``0`` leaves them alone. The
report records the load average.
"""

import csv
import ctypes
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from .._validate import integer
from ..errors import InputError, RodoptError

__all__ = ["register", "run", "Timer", "limit_blas_threads", "PROBLEM_NAMES"]

#: Problems in the order they run.
PROBLEM_NAMES = ("fit", "inverse", "bounded", "forward", "critical", "ipopt", "stress",
                 "battery")

#: The bounded battery per mode: problem count and methods (the default, the default with
#: the wide search, whose answers the gap is measured against too, and the formulations it
#: could use).
_BATTERY = {"quick": (40, ("auto",)),
            "full": (500, ("auto", "auto-wide", "nlp-angles", "nlp-reduced"))}

#: Methods allowed to N = 10^5 (O(N) closed forms); the others stop at 10^4.
_LINEAR = {"closed-form", "closed-form-fast", "newton", "fast", "bisection", "nlp"}

_SIZES = {
    "full": ((10, 30, 100, 300, 1000, 3000, 10000), (30000, 100000)),
    "quick": ((10, 30, 100, 1000), (10000, 100000)),
}


# ---------------------------------------------------------------------------
# measurement

class Timer:
    """Median wall time of a call: one first call, then ``repeats`` more.

    Calls whose first run exceeds a fifth of ``cap`` are repeated once (so
    that a first call that builds a solver is never the time reported), and
    not at all beyond three times ``cap``. After each measurement ``first``
    holds the first call's return value (its stats carry the build time).
    ``clock(out)``, when given, replaces the wall time of each call (for
    functions that time their own phases).
    """

    def __init__(self, repeats=5, cap=10.0):
        self.repeats, self.cap = int(repeats), float(cap)
        self.first = None

    def __call__(self, call, clock=None):
        tic = time.perf_counter()
        out = self.first = call()
        first = time.perf_counter() - tic
        if clock is not None:
            first = clock(out)
        reps = self.repeats if first <= 0.2 * self.cap else (1 if first <= 3 * self.cap else 0)
        times = []
        for _ in range(max(reps, 0)):
            tic = time.perf_counter()
            out = call()
            times.append(clock(out) if clock is not None else time.perf_counter() - tic)
        return (statistics.median(times) if times else first, first), out


def limit_blas_threads(n=1):
    """Set the thread count of every OpenBLAS loaded in this process.

    Returns
    -------
    list of str
        The libraries changed (found through ``/proc/self/maps``; Linux only).
    """
    changed = []
    try:
        with open("/proc/self/maps") as fh:
            paths = sorted({line.split()[-1] for line in fh
                            if "openblas" in line.lower() and ".so" in line})
    except OSError:
        return changed
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for symbol in ("openblas_set_num_threads", "scipy_openblas_set_num_threads64_",
                       "scipy_openblas_set_num_threads", "openblas_set_num_threads64_"):
            fn = getattr(lib, symbol, None)
            if fn is not None:
                fn(ctypes.c_int(int(n)))
                changed.append(os.path.basename(path))
                break
    return changed


def _clear_solver_caches():
    """Forget compiled solvers so that each problem's first call builds (and times) its solver."""
    from .. import clear_solver_caches

    clear_solver_caches()


def _machine():
    info = {"python": sys.version.split()[0], "platform": platform.platform(),
            "cpus": os.cpu_count(), "numpy": np.__version__}
    try:
        import casadi

        info["casadi"] = casadi.__version__
    except ImportError:  # pragma: no cover
        pass
    try:
        import scipy

        info["scipy"] = scipy.__version__
    except ImportError:  # pragma: no cover
        pass
    try:
        with open("/proc/cpuinfo") as fh:
            info["cpu"] = next(line.split(":", 1)[1].strip() for line in fh
                               if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    info["load_average"] = os.getloadavg() if hasattr(os, "getloadavg") else None
    return info


# ---------------------------------------------------------------------------
# sweeps

def _sizes(method, mode, max_n):
    base, big = _SIZES[mode]
    sizes = list(base) + (list(big) if method in _LINEAR else [])
    return [n for n in sizes if max_n is None or n <= max_n]


#: Dense formulations: their cost (and CasADi's build of a dense Hessian) grows
#: at least like N^3 once the overheads are paid, whatever the small-N slope says
#: (nlp-reduced: 0.09 s at N = 300, 67 s at N = 1000, qpOASES' dense active set).
_DENSE = {"nlp-curvature", "nlp-reduced", "paper", "scipy", "scipy-trust-constr", "dense"}


def _predict(points, n, method=None):
    """Time at ``n`` extrapolated from the last two measured (N, time) points."""
    floor = 3.0 if method in _DENSE else 1.0
    if len(points) < 2:
        return points[-1][1] * (n / points[-1][0]) ** 3 if points else 0.0
    (n1, t1), (n2, t2) = points[-2:]
    slope = max(floor, np.log(max(t2, 1e-9) / max(t1, 1e-9)) / np.log(n2 / n1))
    return t2 * (n / n2) ** slope


def _sweep(problem, method, mode, max_n, timer, progress, rows):
    points = []
    for n in _sizes(method, mode, max_n):
        if points and _predict(points, n, method) > 3.0 * timer.cap:
            progress(f"  {problem.name} {method}: stop before N={n} (predicted "
                     f"{_predict(points, n, method):.3g} s > 3 x cap {timer.cap:g} s)")
            break
        try:
            row = problem.run(method, n, timer)
        except RodoptError as exc:
            progress(f"  {problem.name} {method} N={n}: FAILED ({' '.join(str(exc).split())[:160]})")
            rows.append({"method": method, "N": n, "time_s": float("nan"), "build_s": float("nan"),
                         "failed": 1})
            break
        row.setdefault("failed", 0)
        rows.append(row)
        errs = ", ".join(f"{k[6:]} {v:.2g}" for k, v in row.items()
                         if k.startswith("error_") and isinstance(v, float))
        progress(f"  {problem.name} {method} N={n}: {row['time_s']:.4g} s "
                 f"(build {row['build_s']:.3g} s) {errs}")
        points.append((n, row["time_s"] + row["build_s"]))
        if row["time_s"] + row["build_s"] > timer.cap:
            break


def _bounded_references(problem, rows, progress):
    from .problems import tight_reference

    refs = {}
    for n in sorted({r["N"] for r in rows if "objective" in r}):
        if n <= 3000:
            try:
                refs[n] = tight_reference(n)
            except RodoptError as exc:
                progress(f"  bounded reference N={n}: failed ({exc})")
    solved = [r for r in rows if "objective" in r]
    failed = [r for r in rows if "objective" not in r]
    return problem.finish(solved, refs) + failed


def _ipopt_settings(mode, max_n, timer, progress):
    """IPOPT settings on the bounded problem: one row per (formulation/setting, N)."""
    from .problems import MAT, TIGHT_IPOPT, _problem_data, bounded_case, bounded_errors
    from ..energy import equilibrium_rest_curvatures
    from ..geometry import ArcSpline
    from ..options import SolverOptions
    from ..statics import forward_statics
    from ..statics.formulations import Flags, get_formulation

    # other solvers for the same problem, by options (small N: dense SQP, QR-based QPs)
    qrqp = {"qpsol": "qrqp", "qpsol_options": {"print_iter": False, "print_header": False,
                                               "print_info": False, "error_on_fail": False}}
    solvers = [("nlp-reduced/SX/sqp-qpoases", "nlp-reduced", SolverOptions()),
               ("nlp-reduced/SX/ipopt", "nlp-reduced", SolverOptions(nlp_solver="ipopt")),
               ("nlp-angles/SX/sqp-qrqp", "nlp-angles",
                SolverOptions(nlp_solver="sqpmethod", symbolic="SX", sqp=qrqp))]

    settings = [
        ("default", {}), ("limited-memory", {"ipopt": {"hessian_approximation": "limited-memory"}}),
        ("tight", {"ipopt": dict(TIGHT_IPOPT.ipopt)}),
        ("monotone-mu", {"ipopt": {"mu_strategy": "monotone"}}),
        ("mumps-pivtol-1e-4", {"ipopt": {"mumps_pivtol": 1e-4}}),
        ("mumps-no-scaling", {"ipopt": {"mumps_scaling": 0, "mumps_permuting_scaling": 0}}),
    ]
    if mode == "full":   # code generation: minutes of C compilation, so full runs only, N = 30
        settings.append(("jit", {"casadi": {"jit": True, "compiler": "shell",
                                            "jit_options": {"flags": ["-O1"]}}}))
    forms = [("nlp-angles", "MX"), ("nlp-angles", "SX"), ("nlp-curvature", "MX"),
             ("nlp-curvature", "SX")]
    sizes = (30, 300) if mode == "quick" else (30, 300, 1000)
    # the dense formulation's largest size per mode (SX build: 29 s at N = 300)
    dense_max = 30 if mode == "quick" else 300
    rows = []
    for n in sizes:
        if max_n is not None and n > max_n:
            continue
        spline, (lo, hi) = bounded_case(n)
        data = _problem_data(spline, lo, hi)
        k0 = np.clip(equilibrium_rest_curvatures(spline, MAT.EI, MAT.q), lo, hi)
        start = {"angles": forward_statics(spline.lengths, k0, MAT, spline.theta0,
                                           initial=spline).angles(),
                 "rest_curvatures": k0, "EI": MAT.EI}
        cases = []
        for name, sym in forms:
            if name == "nlp-curvature" and n > dense_max:
                continue
            for label, opts in settings:
                if sym == "SX" and label not in ("default", "tight", "jit"):
                    continue
                if label == "jit" and (n > 30 or name != "nlp-angles"):
                    continue
                if name == "nlp-curvature" and n > 100 and label not in ("default", "tight"):
                    continue
                cases.append((f"{name}/{sym}/{label}", name, SolverOptions(symbolic=sym, **opts)))
        if n <= 100:      # the dense SQP's Hessian graph grows as N^2; qrqp's QR too
            cases += solvers
        for method, name, opts in cases:
            try:
                form, _ = get_formulation(name, n, Flags(), opts)
                if _BLAS[0]:
                    limit_blas_threads(_BLAS[0])
                timing, sol = timer(lambda: form.solve(data, start))
            except RodoptError as exc:
                progress(f"  ipopt {method} N={n}: FAILED ({' '.join(str(exc).split())[:120]})")
                rows.append({"method": method, "N": n, "time_s": float("nan"),
                             "build_s": float("nan"), "failed": 1})
                continue
            eq = ArcSpline.from_angles(spline.lengths, sol.angles)
            errs = bounded_errors(spline, eq, sol.rest_curvatures, sol.stats["moment_residual"],
                                  lo, hi)
            rows.append({"method": method, "N": n, "time_s": timing[0],
                         "build_s": form.build_time, "objective": errs["objective"],
                         "error_bounds": errs["error_bounds"],
                         "error_equilibrium": errs["error_equilibrium"],
                         "iterations": sol.stats["iterations"], "failed": 0})
            progress(f"  ipopt {method} N={n}: {timing[0]:.4g} s (build {form.build_time:.3g} s), "
                     f"{sol.stats['iterations']} iterations, objective {errs['objective']:.12g}")
    best = {}
    for r in rows:
        if "objective" in r:
            best[r["N"]] = min(best.get(r["N"], np.inf), r["objective"])
    for r in rows:
        if "objective" in r:
            r["error_objective"] = (r.pop("objective") - best[r["N"]]) / best[r["N"]]
    return rows


_BLAS = [1]


# ---------------------------------------------------------------------------
# output

def _write_csv(path, rows):
    keys = ["method", "N", "time_s", "build_s"]
    extra = sorted({k for r in rows for k in r if k.startswith("error_")})
    rest = sorted({k for r in rows for k in r} - set(keys) - set(extra))
    fields = keys + extra + rest
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields, restval="")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def slopes(rows, min_n=100, last=3):
    """Least-squares slope of log(time) against log(N) per method: its ``last`` largest N >= ``min_n``.

    The largest sizes show the asymptotic cost; at small N fixed overheads
    (Python, CasADi calls, IPOPT set-up) flatten every curve.
    """
    out = {}
    for method in sorted({r["method"] for r in rows}):
        pts = sorted((r["N"], r["time_s"]) for r in rows if r["method"] == method
                     and r["N"] >= min_n and np.isfinite(r["time_s"]) and r["time_s"] > 0)[-last:]
        if len(pts) >= 2:
            n, t = np.array(pts, dtype=float).T
            out[method] = float(np.polyfit(np.log(n), np.log(t), 1)[0])
    return out


def _plots(name, rows, folder, dpi=90):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    errors = sorted({k for r in rows for k in r if k.startswith("error_")})
    methods = sorted({r["method"] for r in rows})
    ok = [r for r in rows if not r.get("failed")]
    paths = []
    if errors:
        fig = Figure(figsize=(4.2 * len(errors), 3.6), layout="constrained")
        FigureCanvasAgg(fig)
        for i, err in enumerate(errors):
            ax = fig.add_subplot(1, len(errors), i + 1)
            for m in methods:
                pts = [(r["time_s"], max(abs(r[err]), 1e-17), r["N"]) for r in ok
                       if r["method"] == m and isinstance(r.get(err), float) and np.isfinite(r[err])]
                if pts:
                    t, e, n = zip(*pts)
                    ax.loglog(t, e, "o-", ms=3, label=m)
                    ax.annotate(f"{n[-1]}", (t[-1], e[-1]), fontsize=6)
            ax.set_xlabel("time (s)")
            ax.set_ylabel(err.replace("error_", "error: "))
            ax.grid(True, which="major", alpha=0.3)
            if i == 0:
                ax.legend(fontsize=6)
        fig.suptitle(f"{name}: error against time (labels: largest N)", fontsize=9)
        path = folder / f"{name}-pareto.png"
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    fig = Figure(figsize=(5.2, 3.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    fitted = slopes(ok)
    for m in methods:
        pts = [(r["N"], r["time_s"]) for r in ok if r["method"] == m and np.isfinite(r["time_s"])]
        if pts:
            n, t = zip(*pts)
            label = f"{m} (slope {fitted[m]:.2f})" if m in fitted else m
            ax.loglog(n, t, "o-", ms=3, label=label)
    ax.set_xlabel("N")
    ax.set_ylabel("time (s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=6)
    ax.set_title(f"{name}: cost against N (slope over the 3 largest N)", fontsize=9)
    path = folder / f"{name}-cost.png"
    fig.savefig(path, dpi=dpi)
    paths.append(path)
    return paths


def _targets(results):
    """The issue's three headline numbers, from the rows just measured."""
    def pick(problem, method, n):
        for r in results.get(problem, []):
            if r["method"] == method and r["N"] == n and not r.get("failed"):
                return r
        return None

    out = {}
    cf, fast = pick("inverse", "closed-form", 100000), pick("inverse", "closed-form-fast", 100000)
    crit = pick("critical", "fast", 100000)
    if cf or fast:
        out["closed_form_with_stability_N1e5"] = {
            "target_s": 0.1,
            "public_inverse_statics_s": cf and cf["time_s"],
            "fast_stability_path_s": fast and fast["time_s"],
            "error_k0_straight_rod": (fast or cf)["error_k0"],
            "error_roundtrip_m": (fast or cf)["error_roundtrip"],
            "critical_stiffness_error_vs_continuum": crit and crit["error_continuum"],
            "critical_stiffness_error_vs_arpack": crit and crit["error_discrete"]}
    ang = pick("bounded", "nlp-angles", 1000)
    if ang:
        out["bounded_nlp_angles_N1000"] = {
            "target_s": 1.0, "time_s": ang["time_s"], "build_s": ang["build_s"],
            "error_objective": ang["error_objective"], "error_bounds": ang["error_bounds"],
            "error_equilibrium": ang["error_equilibrium"]}
    a30 = {r["method"]: r for r in results.get("bounded", []) if r["N"] == 30 and not r.get("failed")}
    ours = [a30[m] for m in ("auto", "nlp-reduced", "nlp-angles", "nlp-angles-tight") if m in a30]
    for name in ("scipy", "scipy-trust-constr"):
        ref = a30.get(name)
        if ref is None or not ours:
            continue
        if "auto" in a30:    # the default on its own, whether or not it is the fastest
            auto = a30["auto"]
            # (auto polishes its answer on the ranking score, node distances without the
            # node-angle term: J may be above the NLPs' optimum while the score is below)
            out[f"bounded_N30_default_vs_{name}"] = {
                "target_speedup": 10.0, "time_s": auto["time_s"],
                "error_objective": auto["error_objective"], "error_bounds": auto["error_bounds"],
                "error_score": auto["error_score"],
                "scipy_time_s": ref["time_s"], "scipy_error_objective": ref["error_objective"],
                "scipy_error_score": ref["error_score"],
                "speedup": ref["time_s"] / auto["time_s"],
                "objective_equal_or_better":
                    bool(auto["error_objective"] <= ref["error_objective"] + 1e-12),
                "score_equal_or_better": bool(auto["error_score"] <= ref["error_score"] + 1e-12)}
        # equal objective: within 1e-12 relative (the scale of a 5e-15 bound violation)
        fair = [r for r in ours if r["error_objective"] <= ref["error_objective"] + 1e-12]
        chosen = min(fair or ours, key=lambda r: r["time_s"])
        out[f"bounded_N30_vs_{name}"] = {
            "target_speedup": 10.0, "rodopt_method": chosen["method"],
            "rodopt_time_s": chosen["time_s"], "rodopt_error_objective": chosen["error_objective"],
            "rodopt_error_bounds": chosen["error_bounds"],
            "scipy_time_s": ref["time_s"], "scipy_error_objective": ref["error_objective"],
            "scipy_error_bounds": ref["error_bounds"],
            "speedup": ref["time_s"] / chosen["time_s"],
            "objective_equal_or_better": bool(fair)}
    return out


# ---------------------------------------------------------------------------
# entry points

def run(out="bench-out", *, quick=False, problems=None, max_n=None, repeats=None,
        time_cap=None, plots=True, blas_threads=1, progress=None, battery_seed=0):
    """Run the benchmarks and write CSVs, plots and ``targets.json`` into ``out``.

    Parameters
    ----------
    out : str or Path
        Output folder (created).
    quick : bool
        Smaller sizes, 3 repeats, a 1 s time cap (under 2 minutes in all).
    problems : sequence of str, optional
        Subset of :data:`PROBLEM_NAMES` (default all).
    max_n : int, optional
        Largest N for every method.
    repeats : int, optional
        Timed repeats after the first call (default 5, quick 3).
    time_cap : float, optional
        Seconds per solve above which a method stops growing N (default 10, quick 1).
    plots : bool
        Write the PNG plots.
    blas_threads : int
        OpenBLAS threads (0: leave as is).
    progress : callable, optional
        ``progress(str)``; default prints to stderr.
    battery_seed : int
        Seed of the bounded battery (:func:`rodopt.bench.battery.generate`; 0: the defaults').

    Returns
    -------
    dict
        ``{problem: rows}`` plus ``"targets"`` and ``"machine"``.
    """
    from .problems import PROBLEMS

    for name, value in (("max_n", max_n), ("repeats", repeats), ("time_cap", time_cap)):
        if value is not None and not value > 0:
            raise InputError(f"{name}: expected a positive number, got {value!r}")
    battery_seed = integer("battery_seed", battery_seed, minimum=0)
    chosen = list(PROBLEM_NAMES if problems is None else problems)
    bad = [p for p in chosen if p not in PROBLEM_NAMES]
    if bad:
        raise InputError(f"problems: expected names from {', '.join(PROBLEM_NAMES)}, got {bad[0]!r}")
    try:
        import scipy  # noqa: F401
    except ImportError:
        raise InputError("rodopt bench: needs scipy for the baselines and ground truths "
                         "(pip install 'rodopt[bench]')") from None
    import scipy.linalg  # noqa: F401  (imported once, outside every timed call)
    import scipy.optimize  # noqa: F401
    import scipy.sparse.linalg  # noqa: F401

    mode = "quick" if quick else "full"
    timer = Timer(repeats if repeats is not None else (3 if quick else 5),
                  time_cap if time_cap is not None else (1.0 if quick else 10.0))
    progress = progress or (lambda text: print(text, file=sys.stderr, flush=True))
    folder = Path(out)
    (folder / "img").mkdir(parents=True, exist_ok=True)
    _BLAS[0] = int(blas_threads)
    results = {"machine": _machine()}
    started = time.perf_counter()
    for name in chosen:
        tic = time.perf_counter()
        progress(f"[{name}]")
        _clear_solver_caches()
        if blas_threads:
            results["machine"]["blas_limited"] = limit_blas_threads(blas_threads)
        if name == "ipopt":
            rows = _ipopt_settings(mode, max_n, timer, progress)
        elif name == "stress":
            from .stress import run_stress

            rows = run_stress(mode, progress)
        elif name == "battery":
            from .battery_run import bench_battery

            rows, results["battery_summary"] = bench_battery(*_BATTERY[mode], progress,
                                                             battery_seed)
        else:
            problem = PROBLEMS[name]()
            rows = []
            for method in problem.methods:
                _sweep(problem, method, mode, max_n, timer, progress, rows)
                if blas_threads:
                    limit_blas_threads(blas_threads)   # CasADi loads its own OpenBLAS lazily
            if name == "bounded":
                rows = _bounded_references(problem, rows, progress)
        results[name] = rows
        _write_csv(folder / f"{name}.csv", rows)
        if plots and rows and name not in ("stress", "battery"):
            _plots(name, rows, folder / "img")
        progress(f"[{name}] {time.perf_counter() - tic:.1f} s")
    results["targets"] = _targets(results)
    if "battery_summary" in results:
        results["targets"]["battery"] = results["battery_summary"]
    results["machine"]["load_average_end"] = os.getloadavg() if hasattr(os, "getloadavg") else None
    results["machine"]["date"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    results["machine"]["total_s"] = time.perf_counter() - started
    (folder / "targets.json").write_text(json.dumps(
        {"machine": results["machine"], "targets": results["targets"]}, indent=1, default=float))
    return results


def _cmd_bench(args):
    problems = None if args.problems is None else [p.strip() for p in args.problems.split(",") if p.strip()]
    res = run(args.out, quick=args.quick, problems=problems, max_n=args.max_n,
              repeats=args.repeats, time_cap=args.time_cap, plots=not args.no_plots,
              blas_threads=args.blas_threads, battery_seed=args.battery_seed)
    print(json.dumps(res["targets"], indent=1, default=float))
    print(f"results in {args.out} ({res['machine']['total_s']:.1f} s)")
    return 0


def register(subparsers):
    """Add the ``bench`` subcommand to the ``rodopt`` command line."""
    p = subparsers.add_parser(
        "bench", help="benchmark formulations: time against error, CSVs and plots",
        description="For each problem (fit, inverse statics unbounded and bounded, forward "
                    "statics, critical stiffness) and formulation (closed-form, nlp-curvature, "
                    "nlp-angles, nlp-reduced, scipy), over N from 10 up, record wall time (median of "
                    "repeats; build separate) and error against ground truth; write "
                    "DIR/<problem>.csv, DIR/ipopt.csv (IPOPT settings), DIR/stress.csv (stress "
                    "suite), DIR/battery.csv (the bounded battery: 500 generated problems, 40 "
                    "with --quick), DIR/targets.json and plots in DIR/img.",
        epilog="--quick runs in under 2 minutes. See benchmarks/README.md for the measured "
               "numbers and what they mean.")
    p.add_argument("--quick", action="store_true", help="small sizes, 3 repeats, 1 s time cap")
    p.add_argument("--out", "-o", default="bench-out", metavar="DIR",
                   help="output folder (default bench-out)")
    p.add_argument("--problems", metavar="P,...",
                   help=f"comma-separated subset of {','.join(PROBLEM_NAMES)}")
    p.add_argument("--max-n", type=int, metavar="N", help="largest N for every method")
    p.add_argument("--repeats", type=int, metavar="R",
                   help="timed repeats after the first call (default 5, quick 3)")
    p.add_argument("--time-cap", type=float, metavar="S",
                   help="a method stops growing N once a solve takes longer (default 10, quick 1)")
    p.add_argument("--blas-threads", type=int, default=1, metavar="T",
                   help="OpenBLAS threads during the runs (default 1; 0 leaves them alone)")
    p.add_argument("--no-plots", action="store_true", help="CSV and JSON only")
    p.add_argument("--battery-seed", type=int, default=0, metavar="S", help="seed of the "
                   "bounded battery (default 0, the defaults' own; others are held out)")
    p.set_defaults(func=_cmd_bench)
    return p
