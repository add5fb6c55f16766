r"""Stability of an equilibrium and the critical bending stiffness.

In node-angle coordinates the Hessian of the potential energy is the
tridiagonal pencil ``H = EI K + G``: ``K`` the elastic stiffness per unit
``EI`` (``K = D^T diag(1/l) D``, positive definite since the rod is clamped)
and ``G`` the gravity Hessian. The curvature Hessian is congruent to it, so
both have the same inertia and the same generalised eigenvalues against the
elastic metric:

* ``stable``: ``H`` positive definite, tested by the pivots of ``LDL^T``;
* ``min_eigenvalue``: the smallest ``lambda`` with ``H_k x = lambda diag(l) x``
  (curvature coordinates, measured in the elastic metric). It has the units
  of ``EI`` (N m^2) and equals ``EI + mu_min``, ``mu_min`` the smallest
  generalised eigenvalue of ``(G, K)``: the rod is stable iff it is positive,
  and lowering ``EI`` by exactly ``min_eigenvalue`` makes it critical;
* ``critical_stiffness``: ``EI_c = max(0, -mu_min)``, the least stiffness for
  which the shape is a stable equilibrium (0 when gravity alone stabilises it,
  as for a rod hanging straight down).

``mu_min`` is found by LAPACK on the dense curvature form for up to
:data:`rodopt.statics.eigen.DENSE_MAX_N` arcs, else by inverse iteration whose
shifts are certified by Sylvester's inertia of ``G - mu K``
(:mod:`rodopt.statics.eigen`). A bisection with CasADi's sparse ``ldl``
(:func:`rodopt.bench.reference.bisection_min_eigenvalue`) is kept in the bench
as an independent reference.
"""

from dataclasses import dataclass

import numpy as np

from .. import _validate as V
from ..energy import (elastic_stiffness, gravity_hessian_angles, hessian_angles, lever_arms,
                      segment_gravity)
from ..errors import InputError
from ..geometry import ArcSpline
from ..material import check_material
from ..tridiagonal import ldl_pivots
from .eigen import smallest_eigenvalue

__all__ = ["StabilityReport", "stability_report", "report", "critical_stiffness", "gravity_stiffness",
           "closed_form_with_stability"]


@dataclass(frozen=True)
class StabilityReport:
    """Stability of a shape as an equilibrium.

    Attributes
    ----------
    stable : bool
        Hessian positive definite (strict local minimum of E_p): ``min_eigenvalue > 0``.
    min_eigenvalue : float
        Smallest eigenvalue of the curvature Hessian in the elastic metric
        (N m^2); ``EI - critical_stiffness`` whenever the latter is positive.
    critical_stiffness : float
        Least EI making the shape stable (N m^2), 0 if gravity stabilises it.
    min_pivot : float
        Smallest ``LDL^T`` pivot of the node-angle Hessian (N m).
    """

    stable: bool
    min_eigenvalue: float
    critical_stiffness: float
    min_pivot: float

    def to_dict(self):
        return {"stable": self.stable, "min_eigenvalue": self.min_eigenvalue,
                "critical_stiffness": self.critical_stiffness, "min_pivot": self.min_pivot}


def gravity_stiffness(spline, q):
    """Tridiagonal gravity Hessian ``G`` in node angles (diag, off)."""
    return hessian_angles(spline.lengths, spline.angles(), 0.0, q)


def _spline_and_q(spline, rhoS, g):
    if not isinstance(spline, ArcSpline):
        raise InputError(f"spline: expected an ArcSpline, got {type(spline).__name__}")
    rhoS = V.real_scalar("rhoS", rhoS, nonnegative=True)
    g = V.real_scalar("g", g, nonnegative=True)
    return rhoS * g


def _checked(spline, material):
    check_material(material)
    q = _spline_and_q(spline, material.rhoS, material.g)
    V.scales(spline.lengths, material.EI, q)
    return q


def critical_stiffness(spline, rhoS, g=9.81):
    """Smallest EI for which ``spline`` is a stable equilibrium (N m^2).

    The rest curvatures are whatever makes the shape an equilibrium (inverse
    statics); the Hessian does not depend on them, so stability depends on
    EI alone and is monotone in it.

    Parameters
    ----------
    spline : ArcSpline
    rhoS : float
        Mass per unit length (kg/m).
    g : float, optional
        Gravity (m/s^2).

    Returns
    -------
    float
        ``max(0, -mu_min)``; 0 when gravity alone keeps the shape stable.
    """
    q = _spline_and_q(spline, rhoS, g)
    if q == 0.0:
        return 0.0
    V.scales(spline.lengths, None, q)
    mu = smallest_eigenvalue(*gravity_stiffness(spline, q), spline.lengths)
    return float(max(0.0, -mu))


def stability_report(spline, material):
    """Stability report of ``spline`` as an equilibrium of ``material``.

    Parameters
    ----------
    spline : ArcSpline
    material : Material
        ``material.EI`` must be set.

    Returns
    -------
    StabilityReport
    """
    q = _checked(spline, material)
    g_diag, g_off = gravity_stiffness(spline, q)
    return report(spline.lengths, g_diag, g_off, material.EI, q)


def _out_of_range(lengths, EI, q):
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        total = np.sum(lengths, dtype=np.float64)
        stiff, weight = np.float64(EI) / np.min(lengths), np.float64(q) * total**3
    return InputError(
        "stability: the stiffness and weight scales overflow float64 "
        f"(EI/l_min = {stiff:.3g} N m, q L^3 = {weight:.3g} N m^2, L = {total:.3g} m); "
        "give lengths, EI and rhoS in units that keep them within about 1e-150 .. 1e150")


def report(lengths, g_diag, g_off, EI, q):
    """Stability report from the gravity Hessian ``(g_diag, g_off)`` in node angles,
    shapes (N,) and (N-1,) (:func:`gravity_stiffness`), for validated inputs."""
    k_diag, k_off = elastic_stiffness(lengths)
    with np.errstate(over="ignore", invalid="ignore"):
        diag, off = EI * k_diag + g_diag, EI * k_off + g_off
        # the pivots square the off-diagonal: it must stay finite too
        if not (np.all(np.isfinite(diag)) and np.all(np.isfinite(off * off))):
            raise _out_of_range(lengths, EI, q)
        pivots = ldl_pivots(diag, off)
    if np.any(np.isnan(pivots)) or np.any(pivots == np.inf):
        raise _out_of_range(lengths, EI, q)
    try:
        mu = smallest_eigenvalue(g_diag, g_off, lengths) if q > 0 else 0.0
    except InputError:
        raise _out_of_range(lengths, EI, q) from None
    # the eigenvalue in the elastic metric decides: it is well conditioned, while the
    # node-angle pivots lose the stiffness of long arcs next to short ones (lengths
    # 1e98 apart made a positive definite H look singular); they are reported as min_pivot
    return StabilityReport(stable=bool(EI + mu > 0), min_eigenvalue=float(EI + mu),
                           critical_stiffness=float(max(0.0, -mu)),
                           min_pivot=float(np.min(pivots)))


def closed_form_with_stability(spline, material):
    """Closed-form rest curvatures and the stability report from one moment evaluation.

    ``k0`` equals :func:`rodopt.energy.equilibrium_rest_curvatures` and the
    report equals :func:`rodopt.statics.stability.stability_report` (to the rounding floor of
    ``mu_min``); the per-arc moments are computed once for both.

    Returns
    -------
    k0 : ndarray, shape (N,)
    report : StabilityReport
    """
    q = _checked(spline, material)
    lengths = spline.lengths
    t = segment_gravity(spline.angles()[:-1], spline.turning, lengths, lever_arms(lengths), order=2)
    after = np.zeros(lengths.size)
    after[:-1] = np.cumsum(t["g_t"][::-1])[::-1][1:]
    k0 = spline.curvatures + (q / material.EI) * (t["g_p"] + after)
    g_diag, g_off = gravity_hessian_angles(t, q)
    return k0, report(lengths, g_diag, g_off, material.EI, q)
