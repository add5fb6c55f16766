"""Problems, formulations and error measures of ``rodopt bench`` (see :mod:`rodopt.bench.harness`).

Each problem is a class with ``name``, ``errors`` (the ``error_*`` columns),
``methods`` and ``run(method, n, timer)`` returning one CSV row; rows of one
problem may be completed by ``finish(rows)`` when an error needs every method
(the best objective found). Times are wall-clock seconds from the timer of
:mod:`rodopt.bench.harness` (median of repeats, first call separate).
"""

import time

import numpy as np

from ..statics import stability as stab
from . import reference as ground_truth
from ..energy import equilibrium_rest_curvatures, potential_angles, potential_curvatures_expr
from ..errors import RodoptError
from ..geometry import ArcSpline
from ..material import Material
from ..statics.formulations import IPOPT_DEFAULTS, AngleNLP, CurvatureNLP, Flags, ProblemData
from ..moments import rotated_moments
from ..options import SolverOptions
from ..errors import SolverError
from ..statics.objective import objective, objective_angles
from ..energy import elastic_stiffness
from ..statics.stability import gravity_stiffness
from .reference import bisection_min_eigenvalue as min_generalized_eigenvalue
from ..statics import forward_statics, inverse_statics

__all__ = ["PROBLEMS", "wave", "straight", "bounded_case", "bounded_errors", "TIGHT_IPOPT"]

MAT = Material(EI=0.5, rhoS=0.1)        # q = 0.981 N/m, L = 1 m: EI = 0.51 q L^3

#: IPOPT options that make it stop at the objective's rounding level: IPOPT's
#: default ``compl_inf_tol`` (1e-4, unscaled) lets it stop with the bound
#: multipliers' complementarity ~1e-10, 7e-8 (relative) above the optimum; exact
#: bounds (``bound_relax_factor`` 0) keep the answer feasible. One extra iteration.
TIGHT_IPOPT = SolverOptions(ipopt={"compl_inf_tol": 1e-16, "bound_relax_factor": 0.0})


def wave(n, theta0=0.3):
    """Unit-length sketch, curvature ``1.5 sin(3 s) + 0.5`` (the statics benchmark's)."""
    lengths = np.full(n, 1.0 / n)
    mid = np.cumsum(lengths) - 0.5 * lengths
    return ArcSpline(lengths, 1.5 * np.sin(3 * mid) + 0.5, theta0=theta0)


def straight(n, seed=0):
    """Straight horizontal unit-length rod with lengths varying by a factor 3."""
    lengths = np.random.default_rng(seed).uniform(0.5, 1.5, n)
    return ArcSpline(lengths / lengths.sum(), np.zeros(n), theta0=0.0)


def bounded_case(n):
    """The bounded problem: wave sketch, rest curvatures clipped 0.3 inside their range."""
    spline = wave(n)
    k0 = equilibrium_rest_curvatures(spline, MAT.EI, MAT.q)
    return spline, (float(k0.min() + 0.3), float(k0.max() - 0.3))


def _row(method, n, timing, **errors):
    row = {"method": method, "N": int(n), "time_s": timing[0], "build_s": timing[1]}
    row.update(errors)
    return row


# ---------------------------------------------------------------------------
# fit

class Fit:
    """Floating-tangents fit of exact ellipse gates; error: distance to the ellipse."""

    name = "fit"
    errors = ("error_curve", "error_rms")
    methods = ("closed-form", "nlp", "paper", "scipy")

    def run(self, method, n, timer):
        from ..fit.arcs import fit_arcs

        points, tangents = ground_truth.ellipse_gates(n)
        if method == "scipy":
            angles = np.unwrap(np.arctan2(tangents[:, 1], tangents[:, 0]))
            lower = np.full(n, 1e-6 / n)

            def call():
                origin, lengths, _ = fit_lengths_scipy(points, angles, lower)
                return ArcSpline(lengths, np.diff(angles) / lengths, angles[0], origin)

            timing, spline = timer(call)
            timing = (timing[0], 0.0)
        else:
            timing, res = timer(lambda: fit_arcs(points, tangents, method=method),
                                clock=lambda r: r.stats["timings"]["solve"])
            spline = res.spline
            total = res.stats["wall_time"]
            timing = (timing[0], timer.first.stats.get("build_time", 0.0))
        dist = ground_truth.ellipse_distance(spline.sample(8 * n + 1))
        rms = float(np.sqrt(np.mean(np.sum((spline.nodes() - points) ** 2, axis=1))))
        row = _row(method, n, timing, error_curve=float(dist.max()), error_rms=rms)
        if method != "scipy":
            row["fit_arcs_total_s"] = total     # includes fit_arcs' own max_error measurement
        return row


# ---------------------------------------------------------------------------
# unbounded inverse statics

class Inverse:
    """Unbounded inverse statics: exact k0 of a straight rod, round trip of a wave."""

    name = "inverse"
    errors = ("error_k0", "error_roundtrip", "error_residual")
    methods = ("closed-form", "closed-form-fast", "nlp-angles", "nlp-curvature", "scipy")

    @staticmethod
    def _solve(method, spline):
        if method == "closed-form":
            res = inverse_statics(spline, MAT)
            return res.rest_curvatures, res.equilibrium, res.stats.get("build_time", 0.0)
        if method == "closed-form-fast":
            k0, _ = stab.closed_form_with_stability(spline, MAT)
            return k0, spline, 0.0
        if method == "scipy":
            res = inverse_statics(spline, MAT, method="scipy")
            return res.rest_curvatures, res.equilibrium, 0.0
        res = inverse_statics(spline, MAT, method=method)
        return res.rest_curvatures, res.equilibrium, res.stats.get("build_time", 0.0)

    def run(self, method, n, timer):
        sketch = wave(n)
        timing, (k0, eq, build) = timer(lambda: self._solve(method, sketch))
        rod = straight(n)
        k0_rod, _, _ = self._solve(method, rod)
        exact = ground_truth.horizontal_rod_rest_curvatures(rod.lengths, MAT.EI, MAT.q)
        back = forward_statics(sketch.lengths, k0, MAT, sketch.theta0)
        from ..statics.forward import moment_residual

        res = moment_residual(eq.lengths, eq.angles(), k0, MAT.EI, MAT.q)
        return _row(method, n, (timing[0], timer.first[2]),
                    error_k0=float(np.max(np.abs(k0_rod - exact)) / np.max(np.abs(exact))),
                    error_roundtrip=float(np.max(np.linalg.norm(back.nodes() - sketch.nodes(), axis=1))),
                    error_residual=res / (MAT.q * sketch.length**2))


# ---------------------------------------------------------------------------
# bounded inverse statics

class Bounded:
    """Rest-curvature bounds: objective against the best found, bound and equilibrium violations.

    ``auto`` is the default (:func:`rodopt.inverse_statics` without ``method``: here the
    projected-Newton candidate up to N = 100, ``nlp-angles`` above). ``nlp-reduced``
    (dense SQP, by name only) costs O(N^3) per QP, so the time cap stops it early.

    ``nlp-angles-tight`` is ``nlp-angles`` with :data:`TIGHT_IPOPT` (same start,
    polish and stability report as :func:`rodopt.inverse_statics`), for the
    comparison at an equal objective.
    """

    name = "bounded"
    errors = ("error_objective", "error_score", "error_bounds", "error_equilibrium")
    methods = ("auto", "nlp-reduced", "nlp-angles", "nlp-angles-tight", "nlp-curvature", "scipy",
               "scipy-trust-constr")

    def __init__(self):
        self._forms = {}

    def _tight(self, spline, lo, hi):
        from ..statics.stability import stability_report as stability

        n = spline.n_segments
        if n not in self._forms:
            self._forms[n] = AngleNLP(n, Flags(), TIGHT_IPOPT)
        form = self._forms[n]
        data = _problem_data(spline, lo, hi)
        k0 = np.clip(equilibrium_rest_curvatures(spline, MAT.EI, MAT.q), lo, hi)
        start = forward_statics(spline.lengths, k0, MAT, spline.theta0, initial=spline)
        sol = form.solve(data, {"angles": start.angles(), "rest_curvatures": k0, "EI": MAT.EI})
        eq = ArcSpline.from_angles(spline.lengths, sol.angles, spline.origin)
        stability(eq, MAT)
        polished = equilibrium_rest_curvatures(eq, MAT.EI, MAT.q)
        stats = dict(sol.stats, build_time=form.build_time,
                     nlp_moment_residual=sol.stats["moment_residual"])
        return eq, polished, stats

    def run(self, method, n, timer):
        spline, (lo, hi) = bounded_case(n)
        kw = dict(rest_curvature_bounds=(lo, hi))
        if method == "nlp-angles-tight":
            timing, (eq, k0, stats) = timer(lambda: self._tight(spline, lo, hi))
        else:
            if method.startswith("scipy"):
                solver = "trust-constr" if method.endswith("trust-constr") else "SLSQP"
                opts = SolverOptions(scipy_solver=solver)
                timing, res = timer(lambda: inverse_statics(spline, MAT, method="scipy", options=opts,
                                                            **kw))
            else:
                timing, res = timer(lambda: inverse_statics(spline, MAT, method=method, **kw))
            eq, k0, stats = res.equilibrium, res.rest_curvatures, res.stats
        first = timer.first
        build = first[2]["build_time"] if isinstance(first, tuple) else first.stats.get("build_time", 0.0)
        row = _row(method, n, (timing[0], build))
        # (auto's answer is an exact equilibrium: its residual is the verified one)
        residual = stats.get("nlp_moment_residual", stats.get("moment_residual"))
        row.update(bounded_errors(spline, eq, k0, residual, lo, hi),
                   iterations=stats.get("iterations"))
        return row

    def finish(self, rows, reference=None):
        """``error_objective = (f - f_best) / f_best`` per N, f_best over all rows and
        ``reference``; ``error_score`` likewise for the ranking score over all rows."""
        best, best_score = dict(reference or {}), {}
        for row in rows:
            best[row["N"]] = min(best.get(row["N"], np.inf), row["objective"])
            best_score[row["N"]] = min(best_score.get(row["N"], np.inf), row["score"])
        for row in rows:
            row["error_objective"] = (row.pop("objective") - best[row["N"]]) / best[row["N"]]
            row["error_score"] = (row.pop("score") - best_score[row["N"]]) / best_score[row["N"]]
        return rows


def _problem_data(spline, lo, hi):
    n = spline.n_segments
    return ProblemData(lengths=spline.lengths, target=spline.nodes(), target_angles=spline.angles(),
                       theta0=spline.theta0, EI=MAT.EI, q=MAT.q,
                       rest_bounds=(np.full(n, lo), np.full(n, hi)),
                       curvature_bounds=(np.full(n, -np.inf), np.full(n, np.inf)))


def bounded_errors(spline, equilibrium, k0, nlp_residual, lo, hi):
    """Objective ``J`` of the equilibrium, its ranking score (``J`` without the node-angle
    term: what ``auto`` minimises last), bound violation of ``k0`` (x L), residual / (q L^2)."""
    data = _problem_data(spline, lo, hi)
    f = objective_angles(data, equilibrium.angles(), order=0)
    L = spline.length
    viol = float(max(0.0, np.max(lo - k0), np.max(k0 - hi))) * L
    return {"objective": f, "score": objective(data, equilibrium.angles(), k0, tangent=False),
            "error_bounds": viol, "error_equilibrium": nlp_residual / (MAT.q * L**2)}


def tight_reference(n):
    """Best objective of the bounded problem by ``nlp-curvature``/``nlp-angles`` at :data:`TIGHT_IPOPT`."""
    spline, (lo, hi) = bounded_case(n)
    cls = CurvatureNLP if n <= 100 else AngleNLP
    form = cls(n, Flags(), TIGHT_IPOPT)
    data = _problem_data(spline, lo, hi)
    k0 = np.clip(equilibrium_rest_curvatures(spline, MAT.EI, MAT.q), lo, hi)
    start = forward_statics(spline.lengths, k0, MAT, spline.theta0, initial=spline)
    sol = form.solve(data, {"angles": start.angles(), "rest_curvatures": k0, "EI": MAT.EI})
    return objective_angles(data, sol.angles, order=0)


# ---------------------------------------------------------------------------
# forward statics

class _EnergyNLP:
    """IPOPT minimisation of E_p in node angles (banded) or curvatures (dense)."""

    def __init__(self, n, coordinates):
        import casadi as ca

        tic = time.perf_counter()
        x = ca.MX.sym("x", n)
        p = ca.MX.sym("p", 2 * n + 4)
        l, k0 = p[:n], p[n:2 * n]
        theta0, EI, q, scale = p[2 * n], p[2 * n + 1], p[2 * n + 2], p[2 * n + 3]
        if coordinates == "angles":
            f = potential_angles(l, ca.vertcat(theta0, x), k0, EI, q)
        else:
            f = potential_curvatures_expr(x, k0, l, theta0, EI, q)
        opts = {k: v for k, v in IPOPT_DEFAULTS.items()}
        opts["ipopt.tol"] = 1e-12
        self.solver = ca.nlpsol(f"forward_{coordinates}_{n}", "ipopt",
                                {"x": x, "p": p, "f": f / scale}, opts)
        self.coordinates = coordinates
        self.build_time = time.perf_counter() - tic

    def solve(self, lengths, k0, theta0):
        scale = MAT.q * lengths.sum() ** 3 + MAT.EI / lengths.sum()
        p = np.concatenate((lengths, k0, [theta0, MAT.EI, MAT.q, scale]))
        x0 = theta0 + np.cumsum(k0 * lengths) if self.coordinates == "angles" else k0
        out = self.solver(x0=x0, p=p)
        if not self.solver.stats()["success"]:
            raise RodoptError(f"forward NLP: {self.solver.stats()['return_status']}")
        x = np.asarray(out["x"]).ravel()
        if self.coordinates == "angles":
            return ArcSpline.from_angles(lengths, np.concatenate(([theta0], x)))
        return ArcSpline(lengths, x, theta0)


class Forward:
    """Heavy cantilever (theta0 = 0.5, k0 = 1 + s/2): against the continuum BVP and the discrete answer."""

    name = "forward"
    errors = ("error_continuum", "error_discrete")
    methods = ("newton", "nlp-angles", "nlp-curvature", "scipy")
    theta0 = 0.5

    def __init__(self):
        self._bvp = None
        self._forms = {}

    def _continuum(self):
        if self._bvp is None:
            self._bvp = ground_truth.heavy_cantilever(self.theta0, lambda s: 1.0 + 0.5 * s,
                                                      MAT.EI, MAT.q)
        return self._bvp

    def _scipy(self, lengths, k0):
        from scipy.optimize import minimize

        from ..energy import gradient, hessian, potential

        def spline(k):
            return ArcSpline(lengths, k, self.theta0)

        # gtol near the energy's rounding floor: below ~sqrt(eps E H) the trust region
        # cannot see an improvement and stops with "a bad approximation" (accepted
        # below 1e-7 of the moment scale; error_discrete shows what it reached)
        scale = (MAT.q + MAT.EI) * lengths.min()
        res = minimize(lambda k: potential(spline(k), k0, MAT), k0, method="trust-exact",
                       jac=lambda k: gradient(spline(k), k0, MAT),
                       hess=lambda k: hessian(spline(k), MAT), options={"gtol": 1e-10 * scale})
        if not (res.success or np.max(np.abs(res.jac)) <= 1e-7 * scale):
            raise RodoptError(f"scipy trust-exact: {res.message}")
        return spline(res.x)

    def run(self, method, n, timer):
        s = np.linspace(0.0, 1.0, n + 1)
        lengths = np.diff(s)
        k0 = 1.0 + 0.25 * (s[:-1] + s[1:])        # the segment mean of 1 + s/2
        build = 0.0
        if method == "newton":
            call = lambda: forward_statics(lengths, k0, MAT, self.theta0, tol=1e-13)  # noqa: E731
        elif method == "scipy":
            call = lambda: self._scipy(lengths, k0)  # noqa: E731
        else:
            key = (method, n)
            if key not in self._forms:
                self._forms[key] = _EnergyNLP(n, method.split("-")[1])
            form = self._forms[key]
            build = form.build_time
            call = lambda: form.solve(lengths, k0, self.theta0)  # noqa: E731
        timing, eq = timer(call)
        exact = forward_statics(lengths, k0, MAT, self.theta0, tol=1e-14) if method != "newton" else eq
        cont = self._continuum()(s)
        return _row(method, n, (timing[0], build),
                    error_continuum=float(np.max(np.linalg.norm(eq.nodes() - cont, axis=1))),
                    error_discrete=float(np.max(np.linalg.norm(eq.nodes() - exact.nodes(), axis=1))))


# ---------------------------------------------------------------------------
# critical stiffness

def bisection_critical_stiffness(spline, rhoS, g=9.81):
    """The reference: ``max(0, -mu_min)`` by bisection on the inertia of ``G - mu K``
    (:func:`rodopt.bench.reference.bisection_min_eigenvalue`), what
    :func:`rodopt.critical_stiffness` used before the certified inverse iteration."""
    q = rhoS * g
    if q == 0.0:
        return 0.0
    mu = min_generalized_eigenvalue(*gravity_stiffness(spline, q), *elastic_stiffness(spline.lengths))
    return float(max(0.0, -mu))


def _bent(s):
    return np.pi / 2 + 1.2 * s - 0.8 * s**2


class Critical:
    """Critical stiffness of a bent stem: against the continuum and a well-conditioned discrete value.

    ``fast`` is what :func:`rodopt.critical_stiffness` runs (dense LAPACK up to
    ``eigen.DENSE_MAX_N`` arcs, certified inverse iteration above);
    ``bisection`` the inertia bisection kept as the reference."""

    name = "critical"
    errors = ("error_continuum", "error_discrete")
    methods = ("bisection", "fast", "dense", "scipy")

    def __init__(self):
        self._cont = None
        self._ref = {}

    def _continuum(self):
        if self._cont is None:
            self._cont = ground_truth.continuum_critical_stiffness(_bent, MAT.q)
        return self._cont

    @staticmethod
    def spline(n):
        s = np.linspace(0.0, 1.0, n + 1)
        return ArcSpline.from_angles(np.diff(s), _bent(s))

    def _reference(self, n, spline):
        if n not in self._ref:
            if n <= 3000:
                self._ref[n] = ("dense", -ground_truth.dense_min_eigenvalue(spline, MAT.q))
            else:
                self._ref[n] = ("scipy", -ground_truth.lanczos_min_eigenvalue(spline, MAT.q))
        return self._ref[n]

    def run(self, method, n, timer):
        spline = self.spline(n)
        calls = {
            "bisection": lambda: bisection_critical_stiffness(spline, MAT.rhoS, MAT.g),
            "fast": lambda: stab.critical_stiffness(spline, MAT.rhoS, MAT.g),
            "dense": lambda: max(0.0, -ground_truth.dense_min_eigenvalue(spline, MAT.q)),
            "scipy": lambda: max(0.0, -ground_truth.lanczos_min_eigenvalue(spline, MAT.q)),
        }
        timing, ec = timer(calls[method])
        timing = (timing[0], 0.0)
        which, ref = self._reference(n, spline)
        if which == method:   # no independent reference: compare with the fast method
            ref = stab.critical_stiffness(spline, MAT.rhoS, MAT.g)
        cont = self._continuum()
        return _row(method, n, timing, error_continuum=abs(ec - cont) / cont,
                    error_discrete=abs(ec - ref) / ref)


PROBLEMS = {cls.name: cls for cls in (Fit, Inverse, Bounded, Forward, Critical)}


# ---------------------------------------------------------------------------
# the scipy fit baseline

def fit_lengths_scipy(gates, angles, lower):
    """Floating-tangents fit with fixed gate tangents by ``scipy.optimize.lsq_linear``.

    The baseline of :func:`rodopt.fit_arcs` (``closed-form`` / ``nlp``): the
    node positions ``x_i = x_0 + sum_{j<i} l_j c_j`` are linear in
    ``z = (x_0, l)``, so the fit is the bounded linear least-squares problem
    ``min |A z - p|^2``, ``l >= lower``, with the dense ``2(N+1) x (N+2)``
    matrix ``A``, solved by BVLS.

    Parameters
    ----------
    gates : ndarray, shape (N+1, 2)
    angles : ndarray, shape (N+1,)
        Gate tangent angles (unwrapped).
    lower : ndarray, shape (N,)
        Lower bounds of the lengths (positive).

    Returns
    -------
    origin : ndarray, shape (2,)
    lengths : ndarray, shape (N,)
    stats : dict
    """
    from scipy import optimize as opt

    n = gates.shape[0] - 1
    (p0, q0), = rotated_moments(angles[:-1], np.diff(angles), 0)
    a = np.zeros((2 * (n + 1), n + 2))
    a[0::2, 0] = 1.0
    a[1::2, 1] = 1.0
    below = np.tril(np.ones((n + 1, n)), -1)
    a[0::2, 2:] = below * q0[None, :]
    a[1::2, 2:] = below * p0[None, :]
    lo = np.concatenate(([-np.inf, -np.inf], lower))
    tic = time.perf_counter()
    res = opt.lsq_linear(a, gates.ravel(), bounds=(lo, np.full(n + 2, np.inf)), method="bvls",
                         tol=1e-14, lsq_solver="exact")
    stats = {"solver": "scipy-lsq_linear-bvls", "status": str(res.message),
             "success": bool(res.success), "iterations": int(res.nit),
             "solve_time": time.perf_counter() - tic}
    if not res.success:
        raise SolverError(f"scipy fit: lsq_linear did not converge ({res.message})", stats)
    return res.x[:2], np.maximum(res.x[2:], lower), stats
