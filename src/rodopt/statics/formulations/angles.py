"""``nlp-angles``: node angles and lifted node positions; banded KKT, O(N) per iteration."""

import numpy as np

from ...energy import gradient_angles, hessian_angles, hessian_derivative_angles
from ...geometry import chords
from ...moments import rotated_moments
from .base import Formulation, Method, _column, _k0_ratio, _stack_blocks, _sx

__all__ = ["AngleNLP"]


class AngleNLP(Formulation):
    r"""``nlp-angles``: node angles and lifted positions, banded KKT.

    Notes
    -----
    Dimensions: ``N`` arcs; ``s = 1`` with stability else 0; ``e = 1`` when
    softest else 0; ``c = 1`` with curvature bounds else 0.

    Decision vector (``N (4 + s) + e`` entries), block ``j = 1..N`` in order::

        [U_{j-1}, theta_j, X_j, Y_j, (dhat_j)]   then   (E)

    ``U_i = k0_i L / r`` with ``r = max(1, q L^3 / EI_ref)`` (1 for the softest problem):
    on soft rods the rest curvature as about the elastic moment it holds, ``EI k0 / sigma``
    (:meth:`Formulation._k0_scale`), O(1) for a rod that holds its shape against its
    weight, however soft; ``theta_j`` the node angle
    (``theta_0`` is the clamp, a parameter), ``(X_j, Y_j) = (p_j - p_0)/L``,
    ``dhat_j`` the j-th scaled pivot, ``E = EI/EI_ref``.

    Constraints (``N (3 + c + s) + t`` rows, ``t = 1`` for the softest shape
    tolerance), block ``j = 1..N`` in order::

        [chord_x_j, chord_y_j, equilibrium_j, (curvature_{j-1}), (pivot_j)]  then (shape)

    ``chord_j``: ``(P_j - P_{j-1}) L/l_{j-1} - (Q0, P0)(theta_{j-1}, phi_{j-1}) = 0``;
    ``equilibrium_j``: ``(dE_p/dtheta_j) L / (sigma h_j) = 0``;
    ``curvature_{j-1}``: ``L (theta_j - theta_{j-1}) / l_{j-1}`` in ``[lo L, hi L]``;
    ``pivot_j``: ``dhat_j - A_jj + A_{j-1,j}^2 / dhat_{j-1} = 0``, ``dhat_j >= 0``;
    ``shape``: ``sum |P - P^|^2 / (N+1) <= (tol/L)^2``.
    Equilibrium ``j`` involves blocks ``j-1 .. j+1`` only.

    Given EI (under IPOPT), the constraint Jacobian and the Lagrangian's Hessian are
    assembled from the arcs' moments (:meth:`_derivatives`) instead of CasADi's AD, which
    differentiates the moments' series and closed branches once more per order.
    """

    name = Method.NLP_ANGLES.value
    # (CasADi's AD of the equilibrium rows differentiates the moments' series once more per
    # order: at N = 30 the Hessian took 90k SX instructions, 185k with the pivot rows)
    assembled = True

    def _build(self):
        ca = _sx()
        n, fl = self.n, self.flags
        nb = 4 + int(fl.stability)
        x = self._S.sym("x", nb * n + int(fl.softest))
        blocks = ca.reshape(x[:nb * n], nb, n)
        U, theta, X, Y = (blocks[r, :].T for r in range(4))
        d = self._unpack()
        l, L = d["l"], d["L"]
        EI = x[-1] * d["EI_ref"] if fl.softest else d["EI_ref"]
        k0 = self._k0_of(U, d)
        full, grad, a_diag, a_off = self._physics(d, theta, k0, EI)
        (p0, q0), = rotated_moments(full[:-1], full[1:] - full[:-1], 0)
        Xp = ca.vertcat(0, _column(X[:-1]))
        Yp = ca.vertcat(0, _column(Y[:-1]))
        h = 0.5 * (l + ca.vertcat(_column(l[1:]), 0))
        rows = [(X - Xp) * L / l - q0, (Y - Yp) * L / l - p0, grad * L / (d["sigma"] * h)]
        names = ["chord_x", "chord_y", "equilibrium"]
        if fl.curvature_bounds:
            rows.append(L * (full[1:] - full[:-1]) / l)
            names.append("curvature")
        if fl.stability:
            rows.append(self._pivot_residual(blocks[4, :].T, a_diag, a_off))
            names.append("pivot")
        g = _stack_blocks(rows)
        f, err = self._objective(d, X, Y, theta, k0, EI)
        if fl.softest and fl.shape_constraint:
            g = ca.vertcat(g, err)
        self.layout = ["U", "theta", "X", "Y"] + (["dhat"] if fl.stability else [])
        self.constraint_layout = names
        self._nb, self._ngb = nb, len(rows)
        return x, f, g

    def _derivatives(self):
        r"""The constraints' Jacobian and the Lagrangian's Hessian (EI given), from the arcs'
        moments.

        With ``d/dtheta P_n = Q_n``, ``d/dtheta Q_n = -P_n``, ``d/dphi P_n = Q_{n+1}``,
        ``d/dphi Q_n = -P_{n+1}`` (:func:`rodopt.moments.rotated_moments`) and ``d/du =
        d/dtheta - d/dphi``, ``d/dv = d/dphi`` for an arc from node angle ``u`` to ``v``:
        the chord rows' partials are ``P0 - P1``, ``P1`` (x) and ``Q1 - Q0``, ``-Q1`` (y);
        the equilibrium rows' are the tridiagonal ``H`` (node angles) and ``-+EI r/L``
        (rest curvatures), scaled; curvature rows and the objective are linear and
        quadratic. In the Hessian the chord rows give ``lam (Q_{a+b}, P_{a+b})`` per arc
        (``a``, ``b`` the orders in ``theta`` and ``phi``), the equilibrium rows ``W``, the
        derivative of ``H`` along their scaled multipliers
        (:func:`rodopt.energy.hessian_derivative_angles`), the objective its constant
        blocks. The pivot rows ``dhat_j - a_jj + a_{j-1,j}^2 / dhat_{j-1}`` (``a`` the scaled
        ``H - m' EI K``) need the third and fourth partials of the arcs' gravity energies
        (:func:`_gravity_partials`); ``a_{j-1,j}`` is arc ``j``'s alone, so the Hessian
        stays tridiagonal in the node angles. Every entry is a structural nonzero of the
        band.

        Returns
        -------
        (casadi.Function, casadi.Function)
            ``jac_g(x, p) -> (g, jac_g)`` and ``hess_lag(x, p, lam_f, lam_g) -> hess``
            (upper triangle), in the decision vector's order.
        """
        ca = _sx()
        n, nb, ngb = self.n, self._nb, self._ngb
        x, p = ca.SX.sym("x", nb * n), ca.SX.sym("p", self._p.numel())
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", ngb * n)
        d = self._unpack(p)
        l, L, EI, q = d["l"], d["L"], d["EI_ref"], d["q"]
        blocks = ca.reshape(x, nb, n)
        U, theta, X, Y = (blocks[r, :].T for r in range(4))
        ratio = _k0_ratio(q, L, EI)
        k0 = self._k0_of(U, d)
        full = ca.vertcat(d["theta0"], theta)
        u, phi = full[:-1], full[1:] - full[:-1]
        stab = self.flags.stability
        m = rotated_moments(u, phi, 5 if stab else 4)
        (P0, Q0), (P1, Q1), (P2, Q2) = m[:3]
        grad = gradient_angles(l, full, k0, EI, q, moments=m)
        diag, off = hessian_angles(l, full, EI, q, moments=m)
        h = 0.5 * (l + ca.vertcat(_column(l[1:]), 0))
        scale = L / (d["sigma"] * h)            # of the equilibrium rows
        Xp = ca.vertcat(0, _column(X[:-1]))
        Yp = ca.vertcat(0, _column(Y[:-1]))
        rows = [(X - Xp) * L / l - Q0, (Y - Yp) * L / l - P0, grad * scale]
        if self.flags.curvature_bounds:
            rows.append(L * phi / l)
        if stab:
            dhat = blocks[4, :].T
            _, _, a_diag, a_off = self._physics(d, theta, k0, EI, moments=m)
            rows.append(self._pivot_residual(dhat, a_diag, a_off))
        g = _stack_blocks(rows)

        j = np.arange(n)
        U_, T_, X_, Y_ = (nb * j + c for c in range(4))
        entries = []                           # (rows, columns, values) of the Jacobian

        def put(r, c, v):
            entries.append((np.asarray(r), np.asarray(c), v))

        row = [ngb * j + t for t in range(ngb)]
        inv = L / l
        put(row[0], X_, inv)
        put(row[0][1:], X_[:-1], -inv[1:])
        put(row[0], T_, P1)
        put(row[0][1:], T_[:-1], P0[1:] - P1[1:])
        put(row[1], Y_, inv)
        put(row[1][1:], Y_[:-1], -inv[1:])
        put(row[1], T_, -Q1)
        put(row[1][1:], T_[:-1], Q1[1:] - Q0[1:])
        put(row[2], T_, scale * diag)
        put(row[2][1:], T_[:-1], scale[1:] * off)
        put(row[2][:-1], T_[1:], scale[:-1] * off)
        elastic = EI * ratio / L                # d(grad_j)/dU_{j+1} = -d(grad_j)/dU_j
        put(row[2], U_, -elastic * scale)
        put(row[2][:-1], U_[1:], elastic * scale[:-1])
        if self.flags.curvature_bounds:
            put(row[3], T_, inv)
            put(row[3][1:], T_[:-1], -inv[1:])
        if stab:
            # pivot_j = dhat_j - a_jj + A^2 / D, A = a_{j-1,j} (arc j's), D = dhat_{j-1}
            D_ = nb * j + 4
            sq = q * L / (n * EI)               # the pivots' scale, times q
            f3 = _gravity_partials(l, m, 3)     # f3[i]: i derivatives in u, 3 - i in v
            A, D = _column(a_off), _column(dhat[:-1])
            ratio_AD = 2.0 * A / D
            put(row[-1], D_, ca.DM.ones(n))
            put(row[-1][1:], D_[:-1], -A * A / (D * D))
            put(row[-1][1:], T_[:-1], sq * (ratio_AD * _later(f3[2]) - _later(f3[1])))
            put(row[-1], T_, sq * (ca.vertcat(0, _column(ratio_AD * _later(f3[1])))
                                   - f3[0] - ca.vertcat(_column(_later(f3[3])), 0)))
            put(row[-1][:-1], T_[1:], -sq * _later(f3[2]))
        jac = _triplets(entries, ngb * n, nb * n)

        # the Lagrangian's Hessian: chord rows per arc in (u, phi), then to (u, v)
        lam_x, lam_y, lam_eq = lam_g[0::ngb], lam_g[1::ngb], lam_g[2::ngb]
        f_uu = lam_x * Q0 + lam_y * P0
        f_up = lam_x * Q1 + lam_y * P1
        f_pp = lam_x * Q2 + lam_y * P2
        c_uu, c_uv, c_vv = f_uu - 2.0 * f_up + f_pp, f_up - f_pp, f_pp
        w_d, w_o = hessian_derivative_angles(l, full, q, lam_eq * scale, moments=m)
        if stab:
            # each arc's (u, v) block from the pivot rows: -lam_i a_ii and -lam_{i-1}
            # a_{i-1,i-1} (its f_vv and f_uu), and lam_i A^2 / D (i >= 1)
            lam_p = lam_g[ngb - 1::ngb]
            prev = ca.vertcat(0, _column(lam_p[:-1]))
            f4 = _gravity_partials(l, m, 4)
            c_uu -= sq * (lam_p * f4[2] + prev * f4[4])
            c_uv -= sq * (lam_p * f4[1] + prev * f4[3])
            c_vv -= sq * (lam_p * f4[0] + prev * f4[2])
            if n > 1:
                # A = a_{i-1,i} of arc i, D = dhat_{i-1}: grad A = sq (f_uuv, f_uvv)
                lam_a = _later(lam_p) * 2.0 / D
                g_u, g_v = sq * _later(f3[2]), sq * _later(f3[1])
                h_uu, h_uv, h_vv = sq * _later(f4[3]), sq * _later(f4[2]), sq * _later(f4[1])
                pad = lambda v: ca.vertcat(0, _column(v))      # noqa: E731 (arc 0: none)
                c_uu += pad(lam_a * (g_u * g_u + A * h_uu))
                c_uv += pad(lam_a * (g_u * g_v + A * h_uv))
                c_vv += pad(lam_a * (g_v * g_v + A * h_vv))
        h_f = h / L
        t_diag = c_vv + ca.vertcat(_column(c_uu[1:]), 0) + w_d + 2.0 * lam_f * d["wt"] * h_f * h_f
        entries = [(T_, T_, t_diag), (X_, X_, 2.0 * lam_f * ca.DM.ones(n)),
                   (Y_, Y_, 2.0 * lam_f * ca.DM.ones(n))]
        if stab and n > 1:
            # (theta_{i-1}, D), (D, theta_i) and (D, D) of lam_i A^2 / D, D = dhat_{i-1}
            lam_d = -lam_a * A / D
            entries += [(T_[:-1], D_[:-1], lam_d * g_u), (D_[:-1], T_[1:], lam_d * g_v),
                        (D_[:-1], D_[:-1], lam_a * A * A / (D * D))]
        smooth = 2.0 * lam_f * d["w"] * ratio * ratio      # w sum (U_{j+1} - U_j)^2 r^2
        if n > 1:
            entries.append((T_[:-1], T_[1:], c_uv[1:] + w_o))
            ends = np.ones(n)
            ends[1:-1] = 2.0
            entries.append((U_, U_, smooth * ca.DM(ends)))
            entries.append((U_[:-1], U_[1:], -smooth * ca.DM.ones(n - 1)))
        hess = _triplets(entries, nb * n, nb * n)
        return (ca.Function("jac_g", [x, p], [g, jac], ["x", "p"], ["g", "jac_g"]),
                ca.Function("hess_lag", [x, p, lam_f, lam_g], [hess],
                            ["x", "p", "lam_f", "lam_g"], ["hess"]))

    def _start(self, data, start):
        angles = start["angles"]
        nodes = np.cumsum(chords(data.lengths, angles), axis=0) / data.length
        cols = [start["rest_curvatures"] * (data.length / self._k0_scale(data)), angles[1:],
                nodes[:, 0], nodes[:, 1]]
        return self._pack_start(data, start, cols)

    def _bounds(self, data, start):
        n, nb = self.n, self._nb
        lo = np.full((n, nb), -np.inf)
        hi = np.full((n, nb), np.inf)
        unit = data.length / self._k0_scale(data)
        lo[:, 0], hi[:, 0] = data.rest_bounds[0] * unit, data.rest_bounds[1] * unit
        if self.flags.softest and not self.flags.shape_constraint:
            lo[:, 1] = hi[:, 1] = start["angles"][1:]
        if self.flags.stability:
            lo[:, 4] = 0.0
        return lo.ravel(), hi.ravel()

    def _constraint_bounds(self, data):
        n, L = self.n, data.length
        lo = np.zeros((n, self._ngb))
        hi = np.zeros((n, self._ngb))
        if self.flags.curvature_bounds:
            lo[:, 3], hi[:, 3] = data.curvature_bounds[0] * L, data.curvature_bounds[1] * L
        return lo.ravel(), hi.ravel()

    def _extract(self, data, xopt):
        n, nb = self.n, self._nb
        blocks = xopt[:nb * n].reshape(n, nb)
        angles = np.concatenate(([data.theta0], blocks[:, 1]))
        EI = xopt[-1] * data.EI if self.flags.softest else data.EI
        return angles, blocks[:, 0] * self._k0_scale(data) / data.length, float(EI)




def _triplets(entries, nrow, ncol):
    """The sparse matrix of ``(rows, columns, values)`` entries (index arrays and a
    column of values each, no position twice)."""
    ca = _sx()
    rows = np.concatenate([r for r, _, _ in entries]).tolist()
    cols = np.concatenate([c for _, c, _ in entries]).tolist()
    values = ca.vertcat(*[_column(ca.SX(v)) for _, _, v in entries])
    return ca.SX.triplet(rows, cols, values, nrow, ncol)


def _later(v):
    """The entries of arcs 1 .. N-1 of a column (0x1 for one arc)."""
    return _column(v[1:])


def _gravity_partials(l, m, order):
    """The partials of order ``order`` of each arc's gravity energy per unit weight in the
    node angles ``(u, v)`` at its ends: ``out[i]`` has ``i`` derivatives in ``u``.

    With ``g(theta, phi) = l (a P_0 - l P_1)`` (:func:`rodopt.energy.segment_gravity`),
    ``d^s/dtheta^s d^b/dphi^b P_n = R^{s+b}[P]_{n+b}``, ``R`` the quarter turn ``P -> Q ->
    -P -> -Q``, and ``d/du = d/dtheta - d/dphi``, ``d/dv = d/dphi``. ``m``: the arcs'
    ``rotated_moments`` up to order ``order + 1``.
    """
    from math import comb

    from ...energy import lever_arms

    a = lever_arms(l)

    def turned(r, k):                 # R^r [P]_k
        p, q = m[k]
        return (p, q, -p, -q)[r % 4]

    def g(s, b):                      # d^s/dtheta^s d^b/dphi^b g
        return l * (a * turned(s + b, b) - l * turned(s + b, b + 1))

    return [sum(comb(i, s) * (-1) ** (i - s) * g(s, i - s + order - i) for s in range(i + 1))
            for i in range(order + 1)]
