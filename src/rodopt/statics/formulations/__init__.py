"""Transcriptions of constrained inverse statics, one module each, one interface.

* :mod:`.base`: the problem data, the solution type and :class:`Formulation`;
* :mod:`.angles` (``nlp-angles``), :mod:`.curvature` (``nlp-curvature``),
  :mod:`.reduced` (``nlp-reduced``): CasADi NLPs;
* :mod:`.scipy` (``scipy``): the same problem for scipy.optimize.

:func:`get_formulation` builds each solver once per problem shape and options.
"""

import dataclasses
from functools import lru_cache

from ...errors import InputError
from ...options import DEFAULT as DEFAULT_OPTIONS
from .angles import AngleNLP
from .base import (IPOPT_DEFAULTS, SQP_DEFAULTS, Flags, Formulation, Method, NLPSolution,
                   ProblemData)
from .curvature import CurvatureNLP
from .reduced import ReducedNLP
from .scipy import ScipyCurvatureNLP

__all__ = [
    "Method", "Flags", "ProblemData", "NLPSolution", "Formulation", "CurvatureNLP",
    "AngleNLP", "ReducedNLP", "ScipyCurvatureNLP", "get_formulation", "clear_cache", "IPOPT_DEFAULTS", "SQP_DEFAULTS",
]

_CLASSES = {Method.NLP_ANGLES: AngleNLP, Method.NLP_CURVATURE: CurvatureNLP,
            Method.NLP_REDUCED: ReducedNLP, Method.SCIPY: ScipyCurvatureNLP}


@lru_cache(maxsize=32)
def _cached(method, n, flags, options):
    return _CLASSES[method](n, flags, options)


def get_formulation(method, n, flags, options=None):
    """The compiled formulation for ``(method, N, flags, options)``, built on first use.

    ``options`` is a :class:`rodopt.SolverOptions` (default: none overridden);
    it is part of the cache key, so different options get their own solver.

    Returns
    -------
    (Formulation, bool)
        The formulation and whether it was freshly built by this call.
    """
    method = Method(method)
    if method not in _CLASSES:
        raise InputError(f"method: {method.value!r} is not an NLP formulation")
    options = DEFAULT_OPTIONS if options is None else options
    if options.random_starts is not None:
        # (a strategy option of auto, not of the solver: one cache entry)
        options = dataclasses.replace(options, random_starts=None)
    if method in (Method.NLP_CURVATURE, Method.SCIPY) and flags.curvature_bounds:
        # curvatures are variables there: their bounds need no rows (one cache entry)
        flags = Flags(stability=flags.stability, softest=flags.softest,
                      shape_constraint=flags.shape_constraint)
    before = _cached.cache_info().misses
    form = _cached(method, int(n), flags, options)
    return form, _cached.cache_info().misses > before


def clear_cache():
    """Drop every compiled formulation; returns how many were dropped."""
    dropped = _cached.cache_info().currsize
    _cached.cache_clear()
    return dropped
