"""Benchmark: one interactive recompute (a slider change); design budget 0.25 ms median.

Operating point + linearisation + modal analysis + every PBH measure of the EM
mode (σ_min, cosines, residues for 7 inputs x 9 outputs) + the pair ranking,
at points that change on every call as a moving slider would. Besides the
median of all calls it prints the smallest median of the five passes, which
is what a quiet machine gives when other processes share the cores.

    python benchmarks/bench_recompute.py [--blas-threads=1]
"""

from __future__ import annotations

import os
import sys

if "--blas-threads=1" in sys.argv:      # must be set before numpy loads OpenBLAS
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    os.environ["OMP_NUM_THREADS"] = "1"

import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import owpp_model as om  # noqa: E402

BUDGET_MS = 0.25
"""Design budget of one recompute, ms (the dashboard's frame budget allows 2 ms)."""


def recompute(p: om.SystemParams, cond: om.OperatingConditions, opts: om.ModelOptions,
              warm: om.OperatingPoint | None) -> om.OperatingPoint:
    op = om.solve_operating_point(p, cond, opts, warm_start=warm)
    lin = om.linearize(op)
    modes = om.modal_analysis(lin)
    meas = om.pbh_measures(lin, modes.em, modes)
    om.rank_pairs(meas)
    return op


def main() -> None:
    p = om.SystemParams()
    pws = np.linspace(0.3, 0.9, 50)
    for name, opts, P in (("machine frame, constant power (default)", om.ModelOptions(), 0.4),
                          ("network frame, constant impedance",
                           om.ModelOptions(converter_frame="network", wind_model="constant_impedance"),
                           0.4),
                          ("unity-pf inverter (Newton on |Vm|, warm-started)",
                           om.ModelOptions(inverter_target="unity_pf"), 0.3)):
        warm = None
        for pw in pws[:5]:                                   # warm-up
            warm = recompute(p, om.OperatingConditions(P=P, Pw=float(pw), Qw=0.1), opts, warm)
        ts, passes = [], []
        for _ in range(5):
            one = []
            for pw in pws:
                cond = om.OperatingConditions(P=P, Pw=float(pw), Qw=0.1)
                t0 = time.perf_counter()
                warm = recompute(p, cond, opts, warm)
                one.append(time.perf_counter() - t0)
            ts += one
            passes.append(statistics.median(one))
        med = statistics.median(ts) * 1e3
        p90 = float(np.percentile(ts, 90)) * 1e3
        print(f"{med:6.3f} ms median ({min(passes) * 1e3:.3f} best pass, {p90:.3f} p90, {len(ts)} calls)"
              f"  {name}: {'within' if med <= BUDGET_MS else 'OVER'} the {BUDGET_MS:g} ms budget")


if __name__ == "__main__":
    main()
