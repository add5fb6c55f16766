r"""The steps of bounded inverse statics that refine its candidates.

:func:`rodopt.statics.bounded.solve_bounded` collects candidate answers and returns the
best verified one; the steps here produce the candidates beyond the baselines: an NLP
solve from a start (:func:`run_nlp`: steps 3 to 5), projected Newton from a candidate
(:func:`run_projected`: step 2, and the polish of step 6, :func:`polish_best`), random
admissible starts (:func:`random_starts`: step 7) and the NLP's polish of the best
candidate (:func:`nlp_polish`: step 8). Each adds what it finds to the
:class:`rodopt.statics.candidates.Collector`, which verifies and ranks it; none keeps
state across calls.
"""

import dataclasses

import numpy as np

from ..errors import SolverError
from ..geometry import node_angles
from .candidates import distinct, polish, random_rest_curvatures, same_shape
from .formulations.base import Flags, Method
from .objective import unwound
from .projected import DECREASE_RTOL, POLISH_RTOL, solve_projected

__all__ = ["auto_max_iter", "projected_max_iter", "run_nlp", "run_projected", "polish_best",
           "polish_each", "random_start_count", "random_starts", "nlp_polish",
           "nlp_polish_start", "stopped_polish", "polishable",
           "polish_weight", "PROJECTED_TANGENT_WEIGHT", "POLISH_MAX_N", "RANDOM_STARTS",
           "RANDOM_STARTS_MAX_N", "RANDOM_POLISHES", "FAST_RANDOM_STARTS",
           "HIGH_RANDOM_STARTS", "PAID_RTOL", "RANDOM_SEED", "NLP_POLISH_MAX_N",
           "NLP_POLISH_START_RATIO"]

#: IPOPT iterations of each NLP candidate unless the caller's options say otherwise:
#: ``clip(60000 / N, 200, 500)``, so that a stalled solve costs about the same at any
#: N; its last iterate is verified (or settled) anyway. On the battery the scaled
#: ``nlp-angles`` by name converged in 15 iterations (median), 128 (95th percentile); above
#: N = 300 one of 17 took more than 150 (168: with the floor at 150 ``auto`` answered that
#: wave 2.2 times farther from the sketch, and a curl that stalled there 1.65 times).
def auto_max_iter(n):
    """IPOPT's iteration limit for an ``auto`` NLP candidate of ``n`` arcs."""
    return int(min(500, max(200, 60000 // max(n, 1))))


def projected_max_iter(n):
    """Iterations of the projected-Newton candidate of ``n`` arcs: ``clip(1500 / N, 15,
    40)``. On the battery the median converged solve took 5 to 12 iterations and 95 %
    fewer than 36; those that do not converge (soft rods crawling towards far optima)
    cost O(N^3) an iteration, and the NLPs follow them anyway."""
    return int(min(40, max(15, 1500 // max(n, 1))))


#: Weight of the node-angle term in the polish (at most the caller's ``tangent_weight``):
#: it minimises the ranking score itself, with just enough of the term to hold the mode
#: node positions cannot see. With the NLPs' weight 1 the answers trade node distance
#: for angle error: on the battery's 250 rest-bounded problems up to N = 100, projected
#: Newton at 1e-3 from the answer at weight 1 moved 110 of them > 1 % closer to the
#: sketch (4 farther), the rest curvatures' total variation unchanged in the median
#: (1e-2: 104 closer, 12 farther; 1e-4: 113 and 2). Projected Newton at that weight
#: from the baseline instead (no weight-1 run first) lost the global pull of the angle
#: term: one problem ended 3.3 times farther.
PROJECTED_TANGENT_WEIGHT = 1e-3

#: Largest N at which the best candidate is polished (step 6) when projected Newton does
#: not run (N > :data:`rodopt.statics.projected.MAX_N`, rest bounds only). On the battery's
#: 104 answers at 101 to 300 arcs it moved 11 > 1 % closer to the sketch (four tornado
#: strokes 2.1 to 7.5 times, a wave 1.6 times) and none > 0.1 % farther, for 48.5 s instead
#: of 39.2 s; above 300 arcs its O(N^3) iterations took 0.3 to 71 s (2 of 19 > 1 % closer).
POLISH_MAX_N = 300
#: Random admissible starts (rest bounds only, N <= :data:`RANDOM_STARTS_MAX_N`): this many
#: rest-curvature vectors drawn in the box
#: (:func:`rodopt.statics.candidates.random_rest_curvatures`), each settled
#: from the clipped sketch and from its own rest shape; the distinct verified ones are
#: polished (step 6), best first (all: :data:`RANDOM_POLISHES`). Inverse elastica problems
#: have many stable optima and the NLPs and projected Newton all start near the sketch's closed
#: form; a start in another basin finds those they cannot reach, and which start's polish
#: lands closest is not told by the starts' own ranking (0153, N = 35: the fourth of eight
#: polishes 4.4 times closer than the best three). On the battery (2026-12-21, where the fast
#: path did not answer, N <= 100 against N <= 30 with three polished): 26 of 260 answers
#: > 0.1 % closer (up to 1.60 times), 1 farther (1.07 times), medians unchanged, the sum of
#: times at N <= 100 339 -> 507 s; also on the fast path (``random_starts=8``): 48 closer,
#: the median at N <= 100 10 times higher (docs/statics.md, "Random starts").
RANDOM_STARTS = 8
RANDOM_STARTS_MAX_N = 100
#: At most this many random starts' polishes in one solve; None: every distinct verified
#: start (the default draws at most 16 settled starts). With a cap of 16, sixteen starts
#: asked for (32 settled) answered two small problems of the seed-2 battery (2026-12-25)
#: farther than eight: the start whose polish was best was left out. Polishing all makes
#: more starts asked for a superset of fewer.
RANDOM_POLISHES = None
#: Random starts after the fast path's answer, and where the NLPs ran above
#: :data:`RANDOM_STARTS_MAX_N` arcs (up to :data:`POLISH_MAX_N`). On the battery (2026-12-25,
#: against none there): two after the fast path, 16 answers > 1 % closer (0001 3.8 times),
#: none farther, the sum of times +1 %, the medians up to 100 arcs 1.5 times; four, 9 more
#: at 2.5 times; two at 101 to 300 arcs, 13 more (0369 3.0 times), +30 % time there.
FAST_RANDOM_STARTS = 2
HIGH_RANDOM_STARTS = 2
#: Relative decrease of the best candidate's score by the first random starts' polishes
#: above which the default draws on up to :data:`RANDOM_STARTS` (where it drew fewer): a
#: problem whose first starts found a closer optimum than every other step has more of them.
#: On the battery's traces (2026-12-25: all eight draws of every rest-bounded problem up to
#: 300 arcs, replayed without step 8) the rule reached 15 of the 19 answers > 1 % closer that
#: eight draws everywhere reach, for a fifth of their time.
PAID_RTOL = 1e-3
#: The draws are the same in every call (no state across calls): a fixed seed.
RANDOM_SEED = 20101215
#: Largest N of step 8, the NLP's polish (:func:`nlp_polish`). On the battery (2026-12-21)
#: it moved 43 answers up to N = 500 > 0.1 % closer to the sketch and none farther at no
#: visible cost; above, on the 19 problems of 501 to 2000 arcs, 5 > 0.1 % closer (2 > 1 %:
#: 1.03 and 1.07 times) for 25 % more time, their median 2.96 -> 6.67 s.
NLP_POLISH_MAX_N = 500
#: Step 8 starts from the best NLP answer instead of a better-scoring non-NLP best when the
#: NLP's score is at most this many times the best's (:func:`nlp_polish_start`). On the
#: battery (2026-12-21) 15 answers > 0.1 % closer (up to 1.19 times), none farther.
NLP_POLISH_START_RATIO = 1.25


def run_nlp(problem, flags, start, collector, source, method=Method.NLP_ANGLES.value,
             unwind=False, max_iter=None):
    """One NLP solve (``method``, by default ``nlp-angles``) from ``start``; its polished
    answer, or its settled one. ``unwind``: the node-angle term from the turns of the start's
    nodes (:func:`rodopt.statics.objective.unwound`). ``max_iter``: IPOPT's limit unless the
    caller's options set one (default :func:`auto_max_iter`)."""
    from .formulations import get_formulation

    options = problem.options
    if "max_iter" not in options.ipopt:
        limit = auto_max_iter(problem.n) if max_iter is None else max_iter
        options = dataclasses.replace(options, ipopt={**options.ipopt, "max_iter": limit})
    form, built = get_formulation(method, problem.n, flags, options)
    data = problem.data(problem.material.EI)
    if unwind:
        data = unwound(data, start["angles"])
    try:
        sol = form.solve(data, start, strict=False)
    except SolverError as exc:
        stats = dict(exc.stats or {}, build_time=form.build_time if built else 0.0)
        return None, stats, str(exc)
    _, k0, stats = polish(problem, sol, form.build_time if built else 0.0)
    cand = collector.add(source, sol.angles, k0, stats)
    if not cand.verified:
        settled = collector.settle_and_add(f"settled {source}", sol.angles, sol.rest_curvatures,
                                           stats)
        if settled is not None and settled.verified:
            return settled, stats, ""
    return cand, stats, cand.reason


def polish_best(problem, col, log, stats, count=1, skip_polished=True):
    """The ``count`` best distinct verified candidates so far that are no polish
    themselves, each polished by projected Newton on the ranking score (node-angle
    weight :data:`PROJECTED_TANGENT_WEIGHT`; none when the best candidate is a polish
    already and ``skip_polished``); ``stats`` of the solve that produced the answer,
    with ``polished_from`` when a polish is the answer."""
    best = col.best()
    if best is None or (skip_polished and best.source == "polished"):
        return stats
    starts = [c for c in distinct([c for c in col.items if c.verified])
              if c.source != "polished"][:count]
    return polish_each(problem, col, log, starts, stats)


def nlp_polish(problem, col, log, stats):
    """Step 8: when the best candidate (or :func:`nlp_polish_start`'s) is an NLP's
    answer, or a polish that stopped short of converging (on the stability limit, or at
    its iteration limit: :func:`stopped_polish`), ``nlp-angles`` from it at the polish's
    node-angle weight
    (:func:`polish_weight`; its term from the answer's turns), stability constrained
    with ``stability="enforce"``, at most half of
    :func:`auto_max_iter` iterations: the NLP's own polish, which moves along the stability
    limit where projected Newton's trials leave the stable branch, and polishes where
    projected Newton does not run (curvature bounds, :data:`POLISH_MAX_N` < N <=
    :data:`NLP_POLISH_MAX_N`). ``stats`` of the solve that produced the answer."""
    best = nlp_polish_start(col)
    weight = polish_weight(problem)
    if (best is None or not (best.from_nlp or stopped_polish(best))
            or problem.stability == "any" or not weight < problem.tangent_weight
            or problem.n > NLP_POLISH_MAX_N):
        return stats
    light = dataclasses.replace(problem, tangent_weight=weight)
    s_start = {"angles": best.angles, "rest_curvatures": best.rest_curvatures,
               "EI": problem.material.EI}
    # (the stability constraint only with "enforce", as in step 3: with "check" the
    # answer's stability is verified, and the constrained NLP costs about twice as much an
    # iteration: the wave at N = 500 took 1.01 s with it against 0.24 s without step 8)
    flags = Flags(stability=problem.stability == "enforce",
                  curvature_bounds=problem.curvature_bounded)
    cand, st, why = run_nlp(light, flags, s_start, col, "nlp-polish", unwind=True,
                             max_iter=auto_max_iter(problem.n) // 2)
    log.append(f"nlp-polish: {'verified' if cand is not None and cand.verified else why}")
    if cand is not None and col.best() is cand:
        stats = dict(st, polished_from=best.source)
    return stats


def stopped_polish(cand):
    """Whether ``cand`` is a polish (step 6 or 7) that did not converge: stopped on the
    stability limit, where projected Newton's trials leave the stable branch and the NLP
    moves along it, or at its iteration limit. (``0203``, a fiddlehead stroke, N = 128: a
    polish stopped at its iteration limit ranks first, 1.13 times farther from the sketch
    than the NLP's polish of it; ``0411`` until the blocky random starts of 2026-12-25.)"""
    return cand.source == "polished" and cand.stats.get("status") != "converged"


def nlp_polish_start(col):
    """Step 8's start: the best candidate, or the best verified NLP answer when the best
    is not an NLP's and that answer scores within :data:`NLP_POLISH_START_RATIO` of it (a
    projected-Newton polish can rank first while the NLP's polish lands closer still)."""
    best = col.best()
    if best is None or best.from_nlp:
        return best
    nlps = [c for c in col.items if c.verified and c.from_nlp]
    if not nlps:
        return best
    close = min(nlps, key=lambda c: c.score)
    return close if close.score <= NLP_POLISH_START_RATIO * best.score else best


def polish_each(problem, col, log, starts, stats):
    """Polish each candidate of ``starts`` (projected Newton at :func:`polish_weight`);
    ``stats`` of the polish that became the best candidate, with ``polished_from`` (else
    ``stats`` as given)."""
    weight = polish_weight(problem)
    for start in starts:
        _, cand = run_projected(problem, col, start, log, source="polished", weight=weight)
        if cand is not None and col.best() is cand:
            stats = dict(cand.stats, polished_from=start.source)
    return stats


def random_start_count(problem, fast=False):
    """How many random starts step 7 draws first (by default up to :data:`RANDOM_STARTS`
    more when they paid, :func:`random_starts`): the caller's ``SolverOptions.random_starts``
    (on any bounded problem); by default, where projected Newton polishes them (rest bounds
    only, N <= :data:`POLISH_MAX_N`; else none), :data:`FAST_RANDOM_STARTS` after the fast
    path's answer (``fast``), :data:`RANDOM_STARTS` where the NLPs ran up to
    :data:`RANDOM_STARTS_MAX_N` arcs, :data:`HIGH_RANDOM_STARTS` above."""
    if problem.options.random_starts is not None:
        return problem.options.random_starts
    if not polishable(problem):
        return 0
    if fast:
        return FAST_RANDOM_STARTS
    return RANDOM_STARTS if problem.n <= RANDOM_STARTS_MAX_N else HIGH_RANDOM_STARTS


def random_starts(problem, col, log, kc, sketch_angles, fast=False):
    """Step 7's random starts (:func:`random_start_count` of them; ``fast``: after the fast
    path's answer): settled, verified, the distinct ones polished (:data:`RANDOM_POLISHES`)
    (best first) where projected Newton polishes (rest bounds only, N <=
    :data:`POLISH_MAX_N`); when fewer than :data:`RANDOM_STARTS` were drawn by default and
    their polishes paid (:func:`_paid`), the next draws of the same sequence up to
    :data:`RANDOM_STARTS` too. The statistics of a polish that became the best candidate
    (else None)."""
    count = random_start_count(problem, fast)
    if count <= 0:
        return None
    extend = problem.options.random_starts is None and polishable(problem)
    total = max(count, RANDOM_STARTS) if extend else count
    draws = random_rest_curvatures(problem, kc, total, RANDOM_SEED)
    before = col.best()
    stats, polished = _draw_and_polish(problem, col, log, draws[:count], sketch_angles, [], None)
    if total > count and _paid(before, col.best()):
        log.append(f"random starts paid: {total - count} more")
        stats, _ = _draw_and_polish(problem, col, log, draws[count:], sketch_angles, polished,
                                    stats)
    return stats


def _paid(before, best):
    """Whether the first random starts paid: ``best`` (the best candidate after them) scores
    more than :data:`PAID_RTOL` below ``before`` (the best before them), or is the first
    verified candidate."""
    if best is None:
        return False
    return before is None or best is not before and best.score < (1.0 - PAID_RTOL) * before.score


def _draw_and_polish(problem, col, log, draws, sketch_angles, polished, stats):
    """Settle each rest-curvature vector of ``draws`` from the clipped sketch and from its
    own rest shape, verify (once where both settle to the same equilibrium, within
    :data:`rodopt.statics.candidates.DISTINCT_RTOL` rad), polish the distinct verified ones
    (best first, at most :data:`RANDOM_POLISHES` in all when set, none like one of
    ``polished``, the settled starts polished before): ``(stats, polished)``, ``stats``
    those of a polish that became the best candidate (else as given), ``polished`` the
    settled starts polished so far."""
    first, alike = len(col.items), 0
    for k0 in draws:
        k0 = np.clip(k0, *problem.rest)
        kept = None
        for angles in (sketch_angles, node_angles(problem.spline.lengths, k0,
                                                  problem.spline.theta0)):
            # the same equilibrium from both starts (most draws) is verified once
            cand = col.settle_and_add("random start", angles, k0, like=kept)
            if cand is not None and cand is kept:
                alike += int(cand.verified)
            elif kept is None:
                kept = cand
    drawn = [c for c in col.items[first:] if c.verified]
    log.append(f"random starts: {len(drawn) + alike} of {2 * len(draws)} settled and verified"
               + (f" ({alike} alike)" if alike else ""))
    if not polishable(problem):
        return stats, polished
    # (a settled start like one polished before polishes to the same answer)
    fresh = [c for c in distinct(drawn) if not any(same_shape(c, p) for p in polished)]
    if RANDOM_POLISHES is not None:
        fresh = fresh[:max(RANDOM_POLISHES - len(polished), 0)]
    return polish_each(problem, col, log, fresh, stats), polished + fresh


def polishable(problem):
    """Whether projected Newton polishes candidates: rest bounds only, N <= :data:`POLISH_MAX_N`."""
    return not problem.curvature_bounded and problem.n <= POLISH_MAX_N


def polish_weight(problem):
    """The polish's node-angle weight: :data:`PROJECTED_TANGENT_WEIGHT`, at most the caller's."""
    return min(problem.tangent_weight, PROJECTED_TANGENT_WEIGHT)


def run_projected(problem, col, seed, log, source="projected", weight=None, polish=False):
    """Projected Newton from the candidate ``seed`` (node-angle weight ``weight``, default
    the problem's; with ``polish``, continued by the polish once converged: the candidate
    is then ``"polished"``), its answer added to ``col``: ``(status, candidate)``,
    ``(None, None)`` without a seed or a stable start. A run at ``weight`` (a polish of step
    6 or 7) stops where it reaches the end of an earlier run at the polish weight
    (``col.ends``, :func:`rodopt.statics.projected.solve_projected`'s ``joins``): then
    ``("joined", None)``, no new candidate (the end it reached is one already); the end of
    every other run at that weight that converged (a local minimum: not one stopped on the
    stability limit, stalled or out of iterations, where a run passing by may still go
    lower) and verified is added to ``col.ends``. (Every run given ``col.ends`` is at the
    polish weight, :func:`polish_weight`: the ends' objectives compare.)"""
    if seed is None:
        return None, None
    if weight is not None:
        problem = dataclasses.replace(problem, tangent_weight=weight)
    # a polish stops where it reaches the end of an earlier one (col.ends): no new answer
    joins = col.ends if weight is not None and not polish else ()
    res = solve_projected(problem, seed.rest_curvatures, seed.angles,
                          max_iter=projected_max_iter(problem.n),
                          polish_weight=polish_weight(problem) if polish else None,
                          rtol=POLISH_RTOL if weight is not None else DECREASE_RTOL,
                          unwind=weight is not None, joins=joins)
    if res is None:
        return None, None
    if res.stats["status"] == "joined":
        start_of_end = col.ends[res.stats["joined"]][3]
        log.append(f"{source}: joined the end of the polish from {start_of_end}")
        return "joined", None
    if res.stats["polished"]:
        source = "polished"
    cand = col.add(source, res.angles, res.rest_curvatures,
                   dict(res.stats, solver="projected-newton", build_time=0.0))
    minimum = res.stats.get("polish_status", res.stats["status"]) == "converged"
    if (weight is not None or res.stats["polished"]) and minimum and cand.verified:
        col.ends.append(res.end() + (seed.source,))
    ratio = res.stats["limit_ratio"]      # (least pencil eigenvalue / least margin)
    where = "" if ratio is None else f" (stability cut, nu = {ratio:.3g} nu_f)"
    log.append(f"{source}: {res.stats['status']}{where}, "
               f"{'verified' if cand.verified else cand.reason}")
    return res.stats["status"], cand
