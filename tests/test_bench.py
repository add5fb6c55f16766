"""rodopt bench in a tiny configuration, and the scipy formulation against nlp-curvature.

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
from rodopt.bench.problems import fit_lengths_scipy
from rodopt.statics.formulations import scipy as scipy_nlp
from rodopt.cli import main
from rodopt.energy import equilibrium_rest_curvatures
from rodopt.statics.formulations import ProblemData

MAT = rodopt.Material(EI=0.5, rhoS=0.1)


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


def test_scipy_missing_gives_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "scipy", None)
    with pytest.raises(rodopt.InputError, match="needs scipy"):
        scipy_nlp._scipy_optimize()


# ---------------------------------------------------------------------------
# the scipy formulation

def wave(n):
    lengths = np.full(n, 1.0 / n)
    mid = np.cumsum(lengths) - 0.5 * lengths
    return rodopt.ArcSpline(lengths, 1.5 * np.sin(3 * mid) + 0.5, theta0=0.3, origin=(0.2, -0.1))


def test_scipy_derivatives_against_finite_differences():
    n = 7
    spline = wave(n)
    inf = (np.full(n, -np.inf), np.full(n, np.inf))
    data = ProblemData(lengths=spline.lengths, target=spline.nodes(), target_angles=spline.angles(),
                       theta0=0.3, EI=MAT.EI, q=MAT.q, rest_bounds=inf, curvature_bounds=inf,
                       smoothness=0.3, tangent_weight=0.7)
    fun, hess, cons, jac, chess = scipy_nlp.ScipyCurvatureNLP(n)._functions(data)
    rng = np.random.default_rng(2)
    z = np.concatenate((spline.curvatures + rng.normal(0, 0.3, n),
                        equilibrium_rest_curvatures(spline, MAT.EI, MAT.q)))
    eye, h = np.eye(2 * n), 1e-6
    fd_grad = np.array([(fun(z + h * e)[0] - fun(z - h * e)[0]) / (2 * h) for e in eye])
    fd_hess = np.array([(fun(z + h * e)[1] - fun(z - h * e)[1]) / (2 * h) for e in eye])
    fd_jac = np.array([(cons(z + h * e) - cons(z - h * e)) / (2 * h) for e in eye]).T
    v = rng.normal(size=n)
    fd_chess = np.array([(jac(z + h * e) - jac(z - h * e)).T @ v / (2 * h) for e in eye])
    for exact, fd in ((fun(z)[1], fd_grad), (hess(z), fd_hess), (jac(z), fd_jac), (chess(z, v), fd_chess)):
        assert np.max(np.abs(exact - fd)) <= 1e-7 * np.max(np.abs(exact))


@pytest.mark.parametrize("solver", ["SLSQP", "trust-constr"])
def test_scipy_agrees_with_nlp_curvature_on_a_bounded_problem(solver):
    spline = wave(12)
    k0 = equilibrium_rest_curvatures(spline, MAT.EI, MAT.q)
    kw = dict(rest_curvature_bounds=(k0.min() + 0.3, k0.max() - 0.3))
    ref = rodopt.inverse_statics(spline, MAT, method="nlp-curvature", **kw)
    res = rodopt.inverse_statics(spline, MAT, method="scipy", options=rodopt.SolverOptions(scipy_solver=solver), **kw)
    assert res.stats["method"] == "scipy" and res.stats["solver"] == f"scipy-{solver}"
    tol = 1e-6 if solver == "SLSQP" else 1e-3     # trust-constr stops early in the barrier
    assert res.stats["objective"] == pytest.approx(ref.stats["objective"], rel=tol)
    assert np.max(np.abs(res.equilibrium.nodes() - ref.equilibrium.nodes())) < 10 * tol
    assert res.stats["bound_violation"] < 1e-10
    assert res.residual <= 1e-10 * MAT.q
    assert res.stable == ref.stable


def test_scipy_without_bounds_returns_the_closed_form():
    spline = wave(9)
    res = rodopt.inverse_statics(spline, MAT, method="scipy")
    np.testing.assert_allclose(res.rest_curvatures, equilibrium_rest_curvatures(spline, MAT.EI, MAT.q),
                               atol=1e-8)
    assert res.shape_error < 1e-8


def test_scipy_bad_input():
    spline = wave(5)
    with pytest.raises(rodopt.InfeasibleError, match="exceeds"):
        rodopt.inverse_statics(spline, MAT, method="scipy", rest_curvature_bounds=(2.0, 1.0))
    with pytest.raises(rodopt.InputError, match="solver"):
        rodopt.SolverOptions(scipy_solver="nelder-mead")
    with pytest.raises(rodopt.InputError, match="EI"):
        rodopt.inverse_statics(spline, rodopt.Material(EI=None, rhoS=1.0), method="scipy")


def test_scipy_fit_matches_closed_form():
    from rodopt.bench import reference as ground_truth

    points, tangents = ground_truth.ellipse_gates(25)
    angles = np.unwrap(np.arctan2(tangents[:, 1], tangents[:, 0]))
    origin, lengths, stats = fit_lengths_scipy(points, angles, np.full(25, 1e-8))
    ref = rodopt.fit_arcs(points, tangents, method="closed-form").spline
    np.testing.assert_allclose(lengths, ref.lengths, rtol=1e-9)
    np.testing.assert_allclose(origin, ref.origin, atol=1e-10)
