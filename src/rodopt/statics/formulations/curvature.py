"""``nlp-curvature``: the paper's curvature coordinates; dense, the reference transcription."""

import numpy as np

from ...energy import gradient_curvatures_expr, gradient_curvatures_of, lever_arms, segment_gravity
from .base import Formulation, _column, _stack_blocks, _sx
from ...moments import rotated_moments
from .base import Method

__all__ = ["CurvatureNLP"]


class CurvatureNLP(Formulation):
    r"""``nlp-curvature``: the paper's coordinates; dense reference formulation.

    Notes
    -----
    Decision vector (``N (2 + s) + e`` entries), block ``i = 0..N-1``::

        [K_i, U_i, (dhat_{i+1})]   then   (E)

    with ``K = k L`` and ``U = k0 L / r`` (dimensionless; ``r`` of
    :meth:`Formulation._k0_scale`, as in :class:`AngleNLP`). Node angles
    ``theta = theta0 + cumsum(k l)`` and positions ``p = p_0 + cumsum(chords)``
    are expressions, so every constraint depends on every ``K_i``.

    Constraints (``N (1 + s) + t`` rows), block ``i``::

        [equilibrium_i, (pivot_{i+1})]   then (shape)

    ``equilibrium_i``: ``(dE_p/dk_i) / (l_i sigma) = 0`` (the bending-moment
    balance of arc i, computed by suffix sums, ``energy.gradient_curvatures_expr``);
    pivots and shape as in :class:`AngleNLP`. Curvature bounds are variable bounds.

    Given EI (under IPOPT), the constraint Jacobian and the Lagrangian's Hessian are
    assembled from node-angle derivatives (:meth:`_derivatives`): the same dense
    matrices as CasADi's AD of this graph, to rounding, in O(N^2) instructions; on
    the bench's bounded wave the solve is 4x (N = 30) to 9x (N = 300) faster, with the
    same iterations and objective. The softest problem keeps AD.
    """

    name = Method.NLP_CURVATURE.value
    symbolic = "MX"
    # (CasADi's AD of the dense graph costs a sweep of it per variable: at N = 32 the
    # Hessian took 21 of IPOPT's 30 ms an iteration; the assembled derivatives are O(N^2))
    assembled = True

    def _build(self):
        ca = _sx()
        n, fl = self.n, self.flags
        nb = 2 + int(fl.stability)
        x = self._S.sym("x", nb * n + int(fl.softest))
        blocks = ca.reshape(x[:nb * n], nb, n)
        K, U = blocks[0, :].T, blocks[1, :].T
        d = self._unpack()
        l, L = d["l"], d["L"]
        EI = x[-1] * d["EI_ref"] if fl.softest else d["EI_ref"]
        k, k0 = K / L, self._k0_of(U, d)
        theta = d["theta0"] + ca.cumsum(k * l)
        full, _, a_diag, a_off = self._physics(d, theta, k0, EI)
        (p0, q0), = rotated_moments(full[:-1], k * l, 0)
        X, Y = ca.cumsum(l * q0) / L, ca.cumsum(l * p0) / L
        eq = gradient_curvatures_expr(k, k0, l, d["theta0"], EI, d["q"]) / (l * d["sigma"])
        rows, names = [eq], ["equilibrium"]
        if fl.stability:
            rows.append(self._pivot_residual(blocks[2, :].T, a_diag, a_off))
            names.append("pivot")
        g = _stack_blocks(rows)
        f, err = self._objective(d, X, Y, theta, k0, EI)
        if fl.softest and fl.shape_constraint:
            g = ca.vertcat(g, err)
        self.layout = ["K", "U"] + (["dhat"] if fl.stability else [])
        self.constraint_layout = names
        self._nb, self._ngb = nb, len(rows)
        return x, f, g

    def _derivatives(self):
        r"""The constraints' Jacobian and the Lagrangian's Hessian (given EI), from node angles.

        With ``theta_{1:N} = theta_0 + T K``, ``T = S diag(l/L)`` (``S`` lower-triangular
        ones), every function of ``K`` is one of the node angles, where all but two
        pieces are sums of per-arc terms (banded: CasADi's AD is cheap there):
        ``J_K = J_theta T`` and ``H_K = T^T H_theta T`` are suffix sums of those. The two
        dense pieces are the node positions, prefix sums of chords ``c``: with the
        residual sums frozen (``rho_i = sum_{j >= i} r_j``), ``sum r_j^2`` has the
        Hessian ``2 C^T (S^T S) C + 2 sum_i rho_i c_i''`` (``C = dc/dtheta``,
        bidiagonal; ``(S^T S)_{ab} = N - max(a, b)``), and the equilibrium rows' suffix
        sums, whose weighted sum is again one of per-arc terms.

        Returns
        -------
        (casadi.Function, casadi.Function)
            ``jac_g(x, p) -> (g, jac_g)`` and ``hess_lag(x, p, lam_f, lam_g) -> hess``
            (upper triangle), in the decision vector's order.
        """
        ca = _sx()
        n, nb, stab = self.n, self._nb, self.flags.stability
        ng = nb - 1                      # rows per block: equilibrium (and pivot)
        ps = ca.SX.sym("p", self._p.numel())
        d = self._unpack(ps)
        l, L, EI, q, sigma = d["l"], d["L"], d["EI_ref"], d["q"], d["sigma"]
        theta, U = ca.SX.sym("theta", n), ca.SX.sym("U", n)
        dhat = ca.SX.sym("dhat", n) if stab else ca.SX(0, 1)
        y = ca.vertcat(theta, U, dhat)
        full = ca.vertcat(d["theta0"], theta)
        start, phi = full[:-1], full[1:] - full[:-1]
        k0 = self._k0_of(U, d)
        m = rotated_moments(start, phi, 3 if stab else 2)
        cx, cy = l * m[0][1] / L, l * m[0][0] / L
        arcs = segment_gravity(start, phi, l, lever_arms(l), order=1, moments=m)
        g_t = arcs["g_t"]
        rows = [gradient_curvatures_of(start, phi, phi / l, k0, l, EI, q, moments=m)
                / (l * sigma)]
        # each equilibrium row: its arc's own terms plus (q/sigma) sum_{j>i} g_t[j]
        own = [(EI * (phi / l - k0) + q * arcs["g_p"]) / sigma]
        if stab:
            _, _, a_diag, a_off = self._physics(d, theta, k0, EI, moments=m)
            rows.append(self._pivot_residual(dhat, a_diag, a_off))
            own.append(rows[1])
        g = _stack_blocks(rows)
        local = ca.jacobian(ca.vertcat(*own), y)
        tail = (q / sigma) * _suffix_rows(ca.jacobian(g_t, y), inclusive=False)
        jac = ca.vertcat(local[:n, :] + tail, local[n:, :])
        # the Lagrangian's Hessian: per-arc terms by AD (the equilibrium rows' suffix sums
        # weighted by prefix sums of their multipliers), positions with their residual
        # sums frozen, plus the positions' Gauss-Newton part
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.numel())
        lam_eq = lam_g[0::ng]
        rho = ca.SX.sym("rho", n, 2)
        h = 0.5 * (l + ca.vertcat(_column(l[1:]), 0)) / L
        smooth = ca.sumsqr(L * (k0[1:] - k0[:-1])) if n > 1 else 0
        surrogate = (lam_f * (2 * ca.dot(rho[:, 0], cx) + 2 * ca.dot(rho[:, 1], cy)
                              + d["wt"] * ca.sumsqr(h * (theta - d["T"])) + d["w"] * smooth)
                     + ca.dot(lam_eq, own[0])
                     + (q / sigma) * ca.dot(ca.cumsum(lam_eq) - lam_eq, g_t))
        if stab:
            surrogate += ca.dot(lam_g[1::ng], own[1])
        hess = ca.hessian(surrogate, y)[0]
        count = ca.DM(n - np.maximum.outer(np.arange(n), np.arange(n)).astype(float))
        gauss = ca.SX(n, n)
        for c in (cx, cy):
            jc = ca.jacobian(c, theta)
            gauss += ca.mtimes(jc.T, ca.mtimes(count, jc))
        hess[:n, :n] = hess[:n, :n] + 2 * lam_f * gauss
        # to the decision vector: K through T, then the per-arc interleaving
        s = l / L
        jac = _right_T(jac, s, n)
        hess = _right_T(_right_T(hess, s, n).T, s, n).T
        order = [c * n + i for i in range(n) for c in range(nb)]
        rows_order = [r * n + i for i in range(n) for r in range(ng)]
        jac_terms = ca.Function("curvature_jac", [theta, U, dhat, ps],
                                [g, jac[rows_order, order]])
        hess_terms = ca.Function("curvature_hess", [theta, U, dhat, ps, lam_f, lam_g, rho],
                                 [ca.triu(hess[order, order])])
        residual_sums = ca.Function("residual_sums", [theta, ps], [ca.horzcat(*(
            _suffix_rows(ca.cumsum(c) - d[key], inclusive=True)
            for c, key in ((cx, "X"), (cy, "Y"))))])
        # the decision vector's own symbols, node angles from K (MX: the SX functions above
        # are called, not copied, which halves the build)
        xs, pm = ca.MX.sym("x", nb * n), ca.MX.sym("p", self._p.numel())
        lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
        dm = self._unpack(pm)
        th_x = dm["theta0"] + ca.cumsum(xs[0::nb] * dm["l"] / dm["L"])
        dh_x = xs[2::nb] if stab else ca.MX(0, 1)
        g_x, jac_x = jac_terms(th_x, xs[1::nb], dh_x, pm)
        hess_x = hess_terms(th_x, xs[1::nb], dh_x, pm, lf, lg, residual_sums(th_x, pm))
        return (ca.Function("jac_g", [xs, pm], [g_x, jac_x], ["x", "p"], ["g", "jac_g"]),
                ca.Function("hess_lag", [xs, pm, lf, lg], [hess_x],
                            ["x", "p", "lam_f", "lam_g"], ["hess"]))

    def _start(self, data, start):
        L = data.length
        angles = start["angles"]
        cols = [np.diff(angles) / data.lengths * L,
                start["rest_curvatures"] * (L / self._k0_scale(data))]
        return self._pack_start(data, start, cols)

    def _bounds(self, data, start):
        n, nb, L = self.n, self._nb, data.length
        lo = np.full((n, nb), -np.inf)
        hi = np.full((n, nb), np.inf)
        lo[:, 0], hi[:, 0] = data.curvature_bounds[0] * L, data.curvature_bounds[1] * L
        unit = L / self._k0_scale(data)
        lo[:, 1], hi[:, 1] = data.rest_bounds[0] * unit, data.rest_bounds[1] * unit
        if self.flags.softest and not self.flags.shape_constraint:
            lo[:, 0] = hi[:, 0] = np.diff(start["angles"]) / data.lengths * L
        if self.flags.stability:
            lo[:, 2] = 0.0
        return lo.ravel(), hi.ravel()

    def _constraint_bounds(self, data):
        return np.zeros(self.n * self._ngb), np.zeros(self.n * self._ngb)

    def _extract(self, data, xopt):
        n, nb, L = self.n, self._nb, data.length
        blocks = xopt[:nb * n].reshape(n, nb)
        angles = np.concatenate(([data.theta0], data.theta0 + np.cumsum(blocks[:, 0] / L * data.lengths)))
        EI = xopt[-1] * data.EI if self.flags.softest else data.EI
        return angles, blocks[:, 1] * self._k0_scale(data) / L, float(EI)


def _suffix_rows(m, inclusive):
    """Row ``i``: the sum of rows ``j >= i`` (``j > i`` unless ``inclusive``) of ``m``."""
    ca = _sx()
    # (densified first: CasADi's cumsum of a sparse matrix merges patterns at every step)
    total = ca.cumsum(ca.densify(m[::-1, :]), 0)[::-1, :]
    if inclusive:
        return total
    return ca.vertcat(total[1:, :], ca.SX(1, m.size2()))


def _right_T(m, s, n):
    """``m A`` for ``A = diag(T, I)``, ``T = S diag(s)``: the first ``n`` columns
    replaced by their suffix sums times ``s`` (the chain rule from node angles to ``K``)."""
    ca = _sx()
    head = ca.cumsum(ca.densify(m[:, n - 1::-1]), 1)[:, ::-1] if n > 0 else m[:, :0]
    # (without the densified zeros: the KKT matrix keeps its structural zeros)
    return ca.sparsify(ca.horzcat(ca.times(head, ca.repmat(s.T, m.size1(), 1)), m[:, n:]))
