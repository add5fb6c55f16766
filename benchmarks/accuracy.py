"""Accuracy of rodopt.energy and of the supplement's literal formulas.

Run: python benchmarks/accuracy.py  (needs mpmath; about a minute)

1. Worst norm-wise relative error of energy, gradient and Hessian against the
   mpmath quadrature oracle (rodopt.bench.oracle) over random rods that mix
   ordinary, near-straight and straight arcs.
2. Drift of the supplement's formulas (rodopt.paper) in float64 as k l -> 0,
   on a rod whose arcs all turn by the same phi, against the same oracle.
"""

import numpy as np

import rodopt
from rodopt import energy, paper
from rodopt.bench import oracle
from rodopt.bench.oracle import mixed_rod

MAT = rodopt.Material(EI=0.37, rhoS=0.8, g=9.81)


def worst_errors(seeds):
    worst = {"energy": 0.0, "gradient": 0.0, "hessian": 0.0}
    for seed in seeds:
        spline = mixed_rod(seed)
        k0 = np.random.default_rng(seed + 100).normal(size=spline.n_segments)
        ref_e = oracle.energy(spline.lengths, spline.curvatures, k0, spline.theta0, MAT.EI, MAT.q)
        ref_g = oracle.gravity_gradient(spline.lengths, spline.curvatures, spline.theta0, MAT.q)
        ref_h = oracle.gravity_hessian(spline.lengths, spline.curvatures, spline.theta0, MAT.q)
        worst["energy"] = max(worst["energy"], oracle.relative_error(energy.potential(spline, k0, MAT), ref_e))
        worst["gradient"] = max(worst["gradient"],
                                oracle.relative_error(energy.gravity_gradient(spline, MAT.q), ref_g))
        worst["hessian"] = max(worst["hessian"],
                               oracle.relative_error(energy.gravity_hessian(spline, MAT.q), ref_h))
    return worst


def drift(phis, n=4):
    rows = []
    lengths = np.array([0.3, 0.2, 0.25, 0.25])[:n]
    for phi in phis:
        spline = rodopt.ArcSpline(lengths, np.full(n, phi) / lengths, theta0=0.4)
        k0 = spline.curvatures
        ref_g = oracle.gravity_gradient(spline.lengths, spline.curvatures, spline.theta0, MAT.q)
        ref_h = oracle.gravity_hessian(spline.lengths, spline.curvatures, spline.theta0, MAT.q)
        elastic_h = np.diag(MAT.EI * lengths)
        with np.errstate(all="ignore"):
            pg = paper.gradient(spline, k0, MAT)
            ph = paper.hessian(spline, MAT) - elastic_h
        row = [phi]
        for value, ref in ((pg, ref_g), (ph, ref_h),
                           (energy.gravity_gradient(spline, MAT.q), ref_g),
                           (energy.gravity_hessian(spline, MAT.q), ref_h)):
            row.append(oracle.relative_error(value, ref) if np.all(np.isfinite(value)) else float("nan"))
        rows.append(row)
    return rows


def main():
    worst = worst_errors(range(40))
    print("worst relative error over 40 mixed rods (N = 7):")
    for key, value in worst.items():
        print(f"  {key:8s} {value:.2e}")
    print()
    print("| k l | paper gradient | paper Hessian | rodopt gradient | rodopt Hessian |")
    print("| ---: | ---: | ---: | ---: | ---: |")
    for row in drift([1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-8, 0.0]):
        cells = " | ".join("NaN" if np.isnan(v) else f"{v:.1e}" for v in row[1:])
        print(f"| {row[0]:g} | {cells} |")


if __name__ == "__main__":
    main()
