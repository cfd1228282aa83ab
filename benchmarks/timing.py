"""Shared timing helper of the benchmark scripts (run them from the repo root)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_ms(fn: Callable[[], object], runs: int = 15) -> float:
    """Median wall time of ``fn()`` in ms over ``runs`` runs (after one warm-up)."""
    fn()
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts) * 1e3
