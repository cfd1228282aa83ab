"""Benchmark: the robustness atlas (owpp_model.atlas, owpp_model.study).

1. The small-signal map of 1,600 cells (40 x 40, Pw x P over the feasible range at the light
   point) x the five small-signal controllers (none, PSS, fixed lead-lag, lead-lag
   re-designed at every cell, and the optional neural_frozen: the pre-trained neural
   controller frozen and closed with the sampled plant): the operating points, the batched
   plant matrices, the re-design, one ZOH expm and one eigen call per controller. Budget:
   <= 1 s median (the issue's "1,600 cells x 5 controllers"). The design (shipped weights,
   linearised once) is not timed: it is made once per design point.
2. The Dask path's overhead over the local one on the same small transient study
   (8 x 6 cells, 8 chunks, two processes each way): ``run_study(workers=2)`` against
   ``run_study(scheduler=...)`` on a running two-worker ``LocalCluster`` (its start is not
   timed: a cluster is started once and used for many studies), the runs interleaved so that
   both see the same load. Budget: <= 20 %.

Medians of 3 runs. Run from the repo root: ``python benchmarks/bench_atlas.py``.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from timing import times_s

import owpp_model as om
from owpp_model import atlas
from owpp_model.atlas import FaultSpec
from owpp_model.study import StudySpec, run_study

MAP_BUDGET_S = 1.0
DASK_OVERHEAD_BUDGET = 0.20
RUNS = 3


def median_s(fn: Callable[[], object], runs: int = RUNS) -> tuple[float, list[float]]:
    """Median wall time (s) of ``fn()`` over ``runs`` runs after one warm-up, and all of them."""
    ts = times_s(fn, runs)
    return statistics.median(ts), ts


def bench_map() -> None:
    p, o = om.SystemParams(), om.ModelOptions()
    grid = atlas.atlas_grid(p, om.LIGHT, o)
    design = atlas.design_controllers(p, om.LIGHT, o, neural=True)
    conds = grid.conditions()
    five = (*atlas.SMALL_SIGNAL_CONTROLLERS, "neural_frozen")       # "neural" learns: no eigenvalues

    def whole():
        return atlas.small_signal_map(p, o, atlas.solve_cells(p, o, conds), design, five)

    states = atlas.solve_cells(p, o, conds)
    m = whole()
    t_all, ts = median_s(whole, 5)
    t_solve, _ = median_s(lambda: atlas.solve_cells(p, o, conds))
    t_map, _ = median_s(lambda: atlas.small_signal_map(p, o, states, design, five))
    t_four, _ = median_s(lambda: atlas.small_signal_map(p, o, states, design))
    t_neural, _ = median_s(lambda: atlas.small_signal_map(p, o, states, design, ("neural_frozen",)))
    t_fixed, _ = median_s(lambda: atlas.small_signal_map(p, o, states, design,
                                                         ("none", "pss", "lead_lag_fixed")))
    n_ok = int(states.ok.sum())
    print(f"small-signal map, {grid.size} cells ({n_ok} feasible) x {len(m.controllers)} controllers:")
    print(f"  whole (operating points + map)   {t_all * 1e3:7.0f} ms median  (runs "
          f"{', '.join(f'{t * 1e3:.0f}' for t in ts)} ms)  budget {MAP_BUDGET_S * 1e3:.0f} ms "
          f"{'OK' if t_all <= MAP_BUDGET_S else 'OVER'}")
    print(f"  operating points alone           {t_solve * 1e3:7.0f} ms")
    print(f"  map alone, 5 controllers         {t_map * 1e3:7.0f} ms  "
          f"(re-design reached its target at {int(m.redesign.reached.sum())} cells)")
    print(f"  map alone, the 4 default ones    {t_four * 1e3:7.0f} ms")
    print(f"  map alone, neural_frozen only    {t_neural * 1e3:7.0f} ms  (plant matrices + ZOH + eig)")
    print(f"  map alone, the 3 fixed ones      {t_fixed * 1e3:7.0f} ms")


def bench_dask() -> None:
    from distributed import LocalCluster

    spec = StudySpec(n_x=8, n_y=6, x_range=(0.4, 1.0), y_range=(0.1, 0.45),
                     controllers=("none", "lead_lag_fixed"), transient=True,
                     fault=FaultSpec(t=0.2, t_end=3.0), cct_tol=0.02, cct_upper=0.4, chunk_cells=6)
    with tempfile.TemporaryDirectory() as tmp, \
            LocalCluster(n_workers=2, processes=True, threads_per_worker=1, host="127.0.0.1",
                         dashboard_address=None) as cluster:
        out = Path(tmp) / "atlas.nc"
        runs = {"local": lambda: run_study(spec, out, workers=2, fresh=True),
                "dask": lambda: run_study(spec, out, scheduler=cluster.scheduler_address, fresh=True)}
        times: dict[str, list[float]] = {"local": [], "dask": []}
        for fn in runs.values():            # warm-up: worker start, imports
            fn()
        for _ in range(RUNS):               # interleaved, so both see the same load of the machine
            for name, fn in runs.items():
                t0 = time.perf_counter()
                fn()
                times[name].append(time.perf_counter() - t0)
        tl, td = times["local"], times["dask"]
        t_local, t_dask = statistics.median(tl), statistics.median(td)
    over = t_dask / t_local - 1
    print(f"study {spec.n_x} x {spec.n_y} cells, {len(spec.controllers)} controllers, transient "
          f"(fault + CCT), {-(-spec.n_x * spec.n_y // spec.chunk_cells)} chunks:")
    print(f"  local, 2 processes               {t_local:7.2f} s median  (runs "
          f"{', '.join(f'{t:.2f}' for t in tl)} s)")
    print(f"  Dask LocalCluster, 2 workers     {t_dask:7.2f} s median  (runs "
          f"{', '.join(f'{t:.2f}' for t in td)} s)")
    print(f"  Dask overhead                    {100 * over:+7.1f} %  budget "
          f"+{100 * DASK_OVERHEAD_BUDGET:.0f} % {'OK' if over <= DASK_OVERHEAD_BUDGET else 'OVER'}")


def main() -> None:
    bench_map()
    bench_dask()


if __name__ == "__main__":
    main()
