"""Timing helper shared by the benchmark scripts in this folder."""

import time


def best(fn, repeat):
    """Best wall time of ``repeat`` calls of ``fn`` after one warm-up call.

    Returns
    -------
    (float, object)
        Seconds, and the last call's return value.
    """
    out = fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out
