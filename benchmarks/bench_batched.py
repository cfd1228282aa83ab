"""Benchmark: 1,000 batched 20 s fault runs with the lead-lag against the loop of single runs.

The runs: the paper's heavy disturbance (ΔPm = 0.05 pu at 0 s, a three-phase
fault at the infinite bus at 10 s) with a random fault duration (4 to 10
cycles, mostly off the 10 ms step grid) and a small random change of the
operating point (P ± 0.01, Pw ± 0.03, Qw ± 0.03 pu around Table 1's heavy
condition); one δ→M2 lead-lag designed at the heavy point. Timed: one
``simulate_batch`` call over all of them (with the metrics every run gets,
as ``simulate`` computes them; without; and recording only the four traces the
metrics need, ``signals=[]``), and ``simulate`` in a loop over
the first ``--loop`` runs (default 50), scaled to the whole set. The same
seed gives the same runs; the loop's runs are checked against the batch (max
abs difference over every trace). Budget (docs/design): batch ≤ 5 s, ≥ 10×
the loop.

    python benchmarks/bench_batched.py [--runs 1000] [--loop 50] [--repeats 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

import owpp_model as om
from owpp_model.simulation import scenarios as S


def problem(n: int, seed: int = 0) -> tuple[list, list, om.LeadLagController]:
    """(ops, scenarios, lead-lag) of ``n`` heavy fault runs with random durations and points."""
    rng = np.random.default_rng(seed)
    p = om.SystemParams()
    heavy = om.solve_operating_point(p, om.HEAVY)
    ll = om.design_lead_lag(om.linearize(heavy), "M2", "delta")
    ops, scs = [], []
    for k in range(n):
        c = dataclasses.replace(om.HEAVY, P=om.HEAVY.P + rng.uniform(-0.01, 0.01),
                                Pw=om.HEAVY.Pw + rng.uniform(-0.03, 0.03),
                                Qw=om.HEAVY.Qw + rng.uniform(-0.03, 0.03))
        ops.append(om.solve_operating_point(p, c))
        cycles = float(rng.uniform(4.0, 10.0))
        scs.append(S.Scenario((om.Step(0.0, "Pm", 0.05), om.Fault(10.0, "infinite_bus", cycles)),
                              t_end=20.0, name=f"heavy_fault_{k}"))
    return ops, scs, ll


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--loop", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    ops, scs, ll = problem(a.runs)
    om.simulate_batch(ops[:4], scs[:4], ll)            # warm-up (imports, caches)
    rows = []
    for rep in range(a.repeats):
        t_batch, res = timed(lambda: om.simulate_batch(ops, scs, ll))
        t_bare, _ = timed(lambda: om.simulate_batch(ops, scs, ll, metrics=False))
        t_few, _ = timed(lambda: om.simulate_batch(ops, scs, ll, signals=[]))   # what metrics need
        t_loop, singles = timed(lambda: [om.simulate(ops[k], scs[k], ll) for k in range(a.loop)])
        t_loop_all = t_loop * a.runs / a.loop
        diff = max(float(np.max(np.abs(one.y[n] - res.run(k).y[n])))
                   for k, one in enumerate(singles) for n in one.y)
        rows.append((t_batch, t_bare, t_few, t_loop_all, t_loop_all / t_batch))
        status = {s: res.status.count(s) for s in sorted(set(res.status))}
        print(f"repeat {rep + 1}: batch {t_batch:.2f} s (without metrics {t_bare:.2f} s, "
              f"recording only what the metrics need {t_few:.2f} s), "
              f"loop {t_loop:.2f} s for {a.loop} -> {t_loop_all:.1f} s for {a.runs}, "
              f"speed-up {t_loop_all / t_batch:.1f}x; statuses {status}; "
              f"max |batch - single| over {a.loop} runs, every trace: {diff:.1e}")
    med = [statistics.median(c) for c in zip(*rows, strict=True)]
    print(f"median of {a.repeats}: batch {med[0]:.2f} s ({a.runs} runs x 20 s, with metrics; "
          f"{med[1]:.2f} s without; {med[2]:.2f} s recording only delta, omega, u, u_cmd), "
          f"single-run loop {med[3]:.1f} s (timed on {a.loop}, scaled), "
          f"speed-up {med[4]:.1f}x  [budget: <= 5 s, >= 10x]")


if __name__ == "__main__":
    main()
