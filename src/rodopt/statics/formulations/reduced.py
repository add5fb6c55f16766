"""``nlp-reduced``: node angles only, rest curvatures eliminated in closed form; dense SQP."""

import numpy as np

from ...energy import lever_arms, rest_curvatures_of_angles
from ...moments import rotated_moments
from ..._quiet import LineFilter
from .base import Formulation, _column, _sx
from ...errors import InfeasibleError, InputError, SolverError
from .base import SQP_DEFAULTS, Method, _stack_blocks

__all__ = ["ReducedNLP"]


#: qpOASES' error trace of a failed QP (the SQP reports the failure itself).
_QPOASES_ERRORS = ("ERROR:  ",)

#: qpOASES prints its licence banner (through ``sys.stdout``) when it is built.
_QPOASES_BANNER = ("qpOASES", "Copyright (C) 2007-2015", "Christian Kirches",
                   "GNU Lesser General Public License", "useful, but WITHOUT ANY WARRANTY",
                   "MERCHANTABILITY", "See the GNU Lesser")


def _arc_terms(u, v, l, L):
    """Per-arc quantities of ``nlp-reduced`` from one evaluation of the moments.

    For the arc from node angle ``u`` to ``v`` (``phi = v - u``), with
    ``s = l/L``, the lever ``a`` and ``M_n = l (a Q_n - l Q_{n+1})``,
    ``N_n = l (a P_n - l P_{n+1})``: chords ``s (Q0, P0)``, gravity terms
    ``g_t = M_0`` and ``g_p = M_1`` (:func:`rodopt.energy.segment_gravity`), and
    their first derivatives in ``(u, v)`` by the identities of
    :func:`rodopt.moments.rotated_moments` (``d/dt P_n = Q_n``, ``d/dt Q_n = -P_n``,
    ``d/dp P_n = Q_{n+1}``, ``d/dp Q_n = -P_{n+1}``; ``d/du = d/dt - d/dp``,
    ``d/dv = d/dp``).

    Returns
    -------
    dict of SX column vectors, shape (N,): ``s, lever, P, Q, M, chord_x, chord_y,
    g_t, g_p`` and ``d_chord_x, d_chord_y, d_g_t, d_g_p`` as ``(d/du, d/dv)`` pairs.
    """
    m = rotated_moments(u, v - u, 4)
    P = [pn for pn, _ in m]
    Q = [qn for _, qn in m]
    s, lever = l / L, lever_arms(l)
    M = [l * (lever * Q[k] - l * Q[k + 1]) for k in range(4)]
    N = [l * (lever * P[k] - l * P[k + 1]) for k in range(3)]

    def uv(dt, dp):
        return dt - dp, dp

    return {"s": s, "lever": lever, "P": P, "Q": Q, "M": M,
            "chord_x": s * Q[0], "chord_y": s * P[0], "g_t": M[0], "g_p": M[1],
            "d_chord_x": uv(-s * P[0], -s * P[1]), "d_chord_y": uv(s * Q[0], s * Q[1]),
            "d_g_t": uv(-N[0], -N[1]), "d_g_p": uv(-N[1], -N[2])}


def _next(x):
    """``x[k+1]`` at k (0 past the end): the arc that starts at node k+1."""
    return _sx().vertcat(_column(x[1:]), 0)


def _suffix(x, inclusive):
    ca = _sx()
    total = ca.cumsum(x[::-1])[::-1]
    return total if inclusive else total - x


def _arc_hessians(t, weights):
    """Tridiagonal node-angle Hessian of ``sum_i A_i s_i Q0_i + B_i s_i P0_i + C_i g_p[i] + D_i g_t[i]``.

    ``t`` from :func:`_arc_terms`, ``(A, B, C, D) = weights`` (frozen, shape (N,)
    each). In an arc's start angle ``t`` and turning ``p``:
    ``(s Q0)_{tt, tp, pp} = -s (Q0, Q1, Q2)``, ``(s P0)_{..} = -s (P0, P1, P2)``,
    ``(g_t)_{..} = -(M0, M1, M2)``, ``(g_p)_{..} = -(M1, M2, M3)``.

    Returns
    -------
    diag : shape (N,), off : shape (N-1,)  (over theta_1 .. theta_N)
    """
    s, P, Q, M = t["s"], t["P"], t["Q"], t["M"]
    A, B, C, D = weights
    f_tt, f_tp, f_pp = (-(A * s * Q[k] + B * s * P[k] + C * M[k + 1] + D * M[k]) for k in range(3))
    h_uu = f_tt - 2.0 * f_tp + f_pp
    h_uv = f_tp - f_pp
    return f_pp + _next(h_uu), _column(h_uv[1:])


def _tridiagonal(diag, off):
    ca = _sx()
    n = diag.numel()
    out = ca.diag(diag)
    for k in range(n - 1):
        out[k, k + 1] = off[k]
        out[k + 1, k] = off[k]
    return out


class ReducedNLP(Formulation):
    r"""``nlp-reduced``: node angles only, rest curvatures eliminated; dense SQP.

    Notes
    -----
    The equilibrium is linear in ``k0``, so ``k0`` is a function of the shape:
    ``k0(theta)`` is the closed form of :func:`rodopt.energy.rest_curvatures_of_angles`,
    and the problem becomes ``min J(theta) + w R(k0(theta))`` subject to
    ``lo <= k0(theta) <= hi`` (and the curvature bounds, linear in ``theta``):
    ``N`` unknowns, no equality rows. The price is density: node positions are
    cumulative sums and ``k0`` holds suffix sums, so the Jacobian and the Hessian
    are dense. Their structure keeps the cost down: the first derivatives and
    the exact Hessian of the Lagrangian are assembled from per-arc derivatives
    of the moments (:meth:`_jacobians`, :meth:`_hessian`: a semiseparable
    Gauss-Newton block plus a tridiagonal second-order part), N^2 products
    instead of AD's N sweeps of the whole graph (hess 19k instead of 148k
    instructions at N = 30; build 0.04 s instead of 0.25 s). Each QP is a dense
    active-set solve, O(N^3): it pays for small ``N`` (faster than ``nlp-angles``
    up to N ~ 200 once built; benchmarks/README.md has the crossover).

    Solved by CasADi's ``sqpmethod`` with qpOASES for the QPs, started from the
    sketch (clipped to the curvature bounds; an infeasible start, which suits the
    SQP better than the forward-statics equilibrium the IPOPT formulations start
    from: 6 against 15 failures on 81 bounded problems). It takes 3 iterations on
    the benchmark problem at every N measured (3 to 1000) and 3 to 25 on real
    sketches; the problem is multimodal, so on some sketches it finds a lower or a
    higher local optimum than ``nlp-angles`` (of 201 problems: 6 lower by > 1%,
    4 higher by > 1%, 3 of those by 3.6x to 12x), which is why ``method="auto"``
    does not use it. Every
    equilibrium it returns is exact by construction (residual at rounding level),
    and a rest curvature may violate its bound by rounding (~1e-14 L^-1;
    :func:`rodopt.inverse_statics` snaps those). After a failed solve the next
    one rebuilds the solver: qpOASES hot-starts every QP from the previous one,
    across solves, and a failure leaves that state broken.

    Decision vector ``theta_1 .. theta_N`` (``N`` entries). Constraints, block
    ``i = 0..N-1``: ``[rest_i, (curvature_i)]`` with ``rest_i = k0_i L`` in
    ``[lo L, hi L]`` and ``curvature_i = L (theta_{i+1} - theta_i)/l_i``.
    ``stability="enforce"`` and ``stiffness="softest"`` are not offered (the
    pivots and EI would need lifted variables: use ``nlp-angles``).
    """

    name = Method.NLP_REDUCED.value
    solver_label = "sqpmethod/qpoases"
    symbolic = "SX"
    plugin = "sqpmethod"
    defaults = SQP_DEFAULTS

    def __init__(self, n, flags, options=None):
        if flags.stability or flags.softest:
            raise InputError(
                "method='nlp-reduced': supports rest_curvature_bounds, curvature_bounds and "
                "smoothness with stability='check' and stiffness='given'; use method='nlp-angles'")
        super().__init__(n, flags, options)

    _stale = False

    def solve(self, data, start, *, strict=True, accept_stall=False):
        """As :meth:`Formulation.solve`; after a failure the solver is rebuilt first.

        qpOASES hot-starts every QP from the previous one, across NLP solves too:
        after a failure its state may be broken (the next solve stopped after one
        iteration), so the next solve builds the solver afresh, freeing the old one
        first (else the new qpOASES objects print errors). Successful solves leave
        a state that can steer a later solve of a multimodal problem to another
        local optimum (docs/statics.md).
        """
        if self._stale:
            self._solver = None
            self._solver = self._nlpsol(*self._recipe)
            self._stale = False
        try:
            # qpOASES reports each failed QP on stdout even at printLevel "none"
            with LineFilter("stdout", _QPOASES_ERRORS, drop_blank=True):
                sol = super().solve(data, start, strict=strict, accept_stall=accept_stall)
        except (SolverError, InfeasibleError):
            self._stale = True
            raise
        self._stale = not sol.stats["success"]
        return sol

    def _nlpsol(self, name, problem, opts):
        ca = _sx()
        x, p = problem["x"], problem["p"]
        f, grad, g, jac = self._first
        lam_f, lam_g, hess = self._second
        if self.plugin == "ipopt":    # (the solver comparison of rodopt bench)
            opts = dict(opts, grad_f=ca.Function("grad_f", [x, p], [f, grad], ["x", "p"], ["f", "grad_f"]),
                        jac_g=ca.Function("jac_g", [x, p], [g, jac], ["x", "p"], ["g", "jac_g"]),
                        hess_lag=ca.Function("hess_lag", [x, p, lam_f, lam_g], [ca.triu(hess)],
                                             ["x", "p", "lam_f", "lam_g"], ["hess"]))
        else:
            opts = dict(opts, hess_lag=self._hess_lag, jac_fg=self._jac_fg)
        with LineFilter("stdout", _QPOASES_BANNER, drop_blank=True):
            return super()._nlpsol(name, problem, opts)

    def _build(self):
        ca = _sx()
        n, fl = self.n, self.flags
        theta = self._S.sym("x", n)
        d = self._unpack()
        l, L = d["l"], d["L"]
        c = d["q"] / d["EI_ref"]
        full = ca.vertcat(d["theta0"], theta)
        u, v = full[:-1], full[1:]
        t = _arc_terms(u, v, l, L)
        kappa = (v - u) / l
        k0 = kappa + c * (t["g_p"] + _suffix(t["g_t"], inclusive=False))
        # f = |r|^2; the smoothness rows k0_{i+1} - k0_i with the suffix sums cancelled
        h = 0.5 * (l + _next(l)) / L
        sw, st = ca.sqrt(d["w"]), ca.sqrt(d["wt"])
        rx, ry = ca.cumsum(t["chord_x"]) - d["X"], ca.cumsum(t["chord_y"]) - d["Y"]
        rt = st * h * (theta - d["T"])
        res = [rx, ry, rt]
        if n > 1:
            res.append(sw * L * (kappa[1:] - kappa[:-1]
                                 + c * (t["g_p"][1:] - t["g_p"][:-1] - t["g_t"][1:])))
        f = sum(ca.sumsqr(r) for r in res)
        rows, names = [k0 * L], ["rest"]
        if fl.curvature_bounds:
            rows.append(L * kappa)
            names.append("curvature")
        g = _stack_blocks(rows)
        jac_pos, jac_smooth, jac_g = self._jacobians(t, l, L, c, sw)
        grad = 2 * (st * h * rt + ca.mtimes(jac_smooth.T, res[3]) if n > 1 else st * h * rt)
        for (alpha, beta), r in zip(jac_pos, (rx, ry)):
            grad += 2 * (beta * r + alpha * _suffix(r, inclusive=False))
        self._first = (f, grad, g, ca.densify(jac_g))
        self._jac_fg = ca.Function("reduced_jac_fg", [theta, self._p], list(self._first),
                                   ["x", "p"], ["f", "grad_f", "g", "jac_g"])
        self._second = self._hessian(theta, t, res, jac_pos, jac_smooth, h, d, c)
        lam_f, lam_g, hess = self._second
        self._hess_lag = ca.Function("reduced_hess_lag", [theta, self._p, lam_f, lam_g], [hess],
                                     ["x", "p", "lam_f", "lam_g"], ["hess"])
        self.layout = ["theta"]
        self.constraint_layout = names
        self._nb, self._ngb = 1, len(rows)
        return theta, f, g

    def _jacobians(self, t, l, L, c, sw):
        """Exact first derivatives, assembled from the per-arc ones.

        Node-angle variable ``k`` (``theta_{k+1}``) ends arc ``k`` and starts arc
        ``k+1``. Positions: ``dX_j/dtheta_{k+1}`` is ``beta_k`` (arc k's chord in
        its end angle) for node ``j = k+1`` and ``alpha_k`` (plus arc k+1's chord
        in its start angle) for every node beyond. Rest curvatures
        ``K0_i = L (kappa_i + c g_p[i]) + L c sum_{j>i} g_t[j]``: column k holds
        the same entry ``L c (dg_t[k]/dv + dg_t[k+1]/du)`` in every row above the
        diagonal, its own arcs' terms on the diagonal and the subdiagonal, 0 below.

        Returns
        -------
        jac_pos : [(alpha_x, beta_x), (alpha_y, beta_y)], shape (N,) each
        jac_smooth : SX (N-1, N), banded (None if N = 1)
        jac_g : SX (ng, N), the rows interleaved as in ``g``
        """
        ca = _sx()
        n, fl = self.n, self.flags
        jac_pos = []
        for key in ("d_chord_x", "d_chord_y"):
            du, dv = t[key]
            jac_pos.append((dv + _next(du), dv))
        inv = 1.0 / l
        gp_du, gp_dv = t["d_g_p"]
        gt_du, gt_dv = t["d_g_t"]
        a_du, a_dv = -inv + c * gp_du, inv + c * gp_dv          # a_j = kappa_j + c g_p[j]
        b_du, b_dv = a_du - c * gt_du, a_dv - c * gt_dv          # b_j = a_j - c g_t[j]
        jac_smooth = None
        if n > 1:
            jac_smooth = ca.SX(n - 1, n)
            for i in range(n - 1):        # row i = sw L (b_{i+1} - a_i)
                if i >= 1:
                    jac_smooth[i, i - 1] = -sw * L * a_du[i]
                jac_smooth[i, i] = sw * L * (b_du[i + 1] - a_dv[i])
                jac_smooth[i, i + 1] = sw * L * b_dv[i + 1]
        above = L * c * (gt_dv + _next(gt_du))
        diagonal = L * (a_dv + c * _next(gt_du))
        rest = ca.triu(ca.repmat(above.T, n, 1), False) + ca.diag(diagonal)
        for k in range(n - 1):
            rest[k + 1, k] = L * a_du[k + 1]
        if not fl.curvature_bounds:
            return jac_pos, jac_smooth, rest
        curv = ca.diag(L * inv)
        for k in range(n - 1):
            curv[k + 1, k] = -L * inv[k + 1]
        jac_g = ca.SX(2 * n, n)
        jac_g[0::2, :] = rest
        jac_g[1::2, :] = curv
        return jac_pos, jac_smooth, jac_g

    def _hessian(self, theta, t, res, jac_pos, jac_smooth, h, d, c):
        """Exact Hessian of the Lagrangian: N^2 products and O(N) expressions.

        ``f = |r|^2`` gives ``2 J^T J + 2 sum_k r_k grad^2 r_k``. In ``J^T J``
        the position block is semiseparable (:meth:`_jacobians`):
        ``(J^T J)_{mn} = alpha_m gamma_n`` for ``m < n`` with
        ``gamma_n = beta_n + (N - n) alpha_n``, diagonal
        ``beta_m^2 + (N - m) alpha_m^2``; tangent rows are diagonal and the
        smoothness rows banded. With the weights ``r_k`` frozen, the second
        part and ``lambda^T grad^2 g`` are sums of per-arc functions (positions
        are prefix sums of chords, ``k0`` holds suffix sums): tridiagonal
        (:func:`_arc_hessians`). AD of ``|r|^2`` would cost a sweep of the whole
        graph per variable (148k instructions at N = 30).

        Returns
        -------
        lam_f : SX scalar, lam_g : SX (ng,), hess : SX (N, N) dense, symmetric
        """
        ca = _sx()
        n, ngb = self.n, 1 + int(self.flags.curvature_bounds)
        L = d["L"]
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", n * ngb)
        lam_rest = lam_g[0::ngb]
        weight_p = L * c * lam_rest
        weight_t = L * c * _suffix(lam_rest[::-1], inclusive=False)[::-1]   # sum_{i<j} lambda_i
        if n > 1:
            e = 2 * lam_f * ca.sqrt(d["w"]) * L * c * res[3]
            weight_p += ca.vertcat(0, e) - ca.vertcat(e, 0)
            weight_t -= ca.vertcat(0, e)
        weights = (2 * lam_f * _suffix(res[0], inclusive=True),
                   2 * lam_f * _suffix(res[1], inclusive=True), weight_p, weight_t)
        second = _tridiagonal(*_arc_hessians(t, weights))
        count = ca.DM(np.arange(n - 1, -1, -1, dtype=float))      # N - m for m = 1..N
        gauss = ca.diag(d["wt"] * h * h)
        for alpha, beta in jac_pos:
            gamma = beta + count * alpha
            upper = ca.triu(ca.mtimes(alpha, gamma.T), False)
            gauss += upper + upper.T + ca.diag(beta * beta + count * alpha * alpha)
        if n > 1:
            gauss += ca.mtimes(jac_smooth.T, jac_smooth)
        return lam_f, lam_g, ca.densify(2 * lam_f * gauss + second)

    def _start(self, data, start):
        return np.asarray(start["angles"][1:], dtype=float)

    def _bounds(self, data, start):
        return np.full(self.n, -np.inf), np.full(self.n, np.inf)

    def _constraint_bounds(self, data):
        L = data.length
        lo = [data.rest_bounds[0] * L]
        hi = [data.rest_bounds[1] * L]
        if self.flags.curvature_bounds:
            lo.append(data.curvature_bounds[0] * L)
            hi.append(data.curvature_bounds[1] * L)
        return np.column_stack(lo).ravel(), np.column_stack(hi).ravel()

    def _extract(self, data, xopt):
        angles = np.concatenate(([data.theta0], xopt))
        return angles, rest_curvatures_of_angles(data.lengths, angles, data.EI, data.q), float(data.EI)


