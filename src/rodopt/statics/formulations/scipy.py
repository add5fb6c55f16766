r"""The ``scipy`` formulation: constrained inverse statics with scipy.optimize.

What a careful user would write without CasADi/IPOPT: the variables,
objective, constraints and scaling of ``nlp-curvature``
(:class:`rodopt.nlp.CurvatureNLP`), handed to ``scipy.optimize.minimize``
(``SLSQP`` or ``trust-constr``) with *exact* first and second derivatives from
rodopt's own formulas, so that a comparison with the IPOPT formulations is one
of formulations and solvers, not of derivative quality.

Problem (given EI, design.md section 5)::

    minimise    J(K) + w sum_i (K0_{i+1} - K0_i)^2
    subject to  c_i(K, K0) = (dE_p/dk_i) / (l_i sigma) = 0        (equilibrium, N rows)
                lo L <= K <= hi L,  lo0 L <= K0 <= hi0 L             (bounds)

with ``K = k L``, ``K0 = k0 L``, ``J = sum_m |p_m - p^_m|^2 / L^2 +
w_t sum_m (h_m/L)^2 (theta_m - theta^_m)^2`` over the nodes ``m = 1..N``,
``h_m = (l_{m-1} + l_m)/2`` (``l_N = 0``) and ``sigma = q L^2 + EI/L``; the
stability constraint and the softest-stiffness problem are not offered.

Notes
-----
Decision vector (``2N`` entries): ``[K_0 .. K_{N-1}, K0_0 .. K0_{N-1}]``.
Constraints: ``[equilibrium_0 .. equilibrium_{N-1}]``.

Derivatives, all exact:

* ``dc/dk = H_k / (l sigma)`` with ``H_k`` = :func:`rodopt.energy.hessian`
  (dense, O(N^2)); ``dc/dk0 = -EI / sigma``.
* ``sum_i v_i d2c_i/dk2`` from the third derivatives of the per-arc gravity
  energy in node angles, contracted with ``W = cumsum(v)`` into a tridiagonal
  matrix (each arc's energy depends on its two end angles only) and mapped to
  curvatures by :func:`rodopt.energy.hessian_to_curvatures`. With
  ``P_n, Q_n`` of :func:`rodopt.moments.rotated_moments`, the third partials
  of ``g = l (a P0 - l P1)`` in ``(theta, phi)`` are
  ``-l (a Q_n - l Q_{n+1})`` for ``n = 0..3`` derivatives in ``phi``.
* ``J``: node positions are sums of chords ``l e^{i theta} C0(phi)`` whose
  partials in the two end angles are combinations of ``C0 .. C2``; the
  Hessian is Gauss-Newton plus the chords' second derivatives weighted by
  suffix sums of the residuals (exact, not an approximation).

scipy is imported when a solve runs; it is the optional extra ``rodopt[bench]``.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from ... import _validate as V
from ...energy import (equilibrium_rest_curvatures, gradient, hessian, hessian_to_curvatures,
                     lever_arms)
from ...errors import InfeasibleError, InputError, SolverError
from ...geometry import ArcSpline, node_angles
from ...material import Material
from ...moments import rotated_moments
from .base import NLPSolution, ProblemData

__all__ = ["SOLVERS", "ScipyOptions", "ScipyCurvatureNLP", "inverse_statics_scipy",
           "objective_angles", "equilibrium_hessian_contraction", "fit_lengths_scipy"]

#: scipy.optimize.minimize methods supported.
SOLVERS = ("SLSQP", "trust-constr")


def _scipy_optimize():
    try:
        from scipy import optimize
    except ImportError:  # pragma: no cover - depends on the environment
        raise InputError("method='scipy': needs scipy (pip install 'rodopt[bench]'), "
                         "which is not installed") from None
    return optimize


@dataclass(frozen=True)
class ScipyOptions:
    """Settings of the scipy formulation.

    Attributes
    ----------
    solver : {"SLSQP", "trust-constr"}
        ``scipy.optimize.minimize`` method. SLSQP takes exact gradients and
        Jacobians and builds its own quasi-Newton Hessian; trust-constr also
        takes the exact Hessians of the objective and the constraints.
    tol : float
        SLSQP ``ftol`` / trust-constr ``gtol`` (and ``xtol`` / 100).
    max_iter : int
    options : dict
        Extra ``options`` for ``minimize`` (copied).
    """

    solver: str = "SLSQP"
    tol: float = 1e-12
    max_iter: int = 1000
    options: dict = field(default_factory=dict)

    def __post_init__(self):
        V.choice("solver", self.solver, SOLVERS)
        V.real_scalar("tol", self.tol, positive=True)
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, int) or self.max_iter < 1:
            raise InputError(f"max_iter: expected a positive integer, got {self.max_iter!r}")
        if not isinstance(self.options, dict):
            raise InputError(f"options: expected a dict, got {self.options!r}")
        object.__setattr__(self, "options", dict(self.options))


# ---------------------------------------------------------------------------
# objective in node angles

def _chord_parts(lengths, angles):
    """Chords and their first and second partials in the end angles (complex)."""
    m = rotated_moments(angles[:-1], np.diff(angles), 2)
    c = [q + 1j * p for p, q in m]           # e^{i theta} C_n
    l = lengths
    chord = l * c[0]
    d_u = 1j * l * (c[0] - c[1])
    d_v = 1j * l * c[1]
    d_uu = l * (-c[0] + 2.0 * c[1] - c[2])
    d_uv = l * (c[2] - c[1])
    d_vv = -l * c[2]
    return chord, d_u, d_v, d_uu, d_uv, d_vv


def objective_angles(data, angles, order=2):
    """Shape error ``J`` of :mod:`rodopt.nlp` and its derivatives in node angles.

    Parameters
    ----------
    data : ProblemData
    angles : ndarray, shape (N+1,)
        Node angles, ``angles[0] = theta0``.
    order : {0, 1, 2}

    Returns
    -------
    J : float
    grad : ndarray, shape (N,)
        ``dJ/dtheta_m``, m = 1..N (order >= 1).
    hess : ndarray, shape (N, N)
        ``d2J/dtheta^2`` (order 2).
    """
    l, L = data.lengths, data.length
    n = l.size
    chord, d_u, d_v, d_uu, d_uv, d_vv = _chord_parts(l, angles)
    target = (data.target[1:, 0] - data.target[0, 0]) + 1j * (data.target[1:, 1] - data.target[0, 1])
    r = (np.cumsum(chord) - target) / L
    h = 0.5 * (l + np.append(l[1:], 0.0)) / L
    dt = angles[1:] - data.target_angles[1:]
    wt = data.tangent_weight
    value = float(np.sum(r.real**2 + r.imag**2) + wt * np.sum((h * dt) ** 2))
    if order == 0:
        return value
    rs = np.cumsum(r[::-1])[::-1]           # R_i = sum over nodes m >= i+1 of r_m
    conj = np.conj(rs)
    grad = 2.0 * np.real(conj * d_v) / L
    grad[:-1] += 2.0 * np.real(conj[1:] * d_u[1:]) / L
    grad += 2.0 * wt * h * h * dt
    if order == 1:
        return value, grad
    # D[j, a] = dP_{j+1}/dtheta_{a+1}: d_a on the diagonal, e_a below it
    d = d_v / L
    e = d.copy()
    e[:-1] += d_u[1:] / L
    below = np.arange(n - 1, -1, -1)        # number of rows j > a
    # (D^H D)[a, b] for a < b: conj(e_a) (d_b + below_b e_b)
    col = d + below * e
    gn = np.real(np.conj(e)[:, None] * col[None, :])
    gn = np.triu(gn, 1)
    gn = gn + gn.T
    gn[np.diag_indices(n)] = np.abs(d) ** 2 + below * np.abs(e) ** 2
    hess = 2.0 * gn
    # second derivatives of the chords, weighted by the residual suffix sums
    w_uu = 2.0 * np.real(conj * d_uu) / L
    w_uv = 2.0 * np.real(conj * d_uv) / L
    w_vv = 2.0 * np.real(conj * d_vv) / L
    idx = np.arange(n)
    hess[idx, idx] += w_vv + 2.0 * wt * h * h
    hess[idx[:-1], idx[:-1]] += w_uu[1:]
    hess[idx[:-1], idx[1:]] += w_uv[1:]
    hess[idx[1:], idx[:-1]] += w_uv[1:]
    return value, grad, hess


# ---------------------------------------------------------------------------
# third derivatives of the gravity energy

def equilibrium_hessian_contraction(lengths, angles, q, weights):
    """Tridiagonal ``sum_m W_m d^3 E_g / dtheta_m dtheta dtheta`` in node angles.

    Parameters
    ----------
    lengths : ndarray, shape (N,)
    angles : ndarray, shape (N+1,)
    q : float
    weights : ndarray, shape (N,)
        ``W_m`` for the node angles ``theta_1 .. theta_N``.

    Returns
    -------
    diag : ndarray, shape (N,)
    off : ndarray, shape (N-1,)
    """
    a = lever_arms(lengths)
    l = lengths
    m = rotated_moments(angles[:-1], np.diff(angles), 4)
    third = [-l * (a * m[k][1] - l * m[k + 1][1]) for k in range(4)]   # g_ttt, g_ttp, g_tpp, g_ppp
    g_ttt, g_ttp, g_tpp, g_ppp = (q * t for t in third)
    e_vvv = g_ppp
    e_uvv = g_tpp - g_ppp
    e_uuv = g_ttp - 2.0 * g_tpp + g_ppp
    e_uuu = g_ttt - 3.0 * g_ttp + 3.0 * g_tpp - g_ppp
    w_v = weights
    w_u = np.concatenate(([0.0], weights[:-1]))   # theta_0 is clamped
    b_uu = e_uuu * w_u + e_uuv * w_v
    b_uv = e_uuv * w_u + e_uvv * w_v
    b_vv = e_uvv * w_u + e_vvv * w_v
    diag = b_vv.copy()
    diag[:-1] += b_uu[1:]
    return diag, b_uv[1:]


def _suffix2(matrix):
    return np.cumsum(np.cumsum(matrix[::-1, ::-1], axis=0), axis=1)[::-1, ::-1]


# ---------------------------------------------------------------------------
# the formulation

class ScipyCurvatureNLP:
    """``scipy``: :class:`rodopt.nlp.CurvatureNLP`'s problem solved by scipy.optimize.

    Same interface as :class:`rodopt.nlp.Formulation` (``solve(data, start)``
    returns an :class:`rodopt.nlp.NLPSolution`; ``build_time`` is 0: nothing
    is compiled). See the module docstring for the decision vector.

    Parameters
    ----------
    n : int
        Number of arcs N.
    options : ScipyOptions, optional
    """

    name = "scipy"

    def __init__(self, n, options=None):
        self.n = int(n)
        self.options = ScipyOptions() if options is None else options
        if not isinstance(self.options, ScipyOptions):
            raise InputError(f"options: expected a ScipyOptions, got {type(self.options).__name__}")
        self.build_time = 0.0
        self.nx, self.ng = 2 * self.n, self.n

    def dimensions(self):
        """``(nx, ng)``."""
        return self.nx, self.ng

    # -- pieces -------------------------------------------------------------
    def _angles(self, data, z):
        return node_angles(data.lengths, z[:self.n] / data.length, data.theta0)

    def _material(self, data):
        return Material(EI=data.EI, rhoS=data.q, g=1.0)

    def _functions(self, data):
        n, L, l = self.n, data.length, data.lengths
        sigma = data.sigma
        mat = self._material(data)
        w = data.smoothness
        cache = {}

        def spline_of(z):
            key = z.tobytes()
            if cache.get("key") != key:
                cache.clear()
                cache["key"] = key
                cache["angles"] = self._angles(data, z)
                cache["spline"] = ArcSpline(l, z[:n] / L, data.theta0)
            return cache["spline"], cache["angles"]

        def smooth_parts(k0):
            dk = np.diff(k0)
            value = w * float(dk @ dk)
            grad = np.zeros(n)
            grad[:-1] -= 2.0 * w * dk
            grad[1:] += 2.0 * w * dk
            return value, grad

        def fun(z):
            _, angles = spline_of(z)
            value, grad_t = objective_angles(data, angles, order=1)
            sv, sg = smooth_parts(z[n:])
            grad = np.concatenate((l * np.cumsum(grad_t[::-1])[::-1] / L, sg))
            return value + sv, grad

        def hess(z):
            _, angles = spline_of(z)
            _, _, h_t = objective_angles(data, angles, order=2)
            out = np.zeros((2 * n, 2 * n))
            out[:n, :n] = l[:, None] * _suffix2(h_t) * l[None, :] / L**2
            if n > 1 and w > 0:
                i = np.arange(n)
                sm = np.zeros((n, n))
                sm[i, i] = 2.0 * w * np.r_[1.0, np.full(n - 2, 2.0), 1.0]
                sm[i[:-1], i[1:]] = sm[i[1:], i[:-1]] = -2.0 * w
                out[n:, n:] = sm
            return out

        def cons(z):
            spline, _ = spline_of(z)
            return gradient(spline, z[n:] / L, mat) / (l * sigma)

        def cons_jac(z):
            spline, _ = spline_of(z)
            jac = np.zeros((n, 2 * n))
            jac[:, :n] = hessian(spline, mat) / (l[:, None] * sigma * L)
            jac[np.arange(n), n + np.arange(n)] = -data.EI / (sigma * L)
            return jac

        def cons_hess(z, v):
            _, angles = spline_of(z)
            diag, off = equilibrium_hessian_contraction(l, angles, data.q, np.cumsum(v))
            out = np.zeros((2 * n, 2 * n))
            out[:n, :n] = hessian_to_curvatures(l, diag, off) / (sigma * L**2)
            return out

        return fun, hess, cons, cons_jac, cons_hess

    # -- solving ------------------------------------------------------------
    def solve(self, data, start):
        """Solve for ``data`` from ``start`` (``angles``, ``rest_curvatures``).

        Returns
        -------
        NLPSolution

        Raises
        ------
        SolverError
            scipy did not converge, or its answer is not an equilibrium
            (``max |dE_p/dk|/l > 1e-8 (q L^2 + EI/L)``, the IPOPT formulations' test).
        """
        opt = _scipy_optimize()
        n, L = self.n, data.length
        if data.lengths.size != n:
            raise InputError(f"data.lengths: expected {n} arcs, got {data.lengths.size}")
        fun, hess, cons, cons_jac, cons_hess = self._functions(data)
        z0 = np.concatenate((np.diff(start["angles"]) / data.lengths * L,
                             np.asarray(start["rest_curvatures"], float) * L))
        lo = np.concatenate((data.curvature_bounds[0] * L, data.rest_bounds[0] * L))
        hi = np.concatenate((data.curvature_bounds[1] * L, data.rest_bounds[1] * L))
        z0 = np.clip(z0, lo, hi)
        o = self.options
        tic = time.perf_counter()
        if o.solver == "SLSQP":
            bounds = list(zip(np.where(np.isfinite(lo), lo, None), np.where(np.isfinite(hi), hi, None)))
            res = opt.minimize(fun, z0, jac=True, method="SLSQP", bounds=bounds,
                               constraints=[{"type": "eq", "fun": cons, "jac": cons_jac}],
                               options={"ftol": o.tol, "maxiter": o.max_iter, **o.options})
            iterations = int(res.nit)
            ok = bool(res.success)
        else:
            con = opt.NonlinearConstraint(cons, 0.0, 0.0, jac=cons_jac, hess=cons_hess)
            res = opt.minimize(fun, z0, jac=True, hess=hess, method="trust-constr",
                               bounds=opt.Bounds(lo, hi, keep_feasible=False), constraints=[con],
                               options={"gtol": o.tol, "xtol": o.tol * 1e-2,
                                        "maxiter": o.max_iter, **o.options})
            iterations = int(res.nit)
            ok = bool(res.success) or res.status in (1, 2)
        wall = time.perf_counter() - tic
        z = np.asarray(res.x, dtype=float)
        viol = float(np.max(np.abs(cons(z)), initial=0.0))
        stats = {"method": self.name, "solver": f"scipy-{o.solver}", "status": str(res.message),
                 "iterations": iterations, "solve_time": wall, "success": ok,
                 "nx": self.nx, "ng": self.ng, "constraint_violation": viol}
        if not ok:
            raise SolverError(f"scipy: {o.solver} did not converge ({res.message}; "
                              f"{iterations} iterations)", stats)
        angles = self._angles(data, z)
        k0 = z[n:] / L
        from ..forward import moment_residual

        res_m = moment_residual(data.lengths, angles, k0, data.EI, data.q)
        stats["moment_residual"] = res_m
        if not res_m <= 1e-8 * (data.q * L**2 + data.EI / L):
            raise SolverError(f"scipy: {o.solver} reports success but the equilibrium residual "
                              f"max |dE_p/dk|/l is {res_m:.3g} N m (> 1e-8 (q L^2 + EI/L))", stats)
        return NLPSolution(angles=angles, rest_curvatures=k0, EI=float(data.EI),
                           objective=float(res.fun), stats=stats)


def _bounds(name, value, n):
    if value is None:
        return np.full(n, -np.inf), np.full(n, np.inf)
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise InputError(f"{name}: expected a (lower, upper) pair, got {value!r}")
    out = []
    for side, default in zip(value, (-np.inf, np.inf)):
        arr = np.full(n, default) if side is None else np.array(side, dtype=float)
        if arr.ndim == 0:
            arr = np.full(n, float(arr))
        if arr.shape != (n,) or np.isnan(arr).any():
            raise InputError(f"{name}: expected scalars or shape ({n},) arrays without nan, "
                             f"got {side!r}")
        out.append(arr)
    if (out[0] > out[1]).any():
        j = int(np.argmax(out[0] > out[1]))
        raise InfeasibleError(f"{name}: lower bound {out[0][j]} exceeds upper bound "
                              f"{out[1][j]} at index {j}")
    return out[0], out[1]


def inverse_statics_scipy(spline, material, *, rest_curvature_bounds=None, curvature_bounds=None,
                          smoothness=0.0, tangent_weight=1.0, options=None):
    """Bounded inverse statics by the ``scipy`` formulation (stability is reported).

    Same arguments and result as :func:`rodopt.inverse_statics` with
    ``stability="check"``, ``stiffness="given"`` and an NLP method; starts
    where the IPOPT formulations start (the forward-statics equilibrium of
    the clipped closed-form rest curvatures, from the clipped sketch).

    Returns
    -------
    InverseResult

    Raises
    ------
    InputError, InfeasibleError, SolverError
    """
    from ..forward import forward_statics
    from ..inverse import InverseResult
    from ..stability import stability_report
    from ..forward import moment_residual

    tic = time.perf_counter()
    if not isinstance(spline, ArcSpline):
        raise InputError(f"spline: expected an ArcSpline, got {type(spline).__name__}")
    if not isinstance(material, Material) or material.EI is None:
        raise InputError(f"material: expected a rodopt.Material with EI set, got {material!r}")
    n = spline.n_segments
    rest = _bounds("rest_curvature_bounds", rest_curvature_bounds, n)
    curv = _bounds("curvature_bounds", curvature_bounds, n)
    w = V.real_scalar("smoothness", smoothness, nonnegative=True)
    wt = V.real_scalar("tangent_weight", tangent_weight, nonnegative=True)
    EI, q = material.EI, material.q
    k0 = np.clip(equilibrium_rest_curvatures(spline, EI, q), *rest)
    k = np.clip(spline.curvatures, *curv)
    start_shape = ArcSpline(spline.lengths, k, spline.theta0, spline.origin)
    try:
        start_shape = forward_statics(spline.lengths, k0, material, spline.theta0, spline.origin,
                                      initial=start_shape)
    except SolverError:
        pass
    data = ProblemData(lengths=spline.lengths, target=spline.nodes(), target_angles=spline.angles(),
                       theta0=spline.theta0, EI=EI, q=q, rest_bounds=rest, curvature_bounds=curv,
                       smoothness=w, tangent_weight=wt)
    form = ScipyCurvatureNLP(n, options)
    sol = form.solve(data, {"angles": start_shape.angles(), "rest_curvatures": k0, "EI": EI})
    equilibrium = ArcSpline.from_angles(spline.lengths, sol.angles, spline.origin)
    polished = equilibrium_rest_curvatures(equilibrium, EI, q)
    report = stability_report(equilibrium, material)
    dist = np.linalg.norm(equilibrium.nodes() - spline.nodes(), axis=1)
    viol = max(float(np.max(np.concatenate((rest[0] - polished, polished - rest[1], [0.0])))),
               float(np.max(np.concatenate((curv[0] - equilibrium.curvatures,
                                            equilibrium.curvatures - curv[1], [0.0])))))
    moment = moment_residual(spline.lengths, equilibrium.angles(), polished, EI, q)
    stats = dict(sol.stats)
    stats.update(build_time=0.0, bounded=bool(np.isfinite(np.concatenate(rest + curv)).any()),
                 nlp_moment_residual=sol.stats["moment_residual"], moment_residual=moment,
                 polish_change=float(np.max(np.abs(polished - sol.rest_curvatures))),
                 bound_violation=viol, objective=sol.objective,
                 shape_rms=float(np.sqrt(np.mean(dist**2))), min_pivot=report.min_pivot,
                 wall_time=time.perf_counter() - tic)
    return InverseResult(rest_curvatures=polished, equilibrium=equilibrium,
                         residual=float(np.max(np.abs(gradient(equilibrium, polished, material)))),
                         stable=report.stable, min_eigenvalue=report.min_eigenvalue,
                         critical_stiffness=report.critical_stiffness,
                         shape_error=float(dist.max()), material=material, stats=stats)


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
    opt = _scipy_optimize()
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
