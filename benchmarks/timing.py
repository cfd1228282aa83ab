"""Shared timing helper of the benchmark scripts (run them from the repo root)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def times_s(fn: Callable[[], object], runs: int = 15) -> list[float]:
    """Wall time of each of ``runs`` calls of ``fn()``, s (after one warm-up call)."""
    fn()
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return ts


def median_ms(fn: Callable[[], object], runs: int = 15) -> float:
    """Median wall time of ``fn()`` in ms over ``runs`` runs (after one warm-up)."""
    return statistics.median(times_s(fn, runs)) * 1e3
