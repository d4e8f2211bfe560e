"""Timing helper shared by the benchmark scripts."""

import time


def best_of(fn, repeats):
    """The shortest of ``repeats`` runs of ``fn()``, in seconds (the least disturbed by a shared machine)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)
