r"""Kinetic energy of a super-circle from the exact kinematics of its arcs.

Arc ``i`` starts at node ``z_i`` (complex notation) with angle ``u = theta_i``
and turns by ``phi = theta_{i+1} - theta_i`` over length ``l``; its point at
``s = t l`` is ``z(t) = z_i + l e^{iu} A_0(t)`` with
``A_n(t) = int_0^t r^n e^{i phi r} dr``. Differentiating in time,

.. math::

    \dot z(t) = \dot z_i + i l e^{iu} \big(\dot u A_0(t) + \dot\phi A_1(t)\big),

so with a uniform line density ``rhoS`` the arc's kinetic energy
``T_i = rhoS l / 2 int_0^1 |\dot z|^2 dt`` is, exactly,

.. math::

    \frac{\rho S\, l}{2} \Big[ |\dot z_i|^2
        + 2 l\, \dot z_i \cdot \big(i e^{iu} (\dot u (C_0 - C_1) + \dot\phi (C_1 - C_2))\big)
        + l^2 \big(\dot u^2 K_{00} + 2 \dot u \dot\phi K_{01} + \dot\phi^2 K_{11}\big) \Big]

with the moments ``C_n`` of :mod:`rodopt.moments` (``int_0^1 A_n = C_n - C_{n+1}``)
and three even entire functions of ``phi`` (``K_mn = Re int_0^1 A_m conj(A_n) dt``)::

    K00 = 2 (1 - R0) / phi^2                         -> 1/3
    K01 = (1/2 - R1) / phi^2                         -> 1/8
    K11 = (phi^2/3 + 2 - 2 R0 - 2 phi J1) / phi^4    -> 1/20

(``R_n + i J_n = C_n``). As in :mod:`rodopt.moments`, ``|phi| < SERIES_RADIUS``
uses their Taylor series and the closed form sees a safe argument there, so
values and CasADi derivatives of any order are exact at ``phi = 0``. This is the
*consistent* mass of the arcs: no lumping, no quadrature.

All builders are pure and backend-generic (numpy in, numpy out; CasADi
symbols in, expressions out).
"""

import math

import numpy as np

from ..energy import _sum
from ..moments import SERIES_RADIUS, _horner, backend, moments, rotated_moments

__all__ = ["arc_inertia", "arc_kinetic", "node_velocity_gains", "kinetic_energy", "tip_position"]

_TERMS = 14


def _coefficients():
    """Taylor coefficients (in phi**2) of K00, K01, K11."""
    k00 = [2.0 * (-1) ** (j + 1) / math.factorial(2 * j + 1) for j in range(1, _TERMS + 1)]
    k01 = [(-1) ** (j + 1) / (math.factorial(2 * j) * (2 * j + 2)) for j in range(1, _TERMS + 1)]
    k11 = [2.0 * (-1) ** j * (2 * j - 1) / ((2 * j + 1) * math.factorial(2 * j))
           for j in range(2, _TERMS + 2)]
    return k00, k01, k11


_COEFFS = _coefficients()


def arc_inertia(phi):
    """``(K00, K01, K11)`` of arcs turning by ``phi`` (dimensionless).

    Parameters
    ----------
    phi : array_like or casadi.SX/MX
        Turning angles (radians), any shape.

    Returns
    -------
    tuple of three arrays or expressions, the shape of ``phi``; relative
    accuracy ~1e-15 for every ``phi`` (checked against mpmath in the tests).
    """
    ops = backend(phi)
    if ops is not backend():
        small = ops.fabs(phi) < SERIES_RADIUS
        safe = ops.where(small, SERIES_RADIUS, phi)
    else:
        phi = np.asarray(phi, dtype=float)
        small = np.abs(phi) < SERIES_RADIUS
        safe = np.where(small, SERIES_RADIUS, phi)
    x = phi * phi
    (r0, _), (r1, j1) = moments(safe, 1)
    s2 = safe * safe
    closed = (2.0 * (1.0 - r0) / s2,
              (0.5 - r1) / s2,
              (s2 / 3.0 + 2.0 - 2.0 * r0 - 2.0 * safe * j1) / (s2 * s2))
    return tuple(ops.where(small, _horner(c, x), k) for c, k in zip(_COEFFS, closed))


def _cumsum_before(x):
    """``out_i = sum_{j<i} x_j`` for i = 0..N-1 (numpy 1-D or CasADi column)."""
    if isinstance(x, np.ndarray):
        out = np.zeros_like(x)
        np.cumsum(x[:-1], out=out[1:])
        return out
    import casadi

    return casadi.vertcat(0, casadi.cumsum(x)[:-1]) if x.numel() > 1 else 0 * x


def arc_kinetic(lengths, u, v, du, dv, vx, vy, rhoS):
    """Kinetic energy of each arc given its start node's velocity (J).

    Parameters
    ----------
    lengths : shape (N,)
        Arc lengths (m).
    u, v, du, dv : shape (N,)
        Start and end angles of each arc (rad) and their rates (rad/s).
    vx, vy : shape (N,)
        Velocity of each arc's start node (m/s).
    rhoS : float or symbol
        Mass per unit length (kg/m).

    Returns
    -------
    shape (N,) array or expression
    """
    phi, dphi = v - u, dv - du
    (p0, q0), (p1, q1), (p2, q2) = rotated_moments(u, phi, 2)
    # i e^{iu} (du (C0 - C1) + dphi (C1 - C2)), as (x, y)
    wx = -(du * (p0 - p1) + dphi * (p1 - p2))
    wy = du * (q0 - q1) + dphi * (q1 - q2)
    k00, k01, k11 = arc_inertia(phi)
    inner = (vx * vx + vy * vy + 2.0 * lengths * (vx * wx + vy * wy)
             + lengths * lengths * (du * du * k00 + 2.0 * du * dphi * k01 + dphi * dphi * k11))
    return 0.5 * rhoS * lengths * inner


def node_velocity_gains(lengths, u, v, du, dv):
    """Velocity each arc adds from its start to its end node, ``(gx, gy)`` (m/s).

    ``d/dt (l e^{iu} C_0(phi)) = i l e^{iu} (du C_0 + dphi C_1)``.
    """
    (p0, q0), (p1, q1) = rotated_moments(u, v - u, 1)
    dphi = dv - du
    return -lengths * (du * p0 + dphi * p1), lengths * (du * q0 + dphi * q1)


def kinetic_energy(lengths, angles, rates, base_velocity, rhoS):
    """Kinetic energy of the rod (J), in reduced (node-angle) coordinates.

    Parameters
    ----------
    lengths : shape (N,)
        Arc lengths (m).
    angles, rates : shape (N+1,)
        Node angles (rad) and their time derivatives (rad/s), the clamp's first.
    base_velocity : shape (2,)
        Velocity of the clamp (m/s).
    rhoS : float or symbol
        Mass per unit length (kg/m).

    Returns
    -------
    float or expression
    """
    u, v, du, dv = angles[:-1], angles[1:], rates[:-1], rates[1:]
    gx, gy = node_velocity_gains(lengths, u, v, du, dv)
    vx = base_velocity[0] + _cumsum_before(gx)
    vy = base_velocity[1] + _cumsum_before(gy)
    return _sum(arc_kinetic(lengths, u, v, du, dv, vx, vy, rhoS))


def tip_position(lengths, angles, origin):
    """Free end of the rod, shape (2,) (numpy) or two expressions (CasADi)."""
    (p0, q0), = rotated_moments(angles[:-1], angles[1:] - angles[:-1], 0)
    return origin[0] + _sum(lengths * q0), origin[1] + _sum(lengths * p0)
