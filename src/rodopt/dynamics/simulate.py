"""``simulate``: the rod held, pulled, shaken or released, in time."""

import math
import time

import numpy as np

from .. import _validate as V
from ..errors import InputError, SolverError
from ..geometry import ArcSpline
from ..material import check_material
from .model import Layout, energy_function, momentum_function, reduced_rates, step_function
from .modes import _local_mass, _node_jacobian
from .trajectory import Trajectory

__all__ = ["simulate", "reference_frequency", "default_step", "INTEGRATORS", "MAX_STEPS", "STEPS_PER_PERIOD"]

#: Integrators offered (see :mod:`rodopt.dynamics.model`).
INTEGRATORS = ("midpoint",)
#: Default time steps per reference period ``2 pi / reference_frequency``.
STEPS_PER_PERIOD = 50
#: Most time steps one call may take.
MAX_STEPS = 2_000_000
# A step whose Newton fails is split in two, at most this many times.
_MAX_SPLITS = 8
# omega_1^2 of the clamped-free beam (1.8751^4 EI / rhoS L^4) and of the
# hanging heavy chain ((j_01 / 2)^2 g / L).
_BEAM, _CHAIN = 1.8751040687119611 ** 4, (2.404825557695773 / 2.0) ** 2


def reference_frequency(length, material):
    """Southwell's estimate of the first natural frequency of the clamped rod (rad/s).

    ``omega_ref^2 = 1.8751^4 EI / (rhoS L^4) + (j_01/2)^2 g / L``: the
    clamped-free beam's first frequency without gravity plus the hanging
    chain's without stiffness. It sets the default step and the damping
    scale; it is not the rod's exact frequency (see
    :func:`rodopt.dynamics.natural_frequencies`).
    """
    return math.sqrt(_BEAM * material.EI / (material.rhoS * length**4) + _CHAIN * material.g / length)


def default_step(lengths, material, force=0.0):
    """The default time step (s): ``T_ref / STEPS_PER_PERIOD``, and at most half the
    time a tension wave takes to cross the shortest arc.

    The chord constraints' forces act at the step's start (a variational,
    symplectic scheme), which makes the tension's geometric stiffness
    explicit: stable for ``h < 2 l / c`` with the wave speed ``c =
    sqrt(tension / rhoS)``, the tension being at most the weight ``q L`` plus a
    tip force.
    """
    L = float(np.sum(lengths))
    period = 2.0 * math.pi / reference_frequency(L, material)
    wave = math.sqrt(material.g * L + force / material.rhoS)
    cfl = 0.2 * float(np.min(lengths)) / wave if wave > 0 else math.inf
    return min(period / STEPS_PER_PERIOD, cfl)


def _rod(rod, rest_curvatures, material, theta0, origin, start):
    """Lengths, k0, material, clamp and starting shape from either call form."""
    from ..statics.inverse import InverseResult

    if isinstance(rod, InverseResult):
        if rest_curvatures is not None or material is not None:
            raise InputError("simulate: give an InverseResult alone, or lengths, rest_curvatures "
                             "and material; got an InverseResult and more")
        eq = rod.equilibrium
        return (eq.lengths.copy(), rod.rest_curvatures.copy(), rod.material, eq.theta0,
                eq.origin.copy(), start if start is not None else eq)
    if rest_curvatures is None or material is None:
        raise InputError("simulate: expected lengths, rest_curvatures and material (or an "
                         "InverseResult)")
    lengths = V.real_array("lengths", rod, min_size=1, positive=True)
    k0 = V.real_array("rest_curvatures", rest_curvatures, shape=(lengths.size,))
    theta0 = V.real_scalar("theta0", theta0)
    origin = V.point2("origin", origin)
    if start is None:
        start = ArcSpline(lengths, k0, theta0, origin)
    return lengths, k0, material, theta0, origin, start


def _check_start(start, lengths, theta0, origin):
    if not isinstance(start, ArcSpline):
        raise InputError(f"start: expected an ArcSpline, got {type(start).__name__}")
    n, L = lengths.size, float(np.sum(lengths))
    if start.n_segments != n or not np.allclose(start.lengths, lengths, rtol=1e-12, atol=0):
        raise InputError(f"start: expected an ArcSpline with the rod's {n} arc lengths, got {start!r}")
    if abs(start.theta0 - theta0) > 1e-12 * (1 + abs(theta0)):
        raise InputError(f"start: expected the clamp angle theta0 = {theta0}, got {start.theta0}")
    if np.max(np.abs(start.origin - origin)) > 1e-12 * L + 1e-300:
        raise InputError(f"start: expected the clamp at origin {tuple(origin)}, got {tuple(start.origin)}")


class _Clamp:
    """The clamp's position and angle at any time: fixed, or prescribed."""

    def __init__(self, motion, theta0, origin, length):
        self.motion, self.theta0, self.origin = motion, theta0, origin
        if motion is not None:
            if not callable(motion):
                raise InputError(f"base_motion: expected a function of time returning "
                                 f"(x, y, angle), got {V.short(motion)}")
            x, y, a = self(0.0)
            if max(abs(x - origin[0]), abs(y - origin[1])) > 1e-9 * length or \
                    abs(a - theta0) > 1e-9:
                raise InputError(f"base_motion: at t = 0 expected the clamp (x, y, angle) = "
                                 f"({origin[0]}, {origin[1]}, {theta0}), got ({x}, {y}, {a})")

    def __call__(self, t):
        if self.motion is None:
            return self.origin[0], self.origin[1], self.theta0
        try:
            value = self.motion(t)
            out = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"base_motion({t:g}): expected (x, y, angle), got an error: {exc}") from None
        if out.shape != (3,) or not np.all(np.isfinite(out)):
            raise InputError(f"base_motion({t:g}): expected three finite numbers (x, y, angle), "
                             f"got {V.short(value)}")
        return float(out[0]), float(out[1]), float(out[2])


def simulate(rod, rest_curvatures=None, material=None, *, theta0=0.0, origin=(0.0, 0.0),
             start=None, velocity=None, duration, dt=None, damping=0.0, tip_force=None,
             force_until=None, base_motion=None, integrator="midpoint", progress=None):
    """Simulate the rod's motion under gravity from a starting shape.

    The same discrete model as statics: the super-circle clamped at its first
    node, exactly the potential ``E_p`` of :mod:`rodopt.energy` (an
    inverse-statics result is an exact equilibrium), and the exact kinetic
    energy of the arcs (consistent mass, :mod:`rodopt.dynamics.kinetic`).
    Time stepping is the midpoint variational integrator in local
    coordinates with Newton on a banded matrix (:mod:`rodopt.dynamics.model`):
    second order, symplectic, no numerical dissipation.

    Parameters
    ----------
    rod : array_like, shape (N,), or InverseResult
        Arc lengths (m); or an inverse-statics result, whose lengths, rest
        curvatures, material and clamp are used and whose equilibrium is the
        default start.
    rest_curvatures : array_like, shape (N,)
        Rest curvatures (1/m); not with an InverseResult.
    material : Material
        ``EI`` and ``rhoS > 0``; not with an InverseResult.
    theta0, origin : float, (2,)
        The clamp (rad, m) at ``t = 0``.
    start : ArcSpline, optional
        Starting shape, with the rod's lengths and clamp; default the rest
        shape (or the InverseResult's equilibrium).
    velocity : array_like, shape (N,), optional
        Starting node-angle rates ``dtheta_i/dt``, i = 1..N (rad/s); default 0.
    duration : float
        Simulated time (s), positive.
    dt : float, optional
        Time step (s); default ``T_ref / STEPS_PER_PERIOD`` with ``T_ref =
        2 pi / reference_frequency(L, material)``, shortened so the steps divide
        ``duration``. A step whose Newton iteration fails is split in halves
        (up to 8 times; counted in ``stats["substeps"]``).
    damping : float
        Dimensionless damping ratio ``zeta >= 0`` (0: none). The rod moves in
        still air with drag ``-c rhoS v`` on every element, ``c = 2 zeta
        omega_ref``; every mode then decays at least as ``exp(-c t / 2)``, and
        the reference mode is critically damped at ``zeta = 1``.
    tip_force : array_like, shape (2,), optional
        Constant force on the free end (N) until ``force_until``.
    force_until : float, optional
        Time (s) the tip force stops; default: it acts throughout.
    base_motion : callable, optional
        ``f(t) -> (x, y, angle)``: a prescribed clamp trajectory (m, m, rad)
        that must start at ``(origin, theta0)``; a head shake for hair.
    integrator : {"midpoint"}
    progress : callable, optional
        Called as ``progress(fraction, t)`` about every 2 % of the run.

    Returns
    -------
    Trajectory

    Raises
    ------
    InputError
        Bad input, named with its value.
    SolverError
        A step whose Newton iteration fails even after splitting (the
        motion is too violent for ``dt``): nothing is returned.
    """
    tic = time.perf_counter()
    lengths, k0, material, theta0, origin, start = _rod(rod, rest_curvatures, material,
                                                        theta0, origin, start)
    check_material(material, context="simulate")
    if material.rhoS <= 0:
        raise InputError(f"material.rhoS: dynamics needs a positive mass per length, got {material.rhoS}")
    _check_start(start, lengths, theta0, origin)
    n, L = lengths.size, float(np.sum(lengths))
    V.scales(lengths, material.EI, material.q)
    V.choice("integrator", integrator, INTEGRATORS)
    duration = V.real_scalar("duration", duration, positive=True)
    omega = reference_frequency(L, material)
    period = 2.0 * math.pi / omega
    force = np.zeros(2) if tip_force is None else V.point2("tip_force", tip_force)
    force_scale = float(np.hypot(*force))
    if dt is None:
        steps = max(1, math.ceil(duration / default_step(lengths, material, force_scale)))
    else:
        dt = V.real_scalar("dt", dt, positive=True)
        if dt > duration:
            raise InputError(f"dt: expected at most the duration {duration:g} s, got {dt:g}")
        steps = max(1, round(duration / dt))
    if steps > MAX_STEPS:
        raise InputError(f"dt: {duration:g} s in steps of {duration / steps:g} s is {steps} steps; "
                         f"at most {MAX_STEPS}")
    h = duration / steps
    zeta = V.real_scalar("damping", damping, nonnegative=True)
    if force_until is not None:
        if tip_force is None:
            raise InputError(f"force_until: given ({force_until}) without a tip_force")
        force_until = V.real_scalar("force_until", force_until, nonnegative=True)
    until = math.inf if force_until is None else force_until
    clamp = _Clamp(base_motion, theta0, origin, L)
    if velocity is None:
        rates = np.zeros(n)
    else:
        rates = V.real_array("velocity", velocity, shape=(n,))
    c = 2.0 * zeta * omega

    build = time.perf_counter()
    step = step_function(n)
    momentum = momentum_function(n)
    _local_mass(n), energy_function(n)
    build = time.perf_counter() - build

    lay = Layout(n)
    base = np.r_[lengths, k0, material.EI, material.rhoS, material.q, 0.0,
                 np.zeros(8), c]
    nodes = start.nodes()
    angles0 = start.angles()
    x = np.r_[angles0[1:], nodes[1:-1, 0], nodes[1:-1, 1]]

    def data(t0, dt_, f):
        P = base.copy()
        x0_, y0_, a0_ = clamp(t0)
        x1_, y1_, a1_ = clamp(t0 + dt_)
        P[2 * n + 3:2 * n + 12] = (dt_, a0_, a1_, x0_, y0_, x1_, y1_, f[0], f[1])
        return P

    # starting momentum: the clamp's velocity over the first step
    P0 = data(0.0, h, force)
    bx0, by0, a_0 = clamp(0.0)
    bx1, by1, a_1 = clamp(h)
    vx, vy = reduced_rates(lengths, angles0, np.r_[(a_1 - a_0) / h, rates],
                           ((bx1 - bx0) / h, (by1 - by0) / h))
    xdot = np.r_[rates, vx, vy]
    p = _vec(momentum(x, xdot, P0, a_0, (a_1 - a_0) / h, (bx0, by0), ((bx1 - bx0) / h, (by1 - by0) / h)))
    w = np.zeros(lay.size)
    w[lay.theta] = x[:n]
    w[lay.zx], w[lay.zy] = x[n:2 * n - 1] / L, x[2 * n - 1:] / L
    w_prev = w.copy()

    xs = np.empty((steps + 1, x.size))
    ps = np.empty((steps + 1, x.size))
    xs[0], ps[0] = x, p
    counts = {"substeps": 0}
    next_report = 0.02

    def advance(x, p, w_guess, t0, dt_, depth):
        f = force if t0 + 0.5 * dt_ < until else np.zeros(2)
        try:
            x1, p1, w1 = step(w_guess, x, p, data(t0, dt_, f))
        except RuntimeError as exc:
            if depth >= _MAX_SPLITS:
                raise SolverError(
                    f"simulate: Newton did not converge in the step at t = {t0:.6g} s even with "
                    f"dt = {dt_:.3g} s (split {depth} times): the motion is too violent for the "
                    f"time step; reduce dt (now {h:.3g} s) or add damping") from exc
            counts["substeps"] += 1
            half = 0.5 * dt_
            xm, pm, wm = advance(x, p, w_guess, t0, half, depth + 1)
            return advance(xm, pm, wm, t0 + half, half, depth + 1)
        x1, p1, w1 = _vec(x1), _vec(p1), _vec(w1)
        if not (np.all(np.isfinite(x1)) and np.all(np.isfinite(p1))):
            raise SolverError(f"simulate: the step at t = {t0:.6g} s gave non-finite values")
        return x1, p1, w1

    solve = time.perf_counter()
    for k in range(steps):
        guess = 2.0 * w - w_prev
        x, p, w_new = advance(x, p, guess, k * h, h, 0)
        w_prev, w = w, w_new
        xs[k + 1], ps[k + 1] = x, p
        if progress is not None and (k + 1) / steps >= next_report:
            progress((k + 1) / steps, (k + 1) * h)
            next_report += 0.02
    solve = time.perf_counter() - solve

    t = h * np.arange(steps + 1)
    clamps = np.array([clamp(tk) for tk in t])
    frames = time.perf_counter()
    rates_out, kinetic, potential = _frames(xs, ps, base, t, clamps, h, lengths, clamps[0, 1])
    frames = time.perf_counter() - frames
    angles = np.column_stack((clamps[:, 2], xs[:, :n]))
    stats = {"method": "dynamics", "solver": "midpoint-variational", "status": "completed",
             "success": True, "iterations": steps, "build_time": build, "solve_time": solve,
             "wall_time": time.perf_counter() - tic, "frames_time": frames, "dt": h, "substeps": counts["substeps"],
             "damping_rate": c, "reference_period": period, "integrator": integrator}
    return Trajectory(t=t, angles=angles, rates=rates_out, origin=clamps[:, :2], lengths=lengths,
                      rest_curvatures=k0, material=material, kinetic=kinetic,
                      potential=potential, stats=stats)


def _frames(xs, ps, base, t, clamps, h, lengths, y_start):
    """Rates and energies of every frame.

    The Legendre transform on the constraint manifold in reduced form:
    with ``A = dx/dq`` (the local coordinates' sensitivity to the node angles)
    and ``e`` the inner nodes' velocity due to the clamp alone, the node-angle
    rates solve ``(A^T M_x A) v = A^T (p - M_x e - p_clamp)``; the clamp's own
    rates come from central differences of the prescribed motion.
    """
    n = lengths.size
    count = t.size
    adot = np.gradient(clamps[:, 2], h) if count > 1 else np.zeros(1)
    bdot = np.gradient(clamps[:, :2], h, axis=0) if count > 1 else np.zeros((1, 2))
    mass, momentum, energies = _local_mass(n), momentum_function(n), energy_function(n)
    rates = np.empty((count, n + 1))
    kinetic, potential = np.empty(count), np.empty(count)
    A = np.zeros((xs.shape[1], n))
    A[:n] = np.eye(n)
    for k in range(count):
        x, a, b = xs[k], clamps[k, 2], clamps[k, :2]
        angles = np.r_[a, x[:n]]
        if n > 1:
            A[n:2 * n - 1], A[2 * n - 1:] = _node_jacobian(lengths, angles)
        ex, ey = reduced_rates(lengths, angles, np.r_[adot[k], np.zeros(n)], bdot[k])
        e = np.r_[np.zeros(n), ex, ey]
        Mx = np.asarray(mass(x, base, a).full())
        p_clamp = _vec(momentum(x, np.zeros(x.size), base, a, adot[k], b, bdot[k]))
        v = np.linalg.solve(A.T @ Mx @ A, A.T @ (ps[k] - Mx @ e - p_clamp))
        rates[k] = np.r_[adot[k], v]
        T, Vp = energies(x, A @ v + e, base, a, adot[k], b, bdot[k], y_start)
        kinetic[k], potential[k] = float(T), float(Vp)
    return rates, kinetic, potential


def _vec(value):
    return np.asarray(value, dtype=float).ravel()
