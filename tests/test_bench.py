"""rodopt bench in a tiny configuration.

No timing is asserted: only that the command runs, writes what it promises,
and that the errors it reports are finite and small where they must be.
"""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

import rodopt
from rodopt.bench import harness as bench
from rodopt.cli import main


def read(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    res = bench.run(out, quick=True, max_n=10, repeats=1, time_cap=5.0, progress=lambda s: None,
                    problems=["fit", "inverse", "bounded", "forward", "critical"])
    return out, res


@pytest.mark.parametrize("problem", ["fit", "inverse", "bounded", "forward", "critical"])
def test_bench_writes_csv_with_the_promised_columns(tiny, problem):
    out, _ = tiny
    rows = read(out / f"{problem}.csv")
    assert rows, problem
    head = list(rows[0])
    assert head[:4] == ["method", "N", "time_s", "build_s"]
    errors = [k for k in head if k.startswith("error_")]
    assert errors
    methods = {r["method"] for r in rows}
    assert len(methods) >= 3
    for r in rows:
        assert r["failed"] == "0", r
        assert float(r["time_s"]) > 0 and float(r["build_s"]) >= 0
        for k in errors:
            assert np.isfinite(float(r[k])), (problem, r)
    assert (out / "img" / f"{problem}-pareto.png").stat().st_size > 1000
    assert (out / "img" / f"{problem}-cost.png").stat().st_size > 1000


def test_bench_errors_are_small_where_they_are_exact(tiny):
    out, _ = tiny
    for r in read(out / "inverse.csv"):
        assert float(r["error_k0"]) < 1e-12, r                 # exact straight rod
        assert float(r["error_roundtrip"]) < 1e-9, r
    for r in read(out / "bounded.csv"):
        assert float(r["error_equilibrium"]) < 1e-10, r
        assert float(r["error_bounds"]) < 1e-10, r
        assert float(r["error_objective"]) >= -1e-12, r         # nothing beats the best
    for r in read(out / "critical.csv"):
        assert float(r["error_discrete"]) < 1e-10, r
    for r in read(out / "forward.csv"):
        assert float(r["error_discrete"]) < 1e-7, r
    for r in read(out / "fit.csv"):
        assert float(r["error_curve"]) < 1e-2, r


def test_bench_targets_and_cli(tiny, tmp_path):
    out, res = tiny
    data = json.loads((out / "targets.json").read_text())
    assert "machine" in data and "targets" in data
    code = main(["bench", "--quick", "--out", str(tmp_path), "--problems", "critical",
                 "--max-n", "10", "--repeats", "1", "--no-plots"])
    assert code == 0
    assert {r["method"] for r in read(tmp_path / "critical.csv")} == {"bisection", "fast", "dense", "scipy"}
    assert not (tmp_path / "img" / "critical-cost.png").exists()


def test_bench_rejects_unknown_problem(tmp_path):
    with pytest.raises(rodopt.InputError, match="problems"):
        bench.run(tmp_path, problems=["nope"])


def test_slopes_and_timer():
    rows = [{"method": "a", "N": n, "time_s": 1e-6 * n**2} for n in (100, 1000, 10000)]
    assert bench.slopes(rows)["a"] == pytest.approx(2.0)
    timer = bench.Timer(repeats=3, cap=10.0)
    calls = []
    (t, first), out = timer(lambda: calls.append(1) or len(calls))
    assert len(calls) == 4 and out == 4 and timer.first == 1 and t >= 0


def test_core_does_not_import_scipy():
    code = ("import sys, rodopt, rodopt.bench.harness, rodopt.bench.problems, rodopt.statics.formulations.scipy, "
            "rodopt.bench.reference, rodopt.statics.eigen; "
            "sys.exit(1 if 'scipy' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_bench_battery_seed_gives_held_out_problems(tmp_path, monkeypatch):
    """``--battery-seed`` solves the battery of another seed (problems the defaults were
    not chosen on): rows of that seed's problems, the seed in the summary of targets.json; a
    bad seed is refused by name."""
    from rodopt.bench import battery

    monkeypatch.setattr(bench, "_BATTERY", {"quick": (3, ("auto",)), "full": (3, ("auto",))})
    code = main(["bench", "--quick", "--out", str(tmp_path), "--problems", "battery",
                 "--battery-seed", "3", "--no-plots"])
    assert code == 0
    rows = read(tmp_path / "battery.csv")
    assert [r["problem"] for r in rows] == [p.name for p in battery.generate(3, 3)]
    assert {r["battery_seed"] for r in rows} == {"3"}
    assert [r["problem"] for r in rows] != [p.name for p in battery.generate(3, 0)]
    summary = json.loads((tmp_path / "targets.json").read_text())["targets"]["battery"]
    assert [rec["battery_seed"] for rec in summary] == [3]
    with pytest.raises(rodopt.InputError, match="battery_seed"):
        bench.run(tmp_path, problems=["battery"], battery_seed=-1)
