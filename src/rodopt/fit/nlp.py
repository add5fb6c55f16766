r"""CasADi/IPOPT formulations of the floating-tangents fit (used by :mod:`rodopt.fit.arcs`).

Both NLPs are built once per problem shape and cached
(:func:`functools.lru_cache`); the data (gates, arc directions, sketch
samples, bounds) enter as parameters and variable bounds, so repeated fits of
the same size reuse the compiled solver. Both work in normalised coordinates
(the data centred and divided by a length scale) with the objective divided by
a reference value passed as a parameter (1: sums of squares in normalised
units, which keeps the gradient's rounding far below the tolerances).

Bounded linear fit (``nlp``)
    The tangent angles are fixed, so arc ``i`` has the fixed direction
    ``c_i = R(theta_i) E1(Delta_i)`` and the unknowns are its length and the
    lifted node positions::

        minimise    sum_{i=0}^{N} |x_i - p_i|^2 / f_ref
        subject to  x_{i+1} - x_i - l_i c_i = 0        (2N linear equalities)
                    l_i >= lb_i                          (variable bounds)

    ``lb_i = max(min_length, |Delta_i| / max_curvature)``: with the turning
    fixed, ``|k_i| = |Delta_i| / l_i <= max_curvature`` is a lower bound on
    ``l_i``. Decision vector ``[x_0..x_N, y_0..y_N, l_0..l_{N-1}]``; constraints
    ``[x-chords (N), y-chords (N)]``; parameters ``[vec(C) (2N), vec(P) (2N+2),
    f_ref]``. Convex QP with a banded KKT matrix: O(N) per IPOPT iteration.

Refinement (``refine``)
    Also floats the tangent angles and minimises the squared distance to the
    whole sketch, not only to the gates: ``m`` sketch samples per arc (at
    fractions ``(j + 1/2)/m`` between its gates) each get a footpoint
    ``u in [0, 1]`` on their arc (orthogonal distance regression), and the
    two sketch ends are tied to the spline ends::

        minimise    [sum_{i,j} |x_i + u_ij l_i R(theta_i) E1(u_ij Delta_i) - q_ij|^2
                     + |x_0 - q_start|^2 + |x_N - q_end|^2
                     + reg sum_i |x_i - x_i^0|^2] / f_ref
        subject to  x_{i+1} - x_i - l_i R(theta_i) E1(Delta_i) = 0     (2N)
                    kappa l_i - Delta_i >= 0, kappa l_i + Delta_i >= 0 (2N, only with
                                                                       max_curvature)
                    l_i >= lb_i, 0 <= u_ij <= 1

    with ``Delta_i = theta_{i+1} - theta_i`` (the curvature bound is linear in
    ``(theta, l)``) and a tiny ``reg`` (1e-6) tying the nodes to their start
    ``x^0``, which only removes the flat directions of nodes sliding along
    straight stretches. Decision vector ``[theta_0..theta_N, l (N),
    x_0, y_0, .., x_N, y_N, u_0 (m), .., u_{N-1} (m)]``; parameters
    ``[Q (m x 2N, arc i in columns 2i, 2i+1), x^0 (2N+2), q_start, q_end,
    kappa, f_ref, reg]``. One arc's cost and chord are compiled once and
    mapped over the arcs, so building the solver costs little for any N.
    Warm-started from the linear fit; nonconvex, banded.
"""

import time
from functools import lru_cache

import numpy as np

from ..errors import SolverError
from ..moments import rotated_moments

__all__ = ["DEFAULT_IPOPT", "solve_bounded_linear", "solve_refinement", "clear_cache"]

#: IPOPT options used unless overridden (quiet, tight, exact bounds).
DEFAULT_IPOPT = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-10,
    "constr_viol_tol": 1e-11,
    "acceptable_tol": 1e-8,
    "acceptable_iter": 5,
    "bound_relax_factor": 0.0,
    "max_iter": 500,
}
# the linear fit is a QP with constant derivatives; each barrier subproblem is
# solved exactly, so a tight tolerance costs few iterations and buys agreement
# with the closed form to ~1e-9 relative
_QP_IPOPT = {"hessian_constant": "yes", "jac_c_constant": "yes", "jac_d_constant": "yes",
             "tol": 1e-14, "acceptable_tol": 1e-10, "acceptable_iter": 3}
# the refinement's end terms are two among N m: at 1e-10 the spline's ends stop
# short of the sketch's by ~1e-8 of its length for N in the thousands
_REFINE_IPOPT = {"tol": 1e-12}


def _ipopt_options(extra, base):
    opts = dict(DEFAULT_IPOPT)
    opts.update(base)
    opts.update(dict(extra))
    return {"ipopt": opts, "print_time": False}


@lru_cache(maxsize=8)
def _linear_solver(n, ipopt_items):
    import casadi as ca

    x = ca.SX.sym("X", n + 1, 2)
    l = ca.SX.sym("l", n)
    c = ca.SX.sym("C", n, 2)
    p = ca.SX.sym("P", n + 1, 2)
    f_ref = ca.SX.sym("f_ref")
    w = ca.vertcat(ca.vec(x), l)
    g = ca.vec(x[1:, :] - x[:-1, :] - ca.repmat(l, 1, 2) * c)
    f = ca.sumsqr(x - p) / f_ref
    nlp = {"x": w, "p": ca.vertcat(ca.vec(c), ca.vec(p), f_ref), "f": f, "g": g}
    return ca.nlpsol(f"rodopt_fit_linear_{n}", "ipopt", nlp,
                     _ipopt_options(ipopt_items, _QP_IPOPT))


@lru_cache(maxsize=8)
def _refine_solver(n, m, bounded, ipopt_items):
    import casadi as ca

    # one arc and its m samples, compiled once (SX) and mapped over the N arcs (MX),
    # so that building the solver costs nearly nothing whatever N
    a, b, length = ca.SX.sym("theta_i"), ca.SX.sym("theta_i1"), ca.SX.sym("l_i")
    x, u, q = ca.SX.sym("x_i", 2), ca.SX.sym("u_i", m), ca.SX.sym("q_i", m, 2)
    x0, reg = ca.SX.sym("x0_i", 2), ca.SX.sym("reg")
    (ps, qs), = rotated_moments(ca.repmat(a, m, 1), (b - a) * u, 0)
    resid = ca.sumsqr(x[0] + u * length * qs - q[:, 0]) + ca.sumsqr(x[1] + u * length * ps - q[:, 1])
    arc_cost = ca.Function("arc_cost", [a, b, length, x, u, q, x0, reg],
                           [resid + reg * ca.sumsqr(x - x0)])
    (p0, q0), = rotated_moments(a, b - a, 0)
    arc_chord = ca.Function("arc_chord", [a, b, length], [ca.vertcat(length * q0, length * p0)])

    th = ca.MX.sym("theta", n + 1)
    l = ca.MX.sym("l", n)
    xs = ca.MX.sym("X", 2, n + 1)
    us = ca.MX.sym("U", m, n)
    qs_ = ca.MX.sym("Q", m, 2 * n)
    anchor = ca.MX.sym("X0", 2, n + 1)
    ends = ca.MX.sym("ends", 4)
    kappa = ca.MX.sym("kappa")
    f_ref = ca.MX.sym("f_ref")
    reg_w = ca.MX.sym("reg")
    cost = arc_cost.map(n)(th[:-1].T, th[1:].T, l.T, xs[:, :-1], us, qs_, anchor[:, :-1],
                           ca.repmat(reg_w, 1, n))
    f = (ca.sum2(cost) + ca.sumsqr(xs[:, 0] - ends[0:2]) + ca.sumsqr(xs[:, n] - ends[2:4])
         + reg_w * ca.sumsqr(xs[:, n] - anchor[:, n])) / f_ref
    g = [ca.vec(xs[:, 1:] - xs[:, :-1] - arc_chord.map(n)(th[:-1].T, th[1:].T, l.T))]
    if bounded:
        dth = th[1:] - th[:-1]
        g += [kappa * l - dth, kappa * l + dth]
    w = ca.vertcat(th, l, ca.vec(xs), ca.vec(us))
    par = ca.vertcat(ca.vec(qs_), ca.vec(anchor), ends, kappa, f_ref, reg_w)
    nlp = {"x": w, "p": par, "f": f, "g": ca.vertcat(*g)}
    return ca.nlpsol(f"rodopt_fit_refine_{n}_{m}_{int(bounded)}", "ipopt", nlp,
                     _ipopt_options(ipopt_items, _REFINE_IPOPT))


def _items(options):
    return tuple(sorted((str(k), v) for k, v in dict(options or {}).items()))


def _run(solver, what, **kwargs):
    t0 = time.perf_counter()
    sol = solver(**kwargs)
    elapsed = time.perf_counter() - t0
    st = solver.stats()
    stats = {"solver": "ipopt", "status": st.get("return_status", "unknown"),
             "success": bool(st.get("success", False)), "iterations": int(st.get("iter_count", -1)),
             "solve_time": elapsed}
    if not stats["success"]:
        raise SolverError(f"{what}: IPOPT did not converge (status {stats['status']!r} after "
                          f"{stats['iterations']} iterations); no result is returned", stats)
    return np.asarray(sol["x"]).ravel(), stats


def solve_bounded_linear(gates, chords, lower, lengths0, *, ipopt=None):
    """Least-squares fit of lengths with fixed arc directions and ``l >= lower``.

    Parameters
    ----------
    gates : ndarray, shape (N+1, 2)
    chords : ndarray, shape (N, 2)
        ``c_i = R(theta_i) E1(Delta_i)``, the chord of arc ``i`` per unit length.
    lower : ndarray, shape (N,)
        Positive lower bounds on the lengths.
    lengths0 : ndarray, shape (N,)
        Initial guess (clipped to the bounds).
    ipopt : dict, optional
        IPOPT options overriding :data:`DEFAULT_IPOPT` (copied, never mutated).

    Returns
    -------
    origin : ndarray, shape (2,)
    lengths : ndarray, shape (N,)
    stats : dict
        ``solver``, ``status``, ``success``, ``iterations``, ``solve_time``, ``build_time``.

    Raises
    ------
    SolverError
        IPOPT did not converge.
    """
    n = chords.shape[0]
    t0 = time.perf_counter()
    solver = _linear_solver(n, _items(ipopt))
    build = time.perf_counter() - t0
    centre = gates.mean(axis=0)
    scale = float(np.abs(gates - centre).max()) or 1.0
    p = (gates - centre) / scale
    lb = lower / scale
    l0 = np.maximum(lengths0 / scale, lb * (1 + 1e-6) + 1e-12)
    x0 = np.zeros((n + 1, 2))
    np.cumsum(l0[:, None] * chords, axis=0, out=x0[1:])
    x0 += (p - x0).mean(axis=0)              # best start point for these lengths
    f_ref = 1.0
    w0 = np.concatenate((x0.ravel(order="F"), l0))
    par = np.concatenate((chords.ravel(order="F"), p.ravel(order="F"), [f_ref]))
    lbx = np.concatenate((np.full(2 * n + 2, -np.inf), lb))
    w, stats = _run(solver, "nlp fit", x0=w0, p=par, lbx=lbx, ubx=np.inf, lbg=0.0, ubg=0.0)
    stats["build_time"] = build
    xs = w[:2 * n + 2].reshape((n + 1, 2), order="F")
    lengths = np.maximum(w[2 * n + 2:], lb) * scale
    return xs[0] * scale + centre, lengths, stats


def solve_refinement(samples, ends, angles0, lengths0, origin0, footpoints0, lower, *,
                     max_curvature=None, regularisation=1e-6, ipopt=None):
    """Float tangents, lengths and nodes to minimise the squared distance to the sketch.

    Parameters
    ----------
    samples : ndarray, shape (N, m, 2)
        Sketch points; row ``i`` belongs to arc ``i``.
    ends : ndarray, shape (2, 2)
        First and last sketch points.
    angles0 : ndarray, shape (N+1,)
        Initial node tangent angles (unwrapped).
    lengths0 : ndarray, shape (N,)
    origin0 : ndarray, shape (2,)
    footpoints0 : ndarray, shape (N, m)
        Initial footpoint fractions in [0, 1].
    lower : ndarray, shape (N,)
        Positive lower bounds on the lengths.
    max_curvature : float, optional
        Bound on ``|Delta_i| / l_i``.
    regularisation : float
        Weight of ``|x_i - x_i^0|^2`` (nodes tied to their start), which only
        removes the flat directions of nodes sliding along straight stretches.
    ipopt : dict, optional

    Returns
    -------
    angles : ndarray, shape (N+1,)
    lengths : ndarray, shape (N,)
    origin : ndarray, shape (2,)
    stats : dict

    Raises
    ------
    SolverError
        IPOPT did not converge.
    """
    n, m, _ = samples.shape
    bounded = max_curvature is not None
    t0 = time.perf_counter()
    solver = _refine_solver(n, m, bounded, _items(ipopt))
    build = time.perf_counter() - t0
    centre = samples.reshape(-1, 2).mean(axis=0)
    scale = float(np.abs(samples.reshape(-1, 2) - centre).max()) or 1.0
    q = (samples - centre) / scale
    e = (ends - centre) / scale
    lb = lower / scale
    l0 = np.maximum(lengths0 / scale, lb * (1 + 1e-6) + 1e-12)
    dth = np.diff(angles0)
    (p0, q0), = rotated_moments(angles0[:-1], dth, 0)
    x0 = np.empty((n + 1, 2))
    x0[0] = (origin0 - centre) / scale
    np.cumsum(np.column_stack((l0 * q0, l0 * p0)), axis=0, out=x0[1:])
    x0[1:] += x0[0]
    f_ref = 1.0
    kappa = max_curvature * scale if bounded else 0.0
    # node layout (2, N+1): x_i in column i; samples (m, 2N): arc i in columns 2i, 2i+1
    w0 = np.concatenate((angles0, l0, x0.T.ravel(order="F"), footpoints0.T.ravel(order="F")))
    qmat = np.empty((m, 2 * n))
    qmat[:, 0::2] = q[..., 0].T
    qmat[:, 1::2] = q[..., 1].T
    par = np.concatenate((qmat.ravel(order="F"), x0.T.ravel(order="F"), e.ravel(),
                          [kappa, f_ref, regularisation]))
    nv = w0.size
    lbx = np.full(nv, -np.inf)
    ubx = np.full(nv, np.inf)
    lbx[n + 1:2 * n + 1] = lb
    lbx[-n * m:] = 0.0
    ubx[-n * m:] = 1.0
    ng = 4 * n if bounded else 2 * n
    ubg = np.zeros(ng)
    if bounded:
        ubg[2 * n:] = np.inf
    w, stats = _run(solver, "refine fit", x0=w0, p=par, lbx=lbx, ubx=ubx, lbg=np.zeros(ng), ubg=ubg)
    stats["build_time"] = build
    angles = w[:n + 1]
    lengths = np.maximum(w[n + 1:2 * n + 1], lb)
    xs = w[2 * n + 1:2 * n + 1 + 2 * (n + 1)].reshape((2, n + 1), order="F")
    return angles, lengths * scale, xs[:, 0] * scale + centre, stats


def clear_cache():
    """Drop the compiled fit solvers; returns how many were dropped."""
    dropped = _linear_solver.cache_info().currsize + _refine_solver.cache_info().currsize
    _linear_solver.cache_clear()
    _refine_solver.cache_clear()
    return dropped
