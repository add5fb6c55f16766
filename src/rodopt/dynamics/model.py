r"""The clamped super-circle in *local* coordinates, for its banded mass matrix.

The local coordinates are

    x = (theta_1 .. theta_N, z_1 .. z_{N-1})

(node angles, and the positions of the inner nodes), tied by the N-1 chord
constraints ``c_i = z_{i+1} - z_i - l_i (Q_0, P_0)(theta_i, theta_{i+1}) = 0``
(``z_0 = b(t)``, ``theta_0(t)`` prescribed). Each arc's kinetic energy depends
on ``(z_i, theta_i, theta_{i+1})`` and their rates only
(:func:`rodopt.dynamics.kinetic.arc_kinetic`), and so does its potential

    E_p = sum_i EI/2 (k_i - k0_i)^2 l_i + q sum_i (l_i (y_i - y_0) + l_i^2 (P_0 - P_1)),

which is :func:`rodopt.energy.potential_angles` rewritten arc by arc
(``int_arc y ds = l y_i + l^2 Im(e^{iu}(C_0 - C_1))``). The mass matrix ``M_x`` is
then banded, and the consistent mass matrix of the node angles is ``A^T M_x A``
with ``A = dx/dq`` (:func:`rodopt.dynamics.modes.reduced_mass` for long rods).

A time integrator in these coordinates (midpoint variational with the chord
constraints, Newton on a banded matrix with a sparse LU) was built and measured
before the reduced one of :mod:`rodopt.dynamics.reduced`: with the constraint
forces at the step's start it pumps energy into the tension's geometric
stiffness unless ``h < 2 l / c`` (``c`` the tension's wave speed), and with them at
the midpoint it lost 100 % to 200 % of a release's energy on violent motion.

Step data ``P`` (length ``2 N + 13``): lengths (N), rest curvatures (N), EI,
rhoS, q = rhoS g, h (s), theta_0 at the step's start and end, clamp position
at start and end (2 + 2), tip force (2, N), damping rate c (1/s).
"""



from ..moments import rotated_moments
from .kinetic import arc_kinetic

__all__ = ["data_size", "state_size", "lagrangian"]


def data_size(n):
    """Length of the step data ``P`` for ``n`` arcs."""
    return 2 * n + 13


def state_size(n):
    """Length of the local state ``x`` (angles, then inner node x's, then y's)."""
    return 3 * n - 2


def _unpack(P, n):
    lengths, k0 = P[0:n], P[n:2 * n]
    EI, rhoS, q, h, a0, a1 = (P[2 * n + i] for i in range(6))
    b0, b1 = P[2 * n + 6:2 * n + 8], P[2 * n + 8:2 * n + 10]
    force, c = P[2 * n + 10:2 * n + 12], P[2 * n + 12]
    return lengths, k0, EI, rhoS, q, h, a0, a1, b0, b1, force, c


def _parts(casadi, x, n):
    # CasADi slices of length 0 are 1 x 0, which vertcat rejects: make them 0 x 1
    cut = [x[0:n], x[n:2 * n - 1], x[2 * n - 1:3 * n - 2]]
    return [casadi.reshape(c, c.numel(), 1) for c in cut]


def _with_clamp(casadi, theta, zx, zy, a, b):
    return casadi.vertcat(a, theta), casadi.vertcat(b[0], zx), casadi.vertcat(b[1], zy)


def lagrangian(casadi, x, xdot, P, n, a, adot, b, bdot):
    """``(T, E_p, L)`` at state ``x`` and rates ``xdot`` (clamp at ``a``, ``b``)."""
    lengths, k0, EI, rhoS, q, *_ = _unpack(P, n)
    force = P[2 * n + 10:2 * n + 12]
    theta, zx, zy = _with_clamp(casadi, *_parts(casadi, x, n), a, b)
    dtheta, dzx, dzy = _with_clamp(casadi, *_parts(casadi, xdot, n), adot, bdot)
    u, v, du, dv = theta[:-1], theta[1:], dtheta[:-1], dtheta[1:]
    T = casadi.sum1(arc_kinetic(lengths, u, v, du, dv, dzx, dzy, rhoS))
    phi = v - u
    (p0, q0), (p1, _) = rotated_moments(u, phi, 1)
    strain = phi - k0 * lengths
    # weight relative to the clamp at the start of the run is added by the caller
    gravity = q * casadi.sum1(lengths * (zy - b[1]) + lengths * lengths * (p0 - p1))
    V = casadi.sum1(0.5 * EI * strain * strain / lengths) + gravity
    tip = (zx[-1] + lengths[-1] * q0[-1], zy[-1] + lengths[-1] * p0[-1])
    return T, V, T - V + force[0] * tip[0] + force[1] * tip[1]
