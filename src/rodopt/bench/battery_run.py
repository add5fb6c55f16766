r"""Run the bounded battery (:mod:`rodopt.bench.battery`): verify, baseline, time, summarise.

* :func:`check_answer` / :func:`verify` check an answer independently of its own
  report: clamp, bounds, the moment residual, positive definiteness of the
  dense curvature Hessian and the stability margin.
* :func:`baseline` is what a user would do without an NLP: clip the closed-form
  rest curvatures to the bounds and let the rod settle (forward statics).
* :func:`run` solves every problem with every method (twice: the second call is
  timed, so the solver build of the first is excluded and recorded apart) and
  returns one row per problem and method; :func:`summarize` and
  :func:`format_summary` reduce the rows to one line per method.

Only the public API of :mod:`rodopt` is used. From the command line:
``python -m rodopt.bench.battery_run --count 500 --csv rows.csv``.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import math
import sys
import time
from dataclasses import dataclass

import numpy as np

import rodopt

from .battery import (BASELINE_RTOL, BOUND_RTOL, GAP_RTOL, MARGIN_TOL, MAX_N, METHODS,
                      N_BUCKETS, RESIDUAL_TOL, RMS_FLOOR, VARIANTS, load_rows, problem,
                      write_csv)

__all__ = ["Verdict", "check_answer", "verify", "shape_rms", "baseline", "run", "summarize",
           "format_summary", "bench_battery", "main", "CERTIFIED"]

#: The words by which an InfeasibleError carries the solver's proof that no stable equilibrium
#: exists (:func:`rodopt.statics.instability.check_stable_reachable`; a test keeps them in step).
CERTIFIED = "exists inside them at EI"


# ---------------------------------------------------------------------------
# verification

@dataclass(frozen=True)
class Verdict:
    """Outcome of :func:`check_answer`.

    Attributes
    ----------
    ok : bool
        Every check passed.
    reason : str
        ``""`` when ok; else ``"<check>: <numbers>"``, the first check that failed
        (``clamp``, ``rest-bounds``, ``curvature-bounds``, ``residual``,
        ``unstable``, ``margin``).
    rms : float
        rms node distance to the sketch (length units).
    min_eigenvalue : float
        Smallest ``lambda`` of ``H x = lambda diag(l) x``, ``H`` the dense
        curvature Hessian (N m^2); NaN when the shape check failed first.
    """

    ok: bool
    reason: str
    rms: float
    min_eigenvalue: float = float("nan")


def shape_rms(problem, spline):
    """rms distance between the nodes of ``spline`` and of the sketch (length units)."""
    d = np.asarray(spline.nodes()) - np.asarray(problem.spline.nodes())
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def _bound_arrays(pair, n):
    lo = np.full(n, -np.inf)
    hi = np.full(n, np.inf)
    if pair is not None:
        for side, arr in ((0, lo), (1, hi)):
            if pair[side] is not None:
                arr[:] = np.broadcast_to(np.asarray(pair[side], dtype=float), (n,))
    return lo, hi


def _worst_violation(values, lo, hi, allowance):
    """``(index, excess)`` of the worst violation beyond ``allowance``, or None."""
    with np.errstate(invalid="ignore"):
        excess = np.maximum(lo - values, values - hi) - allowance
    excess = np.where(np.isnan(excess), -np.inf, excess)
    j = int(np.argmax(excess))
    return (j, float(excess[j] + allowance[j])) if excess[j] > 0 else None


def _relative(excess, value, total):
    return excess / max(abs(value), 1.0 / total)


def _is_positive_definite(matrix):
    try:
        np.linalg.cholesky(matrix)
    except np.linalg.LinAlgError:
        return False
    return True


def _min_eigenvalue(matrix):
    if matrix.shape[0] <= 300:
        return float(np.linalg.eigvalsh(matrix)[0])
    try:
        from scipy.linalg import eigh
    except ImportError:                       # pragma: no cover - scipy is optional
        return float(np.linalg.eigvalsh(matrix)[0])
    return float(eigh(matrix, eigvals_only=True, subset_by_index=[0, 0])[0])


def _bound_verdict(check, symbol, values, pair, total, rms, rounding=0.0):
    """The failed Verdict of ``values`` against the bounds ``pair``, or None.

    Allowance per entry: ``BOUND_RTOL max(|bound|, 1/L)`` plus ``rounding``.
    """
    lo, hi = _bound_arrays(pair, values.size)
    with np.errstate(invalid="ignore"):
        allow = BOUND_RTOL * np.maximum(1.0 / total, np.nan_to_num(
            np.maximum(np.abs(lo), np.abs(hi)), posinf=0.0)) + rounding
    bad = _worst_violation(values, lo, hi, allow)
    if bad is None:
        return None
    j, excess = bad
    return Verdict(False, f"{check}: {symbol}[{j}] = {values[j]:.6g} outside by {excess:.3g} "
                          f"({excess * total:.3g}/L, {_relative(excess, values[j], total):.3g} "
                          "relative)", rms)


def check_answer(problem, equilibrium, rest_curvatures):
    """Check an answer ``(equilibrium, k0)`` against the problem, trusting nothing it reports.

    Checks, in order: the equilibrium has the sketch's lengths, clamp angle and
    clamp position; ``k0`` is finite and inside the rest bounds (allowance
    ``BOUND_RTOL max(|bound|, 1/L)``); the equilibrium's curvatures are inside
    the curvature bounds (the same allowance plus the rounding of
    ``diff(theta)/l``); every arc's moment residual
    ``|dE_p/dk_j| / l_j <= RESIDUAL_TOL (q L^2 + EI (1/L + |k_j| + |k0_j|))`` (with
    :func:`rodopt.energy.gradient`; the scale holds the terms that cancel, so the
    test is attainable in float64 at drawn cusps); the dense curvature Hessian
    (:func:`rodopt.energy.hessian`), scaled to the elastic metric
    ``H_ij / sqrt(l_i l_j)``, is positive definite (Cholesky, i.e. all LDL^T
    pivots positive); with ``stability="enforce"`` and margin ``m``, also
    ``H - (m/(1+m) - MARGIN_TOL) EI diag(l)`` is positive definite.

    Parameters
    ----------
    problem : Problem
    equilibrium : rodopt.ArcSpline
    rest_curvatures : array_like, shape (N,)

    Returns
    -------
    Verdict
    """
    sketch, mat = problem.spline, problem.material
    n, total = sketch.n_segments, sketch.length
    if not isinstance(equilibrium, rodopt.ArcSpline) or equilibrium.n_segments != n:
        return Verdict(False, "clamp: not an ArcSpline with N arcs", float("nan"))
    rms = shape_rms(problem, equilibrium)
    if not np.allclose(equilibrium.lengths, sketch.lengths, rtol=1e-12, atol=0.0):
        return Verdict(False, "clamp: lengths differ from the sketch's", rms)
    if abs(equilibrium.theta0 - sketch.theta0) > 1e-12 * (1.0 + abs(sketch.theta0)):
        return Verdict(False, f"clamp: theta0 {equilibrium.theta0!r} != {sketch.theta0!r}", rms)
    if np.max(np.abs(np.asarray(equilibrium.origin) - sketch.origin)) > 1e-12 * (1.0 + total):
        return Verdict(False, "clamp: origin moved", rms)
    k0 = np.asarray(rest_curvatures, dtype=float)
    if k0.shape != (n,) or not np.all(np.isfinite(k0)):
        return Verdict(False, "rest-bounds: k0 not finite of shape (N,)", rms)
    kw = problem.kwargs
    bad = _bound_verdict("rest-bounds", "k0", k0, kw.get("rest_curvature_bounds"), total, rms)
    if bad is not None:
        return bad
    k = np.asarray(equilibrium.curvatures)
    theta_max = float(np.max(np.abs(equilibrium.angles())))
    bad = _bound_verdict("curvature-bounds", "k", k, kw.get("curvature_bounds"), total, rms,
                         8 * np.finfo(float).eps * (1.0 + theta_max) / equilibrium.lengths)
    if bad is not None:
        return bad
    grad = rodopt.energy.gradient(equilibrium, k0, mat)
    moment = np.abs(grad) / equilibrium.lengths
    # per arc: the terms that cancel in the imbalance are EI k, EI k0 and q L^2
    scale = mat.q * total**2 + mat.EI * (1.0 / total + np.abs(k) + np.abs(k0))
    worst = float(np.max(moment / scale))
    if not worst <= RESIDUAL_TOL:
        return Verdict(False, f"residual: max_j |dE/dk_j|/l_j = {worst:.3g} "
                              "(q L^2 + EI (1/L + |k_j| + |k0_j|))", rms)
    hess = np.asarray(rodopt.energy.hessian(equilibrium, mat), dtype=float)
    root = 1.0 / np.sqrt(equilibrium.lengths)
    scaled = hess * np.outer(root, root)
    scaled = 0.5 * (scaled + scaled.T)
    lam = _min_eigenvalue(scaled)
    if not _is_positive_definite(scaled):
        return Verdict(False, f"unstable: Hessian not positive definite (lambda_min = "
                              f"{lam / mat.EI:.3g} EI)", rms, lam)
    if kw.get("stability") == "enforce":
        m = float(kw.get("stability_margin", 0.01))
        need = m / (1.0 + m) - MARGIN_TOL
        if need > 0 and not _is_positive_definite(scaled - need * mat.EI * np.eye(n)):
            return Verdict(False, f"margin: lambda_min = {lam / mat.EI:.6g} EI < m/(1+m) = "
                                  f"{m / (1 + m):.6g} EI", rms, lam)
    return Verdict(True, "", rms, lam)


def verify(problem, result):
    """Independent check of an :class:`rodopt.InverseResult` (``result.stable`` is not used).

    Parameters
    ----------
    problem : Problem
    result : rodopt.InverseResult

    Returns
    -------
    ok : bool
    reason : str
        ``""`` when ok, else the first failed check (see :func:`check_answer`).
    """
    verdict = check_answer(problem, result.equilibrium, result.rest_curvatures)
    return verdict.ok, verdict.reason


def baseline(problem):
    """rms node distance of the clipped closed form, settled by forward statics.

    The closed-form rest curvatures of the sketch, clipped to the rest bounds,
    released from the sketch and from the rest shape (:func:`rodopt.forward_statics`
    with ``initial=spline`` and without): the better admissible one.

    Parameters
    ----------
    problem : Problem

    Returns
    -------
    float or None
        None when forward statics fails, or the settled rod is not an admissible
        answer by :func:`check_answer` (unstable, outside the curvature bounds,
        below the stability margin).
    """
    sp, mat = problem.spline, problem.material
    k0 = rodopt.energy.equilibrium_rest_curvatures(sp, mat.EI, mat.q)
    lo, hi = _bound_arrays(problem.kwargs.get("rest_curvature_bounds"), sp.n_segments)
    k0c = np.clip(k0, lo, hi)
    best = None
    for start in (sp, None):          # released from the sketch, and from its rest shape
        try:
            eq = rodopt.forward_statics(sp.lengths, k0c, mat, theta0=sp.theta0,
                                        origin=sp.origin, initial=start)
        except rodopt.RodoptError:
            continue
        verdict = check_answer(problem, eq, k0c)
        if verdict.ok and (best is None or verdict.rms < best):
            best = verdict.rms
    return best


# ---------------------------------------------------------------------------
# running

def _skip_reason(problem, method):
    if method in MAX_N and problem.n > MAX_N[method]:
        return f"N > {MAX_N[method]}"
    if method == "nlp-reduced" and problem.kwargs.get("stability") == "enforce":
        return "stability='enforce' unsupported"
    return ""


def _method_and_options(method, options):
    """The ``method`` and ``options`` of :func:`rodopt.inverse_statics` for a battery
    method: a :data:`VARIANTS` name is ``auto`` with its fields set on ``options``."""
    if method not in VARIANTS:
        return method, options
    name, fields = VARIANTS[method]
    return name, dataclasses.replace(options or rodopt.SolverOptions(), **fields)


def _call(problem, method, options=None):
    """``(result or None, status, reason, seconds)`` of one inverse_statics call."""
    method, options = _method_and_options(method, options)
    tic = time.perf_counter()
    try:
        res = rodopt.inverse_statics(problem.spline, problem.material, method=method,
                                     options=options,
                                     **problem.kwargs)
    except rodopt.InfeasibleError as exc:
        return None, "infeasible", str(exc)[:200], time.perf_counter() - tic
    except Exception as exc:  # noqa: BLE001 - every failure is a measurement
        return None, f"failed:{type(exc).__name__}", str(exc)[:200], time.perf_counter() - tic
    return res, "ok", "", time.perf_counter() - tic


def _solve_row(problem, method, base, repeat_limit, options=None):
    row = dict(problem.describe(), method=method, status="", reason="", rms=float("nan"),
               baseline_rms=float("nan") if base is None else base, time=float("nan"),
               first_time=float("nan"), build_time=float("nan"), solver="",
               iterations=float("nan"), min_eigenvalue=float("nan"), reported_stable="",
               stable_flag_wrong="", repeat_diff=float("nan"), first_status="", timed="",
               k0_digest="", answer_source="")
    skip = _skip_reason(problem, method)
    if skip:
        row.update(status="skipped", reason=skip)
        return row
    first, first_status, first_reason, first_time = _call(problem, method, options)
    build = float(first.stats.get("build_time", 0.0)) if first is not None else float("nan")
    if repeat_limit is not None and first_time - np.nan_to_num(build) > repeat_limit:
        # too slow to repeat: the first call, less its build (unknown after a failure)
        res, status, reason = first, first_status, first_reason
        seconds = first_time - np.nan_to_num(build)
        timed = "first-minus-build" if first is not None else "first"
    else:
        res, status, reason, seconds = _call(problem, method, options)
        timed = "second"
    row.update(first_time=first_time, time=seconds, first_status=first_status, timed=timed,
               build_time=build)
    if res is None:
        row.update(status=status, reason=reason)
        return row
    row["answer_source"] = str(res.stats.get("answer_source", res.stats.get("method", "")))
    row["k0_digest"] = hashlib.sha1(np.ascontiguousarray(res.rest_curvatures).tobytes()).hexdigest()
    verdict = check_answer(problem, res.equilibrium, res.rest_curvatures)
    if verdict.ok:
        status = "ok"
    elif verdict.reason.startswith("unstable"):
        status = "unstable"
    else:
        status = "invalid:" + verdict.reason.split(":", 1)[0]
    row.update(status=status, reason=verdict.reason, rms=verdict.rms,
               min_eigenvalue=verdict.min_eigenvalue, solver=str(res.stats.get("method", "")),
               iterations=res.stats.get("iterations", float("nan")),
               reported_stable=bool(res.stable))
    if verdict.ok or verdict.reason.startswith(("unstable", "margin")):
        row["stable_flag_wrong"] = bool(res.stable) == verdict.reason.startswith("unstable")
    if first is not None and first is not res:
        row["repeat_diff"] = float(np.max(np.linalg.norm(np.asarray(first.equilibrium.nodes())
                                                         - np.asarray(res.equilibrium.nodes()),
                                                         axis=1)))
    return row


def run(problems, methods=METHODS, *, repeat_limit=None, progress=None, options=None):
    """Solve every problem with every method and verify the answers.

    Each (problem, method) is solved twice; the second call is timed (``time``,
    wall seconds) and verified, the first one's time is ``first_time`` and its
    ``stats["build_time"]`` is ``build_time`` (0 when a cached solver was reused,
    for instance ``nlp-angles`` right after ``auto`` at the same N and flags;
    NaN when the first call raised).

    Parameters
    ----------
    problems : iterable of Problem
    methods : sequence of str
        ``method`` values of :func:`rodopt.inverse_statics`.
    repeat_limit : float, optional
        Seconds: when the first call, less its build time, took longer, it is
        not repeated; its answer is verified and ``time`` is ``first_time -
        build_time`` (``timed = "first-minus-build"``), or ``first_time`` when
        it raised (``timed = "first"``, the build included). None repeats always.
    progress : callable, optional
        Called with each row as it is finished.

    Returns
    -------
    list of dict
        One row per problem and method: the problem's parameters
        (:meth:`Problem.describe`), ``method``, ``status`` (``ok``, ``unstable``,
        ``infeasible``, ``failed:<ErrorClass>``, ``invalid:<check>``,
        ``skipped``), ``reason``, ``rms``, ``baseline_rms`` (NaN when
        :func:`baseline` gives None), ``time``, ``first_time``, ``build_time``,
        ``solver`` (what ``auto`` ran), ``iterations``, ``min_eigenvalue``,
        ``reported_stable``, ``stable_flag_wrong`` (the result's ``stable``
        disagrees with the independent check), ``repeat_diff`` (largest node
        distance between the first and second answers), ``first_status``,
        ``timed`` (``second``, ``first-minus-build`` or ``first``).
    """
    rows = []
    for prob in problems:
        base = baseline(prob)
        for method in methods:
            row = _solve_row(prob, method, base, repeat_limit, options)
            rows.append(row)
            if progress is not None:
                progress(row)
    return rows


# ---------------------------------------------------------------------------
# summary

def _median(values):
    return float(np.median(values)) if len(values) else float("nan")


def _p95(values):
    return float(np.percentile(values, 95)) if len(values) else float("nan")


def summarize(rows):
    """One record per method.

    Parameters
    ----------
    rows : list of dict
        From :func:`run`.

    Returns
    -------
    list of dict
        Per method: ``count`` (problems attempted, skipped ones excluded),
        ``skipped``, ``ok``, ``failed`` (``failed:*``), ``infeasible_correct``
        (InfeasibleError on a provably infeasible problem),
        ``infeasible_wrong`` (on a provably feasible one), ``infeasible_unknown``
        (where no stable answer is guaranteed), ``infeasible_certified`` (those whose error
        carries the solver's proof that no stable equilibrium exists,
        :mod:`rodopt.statics.instability`),
        ``missed_infeasible`` (a provably infeasible problem answered otherwise
        than by InfeasibleError), ``unstable``, ``invalid``, ``worse_than_baseline``
        (verified answers with ``rms > baseline (1 + BASELINE_RTOL) + RMS_FLOOR L``),
        ``gap_over_1pct`` (verified answers with ``rms > best (1 + GAP_RTOL) +
        RMS_FLOOR L``, best over the verified answers of all methods),
        ``max_gap`` (largest relative gap), ``stable_flag_wrong``,
        ``repeat_differs`` (first and second answers more than ``1e-9 L`` apart),
        ``median_time``, ``p95_time``, ``max_time``, ``median_build``, and
        ``median_time[<bucket>]`` for each of :data:`N_BUCKETS`.
    """
    best = {}
    for r in rows:
        if r["status"] == "ok":
            best[r["problem"]] = min(best.get(r["problem"], np.inf), r["rms"])
    methods = list(dict.fromkeys(r["method"] for r in rows))
    out = []
    for m in methods:
        mine = [r for r in rows if r["method"] == m]
        ran = [r for r in mine if r["status"] != "skipped"]
        okr = [r for r in ran if r["status"] == "ok"]
        times = [r["time"] for r in ran if math.isfinite(r["time"])]
        builds = [r["build_time"] for r in ran if math.isfinite(r["build_time"])
                  and r["build_time"] > 0]
        worse = [r for r in okr if math.isfinite(r["baseline_rms"]) and r["rms"] >
                 r["baseline_rms"] * (1 + BASELINE_RTOL) + RMS_FLOOR * r["L"]]
        gaps = [(r["rms"] - best[r["problem"]]) / max(best[r["problem"]], RMS_FLOOR * r["L"])
                for r in okr]
        rec = {
            "method": m, "count": len(ran), "skipped": len(mine) - len(ran), "ok": len(okr),
            "failed": sum(r["status"].startswith("failed") for r in ran),
            "infeasible_correct": sum(r["status"] == "infeasible" and r["expected"] == "infeasible"
                                      for r in ran),
            "infeasible_wrong": sum(r["status"] == "infeasible" and r["expected"] == "feasible"
                                    for r in ran),
            "infeasible_unknown": sum(r["status"] == "infeasible" and r["expected"] == "unknown"
                                      for r in ran),
            "infeasible_certified": sum(r["status"] == "infeasible" and r["expected"] == "unknown"
                                        and CERTIFIED in r["reason"] for r in ran),
            "missed_infeasible": sum(r["expected"] == "infeasible" and r["status"] != "infeasible"
                                     for r in ran),
            "unstable": sum(r["status"] == "unstable" for r in ran),
            "invalid": sum(r["status"].startswith("invalid") for r in ran),
            "worse_than_baseline": len(worse),
            "gap_over_1pct": sum(r["rms"] > best[r["problem"]] * (1 + GAP_RTOL)
                                 + RMS_FLOOR * r["L"] for r in okr),
            "max_gap": max(gaps) if gaps else float("nan"),
            "stable_flag_wrong": sum(r["stable_flag_wrong"] is True for r in ran),
            "repeat_differs": sum(math.isfinite(r["repeat_diff"])
                                  and r["repeat_diff"] > 1e-9 * r["L"] for r in ran),
            "median_time": _median(times), "p95_time": _p95(times),
            "max_time": max(times) if times else float("nan"),
            "median_build": _median(builds),
        }
        for label, lo, hi in N_BUCKETS:
            rec[f"median_time[{label}]"] = _median(
                [r["time"] for r in ran if lo <= r["N"] <= hi and math.isfinite(r["time"])])
        out.append(rec)
    return out


def bench_battery(count, methods, progress, seed=0):
    """``rodopt bench``'s battery: rows of ``count`` problems of the battery ``seed`` and
    the per-method summary.

    The default is solved a second time with the problems in reverse order; its
    summary's ``order_differs`` counts answers whose rest curvatures changed (bitwise).
    """
    from .battery import generate

    problems = generate(count, seed)
    rows = run(problems, methods, repeat_limit=0.5)
    reverse = {r["problem"]: r for r in run(problems[::-1], ("auto",), repeat_limit=0.5)}
    summary = summarize(rows)
    for rec in summary:
        rec["battery_seed"] = seed
        if rec["method"] == "auto":
            rec["order_differs"] = sum(
                r["method"] == "auto" and r["k0_digest"] != reverse[r["problem"]]["k0_digest"]
                for r in rows)
    progress(format_summary(summary))
    return rows, summary


def _fmt_time(t):
    if not math.isfinite(t):
        return "-"
    return f"{t * 1e3:.1f}ms" if t < 1 else f"{t:.2f}s"


def format_summary(summary):
    """The summary of :func:`summarize` as a plain-text table (two blocks)."""
    head1 = ("method", "count", "skip", "ok", "fail", "inf ok", "inf bad", "inf ?", "inf cert",
             "miss inf", "unstab", "invalid", "<base", "gap>1%", "max gap", "flag bad", "repeat")
    lines = ["  ".join(f"{h:>8}" if i else f"{h:<14}" for i, h in enumerate(head1))]
    for s in summary:
        vals = (s["count"], s["skipped"], s["ok"], s["failed"], s["infeasible_correct"],
                s["infeasible_wrong"], s["infeasible_unknown"], s["infeasible_certified"],
                s["missed_infeasible"],
                s["unstable"], s["invalid"], s["worse_than_baseline"], s["gap_over_1pct"],
                f"{s['max_gap']:.3g}", s["stable_flag_wrong"], s["repeat_differs"])
        lines.append("  ".join([f"{s['method']:<14}"] + [f"{v:>8}" for v in vals]))
    lines.append("")
    head2 = ("method", "median", "p95", "max", "build med") + tuple(
        f"med {label}" for label, _, _ in N_BUCKETS)
    lines.append("  ".join(f"{h:>11}" if i else f"{h:<14}" for i, h in enumerate(head2)))
    for s in summary:
        vals = [s["median_time"], s["p95_time"], s["max_time"], s["median_build"]] + [
            s[f"median_time[{label}]"] for label, _, _ in N_BUCKETS]
        lines.append("  ".join([f"{s['method']:<14}"] + [f"{_fmt_time(v):>11}" for v in vals]))
    return "\n".join(lines)


def main(argv=None):
    """Command line: generate, run, print the summary table (and optionally write the rows)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=500, help="number of problems (500)")
    parser.add_argument("--seed", type=int, default=0, help="battery seed (0)")
    parser.add_argument("--methods", default=",".join(METHODS),
                        help=f"comma-separated methods ({','.join(METHODS)}; also "
                             f"{', '.join(VARIANTS)}: auto with the wide search)")
    parser.add_argument("--csv", metavar="PATH", help="write one row per problem and method")
    parser.add_argument("--first", type=int, default=0, help="index of the first problem (0)")
    parser.add_argument("--repeat-limit", type=float, default=None, metavar="S",
                        help="do not repeat a solve slower than S seconds (default: always)")
    parser.add_argument("--summarize", nargs="+", metavar="CSV",
                        help="only summarise rows written before (several files are merged)")
    parser.add_argument("--progress", action="store_true", help="one line per row on stderr")
    parser.add_argument("--reverse", action="store_true",
                        help="solve the problems in reverse order (determinism check)")
    parser.add_argument("--ipopt", action="append", default=[], metavar="KEY=VALUE",
                        help="an IPOPT option for every solve (repeatable), e.g. tol=1e-9")
    parser.add_argument("--random-starts", type=int, default=None, metavar="K",
                        help="SolverOptions.random_starts of every solve (default: auto's own)")
    args = parser.parse_args(argv)
    if args.random_starts is not None and args.random_starts < 0:
        parser.error(f"--random-starts: expected an integer >= 0, got {args.random_starts}")
    if args.summarize:
        rows = [row for path in args.summarize for row in load_rows(path)]
        print(format_summary(summarize(rows)))
        return 0
    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    tic = time.perf_counter()
    problems = [problem(i, args.seed) for i in range(args.first, args.first + args.count)]
    t_gen = time.perf_counter() - tic

    def report(row):
        print(f"{row['problem']:<44} {row['method']:<14} {row['status']:<24} "
              f"{_fmt_time(row['time']):>9}", file=sys.stderr, flush=True)

    ipopt = {}
    for item in args.ipopt:
        key, _, value = item.partition("=")
        try:
            ipopt[key] = float(value) if any(c.isdigit() for c in value) else value
        except ValueError:
            ipopt[key] = value
    options = (rodopt.SolverOptions(ipopt=ipopt, random_starts=args.random_starts)
               if ipopt or args.random_starts is not None else None)
    if args.reverse:
        problems = problems[::-1]
    rows = run(problems, methods, repeat_limit=args.repeat_limit,
               progress=report if args.progress else None, options=options)
    total = time.perf_counter() - tic
    if args.csv:
        write_csv(rows, args.csv)
    print(f"{len(problems)} problems (seed {args.seed}, from {args.first}), methods "
          f"{', '.join(methods)}; generated in {t_gen:.1f} s, total {total:.1f} s")
    print(format_summary(summarize(rows)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
