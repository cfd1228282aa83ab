"""Benchmark: the Fig. 3 sweep, 100 operating points x all inputs and outputs.

Each run solves 100 operating points (warm-started), linearises them, finds the
EM mode and computes every measure (σ_min, cosines, residues) for the 7 control
inputs and 9 outputs. Budget: <= 100 ms median. Also shown: the same 100
points through the one-point pipeline in a Python loop, for comparison.

    python benchmarks/bench_sweep.py                    # BLAS threading as numpy defaults
    python benchmarks/bench_sweep.py --blas-threads=1   # single-threaded OpenBLAS
"""

from __future__ import annotations

import os
import sys

if "--blas-threads=1" in sys.argv:      # must be set before numpy loads OpenBLAS
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    os.environ["OMP_NUM_THREADS"] = "1"


import numpy as np  # noqa: E402
from timing import median_ms  # noqa: E402

import owpp_model as om  # noqa: E402
from owpp_model.analysis.sweep import sweep  # noqa: E402
from owpp_model.analysis.sweep_ranges import wind_ramp  # noqa: E402

BUDGET_MS = 100.0


def loop(p: om.SystemParams, cond: om.OperatingConditions, pw: np.ndarray, qw: np.ndarray) -> None:
    """The same work one point at a time (what the sweep replaces)."""
    warm = None
    for a, b in zip(pw, qw, strict=True):
        c = om.OperatingConditions(P=cond.P, Vt=cond.Vt, Pw=float(a), Qw=float(b))
        op = om.solve_operating_point(p, c, warm_start=warm)
        warm = op
        lin = om.linearize(op)
        m = om.modal_analysis(lin)
        om.pbh_measures(lin, m.em, m)


def main() -> None:
    p = om.SystemParams()
    rows = []
    for name, cond, opts in (("light, Pw 0->0.9", om.LIGHT, om.ModelOptions()),
                             ("heavy, Pw 0->1.2", om.HEAVY, om.ModelOptions()),
                             ("light, unity-pf inverter (Newton, warm-started)",
                              om.OperatingConditions(P=0.3, Pw=0.6, Qw=0.1),
                              om.ModelOptions(inverter_target="unity_pf"))):
        pw, qw = wind_ramp(cond, 100)
        res = sweep(p, cond, opts, Pw=pw, Qw=qw)
        t = median_ms(lambda pw=pw, qw=qw, cond=cond, opts=opts: sweep(p, cond, opts, Pw=pw, Qw=qw))
        rows.append((t, f"sweep {name}: {len(res)} points ({int(res.feasible.sum())} feasible), "
                     f"{len(res.inputs)} inputs x {len(res.outputs)} outputs"))
    P = np.linspace(0.0, 1.2, 100)
    res = sweep(p, om.LIGHT, P=P)
    rows.append((median_ms(lambda: sweep(p, om.LIGHT, P=P)),
                 f"sweep SG loading P 0->1.2 at light wind: {int(res.feasible.sum())} feasible, "
                 f"{int((~res.feasible).sum())} infeasible (marked)"))
    pw, qw = wind_ramp(om.LIGHT, 100)
    rows.append((median_ms(lambda: loop(p, om.LIGHT, pw, qw), runs=5),
                 "for comparison: the same light sweep point by point (Python loop)"))
    for t, name in rows:
        print(f"{t:7.1f} ms  {name}")
    worst = max(t for t, name in rows if name.startswith("sweep"))
    print(f"budget {BUDGET_MS:.0f} ms: {'met' if worst <= BUDGET_MS else 'MISSED'} "
          f"(slowest sweep {worst:.1f} ms)")


if __name__ == "__main__":
    main()
