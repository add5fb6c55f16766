"""``nlp-angles``: node angles and lifted node positions; banded KKT, O(N) per iteration."""

from math import comb

import numpy as np

from ...energy import (_pad_end, _pad_start, gradient_angles, hessian_angles,
                       hessian_derivative_angles, lever_arms)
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
        # the arcs' moments once (chords, gradient and Hessian: up to order 3), not per term
        full = ca.vertcat(d["theta0"], theta)
        m = rotated_moments(full[:-1], full[1:] - full[:-1], 3)
        _, grad, a_diag, a_off = self._physics(d, theta, k0, EI, moments=m)
        p0, q0 = m[0]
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
        r"""The constraints' Jacobian and the Lagrangian's Hessian from the arcs' moments.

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
        band. EI given (not the softest problem). MX vector expressions: the build costs
        O(1) graph nodes per operation at any N (SX took 1.5 s at N = 2000, and evaluated
        no faster). Returns ``(jac_g, hess_lag)`` as
        :meth:`rodopt.statics.formulations.curvature.CurvatureNLP._derivatives` does.
        """
        ca = _sx()
        n, nb, ngb, stab = self.n, self._nb, self._ngb, self.flags.stability
        x, p = ca.MX.sym("x", nb * n), ca.MX.sym("p", self._p.numel())
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ngb * n)
        d = self._unpack(p)
        l, L, EI, q = d["l"], d["L"], d["EI_ref"], d["q"]
        blocks = ca.reshape(x, nb, n)
        U, theta, X, Y = (blocks[r, :].T for r in range(4))
        ratio = _k0_ratio(q, L, EI)
        k0 = self._k0_of(U, d)
        full = ca.vertcat(d["theta0"], theta)
        u, phi = full[:-1], full[1:] - full[:-1]
        m = rotated_moments(u, phi, 5 if stab else 4)
        (P0, Q0), (P1, Q1), (P2, Q2) = m[:3]
        grad = gradient_angles(l, full, k0, EI, q, moments=m)
        diag, off = hessian_angles(l, full, EI, q, moments=m)
        off = _column(off)                      # (0x1 for one arc, as _later's columns)
        h = 0.5 * (l + _pad_end(_later(l)))
        scale = L / (d["sigma"] * h)            # of the equilibrium rows
        rows = [(X - _pad_start(X[:-1])) * L / l - Q0,
                (Y - _pad_start(Y[:-1])) * L / l - P0, grad * scale]
        if self.flags.curvature_bounds:
            rows.append(L * phi / l)
        if stab:
            dhat = blocks[4, :].T
            a_diag, a_off = self._stability_matrix(d, diag, off, EI)
            rows.append(self._pivot_residual(dhat, a_diag, a_off))
            pivots = _pivot_derivatives(l, m, q * L / (n * EI), a_off, dhat,
                                        lam_g[ngb - 1::ngb])
        g = _stack_blocks(rows)

        j = np.arange(n)
        U_, T_, X_, Y_ = (nb * j + c for c in range(4))
        row = [ngb * j + t for t in range(ngb)]
        inv = L / l
        elastic = EI * ratio / L                # d(grad_j)/dU_{j+1} = -d(grad_j)/dU_j
        jac = [(row[0], X_, inv), (row[0][1:], X_[:-1], -_later(inv)),
               (row[0], T_, P1), (row[0][1:], T_[:-1], _later(P0 - P1)),
               (row[1], Y_, inv), (row[1][1:], Y_[:-1], -_later(inv)),
               (row[1], T_, -Q1), (row[1][1:], T_[:-1], _later(Q1 - Q0)),
               (row[2], T_, scale * diag), (row[2][1:], T_[:-1], _later(scale) * off),
               (row[2][:-1], T_[1:], _column(scale[:-1]) * off),
               (row[2], U_, -elastic * scale),
               (row[2][:-1], U_[1:], elastic * _column(scale[:-1]))]
        if self.flags.curvature_bounds:
            jac += [(row[3], T_, inv), (row[3][1:], T_[:-1], -_later(inv))]

        # the Lagrangian's Hessian: chord rows per arc in (u, phi), then to (u, v)
        lam_x, lam_y, lam_eq = lam_g[0::ngb], lam_g[1::ngb], lam_g[2::ngb]
        f_uu = lam_x * Q0 + lam_y * P0
        f_up = lam_x * Q1 + lam_y * P1
        f_pp = lam_x * Q2 + lam_y * P2
        arc_uu, arc_uv, arc_vv = f_uu - 2.0 * f_up + f_pp, f_up - f_pp, f_pp
        w_d, w_o = hessian_derivative_angles(l, full, q, lam_eq * scale, moments=m)
        hess = [(X_, X_, 2.0 * lam_f * ca.DM.ones(n)), (Y_, Y_, 2.0 * lam_f * ca.DM.ones(n))]
        if stab:
            D_ = nb * j + 4
            jac += [(row[-1], D_, ca.DM.ones(n)), (row[-1][1:], D_[:-1], pivots["d_prev"]),
                    (row[-1][1:], T_[:-1], pivots["t_prev"]), (row[-1], T_, pivots["t_own"]),
                    (row[-1][:-1], T_[1:], pivots["t_next"])]
            arc_uu += pivots["uu"]
            arc_uv += pivots["uv"]
            arc_vv += pivots["vv"]
            if n > 1:
                hess += [(T_[:-1], D_[:-1], pivots["t_d"]), (D_[:-1], T_[1:], pivots["d_t"]),
                         (D_[:-1], D_[:-1], pivots["d_d"])]
        h_f = h / L
        hess.append((T_, T_, arc_vv + _pad_end(_later(arc_uu)) + w_d
                     + 2.0 * lam_f * d["wt"] * h_f * h_f))
        smooth = 2.0 * lam_f * d["w"] * ratio * ratio      # w sum (U_{j+1} - U_j)^2 r^2
        if n > 1:
            ends = np.full(n, 2.0)
            ends[[0, -1]] = 1.0
            hess += [(T_[:-1], T_[1:], _later(arc_uv) + _column(w_o)),
                     (U_, U_, smooth * ca.DM(ends)),
                     (U_[:-1], U_[1:], -smooth * ca.DM.ones(n - 1))]
        return (ca.Function("jac_g", [x, p], [g, _triplets(jac, ngb * n, nb * n)],
                            ["x", "p"], ["g", "jac_g"]),
                ca.Function("hess_lag", [x, p, lam_f, lam_g], [_triplets(hess, nb * n, nb * n)],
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


def _pivot_derivatives(l, m, scale, a_off, dhat, lam):
    """The pivot rows' derivatives, ``pivot_j = dhat_j - a_jj + A^2 / D`` with ``A =
    a_{j-1,j}`` (arc ``j``'s alone) and ``D = dhat_{j-1}`` (none for ``j = 0``); ``a_jj``
    holds the gravity partials ``f_vv`` of arc ``j`` and ``f_uu`` of arc ``j+1``, ``A``
    arc ``j``'s ``f_uv``, each times ``scale`` (the pivots' scale times ``q``).

    Returns
    -------
    dict
        The Jacobian's ``d_prev`` (``dpivot_j/dD``), ``t_prev``, ``t_own``, ``t_next``
        (in ``theta_{j-1}``, ``theta_j``, ``theta_{j+1}``); the Hessian of ``lam . pivot``
        per arc in its end angles ``(u, v)``: ``uu``, ``uv``, ``vv``, and, for arcs 1 ..
        N-1, ``t_d`` (``(u, D)``), ``d_t`` (``(D, v)``), ``d_d`` (``(D, D)``).
    """
    f3, f4 = _gravity_partials(l, m, 3), _gravity_partials(l, m, 4)   # [i]: i in u
    prev = _pad_start(lam[:-1])
    out = {"uu": -scale * (lam * f4[2] + prev * f4[4]),
           "uv": -scale * (lam * f4[1] + prev * f4[3]),
           "vv": -scale * (lam * f4[0] + prev * f4[2])}
    A, D = _column(a_off), _column(dhat[:-1])
    g_u, g_v = scale * _later(f3[2]), scale * _later(f3[1])          # grad A in (u, v)
    two_a_d = 2.0 * A / D
    out.update(d_prev=-A * A / (D * D), t_prev=two_a_d * g_u - scale * _later(f3[1]),
               t_own=_pad_start(two_a_d * g_v) - scale * (f3[0] + _pad_end(_later(f3[3]))),
               t_next=-scale * _later(f3[2]))
    # lam_i A^2 / D: 2 (grad A grad A^T + A hess A) / D, -2 A grad A / D^2, 2 A^2 / D^3
    weight = 2.0 * _later(lam) / D
    h_uu, h_uv, h_vv = (scale * _later(f4[k]) for k in (3, 2, 1))
    out["uu"] += _pad_start(weight * (g_u * g_u + A * h_uu))
    out["uv"] += _pad_start(weight * (g_u * g_v + A * h_uv))
    out["vv"] += _pad_start(weight * (g_v * g_v + A * h_vv))
    out.update(t_d=-weight * A / D * g_u, d_t=-weight * A / D * g_v, d_d=weight * A * A / (D * D))
    return out


def _triplets(entries, nrow, ncol):
    """The sparse matrix (MX) of ``(rows, columns, values)`` entries: index arrays and a
    column of values each, no position twice."""
    ca = _sx()
    rows = np.concatenate([r for r, _, _ in entries])
    cols = np.concatenate([c for _, c, _ in entries])
    if np.unique(rows * ncol + cols).size != rows.size:
        raise ValueError("_triplets: a position is given twice")
    order = np.lexsort((rows, cols))          # the pattern's own (column-major) order
    values = [_column(ca.MX(v)) for _, _, v in entries]
    if any(v.numel() != r.size for v, (r, _, _) in zip(values, entries)):
        raise ValueError("_triplets: an entry's values and positions differ in number")
    values = ca.vertcat(*values)
    pattern = ca.Sparsity.triplet(nrow, ncol, rows[order].tolist(), cols[order].tolist())
    return ca.MX(pattern, values[order.tolist()])


def _later(v):
    """The entries of arcs (or nodes) 1 .. N-1 of a column (0x1 for one)."""
    return _column(v[1:])


def _gravity_partials(l, m, order):
    """The partials of order ``order`` of each arc's gravity energy per unit weight in the
    node angles ``(u, v)`` at its ends: ``out[i]`` has ``i`` derivatives in ``u``.

    With ``g(theta, phi) = l (a P_0 - l P_1)`` (:func:`rodopt.energy.segment_gravity`),
    ``d^s/dtheta^s d^b/dphi^b P_n = R^{s+b}[P]_{n+b}``, ``R`` the quarter turn ``P -> Q ->
    -P -> -Q``, and ``d/du = d/dtheta - d/dphi``, ``d/dv = d/dphi``. ``m``: the arcs'
    ``rotated_moments`` up to order ``order + 1``.
    """
    a = lever_arms(l)

    def turned(r, k):                 # R^r [P]_k
        p, q = m[k]
        return (p, q, -p, -q)[r % 4]

    def g(s, b):                      # d^s/dtheta^s d^b/dphi^b g
        return l * (a * turned(s + b, b) - l * turned(s + b, b + 1))

    return [sum(comb(i, s) * (-1) ** (i - s) * g(s, order - s) for s in range(i + 1))
            for i in range(order + 1)]
