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
solver state carried across calls.

When the best shape lies on the stability limit (a fold of the branch
``theta(k0)``: ``H`` turns singular, ``Z`` below grows like ``1/nu``), the longer
trials find no stable equilibrium. From the first iteration where they leave the
branch, the limit is a constraint of the model (the cut of
:mod:`rodopt.statics.limit`, ``nu^2 >= nu_t^2`` linearised), and trial points are
taken along the angles, ``theta + Z dk0`` with their own closed-form ``k0``
(:meth:`_Context.point_along`), which exist up to the fold where settling ``k0``
from a prediction does not. The iterates then approach the limit much closer
(before the cut they stopped up to 1e5 times above it; now 46 of 114 such runs on the
battery end within 5 % of the least margin ``nu_f``, the cut aiming at 1 % above it;
``stats["limit_ratio"]`` says how near) and stop there (status ``"stability limit"``,
``stats["limit_multiplier"] > 0`` when the cut held the last step): near the fold the
model in ``k0`` is ill-conditioned, so a small predicted decrease there is no proof of
a minimum, and moving along the limit is left to the stability-constrained NLP.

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
steps; forward statics' globalised Newton when they do not contract; along the
angles at the limit, above). Cost per
iteration O(N^3) (dense ``Z``): meant for N up to
:data:`MAX_N`.
"""

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..energy import (elastic_stiffness, hessian_derivative_angles, rest_curvatures_of_angles,
                      terms_angles)
from ..errors import SolverError
from ..moments import rotated_moments
from ..tridiagonal import ldl_factor, ldl_solve, to_dense
from .forward import newton_statics, ratio_of_gradient
from .boxqp import box_qp, box_qp_cut
from .limit import LimitMetric, stability_cut
from .objective import objective_and_score, objective_angles, unwound
from .problem import MARGIN_FLOOR

__all__ = ["ProjectedResult", "solve_projected", "MAX_N"]


#: Largest N at which ``auto`` starts this method from its baselines: on the battery, at 101
#: to 150 arcs its answers were only 15 % faster than the NLPs' and its unconverged attempts
#: doubled the time of the other problems (O(N^3) iterations). (The polish of ``auto``'s best
#: candidate runs it up to :data:`rodopt.statics.refine.POLISH_MAX_N`.)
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
#: Iterations in a row whose longer trials left the stable branch, the stability limit
#: a constraint of the model already, before the iteration stops at the limit.
LEFT_PATIENCE = 3
#: Largest change of a node angle (rad) the first trial of a line search predicts.
STEP_CAP = 0.5
#: Equilibrium tolerance of the settled trial points (of each arc's moment scale).
SETTLE_TOL = 1e-12
#: When Newton stops contracting (a rounding floor, or near a fold), its best iterate
#: is accepted below this (10 times inside the verification's RESIDUAL_TOL).
SETTLE_FLOOR = 1e-9
#: The held rest curvatures of a trial along the angles (:meth:`_Context.point_along`)
#: are accepted this close to their bound (relative) when Gauss-Newton stops
#: contracting at the rounding level before 1e-13 (the settle then finishes the trial).
GAUSS_NEWTON_FLOOR = 1e-10
#: Backtracking steps of one line search.
HALVINGS = 12
#: Iterations of forward statics' globalised Newton for a trial the fast settle misses.
FALLBACK_ITERATIONS = 20
#: A run given the ends of earlier runs on the same objective (``joins``) stops as
#: ``"joined"`` at an iterate whose node angles are within this (rad) of one of them, its
#: objective not below that end's: it is on its way there. (Not swept: on the battery no
#: answer moved by more than 0.1 % with it, 2026-12-25.)
JOIN_ATOL = 1e-2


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
        stopped next to a fold: the longer trials left the stable branch, the cut held
        the last step, or trials kept leaving despite it),
        ``"stalled"``, ``"max_iter"`` or ``"joined"`` (an iterate reached one of the
        ``joins`` given, ``stats["joined"]`` its index); ``polished`` (whether a polish
        ran), and when it did ``polish_status``, ``polish_iterations``, ``polish_decrease``,
        ``first_stage_kkt`` (whether the projected gradient agreed at the hand-over) and
        ``first_stage_score`` (the ranking score there); ``limit_iterations`` (those with
        the stability limit a constraint of the model), ``limit_multiplier`` (its
        multiplier at the last one: > 0 when the cut held the last step) and
        ``limit_ratio`` (the last iterate's least pencil eigenvalue over the least margin
        ``nu_f``; None before the limit was a constraint).
    target_angles : ndarray, shape (N+1,)
        The node-angle targets of the objective ``F`` of the last stage (the sketch's,
        or those of :func:`rodopt.statics.objective.unwound`).
    """

    angles: np.ndarray
    rest_curvatures: np.ndarray
    objective: float
    converged: bool
    stats: dict = field(default_factory=dict)
    target_angles: np.ndarray = None

    def end(self):
        """This run's end as one of the ``joins`` of a later run on the same objective:
        ``(angles, objective, target_angles)``."""
        return self.angles, self.objective, self.target_angles


class _Point:
    """One iterate: equilibrium, objective and its first and second derivatives in k0."""

    def __init__(self, ctx, theta, k0, diag, off, moments):
        self.theta, self.k0 = theta, k0
        self.settled = (diag, off, moments)     # (to rebuild it for another objective)
        n = k0.size
        self.H = hess = to_dense(diag, off)
        self._cut = None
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

    def cut(self, ctx):
        """The linearised stability limit here, ``(nu, c, grad c)``
        (:func:`rodopt.statics.limit.stability_cut`)."""
        if self._cut is None:
            if ctx.metric is None:
                ctx.metric = LimitMetric(ctx.k_diag, ctx.k_off)
            self._cut = stability_cut(ctx.metric, self.H, self.Z, ctx.lengths, self.theta,
                                      ctx.q, self.settled[2], ctx.floor)
        return self._cut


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
        self.metric = None           # the pencil's metric, once the limit is a constraint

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

    def point_along(self, theta, k0):
        """The trial point of the node angles ``theta`` (``theta + Z dk0``, near a fold where
        settling ``k0`` from there fails): its own rest curvatures by the closed form, those
        that ``k0`` holds on a bound, or that leave the box, brought onto it by Gauss-Newton
        on the angles (``dk0/dtheta = T H / EI``, ``T`` the upper triangle of ones); then
        settled and checked as :meth:`point`. None when that fails."""
        lengths, EI, q, lo, hi = self.lengths, self.EI, self.q, self.lo, self.hi
        theta = np.array(theta, dtype=float)
        held = (k0 <= lo) | (k0 >= hi)
        scale = 1.0 / float(np.sum(lengths))
        for step in range(9):
            k = rest_curvatures_of_angles(lengths, theta, EI, q)
            out = held | (k < lo) | (k > hi)
            target = np.clip(np.where(held, k0, k), lo, hi)
            r = (target - k)[out]
            miss = float(np.max(np.abs(r) / np.maximum(np.abs(target[out]), scale),
                                initial=0.0))
            if miss <= 1e-13 or step == 8:
                break
            m = rotated_moments(theta[:-1], np.diff(theta), 3)
            _, _, diag, off = terms_angles(lengths, theta, k, EI, q, moments=m)
            jac = np.cumsum(to_dense(diag, off)[::-1], axis=0)[::-1] / EI
            rows = jac[out]
            try:
                theta[1:] += rows.T @ np.linalg.solve(rows @ rows.T, r)
            except np.linalg.LinAlgError:
                return None
        if miss > GAUSS_NEWTON_FLOOR:
            return None
        return self.point(np.where(out, target, k), theta)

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


def _cauchy_agrees(cur, lo, hi, rtol, shift=0.0):
    """Whether the projected-gradient (Cauchy) decrease at ``cur`` is below ``1e3 rtol`` of
    ``F`` too: a box QP that failed (zero step) is not taken for a KKT point. At the
    stability limit ``shift`` is the cut's term ``eta grad c`` (the gradient of the
    Lagrangian is projected)."""
    x, g = cur.k0, cur.grad - shift
    pg = x - np.clip(x - g, lo, hi)
    ref = float(np.max(np.abs(np.diag(cur.hess)), initial=0.0))
    curv = max(float(pg @ cur.hess @ pg), 1e-8 * ref * float(pg @ pg), 1e-300)
    cauchy = float(pg @ pg) ** 2 / (2.0 * curv) / max(cur.value, 1e-300)
    return not cauchy > 1e3 * rtol


def solve_projected(problem, rest_curvatures, angles, *, max_iter=60, polish_weight=None,
                    rtol=DECREASE_RTOL, unwind=False, joins=()):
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
    unwind : bool
        Measure the node-angle term from the turns of the start's nodes
        (:func:`rodopt.statics.objective.unwound`: the polish of a candidate that winds
        otherwise than the sketch).
    joins : sequence of tuple
        Ends of earlier runs on the same objective (:meth:`ProjectedResult.end`; without
        ``polish_weight``): the run stops as ``"joined"`` (not converged) at its first
        iterate, the start included, within :data:`JOIN_ATOL` of one of them in every node
        angle, at the same targets, its ``F`` not below that end's (it is on its way to
        that end, which a caller has already: a caller passes ends that are local minima,
        since a run passing by one that stopped short could still go lower).

    Returns
    -------
    ProjectedResult or None
        None when no stable equilibrium is found at the start.
    """
    ctx = _Context(problem)
    if unwind:
        ctx.data = unwound(ctx.data, angles)
    polish = None if polish_weight is None else dataclasses.replace(
        ctx.data, tangent_weight=float(polish_weight))
    first_stage = None
    lo, hi = ctx.lo, ctx.hi
    k0 = np.clip(np.asarray(rest_curvatures, dtype=float), lo, hi)
    cur = ctx.point(k0, angles)
    if cur is None:
        return None
    status, decrease, converged, it, limit = "max_iter", np.inf, False, 0, max_iter
    joins = () if polish is not None else joins
    joined = _joined(cur, joins, ctx.data.target_angles)
    if joined is not None:
        status, limit = "joined", 0
    cap, fenced = STEP_CAP, 0
    # at_limit: the stability limit is a constraint of the model (once trials left the
    # stable branch; :mod:`rodopt.statics.limit`), eta its multiplier
    at_limit, eta, shift, limit_iterations = False, 0.0, 0.0, 0
    while it < limit:
        it += 1
        x, g = cur.k0, cur.grad
        if at_limit:
            _, c, a = cur.cut(ctx)
            d, model, eta, _ = box_qp_cut(cur.hess, g, lo - x, hi - x, a, -c)
            shift = eta * a
            limit_iterations += 1
        else:
            d, model, _ = box_qp(cur.hess, g, lo - x, hi - x)
        decrease = -model / max(cur.value, 1e-300)
        if polish is not None and not decrease > SWITCH_RTOL:
            # the polish: the same point, the objective at the polish weight, a fresh budget
            # (also where the projected gradient disagrees with the QP: the polish's own
            # convergence test, which includes that check, decides what the run reached)
            first_stage = {"iterations": it, "decrease": decrease,
                           "kkt": _cauchy_agrees(cur, lo, hi, SWITCH_RTOL, shift),
                           "score": objective_and_score(ctx.data, cur.theta, cur.k0)[1]}
            ctx.data, polish, rtol = polish, None, max(rtol, POLISH_RTOL)
            cur = _Point(ctx, cur.theta, cur.k0, *cur.settled)
            cap, fenced, limit = STEP_CAP, 0, it + max_iter
            continue
        if not decrease > rtol:
            status = ("converged" if _cauchy_agrees(cur, lo, hi, rtol, shift) else
                      "stability limit" if at_limit and eta > 0.0 else "stalled")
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
            trial = ctx.point_along(pred, xt) if at_limit else ctx.point(xt, pred)
            if trial is not None and trial.value <= cur.value + 1e-4 * alpha * slope + allowance:
                nxt = trial
                break
            # (a trial the fast settle missed is off this branch, or beyond its fold)
            left = left or trial is None or ctx.fell_back
            alpha *= 0.5
        if nxt is None:
            if left and not at_limit:
                # the trials left the stable branch: this iteration again, the stability
                # limit a constraint of the model from now on
                at_limit, it = True, it - 1
                continue
            # no descent within HALVINGS: the objective's rounding floor, the stability
            # limit (the trials left the stable branch), or stalled
            status = ("converged" if decrease < 1e-8 else
                      "stability limit" if left or at_limit and eta > 0.0 else "stalled")
            converged = status == "converged"
            break
        cur = nxt
        joined = _joined(cur, joins, ctx.data.target_angles)
        if joined is not None:
            status = "joined"
            break
        cap = 4.0 * cap if alpha == first else max(alpha * reach, STEP_CAP / 8.0)
        fenced = fenced + 1 if left else 0
        if left and not at_limit:
            # the longer trials left the stable branch (a fold: the optimum may sit on the
            # stability limit): from now on the limit is a constraint of the model
            at_limit, fenced = True, 0
        elif left and fenced >= LEFT_PATIENCE:
            # LEFT_PATIENCE iterations in a row fenced by the limit despite the cut (its
            # linearisation fails: the crawl along the fold is the NLP's work)
            status = "stability limit"
            break
    if status == "converged" and at_limit and eta > 0.0:
        # on the limit, its cut holding: near the fold the model in k0 is ill-conditioned
        # (Z grows like 1/nu), so a small predicted decrease is no proof of a minimum there
        status, converged = "stability limit", False
    stats = {"iterations": it, "settle_iterations": ctx.settle_iterations,
             "decrease": decrease, "active": int(np.sum((cur.k0 <= lo) | (cur.k0 >= hi))),
             "status": status, "polished": first_stage is not None,
             "limit_iterations": limit_iterations, "limit_multiplier": float(eta),
             "limit_ratio": cur.cut(ctx)[0] / ctx.floor if at_limit else None}
    if joined is not None:
        stats["joined"] = joined
    if first_stage is not None:
        # converged: the polish converged (its projected gradient agreeing) or stopped at
        # the stability limit; one that stalled or ran out of iterations is not
        converged = status in ("converged", "stability limit")
        stats.update(status="converged" if converged else status, polish_status=status,
                     polish_iterations=it - first_stage["iterations"],
                     decrease=first_stage["decrease"], polish_decrease=decrease,
                     first_stage_kkt=first_stage["kkt"], first_stage_score=first_stage["score"])
    return ProjectedResult(angles=cur.theta, rest_curvatures=cur.k0, objective=cur.value,
                           converged=converged, stats=stats,
                           target_angles=ctx.data.target_angles)


def _joined(cur, joins, target):
    """Index of the first of ``joins`` that the iterate ``cur`` has reached (node angles
    within :data:`JOIN_ATOL`, the same targets, ``F`` not below the end's), else None."""
    for index, (angles, value, end_target, *_) in enumerate(joins):
        if (cur.value >= value and np.array_equal(end_target, target)
                and np.max(np.abs(cur.theta - angles)) <= JOIN_ATOL):
            return index
    return None
