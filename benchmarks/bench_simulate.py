"""Benchmark: a 20 s nonlinear fault simulation (paper's heavy scenario).

Medians of several runs for: no controller, the δ→M2 lead-lag, and the
linear simulation of the paper's linear study. Budget: ≤ 100 ms per nonlinear run.

    python benchmarks/bench_simulate.py
"""

from __future__ import annotations

from timing import median_ms

import owpp_model as om
from owpp_model import scenarios as S


def main() -> None:
    p = om.SystemParams()
    op = om.solve_operating_point(p, om.HEAVY)
    lin = om.linearize(p, op)
    sc = S.paper_nonlinear_heavy()
    # a stable variant for "none": the network frame is positively damped, so the run lasts 20 s
    opn = om.solve_operating_point(p, om.HEAVY, om.ModelOptions(converter_frame="network"))
    ll = om.design_lead_lag(lin, "M2", "delta")
    rows = [
        ("nonlinear 20 s, no controller (network frame, no pole slip)",
         lambda: om.simulate(p, opn, sc)),
        ("nonlinear 20 s, no controller (paper frame, pole slip at ~8.7 s)",
         lambda: om.simulate(p, op, sc)),
        ("nonlinear 20 s, lead-lag delta->M2", lambda: om.simulate(p, op, sc, controller=ll)),
        ("linear 10 s (paper linear study), lead-lag delta->M2",
         lambda: om.simulate_linear(lin, S.paper_linear(), controller=ll)),
    ]
    for name, fn in rows:
        r = fn()
        print(f"{median_ms(fn):7.1f} ms  {name}  [{r.status}, {len(r.t)} samples]")


if __name__ == "__main__":
    main()
