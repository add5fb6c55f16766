r"""Projected Newton on the rest curvatures, along stable equilibria.

With rest-curvature bounds only, bounded inverse statics is a box-constrained
problem in ``k0``: every admissible ``k0`` has stable equilibria
``theta(k0)`` (forward statics), so

.. math:: \min_{lo \le k_0 \le hi} F(k_0) = J(\theta(k_0)) + w R(k_0),

with ``J`` and ``R`` the NLPs' shape error and smoothness term
(:mod:`rodopt.statics.objective`). Every iterate is an exact, stable equilibrium
inside the bounds, stable with the NLPs' least margin (``H - f EI K`` positive
definite, ``f = m / (1 + m)``, ``m = MARGIN_FLOOR`` or with ``stability="enforce"``
the margin asked for, ``K`` the elastic stiffness):
the method answers from its first iterate on and only improves it, with no
solver state carried across calls. When the best shape lies on the stability
limit the iterates approach it and stop (status ``"stability limit"``): moving
along that limit is the stability-constrained NLP's work.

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
iteration O(N^3) (dense ``Z``): meant for N up to
:data:`MAX_N`.
"""

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..energy import elastic_stiffness, hessian_derivative_angles, terms_angles
from ..errors import SolverError
from ..moments import rotated_moments
from ..tridiagonal import ldl_factor, ldl_solve, to_dense
from .forward import newton_statics, ratio_of_gradient
from .objective import objective_and_score, objective_angles
from .problem import MARGIN_FLOOR

__all__ = ["ProjectedResult", "solve_projected", "MAX_N"]


#: Largest N ``auto`` hands to this method: on the battery, at 101 to 150 arcs its answers
#: were only 15 % faster than the NLPs' and its unconverged attempts doubled the time of
#: the other problems (O(N^3) iterations).
MAX_N = 100
#: Converged when the predicted decrease of a full step is below this fraction of F.
DECREASE_RTOL = 1e-12
#: With a polish to follow (``polish_weight``), the first stage hands over below this:
#: its last digits are the polish's work anyway.
SWITCH_RTOL = 1e-6
#: The polish (or any run at the polish weight) converges below this: ``F`` is then
#: within about 1e-9 of its local minimum (node distances to 5e-10 relative), and
#: Newton's last iteration to 1e-12 (one of five, typically) buys nothing visible.
POLISH_RTOL = 1e-9
#: Converged at the stability limit when the full step leaves the stable branch and
#: its predicted decrease is below this fraction of F (what the answer gives away).
LIMIT_RTOL = 1e-6
#: Least eigenvalue of the Newton model, relative to the largest.
EIG_FLOOR = 1e-8
#: Iterations in a row whose longer trials left the stable branch before the
#: iteration stops at the stability limit.
LEFT_PATIENCE = 3
#: Largest change of a node angle (rad) the first trial of a line search predicts.
STEP_CAP = 0.5
#: Equilibrium tolerance of the settled trial points (of each arc's moment scale).
SETTLE_TOL = 1e-12
#: When Newton stops contracting (a rounding floor, or near a fold), its best iterate
#: is accepted below this (10 times inside the verification's RESIDUAL_TOL).
SETTLE_FLOOR = 1e-9
#: Backtracking steps of one line search.
HALVINGS = 12
#: Iterations of forward statics' globalised Newton for a trial the fast settle misses.
FALLBACK_ITERATIONS = 20
#: Primal-dual active-set iterations on Newton's model itself before :func:`box_qp`
#: turns to the convexified model. On the battery's rest-bounded problems up to N = 100
#: (3,328 calls on indefinite models) the sets settled with a positive-definite free
#: block in 398 calls, 370 of them within 10 iterations; 423 ran to the 40-iteration
#: limit without settling (O(N^3) each: 2.7 ms at N = 100).
RAW_QP_ITERATIONS = 15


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
        ``F`` there (at the polish weight when the polish ran).
    converged : bool
        The predicted decrease fell below ``rtol`` of ``F`` (a KKT point of the box
        problem to that accuracy, inside the stability limit); with a polish, the polish
        did so (or stopped at the stability limit).
    stats : dict
        ``iterations``, ``settle_iterations`` (Newton steps of the trial points),
        ``decrease`` (last predicted decrease, relative to F), ``active`` (held
        bounds), ``status``: ``"converged"``, ``"stability limit"`` (the iterates
        stopped next to a fold: the longer trials left the stable branch),
        ``"stalled"`` or ``"max_iter"``; ``polished`` (whether a polish ran), and when
        it did ``polish_status``, ``polish_iterations``, ``polish_decrease``,
        ``first_stage_kkt`` (whether the projected gradient agreed at the hand-over) and
        ``first_stage_score`` (the ranking score there).
    """

    angles: np.ndarray
    rest_curvatures: np.ndarray
    objective: float
    converged: bool
    stats: dict = field(default_factory=dict)


class _Point:
    """One iterate: equilibrium, objective and its first and second derivatives in k0."""

    def __init__(self, ctx, theta, k0, diag, off, moments):
        self.theta, self.k0 = theta, k0
        self.settled = (diag, off, moments)     # (to rebuild it for another objective)
        n = k0.size
        hess = to_dense(diag, off)
        idx = np.arange(n - 1)
        J, g_theta, J_tt = objective_angles(ctx.data, theta, order=2, moments=moments)
        # Z = EI H^{-1} (I - U) and the adjoint lambda = H^{-1} grad_theta J, one solve
        sol = np.linalg.solve(hess, np.column_stack((ctx.i_minus_u, g_theta)))
        self.Z = ctx.EI * sol[:, :n]
        lam = sol[:, n]
        w_d, w_o = hessian_derivative_angles(ctx.lengths, theta, ctx.q, lam, moments)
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
        self.k_diag, self.k_off = elastic_stiffness(self.lengths)
        # with stability="enforce" the margin itself: every iterate then meets it
        f = max(MARGIN_FLOOR, problem.margin) if problem.stability == "enforce" else MARGIN_FLOOR
        self.floor = f / (1.0 + f) * self.EI
        self.fell_back = False       # the last point needed forward statics' Newton

    def settle(self, k0, theta):
        """Stable equilibrium of ``k0`` from ``theta``: ``(theta, diag, off, moments)``
        (the Hessian and the arcs' moments there) or None."""
        lengths, EI, q = self.lengths, self.EI, self.q
        start = theta
        theta = np.array(theta, dtype=float)
        best, kept = np.inf, None
        for _ in range(8):
            m = rotated_moments(theta[:-1], np.diff(theta), 4)
            _, grad, diag, off = terms_angles(lengths, theta, k0, EI, q, moments=m)
            ratio = ratio_of_gradient(grad, lengths, theta, k0, EI, q)
            self.settle_iterations += 1
            if ratio <= SETTLE_TOL:
                return theta, diag, off, m
            if not ratio < 0.5 * best:
                break                # not contracting (a rounding floor, or near a fold)
            best, kept = ratio, (theta, diag, off, m)
            try:
                step = _solve_tridiagonal(diag, off, -grad)
            except np.linalg.LinAlgError:
                break
            theta = theta.copy()
            theta[1:] += step
        if best <= SETTLE_FLOOR:
            return kept              # the best iterate is accepted
        # far from the prediction: forward statics' globalised Newton
        self.fell_back = True
        try:
            theta, info = newton_statics(lengths, k0, EI, q, start,
                                         max_iter=FALLBACK_ITERATIONS)
        except SolverError:
            return None
        self.settle_iterations += info["iterations"]
        m = rotated_moments(theta[:-1], np.diff(theta), 4)
        _, _, diag, off = terms_angles(lengths, theta, k0, EI, q, moments=m)
        return theta, diag, off, m

    def point(self, k0, theta):
        self.fell_back = False
        out = self.settle(k0, theta)
        if out is None:
            return None
        theta, diag, off, m = out
        # stable with the least margin of the NLPs: H - f EI K positive definite
        pivots, _ = ldl_factor(diag - self.floor * self.k_diag, off - self.floor * self.k_off)
        if not min(pivots) > 0.0:
            return None              # unstable, or within the floor of the stability limit
        return _Point(self, theta, k0, diag, off, m)


def _solve_tridiagonal(diag, off, rhs):
    """Newton's step: O(N) by the pivots when ``H`` is positive definite (a stable
    branch), else LAPACK's pivoted LU on the dense matrix (near a fold)."""
    d, m = ldl_factor(diag, off)
    if min(d) > 0.0:
        return ldl_solve(d, m, rhs)
    return np.linalg.solve(to_dense(diag, off), rhs)


def _convexified(H):
    """``H`` itself when its eigenvalues are at least :data:`EIG_FLOOR` of the
    largest, else ``V max(|Lambda|, floor) V^T``: a positive-definite model that
    keeps the scale of every direction (steps along weakly curved ones are not
    shrunk as by a uniform shift), its condition number at most ``1/EIG_FLOOR``
    (the rest-curvature modes the shape hardly sees stay put)."""
    top = float(np.max(np.abs(np.diag(H)), initial=0.0)) or 1.0
    try:
        np.linalg.cholesky(H - EIG_FLOOR * top * np.eye(H.shape[0]))
        return H
    except np.linalg.LinAlgError:
        pass
    lam, V = np.linalg.eigh(0.5 * (H + H.T))
    top = float(np.max(np.abs(lam), initial=0.0)) or 1.0
    lam = np.maximum(np.abs(lam), EIG_FLOOR * top)
    return (V * lam) @ V.T


def box_qp(H, g, lo, hi, *, max_iter=40):
    """Minimiser of ``g.d + d.H.d/2`` over ``lo <= d <= hi`` (``lo <= 0 <= hi``).

    Primal-dual active sets (Hintermueller, Ito and Kunisch, *SIAM J. Optim.* 13,
    2002): from the multiplier estimate ``nu = -(H d + g)`` the entries with
    ``d + nu / h_ii`` beyond a bound are fixed on it, the others solve the
    reduced system; stops when the sets repeat. First on ``H`` itself (accepted
    when the free block is positive definite; at most :data:`RAW_QP_ITERATIONS`
    iterations whatever ``max_iter``); else on the positive-definite
    :func:`_convexified` ``H``, and when the sets do not settle within
    ``max_iter`` (they can cycle), a primal active-set method finishes
    (:func:`_primal_active_set`, which cannot cycle), from the last face or the
    vertex the gradient points to, whichever is lower, and should it not end,
    gradient projection with subspace Newton steps (:func:`_gradient_projection_qp`).

    Returns
    -------
    d : ndarray
    model : float
        ``g.d + d.H.d/2`` (<= 0).
    converged : bool
        Whether the active sets settled (else the fallback's answer).
    """
    # Newton's model itself first: when the active sets settle with a positive-definite
    # free block, that is a local minimiser of the model and the outer iteration keeps
    # its quadratic convergence (an indefinite H often curves only along held entries)
    d, free, converged = _active_sets(H, g, lo, hi, min(max_iter, RAW_QP_ITERATIONS))
    if converged:
        try:
            np.linalg.cholesky(H[np.ix_(free, free)])
        except np.linalg.LinAlgError:
            converged = False
    if not converged:
        H = _convexified(H)
        d, free, converged = _active_sets(H, g, lo, hi, max_iter)
        if not converged:
            # from the better of the last face and the vertex the gradient points to
            # (optima with most entries held are reached from there in a few releases)
            vertex = np.where(g > 0, lo, hi)
            held = np.isfinite(vertex)
            vertex = np.where(held, vertex, 0.0)
            if _model(H, g, vertex) < _model(H, g, d):
                d, free = vertex, ~held
            d, converged = _primal_active_set(H, g, lo, hi, d, free, 4 * g.size + 10)
        if not converged:
            d = _gradient_projection_qp(H, g, lo, hi, d)
    model = float(g @ d + 0.5 * d @ H @ d)
    if not model < 0.0:
        d, model = np.zeros_like(g), 0.0
    return d, model, converged


def _model(H, g, d):
    return float(g @ d + 0.5 * d @ (H @ d))


def _active_sets(H, g, lo, hi, max_iter):
    """Primal-dual active-set iterations: ``(d, free, settled)``."""
    scale = np.maximum(np.abs(np.diag(H)), 1e-300)
    d = np.clip(-g / scale, lo, hi)
    up = lw = None
    free = np.ones(g.size, dtype=bool)
    seen = set()
    for _ in range(max_iter):
        nu = -(H @ d + g)
        trial = d + nu / scale
        new_up, new_lw = trial > hi, trial < lo
        if up is not None and np.array_equal(new_up, up) and np.array_equal(new_lw, lw):
            return d, free, True
        # the next sets depend on these alone: sets seen before (not the last) are a cycle
        key = new_up.tobytes() + new_lw.tobytes()
        if key in seen:
            return np.clip(d, lo, hi), free, False
        seen.add(key)
        up, lw = new_up, new_lw
        free = ~(up | lw)
        d = np.where(up, hi, np.where(lw, lo, 0.0))
        if free.any():
            rhs = -g[free] - H[np.ix_(free, ~free)] @ d[~free]
            try:
                d[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
            except np.linalg.LinAlgError:
                return np.clip(d, lo, hi), free, False
    return np.clip(d, lo, hi), free, False


def _primal_active_set(H, g, lo, hi, d, free, max_iter):
    """Primal active-set method for ``H`` positive definite (Nocedal and Wright,
    *Numerical Optimization*, algorithm 16.3, on bounds), from the primal-dual
    iterate ``d`` whose entries off ``free`` are on a bound: the minimiser on the
    current face, or the step to the first bound it crosses (which joins the
    face); at a face's minimiser the held entry whose multiplier has the wrong sign
    most is released. The model decreases at every step that moves, so no face
    repeats: it ends (zero-length steps at degenerate vertices aside, which
    ``max_iter`` bounds), where primal-dual active sets can cycle (indefinite or
    far from an M-matrix). Returns ``(d, settled)``."""
    at_hi = ~free & (d >= hi)
    at_lo = ~free & ~at_hi & (d <= lo)
    d = np.where(at_hi, hi, np.where(at_lo, lo, np.clip(d, lo, hi)))
    scale = float(np.max(np.abs(g), initial=0.0)) + float(np.max(np.abs(np.diag(H)), initial=0.0))
    at_minimum = False
    for _ in range(max_iter):
        grad = g + H @ d
        if at_minimum:
            # at a lower bound the minimum needs grad >= 0, at an upper one grad <= 0
            wrong = np.where(at_lo, -grad, np.where(at_hi, grad, 0.0))
            j = int(np.argmax(wrong))
            if not wrong[j] > 1e-13 * scale * (1.0 + float(np.max(np.abs(d), initial=0.0))):
                return d, True
            at_lo[j] = at_hi[j] = False
            at_minimum = False
            continue
        free = ~(at_hi | at_lo)
        step = np.zeros_like(g)
        if free.any():
            try:
                step[free] = np.linalg.solve(H[np.ix_(free, free)], -grad[free])
            except np.linalg.LinAlgError:
                return d, False
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(step > 0, (hi - d) / step, np.where(step < 0, (lo - d) / step, np.inf))
        room = np.where(free, np.maximum(room, 0.0), np.inf)
        j = int(np.argmin(room))
        if room[j] >= 1.0:
            d = d + step
            at_minimum = True
            continue
        d = d + room[j] * step
        if step[j] > 0:
            at_hi[j], d[j] = True, hi[j]
        else:
            at_lo[j], d[j] = True, lo[j]
    return d, False


def _gradient_projection_qp(H, g, lo, hi, d, max_iter=50):
    """The fallback of :func:`box_qp` (``H`` positive definite), after More and
    Toraldo (*SIAM J. Optim.* 1, 1991): a projected-gradient (Cauchy) step that
    always lowers the model, then Newton on the entries off their bounds with a
    projected search; monotone, stops when the projected gradient vanishes
    (``1e-10`` of ``|g|``)."""
    value = _model(H, g, d)
    if value > 0.0:
        d, value = np.zeros_like(g), 0.0
    tol = 1e-10 * float(np.max(np.abs(g), initial=0.0))
    for _ in range(max_iter):
        grad = g + H @ d
        if not float(np.max(np.abs(d - np.clip(d - grad, lo, hi)), initial=0.0)) > tol:
            break
        curv = float(grad @ (H @ grad))
        t = float(grad @ grad) / curv if curv > 0 else 1.0
        for _ in range(60):
            trial = np.clip(d - t * grad, lo, hi)
            t_value = _model(H, g, trial)
            if t_value <= value + 1e-4 * float(grad @ (trial - d)):
                break
            t *= 0.5
        else:
            break
        d, value = trial, t_value
        free = (d > lo) & (d < hi)
        if free.any():
            grad = g + H @ d
            step = np.linalg.solve(H[np.ix_(free, free)], -grad[free])
            alpha = 1.0
            while alpha > 1e-12:
                trial = d.copy()
                trial[free] = np.clip(d[free] + alpha * step, lo[free], hi[free])
                t_value = _model(H, g, trial)
                if t_value <= value:
                    d, value = trial, t_value
                    break
                alpha *= 0.5
    return d


def _cauchy_agrees(cur, lo, hi, rtol):
    """Whether the projected-gradient (Cauchy) decrease at ``cur`` is below ``1e3 rtol`` of
    ``F`` too: a box QP that failed (zero step) is not taken for a KKT point."""
    x, g = cur.k0, cur.grad
    pg = x - np.clip(x - g, lo, hi)
    ref = float(np.max(np.abs(np.diag(cur.hess)), initial=0.0))
    curv = max(float(pg @ cur.hess @ pg), 1e-8 * ref * float(pg @ pg), 1e-300)
    cauchy = float(pg @ pg) ** 2 / (2.0 * curv) / max(cur.value, 1e-300)
    return not cauchy > 1e3 * rtol


def solve_projected(problem, rest_curvatures, angles, *, max_iter=60, polish_weight=None,
                    rtol=DECREASE_RTOL):
    """Minimise ``F`` over the rest-curvature box from a stable equilibrium.

    Each iteration solves the box QP of Newton's model (:func:`box_qp`; the
    model made positive definite by absolute eigenvalues where ``hess F`` is
    not), then backtracks along that step from the first trial that moves no
    node angle by more than an adaptive cap (:data:`STEP_CAP` at first), settling every trial point from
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
        Newton iterations at most (each with up to :data:`HALVINGS` trial points).
    polish_weight : float, optional
        When the iteration has nearly converged (predicted decrease below
        :data:`SWITCH_RTOL` of ``F``), go on with the
        node-angle weight ``w_t`` of ``F`` replaced by this, from the same point, with
        ``max_iter`` more iterations (a continuation: the objective at ``w_t`` pulls the
        shape towards the sketch's angles, the polish then minimises node distances,
        converging at :data:`POLISH_RTOL`). ``stats["polish_status"]`` is the polish's
        ending; the run counts as converged when it converged or stopped at the
        stability limit.
    rtol : float
        Converged when the predicted decrease is below this fraction of ``F``.

    Returns
    -------
    ProjectedResult or None
        None when no stable equilibrium is found at the start.
    """
    ctx = _Context(problem)
    polish = None if polish_weight is None else dataclasses.replace(
        ctx.data, tangent_weight=float(polish_weight))
    first_stage = None
    lo, hi = ctx.lo, ctx.hi
    k0 = np.clip(np.asarray(rest_curvatures, dtype=float), lo, hi)
    cur = ctx.point(k0, angles)
    if cur is None:
        return None
    status, decrease, converged, it, limit = "max_iter", np.inf, False, 0, max_iter
    cap, fenced = STEP_CAP, 0
    while it < limit:
        it += 1
        x, g = cur.k0, cur.grad
        d, model, _ = box_qp(cur.hess, g, lo - x, hi - x)
        decrease = -model / max(cur.value, 1e-300)
        if polish is not None and not decrease > SWITCH_RTOL:
            # the polish: the same point, the objective at the polish weight, a fresh budget
            # (also where the projected gradient disagrees with the QP: the polish's own
            # convergence test, which includes that check, decides what the run reached)
            first_stage = {"iterations": it, "decrease": decrease,
                           "kkt": _cauchy_agrees(cur, lo, hi, SWITCH_RTOL),
                           "score": objective_and_score(ctx.data, cur.theta, cur.k0)[1]}
            ctx.data, polish, rtol = polish, None, max(rtol, POLISH_RTOL)
            cur = _Point(ctx, cur.theta, cur.k0, *cur.settled)
            cap, fenced, limit = STEP_CAP, 0, it + max_iter
            continue
        if not decrease > rtol:
            status = "converged" if _cauchy_agrees(cur, lo, hi, rtol) else "stalled"
            converged = status == "converged"
            break
        slope = float(g @ d)
        # the first trial moves no node angle by more than `cap` (the predictor's reach):
        # STEP_CAP at first, four times more after a first trial accepted, the reach
        # taken after a backtracking
        dtheta = cur.Z @ d
        reach = float(np.max(np.abs(dtheta), initial=0.0))
        alpha = first = min(1.0, cap / reach) if reach > 0 else 1.0
        nxt, left = None, False
        allowance = 1e-14 * abs(cur.value)
        for _ in range(HALVINGS):
            xt = np.clip(x + alpha * d, lo, hi)
            pred = cur.theta.copy()
            pred[1:] += alpha * dtheta
            trial = ctx.point(xt, pred)
            if trial is not None and trial.value <= cur.value + 1e-4 * alpha * slope + allowance:
                nxt = trial
                break
            # (a trial the fast settle missed is off this branch, or beyond its fold)
            left = left or trial is None or ctx.fell_back
            alpha *= 0.5
        if nxt is None:
            # no descent within HALVINGS: the objective's rounding floor, the stability
            # limit (the trials left the stable branch), or stalled
            status = ("converged" if decrease < 1e-8 else
                      "stability limit" if left else "stalled")
            converged = status == "converged"
            break
        gained = (cur.value - nxt.value) / max(cur.value, 1e-300)
        cur = nxt
        cap = 4.0 * cap if alpha == first else max(alpha * reach, STEP_CAP / 8.0)
        fenced = fenced + 1 if left else 0
        if left and (decrease <= LIMIT_RTOL or gained <= LIMIT_RTOL or fenced >= LEFT_PATIENCE):
            # the longer trials left the stable branch (a fold: the optimum sits on the
            # stability limit, approached by halving steps, each gaining about what
            # remains); what remains is below LIMIT_RTOL of F, or LEFT_PATIENCE iterations
            # in a row were fenced by it (the crawl along the fold is the NLP's work)
            status = "stability limit"
            break
    stats = {"iterations": it, "settle_iterations": ctx.settle_iterations,
             "decrease": decrease, "active": int(np.sum((cur.k0 <= lo) | (cur.k0 >= hi))),
             "status": status, "polished": first_stage is not None}
    if first_stage is not None:
        # converged: the polish converged (its projected gradient agreeing) or stopped at
        # the stability limit; one that stalled or ran out of iterations is not
        converged = status in ("converged", "stability limit")
        stats.update(status="converged" if converged else status, polish_status=status,
                     polish_iterations=it - first_stage["iterations"],
                     decrease=first_stage["decrease"], polish_decrease=decrease,
                     first_stage_kkt=first_stage["kkt"], first_stage_score=first_stage["score"])
    return ProjectedResult(angles=cur.theta, rest_curvatures=cur.k0, objective=cur.value,
                           converged=converged, stats=stats)
