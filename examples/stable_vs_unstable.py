"""The same drawn curl as a stable rod and as an unstable one, side by side.

Both have rest curvatures that make the drawing an exact equilibrium; the left
rod has EI = 2 EI_c, the right one EI = EI_c / 2. Nudged by 1e-5 rad in the first arc, the
left one stays, the right one falls. Writes
docs/img/stable-vs-unstable.gif (run from the repository root).
"""

import numpy as np

import rodopt
from rodopt.dynamics.animate import write_animation

s = np.linspace(0.0, 1.0, 31)
sketch = rodopt.ArcSpline(np.diff(s), 2.5 * np.sin(5 * s[:-1]) + 0.3, theta0=-0.3)
EI_c = rodopt.critical_stiffness(sketch, rhoS=1.0)
motions = []
for EI in (2.0 * EI_c, 0.5 * EI_c):
    result = rodopt.inverse_statics(sketch, rodopt.Material(EI=EI, rhoS=1.0))
    k = result.equilibrium.curvatures.copy()
    k[0] += 1e-5 / sketch.lengths[0]
    nudged = rodopt.ArcSpline(sketch.lengths, k, sketch.theta0)
    motions.append(rodopt.simulate(result, start=nudged, duration=9.0, damping=0.05))
    print(f"EI = {EI:.3g} N m^2, stable: {result.stable}, largest deviation "
          f"{motions[-1].deviation(sketch).max():.3g} m")
write_animation(motions, "docs/img/stable-vs-unstable.gif", fps=12, sketch=sketch, dpi=90,
                titles=["EI = 2 EI_c: stays", "EI = EI_c / 2: falls"])
