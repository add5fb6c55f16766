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
per unit EI (:func:`rodopt.energy.elastic_stiffness`) and ``m' = m/(1+m)``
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
import functools
import time
from dataclasses import dataclass

import numpy as np

from ...energy import elastic_stiffness, gradient_angles, hessian_angles
from ...tridiagonal import ldl_pivots
from ..forward import check_equilibrium, moment_residual
from ..._quiet import LineFilter
from ...errors import InfeasibleError, InputError, SolverError
from ...options import DEFAULT as DEFAULT_OPTIONS
from ...options import SolverOptions

__all__ = [
    "Method",
    "Flags",
    "ProblemData",
    "NLPSolution",
    "Formulation",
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


#: Default options of each plugin when a formulation is solved by another one.
_DEFAULTS_OF = {"ipopt": lambda: IPOPT_DEFAULTS, "sqpmethod": lambda: SQP_DEFAULTS}

_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: CasADi's warnings for function evaluations that IPOPT rejects and retries.
_EVALUATION_NOISE = ("Inf detected for output", "NaN detected for output")
_INFEASIBLE = ("Infeasible_Problem_Detected",)
#: IPOPT's status of a solve stopped at rounding level (:meth:`Formulation.stalled_near_optimum`).
_STALLED = ("Search_Direction_Becomes_Too_Small",)


class Method(str, enum.Enum):
    """Names of the inverse-statics formulations."""

    CLOSED_FORM = "closed-form"
    NLP_CURVATURE = "nlp-curvature"
    NLP_ANGLES = "nlp-angles"
    NLP_REDUCED = "nlp-reduced"
    SCIPY = "scipy"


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

    @functools.cached_property
    def length(self):
        """Total length ``L`` (computed once: the objective needs it at every evaluation)."""
        return float(self.lengths.sum())

    @functools.cached_property
    def relative_target(self):
        """Sketch nodes 1..N relative to the clamp as complex numbers, shape (N,)."""
        t = self.target
        out = (t[1:, 0] - t[0, 0]) + 1j * (t[1:, 1] - t[0, 1])
        out.flags.writeable = False
        return out

    @functools.cached_property
    def node_weights(self):
        """``h_i / L``: half the lengths of the arcs on either side of node i, shape (N,)."""
        l = self.lengths
        out = 0.5 * (l + np.append(l[1:], 0.0)) / self.length
        out.flags.writeable = False
        return out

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


def _k0_ratio(q, L, EI):
    """``r = max(1, q L^3 / EI)`` of :meth:`Formulation._k0_scale`, from floats or CasADi
    symbols by the same operations (so the start and bounds, in numpy, and the model agree
    to the last bit)."""
    ratio = q * (L * L * L) / EI
    return max(1.0, ratio) if isinstance(ratio, float) else _sx().fmax(1.0, ratio)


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
    #: Whether IPOPT gets the constraint Jacobian and the Lagrangian's Hessian assembled by
    #: the subclass's ``_derivatives()`` (given EI; the softest problem, EI a variable, keeps
    #: CasADi's AD) instead of CasADi's AD of the graph.
    assembled = False

    def __init__(self, n, flags, options=None):
        ca = _sx()
        self.n = int(n)
        self.flags = flags
        self.options = DEFAULT_OPTIONS if options is None else options
        if not isinstance(self.options, SolverOptions):
            raise InputError(f"options: expected a rodopt.SolverOptions, got {type(self.options).__name__}")
        own_plugin = self.plugin
        self.plugin = self.options.nlp_solver or own_plugin
        self.symbolic = self.options.symbolic or self.symbolic
        defaults = self.defaults if self.plugin == own_plugin else _DEFAULTS_OF[self.plugin]()
        opts = self.options.casadi_options(self.plugin, defaults)
        if self.plugin == "sqpmethod":
            self.solver_label = f"sqpmethod/{opts.get('qpsol', 'qpoases')}"
        elif self.plugin != own_plugin:
            self.solver_label = self.plugin
        start = time.perf_counter()
        self._S = getattr(ca, self.symbolic)
        self._p = self._S.sym("p", 4 * self.n + 9)
        x, f, g = self._build()
        self._recipe = (f"{self.name.replace('-', '_')}_{self.n}",
                        {"x": x, "p": self._p, "f": f, "g": g}, opts)
        self._solver = self._nlpsol(*self._recipe)
        self._acceptable_tol = float(opts.get("ipopt.acceptable_tol", 1e-6))
        self.nx, self.ng = int(x.numel()), int(g.numel())
        self.build_time = time.perf_counter() - start

    def _nlpsol(self, name, problem, opts):
        if self.assembled and self.plugin == "ipopt" and not self.flags.softest:
            jac_g, hess_lag = self._derivatives()
            opts = dict(opts, jac_g=jac_g, hess_lag=hess_lag)
        return _sx().nlpsol(name, self.plugin, problem, opts)

    # -- parameters -------------------------------------------------------
    def _unpack(self, p=None):
        """Symbolic data from ``p`` (default: the problem's parameter symbol): see
        :meth:`_parameters` for the order."""
        n, p = self.n, self._p if p is None else p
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
    def _k0_scale(self, data):
        """``r``: the IPOPT formulations' rest-curvature variable is ``k0 L / r``. With EI
        given, ``r = max(1, q L^3 / EI)``, so that on soft rods the variable is about
        ``EI k0 / sigma`` (``sigma = q L^2 + EI / L``, the moment scale), O(1) however
        soft, where ``k0 L`` grows like ``q L^3 / EI`` and IPOPT's regularisation, the same
        on every variable, hardly moved it (500 iterations without converging on soft
        battery problems that then took 30 to 300); stiff rods keep ``k0 L``. ``r = 1``
        for the softest problem (``EI`` a variable: scaled by its start, IPOPT took 139
        iterations instead of 11 on one arc). ``EI`` is the data's, as in the built
        expression (:meth:`_k0_of`)."""
        return 1.0 if self.flags.softest else float(_k0_ratio(data.q, data.length, data.EI))

    def _k0_of(self, U, d):
        """``k0 = U r / L`` from the variable ``U`` (:meth:`_k0_scale`), ``r`` from the
        parameters (``k0 = U / L`` exactly when ``r = 1``)."""
        if self.flags.softest:
            return U / d["L"]
        return U * _k0_ratio(d["q"], d["L"], d["EI_ref"]) / d["L"]

    def _physics(self, d, theta, k0, EI, moments=None):
        """Equilibrium residual, stability-matrix entries and positions (``moments``: the
        arcs' ``rotated_moments`` up to order 3, if at hand)."""
        ca = _sx()
        l = d["l"]
        full = ca.vertcat(d["theta0"], theta)
        grad = gradient_angles(l, full, k0, EI, d["q"], moments=moments)
        diag, off = hessian_angles(l, full, EI, d["q"], moments=moments)
        return (full, grad) + self._stability_matrix(d, diag, off, EI)

    def _stability_matrix(self, d, diag, off, EI):
        """``A = (H - m' EI K) L / (N EI_ref)`` from ``H``'s diagonal and off-diagonal:
        ``(a_diag, a_off)``."""
        ca = _sx()
        inv = 1.0 / d["l"]
        scale = d["L"] / (self.n * d["EI_ref"])
        kd = inv + ca.vertcat(_column(inv[1:]), 0)
        a_diag = (diag - d["mfrac"] * EI * kd) * scale
        a_off = (_column(off) + d["mfrac"] * EI * _column(inv[1:])) * scale
        return a_diag, a_off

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

    def solve(self, data, start, *, strict=True, accept_stall=False):
        """Solve for ``data`` from the starting point ``start``.

        Parameters
        ----------
        data : ProblemData
        start : dict
            ``angles`` (N+1,), ``rest_curvatures`` (N,), ``EI`` (float).
        strict : bool
            Raise when the solver does not report convergence (the default).
            With ``strict=False`` a finite last iterate is returned instead,
            with ``stats["success"] = False`` and the solver's status, for the
            caller to verify on its own terms (:mod:`rodopt.statics.bounded`).
        accept_stall : bool
            With ``strict``, return a stall next to an optimum
            (:meth:`stalled_near_optimum`) instead of raising, with
            ``stats["stalled"] = True`` and ``stats["success"] = False``, for the
            caller to verify (:mod:`rodopt.statics.inverse`).

        Returns
        -------
        NLPSolution

        Raises
        ------
        InfeasibleError
            The solver detected (local) infeasibility (``strict`` only).
        SolverError
            The solver stopped without converging (``strict``), stopped with an
            error, or left a non-finite iterate.
        """
        x0 = self._start(data, start)
        lbx, ubx, lbg, ubg = self._all_bounds(data, start)
        tic = time.perf_counter()
        try:
            # IPOPT recovers from trial points where a function overflows (it backtracks);
            # CasADi reports each such evaluation on stderr: not the user's concern
            with LineFilter("stderr", _EVALUATION_NOISE):
                out = self._solver(x0=x0, p=self._parameters(data), lbx=lbx, ubx=ubx, lbg=lbg,
                                   ubg=ubg)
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
        converged = bool(raw["success"]) and raw["return_status"] in _SUCCESS
        stats["success"] = converged
        last = raw.get("iterations") or {}
        if self.plugin == "ipopt" and last.get("inf_du"):
            # the last iterate's scaled errors: a stall at rounding level short of `tol`
            # is told from a solve stopped far from an optimum (stalled_near_optimum)
            stats["final_dual_infeasibility"] = float(last["inf_du"][-1])
            stats["final_primal_infeasibility"] = float(last["inf_pr"][-1])
        if not converged and strict:
            if not (accept_stall and self.stalled_near_optimum(stats)):
                raise self.failure(stats, data)
            stats["stalled"] = True
        xopt = np.asarray(out["x"]).ravel()
        gopt = np.asarray(out["g"]).ravel()
        viol = np.maximum(np.maximum(lbg - gopt, 0.0), np.maximum(gopt - ubg, 0.0))
        stats["constraint_violation"] = float(np.max(viol, initial=0.0))
        rows = viol[:self.n * self._ngb].reshape(self.n, self._ngb).max(axis=0)
        stats["violation_by_row"] = dict(zip(self.constraint_layout, rows.tolist()))
        angles, k0, EI = self._extract(data, xopt)
        if not (np.all(np.isfinite(angles)) and np.all(np.isfinite(k0)) and np.isfinite(EI)):
            raise SolverError(f"{self.name}: {self.solver_label} left a non-finite iterate "
                              f"(status {raw['return_status']!r})", stats)
        if converged:
            # IPOPT's row scaling hides the physical residual: check it in N m
            stats["moment_residual"] = check_equilibrium(
                f"{self.name}: {self.solver_label}", raw["return_status"], data.lengths, angles,
                k0, EI, data.q, stats)
        else:
            stats["moment_residual"] = moment_residual(data.lengths, angles, k0, EI, data.q)
        return NLPSolution(angles=angles, rest_curvatures=k0, EI=EI,
                           objective=float(out["f"]), stats=stats)

    def stalled_near_optimum(self, stats):
        """Whether IPOPT stopped at rounding level next to an optimum: status
        ``Search_Direction_Becomes_Too_Small`` with the last iterate's scaled dual and
        primal infeasibilities within ``acceptable_tol`` (the issue's wave at N = 500
        stops at dual infeasibility 1.5e-11 against ``tol = 1e-11``). Such an iterate is
        an answer once the project's verification passes it (:mod:`rodopt.statics.inverse`)."""
        if self.plugin != "ipopt" or stats.get("status") not in _STALLED:
            return False
        tol = self._acceptable_tol
        return (stats.get("final_dual_infeasibility", np.inf) <= tol
                and stats.get("final_primal_infeasibility", np.inf) <= tol)

    def failure(self, stats, data, detail=""):
        """The error of a solve that did not converge (``stats`` of :meth:`solve`):
        InfeasibleError when IPOPT reports infeasibility where the bounds or the stability
        margin may admit no equilibrium, else SolverError; ``detail`` is appended."""
        status, its = stats["status"], stats["iterations"]
        more = f"; {detail}" if detail else ""
        if status in _INFEASIBLE:
            # (from the data: nlp-curvature's curvature bounds are variable bounds, not a flag)
            curved = any(np.isfinite(side).any() for side in data.curvature_bounds)
            if not (curved or self.flags.stability or self.flags.softest):
                # (with rest-curvature bounds alone every admissible k0 has equilibria:
                # IPOPT's verdict is a local one, as on 4 soft battery problems)
                return SolverError(
                    f"{self.name}: {self.solver_label} reports {status} after {its} "
                    "iterations, a local infeasibility: with rest-curvature bounds alone "
                    "every admissible k0 has an equilibrium (method='auto' answers such "
                    f"problems){more}", stats)
            return InfeasibleError(
                f"{self.name}: {self.solver_label} reports {status} after {its} iterations: "
                "the bounds (and stability margin) admit no equilibrium; widen "
                f"rest_curvature_bounds/curvature_bounds{more}")
        return SolverError(f"{self.name}: {self.solver_label} did not converge (status "
                           f"{status!r}, {its} iterations){more}", stats)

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
        """Scaled pivots of ``H - m' EI K`` at the start, each raised to at least 1e-3
        (an interior start for the pivot variables, whose lower bound is 0)."""
        diag, off = hessian_angles(data.lengths, angles, EI, data.q)
        k_diag, k_off = elastic_stiffness(data.lengths)
        mfrac = data.margin / (1.0 + data.margin)
        scale = data.length / (self.n * data.EI)
        a_diag = (diag - mfrac * EI * k_diag) * scale
        a_off = (off - mfrac * EI * k_off) * scale
        return ldl_pivots(a_diag, a_off, floor=1e-3)


