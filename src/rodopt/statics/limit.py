r"""The stability limit as a constraint of projected Newton on ``k0``.

Where the best shape lies on the stability limit, projected Newton's iterates
approach a fold of the equilibrium branch ``theta(k0)``: its trials beyond it find
no stable equilibrium, and halving steps only crawl towards it. Here the limit
becomes one smooth inequality of the box problem. With ``nu(k0)`` the smallest
eigenvalue of the pencil ``(H, K)`` (``H v = nu K v``, ``H`` the node-angle
Hessian of ``E_p`` at ``theta(k0)``, ``K`` the elastic stiffness, ``v^T K v = 1``)
and ``nu_f`` the least the iterates accept (``H - nu_f K`` positive definite):

.. math:: c(k_0) = \nu^2 - \nu_t^2 \ge 0, \qquad \nu_t = \nu_f (1 + \delta).

Its gradient: ``dnu/dk0 = Z^T t`` with ``t_m = v^T (dH/dtheta_m) v``; by the
symmetry of the third derivatives of ``E_p`` that is ``t = W(v) v``, ``W(v)`` the
derivative of ``H`` along ``v`` (:func:`rodopt.energy.hessian_derivative_angles`),
so ``grad c = 2 nu Z^T t``: O(N) once ``Z`` is at hand (the eigenpair O(N^3),
dense: N <= 300 in ``auto``). Why ``nu^2``: next to the fold ``nu`` behaves like the square
root of the distance to it (``H`` turns singular, ``Z`` grows like ``1/nu``), and
the box QP's step, whose model extrapolates the objective's fall towards the fold,
often predicts ``nu`` to reach the target; linearising ``nu`` itself, those steps
jump across the fold (on a soft curl of the battery the iterates then stopped at
1.6e4 ``nu_f``, fenced by failed trials, instead of reaching 1.01 ``nu_f``).
Farther from the fold ``nu`` falls linearly with the step, and the ``nu^2`` cut
only halves it per iteration (a review measured 16.5 iterations on the limit,
median, against 9 with ``nu``): a few more iterations, not a stop short of it.

Newton's model then has one cut besides the box, ``grad c . d >= -c``: its
minimiser comes from the box QP of the shifted gradient ``g - eta grad c`` with
the multiplier ``eta >= 0`` found by a safeguarded secant search
(:func:`rodopt.statics.boxqp.box_qp_cut`; ``a . d(eta)`` does not decrease with
``eta`` for a positive-definite model).
"""

import numpy as np

from ..energy import hessian_derivative_angles
from ..tridiagonal import matvec, to_dense

__all__ = ["LimitMetric", "stability_cut", "LIMIT_SLACK"]

#: ``nu_t = nu_f (1 + LIMIT_SLACK)``: the cut aims a little inside the least
#: eigenvalue the iterates accept, so that the linearisation's error (second order in
#: the step) does not make the full step's trial unstable.
LIMIT_SLACK = 1e-2


class LimitMetric:
    """The elastic stiffness ``K`` of a rod and its inverse Cholesky factor, once per
    problem: the pencil ``(H, K)`` becomes ``C^{-1} H C^{-T}`` (``K = C C^T``)."""

    def __init__(self, k_diag, k_off):
        self.c_inv = np.linalg.inv(np.linalg.cholesky(to_dense(k_diag, k_off)))

    def smallest(self, H):
        """``(nu, v)``: the smallest eigenvalue of ``H v = nu K v``, ``v^T K v = 1``."""
        A = self.c_inv @ H @ self.c_inv.T
        w, Y = np.linalg.eigh(0.5 * (A + A.T))
        return float(w[0]), self.c_inv.T @ Y[:, 0]


def stability_cut(metric, H, Z, lengths, theta, q, moments, floor):
    """The linearised limit at one iterate: ``(nu, c, grad c)``.

    Parameters
    ----------
    metric : LimitMetric
    H : ndarray, shape (N, N)
        Node-angle Hessian of ``E_p`` at the equilibrium (dense).
    Z : ndarray, shape (N, N)
        ``dtheta/dk0`` there.
    lengths : ndarray, shape (N,)
    theta : ndarray, shape (N+1,)
    q : float
    moments : list
        ``rotated_moments`` of the arcs to order 4 or more.
    floor : float
        ``nu_f`` (N m^2).

    Returns
    -------
    nu : float
    c : float
        ``nu^2 - min(nu, nu_t)^2`` (N^2 m^4, >= 0: below the target already, the cut
        only keeps ``nu`` from falling further).
    grad : ndarray, shape (N,)
        ``dc/dk0`` (N^2 m^5).
    """
    nu, v = metric.smallest(H)
    w_d, w_o = hessian_derivative_angles(lengths, theta, q, v, moments)
    t = matvec(w_d, w_o, v)
    target = min(floor * (1.0 + LIMIT_SLACK), nu)
    return nu, nu * nu - target * target, 2.0 * nu * (Z.T @ t)
