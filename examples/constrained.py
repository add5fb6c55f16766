"""Constrained inverse statics: how far must a heavy cantilever sag when its rest
curvature is bounded?

The sketch is the straight horizontal nylon rod of models/cantilever.toml. Without
bounds the closed form holds it straight out with rest curvatures up to 1.73 1/m.
With |k0| <= b the NLP finds the stable equilibrium closest to the sketch; the
smaller b, the more the rod sags.

    python examples/constrained.py           # writes examples/out/constrained.png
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

scene = rodopt.load_scene(HERE.parent / "models" / "cantilever.toml")
material = scene.material.material()
points, tangents = read_sketch(scene.sketch)
fit = rodopt.fit_arcs(points, tangents, scene.fit.segments)
free = rodopt.inverse_statics(fit.spline, material)
need = float(np.max(np.abs(free.rest_curvatures)))
print(f"unbounded: max |k0| = {need:.4g} 1/m, method {free.stats['method']}")

fig = plt.figure(figsize=(9.0, 4.0), layout="constrained")
shapes, errors = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
shapes.plot(*fit.spline.sample(200).T, "k-", lw=3, alpha=0.3, label="sketch")
bounds = need * np.array([1.0, 0.8, 0.6, 0.4, 0.2, 0.05])
rows = []
for b in bounds:
    res = rodopt.inverse_statics(fit.spline, material, rest_curvature_bounds=(-b, b),
                                 stability="enforce")
    rows.append((b, res.shape_error, res.stats["method"], res.stats["iterations"], res.stable))
    shapes.plot(*res.equilibrium.sample(200).T, "-", lw=1.4, label=f"|k0| <= {b:.2f} 1/m")
    print(f"|k0| <= {b:7.4f} 1/m: shape error {res.shape_error:.4f} m, {res.stats['method']}, "
          f"{res.stats['iterations']} iterations, stable {res.stable}")
shapes.set_aspect("equal", adjustable="datalim")
shapes.set(xlabel="x (m)", ylabel="y (m)", title="equilibria closest to the sketch")
shapes.legend(fontsize=7)
shapes.grid(alpha=0.3)
errors.plot([r[0] for r in rows], [r[1] for r in rows], "o-")
errors.axvline(need, color="0.5", ls="--", label="closed form needs")
errors.set(xlabel="rest curvature bound b (1/m)", ylabel="shape error (m)",
           title="max node distance from the sketch")
errors.legend(fontsize=8)
errors.grid(alpha=0.3)
OUT.mkdir(exist_ok=True)
fig.savefig(OUT / "constrained.png", dpi=110)
print(f"picture: {OUT / 'constrained.png'}")
