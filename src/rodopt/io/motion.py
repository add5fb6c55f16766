"""The ``[animate]`` stage of a scene: simulate the solved rod, write its motion."""

import math
import time

from ..geometry import ArcSpline

__all__ = ["animate_stage", "animation_summary", "write_motion"]


def animate_stage(scene, inverse, material, progress):
    """``rodopt.simulate`` as the ``[animate]`` table asks, from the equilibrium.

    ``progress(scene_name, "animate", 0, text)`` about every 10 % of a run.
    """
    from ..dynamics import simulate

    spec = scene.animate
    eq = inverse.equilibrium
    L = eq.length
    kwargs = dict(duration=spec.duration, dt=spec.dt, damping=spec.damping,
                  integrator=spec.integrator, start=eq)
    if spec.perturbation == "pull":
        kwargs.update(tip_force=spec.pull or (0.0, -0.5 * material.q * L),
                      force_until=spec.until)
    elif spec.perturbation == "shake":
        amp, freq, until = spec.amplitude or L / 20.0, spec.frequency, spec.until
        x0, y0, a0 = float(eq.origin[0]), float(eq.origin[1]), eq.theta0

        def shake(t):
            return (x0 + (amp * math.sin(2.0 * math.pi * freq * t) if t < until else 0.0), y0, a0)

        kwargs.update(base_motion=shake)
    elif spec.perturbation == "release":
        kwargs.update(start=ArcSpline(eq.lengths, inverse.rest_curvatures, eq.theta0, eq.origin))

    def report(fraction, t):
        if round(fraction * 50) % 5 == 0:
            progress(scene.name, "animate", 0.0, f"{fraction:.0%} ({t:.2f} s simulated)")

    return simulate(eq.lengths, inverse.rest_curvatures, material, theta0=eq.theta0,
                    origin=eq.origin, progress=report if progress is not None else None,
                    **kwargs)


def animation_summary(scene, traj, equilibrium):
    dev = traj.deviation(equilibrium)
    spec = scene.animate
    return {"perturbation": spec.perturbation, "duration": float(traj.t[-1]), "fps": spec.fps,
            "dt": traj.stats["dt"], "steps": traj.stats["iterations"],
            "integrator": spec.integrator, "damping": spec.damping,
            "max_deviation": float(dev.max()), "final_deviation": float(dev[-1]),
            "energy_start": float(traj.energy()[0]), "energy_end": float(traj.energy()[-1]),
            "stats": dict(traj.stats)}


def write_motion(run, folder, plots, timings, progress):
    """``trajectory.npz``, and with pictures ``energy.png`` and the animation."""
    from ..dynamics.animate import energy_figure, has_ffmpeg, write_animation

    spec, traj = run.scene.animate, run.trajectory
    t0 = time.perf_counter()
    traj.save(folder / "trajectory.npz")
    files = ["trajectory.npz"]
    if plots:
        energy_figure(traj).savefig(folder / "energy.png", dpi=run.scene.output.dpi,
                                    metadata={"Software": None})
        files.append("energy.png")
        eq = run.inverse.equilibrium
        rest = ArcSpline(eq.lengths, run.inverse.rest_curvatures, eq.theta0, eq.origin)
        kinds = (["gif"] if spec.gif else []) + (["mp4"] if spec.mp4 and has_ffmpeg() else [])
        for kind in kinds:
            write_animation(traj, folder / f"animation.{kind}", fps=spec.fps, sketch=eq,
                            rest=rest, titles=[run.scene.name])
            files.append(f"animation.{kind}")
    timings["motion_outputs"] = dt = time.perf_counter() - t0
    if progress is not None:
        progress(run.scene.name, "motion", dt, ", ".join(files))
    return files
