"""``simulate``: the rod held, pulled, shaken or released, in time."""

import functools
import math
import time

import numpy as np

from .. import _validate as V
from ..errors import InputError, SolverError
from ..geometry import ArcSpline, chords
from ..material import check_material
from ..energy import hessian_angles, potential_angles
from ..tridiagonal import to_dense
from .kinetic import kinetic_energy
from .modes import build_mass, reduced_mass
from .reduced import SCHEMES, momentum, step_residual
from .trajectory import Trajectory

__all__ = ["simulate", "reference_frequency", "default_step", "INTEGRATORS", "MAX_STEPS", "STEPS_PER_PERIOD"]

#: Integrators offered (see :mod:`rodopt.dynamics.reduced`).
INTEGRATORS = tuple(SCHEMES)
#: Default time steps per reference period ``2 pi / reference_frequency``.
STEPS_PER_PERIOD = 50
#: Most time steps one call may take.
MAX_STEPS = 2_000_000
# A step whose Newton fails is split in two, at most this many times.
_MAX_SPLITS = 8
# Newton on the step residual: iterations, and the step (rad) that ends it.
_NEWTON_ITER, _NEWTON_TOL = 40, 1e-12
# A step (still clamp) may gain at most this fraction of its kinetic energy
# beyond the tip force's work; more is the midpoint rule's nonlinear
# instability, and the step is split.
_ENERGY_GUARD = 1e-3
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


def default_step(lengths, material):
    """The default time step (s): ``T_ref / STEPS_PER_PERIOD``, ``T_ref = 2 pi / omega_ref``.

    At 50 steps a period the midpoint rule's phase error in the reference mode
    is ``(2 pi / 50)^2 / 24``, about 7e-4 (measured energy error of a
    first-mode swing: 1.3e-4 of its energy, tests/test_dynamics.py).
    """
    L = float(np.sum(lengths))
    return 2.0 * math.pi / reference_frequency(L, material) / STEPS_PER_PERIOD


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
    Time stepping (:mod:`rodopt.dynamics.reduced`) is in the node angles, by
    default the midpoint variational integrator (second order, symplectic),
    Newton on the residual with the matrix ``M/h + h H/4`` (consistent mass
    matrix, tridiagonal Hessian).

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
    integrator : {"midpoint", "euler"}
        ``"midpoint"``: the midpoint variational integrator (symplectic, second
        order, energy bounded; stiff modes a sudden start excites keep ringing
        whatever the damping). ``"euler"``: implicit Euler, first order and
        L-stable, for letting a rod settle.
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
    if dt is None:
        steps = max(1, math.ceil(duration / default_step(lengths, material)))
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
    residual = step_residual(n)
    spd_inverse, spd_solve = _symmetric_solvers(n)
    scheme = SCHEMES[integrator]
    mom = momentum(n)
    build_mass(n)
    build = time.perf_counter() - build

    base = np.r_[lengths, k0, material.EI, material.rhoS, material.q, 0.0, np.zeros(8), c]

    def data(t0, dt_, f):
        P = base.copy()
        x0_, y0_, a0_ = clamp(t0)
        x1_, y1_, a1_ = clamp(t0 + dt_)
        P[2 * n + 3:2 * n + 12] = (dt_, a0_, a1_, x0_, y0_, x1_, y1_, f[0], f[1])
        return P

    # starting momentum, with the clamp's velocity over the first step
    bx0, by0, a_0 = clamp(0.0)
    bx1, by1, a_1 = clamp(h)
    q = start.angles()[1:].copy()
    p = _vec(mom(np.r_[a_0, q], (a_1 - a_0) / h, rates, ((bx1 - bx0) / h, (by1 - by0) / h),
                 lengths, material.rhoS))
    qs = np.empty((steps + 1, n))
    ps = np.empty((steps + 1, n))
    qs[0], ps[0] = q, p
    counts = {"substeps": 0, "newton": 0, "energy_splits": 0}
    next_report = 0.02

    def force_at(t0, dt_):
        """The tip force over the step from ``t0``: on while its midpoint is before ``until``."""
        return force if t0 + 0.5 * dt_ < until else np.zeros(2)

    def newton(q0, p0, guess, t0, dt_):
        """The root q1 of the step residual, or None if Newton stalls."""
        P = data(t0, dt_, force_at(t0, dt_))
        q1 = guess.copy()
        gamma, A, _ = scheme
        for it in range(_NEWTON_ITER):
            if it in (0, _NEWTON_ITER // 3):
                # one inverse a step, then products: one LAPACK call instead of one an
                # iteration (small threaded solves are slow on a busy machine)
                J_inv = _dense(spd_inverse(_newton_matrix(
                    lengths, P[2 * n + 3:2 * n + 6], (1 - gamma) * q0 + gamma * q1, material, c,
                    dt_, gamma, A)))
            R, p1 = residual(q1, q0, p0, P, scheme)
            dq = J_inv @ _vec(R)
            if not np.all(np.isfinite(dq)):
                return None
            q1 += dq
            counts["newton"] += 1
            if np.max(np.abs(dq)) <= _NEWTON_TOL * (1.0 + np.max(np.abs(q1))):
                # p1 of the last iterate: off by dp1/dq1 dq, below rounding of p1
                return q1, _vec(p1)
        return None

    guarded = base_motion is None
    scale = material.q * L * L + material.EI / L

    def energy_of(q_, p_):
        """Energy and tip of a state with a still clamp (the midpoint rule's guard)."""
        angles = np.r_[theta0, q_]
        v = _vec(spd_solve(reduced_mass(lengths, angles, material.rhoS), p_))
        T = 0.5 * float(v @ p_)
        V = potential_angles(lengths, angles, k0, material.EI, material.q)
        return T, T + V, np.sum(chords(lengths, angles), axis=0), v

    def advance(state, guess, t0, dt_, depth):
        q0, p0, T0, E0, tip0, _ = state
        out = newton(q0, p0, guess, t0, dt_)
        reason = "Newton did not converge"
        if out is not None:
            if not guarded:
                return out + (None, None, None, None)
            T1, E1, tip1, v1 = energy_of(*out)
            f = force_at(t0, dt_)
            # with no clamp motion the energy can only grow by the tip force's work: the
            # midpoint rule's nonlinear instability (violent motion, omega h large) shows
            # as energy from nowhere, so such a step is split
            gain = E1 - E0 - float(f @ (tip1 - tip0))
            if gain <= _ENERGY_GUARD * (T0 + T1) + 1e-12 * scale:
                return out + (T1, E1, tip1, v1)
            reason = f"the step gained energy ({gain:.3g} J from nowhere)"
            counts["energy_splits"] += 1
        if depth >= _MAX_SPLITS:
            raise SolverError(
                f"simulate: {reason} in the step at t = {t0:.6g} s even with dt = {dt_:.3g} s "
                f"(split {depth} times): the motion is too violent for the time step; "
                f"reduce dt (now {h:.3g} s) or add damping")
        counts["substeps"] += 1
        half = 0.5 * dt_
        mid = advance(state, q0, t0, half, depth + 1)
        return advance(mid, 2.0 * mid[0] - q0, t0 + half, half, depth + 1)

    solve = time.perf_counter()
    q_prev = q_prev2 = q.copy()
    state = (q, p) + (energy_of(q, p) if guarded else (None, None, None, None))
    # with a still clamp the guard's energies are the frames' (same formulas)
    kept = [state] if guarded else None
    for k in range(steps):
        # quadratic extrapolation of the last three steps (linear on the second)
        guess = (3.0 * (q - q_prev) + q_prev2 if k > 1 else 2.0 * q - q_prev if k else q.copy())
        state = advance(state, guess, k * h, h, 0)
        q_prev2, q_prev, q, p = q_prev, q, state[0], state[1]
        qs[k + 1], ps[k + 1] = q, p
        if guarded:
            kept.append(state)
        if progress is not None and (k + 1) / steps >= next_report:
            progress((k + 1) / steps, (k + 1) * h)
            next_report += 0.02
    solve = time.perf_counter() - solve

    frames = time.perf_counter()
    t = h * np.arange(steps + 1)
    clamps = np.array([clamp(tk) for tk in t])
    if guarded:
        rates_out = np.column_stack((np.zeros(steps + 1), [st[5] for st in kept]))
        kinetic = np.array([st[2] for st in kept])
        potential = np.array([st[3] - st[2] for st in kept])
    else:
        rates_out, kinetic, potential = _frames(qs, ps, t, clamps, h, lengths, k0, material, mom,
                                                spd_solve)
    frames = time.perf_counter() - frames
    angles = np.column_stack((clamps[:, 2], qs))
    stats = {"method": "dynamics", "solver": "midpoint-variational", "status": "completed",
             "success": True, "iterations": steps, "build_time": build, "solve_time": solve,
             "wall_time": time.perf_counter() - tic, "frames_time": frames, "dt": h,
             "substeps": counts["substeps"], "energy_splits": counts["energy_splits"],
             "newton_iterations": counts["newton"],
             "damping_rate": c, "reference_period": period, "integrator": integrator}
    return Trajectory(t=t, angles=angles, rates=rates_out, origin=clamps[:, :2], lengths=lengths,
                      rest_curvatures=k0, material=material, kinetic=kinetic,
                      potential=potential, stats=stats)


@functools.lru_cache(maxsize=16)
def _symmetric_solvers(n):
    """Compiled ``A -> A^{-1}`` and ``(A, b) -> A^{-1} b`` for symmetric ``n x n`` matrices.

    CasADi's LDL^T, single-threaded: numpy's threaded LAPACK called between
    CasADi evaluations waits for its sleeping threads, 20 ms a call at N = 100
    on a loaded 2-core machine (0.5 ms back to back).
    """
    import casadi

    A, b = casadi.MX.sym("A", n, n), casadi.MX.sym("b", n)
    return (casadi.Function("spd_inverse", [A], [casadi.solve(A, casadi.DM.eye(n), "ldl")]),
            casadi.Function("spd_solve", [A, b], [casadi.solve(A, b, "ldl")]))


def _dense(value):
    return np.asarray(value, dtype=float)


def _newton_matrix(lengths, clamp_data, qm, material, c, h, gamma, A):
    """``-dR/dq1`` without its O(h |v|) terms: ``(1 + c h A)/h M + h A gamma H``."""
    a = (1 - gamma) * clamp_data[1] + gamma * clamp_data[2]
    angles = np.r_[a, qm]
    M = reduced_mass(lengths, angles, material.rhoS)
    diag, off = hessian_angles(lengths, angles, material.EI, material.q)
    return (1.0 + c * h * A) / h * M + h * A * gamma * to_dense(diag, off)


def _frames(qs, ps, t, clamps, h, lengths, k0, material, mom, spd_solve):
    """Rates and energies of every frame.

    Rates from the momentum, ``v = M^{-1} (p - dT/dv|_{v=0})`` (the clamp's own
    rates by central differences of the prescribed motion); ``E_p`` measures
    the weight from the clamp's height at ``t = 0``.
    """
    n, count = lengths.size, t.size
    adot = np.gradient(clamps[:, 2], h) if count > 1 else np.zeros(1)
    bdot = np.gradient(clamps[:, :2], h, axis=0) if count > 1 else np.zeros((1, 2))
    rates = np.empty((count, n + 1))
    kinetic, potential = np.empty(count), np.empty(count)
    L = float(np.sum(lengths))
    for k in range(count):
        angles = np.r_[clamps[k, 2], qs[k]]
        M = reduced_mass(lengths, angles, material.rhoS)
        p_clamp = _vec(mom(angles, adot[k], np.zeros(n), bdot[k], lengths, material.rhoS))
        v = _vec(spd_solve(M, ps[k] - p_clamp))
        rates[k] = np.r_[adot[k], v]
        kinetic[k] = kinetic_energy(lengths, angles, rates[k], bdot[k], material.rhoS)
        potential[k] = (potential_angles(lengths, angles, k0, material.EI, material.q)
                        + material.q * L * (clamps[k, 1] - clamps[0, 1]))
    return rates, kinetic, potential


def _vec(value):
    return np.asarray(value, dtype=float).ravel()
