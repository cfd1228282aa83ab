"""Benchmark: 100 batched 20 s fault runs with the online neural controller against the loop.

The runs are those of ``bench_batched.py`` (the paper's heavy disturbance with a
random fault duration and a small random change of the operating point), each
with the heavy point's pre-trained δ→M2 neural controller (shipped weights,
learning on, SGD). Timed with :func:`benchmarks.timing.times_s` (medians of
``--repeats`` calls after a warm-up): one ``simulate_batch`` call over all runs
(``metrics=False``; the neural loop has no eigenvalue metrics to add), the same
batch without a controller (the plant's share), and ``simulate`` in a loop
over the first ``--loop`` runs (default 10), scaled to the whole set. The
loop's runs are checked against the batch (max abs difference over every trace
and every learning trace).

    python benchmarks/bench_batched_neural.py [--runs 100] [--loop 10] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))

from bench_batched import problem  # noqa: E402
from timing import times_s  # noqa: E402

import owpp_model as om  # noqa: E402


def _diff(a: om.SimResult, b: om.SimResult) -> tuple[float, float]:
    """(max |a - b| over every trace, over every learning trace); NaN where both are NaN."""
    def d(x: np.ndarray, y: np.ndarray) -> float:
        m = ~(np.isnan(x) & np.isnan(y))
        return float(np.max(np.abs(x[m] - y[m]), initial=0.0))
    traces = max(d(a.y[n], b.y[n]) for n in a.y)
    learn = max(d(a.learning.history[n], b.learning.history[n]) for n in a.learning.history)
    return traces, learn


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--loop", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    ops, scs, _ = problem(a.runs)
    os.environ.setdefault("OWPP_CACHE_DIR", tempfile.mkdtemp(prefix="owpp_bench_"))
    heavy = om.solve_operating_point(om.SystemParams(), om.HEAVY)
    nn = om.pretrained_controller(om.SystemParams(), heavy, save=False)
    print(f"weights: {nn.pretrain_info['source']}; {a.runs} runs x 20 s, dt = 10 ms, Ts = {nn.Ts} s")
    out: dict[str, object] = {}

    def batch() -> None:
        out["batch"] = om.simulate_batch(ops, scs, nn, metrics=False)

    def loop() -> None:
        out["loop"] = [om.simulate(ops[k], scs[k], nn) for k in range(a.loop)]

    t_batch = times_s(batch, a.repeats)
    t_plant = times_s(lambda: om.simulate_batch(ops, scs, None, metrics=False), a.repeats)
    t_loop = times_s(loop, a.repeats)
    res = out["batch"]
    diffs = [_diff(one, res.run(k)) for k, one in enumerate(out["loop"])]
    status = {s: res.status.count(s) for s in sorted(set(res.status))}
    mb, mp, ml = (statistics.median(t) for t in (t_batch, t_plant, t_loop))
    ml_all = ml * a.runs / a.loop
    print(f"batch (neural) {[round(t, 2) for t in t_batch]} s, median {mb:.2f} s; "
          f"the same batch without a controller median {mp:.2f} s")
    print(f"loop of simulate: {[round(t, 2) for t in t_loop]} s for {a.loop} runs, median {ml:.2f} s "
          f"-> {ml_all:.1f} s for {a.runs} (scaled)")
    print(f"speed-up {ml_all / mb:.1f}x; statuses {status}; max |batch - single| over {a.loop} runs: "
          f"traces {max(d[0] for d in diffs):.1e}, learning traces {max(d[1] for d in diffs):.1e}")


if __name__ == "__main__":
    main()
