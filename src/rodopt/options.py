"""Solver options: one frozen object passed to :func:`rodopt.inverse_statics` and
:func:`rodopt.fit_arcs`, and part of the key under which compiled solvers are cached.

Each field holds overrides only; the defaults stay with the formulations that
chose them (:data:`rodopt.statics.formulations.IPOPT_DEFAULTS`,
:data:`rodopt.statics.formulations.SQP_DEFAULTS`,
:data:`rodopt.fit.nlp.DEFAULT_IPOPT`). Two solves with equal options share one
compiled solver; different options build (and cache) their own.

Example::

    opts = rodopt.SolverOptions(ipopt={"tol": 1e-9, "max_iter": 1000})
    rodopt.inverse_statics(spline, mat, rest_curvature_bounds=(-2, 2), options=opts)
"""

from dataclasses import dataclass, field
from types import MappingProxyType

from .errors import InputError

__all__ = ["SolverOptions", "SCIPY_SOLVERS", "DEFAULT", "thaw"]

#: ``scipy.optimize.minimize`` methods of the ``scipy`` formulation.
SCIPY_SOLVERS = ("SLSQP", "trust-constr")

_SCALARS = (str, int, float, bool)
_SYMBOLIC = ("SX", "MX")
_NLP_SOLVERS = ("ipopt", "sqpmethod")


def _frozen(name, value):
    """A read-only copy of an options mapping; values scalars or nested mappings."""
    if not isinstance(value, (dict, MappingProxyType)):
        raise InputError(f"{name}: expected a dict of options, got {value!r}")
    out = {}
    for key, item in value.items():
        if not isinstance(key, str) or not key:
            raise InputError(f"{name}: expected option names as non-empty strings, got {key!r}")
        if isinstance(item, (dict, MappingProxyType)):
            item = _frozen(f"{name}[{key!r}]", item)
        elif isinstance(item, (list, tuple)) and all(isinstance(v, _SCALARS) for v in item):
            item = tuple(item)
        elif not isinstance(item, _SCALARS):
            raise InputError(f"{name}[{key!r}]: expected a string, number or boolean, "
                             f"got {type(item).__name__} {item!r}")
        out[key] = item
    return MappingProxyType(out)


def _key(mapping):
    return tuple(sorted((k, _key(v) if isinstance(v, MappingProxyType) else v)
                        for k, v in mapping.items()))


def thaw(mapping):
    """A plain (mutable) ``dict`` copy of a frozen options mapping, nested ones too."""
    return {k: thaw(v) if isinstance(v, MappingProxyType) else list(v) if isinstance(v, tuple) else v
            for k, v in mapping.items()}


@dataclass(frozen=True)
class SolverOptions:
    """Overrides of the solvers' options.

    Attributes
    ----------
    ipopt : dict
        IPOPT options by IPOPT's own names (``{"tol": 1e-9, "linear_solver":
        "mumps"}``), applied over the formulation's defaults: the statics NLPs
        ``nlp-angles`` and ``nlp-curvature`` and the fits ``nlp`` and ``refine``.
    sqp : dict
        CasADi ``sqpmethod`` options for ``nlp-reduced`` (``{"max_iter": 50}``;
        ``qpsol_options`` as a nested dict).
    scipy_solver : {"SLSQP", "trust-constr"}
        ``scipy.optimize.minimize`` method of the ``scipy`` formulation.
    scipy_tol : float
        Its tolerance: SLSQP ``ftol``, trust-constr ``gtol`` (and ``xtol``/100).
    scipy_max_iter : int
    nlp_solver : {None, "ipopt", "sqpmethod"}
        Solve a CasADi formulation with another ``nlpsol`` plugin than its own
        (``nlp-reduced`` uses ``sqpmethod``, the others ``ipopt``); for
        comparisons of solvers on one transcription.
    symbolic : {None, "SX", "MX"}
        Build a CasADi formulation with another symbol class than its own.
    casadi : dict
        Options of CasADi's ``nlpsol`` itself (``{"jit": True}``).
    random_starts : int, optional
        Random admissible rest-curvature starts of bounded ``method="auto"``, each settled
        twice, the distinct ones polished (rest bounds only, N <= 300;
        :data:`rodopt.statics.refine.RANDOM_POLISHES`): they find stable optima the other
        starts do not reach. None (default), with rest bounds only and up to 300 arcs
        (:func:`rodopt.statics.refine.random_start_count`):
        :data:`rodopt.statics.refine.FAST_RANDOM_STARTS` after projected Newton's fast
        path, :data:`rodopt.statics.refine.RANDOM_STARTS` where the NLPs ran up to 100
        arcs, :data:`rodopt.statics.refine.HIGH_RANDOM_STARTS` above, and where fewer than
        :data:`rodopt.statics.refine.RANDOM_STARTS` were drawn and their polishes paid
        (:data:`rodopt.statics.refine.PAID_RTOL`), the next up to that many; an integer:
        that many on every bounded problem (0: none, the fastest; 8: the wide search).
        docs/statics.md, "Random starts".
    """

    ipopt: dict = field(default_factory=dict)
    sqp: dict = field(default_factory=dict)
    scipy_solver: str = "SLSQP"
    scipy_tol: float = 1e-12
    scipy_max_iter: int = 1000
    nlp_solver: str | None = None
    symbolic: str | None = None
    casadi: dict = field(default_factory=dict)
    random_starts: int | None = None

    def __post_init__(self):
        object.__setattr__(self, "ipopt", _frozen("ipopt", self.ipopt))
        object.__setattr__(self, "sqp", _frozen("sqp", self.sqp))
        object.__setattr__(self, "casadi", _frozen("casadi", self.casadi))
        if self.nlp_solver not in (None,) + _NLP_SOLVERS:
            raise InputError(f"nlp_solver: expected None or one of {', '.join(map(repr, _NLP_SOLVERS))}, "
                             f"got {self.nlp_solver!r}")
        if self.symbolic not in (None,) + _SYMBOLIC:
            raise InputError(f"symbolic: expected None, 'SX' or 'MX', got {self.symbolic!r}")
        if self.scipy_solver not in SCIPY_SOLVERS:
            raise InputError(f"scipy_solver: expected one of {', '.join(map(repr, SCIPY_SOLVERS))}, "
                             f"got {self.scipy_solver!r}")
        tol = self.scipy_tol
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not tol > 0 or tol == float("inf"):
            raise InputError(f"scipy_tol: expected a positive finite number, got {tol!r}")
        it = self.scipy_max_iter
        if isinstance(it, bool) or not isinstance(it, int) or it < 1:
            raise InputError(f"scipy_max_iter: expected a positive integer, got {it!r}")
        starts = self.random_starts
        if starts is not None and (isinstance(starts, bool) or not isinstance(starts, int)
                                   or starts < 0):
            raise InputError(f"random_starts: expected None or an integer >= 0, got {starts!r}")

    def key(self):
        """Hashable identity of these options (part of every solver cache key)."""
        return (_key(self.ipopt), _key(self.sqp), self.scipy_solver, float(self.scipy_tol),
                self.scipy_max_iter, self.nlp_solver, self.symbolic, _key(self.casadi),
                self.random_starts)

    def __hash__(self):
        return hash(self.key())

    def __eq__(self, other):
        return isinstance(other, SolverOptions) and self.key() == other.key()

    def to_dict(self):
        """JSON-ready plain-Python representation."""
        return {"ipopt": thaw(self.ipopt), "sqp": thaw(self.sqp), "scipy_solver": self.scipy_solver,
                "scipy_tol": self.scipy_tol, "scipy_max_iter": self.scipy_max_iter,
                "nlp_solver": self.nlp_solver, "symbolic": self.symbolic,
                "casadi": thaw(self.casadi), "random_starts": self.random_starts}

    def casadi_options(self, plugin, defaults):
        """The ``nlpsol`` options dict for ``plugin``: ``defaults``, then these overrides."""
        opts = thaw(defaults) if isinstance(defaults, MappingProxyType) else dict(defaults)
        if plugin == "ipopt":
            opts.update({f"ipopt.{k}": v for k, v in thaw(self.ipopt).items()})
        else:
            opts.update(thaw(self.sqp))
        opts.update(thaw(self.casadi))
        return opts


#: The options used when none are given.
DEFAULT = SolverOptions()
