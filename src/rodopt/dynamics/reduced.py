r"""The midpoint variational step in node-angle (reduced) coordinates.

Coordinates are the free node angles ``q = theta_1 .. theta_N``; the clamp's
``theta_0(t)`` and position ``b(t)`` are prescribed. With the Lagrangian

    L(q, v) = T(q, v; theta_0, dtheta_0, db) - E_p(q; k0) + f . z_N(q),

(``T`` the exact arc kinetic energy, :func:`rodopt.dynamics.kinetic.kinetic_energy`;
``E_p`` exactly :func:`rodopt.energy.potential_angles`) and the discrete
Lagrangian ``L_d = h L((q0 + q1)/2, (q1 - q0)/h)`` with the midpoint
dissipative force ``-c dT/dv``, a step from ``(q0, p0)`` solves

    R(q1) = p0 + h/2 L_q - (1 + c h/2) L_v = 0,     p1 = h/2 L_q + (1 - c h/2) L_v,

``p = dL/dv`` the canonical momentum. No constraint is involved, so the
scheme is the plain symplectic midpoint rule of the rod's own coordinates.
Being symplectic it has no numerical dissipation: a stiff mode (``omega h >> 1``)
excited by a sudden release keeps ringing near the Nyquist frequency whatever the
physical damping. ``"euler"`` (implicit Euler in ``(q, p)``, same residual with
other weights, :data:`SCHEMES`) is L-stable and first order: the choice for
settling, not for watching.

``R`` costs O(N) (prefix sums in reverse-mode AD); its exact Jacobian is dense
and costs O(N^2) expression nodes (1.1 million at N = 50), so Newton uses the
matrix ``J = (1 + c h/2)/h M(q) + h/4 H(q)`` instead (``M`` the consistent mass
matrix, ``H`` the tridiagonal Hessian of ``E_p``; the omitted terms are
O(h |v|)), which converges linearly to the exact root of ``R``.

Step data ``P`` are those of :mod:`rodopt.dynamics.model` (``data_size``).
"""

import functools

from ..energy import potential_angles
from .kinetic import kinetic_energy, tip_position
from .model import _unpack, data_size

__all__ = ["SCHEMES", "step_residual", "momentum"]


def _lagrangian(casadi, qm, v, P, n):
    lengths, k0, EI, rhoS, q, h, a0, a1, b0, b1, force, _ = _unpack(P, n)
    angles = casadi.vertcat(0.5 * (a0 + a1), qm)
    rates = casadi.vertcat((a1 - a0) / h, v)
    T = kinetic_energy(lengths, angles, rates, (b1 - b0) / h, rhoS)
    V = potential_angles(lengths, angles, k0, EI, q)
    tx, ty = tip_position(lengths, angles, (0.0, 0.0))
    return T - V + force[0] * tx + force[1] * ty


#: ``(gamma, A, B)`` of each integrator: the residual and the new momentum are
#: ``R = p0 + h A L_q - (1 + c h A) L_v`` and ``p1 = h B L_q + (1 - c h B) L_v`` at
#: ``q = (1 - gamma) q0 + gamma q1``, ``v = (q1 - q0)/h``.
SCHEMES = {
    # the midpoint variational integrator: symplectic, second order, no numerical damping
    "midpoint": (0.5, 0.5, 0.5),
    # implicit Euler in (q, p): first order, L-stable (stiff modes die out in a step)
    "euler": (1.0, 1.0, 0.0),
}


@functools.lru_cache(maxsize=16)
def step_residual(n):
    """``(q1, q0, p0, P, scheme (3)) -> (R, p1)`` for ``n`` arcs, compiled once.

    ``scheme`` is a row of :data:`SCHEMES`.
    """
    import casadi

    q1, q0, p0 = (casadi.SX.sym(name, n) for name in ("q1", "q0", "p0"))
    P, scheme = casadi.SX.sym("P", data_size(n)), casadi.SX.sym("scheme", 3)
    qm, v = casadi.SX.sym("qm", n), casadi.SX.sym("v", n)
    L = _lagrangian(casadi, qm, v, P, n)
    grads = casadi.Function("grads", [qm, v, P], [casadi.gradient(L, qm), casadi.gradient(L, v)])
    h, c = P[2 * n + 3], P[2 * n + 12]
    gamma, A, B = scheme[0], scheme[1], scheme[2]
    Lq, Lv = grads((1.0 - gamma) * q0 + gamma * q1, (q1 - q0) / h, P)
    R = p0 + A * h * Lq - (1.0 + A * c * h) * Lv
    p1 = B * h * Lq + (1.0 - B * c * h) * Lv
    return casadi.Function("step_residual", [q1, q0, p0, P, scheme], [R, p1])


@functools.lru_cache(maxsize=16)
def momentum(n):
    """``(angles (N+1), rates (N+1), clamp velocity (2), lengths, rhoS) -> dT/dv`` (N,)."""
    import casadi

    a, r0, v = casadi.SX.sym("a", n + 1), casadi.SX.sym("r0"), casadi.SX.sym("v", n)
    bv, lengths, rhoS = casadi.SX.sym("bv", 2), casadi.SX.sym("l", n), casadi.SX.sym("rhoS")
    T = kinetic_energy(lengths, a, casadi.vertcat(r0, v), bv, rhoS)
    return casadi.Function("momentum", [a, r0, v, bv, lengths, rhoS], [casadi.gradient(T, v)])
