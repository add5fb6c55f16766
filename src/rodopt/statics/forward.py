r"""Forward statics: globalised Newton in node angles with tridiagonal systems.

Minimises ``E_p(theta_1..theta_N)`` (``theta_0`` clamped). Each iteration:

1. gradient ``g`` and tridiagonal Hessian ``H`` (:mod:`rodopt.energy`);
2. if ``H`` is not positive definite, the Levenberg shift ``H + tau EI K``
   (``K`` the elastic stiffness, positive definite) with ``tau`` raised until
   the ``LDL^T`` pivots are positive, so the step is a descent direction;
3. Armijo backtracking on ``E_p`` (with a rounding allowance once the
   gradient is at the noise level);
4. at a stationary point whose Hessian is indefinite (a saddle or maximum),
   a step along the negative-curvature direction ``v = L^{-T} e_j`` of the
   first negative pivot ``d_j`` (``v^T H v = d_j < 0``) and Newton continues.

Convergence: every arc's bending-moment imbalance ``|dE_p/dk_j| / l_j`` below
``tol`` times its scale ``q L^2 + EI (1/L + |k_j| + |k0_j|)`` (:func:`moment_scales`:
the size of the terms that cancel in it, so the test is attainable in float64
for drawn cusps too), and ``H`` positive definite.
Near a minimum (``H`` positive definite, residual below ``1e-6`` of the scale) the
energy changes by ``~residual^2 / H``, below its own rounding, so full Newton
steps are taken while they reduce the residual; when none does, the residual
is at the rounding floor of the problem's scale and N, and the point is
accepted if that floor is within the project's acceptance
(:data:`RESIDUAL_TOL`; ``info["floor"]`` is then True).
"""

import time
from dataclasses import dataclass, field

import numpy as np

from .. import _validate as V
from ..energy import (elastic_stiffness, gradient_angles, potential_angles,
                      terms_angles)
from ..tridiagonal import ldl_factor, ldl_solve, negative_direction
from ..errors import InputError, SolverError
from ..geometry import ArcSpline, node_angles
from ..material import check_material
from ..moments import rotated_moments

__all__ = ["forward_statics", "ForwardResult", "newton_statics", "moment_residual", "moment_scale",
           "moment_scales", "moments", "residual_ratio", "ratio_of_gradient",
           "check_equilibrium", "RESIDUAL_TOL"]


def moments(lengths, angles, rest_curvatures, EI, q):
    """Per-arc moment imbalance ``dE_p/dk_j / l_j`` (N m), shape (N,)."""
    grad = gradient_angles(lengths, angles, rest_curvatures, EI, q)
    return np.cumsum(grad[::-1])[::-1]


def moment_scales(lengths, angles, rest_curvatures, EI, q):
    """Per-arc moment scale ``q L^2 + EI (1/L + |k_j| + |k0_j|)`` (N m), shape (N,).

    The imbalance of arc j is ``EI (k_j - k0_j)`` plus the weight's moment, so
    float64 computes it to about ``eps`` times this scale: a drawn cusp (``|k|``
    of 1e8 1/m) carries a rounding floor far above ``eps (q L^2 + EI/L)``.
    """
    total = float(np.sum(lengths))
    k = np.diff(angles) / lengths
    return q * total**2 + EI * (1.0 / total + np.abs(k) + np.abs(rest_curvatures))


def residual_ratio(lengths, angles, rest_curvatures, EI, q):
    """``max_j |dE_p/dk_j / l_j| / scale_j``: the scale-aware equilibrium residual."""
    grad = gradient_angles(lengths, angles, rest_curvatures, EI, q)
    return ratio_of_gradient(grad, lengths, angles, rest_curvatures, EI, q)


def ratio_of_gradient(grad, lengths, angles, rest_curvatures, EI, q):
    """:func:`residual_ratio` from the node-angle gradient ``grad`` (N,) at hand."""
    m = np.abs(np.cumsum(grad[::-1])[::-1])
    return float(np.max(m / moment_scales(lengths, angles, rest_curvatures, EI, q)))


def moment_residual(lengths, angles, rest_curvatures, EI, q):
    """``max_j |dE_p/dk_j| / l_j``: the largest bending-moment imbalance (N m)."""
    return float(np.max(np.abs(moments(lengths, angles, rest_curvatures, EI, q))))


#: An equilibrium is accepted when every arc's moment imbalance is at most
#: ``RESIDUAL_TOL`` times its moment scale (:func:`moment_scales`).
RESIDUAL_TOL = 1e-8


def moment_scale(lengths, EI, q):
    """``sigma = q L^2 + EI / L`` (N m): the scale of bending moments."""
    total = float(np.sum(lengths))
    return q * total**2 + EI / total


def check_equilibrium(label, status, lengths, angles, rest_curvatures, EI, q, stats=None):
    """The one acceptance test of an equilibrium returned by a solver.

    Returns the moment residual (N m) when every arc's imbalance is at most
    :data:`RESIDUAL_TOL` times its moment scale; else raises SolverError
    naming ``label`` and the solver's ``status``.
    """
    m = np.abs(moments(lengths, angles, rest_curvatures, EI, q))
    res = float(np.max(m))
    ratio = float(np.max(m / moment_scales(lengths, angles, rest_curvatures, EI, q)))
    if not ratio <= RESIDUAL_TOL:
        raise SolverError(f"{label} reports {status} but the equilibrium residual max |dE_p/dk|/l "
                          f"is {res:.3g} N m ({ratio:.3g} of the moment scale q L^2 + "
                          f"EI (1/L + |k| + |k0|), > {RESIDUAL_TOL:g})",
                          dict(stats or {}, moment_residual=res))
    return res


def newton_statics(lengths, rest_curvatures, EI, q, angles, *, tol=1e-12, max_iter=200):
    """Stable equilibrium from the node angles ``angles`` (shape (N+1,)).

    Returns
    -------
    angles : ndarray, shape (N+1,)
    info : dict
        ``iterations``, ``moment_residual`` (N m), ``relative_residual``,
        ``shifts`` (iterations with a Levenberg shift), ``curvature_steps``
        (steps along negative curvature), ``saddle_escapes`` (those taken at a
        stationary point), ``floor`` (stopped at the rounding floor).

    Raises
    ------
    SolverError
        No convergence within ``max_iter`` iterations.
    """
    lengths = np.asarray(lengths, float)
    k0 = np.asarray(rest_curvatures, float)
    theta = np.array(angles, dtype=float)
    sigma = moment_scale(lengths, EI, q)
    k_diag, k_off = elastic_stiffness(lengths)
    tau_scale = EI + q * float(lengths.sum()) ** 3
    # steps are capped at 1 rad, or at the largest rest turning of an arc when the
    # rest shape itself turns more (soft rods: k0 l can be thousands of radians)
    cap = max(1.0, float(np.max(np.abs(k0 * lengths))))
    info = {"iterations": 0, "shifts": 0, "curvature_steps": 0, "saddle_escapes": 0,
            "floor": False}

    # the arcs' moments of the last point whose energy was evaluated: an accepted trial's
    # Newton step reuses them (one moment evaluation per point instead of two)
    last = {"theta": None, "moments": None}

    def energy(th):
        m = rotated_moments(th[:-1], np.diff(th), 3)
        last["theta"], last["moments"] = th, m
        return float(potential_angles(lengths, th, k0, EI, q, moments=m))

    def terms(th):
        m = last["moments"] if last["theta"] is th else None
        return terms_angles(lengths, th, k0, EI, q, moments=m)

    def allowance(e):
        return 64.0 * np.finfo(float).eps * (abs(e) + sigma * (1.0 + np.abs(theta).max()))

    e_cur = energy(theta)
    tau = 0.0
    ahead = None          # (theta, terms) of a full step taken in the quadratic regime
    for it in range(max_iter):
        _, grad, diag, off = ahead[1] if ahead is not None and ahead[0] is theta else terms(theta)
        ahead = None
        moments = np.abs(np.cumsum(grad[::-1])[::-1])
        res = float(np.max(moments))
        ratio = float(np.max(moments / moment_scales(lengths, theta, k0, EI, q)))
        d, m = ldl_factor(diag, off)
        pd = min(d) > 0.0
        info.update(iterations=it, moment_residual=res, relative_residual=ratio)
        if ratio <= tol and pd:
            return theta, info
        if pd:
            tau = 0.0
            step = ldl_solve(d, m, -grad)
            big = float(np.max(np.abs(step)))
            if big <= 1e-14 * (1.0 + np.abs(theta).max()) and ratio <= RESIDUAL_TOL:
                info["floor"] = True
                return theta, info  # Newton has stagnated at the rounding floor
            if ratio <= 1e-6 and big <= 1e-3:
                # quadratic regime at a minimum: there the energy changes by ~res^2/H,
                # below its own rounding, so the residual decides (full Newton step)
                trial = theta.copy()
                trial[1:] += step
                at_trial = terms_angles(lengths, trial, k0, EI, q)
                if ratio_of_gradient(at_trial[1], lengths, trial, k0, EI, q) < ratio:
                    theta, e_cur, ahead = trial, at_trial[0], (trial, at_trial)
                    continue
                if ratio <= RESIDUAL_TOL:
                    info["floor"] = True
                    return theta, info  # no step reduces the residual: its rounding floor
            moves = [_armijo(energy, theta, e_cur, grad, step, allowance(e_cur), cap)]
        else:
            # indefinite: the shifted Newton step and a step along negative curvature
            # (v^T H v = d_j < 0, from the first non-positive pivot) compete on energy
            j = next(i for i, v in enumerate(d) if not v > 0.0)
            v = negative_direction(d, m, j)
            v *= (0.1 if ratio <= 1e-6 else 0.5) / max(np.max(np.abs(v)), 1e-300)
            if float(grad @ v) > 0.0:
                v = -v
            if ratio <= 1e-6:
                # at a stationary point the gradient's sign is rounding noise: both sides,
                # the lower wins (a cubic term puts a shallow minimum beside a barely
                # unstable equilibrium on one side; the rod falls towards the other)
                moves = [_descend(energy, theta, e_cur, v), _descend(energy, theta, e_cur, -v)]
            else:
                moves = [_descend(energy, theta, e_cur, v) or _descend(energy, theta, e_cur, -v)]
            if ratio > 1e-6:
                tau = max(tau * 0.25, 1e-3 * tau_scale)
                while True:
                    ds, ms = ldl_factor(diag + tau * k_diag, off + tau * k_off)
                    if min(ds) > 0.0:
                        break
                    tau *= 4.0
                info["shifts"] += 1
                step = ldl_solve(ds, ms, -grad)
                moves.append(_armijo(energy, theta, e_cur, grad, step, allowance(e_cur), cap))
        moves = [mv for mv in moves if mv is not None]
        if not moves:
            if pd and ratio <= RESIDUAL_TOL:
                info["floor"] = True
                return theta, info  # at the rounding floor
            what = ("line search failed" if pd else
                    "stuck at a stationary point that is not a minimum (no descent direction)")
            raise SolverError(f"forward_statics: {what} (moment residual {res:.3g} N m)", info)
        e_new, theta_new, kind = min(moves, key=lambda mv: mv[0])
        if kind == "curvature":
            info["curvature_steps"] += 1
            if ratio <= 1e-6:
                info["saddle_escapes"] += 1
        theta, e_cur = theta_new, e_new
    raise SolverError(f"forward_statics: no convergence in {max_iter} iterations "
                      f"(moment residual {info.get('moment_residual', float('nan')):.3g} N m, "
                      f"{ratio:.3g} of its scale, tolerance {tol:.3g})", info)


def _armijo(energy, theta, e_cur, grad, step, allowance, cap=1.0):
    """Backtracking on ``E_p`` along a descent ``step`` (capped at ``cap`` rad): (E, theta, kind)."""
    big = float(np.max(np.abs(step)))
    if big > cap:
        step = step * (cap / big)
    slope = float(grad @ step)
    alpha = 1.0
    while alpha >= 1e-12:
        trial = theta.copy()
        trial[1:] += alpha * step
        e_try = energy(trial)
        if e_try <= e_cur + 1e-4 * alpha * slope + allowance:
            return e_try, trial, "newton"
        alpha *= 0.5
    return None


def _descend(energy, theta, e_cur, v):
    """The first of ``v, v/2, v/4, ...`` (20 halvings) that lowers ``E_p``: (E, theta, kind)."""
    for _ in range(20):
        trial = theta.copy()
        trial[1:] += v
        e_try = energy(trial)
        if e_try < e_cur:
            return e_try, trial, "curvature"
        v = 0.5 * v
    return None


def forward_statics(lengths, rest_curvatures, material, theta0=0.0, origin=(0.0, 0.0),
                    initial=None, *, tol=1e-12, max_iter=200, full_output=False):
    """The stable equilibrium reached from ``initial`` under gravity.

    Parameters
    ----------
    lengths : array_like, shape (N,)
        Arc lengths, positive.
    rest_curvatures : array_like, shape (N,)
        Rest curvatures ``k0`` (1/length).
    material : Material
        ``EI`` must be set.
    theta0 : float
        Clamp angle (radians).
    origin : array_like, shape (2,)
        Clamp position.
    initial : ArcSpline or array_like of shape (N,), optional
        Starting shape (an ArcSpline with the same lengths, or its curvatures);
        default the rest shape.
    tol : float
        Stop when every arc's ``|dE_p/dk_j|/l_j <= tol (q L^2 + EI (1/L + |k_j| + |k0_j|))``.
    max_iter : int
    full_output : bool
        Return a :class:`ForwardResult` (equilibrium and Newton statistics).

    Returns
    -------
    ArcSpline, or ForwardResult with ``full_output``.

    Raises
    ------
    InputError, SolverError
    """
    lengths = V.real_array("lengths", lengths, min_size=1, positive=True)
    n = lengths.size
    k0 = V.real_array("rest_curvatures", rest_curvatures, shape=(n,))
    check_material(material)
    theta0 = V.real_scalar("theta0", theta0)
    origin = V.point2("origin", origin)
    tol = V.real_scalar("tol", tol, positive=True)
    max_iter = V.integer("max_iter", max_iter, minimum=1)
    V.scales(lengths, material.EI, material.q)
    if initial is None:
        start = k0
    elif isinstance(initial, ArcSpline):
        if initial.n_segments != n or not np.allclose(initial.lengths, lengths, rtol=1e-12, atol=0):
            raise InputError(f"initial: expected an ArcSpline with the same {n} lengths, got {initial!r}")
        start = initial.curvatures
    else:
        start = V.real_array("initial", initial, shape=(n,))
    tic = time.perf_counter()
    angles, info = newton_statics(lengths, k0, material.EI, material.q,
                                  node_angles(lengths, start, theta0), tol=tol, max_iter=max_iter)
    wall = time.perf_counter() - tic
    stats = {"method": "newton", "solver": "newton-tridiagonal", "status": "converged",
             "success": True, "build_time": 0.0, "solve_time": wall, "wall_time": wall}
    stats.update(info)
    out = ArcSpline.from_angles(lengths, angles, origin)
    return ForwardResult(equilibrium=out, stats=stats) if full_output else out


@dataclass(frozen=True)
class ForwardResult:
    """Outcome of :func:`forward_statics` with ``full_output=True``.

    Attributes
    ----------
    equilibrium : ArcSpline
        The stable equilibrium reached.
    stats : dict
        The keys every rodopt result has (``method``, ``solver``, ``status``,
        ``success``, ``iterations``, ``build_time``, ``solve_time``,
        ``wall_time``), then ``moment_residual`` (N m), ``relative_residual``,
        ``shifts`` (iterations with a Levenberg shift), ``saddle_escapes``.
    """

    equilibrium: ArcSpline
    stats: dict = field(default_factory=dict)

    def to_dict(self):
        """JSON-ready plain-Python representation."""
        return {"equilibrium": self.equilibrium.to_dict(),
                "stats": {k: v for k, v in self.stats.items()
                          if isinstance(v, (str, int, float, bool, type(None)))}}
