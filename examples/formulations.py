"""Comparing formulations: closed form, NLP in node angles, NLP in curvatures, reduced SQP.

One bounded problem (the cat's tail of models/tail.toml with |k0| <= 25 1/m) is solved
by the three NLP transcriptions at several resolutions N; the unbounded closed form is
the baseline. All NLPs must agree on the shape; the node-angle one has a banded KKT
matrix and scales best (it is what method="auto" runs), the reduced one (k0
eliminated, dense SQP) is the fastest at small N.

    python examples/formulations.py          # writes examples/out/formulations.png
"""

import time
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
BOUNDS = (-25.0, 25.0)

table = {m: [] for m in ("closed-form", "nlp-reduced", "nlp-angles", "nlp-curvature")}
sizes = (8, 16, 32, 64)
print(f"{'N':>4} {'method':>14} {'time (s)':>9} {'iters':>6} {'shape err (m)':>14} {'residual':>10}")
for n in sizes:
    spline = rodopt.fit_arcs(points, segments=n).spline
    shapes = {}
    for method in table:
        kwargs = {} if method == "closed-form" else {"rest_curvature_bounds": BOUNDS}
        rodopt.inverse_statics(spline, material, method=method, **kwargs)  # build, warm up
        t0 = time.perf_counter()
        res = rodopt.inverse_statics(spline, material, method=method, **kwargs)
        dt = time.perf_counter() - t0
        table[method].append(dt)
        shapes[method] = res.equilibrium.nodes()
        print(f"{n:4d} {method:>14} {dt:9.4f} {res.stats.get('iterations', 0):6d} "
              f"{res.shape_error:14.3e} {res.residual:10.2e}")
    for other in ("nlp-curvature", "nlp-reduced"):
        gap = np.max(np.abs(shapes["nlp-angles"] - shapes[other]))
        print(f"     nlp-angles vs {other}: largest node difference {gap:.2e} m")

fig = plt.figure(figsize=(6.0, 4.0), layout="constrained")
ax = fig.add_subplot()
for method, times in table.items():
    ax.loglog(sizes, times, "o-", label=method + (" (no bound)" if method == "closed-form" else ""))
ax.set_xticks(sizes, [str(n) for n in sizes])
ax.minorticks_off()
ax.set(xlabel="number of arcs N", ylabel="wall time per solve (s)",
       title=f"inverse statics of the tail, |k0| <= {BOUNDS[1]:g} 1/m (NLPs)")
ax.grid(True, which="both", alpha=0.3)
ax.legend()
OUT.mkdir(exist_ok=True)
fig.savefig(OUT / "formulations.png", dpi=110)
print(f"picture: {OUT / 'formulations.png'}")
