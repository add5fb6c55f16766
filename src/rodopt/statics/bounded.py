r"""Bounded inverse statics that always answers: candidates, verification, choice.

With rest-curvature bounds only, a stable equilibrium inside the bounds always
exists: the *baseline*, the rod with the closed-form rest curvatures clipped to
the bounds, settled by forward statics. So ``method="auto"`` never stops at a
solver's failure; it collects candidate answers and returns the best one that
passes the project's own verification (the steps' code, constants and helpers named
below are those of :mod:`rodopt.statics.refine`, unless defined here):

1. **baseline**: clipped closed form, settled from the (clipped) sketch, from its
   own rest shape (with rest bounds only and N <= ``PROJECTED_MAX_N`` after step 2's
   first run) and, where the sketch misses the curvature bounds, from the sketch
   itself (after step 8: it changes no step's start): all candidates on every path, so the answer ranks no lower than any (by
   the ranking score below; with the default ``smoothness=0``, by node distances to
   the sketch); with curvature bounds also the clipped sketch
   and the rod turning down as fast as the bounds allow, each with its closed-form
   ``k0``;
2. **projected** (rest bounds only, N <= :data:`rodopt.statics.projected.MAX_N`):
   projected Newton on ``k0`` along stable equilibria from the baseline settled
   from the sketch (:mod:`rodopt.statics.projected`), every iterate an admissible
   stable equilibrium, continued by the polish of step 6 once converged. Converged
   and verified, it is the answer and no NLP runs (when another candidate, such as
   the baseline from the rest shape, is closer than the polished answer, or its start
   than the optimum before the polish, the closest unpolished candidate is polished
   too); else (also when the iterates stopped on the stability limit, which is then a
   constraint of their model: :mod:`rodopt.statics.limit`), and for a soft rod,
   ``EI < SOFT_STIFFNESS q L^3``, in any case, projected Newton runs again from the
   baseline from the rest shape when it is the better start;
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
   in either case when ``nlp-curvature`` ran); a polish that reaches where an earlier
   one ended stops there, no new candidate (:data:`rodopt.statics.projected.JOIN_ATOL`);
7. **random starts** (by default rest bounds only, N <= :data:`POLISH_MAX_N`;
   :func:`random_start_count`): :data:`RANDOM_STARTS` admissible rest curvatures drawn in
   the box from a fixed seed where the NLPs ran up to :data:`RANDOM_STARTS_MAX_N` arcs,
   :data:`HIGH_RANDOM_STARTS` above, :data:`FAST_RANDOM_STARTS` after step 2's fast path;
   each settled from the clipped sketch and from its own rest shape (verified once where
   both settle alike), the distinct verified ones polished as in step 6
   (:data:`RANDOM_POLISHES`); where the default drew fewer than :data:`RANDOM_STARTS`
   and their polishes paid (the best score down by more than :data:`PAID_RTOL`), the next
   draws up to :data:`RANDOM_STARTS` too (on the battery, 2026-12-25, against the best answer of
   seven runs: within 1 % on 446 of 450 problems, against 410 with eight where the
   NLPs ran alone, the sum of times +32 %; ``SolverOptions(random_starts=8)`` on every
   bounded problem, the wide search, 444 at +48 %);
8. **nlp-polish**: when the best candidate is still an NLP's answer (projected Newton
   could not move it: it sits on the stability limit, where its trials leave the stable
   branch, or projected Newton does not run: curvature bounds, N > :data:`POLISH_MAX_N`),
   or a polish that stopped on that limit or at its iteration limit,
   ``nlp-angles`` from it at the polish's node-angle weight, stability constrained with
   ``"enforce"``, at most half of :func:`auto_max_iter` iterations, N <=
   :data:`NLP_POLISH_MAX_N` (:func:`nlp_polish`); also from the best NLP answer when
   a better-ranked polish or baseline scores within :data:`NLP_POLISH_START_RATIO` of it
   (:func:`nlp_polish_start`).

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

import time

import numpy as np

from ..energy import equilibrium_rest_curvatures
from ..errors import InfeasibleError, SolverError
from ..geometry import ArcSpline, node_angles
from .acceptance import CURVATURE_RTOL, excess_by_entry
from .candidates import (Candidate, Collector, clipped_angles, distinct, equilibrium_start,
                         polish, random_rest_curvatures, settle)
from .formulations.base import Flags, Method
from .problem import violation
from .projected import MAX_N as PROJECTED_MAX_N
from .refine import (nlp_polish, polish_best, polishable, random_starts, run_nlp,
                     run_projected)

__all__ = ["Candidate", "solve_bounded", "settle", "equilibrium_start", "clipped_angles",
           "polish", "random_rest_curvatures"]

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
    # 1. the baseline: the clipped closed form, settled from the (clipped) sketch and from
    #    its own rest shape (the latter reaches soft rods whose rest turning is huge), and,
    #    with curvature bounds the sketch misses, from the sketch itself (at the end): every
    #    one a candidate on every path, so the answer ranks no lower than any. With rest
    #    bounds only and N <= PROJECTED_MAX_N the rest shape's is settled after projected
    #    Newton's first run (which starts from the best candidate so far)
    kc, sketch_angles = start["rest_curvatures"], start["angles"]
    rest_angles = node_angles(lengths, kc, problem.spline.theta0)

    def add_baseline(source, angles):
        return col.settle_and_add(source, angles, kc)

    add_baseline("baseline", start["angles"])
    projectable = not problem.curvature_bounded and problem.n <= PROJECTED_MAX_N
    if not projectable:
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
        status, cand = run_projected(problem, col, seed, log, polish=True)
        runs = [(seed, status, cand)]
        soft = EI < SOFT_STIFFNESS * q * problem.spline.length ** 3
        if soft or not (status == "converged" and cand.verified):
            # not the answer, or a soft rod: the baseline from the rest shape too, and
            # projected Newton again from it when it is the better start
            other = add_baseline("baseline from rest", rest_angles)
            if (other is not None and other.verified
                    and (seed is None or other.score < seed.score)):
                again = run_projected(problem, col, other, log, polish=True)
                if again[1] is not None:       # (else the first run's status stands)
                    status, cand = again
                    runs.append((other, status, cand))
        else:
            # (after the run, which it does not change: the baseline from the rest shape is
            # a candidate on every path, so that the answer is never worse than either
            # baseline; the polish below starts from it when it is the closest. Seed-3
            # battery, 0162: a wave with per-arc bounds at EI = 0.043 q L^3 settled from
            # its rest shape 6 % closer than the fast path's answer)
            add_baseline("baseline from rest", rest_angles)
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
                polished = polish_best(problem, col, log, {}, skip_polished=False) or None
            # (fewer random starts than where the NLPs ran: the fast path's answer is a
            # converged local optimum, and most of them are the best found anyway)
            polished = random_starts(problem, col, log, kc, sketch_angles,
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
    cand, nlp_stats, why = run_nlp(problem, flags, start, col, "nlp")
    log.append(f"nlp: {'verified' if cand is not None and cand.verified else why}")
    curved = not problem.curvature_bounded and problem.n <= CURVATURE_START_MAX_N
    if curved:
        # (most of these stopped on the stability limit, whose optima are many:
        # nlp-curvature from the same start takes another path, in curvature coordinates,
        # and often ends in another one)
        other, _, why_c = run_nlp(problem, flags, start, col, "nlp-curvature",
                                   method=Method.NLP_CURVATURE.value)
        log.append("nlp-curvature: "
                   f"{'verified' if other is not None and other.verified else why_c}")
    # 4. a second NLP, stability constrained, from the best verified candidate, when no
    #    solver gave a verified answer better than the candidates it started among; from
    #    projected Newton's stop at the stability limit, when there was one
    best = col.best()
    solved = best is not None and best.from_nlp
    if problem.stability != "any" and (not solved or limit is not None):
        seed = best if not solved and best is not None else limit if solved else first
        s_start = dict(start) if seed is None else {
            "angles": seed.angles, "rest_curvatures": seed.rest_curvatures, "EI": EI}
        # (its node-angle term from the seed's turns: a seed that winds otherwise than the
        # sketch, often a soft rod settled from its coiled rest shape, kept IPOPT unwinding
        # it for its 500 iterations; the first NLPs keep the term's pull across whole turns,
        # which found closer answers as often as not: objective.unwound)
        cand2, stats2, why2 = run_nlp(problem, Flags(stability=True,
                                                      curvature_bounds=problem.curvature_bounded),
                                       s_start, col, "nlp-stable", unwind=True)
        log.append(f"nlp-stable: {'verified' if cand2 is not None and cand2.verified else why2}")
        if cand2 is not None and cand2.verified:
            nlp_stats = stats2
    if projectable:
        # (from the four best: the closest candidate is not always the one whose polish is)
        # (one more with nlp-curvature's candidate: it took the place of a start whose
        # polish was the answer without it)
        nlp_stats = polish_best(problem, col, log, nlp_stats, count=4 + int(curved))
        # (after those polishes: a polished random start ranked best would have skipped them)
        nlp_stats = random_starts(problem, col, log, kc, sketch_angles) or nlp_stats
    else:
        if polishable(problem):
            # (above projected Newton's own range, the best candidate alone: O(N^3) iterations)
            nlp_stats = polish_best(problem, col, log, nlp_stats, count=1 + int(curved))
        nlp_stats = random_starts(problem, col, log, kc, sketch_angles) or nlp_stats
    # 8. the NLP's polish of an NLP's answer (on the stability limit, or beyond projected
    #    Newton's reach), or of a polish that stopped on the limit
    nlp_stats = nlp_polish(problem, col, log, nlp_stats)
    if problem.curvature_bounded and not np.array_equal(sketch_angles, problem.spline.angles()):
        # the clipped closed form released from the sketch itself, where the sketch misses
        # the curvature bounds (the NLPs start from the clipped sketch): last, a candidate
        # that changes no step's start (seed-3 battery, 0038: settled from the unclipped
        # sketch it outranked the first NLP's settled answer, and the stability-constrained
        # NLP then started from it answered 6 % farther than the polish of that answer)
        add_baseline("baseline from sketch", problem.spline.angles())
    return _answer(problem, col, log, nlp_stats, tic)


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
              Method.NLP_ANGLES.value if best.from_nlp else "baseline")
    stats.update(method=method, answer_source=best.source, candidates=len(col.items),
                 verified_candidates=sum(c.verified for c in col.items),
                 strategy="; ".join(log), objective=best.objective,
                 bound_violation=max(violation(best.rest_curvatures, *problem.rest),
                                     violation(best.equilibrium.curvatures, *problem.curvature)),
                 strategy_time=time.perf_counter() - tic)
    # (a baseline answered without any solve when the statistics of none are given)
    stats.setdefault("solver", "ipopt" if best.from_nlp or solver_stats else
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
