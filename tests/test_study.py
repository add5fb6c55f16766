"""Studies (rodopt.study, ``rodopt study``): grid expansion and validation, the table, the
same values serially, on a process pool and on a Dask LocalCluster, resuming after an
interruption (--limit, SIGINT, SIGKILL), error rows, the Hershey source."""

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
import pyarrow.parquet as pq  # noqa: E402

import rodopt  # noqa: E402
from rodopt.cli import main  # noqa: E402
from rodopt.errors import StudyError  # noqa: E402
from rodopt.study import Study, load_study, parse_study  # noqa: E402
from rodopt.study.case import TIMING_COLUMNS  # noqa: E402
from rodopt.study.spec import MAX_CASES, expand_grid, grid_size  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "models" / "studies"

SMALL = """
name = "small"
[[source]]
hershey = "scriptc"
scale = 0.005
max_sketches = 8
[[source]]
folder = "strokes"
scale = 0.01
[grid]
EI = [2e-6, 1e-4]
rhoS = 0.01
segments = 6
rest_curvature_bounds = ["none", [-40, 40]]
[run]
chunk = 5
"""


def _write(folder, text, name="study.toml"):
    path = Path(folder) / name
    path.write_text(text, encoding="utf-8")
    return path


def _strokes(folder):
    """A good stroke, a zig-zag whose 7 corners 6 arcs cannot split, an unreadable file."""
    d = Path(folder) / "strokes"
    d.mkdir(exist_ok=True)
    t = np.linspace(0, 1, 9)
    (d / "arc.csv").write_text("\n".join(f"{math.cos(2 * a):.6f},{math.sin(2 * a):.6f}"
                                         for a in t))
    zig = [(0.1 * i, (i % 2) * 1.0) for i in range(15)]
    (d / "zigzag.csv").write_text("\n".join(f"{x},{y}" for x, y in zig))
    (d / "broken.csv").write_text("1,2,3,4,5\nnot numbers\n")
    (d / "hook.svg").write_text('<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 40 40">'
                                '<path id="hook" d="M 5 5 C 30 5 35 30 20 35"/></svg>')
    return d


def _values(table):
    """Rows without timings, keyed by case key (order aside)."""
    rows = table.drop_columns(list(TIMING_COLUMNS)).to_pylist()
    return {r["key"]: r for r in rows}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    folder = tmp_path_factory.mktemp("small")
    _strokes(folder)
    return _write(folder, SMALL)


@pytest.fixture(scope="module")
def serial(small, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "out"
    assert main(["study", str(small), "--out", str(out), "--quiet"]) == 0
    return out


# ---------------------------------------------------------------------------
# study files and the grid


def test_grid_expansion_order_and_section(tmp_path):
    data = {"source": {"hershey": "futural", "scale": 0.005},
            "grid": {"young": [1e9, 3e9], "radius": 5e-4, "density": 1150.0,
                     "segments": [4, 8, 16], "rest_curvature_bounds": [[-1, 1], "none"]}}
    spec = parse_study(data, str(tmp_path / "s.toml"))
    assert grid_size(spec) == 2 * 3 * 2
    points = expand_grid(spec)
    assert len(points) == 12
    # the last key varies fastest
    assert [p["rest_curvature_bounds"] for p in points[:2]] == [(-1.0, 1.0), None]
    assert [p["segments"] for p in points[:6:2]] == [4, 8, 16]
    assert points[0]["young"] == 1e9 and points[6]["young"] == 3e9
    # EI = E pi r^4 / 4 and rhoS = density pi r^2, by hand
    assert points[6]["EI"] == pytest.approx(3e9 * 3.141592653589793 * 6.25e-14 / 4, rel=1e-15)
    assert points[6]["rhoS"] == pytest.approx(1150 * 3.141592653589793 * 2.5e-7, rel=1e-15)


def test_cases_are_sketch_major_and_keys_distinct(small):
    study = Study.load(small)
    cases = study.cases()
    sketches = study.sketches()
    assert len(cases) == len(sketches) * 4
    assert [c.inputs["sketch"] for c in cases[:5]] == [sketches[0].sketch] * 4 + \
        [sketches[1].sketch]
    assert len({c.key for c in cases}) == len(cases)
    # the key is the inputs and the version: the same study loaded again gives the same keys
    assert [c.key for c in Study.load(small).cases()] == [c.key for c in cases]


@pytest.mark.parametrize("body, message", [
    ('[[source]]\nhershey = "futurall"\nscale = 0.005\n[grid]\nEI = 1e-4\nrhoS = 0.01\n'
     'segments = 4\n', r"\[source\.0\]\.hershey: .*'futurall'.*did you mean 'futural'"),
    ('source = "nowhere.toml"\n[grid]\nEI = 1e-4\n',
     r"\[source\.0\]\.scenes: no such scene file 'nowhere.toml'"),
    ('source = "nowhere"\n[grid]\nEI = 1e-4\n', r"unknown source 'nowhere'"),
    ('[[source]]\nwikipedia = "x"\n[grid]\nEI = 1e-4\n',
     r"\[source\.0\]\.wikipedia: unknown key"),
    ('[[source]]\nhershey = "futural"\nscale = 0.005\n[grid]\nEI = []\nrhoS = 0.01\n'
     'segments = 4\n', r"\[grid\]\.EI: expected at least one value, got \[\]"),
    ('[[source]]\nhershey = "futural"\nscale = 0.005\n[grid]\n',
     r"\[grid\]: expected at least one parameter, got an empty table"),
    ('[[source]]\nhershey = "futural"\nscale = 0.005\n[grid]\nEI = 1e-4\nrhoS = 0.01\n',
     r"\[grid\]: expected segments or tolerance, got neither"),
    ('[[source]]\nhershey = "futural"\nscale = 0.005\n[grid]\nEI = -1\nrhoS = 0.01\n'
     'segments = 4\n', r"\[grid\]\.EI: expected a positive number, got -1"),
    ('[[source]]\nhershey = "futural"\nscale = 0.005\n[grid]\nEI = 1e-4\nrhoS = 0.01\n'
     'segments = 4\nmethod = "nlp-angels"\n', r"\[grid\]\.method: .*did you mean 'nlp-angles'"),
    ('[[source]]\nhershey = []\nscale = 0.005\n[grid]\nEI = 1e-4\nrhoS = 0.01\nsegments = 4\n',
     r"\[source\.0\]\.hershey: expected a font name, a list of them or \"\*\", got \[\]"),
    ('output = 3\n[[source]]\nhershey = "futural"\nscale = 0.005\n[grid]\nEI = 1e-4\n'
     'rhoS = 0.01\nsegments = 4\n', r"\[output\]: expected a table, got 3"),
    ('[[source]]\nhershey = "futural"\nscale = 0.005\n[grid]\nEI = 1e-4\nrhoS = 0.01\n'
     'segments = 4\n[output]\nplots = [["EI", "stabel"]]\n',
     r"\[output\]\.plots: unknown column 'stabel'.*did you mean 'stable'"),
])
def test_bad_study_one_line_exit_2_nothing_written(tmp_path, capsys, body, message):
    path = _write(tmp_path, body)
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rodopt: error: "), err
    assert re.search(message, err), err
    assert not out.exists()


def test_a_billion_cases_need_force(tmp_path, capsys):
    values = lambda scale: "[" + ", ".join(f"{scale * (i + 1):g}" for i in range(1000)) + "]"
    body = (f'[[source]]\nhershey = "futural"\nscale = 0.005\n[grid]\nEI = {values(1e-6)}\n'
            f'rhoS = {values(1e-3)}\ng = {values(0.01)}\nsegments = 4\n')
    path = _write(tmp_path, body)
    assert grid_size(load_study(path)) == 10**9
    out = tmp_path / "out"
    t0 = time.perf_counter()
    assert main(["study", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"1,000,000,000 grid points, more than {MAX_CASES:,}; pass --force" in err
    assert err.count("\n") == 1 and not out.exists()
    assert time.perf_counter() - t0 < 60     # counted, never expanded (a hang guard, not speed)


def test_unreachable_scheduler_exit_2_nothing_written(small, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["study", str(small), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9",
                 "--timeout", "1"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("rodopt: error: --scheduler: cannot reach 'tcp://127.0.0.1:9' "
                          "within 1 s") and err.count("\n") == 1, err
    assert not out.exists()


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "soon"])
def test_study_timeout_must_be_a_positive_number(small, tmp_path, capsys, value):
    """Checked as serve's --time-limit is (one argparse type), before anything runs."""
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        main(["study", str(small), "--out", str(out), "--timeout", value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument --timeout: expected a positive number, got '{value}'" in err
    assert not out.exists()


def test_out_folder_of_something_else_is_refused(small, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("keep me")
    assert main(["study", str(small), "--out", str(out), "--quiet"]) == 2
    assert "is not empty and holds no study" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["thesis.tex"]


def test_one_run_at_a_time_per_folder(small, serial, tmp_path, capsys):
    fcntl = pytest.importorskip("fcntl")
    import shutil

    out = tmp_path / "busy"
    shutil.copytree(serial, out)
    before = sorted(p.name for p in out.iterdir())
    with open(out / ".lock", "a+") as handle:       # another run holds the folder
        fcntl.flock(handle, fcntl.LOCK_EX)
        assert main(["study", str(small), "--out", str(out), "--quiet"]) == 2
    assert "is being written by another rodopt study run" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == before


# ---------------------------------------------------------------------------
# the table


def test_table_rows_errors_and_files(small, serial):
    study = Study.load(small)
    cases = study.cases()
    table = pq.read_table(serial / "table.parquet")
    assert table.num_rows == len(cases)
    assert table.column("index").to_pylist() == list(range(len(cases)))
    assert table.column("key").to_pylist() == [c.key for c in cases]
    rows = table.to_pylist()
    by = {}
    for r in rows:
        by.setdefault(r["sketch"], []).append(r)
    # the unreadable file: every case of it an error row naming the file's problem
    assert {r["status"] for r in by["broken.csv"]} == {"error"}
    assert all(r["error"] for r in by["broken.csv"])
    # the zig-zag: the fit refuses 6 arcs for its corners, a row with that message
    assert {r["status"] for r in by["zigzag.csv"]} == {"error"}
    assert all("corner" in r["error"] for r in by["zigzag.csv"])
    ok = [r for r in rows if r["status"] == "ok"]
    assert len(ok) == 4 * 10    # 8 strokes, the arc and the hook, every grid point
    # the SVG (y down) is flipped: the hook starts at its top and ends 0.3 m lower
    hook = next(s for s in study.sketches() if s.sketch == "hook.svg")
    assert hook.points[0] == pytest.approx([0.05, -0.05]) and \
        hook.points[-1] == pytest.approx([0.2, -0.35])
    for r in ok:
        assert r["n_arcs"] == 6 and r["error"] == ""
        assert r["time_case"] >= r["time_fit"] + r["time_statics"] > 0
        if r["rest_lo"] is None:     # closed form: the sketch itself, stable iff EI > EI_c
            assert r["method_used"] == "closed-form" and r["shape_error"] == 0.0
            assert r["stable"] == (r["EI"] > r["critical_stiffness"])
            if r["critical_stiffness"] > 0:
                assert r["stiffness_ratio"] == pytest.approx(r["EI"] / r["critical_stiffness"])
            else:                    # stable for every EI: no ratio
                assert r["stiffness_ratio"] is None and r["stable"]
        else:                        # bounded: inside the bounds, and stable
            assert -40 - 1e-9 <= r["k0_min"] <= r["k0_max"] <= 40 + 1e-9
            assert r["stable"] is True
        assert r["ec_per_weight"] == pytest.approx(r["critical_stiffness"] / (0.01 * 9.81))
    # EI_c does not depend on EI (a property of the shape and the weight)
    free = {(r["sketch"], r["EI"]): r["critical_stiffness"] for r in ok if r["rest_lo"] is None}
    for (sketch, EI), ec in free.items():
        assert ec == pytest.approx(free[(sketch, 2e-6 if EI == 1e-4 else 1e-4)], rel=1e-9)
    # CSV holds the same rows, readable with pandas
    pd = pytest.importorskip("pandas")
    frame = pd.read_csv(serial / "table.csv")
    assert list(frame["key"]) == table.column("key").to_pylist()
    np.testing.assert_allclose(frame["critical_stiffness"].to_numpy(dtype=float),
                               np.array(table.column("critical_stiffness").to_pylist(),
                                        dtype=float), rtol=1e-12, equal_nan=True)
    summary = json.loads((serial / "study.json").read_text())
    assert summary["cases"] == len(cases) and summary["counts"]["error"] == 8


def test_process_pool_and_dask_give_the_same_table(small, serial, tmp_path):
    distributed = pytest.importorskip("distributed")
    reference = _values(pq.read_table(serial / "table.parquet"))
    pooled = tmp_path / "pool"
    assert main(["study", str(small), "--out", str(pooled), "--jobs", "2", "--quiet"]) == 0
    assert _values(pq.read_table(pooled / "table.parquet")) == reference
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        out = tmp_path / "dask"
        assert main(["study", str(small), "--out", str(out), "--scheduler",
                     cluster.scheduler_address, "--quiet"]) == 0
    assert _values(pq.read_table(out / "table.parquet")) == reference


def test_limit_then_rerun_resumes_without_redoing(small, serial, tmp_path):
    out = tmp_path / "out"
    first = rodopt.study.run_study(small, out, limit=7)
    assert first.ran == 7 and first.table.num_rows == 7
    early = {r["key"]: r["time_case"] for r in first.table.to_pylist()}
    second = rodopt.study.run_study(small, out)
    assert second.reused == 7 and second.ran == second.cases - 7
    rows = second.table.to_pylist()
    # the first 7 rows are the ones already written (their timings kept), not recomputed
    assert {r["key"]: r["time_case"] for r in rows[:7]} == early
    assert _values(second.table) == _values(pq.read_table(serial / "table.parquet"))
    third = rodopt.study.run_study(small, out)
    assert third.ran == 0 and third.reused == third.cases


# ---------------------------------------------------------------------------
# interruptions: a real process, stopped midway


KILL = """
name = "kill"
[[source]]
hershey = ["futural", "timesr"]
scale = 0.005
[grid]
EI = [1e-5, 1e-4]
rhoS = 0.01
segments = 5
[run]
chunk = 6
"""


@pytest.fixture(scope="module")
def kill_study(tmp_path_factory):
    folder = tmp_path_factory.mktemp("kill")
    path = _write(folder, KILL)
    reference = rodopt.study.run_study(path, folder / "reference")
    return path, _values(reference.table)


def _default_signals():
    """In the child before exec: SIGINT and SIGTERM at their defaults, as from a terminal (a
    test run started in the background ignores SIGINT, and its children would inherit that:
    Python then installs no KeyboardInterrupt handler and Ctrl-C cannot reach the pool's
    parent)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _start(path, out, jobs=1):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "rodopt", "study", str(path), "--out",
                             str(out), "--quiet", "--no-plots", "--jobs", str(jobs)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_signals)


def _gone(processes, limit=10.0):
    """Whether every process has exited within ``limit`` seconds."""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        if not any(p.is_running() and p.status() != "zombie" for p in processes):
            return True
        time.sleep(0.1)
    return False


def _wait_for_parts(proc, out, count, limit=120.0):
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        parts = list((out / "parts").glob("part-*.parquet")) if (out / "parts").is_dir() else []
        if len(parts) >= count:
            return len(parts)
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    raise AssertionError("no part files appeared")


@pytest.mark.parametrize("how, jobs", [("SIGKILL", 1), ("SIGKILL", 2), ("SIGINT", 1),
                                       ("SIGINT", 2)])
def test_killed_midway_then_rerun_equals_uninterrupted(kill_study, tmp_path, how, jobs):
    psutil = pytest.importorskip("psutil")
    path, reference = kill_study
    out = tmp_path / "out"
    proc = _start(path, out, jobs)
    _wait_for_parts(proc, out, 4)
    children = psutil.Process(proc.pid).children(recursive=True)
    assert len(children) >= jobs - 1
    proc.send_signal(getattr(signal, how))
    _, err = proc.communicate(timeout=60)
    assert _gone(children), "worker processes outlived the run"
    if how == "SIGKILL":
        assert proc.returncode == -signal.SIGKILL
        assert not (out / "table.parquet").exists()     # killed before the end
        done = len(rodopt.study.table.done_keys(out))
    else:
        assert proc.returncode == 130 and "interrupted" in err
        done = pq.read_table(out / "table.parquet").num_rows   # finished chunks merged
    assert 0 < done < len(reference)
    again = rodopt.study.run_study(path, out, plots=False)
    assert again.reused == done and again.ran == len(reference) - done
    assert _values(again.table) == reference


def test_a_worker_that_dies_ends_the_run_with_one_line_and_the_rerun_resumes(kill_study,
                                                                            tmp_path):
    psutil = pytest.importorskip("psutil")
    path, reference = kill_study
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "rodopt", "study", str(path), "--out",
                             str(out), "--quiet", "--no-plots", "--jobs", "2"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_parts(proc, out, 2)
    workers = [p for p in psutil.Process(proc.pid).children(recursive=True)
               if "resource_tracker" not in " ".join(p.cmdline())]
    assert workers
    workers[0].kill()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 3, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("rodopt: error: a worker process died ("), err
    again = rodopt.study.run_study(path, out, plots=False)
    assert again.reused > 0 and _values(again.table) == reference


# ---------------------------------------------------------------------------
# sources


def test_hershey_source_loads_the_real_strokes():
    from HersheyFonts import HersheyFonts

    spec = parse_study({"source": {"hershey": "futural", "scale": 0.01},
                        "grid": {"EI": 1e-4, "rhoS": 0.01, "segments": 4}}, "s.toml")
    study = Study(spec)
    sketches = study.sketches()
    # independent count from the package: strokes with >= 3 distinct consecutive points
    reader = HersheyFonts()
    reader.load_default_font("futural")
    kept = total = 0
    for glyph in reader.all_glyphs.values():
        for stroke in glyph.strokes:
            total += 1
            distinct = [p for i, p in enumerate(stroke) if i == 0 or p != stroke[i - 1]]
            kept += len(distinct) >= 3
    assert total == 188 and len(sketches) == kept and study.skipped_strokes == total - kept
    # the dot of '!' (digitised y down, from y 7 to 9 under the bar): y up, metres
    dot = next(s for s in sketches if s.glyph == "!")
    raw = reader.all_glyphs["!"].strokes[1]
    np.testing.assert_array_equal(dot.points, [[0.01 * x, -0.01 * y] for x, y in raw])
    assert dot.sketch == "futural/33/1" and dot.source == "hershey:futural"
    assert {s.source for s in sketches} == {"hershey:futural"}


def test_source_strings_and_the_default_hershey_scale(tmp_path):
    body = 'source = ["hershey:futural", "hershey:timesr"]\n[grid]\nEI = 1e-4\nrhoS = 0.01\n' \
           'segments = 4\n'
    study = Study.load(_write(tmp_path, body))
    assert [(s.kind, s.items, s.scale) for s in study.spec.sources] == \
        [("hershey", ("futural",), 0.005), ("hershey", ("timesr",), 0.005)]
    assert {s.source for s in study.sketches()} == {"hershey:futural", "hershey:timesr"}
    every = Study.load(_write(tmp_path, body.replace('"hershey:futural", "hershey:timesr"',
                                                     '"hershey:*"')))
    assert len(every.spec.sources[0].items) == 32


def test_scene_source_takes_the_scene_settings_as_defaults(tmp_path):
    models = ROOT / "models"
    body = (f'source = ["{models}/tail.toml", "{models}/straight.toml"]\n'
            '[grid]\nrhoS = [0.001, 0.002]\n')
    path = _write(tmp_path, body)
    study = Study.load(path)
    cases = study.cases()
    tail = rodopt.load_scene(ROOT / "models" / "tail.toml")
    first = cases[0].inputs
    assert [c.inputs["sketch"] for c in cases] == ["tail", "tail", "straight", "straight"]
    assert first["EI"] == tail.material.EI and first["segments"] == tail.fit.segments
    assert [c.inputs["rhoS"] for c in cases[:2]] == [0.001, 0.002]


def test_every_shipped_scene_as_a_source(tmp_path):
    """Scenes with their own settings (bounds, softest, given tangents): every case ok, and
    EI_c of a scene equals that of ``rodopt solve`` on it (the same pipeline)."""
    scenes = sorted((ROOT / "models").glob("*.toml"))
    body = "source = [" + ", ".join(f'"{p}"' for p in scenes) + ']\n[grid]\ng = 9.81\n'
    result = rodopt.study.run_study(_write(tmp_path, body), tmp_path / "out")
    rows = {r["sketch"]: r for r in result.table.to_pylist()}
    assert result.counts == {"ok": len(scenes)}, {k: r["error"] for k, r in rows.items()}
    tail = rodopt.solve_scene(ROOT / "models" / "tail.toml").result
    assert rows["tail"]["critical_stiffness"] == pytest.approx(tail["critical_stiffness"],
                                                               rel=1e-12)
    assert rows["cantilever"]["segments"] == rows["cantilever"]["points"] - 1
    arch = rodopt.solve_scene(ROOT / "models" / "shaky-arch.toml").result   # [fit].smoothing
    assert rows["shaky-arch"]["smoothing"] == 0.02
    assert rows["shaky-arch"]["critical_stiffness"] == pytest.approx(
        arch["critical_stiffness"], rel=1e-12)
    assert rows["shaky-arch"]["fit_rms"] == pytest.approx(arch["fit"]["rms_error"], rel=1e-12)
    assert rows["stem-softest"]["stiffness"] == "softest"
    assert rows["stem-softest"]["EI_used"] == pytest.approx(
        1.01 * rows["stem-softest"]["critical_stiffness"], rel=1e-6)


def test_shipped_studies_are_valid():
    names = sorted(p.name for p in STUDIES.glob("*.toml"))
    assert "fonts-hang.toml" in names and "quick.toml" in names
    for path in STUDIES.glob("*.toml"):
        study = Study.load(path)
        assert study.size >= 1 and study.spec.description


def test_readme_study_command_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("rodopt study "))
    args = line.split()[1:]
    args[args.index("--out") + 1] = str(tmp_path / "quick")
    monkeypatch.chdir(ROOT)
    assert main(args) == 0
    table = pq.read_table(tmp_path / "quick" / "table.parquet")
    assert table.num_rows == int(args[args.index("--limit") + 1])
    assert (tmp_path / "quick" / "plots" / "gallery.png").is_file()


def test_study_error_is_an_input_error():
    assert issubclass(StudyError, rodopt.InputError)
    with pytest.raises(StudyError, match="no such study file"):
        Study.load("nowhere.toml")


# ---------------------------------------------------------------------------
# docs/studies.md runs as written


def _docs_tree(tmp_path):
    """A folder where the docs' relative paths work: models/ linked, out/ fresh."""
    (tmp_path / "models").symlink_to(ROOT / "models")
    return tmp_path


def test_docs_python_blocks_run(tmp_path, monkeypatch, capsys):
    pytest.importorskip("pandas")
    pytest.importorskip("distributed")
    monkeypatch.chdir(_docs_tree(tmp_path))
    text = (ROOT / "docs" / "studies.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 2
    for code in blocks:
        exec(compile(code, "docs/studies.md", "exec"), {"__name__": "docs"})
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "4 160" and out[1].startswith("20 {'ok': 20}") and out[-1] == "20"


def test_docs_study_file_example_is_valid(tmp_path):
    text = (ROOT / "docs" / "studies.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 1
    tomllib = pytest.importorskip("tomllib")
    spec = parse_study(tomllib.loads(blocks[0]), str(tmp_path / "example.toml"))
    assert grid_size(spec) == 4 and spec.gallery == 4 and spec.chunk == 64
    quick = load_study(STUDIES / "quick.toml")
    assert (spec.grid, spec.sources, spec.plots) == (quick.grid, quick.sources, quick.plots)


def test_docs_commands_run(tmp_path, monkeypatch):
    """Every ``rodopt study`` line of docs/studies.md, on its first 30 cases (those without
    --limit), into a fresh folder; a --scheduler line gets a LocalCluster's address."""
    distributed = pytest.importorskip("distributed")
    monkeypatch.chdir(_docs_tree(tmp_path))
    text = (ROOT / "docs" / "studies.md").read_text()
    lines = [ln for ln in text.splitlines() if ln.startswith("rodopt study ")]
    assert len(lines) == 3
    cluster = None
    try:
        for line in lines:
            args = line.split()[1:]
            if "--limit" not in args:
                args += ["--limit", "30"]
            if "--scheduler" in args:
                cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1,
                                                   dashboard_address=":0")
                args[args.index("--scheduler") + 1] = cluster.scheduler_address
            args += ["--quiet"]
            assert main(args) == 0, line
            out = Path(args[args.index("--out") + 1])
            assert pq.read_table(out / "table.parquet").num_rows == 30
    finally:
        if cluster is not None:
            cluster.close()


def test_pulled_rods_return_when_stable_and_fall_when_not(tmp_path):
    """The dynamics columns: the curl scene at 2 EI_c returns after a pull, at EI_c / 2 it
    does not (an exact but unstable equilibrium)."""
    tail = rodopt.solve_scene(ROOT / "models" / "tail.toml").result
    ec = tail["critical_stiffness"]
    body = (f'source = ["{ROOT / "models" / "tail.toml"}"]\n[grid]\n'
            f'EI = [{2 * ec!r}, {0.5 * ec!r}]\nrhoS = 0.08\npull = 0.3\nsettle = 6.0\n')
    result = rodopt.study.run_study(_write(tmp_path, body), tmp_path / "out")
    rows = sorted(result.table.to_pylist(), key=lambda r: -r["EI"])
    assert [r["status"] for r in rows] == ["ok", "ok"]
    stiff, soft = rows
    assert stiff["stable"] and stiff["returns"] and stiff["pull_deflection"] > 0.01
    assert not soft["stable"] and not soft["returns"]
    assert stiff["settle"] == 6.0 and stiff["damping"] == 0.6 and stiff["time_dynamics"] > 0
    bad = _write(tmp_path, f'source = ["{ROOT / "models" / "tail.toml"}"]\n[grid]\nsettle = 2.0\n',
                 "bad.toml")
    with pytest.raises(rodopt.RodoptError, match="settle: only with pull"):
        rodopt.study.run_study(bad, tmp_path / "bad")
