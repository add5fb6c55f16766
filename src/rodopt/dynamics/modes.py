"""Small motions about a shape: the consistent mass matrix and natural frequencies."""

import functools

import numpy as np

from ..energy import hessian_angles
from ..errors import InputError
from ..geometry import ArcSpline
from ..material import check_material
from ..tridiagonal import to_dense
from .kinetic import kinetic_energy, node_velocity_gains
from .model import data_size, lagrangian, state_size

__all__ = ["mass_matrix", "reduced_mass", "build_mass", "natural_frequencies"]


@functools.lru_cache(maxsize=16)
def _local_mass(n):
    """``(x, P, a) -> M_x``: the banded mass matrix of the local coordinates."""
    import casadi

    m = state_size(n)
    x, xdot = casadi.SX.sym("x", m), casadi.SX.sym("xdot", m)
    P = casadi.SX.sym("P", data_size(n))
    a = casadi.SX.sym("a")
    T, _, _ = lagrangian(casadi, x, xdot, P, n, a, 0.0, casadi.DM.zeros(2), casadi.DM.zeros(2))
    M = casadi.jacobian(casadi.gradient(T, xdot), xdot)
    return casadi.Function("local_mass", [x, P, a], [casadi.substitute(M, xdot, casadi.DM.zeros(m))])


def _node_jacobian(lengths, angles):
    """``d z_i / d theta_m`` for inner nodes i = 1..N-1 and m = 1..N: (N-1, N) twice."""
    n = lengths.size
    u, v = angles[:-1], angles[1:]
    one, zero = np.ones(n), np.zeros(n)
    # the chord's partials in its start and end angle: its velocity at unit rates
    du = np.column_stack(node_velocity_gains(lengths, u, v, one, zero))
    dv = np.column_stack(node_velocity_gains(lengths, u, v, zero, one))
    step = np.zeros((n, n, 2))           # step[j, m-1]: d chord_j / d theta_m
    idx = np.arange(n)
    step[idx, idx] += dv
    step[idx[1:], idx[:-1]] += du[1:]
    cum = np.cumsum(step, axis=0)[:-1]   # z_i = z_0 + sum_{j<i} chord_j, i = 1..N-1
    return cum[:, :, 0], cum[:, :, 1]


def mass_matrix(spline, rhoS):
    """Consistent mass matrix in node-angle rates at the shape ``spline``.

    ``T = 1/2 v^T M v`` for node-angle rates ``v = dtheta_{1..N}/dt`` with a
    still clamp: the arcs' exact kinetic energy (no lumping).

    Parameters
    ----------
    spline : ArcSpline
    rhoS : float
        Mass per unit length (kg/m), positive.

    Returns
    -------
    ndarray, shape (N, N), symmetric positive definite (kg m^2).
    """
    if not isinstance(spline, ArcSpline):
        raise InputError(f"spline: expected an ArcSpline, got {type(spline).__name__}")
    if not (isinstance(rhoS, (int, float)) and np.isfinite(rhoS) and rhoS > 0):
        raise InputError(f"rhoS: expected a positive mass per length, got {rhoS!r}")
    return reduced_mass(spline.lengths, spline.angles(), rhoS)


#: Up to this many arcs the mass matrix is one compiled Hessian of T (O(N^2)
#: expression nodes: 76 thousand at N = 50, 0.3 ms); above, A^T M_x A.
DIRECT_MASS_MAX = 200


@functools.lru_cache(maxsize=16)
def _direct_mass(n):
    """``(angles (N+1), lengths, rhoS) -> d2T/dv2`` (N, N), compiled."""
    import casadi

    a, v = casadi.SX.sym("a", n + 1), casadi.SX.sym("v", n)
    lengths, rhoS = casadi.SX.sym("l", n), casadi.SX.sym("rhoS")
    T = kinetic_energy(lengths, a, casadi.vertcat(0.0, v), casadi.DM.zeros(2), rhoS)
    M = casadi.substitute(casadi.jacobian(casadi.gradient(T, v), v), v, casadi.DM.zeros(n))
    return casadi.Function("mass", [a, lengths, rhoS], [M])


def build_mass(n):
    """Compile (once) the function :func:`reduced_mass` uses for ``n`` arcs."""
    return _direct_mass(n) if n <= DIRECT_MASS_MAX else _local_mass(n)


def reduced_mass(lengths, angles, rhoS, nodes=None):
    """:func:`mass_matrix` from arc lengths and the N+1 node angles (numpy, no checks).

    Up to :data:`DIRECT_MASS_MAX` arcs the Hessian of the reduced kinetic
    energy; above, ``M = A^T M_x A``: the banded mass matrix of the local
    coordinates (node angles and inner node positions,
    :func:`rodopt.dynamics.model.lagrangian`) pulled back by ``A = dx/dq``.
    The two agree to rounding (tested).
    """
    n = lengths.size
    if n <= DIRECT_MASS_MAX and nodes is None:
        M = np.asarray(_direct_mass(n)(angles, lengths, rhoS))
        return 0.5 * (M + M.T)
    if nodes is None:
        nodes = ArcSpline.from_angles(lengths, angles).nodes()
    x = np.r_[angles[1:], nodes[1:-1, 0], nodes[1:-1, 1]]
    P = np.zeros(data_size(n))
    P[:n], P[2 * n + 1] = lengths, rhoS
    Mx = np.asarray(_local_mass(n)(x, P, angles[0]).full())
    A = np.zeros((state_size(n), n))
    A[:n] = np.eye(n)
    if n > 1:
        A[n:2 * n - 1], A[2 * n - 1:] = _node_jacobian(lengths, angles)
    M = A.T @ Mx @ A
    return 0.5 * (M + M.T)


def natural_frequencies(spline, material):
    """Natural angular frequencies of small motions about ``spline`` (rad/s).

    The generalised eigenvalues ``lambda`` of ``(H, M)`` (``H`` the
    node-angle Hessian of ``E_p``, which does not depend on the rest
    curvatures; ``M`` :func:`mass_matrix`), as ``omega = sqrt(lambda)``. At an
    equilibrium these are the frequencies of the linearised motion; an
    unstable direction (``lambda < 0``) is returned as ``-sqrt(-lambda)``, its
    growth rate (1/s) with a minus sign.

    Returns
    -------
    ndarray, shape (N,), ascending.
    """
    check_material(material, context="natural_frequencies")
    M = mass_matrix(spline, material.rhoS)
    diag, off = hessian_angles(spline.lengths, spline.angles(), material.EI, material.q)
    H = to_dense(diag, off)
    C = np.linalg.cholesky(M)
    Ci = np.linalg.inv(C)
    lam = np.linalg.eigvalsh(Ci @ H @ Ci.T)
    return np.sign(lam) * np.sqrt(np.abs(lam))
