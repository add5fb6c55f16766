"""Quickstart: load a shipped scene, solve it, read the numbers, draw the pictures.

    python examples/quickstart.py            # writes examples/out/quickstart-*.png
"""

from pathlib import Path

import rodopt
from rodopt import plot

HERE = Path(__file__).resolve().parent
OUT = HERE / "out"

run = rodopt.solve_scene(HERE.parent / "models" / "tail.toml")
r = run.result
print(f"{r['scene']}: {r['fit']['segments']} arcs, fit rms {r['fit']['rms_error']:.2e} m")
print(f"  stable: {r['stable']}, EI = {r['material']['EI']:.4g} N m^2, "
      f"critical stiffness EI_c = {r['critical_stiffness']:.4g} N m^2")
print(f"  residual max|dE/dk| = {r['residual']:.2e}, rest curvatures "
      f"{min(r['rest_curvatures']):.3g} .. {max(r['rest_curvatures']):.3g} 1/m")
print("  timings (s):", {k: round(v, 4) for k, v in r["timings"].items()})

OUT.mkdir(exist_ok=True)
for name, draw in plot.PICTURES.items():
    draw(r).savefig(OUT / f"quickstart-{name}.png", dpi=110)
print(f"pictures in {OUT}")
