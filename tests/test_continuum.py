r"""The discrete rod against the continuum (heavy elastica), computed with scipy.

Continuum model (conventions of design.md: y up, gravity (0, -g)): a rod clamped
at s = 0 with angle theta0, energy ``int EI/2 (theta' - k0)^2 + q (L - s) sin theta``.
Its first variation gives, with the bending moment ``m = EI (theta' - k0)``::

    theta' = m / EI + k0(s),   m' = q (L - s) cos theta,   theta(0) = theta0,  m(L) = 0,

and the second variation ``int EI eta'^2 - q (L - s) sin theta eta^2`` (eta(0) = 0)
gives the critical stiffness as the largest ``lambda`` of the Sturm-Liouville
problem ``-lambda eta'' = q (L - s) sin(theta) eta``, ``eta(0) = 0``, ``eta'(L) = 0``.

The discrete model is a Ritz-Galerkin method with piecewise-linear node angles
(the arcs' energies are exact integrals of the interpolated angle), so node
positions, rest curvatures and the critical stiffness converge at order 2.
"""

import numpy as np
import pytest
from scipy.integrate import quad, solve_bvp

import rodopt
from rodopt.bench import reference as ground_truth
from rodopt.energy import equilibrium_rest_curvatures

L_TOT, Q, EI = 1.0, 1.0, 0.5
MAT = rodopt.Material(EI=EI, rhoS=Q, g=1.0)
NS = np.array([8, 16, 32, 64, 128])


def order(ns, errors):
    """Least-squares slope of log(error) against log(1/N)."""
    return -np.polyfit(np.log(ns), np.log(errors), 1)[0]


def heavy_elastica(theta0, k0):
    def rhs(s, y):
        theta, m, _, _ = y
        return np.vstack((m / EI + k0(s), Q * (L_TOT - s) * np.cos(theta),
                          np.cos(theta), np.sin(theta)))

    def bc(ya, yb):
        return np.array([ya[0] - theta0, yb[1], ya[2], ya[3]])

    s = np.linspace(0, L_TOT, 50)
    guess = np.zeros((4, s.size))
    guess[0], guess[2] = theta0, s
    sol = solve_bvp(rhs, bc, s, guess, tol=1e-11, max_nodes=200000)
    assert sol.success, sol.message
    return sol


CANTILEVERS = {
    "straight": (0.0, lambda s: 0.0 * s, lambda a, b: 0.0 * a),
    "curved": (0.5, lambda s: 1.0 + 0.5 * s, lambda a, b: 1.0 + 0.25 * (a + b)),
}


@pytest.mark.parametrize("name", list(CANTILEVERS))
def test_heavy_cantilever_forward_statics_converges_at_order_two(name):
    theta0, k0, k0_mean = CANTILEVERS[name]
    sol = heavy_elastica(theta0, k0)
    errors = []
    for n in NS:
        s = np.linspace(0, L_TOT, n + 1)
        # the segment mean of k0 is what the discrete energy sees exactly
        eq = rodopt.forward_statics(np.diff(s), k0_mean(s[:-1], s[1:]), MAT, theta0)
        errors.append(np.max(np.linalg.norm(eq.nodes() - sol.sol(s)[2:4].T, axis=1)))
    errors = np.array(errors)
    assert errors[-1] < 1e-5
    assert order(NS, errors) >= 1.9, errors
    # and the deflection is large enough to matter
    assert np.max(np.abs(sol.sol(L_TOT)[3])) > 0.05


def test_closed_form_rest_curvatures_converge_to_the_continuum():
    """k0(s) = theta'(s) + (q/EI) int_s^L (L - u) cos theta(u) du, at segment midpoints."""
    theta = lambda s: 0.3 + 1.2 * s - 0.8 * s**2           # noqa: E731
    dtheta = lambda s: 1.2 - 1.6 * s                       # noqa: E731

    def k0_cont(s):
        integral, _ = quad(lambda u: (L_TOT - u) * np.cos(theta(u)), s, L_TOT,
                           epsabs=1e-14, epsrel=1e-13)
        return dtheta(s) + Q / EI * integral

    errors = []
    for n in NS:
        s = np.linspace(0, L_TOT, n + 1)
        spline = rodopt.ArcSpline.from_angles(np.diff(s), theta(s))
        k0 = equilibrium_rest_curvatures(spline, EI, Q)
        mid = 0.5 * (s[:-1] + s[1:])
        errors.append(np.max(np.abs(k0 - [k0_cont(m) for m in mid])))
    assert order(NS, np.array(errors)) >= 1.9, errors


def continuum_critical_stiffness(theta):
    """Largest lambda with -lambda eta'' = q (L - s) sin(theta) eta, eta(0) = 0 = eta'(L),
    by shooting (:func:`rodopt.ground_truth.continuum_critical_stiffness`, scipy only)."""
    return ground_truth.continuum_critical_stiffness(theta, Q, L_TOT)


def test_greenhill_column():
    """A straight column under its own weight buckles at q L^3 / EI = 7.8373 (Greenhill)."""
    upright = lambda s: np.pi / 2 + 0.0 * s                # noqa: E731
    ec = continuum_critical_stiffness(upright)
    assert Q * L_TOT**3 / ec == pytest.approx(7.837347, abs=2e-6)
    n = 512
    column = rodopt.ArcSpline(np.full(n, L_TOT / n), np.zeros(n), theta0=np.pi / 2)
    assert rodopt.critical_stiffness(column, Q, 1.0) == pytest.approx(ec, rel=1e-5)


@pytest.mark.parametrize("theta", [lambda s: np.pi / 2 + 0.0 * s,
                                   lambda s: np.pi / 2 + 1.2 * s - 0.8 * s**2,
                                   lambda s: 1.0 - 2.0 * s],
                         ids=["column", "bent", "arch"])
def test_critical_stiffness_converges_at_order_two(theta):
    ec = continuum_critical_stiffness(theta)
    errors = []
    for n in NS:
        s = np.linspace(0, L_TOT, n + 1)
        spline = rodopt.ArcSpline.from_angles(np.diff(s), theta(s))
        errors.append(abs(rodopt.critical_stiffness(spline, Q, 1.0) - ec) / ec)
    errors = np.array(errors)
    assert errors[-1] < 2e-4
    assert order(NS, errors) >= 1.9, errors
