"""Benchmark: the 20 s nonlinear fault simulation (paper's heavy scenario) and the control designs.

Medians of several runs for: no controller, the δ→M2 lead-lag, the Δω PSS,
the linear simulation of the paper's linear study; then the designs the
dashboard runs (residue lead-lag, optimised lead-lag, PSS) and one best-pair
ranking. Budgets: ≤ 50 ms per nonlinear run (docs/design), ≤ 0.3 s per
optimised design, a few seconds for best pair (docs/control.md).

    python benchmarks/bench_simulate.py
"""

from __future__ import annotations

from timing import median_ms

import owpp_model as om
from owpp_model.controllers import design_pss, tune_lead_lag
from owpp_model.controllers.best_pair import best_pair
from owpp_model.simulation import scenarios as S


def main() -> None:
    p = om.SystemParams()
    op = om.solve_operating_point(p, om.HEAVY)
    lin = om.linearize(op)
    sc = S.paper_nonlinear_heavy()
    # a stable variant for "none": the network frame is positively damped, so the run lasts 20 s
    opn = om.solve_operating_point(p, om.HEAVY, om.ModelOptions(converter_frame="network"))
    ll = om.design_lead_lag(lin, "M2", "delta")
    pss = design_pss(lin, "omega")
    rows = [
        ("nonlinear 20 s, no controller (network frame, no pole slip)", lambda: om.simulate(opn, sc)),
        ("nonlinear 20 s, no controller (paper frame, pole slip at ~8.8 s)",
         lambda: om.simulate(op, sc)),
        ("nonlinear 20 s, lead-lag delta->M2", lambda: om.simulate(op, sc, ll)),
        ("nonlinear 20 s, PSS omega->Upss", lambda: om.simulate(op, sc, pss)),
        ("linear 10 s (paper linear study), lead-lag delta->M2",
         lambda: om.simulate_linear(lin, S.paper_linear(), controller=ll)),
    ]
    for name, fn in rows:
        r = fn()
        print(f"{median_ms(fn):7.1f} ms  {name}  [{r.status}, {len(r.t)} samples]")
    designs = [
        ("design_lead_lag delta->M2 (residue reaches the target)",
         lambda: om.design_lead_lag(lin, "M2", "delta"), 5),
        ("design_lead_lag Vt->M2 (residue misses, optimiser)",
         lambda: om.design_lead_lag(lin, "M2", "Vt"), 5),
        ("tune_lead_lag Vt->M2 (one point)", lambda: tune_lead_lag(lin, "M2", "Vt"), 5),
        ("design_pss omega", lambda: design_pss(lin, "omega"), 5),
        ("best_pair on paper_nonlinear_heavy", lambda: best_pair(op, sc), 3),
    ]
    for name, fn, n in designs:
        print(f"{median_ms(fn, runs=n):7.1f} ms  {name}")


if __name__ == "__main__":
    main()
