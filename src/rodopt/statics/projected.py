r"""Projected Newton on the rest curvatures, along stable equilibria.

With rest-curvature bounds only, bounded inverse statics is a box-constrained
problem in ``k0``: every admissible ``k0`` has stable equilibria
``theta(k0)`` (forward statics), so

.. math:: \min_{lo \le k_0 \le hi} F(k_0) = J(\theta(k_0)) + w R(k_0),

with ``J`` and ``R`` the NLPs' shape error and smoothness term
(:mod:`rodopt.statics.objective`). Every iterate is an exact, stable equilibrium
inside the bounds: the method answers from its first iterate on and only
improves it, with no solver state carried across calls.

Derivatives (node angles ``theta_1..theta_N``, ``H`` the tridiagonal Hessian of
``E_p``). The gradient of ``E_p`` is linear in ``k0`` with the constant
``dg/dk0 = B = EI (U - I)`` (``U`` the ones above the diagonal), so
``Z = dtheta/dk0 = -H^{-1} B``;

* ``grad F = Z^T grad_theta J + w R'``;
* ``hess F = Z^T (J_theta_theta - W) Z + w R''``, where ``W`` is the derivative
  of ``H`` along the adjoint ``lambda = H^{-1} grad_theta J``
  (:func:`rodopt.energy.hessian_derivative_angles`): differentiating
  ``H Z + B = 0`` once more gives ``d2theta = -H^{-1} E_p'''[Z, Z]``.

Iteration: Newton's step is the minimiser of the quadratic model over the box
(primal-dual active sets, :func:`box_qp`; absolute eigenvalues where the model is
not convex), then Armijo backtracking on ``F`` along it. A trial point is
settled by Newton from the first-order prediction ``theta + Z dk0`` (a few O(N)
steps; forward statics' globalised Newton when they do not contract). Cost per
iteration O(N^3) (dense ``Z``): meant for N up to a
few hundred (:data:`MAX_N`).
"""

from dataclasses import dataclass, field

import numpy as np

from ..energy import hessian_derivative_angles, terms_angles
from ..errors import SolverError
from .forward import RESIDUAL_TOL, moment_scales, newton_statics
from .objective import objective_angles

__all__ = ["ProjectedResult", "solve_projected", "MAX_N"]


#: Largest N ``auto`` hands to this method (the dense O(N^3) iteration).
MAX_N = 400
#: Converged when the predicted decrease of a full step is below this fraction of F.
DECREASE_RTOL = 1e-12
#: Largest change of a node angle (rad) the first trial of a line search predicts.
STEP_CAP = 0.5
#: Equilibrium tolerance of the settled trial points (of each arc's moment scale).
SETTLE_TOL = 1e-12


@dataclass(frozen=True)
class ProjectedResult:
    """Outcome of :func:`solve_projected`.

    Attributes
    ----------
    angles : ndarray, shape (N+1,)
        Node angles of the last accepted iterate (a stable equilibrium).
    rest_curvatures : ndarray, shape (N,)
        Its rest curvatures, inside the bounds.
    objective : float
        ``F`` there.
    converged : bool
        The predicted decrease fell below :data:`DECREASE_RTOL` of ``F`` (a KKT
        point of the box problem to that accuracy).
    stats : dict
        ``iterations``, ``settle_iterations`` (Newton steps of the trial points),
        ``decrease`` (last predicted decrease, relative to F), ``active`` (held
        bounds), ``status``.
    """

    angles: np.ndarray
    rest_curvatures: np.ndarray
    objective: float
    converged: bool
    stats: dict = field(default_factory=dict)


class _Point:
    """One iterate: equilibrium, objective and its first and second derivatives in k0."""

    def __init__(self, ctx, theta, k0, diag, off):
        self.theta, self.k0 = theta, k0
        n = k0.size
        hess = np.diag(diag)
        if n > 1:
            idx = np.arange(n - 1)
            hess[idx, idx + 1] = off
            hess[idx + 1, idx] = off
        J, g_theta, J_tt = objective_angles(ctx.data, theta, order=2)
        # Z = EI H^{-1} (I - U) and the adjoint lambda = H^{-1} grad_theta J, one solve
        sol = np.linalg.solve(hess, np.column_stack((ctx.i_minus_u, g_theta)))
        self.Z = ctx.EI * sol[:, :n]
        lam = sol[:, n]
        w_d, w_o = hessian_derivative_angles(ctx.lengths, theta, ctx.q, lam)
        J_tt[np.diag_indices(n)] -= w_d
        if n > 1:
            J_tt[idx, idx + 1] -= w_o
            J_tt[idx + 1, idx] -= w_o
        smooth = ctx.smooth_matrix
        self.value = J + 0.5 * float(k0 @ smooth @ k0)
        self.grad = self.Z.T @ g_theta + smooth @ k0
        self.hess = self.Z.T @ J_tt @ self.Z + smooth


class _Context:
    def __init__(self, problem):
        self.problem = problem
        self.data = problem.data(problem.material.EI)
        self.lengths = problem.spline.lengths
        self.EI, self.q = problem.material.EI, problem.q
        n = self.lengths.size
        self.i_minus_u = np.eye(n) - np.eye(n, k=1)
        # w sum (L dk0)^2 = 1/2 k0^T (2 w L^2 D^T D) k0
        diff = np.diff(np.eye(n), axis=0)
        self.smooth_matrix = 2.0 * self.data.smoothness * self.data.length**2 * (diff.T @ diff)
        self.lo, self.hi = problem.rest
        self.settle_iterations = 0

    def settle(self, k0, theta):
        """Stable equilibrium of ``k0`` from ``theta``: ``(theta, diag, off)`` or None."""
        lengths, EI, q = self.lengths, self.EI, self.q
        theta = np.array(theta, dtype=float)
        best = np.inf
        for _ in range(8):
            _, grad, diag, off = terms_angles(lengths, theta, k0, EI, q)
            moments = np.abs(np.cumsum(grad[::-1])[::-1])
            ratio = float(np.max(moments / moment_scales(lengths, theta, k0, EI, q)))
            self.settle_iterations += 1
            if ratio <= SETTLE_TOL:
                break
            if not ratio < 0.5 * best:
                if ratio <= RESIDUAL_TOL:
                    break            # the rounding floor of this problem's scale
                theta = None         # not contracting: the globalised Newton
                break
            best = ratio
            try:
                step = _solve_tridiagonal(diag, off, -grad)
            except np.linalg.LinAlgError:
                theta = None
                break
            theta = theta.copy()
            theta[1:] += step
        if theta is None:
            try:
                theta, info = newton_statics(lengths, k0, EI, q, self._last_start, max_iter=50)
            except SolverError:
                return None
            self.settle_iterations += info["iterations"]
            _, _, diag, off = terms_angles(lengths, theta, k0, EI, q)
        return theta, diag, off

    def point(self, k0, theta):
        self._last_start = theta
        out = self.settle(k0, theta)
        if out is None:
            return None
        theta, diag, off = out
        try:
            np.linalg.cholesky(_dense(diag, off))
        except np.linalg.LinAlgError:
            return None              # a saddle: not an answer
        return _Point(self, theta, k0, diag, off)


def _dense(diag, off):
    out = np.diag(diag)
    if off.size:
        idx = np.arange(off.size)
        out[idx, idx + 1] = off
        out[idx + 1, idx] = off
    return out


def _solve_tridiagonal(diag, off, rhs):
    return np.linalg.solve(_dense(diag, off), rhs)


def _convexified(H):
    """``H`` itself when positive definite, else ``V |Lambda| V^T`` (eigenvalues
    replaced by their absolute values, floored at 1e-10 of the largest): a
    positive-definite model that keeps the scale of every direction, so that the
    steps along weakly curved ones are not shrunk as by a uniform shift."""
    try:
        np.linalg.cholesky(H)
        return H
    except np.linalg.LinAlgError:
        pass
    lam, V = np.linalg.eigh(0.5 * (H + H.T))
    top = float(np.max(np.abs(lam), initial=0.0)) or 1.0
    lam = np.maximum(np.abs(lam), 1e-10 * top)
    return (V * lam) @ V.T


def box_qp(H, g, lo, hi, *, max_iter=40):
    """Minimiser of ``g.d + d.H.d/2`` over ``lo <= d <= hi`` (``lo <= 0 <= hi``).

    Primal-dual active sets (Hintermueller, Ito and Kunisch, *SIAM J. Optim.* 13,
    2002): from the multiplier estimate ``nu = -(H d + g)`` the entries with
    ``d + nu / h_ii`` beyond a bound are fixed on it, the others solve the
    reduced system; stops when the sets repeat (finitely for the matrices met
    here). ``H`` is first made positive definite by the least shift.

    Returns
    -------
    d : ndarray
    model : float
        ``g.d + d.H.d/2`` (<= 0).
    converged : bool
    """
    H = _convexified(H)
    scale = np.maximum(np.diag(H), 1e-300)
    d = np.clip(-g / scale, lo, hi)
    up = lw = None
    converged = False
    for _ in range(max_iter):
        nu = -(H @ d + g)
        trial = d + nu / scale
        new_up, new_lw = trial > hi, trial < lo
        if up is not None and np.array_equal(new_up, up) and np.array_equal(new_lw, lw):
            converged = True
            break
        up, lw = new_up, new_lw
        free = ~(up | lw)
        d = np.where(up, hi, np.where(lw, lo, 0.0))
        if free.any():
            rhs = -g[free] - H[np.ix_(free, ~free)] @ d[~free]
            d[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
    d = np.clip(d, lo, hi)
    if not converged:
        d = _projected_newton_qp(H, g, lo, hi, d)
    model = float(g @ d + 0.5 * d @ H @ d)
    if not model < 0.0:
        d, model = np.zeros_like(g), 0.0
    return d, model, converged


def _projected_newton_qp(H, g, lo, hi, d, max_iter=60):
    """The fallback of :func:`box_qp` (``H`` positive definite): projected Newton
    on the model from ``d``, the held set the bounds pushed against, backtracking
    along the projection arc; monotone in the model."""
    value = float(g @ d + 0.5 * d @ H @ d)
    if value > 0.0:
        d, value = np.zeros_like(g), 0.0
    for _ in range(max_iter):
        grad = g + H @ d
        held = ((d <= lo) & (grad > 0)) | ((d >= hi) & (grad < 0))
        free = ~held
        step = np.zeros_like(g)
        if free.any():
            step[free] = np.linalg.solve(H[np.ix_(free, free)], -grad[free])
        alpha, moved = 1.0, False
        while alpha > 1e-12:
            trial = np.clip(d + alpha * step, lo, hi)
            t_value = float(g @ trial + 0.5 * trial @ H @ trial)
            if t_value < value - 1e-15 * abs(value):
                d, value, moved = trial, t_value, True
                break
            alpha *= 0.5
        if not moved:
            break
    return d


def solve_projected(problem, rest_curvatures, angles, *, max_iter=60):
    """Minimise ``F`` over the rest-curvature box from a stable equilibrium.

    Each iteration solves the box QP of Newton's model (:func:`box_qp`; the
    model made positive definite by absolute eigenvalues where ``hess F`` is
    not), then backtracks along that step from the first trial that moves no
    node angle by more than :data:`STEP_CAP`, settling every trial point from
    ``theta + Z dk0``; Armijo's test on ``F``.

    Parameters
    ----------
    problem : InverseProblem
        Rest-curvature bounds only (no curvature bounds), ``stiffness="given"``.
    rest_curvatures : ndarray, shape (N,)
        Clipped to the bounds.
    angles : ndarray, shape (N+1,)
        A stable equilibrium of ``rest_curvatures`` (or a start near one).
    max_iter : int
        Trial points at most.

    Returns
    -------
    ProjectedResult or None
        None when no stable equilibrium is found at the start.
    """
    ctx = _Context(problem)
    lo, hi = ctx.lo, ctx.hi
    k0 = np.clip(np.asarray(rest_curvatures, dtype=float), lo, hi)
    cur = ctx.point(k0, angles)
    if cur is None:
        return None
    status, decrease, converged, it = "max_iter", np.inf, False, 0
    for it in range(1, max_iter + 1):
        x, g = cur.k0, cur.grad
        d, model, _ = box_qp(cur.hess, g, lo - x, hi - x)
        decrease = -model / max(cur.value, 1e-300)
        if not decrease > DECREASE_RTOL:
            status, converged = "converged", True
            break
        slope = float(g @ d)
        # the first trial moves no node angle by more than STEP_CAP (the predictor's reach)
        dtheta = cur.Z @ d
        reach = float(np.max(np.abs(dtheta), initial=0.0))
        alpha = min(1.0, STEP_CAP / reach) if reach > 0 else 1.0
        nxt = None
        allowance = 1e-14 * abs(cur.value)
        while alpha > 1e-10:
            xt = np.clip(x + alpha * d, lo, hi)
            pred = cur.theta.copy()
            pred[1:] += alpha * dtheta
            trial = ctx.point(xt, pred)
            if trial is not None and trial.value <= cur.value + 1e-4 * alpha * slope + allowance:
                nxt = trial
                break
            alpha *= 0.5
        if nxt is None:
            # no descent at this resolution: the objective's rounding floor, or stalled
            status = "converged" if decrease < 1e-8 else "stalled"
            converged = status == "converged"
            break
        cur = nxt
    stats = {"iterations": it, "settle_iterations": ctx.settle_iterations,
             "decrease": decrease, "active": int(np.sum((cur.k0 <= lo) | (cur.k0 >= hi))),
             "status": status}
    return ProjectedResult(angles=cur.theta, rest_curvatures=cur.k0, objective=cur.value,
                           converged=converged, stats=stats)
