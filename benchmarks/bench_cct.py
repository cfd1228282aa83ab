"""Benchmark: the CCT map (the atlas's transient part) through the batched simulator.

A transient study (``StudySpec(transient=True)``, default fault: bolted three-phase at the
infinite bus, t = 1 s, 7 cycles, 10 s run, dt = 10 ms; CCT tolerance 5 ms, upper bound
0.5 s) of three controllers (none, PSS, fixed lead-lag) over the default atlas axes
(Pw x P over the feasible range at the light point), locally on two processes:

1. A small grid (default 10 x 10) both ways, the same chunks (``--small-chunk``, default
   40 cells) on the same two-process pool: ``compute_chunk(task, run_many=run_each)`` (a loop of
   ``simulate``, once: it is slow) against the default ``run_batched`` (median of 3), and
   the results compared bit for bit.
2. ``run_study(spec, workers=2)`` (the product path: chunks, parts, the netCDF file),
   batched, once per grid size (default 20 x 20 and 40 x 40) in chunks of ``--chunk`` cells
   (default 40, the study's default). Budget for 40 x 40: <= 5 min.

Cells, (cell, controller) pairs and simulations (1 metrics run per pair plus the CCT
search's: 1 when the run of the upper bound is transiently stable, else
1 + ceil(log2(upper / tol)) = 8) are counted from the results.

Run from the repo root: ``python benchmarks/bench_cct.py [--small 10] [--sizes 20,40] [--chunk 40]``.
"""

from __future__ import annotations

import argparse
import functools
import math
import statistics
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from owpp_model.atlas import run_batched, run_each
from owpp_model.study import StudySpec, run_study
from owpp_model.study.backends import _context
from owpp_model.study.chunk import ChunkTask, compute_chunk
from owpp_model.study.runner import plan_study

CONTROLLERS = ("none", "pss", "lead_lag_fixed")
BUDGET_S = 300.0
WORKERS = 2


def spec_of(n: int, chunk: int = 40) -> StudySpec:
    """The benchmark's study on an n x n grid in chunks of ``chunk`` cells (the rest default)."""
    return StudySpec(n_x=n, n_y=n, controllers=CONTROLLERS, transient=True, chunk_cells=chunk)


def counts(spec: StudySpec, feasible: np.ndarray, status: np.ndarray, bound: np.ndarray
           ) -> tuple[int, int, int]:
    """(feasible cells, simulated pairs, simulations) of a transient study's results."""
    pairs = (status != "") & (status != "no_design")
    steps = 1 + math.ceil(math.log2(spec.cct_upper / spec.cct_tol))
    cct_runs = np.where(bound == "upper", 1, steps)[pairs]
    return int(feasible.sum()), int(pairs.sum()), int(pairs.sum() + cct_runs.sum())


def chunks_on_pool(spec: StudySpec, run_many) -> tuple[float, dict[int, dict]]:
    """Wall time (s) of every chunk of ``spec`` on a pool of two processes, and the results."""
    grid, design, chunks = plan_study(spec)
    tasks = [ChunkTask(spec, grid, design, i, c) for i, c in enumerate(chunks)]
    with ProcessPoolExecutor(max_workers=WORKERS, mp_context=_context()) as pool:
        list(pool.map(abs, range(WORKERS)))                 # workers started before the clock
        t0 = time.perf_counter()
        out = dict(pool.map(functools.partial(compute_chunk, run_many=run_many), tasks))
        return time.perf_counter() - t0, out


def joined(out: dict[int, dict], key: str) -> np.ndarray:
    """The chunks' arrays of ``key`` side by side, in cell order."""
    return np.concatenate([out[i][key] for i in sorted(out)], axis=-1)


def bench_small(n: int, chunk: int) -> None:
    spec = spec_of(n, chunk)
    t_loop, loop = chunks_on_pool(spec, run_each)
    tb = []
    for _ in range(3):
        t, batched = chunks_on_pool(spec, run_batched)
        tb.append(t)
    t_batch = statistics.median(tb)
    same = all(np.array_equal(joined(loop, k), joined(batched, k),
                              equal_nan=joined(loop, k).dtype.kind == "f")
               for k in loop[0])
    cells, pairs, runs = counts(spec, joined(loop, "feasible"), joined(loop, "status"),
                                joined(loop, "cct_bound"))
    print(f"{n} x {n} CCT map, {len(CONTROLLERS)} controllers, chunks of {spec.chunk_cells} cells on "
          f"{WORKERS} processes: {cells} feasible cells, {pairs} pairs, {runs} simulations")
    print(f"  loop of simulate (run_each), once  {t_loop:8.2f} s  "
          f"({t_loop / runs * 1e3:.2f} ms per simulation)")
    print(f"  simulate_batch (run_batched)       {t_batch:8.2f} s median  "
          f"({t_batch / runs * 1e3:.2f} ms per simulation; runs "
          f"{', '.join(f'{t:.2f}' for t in tb)} s)")
    print(f"  speed-up {t_loop / t_batch:.1f}x; results identical: {same}")


def bench_study(n: int, chunk: int) -> None:
    spec = spec_of(n, chunk)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run = run_study(spec, Path(tmp) / "cct.nc", workers=WORKERS, fresh=True)
        t = time.perf_counter() - t0
        ds = run.dataset
        cells, pairs, runs = counts(spec, ds.feasible.values, ds.status.values, ds.cct_bound.values)
        upper = {c: int((ds.cct_bound.sel(controller=c).values == "upper").sum()) for c in CONTROLLERS}
    verdict = f"  budget {BUDGET_S:.0f} s {'OK' if t <= BUDGET_S else 'OVER'}" if n >= 40 else ""
    print(f"run_study {n} x {n}, batched, {WORKERS} processes, {run.n_chunks} chunks of {chunk} cells: "
          f"{t:7.1f} s"
          f"{verdict}")
    print(f"  {cells} feasible cells, {pairs} pairs, {runs} simulations "
          f"({t / runs * 1e3:.2f} ms each); CCT at the 0.5 s bound: {upper}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--small", type=int, default=10, help="grid of the side-by-side comparison")
    ap.add_argument("--sizes", default="20,40", help="grids of run_study, batched (comma list)")
    ap.add_argument("--chunk", type=int, default=40, help="cells per chunk of run_study (default 40)")
    ap.add_argument("--small-chunk", type=int, default=40, help="cells per chunk of the comparison")
    a = ap.parse_args()
    if a.small:
        bench_small(a.small, a.small_chunk)
    for n in (int(s) for s in a.sizes.split(",") if s):
        bench_study(n, a.chunk)


if __name__ == "__main__":
    main()
