r"""Constrained inverse statics as CasADi nonlinear programs (IPOPT, SQP).

Three transcriptions of one problem share the interface of :class:`Formulation`:

* :class:`CurvatureNLP` (``"nlp-curvature"``): the paper's coordinates, scaled
  curvatures and rest curvatures; node positions are cumulative sums of chords,
  so the Jacobian and the Hessian of the Lagrangian are dense (the reference);
* :class:`AngleNLP` (``"nlp-angles"``): node angles, lifted node positions and
  scaled rest curvatures, ordered per node, so every constraint touches a few
  neighbouring blocks and the KKT matrix is banded: O(N) work per iteration;
* :class:`ReducedNLP` (``"nlp-reduced"``): node angles only; the equilibrium is
  solved for ``k0`` in closed form and the bounds become rows of ``k0(theta)``;
  dense, solved by an SQP with the exact Hessian (3 iterations on the benchmark
  problem): the fastest for small N, without stability constraint or softest EI;
  asked for by name only (``auto`` runs ``nlp-angles``).

The problem (design.md section 5), for a sketch with node positions ``p^``::

    given EI:  minimise  J  +  w R,
               J = sum_i |p_i - p^_i|^2 / L^2  +  w_t sum_i (h_i/L)^2 (theta_i - theta^_i)^2
    softest:   minimise  EI / EI_ref  +  w R
               subject to  J / (N+1) <= (tol/L)^2                (only if tol > 0)
    subject to  dE_p = 0                          (equilibrium)
                lo0 <= k0 <= hi0,  lo <= k <= hi  (bounds)
                pivots of (H - m' EI K) >= 0      (stability, when constrained)
                EI_lo <= EI <= EI_hi              (softest)

with the smoothness term ``R = sum_i (L (k0_{i+1} - k0_i))^2``, the dual cell
length ``h_i = (l_{i-1} + l_i)/2`` (``l_N = 0``), the tangent weight ``w_t``
(default 1), ``H`` the tridiagonal node-angle Hessian, ``K`` its elastic part
per unit EI (:func:`rodopt.stability.elastic_stiffness`) and ``m' = m/(1+m)``
for a stability margin ``m``: the constraint says ``min_eigenvalue >= m' EI``,
that is ``EI >= (1+m) EI_c`` for the equilibrium's critical stiffness ``EI_c``.
With ``tol = 0`` the softest problem keeps the sketch as the equilibrium: the
shape variables are fixed through ``lbx = ubx``.

The tangent term is a regulariser. Node positions alone hardly see the
"checkerboard" mode ``theta_i += (-1)^i eps``: an arc's chord points at
``theta_i + phi_i/2``, which that mode leaves unchanged, and only the chord
lengths move, by ``O(phi eps)`` (only ``O(eps^2)`` on straight arcs), so IPOPT's
stopping test leaves that mode, and with it the rest curvatures, loosely
determined (docs/statics.md has the measured numbers).
Scaled by ``h_i``, an angle error counts like the position error ``h_i dtheta``:
a smooth deviation of size ``delta`` adds ``O(delta^2/N^2)`` next to the
positions' ``O(delta^2)``, and a sketch that is itself feasible still has
``J = 0`` at the closed form.

Scaling (so that IPOPT's tolerances mean something): positions are measured
in units of ``L`` relative to the clamp; the equilibrium residual of node ``m``
is divided by ``sigma h_m / L`` with the moment scale ``sigma = q L^2 + EI_ref/L``
and the dual cell length ``h_m = (l_{m-1} + l_m)/2`` (``l_N = 0``); chord
residuals are divided by ``l_i``; pivots are multiplied by ``L/(N EI_ref)``
(dimensionless, about 1 to 2 for a straight weightless rod).

Each solver is built once per ``(formulation, N, flags)`` and cached
(:func:`get_formulation`); all data enter as the parameter vector ``p``, all
bounds through ``lbx/ubx/lbg/ubg``.
"""

import enum
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .energy import (gradient_angles, gradient_curvatures_expr, hessian_angles, lever_arms,
                     rest_curvatures_of_angles)
from ._newton import moment_residual
from ._quiet import LineFilter
from .errors import InfeasibleError, InputError, SolverError
from .geometry import chords
from .moments import rotated_moments

__all__ = [
    "Method",
    "Flags",
    "ProblemData",
    "NLPSolution",
    "Formulation",
    "CurvatureNLP",
    "AngleNLP",
    "ReducedNLP",
    "get_formulation",
    "IPOPT_DEFAULTS",
    "SQP_DEFAULTS",
]

#: IPOPT options every formulation starts from (copied, never mutated).
#: ``tol`` applies to IPOPT's internally scaled problem. ``constr_viol_tol`` is
#: on the unscaled rows and is loose on purpose: the node-angle equilibrium rows
#: have a rounding floor ~ N^2 eps EI/(sigma L) (differences of node angles
#: divided by l), 5e-10 at N = 2000, far above their physical meaning; the
#: physical residual max |dE_p/dk|/l is checked after every solve instead
#: (``<= 1e-8 (q L^2 + EI/L)``, else SolverError). ``bound_relax_factor = 0``
#: keeps the bounds exact in both formulations (the results stay inside them),
#: and ``compl_inf_tol = 1e-16`` removes a 7e-8 relative objective gap at
#: N = 1000 for one more iteration (benchmarks/README.md, IPOPT settings).
IPOPT_DEFAULTS = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "ipopt.tol": 1e-11,
    "ipopt.constr_viol_tol": 1e-6,
    "ipopt.acceptable_tol": 1e-8,
    "ipopt.acceptable_constr_viol_tol": 1e-5,
    "ipopt.max_iter": 500,
    "ipopt.mu_strategy": "adaptive",
    "ipopt.bound_relax_factor": 0.0,
    "ipopt.compl_inf_tol": 1e-16,
    # no sensitivities to the parameters (unused; a gradient pass after each solve)
    "calc_lam_p": False,
}

_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_INFEASIBLE = ("Infeasible_Problem_Detected",)


class Method(str, enum.Enum):
    """Names of the inverse-statics formulations."""

    CLOSED_FORM = "closed-form"
    NLP_CURVATURE = "nlp-curvature"
    NLP_ANGLES = "nlp-angles"
    NLP_REDUCED = "nlp-reduced"


@dataclass(frozen=True)
class Flags:
    """Structural options: each combination is its own NLP (and cache entry).

    Attributes
    ----------
    stability : bool
        Lift the pivots of the stability-margin matrix and bound them below.
    softest : bool
        EI is an unknown and the objective is EI (plus smoothness).
    shape_constraint : bool
        ``softest`` only: bound the rms node error by ``tol`` (else the shape is
        fixed to the sketch through the variable bounds).
    curvature_bounds : bool
        ``nlp-angles`` only: add the linear curvature rows (in ``nlp-curvature``
        curvatures are variables and are bounded directly).
    """

    stability: bool = False
    softest: bool = False
    shape_constraint: bool = False
    curvature_bounds: bool = False


@dataclass(frozen=True)
class ProblemData:
    """Numbers of one constrained inverse-statics problem.

    Attributes
    ----------
    lengths : ndarray, shape (N,)
    target : ndarray, shape (N+1, 2)
        Sketch node positions; ``target[0]`` is the clamp.
    target_angles : ndarray, shape (N+1,)
        Sketch node angles.
    theta0 : float
    EI : float
        The given stiffness, or the reference stiffness ``EI_ref`` (softest).
    q : float
        Weight per unit length.
    rest_bounds, curvature_bounds : (ndarray, ndarray), each shape (N,)
        Lower and upper bounds (``-inf``/``inf`` when open).
    stiffness_bounds : (float, float)
    smoothness : float
        ``w >= 0``.
    tangent_weight : float
        ``w_t >= 0`` of the node-angle term of ``J``.
    margin : float
        Stability margin ``m >= 0`` (``EI >= (1+m) EI_c``).
    shape_tolerance : float
        rms node-error bound (softest), length units.
    """

    lengths: np.ndarray
    target: np.ndarray
    target_angles: np.ndarray
    theta0: float
    EI: float
    q: float
    rest_bounds: tuple
    curvature_bounds: tuple
    stiffness_bounds: tuple = (0.0, np.inf)
    smoothness: float = 0.0
    tangent_weight: float = 1.0
    margin: float = 0.0
    shape_tolerance: float = 0.0

    @property
    def length(self):
        return float(self.lengths.sum())

    @property
    def sigma(self):
        """Moment scale ``q L^2 + EI/L`` (N m)."""
        total = self.length
        return self.q * total**2 + self.EI / total


@dataclass(frozen=True)
class NLPSolution:
    """What a formulation returns: the solution in physical units and stats."""

    angles: np.ndarray          # (N+1,) node angles of the equilibrium
    rest_curvatures: np.ndarray  # (N,)
    EI: float
    objective: float
    stats: dict


def _sx():
    import casadi

    return casadi


def _column(x):
    """A CasADi slice as a column (slices of length-1 vectors come out 1x0)."""
    return _sx().reshape(x, x.numel(), 1)


def _stack_blocks(rows):
    """Interleave equal-length column vectors per index: [a_0, b_0, a_1, b_1, ...]."""
    ca = _sx()
    return ca.vec(ca.horzcat(*rows).T)


class Formulation:
    """Interface shared by the NLP transcriptions.

    Subclasses define :meth:`_variables`, :meth:`_start`, :meth:`_bounds` and
    set ``self.layout`` / ``self.constraint_layout`` (names per block). The
    solver is compiled once in ``__init__``; :meth:`solve` only fills numbers.
    """

    name = None
    solver_label = "ipopt"
    #: CasADi symbol class used to build the problem ("SX" or "MX").
    symbolic = "MX"
    #: CasADi nlpsol plugin and the options it starts from.
    plugin = "ipopt"
    defaults = IPOPT_DEFAULTS

    def __init__(self, n, flags, ipopt_options=None):
        ca = _sx()
        self.n = int(n)
        self.flags = flags
        start = time.perf_counter()
        self._S = getattr(ca, self.symbolic)
        self._p = self._S.sym("p", 4 * self.n + 9)
        x, f, g = self._build()
        opts = dict(self.defaults)
        opts.update(ipopt_options or {})
        self._recipe = (f"{self.name.replace('-', '_')}_{self.n}",
                        {"x": x, "p": self._p, "f": f, "g": g}, opts)
        self._solver = self._nlpsol(*self._recipe)
        self.nx, self.ng = int(x.numel()), int(g.numel())
        self.build_time = time.perf_counter() - start

    def _nlpsol(self, name, problem, opts):
        return _sx().nlpsol(name, self.plugin, problem, opts)

    # -- parameters -------------------------------------------------------
    def _unpack(self):
        """Symbolic data: see :meth:`_parameters` for the order."""
        n, p = self.n, self._p
        d = {
            "l": p[0:n], "X": p[n:2 * n], "Y": p[2 * n:3 * n], "T": p[3 * n:4 * n],
            "theta0": p[4 * n], "EI_ref": p[4 * n + 1], "q": p[4 * n + 2],
            "w": p[4 * n + 3], "mfrac": p[4 * n + 4], "sigma": p[4 * n + 5],
            "tol2": p[4 * n + 6], "L": p[4 * n + 7], "wt": p[4 * n + 8],
        }
        return d

    @staticmethod
    def _parameters(data):
        """``p = [l, X^, Y^, theta^ (N each), theta0, EI_ref, q, w, m', sigma, (tol/L)^2, L, w_t]``.

        ``X^, Y^`` are the sketch nodes 1..N relative to the clamp, in units of
        L, ``theta^`` the sketch's node angles 1..N.
        """
        total = data.length
        rel = (data.target[1:] - data.target[0]) / total
        return np.concatenate((data.lengths, rel[:, 0], rel[:, 1], data.target_angles[1:], [
            data.theta0, data.EI, data.q, data.smoothness,
            data.margin / (1.0 + data.margin), data.sigma,
            (data.shape_tolerance / total) ** 2, total, data.tangent_weight]))

    # -- shared expression pieces ------------------------------------------
    def _physics(self, d, theta, k0, EI):
        """Equilibrium residual, stability-matrix entries and positions."""
        ca = _sx()
        l = d["l"]
        full = ca.vertcat(d["theta0"], theta)
        grad = gradient_angles(l, full, k0, EI, d["q"])
        diag, off = hessian_angles(l, full, EI, d["q"])
        inv = 1.0 / l
        scale = d["L"] / (self.n * d["EI_ref"])
        kd = inv + ca.vertcat(_column(inv[1:]), 0)
        a_diag = (diag - d["mfrac"] * EI * kd) * scale
        a_off = (_column(off) + d["mfrac"] * EI * _column(inv[1:])) * scale
        return full, grad, a_diag, a_off

    def _pivot_residual(self, dhat, a_diag, a_off):
        ca = _sx()
        prev = ca.vertcat(1.0, _column(dhat[:-1]))
        off2 = ca.vertcat(0.0, a_off * a_off)
        return dhat - a_diag + off2 / prev

    def _objective(self, d, X, Y, theta, k0, EI):
        ca = _sx()
        l = d["l"]
        h = 0.5 * (l + ca.vertcat(_column(l[1:]), 0)) / d["L"]
        err = ca.sumsqr(X - d["X"]) + ca.sumsqr(Y - d["Y"]) + d["wt"] * ca.sumsqr(h * (theta - d["T"]))
        smooth = ca.sumsqr(d["L"] * (k0[1:] - k0[:-1])) if self.n > 1 else 0
        if self.flags.softest:
            return EI / d["EI_ref"] + d["w"] * smooth, err / (self.n + 1)
        return err + d["w"] * smooth, err / (self.n + 1)

    # -- solving ----------------------------------------------------------
    def dimensions(self):
        """``(nx, ng, np)``: numbers of variables, constraints and parameters."""
        return self.nx, self.ng, int(self._p.numel())

    def solve(self, data, start):
        """Solve for ``data`` from the starting point ``start``.

        Parameters
        ----------
        data : ProblemData
        start : dict
            ``angles`` (N+1,), ``rest_curvatures`` (N,), ``EI`` (float).

        Returns
        -------
        NLPSolution

        Raises
        ------
        InfeasibleError
            The solver detected (local) infeasibility.
        SolverError
            The solver stopped without converging.
        """
        x0 = self._start(data, start)
        lbx, ubx, lbg, ubg = self._all_bounds(data, start)
        tic = time.perf_counter()
        try:
            out = self._solver(x0=x0, p=self._parameters(data), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
            raw = self._solver.stats()
        except RuntimeError as exc:     # CasADi's own errors (a failed QP, a NaN): not a result
            first = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
            raise SolverError(f"{self.name}: {self.solver_label} stopped with an error: {first}",
                              {"method": self.name, "solver": self.solver_label}) from None
        wall = time.perf_counter() - tic
        stats = {
            "method": self.name, "solver": self.solver_label, "status": raw["return_status"],
            "iterations": int(raw["iter_count"]), "solve_time": wall,
            "success": bool(raw["success"]), "nx": self.nx, "ng": self.ng,
        }
        if raw["return_status"] in _INFEASIBLE:
            raise InfeasibleError(
                f"{self.name}: {self.solver_label} reports {raw['return_status']} after "
                f"{stats['iterations']} iterations: the bounds (and stability margin) admit "
                "no equilibrium; widen rest_curvature_bounds/curvature_bounds", )
        if not raw["success"] or raw["return_status"] not in _SUCCESS:
            raise SolverError(
                f"{self.name}: {self.solver_label} did not converge (status {raw['return_status']!r}, "
                f"{stats['iterations']} iterations)", stats)
        xopt = np.asarray(out["x"]).ravel()
        gopt = np.asarray(out["g"]).ravel()
        viol = np.maximum(np.maximum(lbg - gopt, 0.0), np.maximum(gopt - ubg, 0.0))
        stats["constraint_violation"] = float(np.max(viol, initial=0.0))
        rows = viol[:self.n * self._ngb].reshape(self.n, self._ngb).max(axis=0)
        stats["violation_by_row"] = dict(zip(self.constraint_layout, rows.tolist()))
        angles, k0, EI = self._extract(data, xopt)
        # IPOPT's row scaling hides the physical residual: check it in N m
        res = moment_residual(data.lengths, angles, k0, EI, data.q)
        stats["moment_residual"] = res
        if not res <= 1e-8 * (data.q * data.length**2 + EI / data.length):
            raise SolverError(
                f"{self.name}: {self.solver_label} reports {raw['return_status']} but the equilibrium "
                f"residual max |dE_p/dk|/l is {res:.3g} N m (> 1e-8 (q L^2 + EI/L))", stats)
        return NLPSolution(angles=angles, rest_curvatures=k0, EI=EI,
                           objective=float(out["f"]), stats=stats)

    def _all_bounds(self, data, start):
        """Per-node bounds of the subclass, then the trailing EI variable and the
        trailing shape row, which every formulation places last."""
        lbx, ubx = self._bounds(data, start)
        lbg, ubg = self._constraint_bounds(data)
        if self.flags.softest:
            lo, hi = data.stiffness_bounds
            lbx, ubx = np.append(lbx, max(lo, 0.0) / data.EI), np.append(ubx, hi / data.EI)
            if self.flags.shape_constraint:
                lbg = np.append(lbg, 0.0)
                ubg = np.append(ubg, (data.shape_tolerance / data.length) ** 2)
        return lbx, ubx, lbg, ubg

    def _pack_start(self, data, start, cols):
        """Per-node start columns of the subclass, then the warm pivots (stability) as
        the last column and the trailing EI variable (softest), as in :meth:`_all_bounds`."""
        if self.flags.stability:
            cols = cols + [self._warm_pivots(data, start["angles"], start["EI"])]
        x0 = np.column_stack(cols).ravel()
        if self.flags.softest:
            x0 = np.append(x0, start["EI"] / data.EI)
        return x0

    def _warm_pivots(self, data, angles, EI):
        diag, off = hessian_angles(data.lengths, angles, EI, data.q)
        inv = 1.0 / data.lengths
        mfrac = data.margin / (1.0 + data.margin)
        kd = inv.copy()
        kd[:-1] += inv[1:]
        scale = data.length / (self.n * data.EI)
        a_diag = (diag - mfrac * EI * kd) * scale
        a_off = (off + mfrac * EI * inv[1:]) * scale
        piv = np.empty(self.n)
        prev = 1.0
        for j in range(self.n):
            piv[j] = a_diag[j] - (a_off[j - 1] ** 2 / prev if j else 0.0)
            prev = piv[j] if piv[j] > 1e-3 else 1e-3
            piv[j] = max(piv[j], 1e-3)
        return piv


class AngleNLP(Formulation):
    r"""``nlp-angles``: node angles and lifted positions, banded KKT.

    Notes
    -----
    Dimensions: ``N`` arcs; ``s = 1`` with stability else 0; ``e = 1`` when
    softest else 0; ``c = 1`` with curvature bounds else 0.

    Decision vector (``N (4 + s) + e`` entries), block ``j = 1..N`` in order::

        [K0_{j-1}, theta_j, X_j, Y_j, (dhat_j)]   then   (E)

    ``K0_i = k0_i L`` (dimensionless rest curvature, as in :class:`CurvatureNLP`:
    IPOPT relaxes bounds by ``1e-8 max(1, |bound|)``, so the variable must be O(1)
    for the bounds to mean the same in both), ``theta_j`` the node angle
    (``theta_0`` is the clamp, a parameter), ``(X_j, Y_j) = (p_j - p_0)/L``,
    ``dhat_j`` the j-th scaled pivot, ``E = EI/EI_ref``.

    Constraints (``N (3 + c + s) + t`` rows, ``t = 1`` for the softest shape
    tolerance), block ``j = 1..N`` in order::

        [chord_x_j, chord_y_j, equilibrium_j, (curvature_{j-1}), (pivot_j)]  then (shape)

    ``chord_j``: ``(P_j - P_{j-1}) L/l_{j-1} - (Q0, P0)(theta_{j-1}, phi_{j-1}) = 0``;
    ``equilibrium_j``: ``(dE_p/dtheta_j) L / (sigma h_j) = 0``;
    ``curvature_{j-1}``: ``L (theta_j - theta_{j-1}) / l_{j-1}`` in ``[lo L, hi L]``;
    ``pivot_j``: ``dhat_j - A_jj + A_{j-1,j}^2 / dhat_{j-1} = 0``, ``dhat_j >= 0``;
    ``shape``: ``sum |P - P^|^2 / (N+1) <= (tol/L)^2``.
    Equilibrium ``j`` involves blocks ``j-1 .. j+1`` only.
    """

    name = Method.NLP_ANGLES.value

    def _build(self):
        ca = _sx()
        n, fl = self.n, self.flags
        nb = 4 + int(fl.stability)
        x = self._S.sym("x", nb * n + int(fl.softest))
        blocks = ca.reshape(x[:nb * n], nb, n)
        K0, theta, X, Y = (blocks[r, :].T for r in range(4))
        d = self._unpack()
        l, L = d["l"], d["L"]
        EI = x[-1] * d["EI_ref"] if fl.softest else d["EI_ref"]
        k0 = K0 / L
        full, grad, a_diag, a_off = self._physics(d, theta, k0, EI)
        (p0, q0), = rotated_moments(full[:-1], full[1:] - full[:-1], 0)
        Xp = ca.vertcat(0, _column(X[:-1]))
        Yp = ca.vertcat(0, _column(Y[:-1]))
        h = 0.5 * (l + ca.vertcat(_column(l[1:]), 0))
        rows = [(X - Xp) * L / l - q0, (Y - Yp) * L / l - p0, grad * L / (d["sigma"] * h)]
        names = ["chord_x", "chord_y", "equilibrium"]
        if fl.curvature_bounds:
            rows.append(L * (full[1:] - full[:-1]) / l)
            names.append("curvature")
        if fl.stability:
            rows.append(self._pivot_residual(blocks[4, :].T, a_diag, a_off))
            names.append("pivot")
        g = _stack_blocks(rows)
        f, err = self._objective(d, X, Y, theta, k0, EI)
        if fl.softest and fl.shape_constraint:
            g = ca.vertcat(g, err)
        self.layout = ["K0", "theta", "X", "Y"] + (["dhat"] if fl.stability else [])
        self.constraint_layout = names
        self._nb, self._ngb = nb, len(rows)
        return x, f, g

    def _start(self, data, start):
        angles = start["angles"]
        nodes = np.cumsum(chords(data.lengths, angles), axis=0) / data.length
        cols = [start["rest_curvatures"] * data.length, angles[1:], nodes[:, 0], nodes[:, 1]]
        return self._pack_start(data, start, cols)

    def _bounds(self, data, start):
        n, nb = self.n, self._nb
        lo = np.full((n, nb), -np.inf)
        hi = np.full((n, nb), np.inf)
        lo[:, 0], hi[:, 0] = data.rest_bounds[0] * data.length, data.rest_bounds[1] * data.length
        if self.flags.softest and not self.flags.shape_constraint:
            lo[:, 1] = hi[:, 1] = start["angles"][1:]
        if self.flags.stability:
            lo[:, 4] = 0.0
        return lo.ravel(), hi.ravel()

    def _constraint_bounds(self, data):
        n, L = self.n, data.length
        lo = np.zeros((n, self._ngb))
        hi = np.zeros((n, self._ngb))
        if self.flags.curvature_bounds:
            lo[:, 3], hi[:, 3] = data.curvature_bounds[0] * L, data.curvature_bounds[1] * L
        return lo.ravel(), hi.ravel()

    def _extract(self, data, xopt):
        n, nb = self.n, self._nb
        blocks = xopt[:nb * n].reshape(n, nb)
        angles = np.concatenate(([data.theta0], blocks[:, 1]))
        EI = xopt[-1] * data.EI if self.flags.softest else data.EI
        return angles, blocks[:, 0] / data.length, float(EI)


class CurvatureNLP(Formulation):
    r"""``nlp-curvature``: the paper's coordinates; dense reference formulation.

    Notes
    -----
    Decision vector (``N (2 + s) + e`` entries), block ``i = 0..N-1``::

        [K_i, K0_i, (dhat_{i+1})]   then   (E)

    with ``K = k L`` and ``K0 = k0 L`` (dimensionless curvatures). Node angles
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
        K, K0 = blocks[0, :].T, blocks[1, :].T
        d = self._unpack()
        l, L = d["l"], d["L"]
        EI = x[-1] * d["EI_ref"] if fl.softest else d["EI_ref"]
        k, k0 = K / L, K0 / L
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
        self.layout = ["K", "K0"] + (["dhat"] if fl.stability else [])
        self.constraint_layout = names
        self._nb, self._ngb = nb, len(rows)
        return x, f, g

    def _start(self, data, start):
        L = data.length
        angles = start["angles"]
        cols = [np.diff(angles) / data.lengths * L, start["rest_curvatures"] * L]
        return self._pack_start(data, start, cols)

    def _bounds(self, data, start):
        n, nb, L = self.n, self._nb, data.length
        lo = np.full((n, nb), -np.inf)
        hi = np.full((n, nb), np.inf)
        lo[:, 0], hi[:, 0] = data.curvature_bounds[0] * L, data.curvature_bounds[1] * L
        lo[:, 1], hi[:, 1] = data.rest_bounds[0] * L, data.rest_bounds[1] * L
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
        return angles, blocks[:, 1] / L, float(EI)


#: Options of the SQP behind ``nlp-reduced``: exact Hessian, qpOASES dense active
#: set for the QPs. The rows and the objective are O(1) (dimensionless rest
#: curvatures ``k0 L``, positions in units of L): it stops at primal infeasibility
#: 1e-12 and Lagrangian gradient 1e-10, the floor the dense QPs reach (one more
#: digit stalls with steps ~1e-11; the objective is then exact to ~1e-20).
#: ``min_step_size`` 1e-16 lets those last steps through instead of stopping
#: with "Search_Direction_Becomes_Too_Small".
SQP_DEFAULTS = {
    "qpsol": "qpoases",
    "qpsol_options": {"printLevel": "none", "sparse": False, "error_on_fail": False},
    "tol_pr": 1e-12,
    "tol_du": 1e-10,
    "min_step_size": 1e-16,
    # converged solves took 3 to 25 iterations on 81 bounded problems (real sketches,
    # random rods): fail fast, then `auto` hands over to IPOPT
    "max_iter": 30,
    "calc_lam_p": False,
    "print_header": False,
    "print_iteration": False,
    "print_status": False,
    "print_time": False,
}


#: qpOASES prints its licence banner (through ``sys.stdout``) when it is built.
_QPOASES_BANNER = ("qpOASES", "Copyright (C) 2007-2015", "Christian Kirches",
                   "GNU Lesser General Public License", "useful, but WITHOUT ANY WARRANTY",
                   "MERCHANTABILITY", "See the GNU Lesser")


def _arc_terms(u, v, l, L):
    """Per-arc quantities of ``nlp-reduced`` from one evaluation of the moments.

    For the arc from node angle ``u`` to ``v`` (``phi = v - u``), with
    ``s = l/L``, the lever ``a`` and ``M_n = l (a Q_n - l Q_{n+1})``,
    ``N_n = l (a P_n - l P_{n+1})``: chords ``s (Q0, P0)``, gravity terms
    ``g_t = M_0`` and ``g_p = M_1`` (:func:`rodopt.energy.segment_gravity`), and
    their first derivatives in ``(u, v)`` by the identities of
    :func:`rodopt.moments.rotated_moments` (``d/dt P_n = Q_n``, ``d/dt Q_n = -P_n``,
    ``d/dp P_n = Q_{n+1}``, ``d/dp Q_n = -P_{n+1}``; ``d/du = d/dt - d/dp``,
    ``d/dv = d/dp``).

    Returns
    -------
    dict of SX column vectors, shape (N,): ``s, lever, P, Q, M, chord_x, chord_y,
    g_t, g_p`` and ``d_chord_x, d_chord_y, d_g_t, d_g_p`` as ``(d/du, d/dv)`` pairs.
    """
    m = rotated_moments(u, v - u, 4)
    P = [pn for pn, _ in m]
    Q = [qn for _, qn in m]
    s, lever = l / L, lever_arms(l)
    M = [l * (lever * Q[k] - l * Q[k + 1]) for k in range(4)]
    N = [l * (lever * P[k] - l * P[k + 1]) for k in range(3)]

    def uv(dt, dp):
        return dt - dp, dp

    return {"s": s, "lever": lever, "P": P, "Q": Q, "M": M,
            "chord_x": s * Q[0], "chord_y": s * P[0], "g_t": M[0], "g_p": M[1],
            "d_chord_x": uv(-s * P[0], -s * P[1]), "d_chord_y": uv(s * Q[0], s * Q[1]),
            "d_g_t": uv(-N[0], -N[1]), "d_g_p": uv(-N[1], -N[2])}


def _next(x):
    """``x[k+1]`` at k (0 past the end): the arc that starts at node k+1."""
    return _sx().vertcat(_column(x[1:]), 0)


def _suffix(x, inclusive):
    ca = _sx()
    total = ca.cumsum(x[::-1])[::-1]
    return total if inclusive else total - x


def _arc_hessians(t, weights):
    """Tridiagonal node-angle Hessian of ``sum_i A_i s_i Q0_i + B_i s_i P0_i + C_i g_p[i] + D_i g_t[i]``.

    ``t`` from :func:`_arc_terms`, ``(A, B, C, D) = weights`` (frozen, shape (N,)
    each). In an arc's start angle ``t`` and turning ``p``:
    ``(s Q0)_{tt, tp, pp} = -s (Q0, Q1, Q2)``, ``(s P0)_{..} = -s (P0, P1, P2)``,
    ``(g_t)_{..} = -(M0, M1, M2)``, ``(g_p)_{..} = -(M1, M2, M3)``.

    Returns
    -------
    diag : shape (N,), off : shape (N-1,)  (over theta_1 .. theta_N)
    """
    s, P, Q, M = t["s"], t["P"], t["Q"], t["M"]
    A, B, C, D = weights
    f_tt, f_tp, f_pp = (-(A * s * Q[k] + B * s * P[k] + C * M[k + 1] + D * M[k]) for k in range(3))
    h_uu = f_tt - 2.0 * f_tp + f_pp
    h_uv = f_tp - f_pp
    return f_pp + _next(h_uu), _column(h_uv[1:])


def _tridiagonal(diag, off):
    ca = _sx()
    n = diag.numel()
    out = ca.diag(diag)
    for k in range(n - 1):
        out[k, k + 1] = off[k]
        out[k + 1, k] = off[k]
    return out


class ReducedNLP(Formulation):
    r"""``nlp-reduced``: node angles only, rest curvatures eliminated; dense SQP.

    Notes
    -----
    The equilibrium is linear in ``k0``, so ``k0`` is a function of the shape:
    ``k0(theta)`` is the closed form of :func:`rodopt.energy.rest_curvatures_of_angles`,
    and the problem becomes ``min J(theta) + w R(k0(theta))`` subject to
    ``lo <= k0(theta) <= hi`` (and the curvature bounds, linear in ``theta``):
    ``N`` unknowns, no equality rows. The price is density: node positions are
    cumulative sums and ``k0`` holds suffix sums, so the Jacobian and the Hessian
    are dense. Their structure keeps the cost down: the first derivatives and
    the exact Hessian of the Lagrangian are assembled from per-arc derivatives
    of the moments (:meth:`_jacobians`, :meth:`_hessian`: a semiseparable
    Gauss-Newton block plus a tridiagonal second-order part), N^2 products
    instead of AD's N sweeps of the whole graph (hess 19k instead of 148k
    instructions at N = 30; build 0.04 s instead of 0.25 s). Each QP is a dense
    active-set solve, O(N^3): it pays for small ``N`` (faster than ``nlp-angles``
    up to N ~ 200 once built; benchmarks/README.md has the crossover).

    Solved by CasADi's ``sqpmethod`` with qpOASES for the QPs, started from the
    sketch (clipped to the curvature bounds; an infeasible start, which suits the
    SQP better than the forward-statics equilibrium the IPOPT formulations start
    from: 6 against 15 failures on 81 bounded problems). It takes 3 iterations on
    the benchmark problem at every N measured (3 to 1000) and 3 to 25 on real
    sketches; the problem is multimodal, so on some sketches it finds a lower or a
    higher local optimum than ``nlp-angles`` (of 201 problems: 6 lower by > 1%,
    4 higher by > 1%, 3 of those by 3.6x to 12x), which is why ``method="auto"``
    does not use it. Every
    equilibrium it returns is exact by construction (residual at rounding level),
    and a rest curvature may violate its bound by rounding (~1e-14 L^-1;
    :func:`rodopt.inverse_statics` snaps those). After a failed solve the next
    one rebuilds the solver: qpOASES hot-starts every QP from the previous one,
    across solves, and a failure leaves that state broken.

    Decision vector ``theta_1 .. theta_N`` (``N`` entries). Constraints, block
    ``i = 0..N-1``: ``[rest_i, (curvature_i)]`` with ``rest_i = k0_i L`` in
    ``[lo L, hi L]`` and ``curvature_i = L (theta_{i+1} - theta_i)/l_i``.
    ``stability="enforce"`` and ``stiffness="softest"`` are not offered (the
    pivots and EI would need lifted variables: use ``nlp-angles``).
    """

    name = Method.NLP_REDUCED.value
    solver_label = "sqpmethod/qpoases"
    symbolic = "SX"
    plugin = "sqpmethod"
    defaults = SQP_DEFAULTS

    def __init__(self, n, flags, options=None):
        if flags.stability or flags.softest:
            raise InputError(
                "method='nlp-reduced': supports rest_curvature_bounds, curvature_bounds and "
                "smoothness with stability='check' and stiffness='given'; use method='nlp-angles'")
        super().__init__(n, flags, options)

    _stale = False

    def solve(self, data, start):
        """As :meth:`Formulation.solve`; after a failure the solver is rebuilt first.

        qpOASES hot-starts every QP from the previous one, across NLP solves too:
        after a failure its state may be broken (the next solve stopped after one
        iteration), so the next solve builds the solver afresh, freeing the old one
        first (else the new qpOASES objects print errors). Successful solves leave
        a state that can steer a later solve of a multimodal problem to another
        local optimum (docs/statics.md).
        """
        if self._stale:
            self._solver = None
            self._solver = self._nlpsol(*self._recipe)
            self._stale = False
        try:
            return super().solve(data, start)
        except (SolverError, InfeasibleError):
            self._stale = True
            raise

    def _nlpsol(self, name, problem, opts):
        ca = _sx()
        x, p = problem["x"], problem["p"]
        f, grad, g, jac = self._first
        lam_f, lam_g, hess = self._second
        if self.plugin == "ipopt":    # (the solver comparison of rodopt bench)
            opts = dict(opts, grad_f=ca.Function("grad_f", [x, p], [f, grad], ["x", "p"], ["f", "grad_f"]),
                        jac_g=ca.Function("jac_g", [x, p], [g, jac], ["x", "p"], ["g", "jac_g"]),
                        hess_lag=ca.Function("hess_lag", [x, p, lam_f, lam_g], [ca.triu(hess)],
                                             ["x", "p", "lam_f", "lam_g"], ["hess"]))
        else:
            opts = dict(opts, hess_lag=self._hess_lag, jac_fg=self._jac_fg)
        with LineFilter("stdout", _QPOASES_BANNER, drop_blank=True):
            return super()._nlpsol(name, problem, opts)

    def _build(self):
        ca = _sx()
        n, fl = self.n, self.flags
        theta = self._S.sym("x", n)
        d = self._unpack()
        l, L = d["l"], d["L"]
        c = d["q"] / d["EI_ref"]
        full = ca.vertcat(d["theta0"], theta)
        u, v = full[:-1], full[1:]
        t = _arc_terms(u, v, l, L)
        kappa = (v - u) / l
        k0 = kappa + c * (t["g_p"] + _suffix(t["g_t"], inclusive=False))
        # f = |r|^2; the smoothness rows k0_{i+1} - k0_i with the suffix sums cancelled
        h = 0.5 * (l + _next(l)) / L
        sw, st = ca.sqrt(d["w"]), ca.sqrt(d["wt"])
        rx, ry = ca.cumsum(t["chord_x"]) - d["X"], ca.cumsum(t["chord_y"]) - d["Y"]
        rt = st * h * (theta - d["T"])
        res = [rx, ry, rt]
        if n > 1:
            res.append(sw * L * (kappa[1:] - kappa[:-1]
                                 + c * (t["g_p"][1:] - t["g_p"][:-1] - t["g_t"][1:])))
        f = sum(ca.sumsqr(r) for r in res)
        rows, names = [k0 * L], ["rest"]
        if fl.curvature_bounds:
            rows.append(L * kappa)
            names.append("curvature")
        g = _stack_blocks(rows)
        jac_pos, jac_smooth, jac_g = self._jacobians(t, l, L, c, sw)
        grad = 2 * (st * h * rt + ca.mtimes(jac_smooth.T, res[3]) if n > 1 else st * h * rt)
        for (alpha, beta), r in zip(jac_pos, (rx, ry)):
            grad += 2 * (beta * r + alpha * _suffix(r, inclusive=False))
        self._first = (f, grad, g, ca.densify(jac_g))
        self._jac_fg = ca.Function("reduced_jac_fg", [theta, self._p], list(self._first),
                                   ["x", "p"], ["f", "grad_f", "g", "jac_g"])
        self._second = self._hessian(theta, t, res, jac_pos, jac_smooth, h, d, c)
        lam_f, lam_g, hess = self._second
        self._hess_lag = ca.Function("reduced_hess_lag", [theta, self._p, lam_f, lam_g], [hess],
                                     ["x", "p", "lam_f", "lam_g"], ["hess"])
        self.layout = ["theta"]
        self.constraint_layout = names
        self._nb, self._ngb = 1, len(rows)
        return theta, f, g

    def _jacobians(self, t, l, L, c, sw):
        """Exact first derivatives, assembled from the per-arc ones.

        Node-angle variable ``k`` (``theta_{k+1}``) ends arc ``k`` and starts arc
        ``k+1``. Positions: ``dX_j/dtheta_{k+1}`` is ``beta_k`` (arc k's chord in
        its end angle) for node ``j = k+1`` and ``alpha_k`` (plus arc k+1's chord
        in its start angle) for every node beyond. Rest curvatures
        ``K0_i = L (kappa_i + c g_p[i]) + L c sum_{j>i} g_t[j]``: column k holds
        the same entry ``L c (dg_t[k]/dv + dg_t[k+1]/du)`` in every row above the
        diagonal, its own arcs' terms on the diagonal and the subdiagonal, 0 below.

        Returns
        -------
        jac_pos : [(alpha_x, beta_x), (alpha_y, beta_y)], shape (N,) each
        jac_smooth : SX (N-1, N), banded (None if N = 1)
        jac_g : SX (ng, N), the rows interleaved as in ``g``
        """
        ca = _sx()
        n, fl = self.n, self.flags
        jac_pos = []
        for key in ("d_chord_x", "d_chord_y"):
            du, dv = t[key]
            jac_pos.append((dv + _next(du), dv))
        inv = 1.0 / l
        gp_du, gp_dv = t["d_g_p"]
        gt_du, gt_dv = t["d_g_t"]
        a_du, a_dv = -inv + c * gp_du, inv + c * gp_dv          # a_j = kappa_j + c g_p[j]
        b_du, b_dv = a_du - c * gt_du, a_dv - c * gt_dv          # b_j = a_j - c g_t[j]
        jac_smooth = None
        if n > 1:
            jac_smooth = ca.SX(n - 1, n)
            for i in range(n - 1):        # row i = sw L (b_{i+1} - a_i)
                if i >= 1:
                    jac_smooth[i, i - 1] = -sw * L * a_du[i]
                jac_smooth[i, i] = sw * L * (b_du[i + 1] - a_dv[i])
                jac_smooth[i, i + 1] = sw * L * b_dv[i + 1]
        above = L * c * (gt_dv + _next(gt_du))
        diagonal = L * (a_dv + c * _next(gt_du))
        rest = ca.triu(ca.repmat(above.T, n, 1), False) + ca.diag(diagonal)
        for k in range(n - 1):
            rest[k + 1, k] = L * a_du[k + 1]
        if not fl.curvature_bounds:
            return jac_pos, jac_smooth, rest
        curv = ca.diag(L * inv)
        for k in range(n - 1):
            curv[k + 1, k] = -L * inv[k + 1]
        jac_g = ca.SX(2 * n, n)
        jac_g[0::2, :] = rest
        jac_g[1::2, :] = curv
        return jac_pos, jac_smooth, jac_g

    def _hessian(self, theta, t, res, jac_pos, jac_smooth, h, d, c):
        """Exact Hessian of the Lagrangian: N^2 products and O(N) expressions.

        ``f = |r|^2`` gives ``2 J^T J + 2 sum_k r_k grad^2 r_k``. In ``J^T J``
        the position block is semiseparable (:meth:`_jacobians`):
        ``(J^T J)_{mn} = alpha_m gamma_n`` for ``m < n`` with
        ``gamma_n = beta_n + (N - n) alpha_n``, diagonal
        ``beta_m^2 + (N - m) alpha_m^2``; tangent rows are diagonal and the
        smoothness rows banded. With the weights ``r_k`` frozen, the second
        part and ``lambda^T grad^2 g`` are sums of per-arc functions (positions
        are prefix sums of chords, ``k0`` holds suffix sums): tridiagonal
        (:func:`_arc_hessians`). AD of ``|r|^2`` would cost a sweep of the whole
        graph per variable (148k instructions at N = 30).

        Returns
        -------
        lam_f : SX scalar, lam_g : SX (ng,), hess : SX (N, N) dense, symmetric
        """
        ca = _sx()
        n, ngb = self.n, 1 + int(self.flags.curvature_bounds)
        L = d["L"]
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", n * ngb)
        lam_rest = lam_g[0::ngb]
        weight_p = L * c * lam_rest
        weight_t = L * c * _suffix(lam_rest[::-1], inclusive=False)[::-1]   # sum_{i<j} lambda_i
        if n > 1:
            e = 2 * lam_f * ca.sqrt(d["w"]) * L * c * res[3]
            weight_p += ca.vertcat(0, e) - ca.vertcat(e, 0)
            weight_t -= ca.vertcat(0, e)
        weights = (2 * lam_f * _suffix(res[0], inclusive=True),
                   2 * lam_f * _suffix(res[1], inclusive=True), weight_p, weight_t)
        second = _tridiagonal(*_arc_hessians(t, weights))
        count = ca.DM(np.arange(n - 1, -1, -1, dtype=float))      # N - m for m = 1..N
        gauss = ca.diag(d["wt"] * h * h)
        for alpha, beta in jac_pos:
            gamma = beta + count * alpha
            upper = ca.triu(ca.mtimes(alpha, gamma.T), False)
            gauss += upper + upper.T + ca.diag(beta * beta + count * alpha * alpha)
        if n > 1:
            gauss += ca.mtimes(jac_smooth.T, jac_smooth)
        return lam_f, lam_g, ca.densify(2 * lam_f * gauss + second)

    def _start(self, data, start):
        return np.asarray(start["angles"][1:], dtype=float)

    def _bounds(self, data, start):
        return np.full(self.n, -np.inf), np.full(self.n, np.inf)

    def _constraint_bounds(self, data):
        L = data.length
        lo = [data.rest_bounds[0] * L]
        hi = [data.rest_bounds[1] * L]
        if self.flags.curvature_bounds:
            lo.append(data.curvature_bounds[0] * L)
            hi.append(data.curvature_bounds[1] * L)
        return np.column_stack(lo).ravel(), np.column_stack(hi).ravel()

    def _extract(self, data, xopt):
        angles = np.concatenate(([data.theta0], xopt))
        return angles, rest_curvatures_of_angles(data.lengths, angles, data.EI, data.q), float(data.EI)


_CLASSES = {Method.NLP_ANGLES: AngleNLP, Method.NLP_CURVATURE: CurvatureNLP,
            Method.NLP_REDUCED: ReducedNLP}


@lru_cache(maxsize=32)
def _cached(method, n, flags):
    return _CLASSES[method](n, flags)


def get_formulation(method, n, flags):
    """The compiled formulation for ``(method, N, flags)``, built on first use.

    Returns
    -------
    (Formulation, bool)
        The formulation and whether it was freshly built by this call.
    """
    method = Method(method)
    if method not in _CLASSES:
        raise InputError(f"method: {method.value!r} is not an NLP formulation")
    if method is Method.NLP_CURVATURE and flags.curvature_bounds:
        # curvatures are variables there: their bounds need no rows (one cache entry)
        flags = Flags(stability=flags.stability, softest=flags.softest,
                      shape_constraint=flags.shape_constraint)
    before = _cached.cache_info().misses
    form = _cached(method, int(n), flags)
    return form, _cached.cache_info().misses > before
