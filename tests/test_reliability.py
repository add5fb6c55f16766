"""Defects a new user's trial found (one regression test each), and signals."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import rodopt
from rodopt.cli import main
from scene_files import run, write_scene

def temporary_folders(folder):
    return [p.name for p in Path(folder).iterdir() if p.suffix in (".tmp", ".old")]


# -- output folders ------------------------------------------------------------------

def test_out_never_replaces_a_folder_rodopt_did_not_write(tmp_path, capsys):
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "main.py").write_text("print('mine')\n")
    path = write_scene(tmp_path, name="src")
    code, _, err = run(["solve", path, "--out", tmp_path, "--quiet"], capsys)
    assert code == 2
    assert "was not written by rodopt" in err and err.count("\n") == 1
    assert (tmp_path / "src" / "main.py").read_text() == "print('mine')\n"


def test_out_never_replaces_a_plain_file(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "rod").write_text("notes\n")
    code, _, err = run(["solve", write_scene(tmp_path), "--out", out, "--quiet"], capsys)
    assert code == 2 and "is not a folder rodopt wrote" in err
    assert (out / "rod").read_text() == "notes\n"


def test_rerun_replaces_what_rodopt_wrote(tmp_path, capsys):
    path, out = write_scene(tmp_path), tmp_path / "o"
    assert run(["solve", path, "--out", out, "--quiet"], capsys)[0] == 0
    assert (out / "rod" / ".rodopt").is_file()
    assert run(["solve", path, "--out", out, "--quiet"], capsys)[0] == 0
    assert not temporary_folders(out)


def test_empty_out_is_refused(tmp_path, capsys):
    code, _, err = run(["solve", write_scene(tmp_path), "--out", "", "--quiet"], capsys)
    assert code == 2 and "--out: expected a folder name, got an empty string" in err


def test_stale_temporary_folders_are_removed_by_the_next_run(tmp_path, capsys):
    out = tmp_path / "o"
    (out / ".rod.abc123.tmp").mkdir(parents=True)
    (out / ".rod.abc123.tmp" / "half.png").write_bytes(b"x")
    assert run(["solve", write_scene(tmp_path), "--out", out, "--quiet"], capsys)[0] == 0
    assert not temporary_folders(out)


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0,
                    reason="root may write anywhere: a read-only folder cannot be made here")
def test_read_only_out_is_detected_before_solving(tmp_path, capsys):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        tic = time.perf_counter()
        code, _, err = run(["solve", write_scene(tmp_path), "--out", out], capsys)
        assert code == 2 and "permission denied" in err
        assert "fit" not in err      # nothing was solved
        assert time.perf_counter() - tic < 60
    finally:
        out.chmod(0o755)


# -- input ---------------------------------------------------------------------------

def test_tangents_against_the_stroke_are_refused():
    t = np.linspace(0.0, 1.0, 8)
    points = np.column_stack((t, 0.1 * np.sin(t)))
    tangents = np.column_stack((np.ones(8), 0.1 * np.cos(t)))
    assert rodopt.fit_arcs(points, tangents).spline.length == pytest.approx(1.0, rel=0.01)
    with pytest.raises(rodopt.InputError, match="tangents: the tangent at point 0 makes 180 "
                                                "degrees with the chord"):
        rodopt.fit_arcs(points, -tangents)


def test_decimal_comma_csv_is_read(tmp_path):
    path = tmp_path / "comma.csv"
    path.write_text("x;y\n0,010345;0,010749\n0,02;0,015\n0,03;0,018\n")
    np.testing.assert_allclose(rodopt.load_csv(path), [[0.010345, 0.010749], [0.02, 0.015],
                                                       [0.03, 0.018]])


def test_zero_tangent_columns_say_so(tmp_path, capsys):
    (tmp_path / "t.csv").write_text("0,0,1,0\n1,0,0,0\n2,0,1,0\n")
    path = write_scene(tmp_path, sketch='file = "t.csv"', extra="")
    path.write_text(path.read_text().replace("segments = 4", "method = \"closed-form\""))
    code, _, err = run(["solve", path, "--out", tmp_path / "o", "--quiet"], capsys)
    assert code == 2
    assert "[sketch].tangents: expected non-zero vectors, got [0.0, 0.0] at row 1" in err
    assert "RuntimeWarning" not in err


def test_corner_angle_is_checked_in_degrees(tmp_path, capsys):
    path = write_scene(tmp_path)
    path.write_text(path.read_text().replace("segments = 4", "segments = 4\ncorner_angle = 1000"))
    code, _, err = run(["solve", path, "--out", tmp_path / "o"], capsys)
    assert code == 2 and "[fit].corner_angle: expected a number <= 180 (degrees), got 1000" in err


def test_equal_rest_bounds_follow_the_api_rule(tmp_path, capsys):
    path = write_scene(tmp_path, extra="[statics]\nrest_curvature_bounds = [1, 1]\n")
    code, _, err = run(["solve", path, "--out", tmp_path / "o", "--quiet", "--no-plots"], capsys)
    assert code == 0, err
    rest = json.loads((tmp_path / "o" / "rod" / "result.json").read_text())["rest_curvatures"]
    np.testing.assert_allclose(rest, 1.0)


def test_scene_name_from_an_unusual_file_name(tmp_path, capsys):
    path = write_scene(tmp_path, file="my scene é.toml", name=None)
    code, _, err = run(["solve", path, "--out", tmp_path / "o", "--quiet", "--no-plots"], capsys)
    assert code == 0, err
    assert (tmp_path / "o" / "my-scene-e" / "result.json").is_file()


def test_summary_fit_rms_is_the_distance_to_the_sketch(tmp_path, capsys):
    rng = np.random.default_rng(3)
    cloud = rng.uniform(0, 1, (200, 2))
    sketch = "points = " + json.dumps(cloud.tolist())
    one = write_scene(tmp_path, file="a.toml", name="a", sketch=sketch)
    two = write_scene(tmp_path, file="b.toml", name="b")
    code, out, _ = run(["solve", one, two, "--out", tmp_path / "o", "--no-plots"], capsys)
    result = json.loads((tmp_path / "o" / "a" / "result.json").read_text())
    row = next(line for line in out.splitlines() if line.startswith("a "))
    assert f"{result['fit']['rms_distance']:.3g}" in row.split()
    assert result["fit"]["rms_distance"] > 3 * result["fit"]["rms_error"]   # 0.28 against 0.031 m


def test_summary_flags_a_verify_distance_above_tolerance(tmp_path, capsys):
    from rodopt.cli import _table

    rows = [{"scene": "s", "N": 3, "fit_rms": 0.1, "stable": True, "EI": 1.0, "EI_c": 0.5,
             "residual": 1e-12, "verify": 0.02, "verified": False, "time": 0.1}]
    assert "0.02 (> tol)" in _table(rows)


def test_verify_that_does_not_converge_is_reported_not_fatal(tmp_path, capsys, monkeypatch):
    import rodopt.statics

    def stuck(*args, **kwargs):
        raise rodopt.SolverError("forward_statics: no convergence in 200 iterations", {})

    monkeypatch.setattr(rodopt.statics, "forward_statics", stuck)
    path = write_scene(tmp_path, extra="[verify]\n")
    code, _, err = run(["solve", path, "--out", tmp_path / "o", "--no-plots"], capsys)
    assert code == 0, err
    verify = json.loads((tmp_path / "o" / "rod" / "result.json").read_text())["verify"]
    assert verify["verified"] is False and "no convergence" in verify["error"]


def test_bench_rejects_non_positive_sizes(tmp_path, capsys):
    code, _, err = run(["bench", "--max-n", "-5", "--out", tmp_path / "b"], capsys)
    assert code == 2 and "max_n: expected a positive number, got -5" in err
    assert not (tmp_path / "b").exists()


def test_bench_help_names_every_formulation(capsys):
    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in ("closed-form", "nlp-curvature", "nlp-angles", "nlp-reduced", "scipy"):
        assert name in text


# -- signals -------------------------------------------------------------------------

def default_signals():
    """In a child before exec: SIGINT and SIGTERM at their defaults, as from a terminal."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _solve_and_signal(models, out, sig, after, jobs):
    args = [sys.executable, "-m", "rodopt", "solve", *map(str, models), "--out", str(out),
            "--quiet", "--jobs", str(jobs)]
    # the child gets the default SIGINT and SIGTERM dispositions, as from a terminal (a test
    # runner started in the background ignores SIGINT, and its children inherit that: Python
    # then installs no KeyboardInterrupt handler), and the signal comes once the first scene
    # is written (rodopt is past its start-up then)
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=default_signals)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if out.is_dir() and any(p.is_dir() and not p.name.startswith(".") for p in out.iterdir()):
            break
        time.sleep(0.05)
    time.sleep(after)
    os.killpg(proc.pid, sig)            # as a terminal's Ctrl-C reaches the whole group
    tic = time.monotonic()
    try:
        _, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("rodopt did not exit within 20 s of the signal")
    return proc.returncode, err, time.monotonic() - tic


@pytest.mark.parametrize("sig,jobs,after", [(signal.SIGINT, 2, 0.5), (signal.SIGTERM, 1, 0.3)],
                         ids=["sigint-jobs2", "sigterm-one-process"])
def test_signals_leave_no_temporary_folder(models_dir, tmp_path, sig, jobs, after):
    models = sorted(models_dir.glob("*.toml"))
    out = tmp_path / "o"
    code, err, waited = _solve_and_signal(models, out, sig, after, jobs)
    if code == 0:
        pytest.skip(f"every scene was solved before the signal arrived ({err[-200:]!r})")
    assert code == 130 and "rodopt: interrupted" in err
    assert waited < 5.0
    assert not out.exists() or not temporary_folders(out)
    for folder in (out.iterdir() if out.exists() else []):
        assert (folder / "result.json").is_file() and (folder / ".rodopt").is_file()


def test_a_million_point_sketch_is_decimated_and_fits_to_tolerance():
    """Defect 15: the raw sketch is block-averaged to FitOptions.max_points (ends exact),
    so the cost follows max_points; the fit still meets its tolerance."""
    t = np.linspace(0.0, 1.0, 1_000_000)
    points = np.column_stack((t, 0.2 * np.sin(3 * t)))
    fit = rodopt.fit_arcs(points, tolerance=1e-4)
    dec = fit.stats["decimated"]
    assert dec["points"] == 1_000_000 and dec["kept"] <= 20000 and dec["block"] == 51
    assert fit.max_error <= 1e-4
    np.testing.assert_allclose(fit.spline.origin, points[0], atol=1e-4)   # the fit floats its ends
    np.testing.assert_allclose(fit.spline.nodes()[-1], points[-1], atol=1e-4)
    # the exact curve near the spline: a dense exact sample against the spline's samples
    s = fit.spline.sample(4001)
    assert np.max(np.abs(s[:, 1] - 0.2 * np.sin(3 * s[:, 0]))) <= 2e-4
    small = rodopt.fit_arcs(points[::50], tolerance=1e-4)
    assert small.stats["decimated"] is None
