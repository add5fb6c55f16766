"""The stress suite of ``rodopt bench`` (the slow cases; the exact, fast ones are tests).

One row per (case, solver): ``method`` = ``case/solver``, the largest N of the
case, the total time of its solves, ``error_worst`` (its worst error against
the reference named in ``reference``) and ``failed`` (solves that raised a
RodoptError; a NaN or an unraised wrong answer would be counted in
``wrong``). The cases are those of the issue: turning per arc from 0 to
2 pi, lengths over six decades, N = 1e5 closed forms, EI over twelve decades
of ``q L^3``, stiffness within 1e-6 of critical, noisy sketches, nearly
coincident gates.
"""

import time

import numpy as np

from ..statics import stability as stab
from . import oracle
from . import reference as ground_truth
from ..energy import equilibrium_rest_curvatures
from ..errors import RodoptError
from ..fit.arcs import fit_arcs
from ..geometry import ArcSpline
from ..material import Material
from ..options import SolverOptions
from .problems import bisection_critical_stiffness
from ..statics.stability import critical_stiffness, stability_report as stability
from ..statics import forward_statics, inverse_statics

__all__ = ["run_stress"]

MAT = Material(EI=1.0, rhoS=1.0, g=1.0)


class _Case:
    def __init__(self, method, reference):
        self.row = {"method": method, "N": 0, "time_s": 0.0, "build_s": 0.0, "error_worst": 0.0,
                    "failed": 0, "wrong": 0, "solves": 0, "reference": reference}

    def __call__(self, n, call, error):
        """Run ``call()``, record ``error(result)``; a RodoptError counts as a failure."""
        self.row["N"] = max(self.row["N"], int(n))
        self.row["solves"] += 1
        tic = time.perf_counter()
        try:
            out = call()
        except RodoptError:
            self.row["failed"] += 1
            return None
        finally:
            self.row["time_s"] += time.perf_counter() - tic
        err = float(error(out))
        if not np.isfinite(err):
            self.row["wrong"] += 1
        else:
            self.row["error_worst"] = max(self.row["error_worst"], err)
        return out


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)))


def _wave(n):
    lengths = np.full(n, 1.0 / n)
    mid = np.cumsum(lengths) - 0.5 * lengths
    return ArcSpline(lengths, 1.5 * np.sin(3 * mid) + 0.5, theta0=0.3)


def _turning(rows):
    cases = {m: _Case(f"turning/{m}", "mpmath quadrature k0 (relative)")
             for m in ("closed-form", "nlp-angles", "nlp-reduced", "scipy")}
    trip = _Case("turning/forward-roundtrip", "sketch nodes (m, L = 1)")
    lengths = np.array([0.2, 0.15, 0.25, 0.1, 0.3])
    mat = MAT.with_EI(10.0)
    for phi in (0.0, 1e-16, 1e-12, 1e-8, 1e-4, 1e-1, 1.0, 2 * np.pi - 1e-6, 2 * np.pi):
        sp = ArcSpline(lengths, np.full(5, phi) / lengths, theta0=-1.1)
        ref = oracle.rest_curvatures_mp(lengths, sp.curvatures, sp.theta0, mat.EI, mat.q)
        cf = cases["closed-form"](5, lambda: inverse_statics(sp, mat),
                                  lambda r: _rel(r.rest_curvatures, ref))
        for m in ("nlp-angles", "nlp-reduced"):
            cases[m](5, lambda: inverse_statics(sp, mat, method=m),
                     lambda r: _rel(r.rest_curvatures, ref))
        cases["scipy"](5, lambda: inverse_statics(sp, mat, method="scipy"), lambda r: _rel(r.rest_curvatures, ref))
        if cf is not None:
            trip(5, lambda: forward_statics(lengths, cf.rest_curvatures, mat, sp.theta0),
                 lambda e: np.max(np.abs(e.nodes() - sp.nodes())))
    rows += [c.row for c in cases.values()] + [trip.row]


def _decades(rows, big):
    rng = np.random.default_rng(5)
    lengths = np.array([1e-6, 1.0, 3e-5, 0.2, 1e-3, 2e-6, 0.05])
    sp = ArcSpline(lengths, np.array([3e5, 0.7, -2e4, 1e-9, 0.0, -1e6, 2.0]), theta0=0.9)
    mat = MAT.with_EI(5.0)
    ref = oracle.rest_curvatures_mp(lengths, sp.curvatures, sp.theta0, mat.EI, mat.q)
    scale = np.abs(sp.curvatures) + mat.q * sp.length**2 / mat.EI
    for m, call in (("closed-form", lambda: inverse_statics(sp, mat)),
                    ("nlp-angles", lambda: inverse_statics(sp, mat, method="nlp-angles")),
                    ("nlp-reduced", lambda: inverse_statics(sp, mat, method="nlp-reduced")),
                    ("scipy", lambda: inverse_statics(sp, mat, method="scipy", options=SolverOptions(scipy_max_iter=300)))):
        case = _Case(f"decades/{m}", "mpmath k0, entry-wise / (abs(k_j) + q L^2/EI)")
        case(7, call, lambda r: np.max(np.abs(r.rest_curvatures - ref) / scale))
        rows.append(case.row)
    n = big
    l = 10.0 ** rng.uniform(-6, 0, n)
    spline = ArcSpline(l / l.sum(), rng.normal(0, 2, n), theta0=1.2)
    ref_ec = -ground_truth.dense_min_eigenvalue(spline, 1.0)
    for m, fn in (("bisection", bisection_critical_stiffness), ("fast", stab.critical_stiffness)):
        case = _Case(f"decades/critical-{m}", f"dense eigh in curvature coordinates, N = {n}")
        case(n, lambda: fn(spline, 1.0, 1.0), lambda ec: abs(ec - ref_ec) / ref_ec)
        rows.append(case.row)


def _large_n(rows, n):
    rng = np.random.default_rng(1)
    rod = ArcSpline(rng.uniform(0.5, 1.5, n) / (n * 1.0), np.zeros(n))
    rod = ArcSpline(rod.lengths / rod.length, np.zeros(n))
    exact = ground_truth.horizontal_rod_rest_curvatures(rod.lengths, MAT.EI, MAT.q)
    for m, call in (("inverse_statics", lambda: inverse_statics(rod, MAT).rest_curvatures),
                    ("closed-form-fast", lambda: stab.closed_form_with_stability(rod, MAT)[0])):
        case = _Case(f"N1e5/{m}", "exact k0 of a straight rod (relative)")
        case(n, call, lambda k0: _rel(k0, exact))
        rows.append(case.row)
    s = np.linspace(0.0, 1.0, n + 1)
    bent = ArcSpline.from_angles(np.diff(s), np.pi / 2 + 1.2 * s - 0.8 * s**2)
    ref = -ground_truth.lanczos_min_eigenvalue(bent, MAT.q)
    for m, fn in (("critical-bisection", bisection_critical_stiffness),
                  ("critical-fast", stab.critical_stiffness)):
        case = _Case(f"N1e5/{m}", "ARPACK in curvature coordinates (relative)")
        case(n, lambda: fn(bent, 1.0, 1.0), lambda ec: abs(ec - ref) / ref)
        rows.append(case.row)
    wave = _wave(n)
    k0 = equilibrium_rest_curvatures(wave, 0.5, 0.981)
    case = _Case("N1e5/forward-roundtrip", "sketch nodes (m, L = 1)")
    case(n, lambda: forward_statics(wave.lengths, k0, Material(EI=0.5, rhoS=0.1), wave.theta0),
         lambda e: np.max(np.abs(e.nodes() - wave.nodes())))
    rows.append(case.row)


def _stiffness(rows):
    closed = _Case("EI-decades/closed-form", "exact k0 of a straight rod (relative)")
    forward = _Case("EI-decades/forward", "heavy cantilever, N = 400: continuum BVP for EI >= q L^3, "
                    "the N = 3200 solution below (m)")
    bounded = {m: _Case(f"EI-decades/bounded-{m}", "residual / (q L^2 + EI/L)")
               for m in ("nlp-angles", "nlp-reduced")}
    auto = _Case("EI-decades/bounded-auto", "mpmath residual / (q L^2 + EI/L); unstable or "
                 "outside the bounds counted wrong")
    n = 400
    s = np.linspace(0.0, 1.0, n + 1)
    for scale in (1e-6, 1e-3, 1.0, 1e3, 1e6):
        mat = MAT.with_EI(scale)
        rod = ArcSpline(np.full(50, 0.02), np.zeros(50))
        exact = ground_truth.horizontal_rod_rest_curvatures(rod.lengths, mat.EI, mat.q)
        closed(50, lambda: inverse_statics(rod, mat), lambda r: _rel(r.rest_curvatures, exact))
        if scale >= 1.0:
            ref = ground_truth.heavy_cantilever(0.0, lambda t: 0.0 * t, mat.EI, mat.q, tol=1e-10)(s)
        else:     # the BVP needs continuation below ~1e-2 q L^3 and fails below 1e-3
            fine = forward_statics(np.full(8 * n, 1.0 / (8 * n)), np.zeros(8 * n), mat)
            ref = fine.nodes()[::8]
        forward(n, lambda: forward_statics(np.diff(s), np.zeros(n), mat),
                lambda e: np.max(np.linalg.norm(e.nodes() - ref, axis=1)))
        sk = _wave(30)
        k0 = equilibrium_rest_curvatures(sk, mat.EI, mat.q)
        span = k0.max() - k0.min()
        sigma = mat.q + mat.EI
        # (the formulation's equilibrium accuracy across EI decades, whatever its stability:
        # by name with "check" an unstable optimum of a soft rod would raise instead)
        for m, case in bounded.items():
            case(30, lambda: inverse_statics(sk, mat, method=m, stability="any",
                                             rest_curvature_bounds=(k0.min() + 0.1 * span,
                                                                    k0.max() - 0.1 * span)),
                 lambda r: r.stats["nlp_moment_residual"] / sigma)
        bounds = (k0.min() + 0.1 * span, k0.max() - 0.1 * span)
        auto(30, lambda: inverse_statics(sk, mat, rest_curvature_bounds=bounds),
             lambda r: _checked_residual(r, mat, bounds) / sigma)
    rows += [closed.row, forward.row] + [c.row for c in bounded.values()] + [auto.row]


def _checked_residual(result, mat, bounds):
    """The largest moment imbalance of an arc (N m) of a bounded answer, its gradient
    from the mpmath quadrature; inf (a wrong answer) when its rest curvatures leave
    ``bounds`` or the dense curvature-coordinate Hessian says it is not stable."""
    eq, k0 = result.equilibrium, result.rest_curvatures
    if np.any(k0 < bounds[0]) or np.any(k0 > bounds[1]):
        return np.inf
    if not mat.EI + ground_truth.dense_min_eigenvalue(eq, mat.q) > 0.0:
        return np.inf
    gravity = np.array(oracle.gravity_gradient_coiled(eq.lengths, eq.curvatures, eq.theta0,
                                                      mat.q), dtype=float)
    return float(np.max(np.abs(mat.EI * (eq.curvatures - k0) + gravity / eq.lengths)))


def _near_critical(rows):
    sketch = ArcSpline(np.full(2000, 0.0005), np.full(2000, -1.5), theta0=0.2)
    ec = critical_stiffness(sketch, 1.0, 1.0)
    sign = _Case("near-critical/stability", "abs(min_eigenvalue - offset EI_c) / EI_c; sign")
    fast = _Case("near-critical/fast-stability", "abs(min_eigenvalue - offset EI_c) / EI_c; sign")
    fw = _Case("near-critical/forward", "sketch nodes when stable (m)")
    for offset in (-1e-6, -1e-8, 1e-8, 1e-6):
        mat = MAT.with_EI(ec * (1 + offset))

        def check(rep):
            if rep.stable != (offset > 0):
                return np.nan                          # a wrong answer
            return abs(rep.min_eigenvalue - offset * ec) / ec

        sign(2000, lambda: stability(sketch, mat), check)
        fast(2000, lambda: stab.stability_report(sketch, mat), check)
        if offset > 0:
            k0 = equilibrium_rest_curvatures(sketch, mat.EI, mat.q)
            fw(2000, lambda: forward_statics(sketch.lengths, k0, mat, sketch.theta0, initial=sketch),
               lambda e: np.max(np.abs(e.nodes() - sketch.nodes())))
    rows += [sign.row, fast.row, fw.row]


def _noisy(rows):
    t = np.linspace(-0.25 * np.pi, 0.75 * np.pi, 2000)
    clean = np.column_stack((np.cos(t), 0.5 * np.sin(t)))
    rng = np.random.default_rng(4)
    for method in ("auto", "refine"):
        base = ground_truth.ellipse_distance(
            fit_arcs(clean, segments=40, method=method).spline.sample(4000)).max()
        case = _Case(f"noisy/fit-{method}", "(distance to the clean ellipse - that of the clean "
                     "sketch's fit) / noise sigma, N = 40")
        for sigma in (1e-4, 1e-3, 1e-2):
            noisy = clean + rng.normal(0.0, sigma, clean.shape)
            case(40, lambda: fit_arcs(noisy, segments=40, method=method),
                 lambda r: max(0.0, ground_truth.ellipse_distance(r.spline.sample(4000)).max() - base)
                 / sigma if np.all(np.isfinite(r.spline.curvatures)) else np.nan)
        rows.append(case.row)


def _gates(rows):
    case = _Case("coincident-gates/fit", "rms node error (m), gaps 1e-3 .. 1e-12")
    for gap in (1e-3, 1e-6, 1e-9, 1e-12):
        points, tangents = ground_truth.ellipse_gates(40)
        points = np.insert(points, 20, points[20] + gap * tangents[20], axis=0)
        tangents = np.insert(tangents, 20, tangents[20], axis=0)
        for kw in ({"tangents": tangents}, {"segments": 40}):
            case(41, lambda: fit_arcs(points, **kw),
                 lambda r: r.rms_error if np.all(np.isfinite(r.spline.curvatures))
                 and np.all(r.spline.lengths > 0) else np.nan)
    rows.append(case.row)


def run_stress(mode, progress):
    """All stress cases; rows for ``stress.csv``."""
    rows = []
    big = 100000
    for name, fn in (("turning", lambda: _turning(rows)),
                     ("decades", lambda: _decades(rows, 2000 if mode == "full" else 1000)),
                     ("N = 1e5", lambda: _large_n(rows, big)),
                     ("stiffness decades", lambda: _stiffness(rows)),
                     ("near critical", lambda: _near_critical(rows)),
                     ("noisy sketches", lambda: _noisy(rows)),
                     ("coincident gates", lambda: _gates(rows))):
        tic = time.perf_counter()
        before = len(rows)
        fn()
        for r in rows[before:]:
            progress(f"  stress {r['method']}: worst {r['error_worst']:.3g} ({r['reference']}), "
                     f"failed {r['failed']}/{r['solves']}, wrong {r['wrong']}")
        progress(f"  stress {name}: {time.perf_counter() - tic:.1f} s")
    return rows
