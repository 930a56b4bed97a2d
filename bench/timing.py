"""Timing shared by the benchmarks (each is run as a script, so this folder is on sys.path)."""

from __future__ import annotations

import time


def best_of(fn, repeat: int):
    """(shortest wall time of ``repeat`` calls of ``fn`` [s], the last call's result): the
    minimum is the figure least disturbed by other work on the machine."""
    times = []
    out = None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), out
