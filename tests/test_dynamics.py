"""Dynamics: the exact kinetic energy, the rest state, frequencies, energy, settling."""

import math

import mpmath as mp
import numpy as np
import pytest

import rodopt
from rodopt.dynamics import mass_matrix, natural_frequencies, reference_frequency, simulate
from rodopt.dynamics.kinetic import arc_inertia, kinetic_energy

BEAM = 1.8751040687119611


# ---------------------------------------------------------------------------
# the model


@pytest.mark.parametrize("phi", [0.0, 1e-9, 1.4999, 1.5001, -2.7, 9.0])
def test_arc_inertia_matches_mpmath(phi):
    mp.mp.dps = 20
    f = mp.mpf(phi)

    def A(n, t):
        return mp.quad(lambda r: r**n * mp.exp(1j * f * r), [0, t])

    def K(m, n):
        return mp.quad(lambda t: mp.re(A(m, t) * mp.conj(A(n, t))), [0, 1])

    got = arc_inertia(np.array([phi]))
    for value, ref in zip(got, (K(0, 0), K(0, 1), K(1, 1))):
        assert abs(value[0] - float(ref)) <= 2e-15 * abs(float(ref))


def test_arc_inertia_derivatives_at_zero_match_the_series():
    casadi = pytest.importorskip("casadi")
    x = casadi.SX.sym("x")
    e = casadi.vertcat(*arc_inertia(x))
    f = casadi.Function("f", [x], [e, casadi.jacobian(casadi.jacobian(e, x), x)])
    value, second = (np.asarray(v).ravel() for v in f(0.0))
    np.testing.assert_allclose(value, [1 / 3, 1 / 8, 1 / 20], rtol=1e-15)
    # K00 = 1/3 - phi^2/60 + ..., K01 = 1/8 - phi^2/144 ..., K11 = 1/20 - phi^2/504 ...
    np.testing.assert_allclose(second, [-2 / 60, -2 / 144, -2 / 504], rtol=1e-13)


def test_kinetic_energy_matches_mpmath_quadrature_of_the_moving_arcs():
    """T of three arcs in a given motion, against int rhoS/2 |dz/dt|^2 ds in mpmath."""
    mp.mp.dps = 18
    lengths = np.array([0.3, 0.5, 0.2])
    angles = np.array([0.4, -0.2, 1.1, 0.9])
    rates = np.array([0.7, -1.3, 2.0, 0.4])
    base_velocity = np.array([0.3, -0.8])
    rhoS = 1.7

    def point(s, t):
        """Position at arc length s at time t (clamp moving with base_velocity)."""
        z = mp.mpc(base_velocity[0] * t, base_velocity[1] * t)
        th = [mp.mpf(a) + mp.mpf(r) * t for a, r in zip(angles, rates)]
        start = mp.mpf(0)
        for i, l in enumerate(lengths):
            l = mp.mpf(l)
            k = (th[i + 1] - th[i]) / l
            u = min(max(s - start, 0), l)
            z += mp.quad(lambda r: mp.exp(1j * (th[i] + k * r)), [0, u])
            start += l
            if s <= start:
                break
        return z

    total = mp.mpf(0)
    edges = np.r_[0, np.cumsum(lengths)]
    for a, b in zip(edges[:-1], edges[1:]):
        total += mp.quad(lambda s: abs(mp.diff(lambda t: point(s, t), 0)) ** 2, [a, b])
    ref = 0.5 * rhoS * float(total)
    got = kinetic_energy(lengths, angles, rates, base_velocity, rhoS)
    assert abs(got - ref) <= 1e-12 * ref


def test_mass_matrix_is_the_kinetic_energy_hessian():
    spline = rodopt.ArcSpline([0.2, 0.3, 0.1, 0.4], [1.0, -2.0, 0.0, 3.0], theta0=0.3)
    M = mass_matrix(spline, 2.5)
    assert np.allclose(M, M.T, rtol=0, atol=1e-15) and np.all(np.linalg.eigvalsh(M) > 0)
    rng = np.random.default_rng(3)
    for _ in range(3):
        v = rng.normal(size=4)
        T = kinetic_energy(spline.lengths, spline.angles(), np.r_[0.0, v], np.zeros(2), 2.5)
        assert abs(0.5 * v @ M @ v - T) <= 1e-14 * T


def test_cantilever_frequency_matches_the_continuum():
    n, EI, rhoS, L = 50, 2.0, 0.5, 1.0
    rod = rodopt.ArcSpline(np.full(n, L / n), np.zeros(n))
    omega = natural_frequencies(rod, rodopt.Material(EI=EI, rhoS=rhoS, g=0.0))
    exact = BEAM**2 * math.sqrt(EI / (rhoS * L**4))
    assert abs(omega[0] / exact - 1) < 1e-3
    # the second clamped-free mode, 4.6941^2
    assert abs(omega[1] / (4.694091132974175**2 * math.sqrt(EI / (rhoS * L**4))) - 1) < 1e-3


# ---------------------------------------------------------------------------
# motion


@pytest.fixture(scope="module")
def curl():
    """A curled sketch and its stable inverse-statics rod."""
    n = 30
    s = np.linspace(0.0, 1.0, n + 1)
    spline = rodopt.ArcSpline(np.diff(s), 2.5 * np.sin(5 * s[:-1]) + 0.3, theta0=-0.3)
    material = rodopt.Material(EI=1.5, rhoS=1.0)
    return spline, material, rodopt.inverse_statics(spline, material)


def test_rest_state_holds_for_ten_seconds(curl):
    spline, _, result = curl
    assert result.stable
    traj = simulate(result, duration=10.0)
    assert traj.t[-1] == pytest.approx(10.0)
    assert traj.deviation(spline).max() < 1e-9 * spline.length
    # the frames carry exactly the statics potential
    expected = rodopt.energy.potential(spline, result.rest_curvatures, result.material)
    assert traj.potential[0] == pytest.approx(expected, rel=1e-12)
    assert np.max(np.abs(traj.kinetic)) < 1e-15 * abs(expected)


def test_unstable_equilibrium_falls(curl):
    spline, material, stable = curl
    soft = material.with_EI(0.5 * stable.critical_stiffness)
    result = rodopt.inverse_statics(spline, soft)
    assert not result.stable
    k = result.equilibrium.curvatures.copy()
    k[0] += 1e-8
    start = rodopt.ArcSpline(spline.lengths, k, spline.theta0)
    traj = simulate(spline.lengths, result.rest_curvatures, soft, theta0=spline.theta0,
                    start=start, duration=10.5)
    assert traj.deviation(spline)[0] < 1e-7
    assert traj.deviation(spline).max() > 1e-2 * spline.length


def test_simulated_period_matches_the_eigenvalue_and_the_continuum():
    n, EI, rhoS = 50, 2.0, 0.5
    rod = rodopt.ArcSpline(np.full(n, 1.0 / n), np.zeros(n))
    mat = rodopt.Material(EI=EI, rhoS=rhoS, g=0.0)
    M = mass_matrix(rod, rhoS)
    H = rodopt.tridiagonal.to_dense(*rodopt.energy.hessian_angles(rod.lengths, rod.angles(), EI, 0.0))
    lam, vec = np.linalg.eig(np.linalg.solve(M, H))
    first = np.argmin(lam.real)
    mode = vec[:, first].real
    mode *= 1e-4 / np.max(np.abs(mode))
    start = rodopt.ArcSpline.from_angles(rod.lengths, np.r_[0.0, mode])
    period = 2 * math.pi / math.sqrt(lam[first].real)
    traj = simulate(rod.lengths, np.zeros(n), mat, start=start, duration=2.2 * period,
                    dt=period / 400)
    y = traj.tip()[:, 1]
    crossings = [traj.t[i] - y[i] * (traj.t[i + 1] - traj.t[i]) / (y[i + 1] - y[i])
                 for i in range(y.size - 1) if y[i] > 0 >= y[i + 1]]
    measured = crossings[1] - crossings[0]
    assert abs(measured / period - 1) < 1e-4
    assert abs(measured / (2 * math.pi / (BEAM**2 * math.sqrt(EI / rhoS))) - 1) < 1e-3


def test_energy_is_conserved_without_damping(curl):
    """Released from the first mode shape (tip moved ~7 % of L), ten periods."""
    spline, material, result = curl
    M = mass_matrix(spline, material.rhoS)
    H = rodopt.tridiagonal.to_dense(*rodopt.energy.hessian_angles(
        spline.lengths, spline.angles(), material.EI, material.q))
    lam, vec = np.linalg.eig(np.linalg.solve(M, H))
    first = np.argmin(lam.real)
    mode = vec[:, first].real / np.max(np.abs(vec[:, first].real))
    period = 2 * math.pi / math.sqrt(lam[first].real)
    start = rodopt.ArcSpline.from_angles(spline.lengths, spline.angles() + np.r_[0.0, 0.1 * mode])
    traj = simulate(result, start=start, duration=10 * period, dt=period / 50)
    E = traj.energy()
    excess = E[0] - rodopt.energy.potential(spline, result.rest_curvatures, material)
    assert excess > 0 and traj.deviation(spline).max() > 0.05
    assert np.max(np.abs(E - E[0])) < 1e-3 * excess


def test_released_straight_rod_settles_on_forward_statics():
    n = 20
    lengths = np.full(n, 0.05)
    k0 = np.full(n, 1.0)
    mat = rodopt.Material(EI=0.05, rhoS=0.2)
    straight = rodopt.ArcSpline(lengths, np.zeros(n))
    # a sudden release rings every stiff mode: the L-stable integrator lets it settle
    traj = simulate(lengths, k0, mat, start=straight, duration=15.0, damping=0.6,
                    integrator="euler")
    eq = rodopt.forward_statics(lengths, k0, mat, initial=straight)
    assert np.max(np.linalg.norm(traj.spline(-1).nodes() - eq.nodes(), axis=1)) < 1e-6 * 1.0
    assert traj.deviation(eq)[0] > 0.1


def test_pulled_and_released_rod_comes_back_to_the_sketch(curl):
    spline, _, result = curl
    traj = simulate(result, duration=12.0, tip_force=(0.0, -2.0), force_until=1.0, damping=0.6,
                    integrator="euler")
    dev = traj.deviation(spline)
    assert dev[np.searchsorted(traj.t, 1.0)] > 0.01
    assert dev[-1] < 1e-6 * spline.length


def test_a_translating_clamp_carries_the_rod_rigidly():
    n = 12
    rod = rodopt.ArcSpline(np.full(n, 0.1), np.linspace(-1, 2, n), theta0=0.2)
    mat = rodopt.Material(EI=0.3, rhoS=0.4, g=0.0)
    traj = simulate(rod.lengths, rod.curvatures, mat, theta0=0.2, duration=1.0, dt=0.01,
                    base_motion=lambda t: (0.5 * t, -0.2 * t, 0.2))
    np.testing.assert_allclose(traj.angles, np.broadcast_to(rod.angles(), traj.angles.shape),
                               rtol=0, atol=1e-11)
    np.testing.assert_allclose(traj.origin[-1], (0.5, -0.2), rtol=0, atol=1e-15)
    T = 0.5 * mat.rhoS * rod.length * (0.5**2 + 0.2**2)
    np.testing.assert_allclose(traj.kinetic, T, rtol=1e-9)


def test_a_shaken_clamp_moves_the_rod_and_damping_brings_it_back(curl):
    spline, _, result = curl

    def shake(t):
        a = 0.05 * math.sin(2 * math.pi * 2.0 * t) if t < 1.0 else 0.0
        return (a, 0.0, spline.theta0)

    traj = simulate(result, duration=15.0, base_motion=shake, damping=0.6, integrator="euler")
    dev = traj.deviation(spline)
    assert dev.max() > 0.02
    assert dev[-1] < 1e-6


# ---------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize("kwargs, match", [
    ({"duration": 0.0}, "duration: expected a positive"),
    ({"duration": -1.0}, "duration: expected a positive"),
    ({"duration": float("nan")}, "duration"),
    ({"duration": 1.0, "dt": 0.0}, "dt: expected a positive"),
    ({"duration": 1.0, "dt": 2.0}, "dt: expected at most the duration"),
    ({"duration": 1.0, "dt": 1e-9}, "at most"),
    ({"duration": 1.0, "tip_force": (float("inf"), 0.0)}, "tip_force"),
    ({"duration": 1.0, "force_until": 0.5}, "force_until: given"),
    ({"duration": 1.0, "damping": -0.1}, "damping"),
    ({"duration": 1.0, "velocity": [1.0, 2.0]}, "velocity: expected shape"),
    ({"duration": 1.0, "base_motion": 3.0}, "base_motion: expected a function"),
    ({"duration": 1.0, "base_motion": lambda t: (1.0, 0.0, -0.3)}, "base_motion: at t = 0"),
    ({"duration": 1.0, "base_motion": lambda t: (0.0, float("nan") if t > 0 else 0.0, -0.3)},
     "base_motion\\(.*\\): expected three finite"),
    ({"duration": 1.0, "integrator": "rk4"}, "integrator"),
])
def test_bad_input_is_named(curl, kwargs, match):
    _, _, result = curl
    with pytest.raises(rodopt.InputError, match=match):
        simulate(result, **kwargs)


def test_bad_rods_are_named(curl):
    spline, material, result = curl
    with pytest.raises(rodopt.InputError, match="rhoS: dynamics needs a positive"):
        simulate(spline.lengths, result.rest_curvatures, rodopt.Material(EI=1.0, rhoS=0.0),
                 duration=1.0)
    with pytest.raises(rodopt.InputError, match="InverseResult alone"):
        simulate(result, result.rest_curvatures, duration=1.0)
    with pytest.raises(rodopt.InputError, match="start: expected an ArcSpline with the rod"):
        simulate(result, start=rodopt.ArcSpline([1.0], [0.0]), duration=1.0)
    with pytest.raises(rodopt.InputError, match="start: expected the clamp angle"):
        simulate(result, start=rodopt.ArcSpline(spline.lengths, spline.curvatures), duration=1.0)


def test_a_violent_step_is_an_error_not_a_trajectory(curl):
    _, _, result = curl
    with pytest.raises(rodopt.SolverError, match="Newton did not converge"):
        simulate(result, duration=1.0, dt=1.0, tip_force=(0.0, 1e9))


def test_reference_frequency_limits():
    mat = rodopt.Material(EI=2.0, rhoS=0.5, g=0.0)
    assert reference_frequency(1.0, mat) == pytest.approx(BEAM**2 * 2.0)
    chain = rodopt.Material(EI=1e-30, rhoS=0.5, g=9.81)
    assert reference_frequency(2.0, chain) == pytest.approx(1.2024 * math.sqrt(9.81 / 2.0), rel=1e-4)


def test_dynamics_doc_code_runs(repo_root):
    import re

    text = (repo_root / "docs" / "dynamics.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, "docs/dynamics.md", "exec"), {"__name__": "doc"})


def test_the_two_mass_matrix_paths_agree():
    from rodopt.dynamics.modes import reduced_mass

    spline = rodopt.ArcSpline(np.full(7, 0.15), np.linspace(-3, 4, 7), theta0=0.4)
    direct = reduced_mass(spline.lengths, spline.angles(), 1.3)
    pulled_back = reduced_mass(spline.lengths, spline.angles(), 1.3, nodes=spline.nodes())
    np.testing.assert_allclose(direct, pulled_back, rtol=0, atol=1e-15 * np.abs(direct).max())
