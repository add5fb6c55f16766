"""``nlp-angles``: node angles and lifted node positions; banded KKT, O(N) per iteration."""

from ...geometry import chords
from .base import Formulation, _column, _stack_blocks, _sx

import numpy as np
from ...moments import rotated_moments
from .base import Method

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
    """

    name = Method.NLP_ANGLES.value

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


