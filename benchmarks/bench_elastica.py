"""Time PyElastica settling rodopt's exported curl and measure where it lands.

The curl of tests/test_elastica.py (N = 20 arcs, EI / (q L^3) = 0.1, L = 1 m),
exported with ``rodopt.dynamics.to_pyelastica`` at several element counts and
settled with the export's defaults (damping 2 omega_1, step 0.5 min(h, r) / c).
Prints one row per element count: the export time, the settle wall time, the
simulated time, the steps, the time per step and the landing distance to the
sketch. The first settle also pays numba's compilation unless its cache is warm.

    python3 benchmarks/bench_elastica.py [--elements 20 40 80]
"""

import argparse
import importlib.metadata
import platform
import time

import numpy as np

import rodopt
from rodopt.dynamics.elastica import to_pyelastica


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--elements", type=int, nargs="+", default=[20, 40, 80])
    args = parser.parse_args()
    s = np.linspace(0.0, 1.0, 21)
    spline = rodopt.ArcSpline(np.diff(s), 2.5 * np.sin(5 * s[:-1]) + 0.3, theta0=-0.3)
    result = rodopt.inverse_statics(spline, rodopt.Material(EI=0.1 * 9.81, rhoS=1.0))
    print(f"PyElastica {importlib.metadata.version('pyelastica')}, numpy {np.__version__}, "
          f"Python {platform.python_version()}")
    t0 = time.perf_counter()
    to_pyelastica(result, args.elements[0]).settle(final_time=1e-3)  # warm numba up
    print(f"warm-up (numba compile or cache load): {time.perf_counter() - t0:.1f} s")
    print("| elements | export (s) | settle wall (s) | simulated (s) | steps | us/step | landed / L |")
    print("|---|---|---|---|---|---|---|")
    for n in args.elements:
        t0 = time.perf_counter()
        rod = to_pyelastica(result, n)
        export = time.perf_counter() - t0
        t0 = time.perf_counter()
        position, simulated = rod.settle()
        wall = time.perf_counter() - t0
        steps = round(simulated / rod.time_step)
        landed = np.linalg.norm(position[:2].T - spline.evaluate(rod.arc_lengths)[0], axis=1).max()
        print(f"| {n} | {export:.3f} | {wall:.1f} | {simulated:.2f} | {steps} | "
              f"{1e6 * wall / steps:.0f} | {landed / spline.length:.2e} |")


if __name__ == "__main__":
    main()
