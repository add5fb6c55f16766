"""Dynamics: integrators compared (time against error), cost against N, real-time factor.

Run from the repository root::

    python benchmarks/bench_dynamics.py            # everything, writes results_dynamics.json
    python benchmarks/bench_dynamics.py --quick    # small N only

1. Integrators on one motion (the curled wave, N = 30, released from its first mode shape,
   tip moving 7 % of L, three periods, no damping): the tip position at the end against a
   reference (midpoint at 1/16 of the finest step) and the largest energy error relative to
   the swing's energy, for 25 to 200 steps a period.
2. Cost against N: 10 s of a pulled and released curl at the default step, N = 10 to 200;
   the fitted slope of log(time) against log(N).
3. Real-time factor at N = 50 (10 s simulated / wall time).
"""

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

import rodopt
from rodopt.dynamics import mass_matrix, simulate


def curl(n):
    s = np.linspace(0.0, 1.0, n + 1)
    spline = rodopt.ArcSpline(np.diff(s), 2.5 * np.sin(5 * s[:-1]) + 0.3, theta0=-0.3)
    material = rodopt.Material(EI=1.5, rhoS=1.0)
    return spline, material, rodopt.inverse_statics(spline, material)


def first_mode(spline, material):
    M = mass_matrix(spline, material.rhoS)
    H = rodopt.tridiagonal.to_dense(*rodopt.energy.hessian_angles(
        spline.lengths, spline.angles(), material.EI, material.q))
    lam, vec = np.linalg.eig(np.linalg.solve(M, H))
    i = int(np.argmin(lam.real))
    mode = vec[:, i].real / np.max(np.abs(vec[:, i].real))
    return mode, 2 * math.pi / math.sqrt(lam[i].real)


def integrators(divisions):
    spline, material, result = curl(30)
    mode, period = first_mode(spline, material)
    start = rodopt.ArcSpline.from_angles(spline.lengths, spline.angles() + np.r_[0.0, 0.1 * mode])
    duration = 3 * period
    E_eq = rodopt.energy.potential(spline, result.rest_curvatures, material)
    ref = simulate(result, start=start, duration=duration,
                   dt=period / (16 * max(divisions))).tip()[-1]
    rows = []
    for integrator in ("midpoint", "euler"):
        for div in divisions:
            t0 = time.perf_counter()
            traj = simulate(result, start=start, duration=duration, dt=period / div,
                            integrator=integrator)
            wall = time.perf_counter() - t0
            E = traj.energy()
            rows.append({"integrator": integrator, "steps_per_period": div, "wall_time": wall,
                         "tip_error": float(np.linalg.norm(traj.tip()[-1] - ref)),
                         "energy_error": float(np.max(np.abs(E - E[0])) / (E[0] - E_eq)),
                         "newton_per_step": traj.stats["newton_iterations"] / traj.stats["iterations"]})
            print(f"{integrator:8s} {div:4d}/period  {wall:6.2f} s  tip error {rows[-1]['tip_error']:.2e} m"
                  f"  energy error {rows[-1]['energy_error']:.2e}")
    return rows


def cost_against_n(sizes, duration=10.0):
    rows = []
    for n in sizes:
        _, _, result = curl(n)
        simulate(result, duration=0.1)            # build once
        t0 = time.perf_counter()
        traj = simulate(result, duration=duration, tip_force=(0.0, -2.0), force_until=0.5,
                        damping=0.3)
        wall = time.perf_counter() - t0
        rows.append({"N": n, "wall_time": wall, "steps": traj.stats["iterations"],
                     "solve_time": traj.stats["solve_time"],
                     "frames_time": traj.stats["frames_time"],
                     "newton_per_step": traj.stats["newton_iterations"] / traj.stats["iterations"],
                     "substeps": traj.stats["substeps"],
                     "real_time_factor": duration / wall})
        print(f"N = {n:4d}: {wall:6.2f} s for {duration:g} s ({traj.stats['iterations']} steps, "
              f"{rows[-1]['newton_per_step']:.1f} Newton a step), {duration / wall:.2f}x real time")
    logn = np.log([r["N"] for r in rows])
    logt = np.log([r["wall_time"] for r in rows])
    slope = float(np.polyfit(logn, logt, 1)[0]) if len(rows) > 1 else float("nan")
    print(f"slope of log(time) against log(N): {slope:.2f}")
    return rows, slope


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default="benchmarks/results_dynamics.json")
    args = parser.parse_args(argv)
    divisions = (25, 50) if args.quick else (25, 50, 100, 200)
    sizes = (10, 20) if args.quick else (10, 20, 50, 100, 200)
    out = {"machine": platform.processor() or platform.machine(), "date": time.strftime("%Y-%m-%d"),
           "integrators": integrators(divisions)}
    out["cost"], out["slope"] = cost_against_n(sizes)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
