"""Candidate answers of bounded inverse statics: what a candidate holds, how one is
verified and ranked as it is collected, and where candidates start (the clipped sketch,
settled rest curvatures, random admissible rest curvatures).

The strategy that combines them is :mod:`rodopt.statics.bounded`.
"""

from dataclasses import dataclass, field

import numpy as np

from ..energy import equilibrium_rest_curvatures
from ..errors import SolverError
from ..geometry import ArcSpline, node_angles
from .acceptance import snap, snap_curvatures, verify
from .forward import newton_statics
from .objective import objective_and_score

__all__ = ["Candidate", "Collector", "clipped_angles", "settle", "equilibrium_start", "polish",
           "RANDOM_BLOCKS",
           "distinct", "same_shape", "random_rest_curvatures", "DISTINCT_RTOL"]

#: Two verified candidates are the same answer when their nodes agree to this (in L).
DISTINCT_RTOL = 1e-6


@dataclass(frozen=True)
class Candidate:
    """One candidate answer and its verification.

    Attributes
    ----------
    source : str
        ``"baseline"``, ``"nlp"``, ``"settled nlp"``, ``"nlp-stable"``, ...
    equilibrium : ArcSpline
    rest_curvatures : ndarray, shape (N,)
    objective : float
        The NLPs' objective ``J + w R`` of this answer.
    score : float
        What answers are ranked by: the sum of squared node distances to the
        sketch (in units of L) plus the smoothness term (``J`` without its
        node-angle regulariser).
    verified : bool
    reason : str
        Why it is not verified ("" when it is).
    report : StabilityReport or None
    stats : dict
        Solver statistics of the solve that produced it.
    angles : ndarray, shape (N+1,)
        The node angles as the solver gave them (the start of a later NLP).
    """

    source: str
    equilibrium: ArcSpline
    rest_curvatures: np.ndarray
    objective: float
    score: float
    verified: bool
    reason: str
    report: object = None
    stats: dict = field(default_factory=dict)
    angles: np.ndarray = None

    @property
    def from_nlp(self):
        """Whether an NLP produced it (``"nlp"``, ``"settled nlp"``, ``"nlp-stable"``,
        ``"nlp-curvature"``, ``"nlp-polish"``, ...)."""
        return "nlp" in self.source

    def summary(self, sketch):
        """Plain-Python summary: source, shape errors, objective, stability margin."""
        dist = np.linalg.norm(self.equilibrium.nodes() - sketch.nodes(), axis=1)
        return {"source": self.source, "shape_rms": float(np.sqrt(np.mean(dist**2))),
                "shape_error": float(dist.max()), "objective": self.objective,
                "score": self.score,
                "min_eigenvalue": None if self.report is None else self.report.min_eigenvalue,
                "critical_stiffness": None if self.report is None else
                self.report.critical_stiffness}


def clipped_angles(spline, curvature):
    """Node angles of the sketch with its curvatures clipped to ``curvature`` bounds."""
    k = np.clip(spline.curvatures, curvature[0], curvature[1])
    return node_angles(spline.lengths, k, spline.theta0)


def settle(lengths, k0, EI, q, angles):
    """The stable equilibrium forward Newton reaches from ``angles``; None if it fails."""
    try:
        out, _ = newton_statics(lengths, k0, EI, q, angles)
    except SolverError:
        return None
    return out


def equilibrium_start(spline, start, q):
    """Start an NLP from the equilibrium Newton reaches from the clipped sketch.

    The clipped closed-form ``k0`` with the (clipped) sketch shape violates the
    equilibrium rows; their forward-statics equilibrium satisfies them and is
    stable, which matters most when stability is constrained: an interior-point
    method started where the stability pivots are negative crawls (146 against
    16 iterations at N = 40). O(N); if Newton fails the clipped start is kept.
    """
    angles = settle(spline.lengths, start["rest_curvatures"], start["EI"], q, start["angles"])
    return start if angles is None else dict(start, angles=angles)


class Collector:
    """Candidates of one problem, verified as they come."""

    def __init__(self, problem):
        self.problem = problem
        self.data = problem.data(problem.material.EI)
        self.items = []
        # ends of the projected runs at the polish's weight that converged and verified:
        # (angles, objective, targets, source of their start), which a later polish stops
        # at (projected.solve_projected's joins, refine.run_projected)
        self.ends = []

    def add(self, source, angles, k0, stats=None):
        p = self.problem
        eq = ArcSpline.from_angles(p.spline.lengths, angles, p.spline.origin)
        shape_angles = angles
        snapped = snap_curvatures(eq, p.curvature) if p.curvature_bounded else eq
        ok = False
        if snapped is not eq:
            # (rounding-level excesses put on the bounds, ranked as the snapped shape; the
            # shape as given when only that verifies)
            ok, reason, report = verify(p, snapped, k0, p.material)
            if ok:
                eq, shape_angles = snapped, snapped.angles()
        if not ok:
            ok, reason, report = verify(p, eq, k0, p.material)
        k0 = np.asarray(k0, float)
        value, score = objective_and_score(self.data, shape_angles, k0)
        cand = Candidate(source=source, equilibrium=eq, rest_curvatures=k0, objective=value,
                         score=score, verified=ok, reason=reason, report=report,
                         stats=dict(stats or {}), angles=np.array(angles, dtype=float))
        self.items.append(cand)
        return cand

    def settle_and_add(self, source, angles, k0, stats=None, like=None):
        """Clip ``k0`` to the rest bounds and settle from ``angles``; None when that fails.
        Where the equilibrium is the candidate ``like``'s (node angles within
        :data:`DISTINCT_RTOL` rad), ``like`` itself, not verified or added again."""
        p = self.problem
        k0 = np.clip(k0, *p.rest)
        settled = settle(p.spline.lengths, k0, p.material.EI, p.q, angles)
        if settled is None:
            return None
        if like is not None and np.max(np.abs(settled - like.angles)) <= DISTINCT_RTOL:
            return like
        return self.add(source, settled, k0, stats)

    def best(self):
        ok = [c for c in self.items if c.verified]
        return min(ok, key=lambda c: c.score) if ok else None


def polish(problem, sol, build_time):
    """An NLP's answer as an exact equilibrium: ``(equilibrium, k0, stats)``.

    ``k0`` is the closed form of the NLP's shape (:func:`equilibrium_rest_curvatures`),
    its rounding-level bound violations (<= 1e-12 relative) snapped onto the bound;
    ``stats`` are the solver's with ``build_time``, ``objective``,
    ``nlp_moment_residual`` (before the polish) and ``polish_change``.
    """
    spline = problem.spline
    eq = ArcSpline.from_angles(spline.lengths, sol.angles, spline.origin)
    k0 = snap(equilibrium_rest_curvatures(eq, sol.EI, problem.q), problem.rest, eq.length)
    stats = dict(sol.stats, build_time=build_time, objective=sol.objective,
                 nlp_moment_residual=sol.stats["moment_residual"],
                 polish_change=float(np.max(np.abs(k0 - sol.rest_curvatures))))
    return eq, k0, stats


def distinct(verified):
    """Verified candidates with different shapes, best objective first."""
    out = []
    for c in sorted(verified, key=lambda c: c.score):
        if not any(same_shape(c, other) for other in out):
            out.append(c)
    return out


def same_shape(a, b):
    """Whether two candidates are the same answer: nodes within :data:`DISTINCT_RTOL` L."""
    tol = DISTINCT_RTOL * a.equilibrium.length
    return not np.max(np.abs(a.equilibrium.nodes() - b.equilibrium.nodes())) > tol


#: Blocks of a piecewise-constant random start (:func:`random_rest_curvatures`): 1 to this
#: many along the rod.
RANDOM_BLOCKS = 4


def random_rest_curvatures(problem, kc, count, seed):
    """``count`` admissible rest-curvature vectors, shape (count, N): alternately
    piecewise constant along the rod (the first; :func:`_block_fractions`) and uniform in
    the box, each entry on its own. For both, an infinite side of the box is taken ``10 / L``
    beyond ``kc``, the closed form clipped to the box (about 1.6 turns over the rod); every
    draw is clipped to the box (the side ``1`` of a block lands there up to rounding). The
    same draws for the same arguments (``seed``: a seed of :func:`numpy.random.default_rng`).

    Why blocks: a draw independent in every arc averages out along the rod (its node
    angles are a random walk whose spread shrinks like ``1/sqrt(N)``), while the optima of
    bounded problems hold whole stretches of the rod on a bound. Until 2026-12-25 the
    first kind of draw was the closed form plus a normal deviation of 0.3 of the box's width in
    every arc, clipped to the box (``benchmarks/README.md``, "Blocky random starts").
    """
    rng = np.random.default_rng(seed)
    lo, hi = problem.rest
    reach = 10.0 / problem.spline.length
    flo = np.where(np.isfinite(lo), lo, kc - reach)
    fhi = np.where(np.isfinite(hi), hi, kc + reach)
    out = np.empty((count, kc.size))
    for s in range(count):
        if s % 2:
            fraction = rng.random(kc.size)
        else:
            fraction = _block_fractions(rng, problem.spline.lengths)
        out[s] = np.clip(flo + (fhi - flo) * fraction, lo, hi)
    return out


def _block_fractions(rng, lengths):
    """Fractions of the box's width, shape (N,), constant on each of 1 to
    :data:`RANDOM_BLOCKS` blocks of the rod cut at uniform random arc lengths (an arc
    belongs to the block of its midpoint); each block's level uniform in [0, 1), and with
    probability one half rounded to the nearer side of the box (0 or 1)."""
    n = lengths.size
    blocks = int(rng.integers(1, min(RANDOM_BLOCKS, n) + 1))
    mid = np.cumsum(lengths) - 0.5 * lengths
    cuts = np.sort(rng.random(blocks - 1)) * float(np.sum(lengths))
    level = rng.random(blocks)
    level = np.where(rng.random(blocks) < 0.5, np.round(level), level)
    return level[np.searchsorted(cuts, mid)]
