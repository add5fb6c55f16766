"""One constrained inverse-statics problem, validated once at the entry point.

:func:`InverseProblem.from_arguments` turns the keyword arguments of
:func:`rodopt.inverse_statics` into cleaned arrays and numbers (or raises one
:class:`rodopt.InputError` / :class:`rodopt.InfeasibleError` naming the field);
nothing downstream validates again.
"""

from dataclasses import dataclass

import numpy as np

from .. import _validate as V
from ..errors import InfeasibleError, InputError
from ..geometry import ArcSpline
from ..material import Material, check_material
from ..options import DEFAULT as DEFAULT_OPTIONS
from ..options import SolverOptions
from .formulations.base import Method, ProblemData

__all__ = ["InverseProblem", "METHODS", "STABILITY", "STIFFNESS", "violation"]

#: Values of ``method`` accepted by :func:`rodopt.inverse_statics`.
METHODS = ("auto",) + tuple(m.value for m in Method)
#: Values of ``stability``: "check" (bounded solves answer with a stable
#: equilibrium; the closed form's stability is reported), "enforce" (stable with
#: the margin), "any" (the nearest equilibrium regardless of stability, reported),
#: "none" (closed form only, no analysis: ``stable`` and the eigenvalues are None).
STABILITY = ("check", "enforce", "any", "none")
#: Least relative margin of the stability constraint (see :meth:`InverseProblem.data`).
MARGIN_FLOOR = 1e-6
#: Values of ``stiffness``.
STIFFNESS = ("given", "softest")


def _is_pair(value):
    """A list, tuple or array of two entries (not a dict, set or string)."""
    if isinstance(value, np.ndarray):
        return value.ndim >= 1 and len(value) == 2
    return isinstance(value, (list, tuple)) and len(value) == 2


def _bound_side(name, value, n, default):
    if value is None:
        return np.full(n, default)
    if V.has_bool(value):
        raise InputError(f"{name}: expected a number or an array of {n} numbers, "
                         f"got booleans {value!r}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number or an array of {n} numbers, "
                         f"got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise InputError(f"{name}: expected a scalar or shape ({n},), got shape {arr.shape}")
    if np.isnan(arr).any():
        raise InputError(f"{name}: expected numbers or +-inf, got nan at index "
                         f"{int(np.argmax(np.isnan(arr)))}")
    return arr


def _bounds(name, value, n):
    """``(lo, hi)`` arrays of shape (N,) from None or a pair of scalars/arrays/None."""
    if value is None:
        return np.full(n, -np.inf), np.full(n, np.inf)
    if not _is_pair(value):
        raise InputError(f"{name}: expected a (lower, upper) pair, got {value!r}")
    lo = _bound_side(f"{name}[0]", value[0], n, -np.inf)
    hi = _bound_side(f"{name}[1]", value[1], n, np.inf)
    if (lo == np.inf).any() or (hi == -np.inf).any():
        raise InputError(f"{name}: a lower bound of +inf or an upper bound of -inf admits nothing")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        j = int(bad[0])
        raise InfeasibleError(f"{name}: lower bound {lo[j]} exceeds upper bound {hi[j]} "
                              f"at index {j} (inverted bounds)")
    return lo, hi


def _stiffness_bounds(value):
    if value is None:
        return 0.0, np.inf
    if not _is_pair(value):
        raise InputError(f"stiffness_bounds: expected a (lower, upper) pair, got {value!r}")
    lo = 0.0 if value[0] is None else V.real_scalar("stiffness_bounds[0]", value[0],
                                                      nonnegative=True)
    hi = np.inf if value[1] is None or value[1] == np.inf else V.real_scalar(
        "stiffness_bounds[1]", value[1], positive=True)
    if lo > hi:
        raise InfeasibleError(f"stiffness_bounds: lower bound {lo} exceeds upper bound {hi}")
    return lo, hi


def violation(values, lo, hi):
    """Largest amount by which ``values`` leave ``[lo, hi]`` (0 inside)."""
    return float(np.max(np.concatenate((lo - values, values - hi, [0.0]))))


@dataclass(frozen=True)
class InverseProblem:
    """The validated arguments of :func:`rodopt.inverse_statics`.

    Attributes
    ----------
    spline : ArcSpline
        The sketch, N arcs.
    material : Material
    rest, curvature : (ndarray, ndarray)
        Lower and upper bounds, shape (N,) each, ``-inf``/``inf`` when open.
    stability, stiffness, method : str
        One of :data:`STABILITY`, :data:`STIFFNESS`, :data:`METHODS`.
    stiffness_bounds : (float, float)
    smoothness, tangent_weight, margin, shape_tolerance : float
    options : SolverOptions
    """

    spline: ArcSpline
    material: Material
    rest: tuple
    curvature: tuple
    stability: str
    stiffness: str
    method: str
    stiffness_bounds: tuple
    smoothness: float
    tangent_weight: float
    margin: float
    shape_tolerance: float
    options: SolverOptions

    @classmethod
    def from_arguments(cls, spline, material, *, rest_curvature_bounds, curvature_bounds,
                       stability, stiffness, method, stiffness_bounds, smoothness,
                       tangent_weight, stability_margin, shape_tolerance, options):
        """Validate every argument once; see :func:`rodopt.inverse_statics`."""
        if not isinstance(spline, ArcSpline):
            raise InputError(f"spline: expected an ArcSpline, got {type(spline).__name__}")
        stab = V.choice("stability", stability, STABILITY)
        stiff = V.choice("stiffness", stiffness, STIFFNESS)
        meth = V.choice("method", method, METHODS)
        check_material(material, need_EI=stiff == "given",
                       context=" with stiffness='given'", hint=" (or use stiffness='softest')")
        V.scales(spline.lengths, material.EI if stiff == "given" else None, material.q)
        n = spline.n_segments
        if stiff == "given" and stiffness_bounds is not None:
            raise InputError("stiffness_bounds: only meaningful with stiffness='softest'")
        if options is None:
            options = DEFAULT_OPTIONS
        elif not isinstance(options, SolverOptions):
            raise InputError(f"options: expected a rodopt.SolverOptions, got {type(options).__name__}")
        problem = cls(
            spline=spline, material=material,
            rest=_bounds("rest_curvature_bounds", rest_curvature_bounds, n),
            curvature=_bounds("curvature_bounds", curvature_bounds, n),
            stability=stab, stiffness=stiff, method=meth,
            stiffness_bounds=_stiffness_bounds(stiffness_bounds),
            smoothness=V.real_scalar("smoothness", smoothness, nonnegative=True),
            tangent_weight=V.real_scalar("tangent_weight", tangent_weight, nonnegative=True),
            margin=V.real_scalar("stability_margin", stability_margin, nonnegative=True),
            shape_tolerance=V.real_scalar("shape_tolerance", shape_tolerance, nonnegative=True),
            options=options)
        if stab == "none" and (stiff == "softest" or problem.bounded
                               or meth not in ("auto", Method.CLOSED_FORM.value)):
            raise InputError("stability='none': only for the closed form without bounds and with "
                             "stiffness='given' (no Hessian is formed); use stability='check'")
        return problem

    @property
    def n(self):
        return self.spline.n_segments

    @property
    def q(self):
        return self.material.q

    @property
    def rest_bounded(self):
        return bool(np.isfinite(self.rest[0]).any() or np.isfinite(self.rest[1]).any())

    @property
    def curvature_bounded(self):
        return bool(np.isfinite(self.curvature[0]).any() or np.isfinite(self.curvature[1]).any())

    @property
    def bounded(self):
        return self.rest_bounded or self.curvature_bounded

    def data(self, EI):
        """The numbers of the NLP, with ``EI`` the given or reference stiffness.

        A stability constraint asks for ``min_eigenvalue >= m' EI`` with
        ``m' = max(m/(1+m), 1e-6)``: with ``m = 0`` an optimum on the constraint
        would be singular, stable or not by rounding.
        """
        s = self.spline
        return ProblemData(lengths=s.lengths, target=s.nodes(), target_angles=s.angles(),
                           theta0=s.theta0, EI=EI, q=self.q, rest_bounds=self.rest,
                           curvature_bounds=self.curvature, stiffness_bounds=self.stiffness_bounds,
                           smoothness=self.smoothness, tangent_weight=self.tangent_weight,
                           margin=max(self.margin, MARGIN_FLOOR),
                           shape_tolerance=self.shape_tolerance)
