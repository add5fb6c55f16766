"""Benchmark of ``rodopt serve`` at pointer rate: the solve of one stroke, in and out of the server.

Not a test. Run from the repository root::

    python3 benchmarks/bench_serve.py            # all three parts
    python3 benchmarks/bench_serve.py --core     # the library calls only (no serve extra needed)
    python3 benchmarks/bench_serve.py --simulate --repeat 3   # POST /api/simulate's work only

Three parts, each the median (and the best) of ``--repeat`` warm calls:

* ``core``: a stroke of 400 points (pixels, y down, 1 px = 1 mm) fitted with 100 arcs
  (:func:`rodopt.fit_arcs`), then :func:`rodopt.inverse_statics` (closed form with the
  stability check and the critical stiffness), as the page's solve runs them; ``hand``: with
  a wobble and 0.2 px noise, which the fit smooths first (two local-quadratic passes);
  ``smooth``: the same curve without them;
* ``answer``: :func:`rodopt.serve.solve.answer`, a parsed request body to the bytes of
  result.json (scene validation, the pipeline, JSON), for that stroke and for a 300-point
  stroke with 60 arcs;
* ``http``: ``POST /api/solve`` round trips to a ``rodopt serve`` process (one kept-alive
  connection), for the 300-point, 60-arc stroke;
* ``simulate``: the work of ``POST /api/simulate`` with the default ``animate`` table (3 s
  at 30 fps; :func:`rodopt.serve.animate.simulate_body` through ``answer``) for 30, 60 and
  100 arcs, in a child process with one OpenBLAS thread (as the solver processes run) and
  with two; ``--repeat / 100`` calls each (at least one).

Writes ``benchmarks/results_serve.json``. The pen-up-to-drawn-result latency in the browser
is measured by ``tests/test_serve.py`` (printed with ``-s``).
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # steadier timings on a shared machine

import argparse
import http.client
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import rodopt
import rodopt.fit.sketch

HERE = Path(__file__).resolve().parent


def stroke(n, seed=0, hand=True):
    """The stroke of tests/test_serve.py: a sagging curve with a little wobble, in pixels.

    ``hand=False``: the same curve without wobble and noise (the fit then smooths nothing).
    """
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)
    x = 120 + 420 * t
    y = 140 + 160 * np.sin(2.6 * t)
    if hand:
        y = y + 2.0 * np.sin(31 * t) + rng.normal(0, 0.2, n)
    return np.round(np.c_[x, y], 2)


def body(n, segments):
    return {"sketch": {"points": stroke(n).tolist(), "flip_y": True, "scale": 0.001},
            "fit": {"segments": segments}, "material": {"EI": 0.01, "rhoS": 0.05},
            "statics": {"stability": "check"}}


def timed(fn, repeat):
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return {"median_ms": 1e3 * float(np.median(times)), "best_ms": 1e3 * float(np.min(times))}


def core(repeat):
    mat = rodopt.Material(EI=0.01, rhoS=0.05)
    out = {}
    for name, hand in (("hand", True), ("smooth", False)):
        points = stroke(400, hand=hand) * [0.001, -0.001]
        fit = rodopt.fit_arcs(points, segments=100)

        def both():
            f = rodopt.fit_arcs(points, segments=100)
            return rodopt.inverse_statics(f.spline, mat)

        assert both().stable
        out[name] = {"smoothed": bool(fit.stats.get("window") and
                                      rodopt.fit.sketch.Sketch(points).denoised),
                     "fit": timed(lambda: rodopt.fit_arcs(points, segments=100), repeat),
                     "inverse_and_stability": timed(
                         lambda: rodopt.inverse_statics(fit.spline, mat), repeat),
                     "total": timed(both, repeat)}
    return out


def answer(repeat):
    from rodopt.serve.solve import answer as solve

    out = {}
    for n, segments in ((400, 100), (300, 60)):
        data = body(n, segments)
        assert solve(data)[0] == 200
        out[f"{n}_points_{segments}_arcs"] = timed(lambda: solve(data), repeat)
    return out


def served(repeat):
    proc = subprocess.Popen([sys.executable, "-m", "rodopt", "serve", "--port", "0",
                             "--workers", "1"], stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        port = int(line.split("http://127.0.0.1:")[1].split("/")[0])
        text = json.dumps(body(300, 60))
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)

        def post():
            conn.request("POST", "/api/solve", body=text,
                         headers={"Content-Type": "application/json"})
            r = conn.getresponse()
            r.read()
            assert r.status == 200, r.status

        for _ in range(30):       # the solver process warms up outside the timing
            post()
        result = {"300_points_60_arcs": timed(post, repeat)}
        conn.close()
        return result
    finally:
        proc.terminate()
        proc.wait(15)


def simulate(repeat):
    """``POST /api/simulate``'s work (body to bytes): the defaults (3 s, 30 fps), by arcs."""
    from rodopt.serve.animate import simulate_body
    from rodopt.serve.solve import answer as respond

    out = {}
    for segments in (30, 60, 100):
        data = dict(body(300, segments), animate={})
        assert respond(data, simulate_body)[0] == 200
        out[f"300_points_{segments}_arcs_3s"] = timed(lambda: respond(data, simulate_body), repeat)
    return out


def simulate_by_threads(repeat):
    """:func:`simulate` in a child process per OpenBLAS thread count (1, as the workers run; 2)."""
    out = {}
    for threads in ("1", "2"):
        env = dict(os.environ, OPENBLAS_NUM_THREADS=threads)
        text = subprocess.run([sys.executable, __file__, "--simulate-only", "--repeat", str(repeat)],
                              env=env, capture_output=True, text=True, check=True).stdout
        out[f"openblas_{threads}_thread"] = json.loads(text)
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=300)
    parser.add_argument("--core", action="store_true", help="the library calls only")
    parser.add_argument("--simulate", action="store_true",
                        help="only the simulate part (--repeat calls each); writes "
                             "results_serve_simulate.json")
    parser.add_argument("--simulate-only", action="store_true",
                        help="POST /api/simulate's work only, in this process (JSON on stdout)")
    args = parser.parse_args()
    if args.simulate_only:
        print(json.dumps(simulate(args.repeat)))
        return
    if args.simulate:
        results = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, "
                              f"load {os.getloadavg()[0]:.2f}",
                   "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                   "simulate": simulate_by_threads(args.repeat)}
        print(json.dumps(results, indent=1))
        (HERE / "results_serve_simulate.json").write_text(json.dumps(results, indent=1) + "\n")
        return
    results = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, "
                          f"load {os.getloadavg()[0]:.2f}",
               "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
               "core": core(args.repeat)}
    if not args.core:
        results["answer"] = answer(args.repeat)
        results["http"] = served(args.repeat)
        results["simulate"] = simulate_by_threads(max(1, args.repeat // 100))
    print(json.dumps(results, indent=1))
    if not args.core:
        (HERE / "results_serve.json").write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
