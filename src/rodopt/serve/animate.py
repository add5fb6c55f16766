"""``POST /api/simulate``: the scene solved as for ``/api/solve``, then pulled and released.

The body is a ``/api/solve`` body plus an ``animate`` table (all optional)::

    duration    simulated time (s), default 3, at most MAX_DURATION
    fps         frames per second of the answer, default 30, at most MAX_FPS
    pull        force on the free end [fx, fy] (N), default [0, -PULL * q L]
    until  time the pull stops (s), default 0.5
    damping     damping ratio zeta of rodopt.simulate, default 0.3

The rod starts at rest in the equilibrium of inverse statics; the time step is
the one nearest ``rodopt.simulate``'s default that divides ``1 / fps``, so that
every frame falls on a step (the frames are exactly ``k / fps`` apart). Runs in a solver
process, under the pool's time limit, like a solve.
"""

import dataclasses
import math
import numbers

import numpy as np

from .. import _validate as V
from ..dynamics.simulate import default_step
from .solve import SOURCE, RequestError, TooLarge, check_body, solve_run

__all__ = ["MAX_DURATION", "MAX_FPS", "MAX_ANIMATE_ARCS", "MAX_STEPS", "PULL", "KEYS",
           "AnimateRequest", "parse_animate", "check_simulate_body", "simulate_body"]

#: Longest simulated time per request (s).
MAX_DURATION = 10.0
#: Most frames per second in an answer.
MAX_FPS = 60
#: Most arcs a request may animate (a time step costs O(N^3): a dense Newton matrix).
MAX_ANIMATE_ARCS = 200
#: Most time steps per request (a stiff, short rod needs tiny steps).
MAX_STEPS = 20_000
#: The default pull on the tip: this fraction of the rod's weight ``q L``, downwards.
PULL = 0.5
#: Keys of the ``animate`` table.
KEYS = ("duration", "fps", "pull", "until", "damping")


@dataclasses.dataclass(frozen=True)
class AnimateRequest:
    """The ``animate`` table of a ``/api/simulate`` request; ``pull`` None is the default
    pull. (A scene file's ``[animate]`` table, which films any perturbation, is
    :class:`rodopt.io.scene.AnimateSpec`.)"""

    duration: float = 3.0
    fps: int = 30
    pull: tuple = None
    until: float = 0.5
    damping: float = 0.3


def _field(key):
    return f"{SOURCE}: [animate].{key}"


def _over(table, key, limit, unit):
    """TooLarge (413) when ``key`` is a number above ``limit``; other errors are checked after."""
    value = table.get(key)
    if isinstance(value, numbers.Real) and not isinstance(value, bool) and value > limit:
        raise TooLarge(f"{_field(key)}: at most {limit:g}{unit} per request, got {value:g}")


def parse_animate(data):
    """The :class:`AnimateRequest` of a request body's ``animate`` table.

    Raises
    ------
    RequestError
        400: ``animate`` is not a table, or has an unknown key.
    InputError
        400: a field of the wrong type or sign (named, with its value).
    TooLarge
        413: ``duration`` over :data:`MAX_DURATION`, ``fps`` over :data:`MAX_FPS`.
    """
    raw = data.get("animate", {})
    if not isinstance(raw, dict):
        raise RequestError(f"{SOURCE}: [animate]: expected a table, got {type(raw).__name__}")
    for key in raw:
        if key not in KEYS:
            raise RequestError(f"{_field(key)}: unknown key{V.did_you_mean(key, KEYS)} "
                               f"(expected one of {', '.join(KEYS)})")
    _over(raw, "duration", MAX_DURATION, " s")
    _over(raw, "fps", MAX_FPS, "")
    spec = AnimateRequest()
    values = {}
    for key, check in (("duration", {"positive": True}), ("until", {"nonnegative": True}),
                       ("damping", {"nonnegative": True})):
        if key in raw:
            values[key] = V.real_scalar(_field(key), raw[key], **check)
    if "fps" in raw:
        values["fps"] = V.integer(_field("fps"), raw["fps"], minimum=1)
    if "pull" in raw:
        values["pull"] = V.finite_pair(raw["pull"])
        if values["pull"] is None:
            raise RequestError(f"{_field('pull')}: expected [fx, fy], two finite numbers (N), "
                               f"got {V.short(raw['pull'], 60)}")
    return dataclasses.replace(spec, **values)


def check_simulate_body(data):
    """Refuse a ``/api/simulate`` body before any solve (the checks of ``/api/solve`` too).

    Raises
    ------
    RequestError, TooLarge, InputError
        As :func:`rodopt.serve.solve.check_body` and :func:`parse_animate`; 413 for
        ``fit.segments`` over :data:`MAX_ANIMATE_ARCS`.
    """
    check_body(data)
    parse_animate(data)
    fit = data.get("fit")
    segments = fit.get("segments") if isinstance(fit, dict) else None
    if isinstance(segments, int) and not isinstance(segments, bool) and \
            segments > MAX_ANIMATE_ARCS:
        raise TooLarge(f"{SOURCE}: [fit].segments: at most {MAX_ANIMATE_ARCS} arcs can be "
                       f"animated per request, got {segments}")


def _step(lengths, material, spec):
    """The step nearest rodopt's default that divides ``1 / fps``; TooLarge past MAX_STEPS.

    At most 1.5 times the default (33 steps a reference period instead of 50).
    """
    frame = 1.0 / spec.fps
    dt = frame / max(1, round(frame / default_step(lengths, material)))
    steps = math.ceil(spec.duration / dt - 1e-9)
    if steps > MAX_STEPS:
        raise TooLarge(f"{SOURCE}: [animate].duration: {spec.duration:g} s needs {steps} time "
                       f"steps of {dt:.3g} s for this rod (1/50 of its period); at most "
                       f"{MAX_STEPS} per request")
    return min(dt, spec.duration)


def simulate_body(data):
    """The answer of ``POST /api/simulate`` for a parsed body.

    Returns
    -------
    dict
        ``t`` (F,) frame times (s); ``nodes`` (F, N+1, 2) node positions (m);
        ``angles`` (F, N+1) node tangent angles (rad); ``energy`` (F,) kinetic
        plus potential energy (J); ``animate`` the settings used (the pull in N);
        ``stats`` of :func:`rodopt.simulate` plus ``frames``. ``F`` is about
        ``duration * fps + 1``; frame 0 is the equilibrium of ``/api/solve``.

    Raises
    ------
    RodoptError
        Bad input (naming the field), a limit, a solver failure.
    """
    from ..dynamics.simulate import simulate

    check_simulate_body(data)
    spec = parse_animate(data)
    run = solve_run({k: v for k, v in data.items() if k != "animate"})
    inverse = run.inverse
    eq, material = inverse.equilibrium, inverse.material
    if eq.n_segments > MAX_ANIMATE_ARCS:
        raise TooLarge(f"{SOURCE}: [fit]: the fit has {eq.n_segments} arcs; at most "
                       f"{MAX_ANIMATE_ARCS} can be animated per request")
    if not material.rhoS > 0:
        raise RequestError(f"{SOURCE}: [material]: play needs a positive mass per length "
                           f"rhoS, got {material.rhoS:g} kg/m")
    L = float(np.sum(eq.lengths))
    pull = spec.pull
    if pull is None:        # without gravity: a force that bends the rod about as much
        scale = material.q * L if material.q > 0 else material.EI / L**2
        pull = (0.0, -PULL * scale)
    dt = _step(eq.lengths, material, spec)
    traj = simulate(inverse, duration=spec.duration, dt=dt, tip_force=pull,
                    force_until=spec.until, damping=spec.damping, integrator="midpoint")
    frames = traj.frames(spec.fps)
    stats = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in traj.stats.items()}
    return {"t": traj.t[frames].tolist(), "nodes": traj.nodes()[frames].tolist(),
            "angles": traj.angles[frames].tolist(), "energy": traj.energy()[frames].tolist(),
            "animate": dataclasses.asdict(dataclasses.replace(spec, pull=list(pull))),
            "stats": dict(stats, frames=int(frames.size))}
