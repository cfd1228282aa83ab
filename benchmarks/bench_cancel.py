"""Benchmark: how soon a cancelled job stops (docs/architecture.md, "Resource bounds").

* **pre-training**: ``pretrained_controller`` at a point without shipped
  weights, in a process warmed by one small pre-training (torch's one-time
  imports, 1-6 s, cannot be interrupted); its cancel event is set after a
  delay spread over the whole pre-training, and the time from ``set()`` to
  :class:`PretrainCancelled` is taken;
* **Best pair**: ``owpp_model.best_pair(cancel=...)`` at the default point,
  cancelled after a delay spread over the ranking;
* **export**: the largest possible export (every controller kind for
  ``T_END_MAX``, random traces) built by ``owpp_dash.export.bundle.bundle``: its size,
  its build time and how soon it stops once cancelled.

    python benchmarks/bench_cancel.py [--runs 8]

Budget: every cancellation ≤ 0.5 s (issue 13). Exit code 1 if a maximum exceeds it.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

import owpp_model as om  # noqa: E402

BUDGET_S = 0.5


def _latency(start: Callable[[threading.Event], None], delay: float) -> float | None:
    """Seconds from ``cancel.set()`` to ``start`` returning; None if it finished first."""
    stop = threading.Event()
    out: dict[str, float] = {}

    def run() -> None:
        try:
            start(stop)
        except Exception:  # noqa: BLE001 - the cancellation exception, whichever it is
            out["t"] = time.perf_counter()
    th = threading.Thread(target=run)
    th.start()
    time.sleep(delay)
    t0 = time.perf_counter()
    stop.set()
    th.join()
    return out["t"] - t0 if "t" in out else None


def _report(name: str, lat: list[float | None]) -> float:
    got = [x for x in lat if x is not None]
    print(f"{name}: {len(got)} cancelled of {len(lat)}; stop after cancel median "
          f"{1000 * statistics.median(got):.0f} ms, max {1000 * max(got):.0f} ms")
    return max(got)


def pretraining(runs: int) -> float:
    from owpp_model.controllers.pretrain import plant_problem, pretrain, pretrained_controller
    p = om.SystemParams()
    op = om.solve_operating_point(p, om.OperatingConditions(P=0.4, Vt=1.0, Pw=0.77, Qw=0.1))
    t0 = time.perf_counter()
    pretrain(plant_problem(p, op), identifier_epochs=20, n_excite=1, n_cascade=1, n_record=1)
    print(f"warm-up pre-training (torch's one-time imports): {time.perf_counter() - t0:.1f} s")
    t0 = time.perf_counter()
    pretrained_controller(p, op, save=False, shipped=False)
    whole = time.perf_counter() - t0
    print(f"one whole pre-training: {whole:.1f} s")
    return _report("pre-training", [
        _latency(lambda c: pretrained_controller(p, op, save=False, shipped=False, cancel=c),
                 whole * (k + 0.5) / runs) for k in range(runs)])


def best_pair(runs: int) -> float:
    op = om.solve_operating_point(om.SystemParams(), om.LIGHT)
    sc = om.scenarios.paper_nonlinear_heavy()
    t0 = time.perf_counter()
    om.best_pair(op, sc)
    whole = time.perf_counter() - t0
    print(f"one whole ranking: {whole:.2f} s")
    return _report("Best pair", [_latency(lambda c: om.best_pair(op, sc, cancel=c),
                                          whole * (k + 0.5) / runs) for k in range(runs)])


def export(runs: int) -> float:
    from owpp_dash.controls.number_field import T_END_MAX
    from owpp_dash.export import bundle as ex
    from owpp_dash.pipeline import analysis as pa
    from owpp_dash.pipeline import runs as pr
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    spec = pr.ControllerSpec(kind="lead-lag")
    res = pr.run_simulation(a, dataclasses.replace(pr.DisturbanceSpec(), preset="custom",
                                                   t_end=2.0), pr.make_controller(spec, a))
    n = int(round(T_END_MAX / 0.01)) + 1
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, T_END_MAX, n)
    recs: dict[str, Any] = {k: pr.RunRecord(dataclasses.replace(spec, kind=k), t,
                                            {s: rng.standard_normal(n) for s in res.y}, "ok",
                                            "", dict(res.metrics), {}, {})
                            for k in pr.CONTROLLER_KINDS}
    ex.plotly_part()                      # compressed once per process (warm_up)
    times, size = [], 0
    for _ in range(runs):
        t0 = time.perf_counter()
        size = len(ex.bundle(a, None, recs, {}, runs_inputs=a.inputs))
        times.append(time.perf_counter() - t0)
    print(f"largest export: {size / 1e6:.2f} MB (cap {ex.EXPORT_MAX_BYTES / 1e6:.0f} MB), "
          f"built in median {statistics.median(times):.2f} s, max {max(times):.2f} s")
    whole = statistics.median(times)
    return _report("export", [_latency(lambda c: ex.bundle(a, None, recs, {}, cancel=c),
                                       whole * (k + 0.5) / runs) for k in range(runs)])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8)
    args = ap.parse_args()
    worst = max(pretraining(args.runs), best_pair(args.runs), export(args.runs))
    print(f"worst: {1000 * worst:.0f} ms (budget {1000 * BUDGET_S:.0f} ms)")
    return 0 if worst <= BUDGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
