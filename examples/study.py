"""A parameter study: critical stiffness against sketch resolution and against
rest-curvature bounds, for the cat's tail (models/tail.toml).

Left: EI_c of the fitted spline as the number of arcs N grows (it converges as the
spline converges to the drawn curve). Right: with the rod's EI given and the rest
curvatures bounded by |k0| <= b, the NLP finds the stable equilibrium closest to the
sketch; its critical stiffness and its distance from the sketch, against b.

    python examples/study.py                 # writes examples/out/study.png
"""

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import rodopt
from rodopt.io.pipeline import read_sketch

HERE = Path(__file__).resolve().parent
OUT = HERE / "out"

scene = rodopt.load_scene(HERE.parent / "models" / "tail.toml")
points, _ = read_sketch(scene.sketch)
material = scene.material.material()

sizes = [2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64]
critical = []
for n in sizes:
    spline = rodopt.fit_arcs(points, segments=n).spline
    critical.append(rodopt.critical_stiffness(spline, material.rhoS, material.g))
    print(f"N = {n:3d}: EI_c = {critical[-1]:.5g} N m^2")

spline = rodopt.fit_arcs(points, segments=scene.fit.segments).spline
free = rodopt.inverse_statics(spline, material)
need = float(np.max(np.abs(free.rest_curvatures)))
bounds = np.linspace(0.3 * need, need, 8)
bounded_ec, shape_err = [], []
for b in bounds:
    res = rodopt.inverse_statics(spline, material, rest_curvature_bounds=(-b, b))
    bounded_ec.append(res.critical_stiffness)
    shape_err.append(res.shape_error)
    print(f"|k0| <= {b:6.2f} 1/m: EI_c of the equilibrium = {res.critical_stiffness:.5g} N m^2, "
          f"shape error {res.shape_error:.4f} m, stable {res.stable} ({res.stats['method']})")

fig = plt.figure(figsize=(9.0, 3.8), layout="constrained")
left, right = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
left.semilogx(sizes, critical, "o-")
left.set_xticks(sizes, [str(n) for n in sizes])
left.minorticks_off()
left.set(xlabel="number of arcs N", ylabel="critical stiffness EI_c (N m²)",
         title="EI_c against sketch resolution")
left.grid(True, which="both", alpha=0.3)
right.plot(bounds, bounded_ec, "o-", label="EI_c of the bounded equilibrium")
right.axhline(free.critical_stiffness, color="tab:red", ls="--", label="EI_c of the sketch")
right.set(xlabel="rest curvature bound b (1/m)", ylabel="critical stiffness EI_c (N m²)",
          title=f"EI_c with |k0| <= b (N = {spline.n_segments})")
right.grid(True, alpha=0.3)
right.legend(fontsize=8)
err = right.twinx()
err.plot(bounds, shape_err, "s--", color="0.5", ms=4)
err.set_ylabel("shape error (m), grey squares")
OUT.mkdir(exist_ok=True)
fig.savefig(OUT / "study.png", dpi=110)
print(f"picture: {OUT / 'study.png'}")
