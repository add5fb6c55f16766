"""Export to PyElastica: the resampled rest curvatures, and PyElastica settling the rod on the sketch.

The resampling tests need only numpy. The settling tests need PyElastica (the
``elastica`` extra) and are skipped without it.

Why the landing tolerance is not machine precision: rodopt's rod is a chain of
arcs (a super-circle), and ``k0`` makes the *super-circle* hang exactly in the
sketch. A continuous rod with the same piecewise-constant ``k0`` bends inside
each arc (its curvature follows the moment, the super-circle's cannot), so it
hangs slightly off the sketch: this floor is measured here independently with
rodopt's forward statics on every arc split in 32 (1.85e-3 L for the curl, N =
20 arcs). PyElastica's Cosserat rod converges to that continuous rod, with an
error of its own that halves with h (5.7e-3 L to the continuous rod at 40
elements, 2.9e-3 L at 80; mostly a rotation at the root: the clamp holds the
first element along the sketch's chord, where the continuous rod turns
slightly differently), plus stretching and shear (strains
about 1e-3 at r = L/100). Measured distance of the settled rod to the sketch at
40 elements: 3.9e-3 L (1.1e-3 L at 80); without the rest curvatures the rod
hangs 1.2 L away.
"""

import dataclasses
import re
import subprocess
import sys

import numpy as np
import pytest

import rodopt
from rodopt.dynamics.elastica import to_pyelastica, voronoi_rest_angles
from rodopt.errors import InputError


@pytest.fixture(scope="module")
def curl():
    """A curled sketch of 20 arcs, EI / (q L^3) = 0.1, and its stable rest curvatures."""
    s = np.linspace(0.0, 1.0, 21)
    spline = rodopt.ArcSpline(np.diff(s), 2.5 * np.sin(5 * s[:-1]) + 0.3, theta0=-0.3)
    material = rodopt.Material(EI=0.1 * 9.81, rhoS=1.0)
    result = rodopt.inverse_statics(spline, material)
    assert result.stable and material.EI / (material.q * spline.length**3) == pytest.approx(0.1)
    return spline, result


# ---------------------------------------------------------------------------
# resampling (numpy only)


def _overlap_integral(lengths, k0, a, b):
    """Independent reference: sum over arcs of k0 times the overlap of [a, b] with the arc."""
    edges = np.concatenate(([0.0], np.cumsum(lengths)))
    overlap = np.clip(np.minimum(edges[1:], b) - np.maximum(edges[:-1], a), 0.0, None)
    return float(np.sum(k0 * overlap))


def test_rest_angles_integrate_k0_exactly(curl):
    spline, result = curl
    k0, L = result.rest_curvatures, spline.length
    tol = 1e-13 * np.abs(k0).max() * L
    for n in (7, 40, 83):  # grids that do and do not line up with the arcs
        rod = to_pyelastica(result, n)
        h = L / n
        assert rod.rest_kappa.shape == (3, n - 1) and not rod.rest_kappa[1:].any()
        # the integral of the resampled field is int k0 over [h/2, L - h/2] ...
        total = np.sum(rod.rest_kappa[0] * rod.voronoi_lengths)
        assert total == pytest.approx(_overlap_integral(spline.lengths, k0, h / 2, L - h / 2),
                                      abs=tol)
        # ... which is int k0 over the rod minus the end half-elements (here within one arc)
        if h / 2 < min(spline.lengths[0], spline.lengths[-1]):
            whole = np.sum(k0 * spline.lengths)
            assert total == pytest.approx(whole - (k0[0] + k0[-1]) * h / 2, abs=tol)
        # and each Voronoi domain holds its own integral
        expected = [_overlap_integral(spline.lengths, k0, (j + 0.5) * h, (j + 1.5) * h)
                    for j in range(n - 1)]
        np.testing.assert_allclose(rod.rest_angles, expected, rtol=0, atol=tol)


def test_constant_rest_curvature_gives_the_constant():
    lengths = np.array([0.3, 0.1, 0.45, 0.15])
    angles = voronoi_rest_angles(lengths, np.full(4, -1.7), 25)
    np.testing.assert_allclose(angles / (lengths.sum() / 25), -1.7, rtol=1e-13)


def test_constant_curvature_circle_exports_its_discrete_curvature():
    """A circle that is its own rest shape: rest_kappa is the angle per chord-based Voronoi length."""
    spline = rodopt.ArcSpline(np.full(5, 0.2), np.full(5, 2.0))
    result = rodopt.inverse_statics(spline, rodopt.Material(EI=1.0, rhoS=1.0, g=0.0))
    rod = to_pyelastica(result, 10)
    h = 0.1
    np.testing.assert_allclose(rod.rest_kappa[0], 2.0 * h / (2.0 / 2.0 * np.sin(2.0 * h / 2)),
                               rtol=1e-12)  # chord = 2 sin(k h / 2) / k
    np.testing.assert_allclose(rod.position[:2].T, spline.sample(11), atol=1e-15)


def test_section_is_consistent_with_the_material(curl):
    spline, result = curl
    mat = result.material
    for kwargs in ({}, {"radius": 0.02}, {"density": 7800.0}, {"youngs_modulus": 2e9}):
        rod = to_pyelastica(result, **kwargs)
        r = rod.base_radius
        assert rod.youngs_modulus * np.pi * r**4 / 4 == pytest.approx(mat.EI, rel=1e-12)
        assert rod.density * np.pi * r**2 == pytest.approx(mat.rhoS, rel=1e-12)
    assert to_pyelastica(result).base_radius == pytest.approx(0.01 * spline.length)
    assert to_pyelastica(result, density=7800.0).density == pytest.approx(7800.0)
    assert to_pyelastica(result, youngs_modulus=2e9).youngs_modulus == pytest.approx(2e9)
    assert to_pyelastica(result).n_elements == 40
    np.testing.assert_array_equal(to_pyelastica(result).normal, [0.0, 0.0, 1.0])


def test_bad_input_is_named(curl):
    spline, result = curl
    with pytest.raises(InputError, match="result: expected an InverseResult, got ArcSpline"):
        to_pyelastica(spline)
    with pytest.raises(InputError, match="n_elements: expected an integer >= 2, got 1"):
        to_pyelastica(result, 1)
    with pytest.raises(InputError, match="disagree"):
        to_pyelastica(result, radius=0.01, density=1.0)
    with pytest.raises(InputError, match="radius: expected a positive number, got -1"):
        to_pyelastica(result, radius=-1.0)
    with pytest.raises(InputError, match="time_step: expected a positive number, got 0.0"):
        to_pyelastica(result).script(time_step=0.0)
    with pytest.raises(InputError, match="damping: expected a non-negative number, got -1.0"):
        to_pyelastica(result).settle(damping=-1.0)
    weightless = rodopt.inverse_statics(spline, rodopt.Material(EI=1.0, rhoS=0.0))
    with pytest.raises(InputError, match="material.rhoS: PyElastica needs a positive density"):
        to_pyelastica(weightless)


# ---------------------------------------------------------------------------
# PyElastica


@pytest.fixture(scope="module")
def elastica():
    return pytest.importorskip("elastica", reason="PyElastica is not installed "
                               "(pip install -e '.[elastica]')")


def _continuum_reference(spline, result, s, split=32):
    """Where a continuous rod with the same piecewise-constant k0 hangs (arcs split in 32)."""
    lengths = np.repeat(spline.lengths / split, split)
    eq = rodopt.forward_statics(lengths, np.repeat(result.rest_curvatures, split), result.material,
                                theta0=spline.theta0, initial=np.repeat(spline.curvatures, split))
    return eq.evaluate(s)[0]


def test_pyelastica_settles_on_the_sketch(curl, elastica):
    spline, result = curl
    rod = to_pyelastica(result, 40)
    # the built rod has the exported convention: PyElastica's own kappa of the start
    # shape (every element inside one arc, so each chord has its midpoint's tangent)
    # times the Voronoi length is the sketch's int k ds over the domain, sign included
    from elastica.rod.cosserat_rod import _compute_bending_twist_strains

    built = rod.build()
    np.testing.assert_allclose(built.rest_voronoi_lengths, rod.voronoi_lengths, rtol=1e-14)
    np.testing.assert_array_equal(built.rest_kappa, rod.rest_kappa)
    kappa = np.zeros((3, 39))
    _compute_bending_twist_strains(built.director_collection, built.rest_voronoi_lengths, kappa)
    h = spline.length / 40
    turned = [_overlap_integral(spline.lengths, spline.curvatures, (j + 0.5) * h, (j + 1.5) * h)
              for j in range(39)]
    np.testing.assert_allclose(kappa[0] * rod.voronoi_lengths, turned, rtol=0, atol=1e-12)
    assert not kappa[1:].any()
    position, time = rod.settle()
    assert time < rod.settle_time  # stopped because it settled
    sketch = spline.evaluate(rod.arc_lengths)[0]
    landed = np.linalg.norm(position[:2].T - sketch, axis=1).max()
    assert np.abs(position[2]).max() < 1e-12  # stays in its plane
    floor = np.linalg.norm(_continuum_reference(spline, result, rod.arc_lengths) - sketch,
                           axis=1).max()
    assert 1e-3 < floor < 3e-3  # the continuous rod itself misses the sketch by this
    assert landed < 5e-3 * spline.length, landed  # measured 3.9e-3
    # the contrast: without the rest curvatures it hangs far from the sketch
    straight = dataclasses.replace(rod, rest_kappa=np.zeros_like(rod.rest_kappa))
    position, _ = straight.settle(final_time=4.0)
    missed = np.linalg.norm(position[:2].T - sketch, axis=1).max()
    assert missed > 0.2 * spline.length, missed
    assert missed > 50 * landed


def test_a_too_long_step_is_an_error_not_a_shape(curl, elastica):
    _, result = curl
    rod = to_pyelastica(result, 20)
    with pytest.raises(rodopt.errors.SolverError, match="PyElastica diverged at t = .*reduce time_step"):
        rod.settle(time_step=20 * rod.time_step, final_time=5000 * 20 * rod.time_step)


def test_script_runs_and_prints_the_distance(curl, elastica, tmp_path):
    _, result = curl
    path = tmp_path / "rod.py"
    path.write_text(to_pyelastica(result, 20).script(final_time=0.02))
    proc = subprocess.run([sys.executable, str(path)], capture_output=True, text=True,
                          timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    found = re.search(r"settled for ([0-9.e+-]+) s; max distance to the sketch: ([0-9.e+-]+) m",
                      proc.stdout)
    assert found, proc.stdout
    assert float(found.group(1)) == pytest.approx(0.02, rel=0.05)
    # 0.02 s of free fall would be 2 mm: the rest curvature holds the rod near its shape
    assert 0.0 < float(found.group(2)) < 2e-3
