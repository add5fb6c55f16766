"""Regressions found by adversarial review: bad input gets a clear RodoptError,
exact answers stay exact, and the command line never prints a traceback."""

import subprocess
import sys

import numpy as np
import pytest

import rodopt
from rodopt import ArcSpline, Material
from rodopt.errors import InputError


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "rodopt", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd)


_SCENE = """\
[sketch]
points = [[0, 0], [0.5, 0.1], [1, 0.3], [1.5, 0.4]]
[fit]
segments = {segments}
[material]
EI = 1.0
rhoS = 0.1
"""


# -- fit_arcs -----------------------------------------------------------------

def test_fit_segments_above_max_segments_is_refused_before_any_work():
    pts = np.column_stack((np.linspace(0, 1, 50), np.zeros(50)))
    with pytest.raises(InputError, match=r"segments: expected an integer <= 16384"):
        rodopt.fit_arcs(pts, segments=10**7)
    opts = rodopt.FitOptions(max_segments=8)
    with pytest.raises(InputError, match=r"segments: expected an integer <= 8 .*max_segments"):
        rodopt.fit_arcs(pts, segments=9, options=opts)


def test_fit_is_translation_invariant():
    s = np.linspace(0, 1, 50)
    pts = np.column_stack((s, 0.3 * np.sin(2 * s)))
    ref = rodopt.fit_arcs(pts, segments=5)
    for offset in (1e6, 1e9):
        moved = rodopt.fit_arcs(pts + offset, segments=5)
        # rounding of the coordinates themselves is ~ offset * 1e-16
        assert moved.max_error == pytest.approx(ref.max_error, abs=1e-6 + offset * 1e-14)
        np.testing.assert_allclose(moved.spline.curvatures, ref.spline.curvatures,
                                   atol=1e-4 + offset * 1e-13)


# -- validation helpers -----------------------------------------------------

@pytest.mark.parametrize("make", [
    lambda: ArcSpline([True, True], [0.0, 0.0]),
    lambda: ArcSpline([1.0, 1.0], np.array([False, True])),
    lambda: rodopt.fit_arcs(np.array([[False, False], [True, False], [True, True]]), segments=2),
])
def test_boolean_arrays_are_not_numbers(make):
    with pytest.raises(InputError, match="expected an array of real numbers, got booleans"):
        make()


# -- inverse statics ----------------------------------------------------------

_S = ArcSpline([0.1] * 10, [0.5] * 10)
_M = Material(EI=1.0, rhoS=0.1)


@pytest.mark.parametrize("bounds", [{"a": 1, "b": 2}, {0, 1}, (False, True), ([True] * 10, None)])
def test_bounds_of_the_wrong_kind(bounds):
    with pytest.raises(InputError, match="rest_curvature_bounds"):
        rodopt.inverse_statics(_S, _M, rest_curvature_bounds=bounds)


def test_stiffness_bounds_of_the_wrong_kind():
    with pytest.raises(InputError, match="stiffness_bounds"):
        rodopt.inverse_statics(_S, Material(EI=None, rhoS=1.0), stiffness="softest",
                               stiffness_bounds={"lo": 1, "hi": 2})


@pytest.mark.parametrize("spline, rhoS", [
    (_S, 0.0),                                                      # weightless
    (ArcSpline([0.1] * 10, [0.0] * 10, theta0=-np.pi / 2), 1.0),    # hanging straight down
])
def test_softest_with_shape_tolerance_and_no_critical_stiffness(spline, rhoS):
    # every EI > 0 is stable: there is no softest EI, as with shape_tolerance = 0
    for tol in (0.0, 0.01):
        with pytest.raises(InputError, match="stable equilibrium for every EI > 0"):
            rodopt.inverse_statics(spline, Material(EI=None, rhoS=rhoS), stiffness="softest",
                                   shape_tolerance=tol)


@pytest.mark.parametrize("n", [1, 2, 3, 10])
def test_horizontal_straight_rod_has_zero_critical_stiffness(n):
    spline = ArcSpline([1.0] * n, [0.0] * n)
    assert rodopt.critical_stiffness(spline, 1.0) == 0.0
    report = rodopt.stability_report(spline, Material(EI=1.0, rhoS=1.0))
    assert report.critical_stiffness == 0.0 and report.min_eigenvalue == 1.0


# -- forward statics ----------------------------------------------------------

@pytest.mark.parametrize("max_iter", [0, -1, 2.5, "10", None, True])
def test_forward_statics_max_iter(max_iter):
    with pytest.raises(InputError, match="max_iter: expected an integer >= 1"):
        rodopt.forward_statics([0.1] * 10, [0.5] * 10, _M, max_iter=max_iter)


# -- material -----------------------------------------------------------------

def test_from_section_overflow_is_an_input_error():
    with pytest.raises(InputError, match="EI: expected a finite number"):
        Material.from_section(1e300, 1e100, 1.0)


# -- command line -------------------------------------------------------------

def test_cli_out_is_a_file(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(_SCENE.format(segments=3))
    target = tmp_path / "afile"
    target.write_text("")
    for out in (target, target / "sub"):
        proc = _cli("solve", scene, "--out", out, "--quiet", "--no-plots")
        assert proc.returncode == 2
        assert "Traceback" not in proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("rodopt: error: --out: ")
    assert target.read_text() == ""


def test_cli_scene_is_a_directory(tmp_path):
    folder = tmp_path / "d.toml"
    folder.mkdir()
    proc = _cli("solve", folder, "--out", tmp_path / "out")
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"rodopt: error: {folder}: expected a scene file, got a folder"


def test_cli_huge_segments_and_sweep_are_refused_at_load(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(_SCENE.format(segments=10**7))
    proc = _cli("solve", scene, "--out", tmp_path / "out", "--quiet")
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"rodopt: error: {scene}: [fit].segments: expected an "
                                   "integer <= 16384, got 10000000")
    scene.write_text(_SCENE.format(segments=3) + "[output]\nsweep = 100000000\n")
    proc = _cli("solve", scene, "--out", tmp_path / "out", "--quiet")
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"rodopt: error: {scene}: [output].sweep: expected an "
                                   "integer <= 1000, got 100000000")
    assert not (tmp_path / "out").exists()


def test_scene_segment_cap_is_the_fitter_default():
    from rodopt.io.scene import MAX_SEGMENTS

    assert MAX_SEGMENTS == rodopt.FitOptions().max_segments


def test_command_line_usage_errors_are_one_line(capsys):
    from rodopt import cli

    with pytest.raises(SystemExit) as exc:
        cli.main(["solve", "models/tail.toml", "--out", "unused", "--jobs", "0"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("rodopt: error: rodopt solve: argument --jobs/-j: expected a positive integer, got 0")
