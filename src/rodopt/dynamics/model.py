r"""The Lagrangian of the clamped super-circle in local coordinates, compiled once per N.

Reduced coordinates (the free node angles) make the mass matrix dense: every
node's velocity depends on every angle before it, and a Newton step of an
implicit integrator then costs O(N^2) to build and O(N^3) to solve. Here the
rod is written instead in *local* coordinates,

    x = (theta_1 .. theta_N, z_1 .. z_{N-1})

(node angles, and the positions of the inner nodes), tied by the N-1 chord
constraints ``c_i = z_{i+1} - z_i - l_i (Q_0, P_0)(theta_i, theta_{i+1}) = 0``
(``z_0 = b(t)``, ``theta_0(t)`` prescribed; ``z_N`` follows from the last
chord). Each arc's kinetic energy depends on ``(z_i, theta_i, theta_{i+1})``
and their rates only (:func:`rodopt.dynamics.kinetic.arc_kinetic`), and so
does its potential

    E_p = sum_i EI/2 (k_i - k0_i)^2 l_i + q sum_i (l_i (y_i - y_0) + l_i^2 (P_0 - P_1)),

which is :func:`rodopt.energy.potential_angles` rewritten arc by arc
(``int_arc y ds = l y_i + l^2 Im(e^{iu}(C_0 - C_1))``): the same function, so an
inverse-statics result is an equilibrium here. The Newton matrix of a step is
then *banded* (five unknowns per node), and CasADi's sparse LU solves it in O(N).

The integrator is the midpoint variational one with holonomic constraints:
with ``L_d(x0, x1) = h L((x0 + x1)/2, (x1 - x0)/h)`` and a midpoint dissipative
force, a step from ``(x0, p0)`` solves for ``(x1, lambda)``

    p0 + h/2 L_x - (1 + c h/2) L_v - C(x0)^T lambda = 0,      c(x1) = 0,

and then ``p1 = h/2 L_x + (1 - c h/2) L_v``. Damping is a Rayleigh dissipation
``c T`` (every element feels the drag ``-c rhoS dz/dt``, still air).

Step data ``P`` (length ``2 N + 13``): lengths (N), rest curvatures (N), EI,
rhoS, q = rhoS g, h (s), theta_0 at the step's start and end, clamp position
at start and end (2 + 2), tip force (2, N), damping rate c (1/s).
"""

import functools

import numpy as np

from ..moments import rotated_moments
from .kinetic import arc_kinetic, node_velocity_gains

__all__ = ["data_size", "state_size", "Layout", "chord_constraints", "lagrangian",
           "residual_functions", "step_function", "energy_function", "momentum_function",
           "reduced_rates"]


def data_size(n):
    """Length of the step data ``P`` for ``n`` arcs."""
    return 2 * n + 13


def state_size(n):
    """Length of the local state ``x`` (angles, then inner node x's, then y's)."""
    return 3 * n - 2


class Layout:
    """Where each local coordinate sits in the state ``x`` and in the unknown ``w``.

    The state is ``x = (theta (N), zx (N-1), zy (N-1))``; the unknown of a step
    interleaves by node, ``w = (theta_1, zx_1, zy_1, lx_0, ly_0, theta_2, ...,
    theta_N)`` (5 N - 4 entries) so that the Newton matrix is banded.
    """

    def __init__(self, n):
        self.n = n
        self.theta = np.array([5 * i for i in range(n)])
        inner = np.arange(n - 1)
        self.zx, self.zy = 5 * inner + 1, 5 * inner + 2
        self.lx, self.ly = 5 * inner + 3, 5 * inner + 4
        self.size = 5 * n - 4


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


def chord_constraints(casadi, x, a, b, lengths, n):
    """``c_i = z_{i+1} - z_i - chord_i`` for i = 0..N-2, stacked (x's then y's)."""
    if n == 1:
        return casadi.SX(0, 1)
    theta, zx, zy = _with_clamp(casadi, *_parts(casadi, x, n), a, b)
    (p0, q0), = rotated_moments(theta[:-2], theta[1:-1] - theta[:-2], 0)
    l = lengths[:-1]
    return casadi.vertcat(zx[1:] - zx[:-1] - l * q0, zy[1:] - zy[:-1] - l * p0)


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


def _take(x, idx):
    """``x[idx]`` as a column, empty (0 x 1) for no indices."""
    if len(idx) == 0:
        return _casadi().SX(0, 1)
    return x[[int(i) for i in idx]]


def _scales(P, n):
    """Length, momentum and impulse scales of a step (mass ``rhoS L``, time ``h``)."""
    lengths, _, _, rhoS, _, h, *_ = _unpack(P, n)
    L = _casadi().sum1(lengths)
    m = rhoS * L
    return L, m * L * L / h, m * L / h


def _casadi():
    import casadi

    return casadi


def residual_functions(n):
    """The scaled step residual ``G(w, (x0, p0, P))`` and ``post(w, x0, P) -> (x1, p1)``."""
    """One midpoint step for ``n`` arcs as a compiled CasADi function.

    Returns
    -------
    casadi.Function
        ``(w_guess (5N-4), x0 (3N-2), p0 (3N-2), P) -> (x1, p1, w)``: the new
        state and momentum and the scaled unknown (for the next guess).
        Newton with a sparse LU (CasADi ``rootfinder`` "newton", ``csparse``)
        on the residual scaled by the length ``L``, the angular momentum
        ``rhoS L^3 / h`` and the impulse ``rhoS L^2 / h``; it raises when
        Newton does not converge.
    """
    casadi = _casadi()
    lay = Layout(n)
    m = state_size(n)
    w = casadi.SX.sym("w", lay.size)
    x0, p0 = casadi.SX.sym("x0", m), casadi.SX.sym("p0", m)
    P = casadi.SX.sym("P", data_size(n))
    lengths, _, _, _, _, h, a0, a1, b0, b1, _, c = _unpack(P, n)
    L, mom, imp = _scales(P, n)
    x1 = casadi.vertcat(_take(w, lay.theta), L * _take(w, lay.zx), L * _take(w, lay.zy))
    lam = imp * casadi.vertcat(_take(w, lay.lx), _take(w, lay.ly))

    xm_s, v_s = casadi.SX.sym("xm", m), casadi.SX.sym("v", m)
    am, adot = 0.5 * (a0 + a1), (a1 - a0) / h
    bm, bdot = 0.5 * (b0 + b1), (b1 - b0) / h
    _, _, Lag = lagrangian(casadi, xm_s, v_s, P, n, am, adot, bm, bdot)
    grads = casadi.Function("grads", [xm_s, v_s, P],
                            [casadi.gradient(Lag, xm_s), casadi.gradient(Lag, v_s)])
    Lx, Lv = grads(0.5 * (x0 + x1), (x1 - x0) / h, P)
    force = casadi.jtimes(chord_constraints(casadi, x0, a0, b0, lengths, n), x0, lam, True)
    R = p0 + 0.5 * h * Lx - (1.0 + 0.5 * c * h) * Lv - force
    row_scale = casadi.vertcat(casadi.repmat(1.0 / mom, n, 1), casadi.repmat(1.0 / imp, 2 * n - 2, 1))
    residual = casadi.vertcat(R * row_scale, chord_constraints(casadi, x1, a1, b1, lengths, n) / L)
    # order the residual rows like the unknowns (block-banded Newton matrix)
    order = np.empty(lay.size, dtype=int)
    order[lay.theta] = np.arange(n)
    order[lay.zx], order[lay.zy] = n + np.arange(n - 1), 2 * n - 1 + np.arange(n - 1)
    order[lay.lx], order[lay.ly] = 3 * n - 2 + np.arange(n - 1), 4 * n - 3 + np.arange(n - 1)
    residual = residual[list(order)]
    p1 = 0.5 * h * Lx + (1.0 - 0.5 * c * h) * Lv

    params = casadi.vertcat(x0, p0, P)
    G = casadi.Function("midpoint_residual", [w, params], [residual])
    return G, casadi.Function("post", [w, x0, P], [x1, p1])


@functools.lru_cache(maxsize=16)
def step_function(n, abstol=1e-13, max_iter=30):
    """One midpoint step for ``n`` arcs as a compiled CasADi function.

    Returns
    -------
    casadi.Function
        ``(w_guess (5N-4), x0 (3N-2), p0 (3N-2), P) -> (x1, p1, w)``: the new
        state and momentum and the scaled unknown (for the next guess).
        Newton with a sparse LU (CasADi ``rootfinder`` "newton", ``csparse``)
        on the residual scaled by the length ``L``, the angular momentum
        ``rhoS L^3 / h`` and the impulse ``rhoS L^2 / h``; it raises when
        Newton does not converge.
    """
    casadi = _casadi()
    G, post = residual_functions(n)
    lay, m = Layout(n), state_size(n)
    solver = casadi.rootfinder("midpoint_step", "newton", G, {
        "abstol": abstol, "abstolStep": abstol, "max_iter": max_iter,
        "linear_solver": "csparse", "error_on_fail": True})
    wg, x0m, p0m, Pm = (casadi.MX.sym(s, k) for s, k in
                        (("wg", lay.size), ("x0", m), ("p0", m), ("P", data_size(n))))
    wsol = solver(wg, casadi.vertcat(x0m, p0m, Pm))
    x1m, p1m = post(wsol, x0m, Pm)
    return casadi.Function("midpoint", [wg, x0m, p0m, Pm], [x1m, p1m, wsol])



@functools.lru_cache(maxsize=16)
def energy_function(n):
    """``(x, xdot, P, a, adot, b, bdot, y_start) -> (T, E_p)`` for ``n`` arcs.

    ``E_p`` counts the weight from the clamp's height ``y_start`` at the start of
    the run (with a still clamp, exactly the statics ``E_p``).
    """
    casadi = _casadi()
    m = state_size(n)
    x, xdot = casadi.SX.sym("x", m), casadi.SX.sym("xdot", m)
    P = casadi.SX.sym("P", data_size(n))
    a, adot = casadi.SX.sym("a"), casadi.SX.sym("adot")
    b, bdot = casadi.SX.sym("b", 2), casadi.SX.sym("bdot", 2)
    y_start = casadi.SX.sym("y_start")
    T, V, _ = lagrangian(casadi, x, xdot, P, n, a, adot, b, bdot)
    V = V + P[2 * n + 2] * casadi.sum1(P[0:n]) * (b[1] - y_start)
    return casadi.Function("energies", [x, xdot, P, a, adot, b, bdot, y_start], [T, V])


@functools.lru_cache(maxsize=16)
def momentum_function(n):
    """``(x, xdot, P, a, adot, b, bdot) -> p = dT/dxdot``, the momentum of a state."""
    casadi = _casadi()
    m = state_size(n)
    x, xdot = casadi.SX.sym("x", m), casadi.SX.sym("xdot", m)
    P = casadi.SX.sym("P", data_size(n))
    a, adot = casadi.SX.sym("a"), casadi.SX.sym("adot")
    b, bdot = casadi.SX.sym("b", 2), casadi.SX.sym("bdot", 2)
    T, _, _ = lagrangian(casadi, x, xdot, P, n, a, adot, b, bdot)
    return casadi.Function("momentum", [x, xdot, P, a, adot, b, bdot], [casadi.gradient(T, xdot)])


def reduced_rates(lengths, angles, rates, base_velocity):
    """Velocities of the inner nodes from node-angle rates (numpy).

    Returns
    -------
    (vx, vy) : shape (N-1,) each, velocities of nodes 1..N-1 (m/s).
    """
    gx, gy = node_velocity_gains(lengths, angles[:-1], angles[1:], rates[:-1], rates[1:])
    return base_velocity[0] + np.cumsum(gx)[:-1], base_velocity[1] + np.cumsum(gy)[:-1]
