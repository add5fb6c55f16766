"""A parameter study: critical stiffness against sketch resolution and against
rest-curvature bounds, for the cat's tail (models/tail.toml).

Left: EI_c of the fitted spline as the number of arcs N grows (it converges as the
spline converges to the drawn curve). Right: the softest stable EI when the rest
curvatures are bounded by |k0| <= b: with tight bounds the rod must be stiffer than
EI_c, since k0 = k + c/EI must stay within the bounds.

    python examples/study.py                 # writes examples/out/study.png
"""

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import rodopt
from rodopt.pipeline import read_sketch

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
ec = rodopt.critical_stiffness(spline, material.rhoS, material.g)
k = spline.curvatures
bounds = np.linspace(np.max(np.abs(k)) * 1.02, np.max(np.abs(k)) * 3.0, 12)
softest = []
for b in bounds:
    res = rodopt.inverse_statics(spline, material.with_EI(None), stiffness="softest",
                                 rest_curvature_bounds=(-b, b))
    softest.append(res.material.EI)
    print(f"|k0| <= {b:6.2f} 1/m: softest EI = {softest[-1]:.5g} N m^2 ({softest[-1] / ec:.3f} EI_c)")

fig = plt.figure(figsize=(9.0, 3.8), layout="constrained")
left, right = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
left.semilogx(sizes, critical, "o-")
left.set(xlabel="number of arcs N", ylabel="critical stiffness EI_c (N m²)",
         title="EI_c against sketch resolution")
left.grid(True, which="both", alpha=0.3)
right.plot(bounds, softest, "o-", label="softest stable EI")
right.axhline(1.01 * ec, color="tab:red", ls="--", label="(1 + 1%) EI_c, no bound")
right.set(xlabel="rest curvature bound b (1/m)", ylabel="EI (N m²)",
          title=f"softest EI with |k0| <= b (N = {spline.n_segments})")
right.grid(True, alpha=0.3)
right.legend(fontsize=8)
OUT.mkdir(exist_ok=True)
fig.savefig(OUT / "study.png", dpi=110)
print(f"picture: {OUT / 'study.png'}")
