r"""Bounded inverse statics that always answers: candidates, verification, choice.

With rest-curvature bounds only, a stable equilibrium inside the bounds always
exists: the *baseline*, the rod with the closed-form rest curvatures clipped to
the bounds, settled by forward statics. So ``method="auto"`` never stops at a
solver's failure; it collects candidate answers and returns the best one that
passes the project's own verification:

1. **baseline**: clipped closed form, settled from the (clipped) sketch and from
   its own rest shape (with curvature bounds the latter only when the first NLP's
   answer is not the best candidate); with curvature bounds also the clipped sketch
   and the rod turning down as fast as the bounds allow, each with its closed-form
   ``k0``;
2. **projected** (rest bounds only, N <= :data:`rodopt.statics.projected.MAX_N`):
   projected Newton on ``k0`` along stable equilibria from the baseline settled
   from the sketch (:mod:`rodopt.statics.projected`), every iterate an admissible
   stable equilibrium, continued by the polish of step 6 once converged. Converged
   and verified, it is the answer and no NLP runs (nor, unless the rod is soft,
   ``EI < SOFT_STIFFNESS q L^3``, the baseline from the rest shape; when another
   candidate is closer than the polished answer, or its start than the optimum before
   the polish, the closest unpolished candidate is polished too); else (also when
   the iterates stopped on the stability limit, which is then a constraint of their
   model: :mod:`rodopt.statics.limit`) the baseline from the rest shape follows, and
   projected Newton again from it when it is the better start;
3. **nlp**: ``nlp-angles`` from the baseline settled from the sketch (exactly
   the start of ``method="nlp-angles"``), stability constrained when asked
   (``stability="enforce"``), at most :func:`auto_max_iter` iterations; its last
   iterate is kept even when IPOPT stops without converging (``strict=False``):
   a stalled solve that verifies is an answer; with rest bounds only and N <=
   :data:`CURVATURE_START_MAX_N`, ``nlp-curvature`` from the same start too (another
   path, often to another optimum: where projected Newton did not end the solve, most
   stopped on the stability limit, whose optima are many), and then one more candidate
   polished in step 6;
4. **settled nlp**: when the NLP's answer is not itself verified (a stalled
   iterate, an unstable equilibrium, rest curvatures off the bounds after the
   polish), its rest curvatures clipped to the bounds and settled from its shape:
   an exact, stable equilibrium near it;
5. **nlp-stable**: when no NLP answer is the best verified candidate (its
   optimum was unstable, it stalled, a baseline is closer), ``nlp-angles`` again
   with the stability constraint, from the best verified candidate; and when the
   projected iterates stopped at the stability limit and the NLP's answer is the
   best, from that limit (the node-angle term measured from the seed's turns when it
   winds otherwise than the sketch, :func:`rodopt.statics.objective.unwound`, as in every
   polish of step 6);
6. **polished** (as step 2): the best four distinct candidates, each polished by
   projected Newton on the ranking score itself, the node-angle term at
   :data:`PROJECTED_TANGENT_WEIGHT` (the NLPs' weight ``w_t`` trades node distance
   for angle error; on the battery the polish moved 172 of 500 answers > 0.1 %
   closer to the sketch and none farther); above projected Newton's range, up to
   :data:`POLISH_MAX_N` arcs (rest bounds only), the best candidate alone (one more
   in either case when ``nlp-curvature`` ran);
7. **random starts** (by default rest bounds only, N <= :data:`POLISH_MAX_N`;
   :func:`random_start_count`): :data:`RANDOM_STARTS` admissible rest curvatures drawn in
   the box from a fixed seed where the NLPs ran up to :data:`RANDOM_STARTS_MAX_N` arcs,
   :data:`HIGH_RANDOM_STARTS` above, :data:`FAST_RANDOM_STARTS` after step 2's fast path;
   each settled from the clipped sketch and from its own rest shape, up to
   :data:`RANDOM_POLISHES` distinct verified ones polished as in step 6 (on the battery,
   2026-12-25, with step 8 below: 34 answers > 1 % closer than with eight where the NLPs
   ran alone, up to 3.8 times, none farther, the sum of times +14 %; asked for with
   ``SolverOptions(random_starts=8)`` on every bounded problem: the wide search, about 1.6
   times the default's median time);
8. **nlp-polish**: when the best candidate is still an NLP's answer (projected Newton
   could not move it: it sits on the stability limit, where its trials leave the stable
   branch, or projected Newton does not run: curvature bounds, N > :data:`POLISH_MAX_N`),
   or a polish that stopped on that limit or at its iteration limit,
   ``nlp-angles`` from it at the polish's node-angle weight, stability constrained with
   ``"enforce"``, at most half of :func:`auto_max_iter` iterations, N <=
   :data:`NLP_POLISH_MAX_N` (:func:`_nlp_polish`); also from the best NLP answer when
   a better-ranked polish or baseline scores within :data:`NLP_POLISH_START_RATIO` of it
   (:func:`_nlp_polish_start`).

Verification (:func:`rodopt.statics.acceptance.verify`) is independent of the
solvers: rest curvatures inside their bounds, equilibrium curvatures inside theirs,
every arc's moment imbalance at most ``RESIDUAL_TOL`` times its moment scale
(:func:`rodopt.statics.forward.moment_scales`), Hessian positive definite (and the
margin with ``stability="enforce"``). Candidates are ranked by their squared
node distances to the sketch plus the smoothness term
(:func:`rodopt.statics.objective.objective` without the node-angle regulariser),
evaluated here for every one. Nothing depends on earlier calls: IPOPT starts
afresh every solve, and the projected iteration is plain numpy.
"""

import dataclasses
import time

import numpy as np

from ..energy import equilibrium_rest_curvatures
from ..errors import InfeasibleError, SolverError
from ..geometry import ArcSpline, node_angles
from .acceptance import CURVATURE_RTOL, excess_by_entry
from .candidates import (Candidate, Collector, clipped_angles, distinct, equilibrium_start,
                         polish, random_rest_curvatures, settle)
from .formulations.base import Flags, Method
from .objective import unwound
from .problem import violation
from .projected import MAX_N as PROJECTED_MAX_N
from .projected import DECREASE_RTOL, POLISH_RTOL, solve_projected

__all__ = ["Candidate", "solve_bounded", "settle", "equilibrium_start", "clipped_angles",
           "auto_max_iter", "projected_max_iter", "polish", "POLISH_MAX_N",
           "random_rest_curvatures", "random_start_count"]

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
#: Below this ``EI / (q L^3)`` the baseline from the rest shape is settled even when
#: projected Newton from the sketch's baseline converged: a soft rod has several stable
#: equilibria, and the one its rest shape falls into can be closer to the sketch. On the
#: battery that start gave the answer (or beat a converged projected one) only at
#: ``EI / (q L^3) <= 3.6e-4`` (24 problems; at 1.4e-5 it was 37 % closer than the
#: converged answer from the sketch's baseline).
SOFT_STIFFNESS = 1e-2
#: Largest N at which ``nlp-curvature`` runs as a further NLP start (rest bounds only:
#: the problems projected Newton did not answer, and every one above its 100 arcs). Its
#: path in curvature coordinates often ends in another optimum (on the stability limit, and
#: on stiff curls and strokes). Up to 30 arcs since 2026-12-15; raised to 200 (2026-12-21)
#: once its derivatives cost O(N^2) instead of AD's sweep per variable: on the battery,
#: against the best answer of every run of that session and the last, the answers more than
#: 1 % farther from the sketch went from 29 of 450 (limit 30) to 22 (100) and 12 (200), the
#: median time at 101 to 200 arcs from 0.49 to 1.61 s (that machine; 150: 16 and 1.14 s):
#: docs/statics.md, "nlp-curvature up to 200 arcs".
CURVATURE_START_MAX_N = 200
#: Largest N at which the best candidate is polished (step 6) when projected Newton does
#: not run (N > :data:`rodopt.statics.projected.MAX_N`, rest bounds only). On the battery's
#: 104 answers at 101 to 300 arcs it moved 11 > 1 % closer to the sketch (four tornado
#: strokes 2.1 to 7.5 times, a wave 1.6 times) and none > 0.1 % farther, for 48.5 s instead
#: of 39.2 s; above 300 arcs its O(N^3) iterations took 0.3 to 71 s (2 of 19 > 1 % closer).
POLISH_MAX_N = 300
#: Random admissible starts (rest bounds only, N <= :data:`RANDOM_STARTS_MAX_N`): this many
#: rest-curvature vectors drawn in the box (:func:`random_rest_curvatures`), each settled
#: from the clipped sketch and from its own rest shape; up to :data:`RANDOM_POLISHES`
#: distinct verified ones are polished (step 6), best first. Inverse elastica problems have
#: many stable optima and the NLPs and projected Newton all start near the sketch's closed
#: form; a start in another basin finds those they cannot reach, and which start's polish
#: lands closest is not told by the starts' own ranking (0153, N = 35: the fourth of eight
#: polishes 4.4 times closer than the best three). On the battery (2026-12-21, where the fast
#: path did not answer, N <= 100 against N <= 30 with three polished): 26 of 260 answers
#: > 0.1 % closer (up to 1.60 times), 1 farther (1.07 times), medians unchanged, the sum of
#: times at N <= 100 339 -> 507 s; also on the fast path (``random_starts=8``): 48 closer,
#: the median at N <= 100 10 times higher (docs/statics.md, "Random starts").
RANDOM_STARTS = 8
RANDOM_STARTS_MAX_N = 100
RANDOM_POLISHES = 2 * RANDOM_STARTS
#: Random starts after the fast path's answer, and where the NLPs ran above
#: :data:`RANDOM_STARTS_MAX_N` arcs (up to :data:`POLISH_MAX_N`). On the battery (2026-12-25,
#: against none there): two after the fast path, 16 answers > 1 % closer (0001 3.8 times),
#: none farther, the sum of times +1 %, the medians up to 100 arcs 1.5 times; four, 9 more
#: at 2.5 times; two at 101 to 300 arcs, 13 more (0369 3.0 times), +30 % time there.
FAST_RANDOM_STARTS = 2
HIGH_RANDOM_STARTS = 2
#: The draws are the same in every call (no state across calls): a fixed seed.
RANDOM_SEED = 20101215
#: Largest N of step 8, the NLP's polish (:func:`_nlp_polish`). On the battery (2026-12-21)
#: it moved 43 answers up to N = 500 > 0.1 % closer to the sketch and none farther at no
#: visible cost; above, on the 19 problems of 501 to 2000 arcs, 5 > 0.1 % closer (2 > 1 %:
#: 1.03 and 1.07 times) for 25 % more time, their median 2.96 -> 6.67 s.
NLP_POLISH_MAX_N = 500
#: Step 8 starts from the best NLP answer instead of a better-scoring non-NLP best when the
#: NLP's score is at most this many times the best's (:func:`_nlp_polish_start`). On the
#: battery (2026-12-21) 15 answers > 0.1 % closer (up to 1.19 times), none farther.
NLP_POLISH_START_RATIO = 1.25


def _run_nlp(problem, flags, start, collector, source, method=Method.NLP_ANGLES.value,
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


def solve_bounded(problem, start, tic):
    """The best verified stable equilibrium of a bounded problem (given EI, ``auto``).

    Parameters
    ----------
    problem : InverseProblem
    start : dict
        ``angles`` (clipped sketch), ``rest_curvatures`` (clipped closed form), ``EI``.
    tic : float
        ``time.perf_counter()`` at the entry point.

    Returns
    -------
    (Candidate, list of Candidate, dict)
        The answer, the distinct verified alternatives (best first, the answer
        included), and the strategy's statistics.

    Raises
    ------
    InfeasibleError
        No candidate meets the curvature bounds (they may admit no equilibrium).
    SolverError
        No candidate could be verified (rest bounds only: forward statics failed
        on the baseline too).
    """
    col = Collector(problem)
    q, EI = problem.q, problem.material.EI
    lengths = problem.spline.lengths
    log = []
    # 1. the baseline: the clipped closed form, settled from the sketch and from its
    #    own rest shape (the latter reaches soft rods whose rest turning is huge; with rest
    #    bounds only it is settled only for soft rods or when the projected candidate from
    #    the former is not the answer: on the battery the answer was then the same on all
    #    150 problems where it was, the soft ones aside)
    kc, sketch_angles = start["rest_curvatures"], start["angles"]
    rest_angles = node_angles(lengths, kc, problem.spline.theta0)

    def add_baseline(source, angles):
        return col.settle_and_add(source, angles, kc)

    base = add_baseline("baseline", start["angles"])
    projectable = not problem.curvature_bounded and problem.n <= PROJECTED_MAX_N
    # with curvature bounds the baseline from the rest shape was never the answer on the
    # battery (91 problems): it is settled only when the first NLP's answer is not the best
    defer_rest = problem.curvature_bounded and base is not None
    if not projectable and not defer_rest:
        add_baseline("baseline from rest", rest_angles)
    if problem.curvature_bounded:
        # shapes inside the curvature bounds with their own closed-form k0: the clipped
        # sketch, and the rod turning down as fast as the bounds allow (hanging rods
        # are stable at any EI); rest curvatures off their bounds are clipped and settled
        origin = problem.spline.origin
        for source, angles in (("clipped sketch", start["angles"]), ("hanging", _hanging(problem))):
            shape = ArcSpline.from_angles(lengths, angles, origin)
            k0 = equilibrium_rest_curvatures(shape, EI, q)
            if violation(k0, *problem.rest) > 0:
                col.settle_and_add(source, angles, k0)
            else:
                col.add(source, angles, k0)
    # 2. projected Newton on k0 along stable equilibria (rest bounds only), from the best
    #    baseline: every iterate an admissible stable equilibrium. Converged (a KKT point
    #    of the box problem, inside the stability limit) and verified, it is the answer
    #    (the fast path); else the NLPs follow (stopped at the stability limit, it is
    #    one of the starts of the stability-constrained NLP)
    limit = None          # projected Newton's last iterate at the stability limit
    if projectable:
        seed = col.best()
        status, cand = _projected(problem, col, seed, log, polish=True)
        runs = [(seed, status, cand)]
        soft = EI < SOFT_STIFFNESS * q * problem.spline.length ** 3
        if soft or not (status == "converged" and cand.verified):
            # not the answer, or a soft rod: the baseline from the rest shape too, and
            # projected Newton again from it when it is the better start
            other = add_baseline("baseline from rest", rest_angles)
            if (other is not None and other.verified
                    and (seed is None or other.score < seed.score)):
                again = _projected(problem, col, other, log, polish=True)
                if again[1] is not None:       # (else the first run's status stands)
                    status, cand = again
                    runs.append((other, status, cand))
        # (a run that converged on the stability limit, its cut active, is no fast path:
        # from there the NLPs found closer answers on the battery)
        done = [(s, c) for s, st, c in runs if st == "converged" and c.verified
                and not c.stats.get("limit_multiplier")]
        if done:
            polished = None      # the statistics of a later polish that is the answer
            if any(c is not col.best() or s.score < c.stats.get("first_stage_score", c.score)
                   for s, c in done):
                # a baseline is closer than the optimum at w_t (the angle term pulled it
                # away) or than its polish: polish the closest candidate too
                polished = _polish(problem, col, log, {}, skip_polished=False) or None
            # (fewer random starts than where the NLPs ran: the fast path's answer is a
            # converged local optimum, and most of them are the best found anyway)
            polished = _random_starts(problem, col, log, kc, sketch_angles,
                                      fast=True) or polished
            # (the statistics of the run that produced the answer; none for a baseline)
            best = col.best()
            stats = (polished if polished is not None else
                     dict(best.stats) if best.source in ("projected", "polished") else {})
            return _answer(problem, col, log, stats, tic)
        if (cand is not None and cand.verified
                and (status == "stability limit" or cand.stats.get("limit_multiplier"))):
            limit = cand
    # 3. the NLP from the baseline settled from the sketch (nearest the sketch: the start
    #    that needs the fewest iterations), else from the best candidate so far
    enforce = problem.stability == "enforce"
    flags = Flags(stability=enforce, curvature_bounds=problem.curvature_bounded)
    # (settled from the sketch even when it misses the margin: the NLP is there to meet it)
    first = next((c for c in col.items if c.source == "baseline"), col.best())
    if first is not None:
        start = dict(start, angles=first.angles, rest_curvatures=first.rest_curvatures)
    # (also when projected Newton stopped at the stability limit: from the baseline the NLP
    # found a closer answer than nlp-stable from that limit on 9 of the battery's 23
    # problems where another formulation beat auto; nlp-stable from the limit then runs
    # too: it was the closer one on 9 others)
    cand, nlp_stats, why = _run_nlp(problem, flags, start, col, "nlp")
    log.append(f"nlp: {'verified' if cand is not None and cand.verified else why}")
    curved = not problem.curvature_bounded and problem.n <= CURVATURE_START_MAX_N
    if curved:
        # (most of these stopped on the stability limit, whose optima are many:
        # nlp-curvature from the same start takes another path, in curvature coordinates,
        # and often ends in another one)
        other, _, why_c = _run_nlp(problem, flags, start, col, "nlp-curvature",
                                   method=Method.NLP_CURVATURE.value)
        log.append("nlp-curvature: "
                   f"{'verified' if other is not None and other.verified else why_c}")
    # 4. a second NLP, stability constrained, from the best verified candidate, when no
    #    solver gave a verified answer better than the candidates it started among; from
    #    projected Newton's stop at the stability limit, when there was one
    best = col.best()
    solved = best is not None and "nlp" in best.source
    if defer_rest and not solved:
        add_baseline("baseline from rest", rest_angles)
        best = col.best()
        solved = best is not None and "nlp" in best.source
    if problem.stability != "any" and (not solved or limit is not None):
        seed = best if not solved and best is not None else limit if solved else first
        s_start = dict(start) if seed is None else {
            "angles": seed.angles, "rest_curvatures": seed.rest_curvatures, "EI": EI}
        # (its node-angle term from the seed's turns: a seed that winds otherwise than the
        # sketch, often a soft rod settled from its coiled rest shape, kept IPOPT unwinding
        # it for its 500 iterations; the first NLPs keep the term's pull across whole turns,
        # which found closer answers as often as not: objective.unwound)
        cand2, stats2, why2 = _run_nlp(problem, Flags(stability=True,
                                                      curvature_bounds=problem.curvature_bounded),
                                       s_start, col, "nlp-stable", unwind=True)
        log.append(f"nlp-stable: {'verified' if cand2 is not None and cand2.verified else why2}")
        if cand2 is not None and cand2.verified:
            nlp_stats = stats2
    if projectable:
        # (from the four best: the closest candidate is not always the one whose polish is)
        # (one more with nlp-curvature's candidate: it took the place of a start whose
        # polish was the answer without it)
        nlp_stats = _polish(problem, col, log, nlp_stats, count=4 + int(curved))
        # (after those polishes: a polished random start ranked best would have skipped them)
        nlp_stats = _random_starts(problem, col, log, kc, sketch_angles) or nlp_stats
    else:
        if _polishable(problem):
            # (above projected Newton's own range, the best candidate alone: O(N^3) iterations)
            nlp_stats = _polish(problem, col, log, nlp_stats, count=1 + int(curved))
        nlp_stats = _random_starts(problem, col, log, kc, sketch_angles) or nlp_stats
    # 8. the NLP's polish of an NLP's answer (on the stability limit, or beyond projected
    #    Newton's reach), or of a polish that stopped on the limit
    nlp_stats = _nlp_polish(problem, col, log, nlp_stats)
    return _answer(problem, col, log, nlp_stats, tic)


def _polish(problem, col, log, stats, count=1, skip_polished=True):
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
    return _polish_each(problem, col, log, starts, stats)


def _nlp_polish(problem, col, log, stats):
    """Step 8: when the best candidate (or :func:`_nlp_polish_start`'s) is an NLP's
    answer, or a polish that stopped short of converging (on the stability limit, or at
    its iteration limit: :func:`_stopped_polish`), ``nlp-angles`` from it at the polish's
    node-angle weight
    (:func:`_polish_weight`; its term from the answer's turns), stability constrained
    with ``stability="enforce"``, at most half of
    :func:`auto_max_iter` iterations: the NLP's own polish, which moves along the stability
    limit where projected Newton's trials leave the stable branch, and polishes where
    projected Newton does not run (curvature bounds, :data:`POLISH_MAX_N` < N <=
    :data:`NLP_POLISH_MAX_N`). ``stats`` of the solve that produced the answer."""
    best = _nlp_polish_start(col)
    weight = _polish_weight(problem)
    if (best is None or not ("nlp" in best.source or _stopped_polish(best))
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
    cand, st, why = _run_nlp(light, flags, s_start, col, "nlp-polish", unwind=True,
                             max_iter=auto_max_iter(problem.n) // 2)
    log.append(f"nlp-polish: {'verified' if cand is not None and cand.verified else why}")
    if cand is not None and col.best() is cand:
        stats = dict(st, polished_from=best.source)
    return stats


def _stopped_polish(cand):
    """Whether ``cand`` is a polish (step 6 or 7) that did not converge: stopped on the
    stability limit, where projected Newton's trials leave the stable branch and the NLP
    moves along it, or at its iteration limit. (``0411``, a rising rod, N = 141, margin
    enforced: a random start's polish stopped so ranks first, 1.24 times farther from the
    sketch than the NLP's polish of it.)"""
    return cand.source == "polished" and cand.stats.get("status") != "converged"


def _nlp_polish_start(col):
    """Step 8's start: the best candidate, or the best verified NLP answer when the best
    is not an NLP's and that answer scores within :data:`NLP_POLISH_START_RATIO` of it (a
    projected-Newton polish can rank first while the NLP's polish lands closer still)."""
    best = col.best()
    if best is None or "nlp" in best.source:
        return best
    nlps = [c for c in col.items if c.verified and "nlp" in c.source]
    if not nlps:
        return best
    close = min(nlps, key=lambda c: c.score)
    return close if close.score <= NLP_POLISH_START_RATIO * best.score else best


def _polish_each(problem, col, log, starts, stats):
    """Polish each candidate of ``starts`` (projected Newton at :func:`_polish_weight`);
    ``stats`` of the polish that became the best candidate, with ``polished_from`` (else
    ``stats`` as given)."""
    weight = _polish_weight(problem)
    for start in starts:
        _, cand = _projected(problem, col, start, log, source="polished", weight=weight)
        if cand is not None and col.best() is cand:
            stats = dict(cand.stats, polished_from=start.source)
    return stats


def random_start_count(problem, fast=False):
    """How many random starts step 7 draws: the caller's ``SolverOptions.random_starts``
    (on any bounded problem); by default, where projected Newton polishes them (rest bounds
    only, N <= :data:`POLISH_MAX_N`; else none), :data:`FAST_RANDOM_STARTS` after the fast
    path's answer (``fast``), :data:`RANDOM_STARTS` where the NLPs ran up to
    :data:`RANDOM_STARTS_MAX_N` arcs, :data:`HIGH_RANDOM_STARTS` above."""
    if problem.options.random_starts is not None:
        return problem.options.random_starts
    if not _polishable(problem):
        return 0
    if fast:
        return FAST_RANDOM_STARTS
    return RANDOM_STARTS if problem.n <= RANDOM_STARTS_MAX_N else HIGH_RANDOM_STARTS


def _random_starts(problem, col, log, kc, sketch_angles, fast=False):
    """Step 7's random starts (:func:`random_start_count` of them; ``fast``: after the fast
    path's answer): settled, verified, up to :data:`RANDOM_POLISHES` distinct ones polished
    (best first) where projected Newton polishes (rest bounds only, N <=
    :data:`POLISH_MAX_N`); the statistics of a polish that became the best candidate (else
    None)."""
    count = random_start_count(problem, fast)
    if count <= 0:
        return None
    first = len(col.items)
    for k0 in random_rest_curvatures(problem, kc, count, RANDOM_SEED):
        for angles in (sketch_angles, node_angles(problem.spline.lengths, k0,
                                                  problem.spline.theta0)):
            col.settle_and_add("random start", angles, k0)
    drawn = [c for c in col.items[first:] if c.verified]
    log.append(f"random starts: {len(drawn)} of {2 * count} settled and verified")
    if not _polishable(problem):
        return None
    return _polish_each(problem, col, log, distinct(drawn)[:RANDOM_POLISHES], None)


def _polishable(problem):
    """Whether projected Newton polishes candidates: rest bounds only, N <= :data:`POLISH_MAX_N`."""
    return not problem.curvature_bounded and problem.n <= POLISH_MAX_N


def _polish_weight(problem):
    """The polish's node-angle weight: :data:`PROJECTED_TANGENT_WEIGHT`, at most the caller's."""
    return min(problem.tangent_weight, PROJECTED_TANGENT_WEIGHT)


def _projected(problem, col, seed, log, source="projected", weight=None, polish=False):
    """Projected Newton from the candidate ``seed`` (node-angle weight ``weight``, default
    the problem's; with ``polish``, continued by the polish once converged: the candidate
    is then ``"polished"``), its answer added to ``col``: ``(status, candidate)``,
    ``(None, None)`` without a seed or a stable start."""
    if seed is None:
        return None, None
    if weight is not None:
        problem = dataclasses.replace(problem, tangent_weight=weight)
    res = solve_projected(problem, seed.rest_curvatures, seed.angles,
                          max_iter=projected_max_iter(problem.n),
                          polish_weight=_polish_weight(problem) if polish else None,
                          rtol=POLISH_RTOL if weight is not None else DECREASE_RTOL,
                          unwind=weight is not None)
    if res is None:
        return None, None
    if res.stats["polished"]:
        source = "polished"
    cand = col.add(source, res.angles, res.rest_curvatures,
                   dict(res.stats, solver="projected-newton", build_time=0.0))
    ratio = res.stats["limit_ratio"]      # (least pencil eigenvalue / least margin)
    where = "" if ratio is None else f" (stability cut, nu = {ratio:.3g} nu_f)"
    log.append(f"{source}: {res.stats['status']}{where}, "
               f"{'verified' if cand.verified else cand.reason}")
    return res.stats["status"], cand


def _answer(problem, col, log, solver_stats, tic):
    """The best verified candidate, the distinct alternatives and the statistics;
    InfeasibleError / SolverError when none verified."""
    best = col.best()
    if best is None:
        reasons = "; ".join(f"{c.source}: {c.reason}" for c in col.items) or "; ".join(log)
        if problem.curvature_bounded:
            raise InfeasibleError(_conflict(problem, col.items, reasons))
        raise SolverError(f"inverse_statics: no verified stable equilibrium within the bounds "
                          f"({reasons})", solver_stats)
    alternatives = distinct([c for c in col.items if c.verified])
    stats = dict(solver_stats)
    stats.update(best.stats)      # the statistics of the solve that produced the answer
    method = ("projected" if best.source in ("projected", "polished") else
              Method.NLP_CURVATURE.value if "nlp-curvature" in best.source else
              Method.NLP_ANGLES.value if "nlp" in best.source else "baseline")
    stats.update(method=method, answer_source=best.source, candidates=len(col.items),
                 verified_candidates=sum(c.verified for c in col.items),
                 strategy="; ".join(log), objective=best.objective,
                 bound_violation=max(violation(best.rest_curvatures, *problem.rest),
                                     violation(best.equilibrium.curvatures, *problem.curvature)),
                 strategy_time=time.perf_counter() - tic)
    # (a baseline answered without any solve when the statistics of none are given)
    stats.setdefault("solver", "ipopt" if "nlp" in best.source or solver_stats else
                     "newton-tridiagonal")
    stats.setdefault("status", "verified")
    stats["success"] = True
    return best, alternatives, stats


def _hanging(problem):
    """Node angles turning from the clamp towards straight down as fast as the
    curvature bounds allow, then following it (each arc's curvature clipped)."""
    spline, (lo, hi) = problem.spline, problem.curvature
    theta = [spline.theta0]
    for l, a, b in zip(spline.lengths, lo, hi):
        down = -0.5 * np.pi + 2.0 * np.pi * np.round((theta[-1] + 0.5 * np.pi) / (2.0 * np.pi))
        theta.append(theta[-1] + l * float(np.clip((down - theta[-1]) / l, a, b)))
    return np.array(theta)


def _conflict(problem, candidates, reasons):
    """Which arcs and bounds conflict, from the candidates' curvature violations."""
    lo, hi = problem.curvature
    arcs = set()
    for c in candidates:
        arcs.update(np.flatnonzero(excess_by_entry(c.equilibrium.curvatures, problem.curvature,
                                                    CURVATURE_RTOL, c.equilibrium.length) > 0)
                    .tolist())
    shown = sorted(arcs)[:8]
    detail = ", ".join(f"arc {j} needs k in [{lo[j]:.6g}, {hi[j]:.6g}]" for j in shown)
    more = f" and {len(arcs) - len(shown)} more" if len(arcs) > len(shown) else ""
    return ("curvature_bounds: no stable equilibrium with rest curvatures in "
            f"rest_curvature_bounds was found inside them ({detail}{more}); the candidates: "
            f"{reasons}")
