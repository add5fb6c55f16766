r"""The ``scipy`` formulation: constrained inverse statics with scipy.optimize.

What a careful user would write without CasADi/IPOPT: the variables,
objective, constraints and scaling of ``nlp-curvature``
(:class:`rodopt.statics.formulations.curvature.CurvatureNLP`), handed to ``scipy.optimize.minimize``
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

import numpy as np

from ...energy import (gradient, hessian, hessian_to_curvatures,
                     lever_arms)
from ...errors import InputError, SolverError
from ...geometry import ArcSpline, node_angles
from ...material import Material
from ...moments import rotated_moments
from ...options import DEFAULT as DEFAULT_OPTIONS
from ...options import SolverOptions
from ..forward import check_equilibrium, moment_residual
from ..objective import objective_angles
from .base import Flags, Method, NLPSolution

__all__ = ["ScipyCurvatureNLP", "objective_angles", "equilibrium_hessian_contraction"]

def _scipy_optimize():
    try:
        from scipy import optimize
    except ImportError:  # pragma: no cover - depends on the environment
        raise InputError("method='scipy': needs scipy (pip install 'rodopt[bench]'), "
                         "which is not installed") from None
    return optimize


class _Settings:
    """The scipy fields of a :class:`SolverOptions`, by short names."""

    def __init__(self, options):
        self.solver, self.tol, self.max_iter = (options.scipy_solver, options.scipy_tol,
                                                options.scipy_max_iter)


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
    """``scipy``: :class:`CurvatureNLP`'s problem solved by scipy.optimize.

    Same constructor and interface as
    :class:`rodopt.statics.formulations.base.Formulation` (``solve(data,
    start)`` returns an ``NLPSolution``; ``build_time`` is 0: nothing is
    compiled). See the module docstring for the decision vector.

    Parameters
    ----------
    n : int
        Number of arcs N.
    flags : Flags
        Only curvature bounds are offered (no stability rows, no softest EI).
    options : SolverOptions, optional
        ``scipy_solver``, ``scipy_tol`` and ``scipy_max_iter`` are used.
    """

    name = Method.SCIPY.value

    def __init__(self, n, flags=None, options=None):
        self.n = int(n)
        self.flags = Flags() if flags is None else flags
        if self.flags.stability or self.flags.softest:
            raise InputError("method='scipy': supports rest_curvature_bounds, curvature_bounds and "
                             "smoothness with stability='check' and stiffness='given'; use "
                             "method='nlp-angles'")
        self.options = DEFAULT_OPTIONS if options is None else options
        if not isinstance(self.options, SolverOptions):
            raise InputError(f"options: expected a rodopt.SolverOptions, got {type(self.options).__name__}")
        self.solver_label = f"scipy-{self.options.scipy_solver}"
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
    def solve(self, data, start, *, strict=True):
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
        o = _Settings(self.options)
        tic = time.perf_counter()
        if o.solver == "SLSQP":
            bounds = list(zip(np.where(np.isfinite(lo), lo, None), np.where(np.isfinite(hi), hi, None)))
            res = opt.minimize(fun, z0, jac=True, method="SLSQP", bounds=bounds,
                               constraints=[{"type": "eq", "fun": cons, "jac": cons_jac}],
                               options={"ftol": o.tol, "maxiter": o.max_iter})
            iterations = int(res.nit)
            ok = bool(res.success)
        else:
            con = opt.NonlinearConstraint(cons, 0.0, 0.0, jac=cons_jac, hess=cons_hess)
            res = opt.minimize(fun, z0, jac=True, hess=hess, method="trust-constr",
                               bounds=opt.Bounds(lo, hi, keep_feasible=False), constraints=[con],
                               options={"gtol": o.tol, "xtol": o.tol * 1e-2,
                                        "maxiter": o.max_iter})
            iterations = int(res.nit)
            ok = bool(res.success) or res.status in (1, 2)
        wall = time.perf_counter() - tic
        z = np.asarray(res.x, dtype=float)
        viol = float(np.max(np.abs(cons(z)), initial=0.0))
        stats = {"method": self.name, "solver": f"scipy-{o.solver}", "status": str(res.message),
                 "iterations": iterations, "solve_time": wall, "success": ok,
                 "nx": self.nx, "ng": self.ng, "constraint_violation": viol}
        if not ok and strict:
            raise SolverError(f"scipy: {o.solver} did not converge ({res.message}; "
                              f"{iterations} iterations)", stats)
        angles = self._angles(data, z)
        k0 = z[n:] / L
        if ok:
            stats["moment_residual"] = check_equilibrium(f"scipy: {o.solver}", str(res.message),
                                                         data.lengths, angles, k0, data.EI, data.q,
                                                         stats)
        else:
            stats["moment_residual"] = moment_residual(data.lengths, angles, k0, data.EI, data.q)
        return NLPSolution(angles=angles, rest_curvatures=k0, EI=float(data.EI),
                           objective=float(res.fun), stats=stats)
