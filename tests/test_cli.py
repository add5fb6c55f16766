"""The rodopt command line, driven through its entry function and real subprocesses."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rodopt.cli import main
from scene_files import run, scene_text, write_scene


def scene(tmp_path, name="rod", extra="", text=None, file=None):
    return write_scene(tmp_path, file=file or f"{name}.toml", text=text, name=name, extra=extra,
                       description="a small test rod")


def run_subprocess(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "rodopt", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd)


def read_result(out, name):
    text = (out / name / "result.json").read_text()
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))


def assert_nothing_written(out):
    assert not out.exists() or not any(out.iterdir()), list(out.iterdir())


# -- help ------------------------------------------------------------------------------


def test_help_documents_every_option(repo_root, capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "solve" in text and "--version" in text
    if not (repo_root / "src" / "rodopt" / "bench").exists():
        assert "bench" not in text
    with pytest.raises(SystemExit):
        main(["solve", "--help"])
    text = capsys.readouterr().out
    for option in ("SCENE", "--out", "--quiet", "--jobs", "--no-plots", "Exit status"):
        assert option in text


def test_no_command_prints_help(capsys):
    code, out, _ = run([], capsys)
    assert code == 2 and "solve" in out


def test_jobs_must_be_positive(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["solve", str(scene(tmp_path)), "--out", str(tmp_path / "o"), "--jobs", "0"])
    assert info.value.code == 2
    assert "expected a positive integer, got 0" in capsys.readouterr().err


def test_command_line_usage_errors_are_one_line(capsys):
    from rodopt import cli

    with pytest.raises(SystemExit) as exc:
        cli.main(["solve", "models/tail.toml", "--out", "unused", "--jobs", "0"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("rodopt: error: rodopt solve: argument --jobs/-j: expected a positive integer, got 0")


# -- bad scenes: exit 2, one line naming file, field, problem; nothing written ---------


MINIMAL = ("[sketch]\npoints = [[0, 0], [0.1, 0.02], [0.2, 0.0]]\n[material]\nEI = 1.0\nrhoS = 0.1\n"
           "[fit]\nsegments = 2\n")


BAD = {
    "malformed": (MINIMAL.replace("[material]", "[material"), "invalid TOML"),
    "unknown-key": (MINIMAL + "segmnets = 4\n",
                    "[fit].segmnets: unknown key; did you mean 'segments'?"),
    "nan-point": (MINIMAL.replace("[0.1, 0.02]", "[nan, 0.02]"),
                  "[sketch].points: expected finite coordinates, got nan in point 1 (x)"),
    "one-point": (MINIMAL.replace("[[0, 0], [0.1, 0.02], [0.2, 0.0]]", "[[0, 0]]"),
                  "[sketch].points: expected at least 2 points, got 1"),
    "missing-file": (MINIMAL.replace("points = [[0, 0], [0.1, 0.02], [0.2, 0.0]]",
                                     "file = \"data/none.csv\""),
                     "[sketch].file: no such file 'data/none.csv'"),
    "negative-EI": (MINIMAL.replace("EI = 1.0", "EI = -2.5"),
                    "[material].EI: expected a positive number, got -2.5"),
    "inverted-bounds": (MINIMAL + "[statics]\ncurvature_bounds = [1.0, -1.0]\n",
                        "[statics].curvature_bounds: expected lower <= upper, got [1.0, -1.0]"),
}


@pytest.mark.parametrize("kind", sorted(BAD))
def test_bad_scene_exits_2_with_one_line(tmp_path, capsys, kind):
    text, expected = BAD[kind]
    path = scene(tmp_path, text=text, file=f"{kind}.toml")
    out = tmp_path / "out"
    code, stdout, err = run(["solve", path, "--out", out], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"rodopt: error: {path}: ")
    assert expected in lines[0]
    assert "Traceback" not in err and stdout == ""
    assert_nothing_written(out)


def test_bad_csv_content(tmp_path, capsys):
    (tmp_path / "pts.csv").write_text("x,y\n0,0\n0.1,nan\n0.2,0\n")
    path = scene(tmp_path, text=MINIMAL.replace("points = [[0, 0], [0.1, 0.02], [0.2, 0.0]]",
                                                "file = \"pts.csv\""), file="csv.toml")
    code, _, err = run(["solve", path, "--out", tmp_path / "out"], capsys)
    assert code == 2
    assert err.strip() == (f"rodopt: error: {path}: [sketch].file: pts.csv: line 3: "
                           "expected finite numbers, got '0.1,nan'")
    assert_nothing_written(tmp_path / "out")


def test_svg_without_such_path(tmp_path, capsys):
    (tmp_path / "d.svg").write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">'
        '<path id="tail" d="M 10 10 C 20 30, 40 30, 60 10"/></svg>')
    text = MINIMAL.replace("points = [[0, 0], [0.1, 0.02], [0.2, 0.0]]",
                           "svg = \"d.svg\"\npath = \"tial\"")
    path = scene(tmp_path, text=text, file="svg.toml")
    code, _, err = run(["solve", path, "--out", tmp_path / "out"], capsys)
    assert code == 2
    line, = err.strip().splitlines()
    assert line.startswith(f"rodopt: error: {path}: [sketch].path: ")
    assert "tial" in line and "tail" in line
    assert "Traceback" not in err
    assert_nothing_written(tmp_path / "out")


def test_all_scenes_validated_before_any_is_solved(tmp_path, capsys):
    good = scene(tmp_path, "good")
    bad = scene(tmp_path, text=BAD["negative-EI"][0], file="bad.toml")
    code, _, err = run(["solve", good, bad, "--out", tmp_path / "out"], capsys)
    assert code == 2 and "bad.toml: [material].EI" in err
    assert_nothing_written(tmp_path / "out")


def test_duplicate_scene_names(tmp_path, capsys):
    a = scene(tmp_path, "same", file="a.toml")
    b = scene(tmp_path, "same", file="b.toml")
    code, _, err = run(["solve", a, b, "--out", tmp_path / "out"], capsys)
    assert code == 2 and "'same' is also the name of" in err


SEGMENTS_SCENE = """\
[sketch]
points = [[0, 0], [0.5, 0.1], [1, 0.3], [1.5, 0.4]]
[fit]
segments = {segments}
[material]
EI = 1.0
rhoS = 0.1
"""


def test_cli_huge_segments_and_sweep_are_refused_at_load(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(SEGMENTS_SCENE.format(segments=10**7))
    proc = run_subprocess("solve", scene, "--out", tmp_path / "out", "--quiet")
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"rodopt: error: {scene}: [fit].segments: expected an "
                                   "integer <= 16384, got 10000000")
    scene.write_text(SEGMENTS_SCENE.format(segments=3) + "[output]\nsweep = 100000000\n")
    proc = run_subprocess("solve", scene, "--out", tmp_path / "out", "--quiet")
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"rodopt: error: {scene}: [output].sweep: expected an "
                                   "integer <= 1000, got 100000000")
    assert not (tmp_path / "out").exists()


def test_cli_scene_is_a_directory(tmp_path):
    folder = tmp_path / "d.toml"
    folder.mkdir()
    proc = run_subprocess("solve", folder, "--out", tmp_path / "out")
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"rodopt: error: {folder}: expected a scene file, got a folder"


def test_cli_out_is_a_file(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(SEGMENTS_SCENE.format(segments=3))
    target = tmp_path / "afile"
    target.write_text("")
    for out in (target, target / "sub"):
        proc = run_subprocess("solve", scene, "--out", out, "--quiet", "--no-plots")
        assert proc.returncode == 2
        assert "Traceback" not in proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("rodopt: error: --out: ")
    assert target.read_text() == ""


# -- good scenes ------------------------------------------------------------------------


REQUIRED = ("rest_curvatures", "lengths", "theta0", "origin", "stable", "critical_stiffness",
            "min_eigenvalue", "residual", "fit", "equilibrium", "solver", "timings")


def test_solve_writes_result_and_pictures(tmp_path, capsys):
    out = tmp_path / "out"
    code, stdout, err = run(["solve", scene(tmp_path, extra="[verify]\n"), "--out", out], capsys)
    assert code == 0, err
    result = read_result(out, "rod")
    for key in REQUIRED:
        assert key in result
    assert len(result["lengths"]) == 4 == len(result["rest_curvatures"])
    assert result["stable"] is True
    assert result["residual"] < 1e-10
    assert result["fit"]["rms_error"] >= 0 and result["fit"]["max_error"] >= result["fit"]["rms_error"]
    assert len(result["equilibrium"]["nodes"]) == 5
    assert result["verify"]["verified"] is True
    for stage in ("sketch", "fit", "inverse", "sweep", "verify", "plots", "total"):
        assert result["timings"][stage] >= 0
    files = sorted(p.name for p in (out / "rod").iterdir() if p.name != ".rodopt")
    assert (out / "rod" / ".rodopt").is_file()      # marks the folder as rodopt's
    assert files == ["curvature.png", "overview.png", "result.json", "stability.png"]
    assert result["outputs"] == ["result.json", "overview.png", "curvature.png", "stability.png"]
    for png in ("overview.png", "curvature.png", "stability.png"):
        assert (out / "rod" / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # progress lines per stage on stderr, the one-scene summary on stdout
    for stage in ("sketch", "fit", "inverse", "verify", "plots"):
        assert f"[rod] {stage} " in err
    assert "rod: stable" in stdout
    assert [p.name for p in out.iterdir()] == ["rod"]  # no temporary folder left


def test_quiet_prints_nothing(tmp_path, capsys):
    code, stdout, err = run(["solve", scene(tmp_path), "--out", tmp_path / "o", "--quiet"], capsys)
    assert code == 0 and stdout == "" and err == ""


def test_stages_are_skipped_when_not_asked_for(tmp_path, capsys):
    extra = "[statics]\nstability = \"none\"\n[output]\nplots = []\n"
    out = tmp_path / "out"
    code, _, err = run(["solve", scene(tmp_path, extra=extra), "--out", out], capsys)
    assert code == 0, err
    result = read_result(out, "rod")
    assert set(result["timings"]) == {"sketch", "fit", "inverse", "total"}
    assert result["stable"] is None and result["critical_stiffness"] is None
    assert result["verify"] is None and result["stability_sweep"] is None
    assert result["solver"]["method"] == "closed-form"
    assert sorted(p.name for p in (out / "rod").iterdir()) == [".rodopt", "result.json"]


def test_unbounded_scene_builds_no_nlp(tmp_path, capsys):
    out = tmp_path / "out"
    assert run(["solve", scene(tmp_path), "--out", out, "--no-plots"], capsys)[0] == 0
    solver = read_result(out, "rod")["solver"]
    assert solver["method"] == "closed-form" and solver["iterations"] == 0


def test_given_tangents_are_used(tmp_path, capsys):
    text = scene_text(name="tan", description="a small test rod").replace(
        "[fit]", "tangents = [[1, 0.3], [1, 0.15], [1, 0], [1, -0.2], [1, -0.4]]\n[fit]")
    out = tmp_path / "out"
    assert run(["solve", scene(tmp_path, text=text, file="tan.toml"), "--out", out,
                "--no-plots"], capsys)[0] == 0
    result = read_result(out, "tan")
    assert result["sketch"]["tangents_given"] is True
    assert math.isclose(result["theta0"], math.atan2(0.3, 1.0), rel_tol=1e-12)


def test_bounded_scenes_reuse_the_solver(tmp_path, capsys):
    extra = "[statics]\nmethod = \"nlp-angles\"\nrest_curvature_bounds = [-0.5, 0.5]\n"
    a = scene(tmp_path, "a", extra=extra)
    b = scene(tmp_path, "b", extra=extra.replace("0.5]", "0.6]"))
    out = tmp_path / "out"
    code, stdout, err = run(["solve", a, b, "--out", out, "--no-plots"], capsys)
    assert code == 0, err
    ra, rb = read_result(out, "a"), read_result(out, "b")
    assert ra["solver"]["method"] == rb["solver"]["method"] == "nlp-angles"
    assert rb["solver"]["build_time"] == 0.0   # built for "a", reused for "b"
    assert max(abs(k) for k in ra["rest_curvatures"]) <= 0.5 + 1e-8
    assert ra["shape_error"] > 0
    # several scenes: a summary table
    assert "scene" in stdout and "EI_c (N m^2)" in stdout and "2 of 2 scenes solved" in stdout


def test_infeasible_scene_fails_alone(tmp_path, capsys):
    good = scene(tmp_path, "good")
    bad = scene(tmp_path, "bad", extra="[statics]\nmethod = \"closed-form\"\n"
                                      "rest_curvature_bounds = [-0.01, 0.01]\n")
    out = tmp_path / "out"
    code, _, err = run(["solve", good, bad, "--out", out, "--no-plots", "--quiet"], capsys)
    assert code == 2
    line, = err.strip().splitlines()
    assert line.startswith(f"rodopt: error: {bad}: [statics]: ")
    assert sorted(p.name for p in out.iterdir()) == ["good"]


def test_rerun_replaces_previous_output(tmp_path, capsys):
    path, out = scene(tmp_path), tmp_path / "out"
    run(["solve", path, "--out", out, "--quiet"], capsys)
    (out / "rod" / "stale.txt").write_text("old")
    assert run(["solve", path, "--out", out, "--quiet", "--no-plots"], capsys)[0] == 0
    assert sorted(p.name for p in (out / "rod").iterdir()) == [".rodopt", "result.json"]
    assert [p.name for p in out.iterdir()] == ["rod"]


def test_parallel_jobs_keep_scene_order(tmp_path, capsys):
    paths = [scene(tmp_path, name) for name in ("zeta", "alpha", "mid")]
    out = tmp_path / "out"
    code, stdout, err = run(["solve", *paths, "--out", out, "--jobs", "2", "--no-plots"], capsys)
    assert code == 0, err
    rows = [line.split()[0] for line in stdout.splitlines()[2:5]]
    assert rows == ["zeta", "alpha", "mid"]
    assert sorted(p.name for p in out.iterdir()) == ["alpha", "mid", "zeta"]


def test_subprocess_python_m_rodopt(models_dir, tmp_path):
    out = tmp_path / "out"
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, "-m", "rodopt", "solve", str(models_dir / "cantilever.toml"),
                           "--out", str(out)], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = read_result(out, "cantilever")
    assert result["stable"] is True
    assert (out / "cantilever" / "overview.png").exists()
    bad = scene(tmp_path, text=BAD["negative-EI"][0], file="bad.toml")
    proc = subprocess.run([sys.executable, "-m", "rodopt", "solve", str(bad), "--out", str(out)],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 2
    assert proc.stderr == f"rodopt: error: {bad}: [material].EI: expected a positive number, got -2.5\n"


def test_shipped_scene_solves(tmp_path, capsys, shipped_scene):
    out = tmp_path / "out"
    code, _, err = run(["solve", shipped_scene, "--out", out, "--quiet"], capsys)
    assert code == 0, err
    result = read_result(out, shipped_scene.stem)
    assert result["residual"] < 1e-8
    for picture in result["outputs"][1:]:
        assert (out / shipped_scene.stem / picture).stat().st_size > 1000


def test_solver_failure_exits_3(tmp_path, capsys, monkeypatch):
    import rodopt.statics.inverse
    from rodopt.errors import SolverError

    def fail(*args, **kwargs):
        raise SolverError("IPOPT stopped with Maximum_Iterations_Exceeded after 3000 iterations",
                          {"status": "Maximum_Iterations_Exceeded"})

    monkeypatch.setattr(rodopt.statics.inverse, "inverse_statics", fail)
    path, out = scene(tmp_path), tmp_path / "out"
    code, _, err = run(["solve", path, "--out", out], capsys)
    assert code == 3
    assert err.strip().splitlines()[-1] == (f"rodopt: error: {path}: [statics]: IPOPT stopped "
                                            "with Maximum_Iterations_Exceeded after 3000 iterations")
    assert_nothing_written(out)


def test_failure_while_writing_leaves_nothing(tmp_path, capsys, monkeypatch):
    import rodopt.plot
    from rodopt.errors import RodoptError

    def broken(result, folder, *args, **kwargs):
        (Path(folder) / "overview.png").write_bytes(b"half")
        raise RodoptError("plot: disk full")

    monkeypatch.setattr(rodopt.plot, "draw", broken)
    out = tmp_path / "out"
    code, _, err = run(["solve", scene(tmp_path), "--out", out, "--quiet"], capsys)
    assert code == 2 and "plot: disk full" in err
    assert list(out.iterdir()) == []
