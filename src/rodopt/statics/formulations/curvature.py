"""``nlp-curvature``: the paper's curvature coordinates; dense, the reference transcription."""

import numpy as np

from ...energy import gradient_curvatures_expr
from .base import Formulation, _stack_blocks, _sx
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
    """

    name = Method.NLP_CURVATURE.value
    symbolic = "MX"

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


