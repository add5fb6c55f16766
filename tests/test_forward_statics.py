"""forward_statics: the globalised Newton ends in a minimum (leaving saddles), and reports bad
input and non-convergence."""

import numpy as np
import pytest

import rodopt
from rodopt.energy import potential
from rodopt.errors import InputError, SolverError


def test_forward_statics_is_a_minimum(wave, material):
    spline, mat = wave(), material
    k0 = rodopt.inverse_statics(spline, mat).rest_curvatures
    out = rodopt.forward_statics(spline.lengths, k0 + 0.3, mat, spline.theta0)
    e0 = potential(out, k0 + 0.3, mat)
    rng = np.random.default_rng(1)
    for _ in range(5):
        dk = 1e-3 * rng.standard_normal(spline.n_segments)
        assert potential(out.with_curvatures(out.curvatures + dk), k0 + 0.3, mat) > e0
    assert rodopt.stability_report(out, mat).stable


def test_forward_statics_leaves_a_saddle():
    """Upright straight column below the Greenhill load: an exact, unstable equilibrium."""
    n = 30
    up = rodopt.ArcSpline(np.full(n, 1.0 / n), np.zeros(n), theta0=np.pi / 2)
    ec = rodopt.critical_stiffness(up, 1.0, 1.0)
    mat = rodopt.Material(EI=0.5 * ec, rhoS=1.0, g=1.0)
    fw = rodopt.forward_statics(up.lengths, np.zeros(n), mat, np.pi / 2, initial=up,
                                full_output=True)
    out, info = fw.equilibrium, fw.stats
    assert info["saddle_escapes"] >= 1
    assert rodopt.stability_report(out, mat).stable
    assert out.nodes()[-1, 1] < 0.9          # it buckled
    # above the critical stiffness the column is a stable equilibrium and stays
    stiff = mat.with_EI(1.5 * ec)
    same = rodopt.forward_statics(up.lengths, np.zeros(n), stiff, np.pi / 2, initial=up)
    assert np.max(np.abs(same.nodes() - up.nodes())) <= 1e-12


def test_forward_statics_soft_heavy_spring():
    n = 30
    mat = rodopt.Material(EI=0.01, rhoS=1.0)
    fw = rodopt.forward_statics(np.full(n, 1.0 / n), np.full(n, 6.0), mat, full_output=True)
    out, info = fw.equilibrium, fw.stats
    assert info["shifts"] > 0 and info["relative_residual"] <= 1e-12
    assert rodopt.stability_report(out, mat).stable


def test_forward_statics_errors(material):
    mat = material
    with pytest.raises(InputError, match="lengths: expected at least 1 entries"):
        rodopt.forward_statics([], [], mat)
    with pytest.raises(InputError, match=r"rest_curvatures: expected shape \(3,\)"):
        rodopt.forward_statics([1, 1, 1], [0, 0], mat)
    with pytest.raises(InputError, match="rest_curvatures: expected finite values, got nan"):
        rodopt.forward_statics([1, 1], [0, np.nan], mat)
    with pytest.raises(InputError, match="material.EI"):
        rodopt.forward_statics([1, 1], [0, 0], rodopt.Material(EI=None, rhoS=1.0))
    with pytest.raises(InputError, match="initial: expected an ArcSpline with the same 2 lengths"):
        rodopt.forward_statics([1, 1], [0, 0], mat, initial=rodopt.ArcSpline([1, 2], [0, 0]))
    with pytest.raises(SolverError, match="no convergence in 1 iterations"):
        rodopt.forward_statics(np.full(20, 0.05), np.full(20, 6.0),
                               rodopt.Material(EI=0.01, rhoS=1.0), max_iter=1)


@pytest.mark.parametrize("max_iter", [0, -1, 2.5, "10", None, True])
def test_forward_statics_max_iter(max_iter):
    with pytest.raises(InputError, match="max_iter: expected an integer >= 1"):
        rodopt.forward_statics([0.1] * 10, [0.5] * 10, rodopt.Material(EI=1.0, rhoS=0.1), max_iter=max_iter)
