"""Accuracy of the fixed-step RK4 simulator against scipy's solve_ivp at tight tolerance.

The reference integrates the same equations with DOP853 (rtol 1e-11) segment by
segment between controller samples and events, with the same zero-order-hold
controller. Prints the max |error| on δ (rad) and Δω (pu) per scenario.

    python benchmarks/accuracy.py
"""

from __future__ import annotations

import owpp_model as om
from owpp_model.controllers.lead_lag.design import design_lead_lag
from owpp_model.simulation import scenarios as S
from owpp_model.testing.reference import compare


def main() -> None:
    p = om.SystemParams()
    light = om.solve_operating_point(p, om.LIGHT)
    heavy = om.solve_operating_point(p, om.HEAVY)
    cases = []
    for dt in (0.005, 0.01):
        for name, op, sc in (("linear study, light", light, S.paper_linear()),
                             ("nonlinear heavy (fault)", heavy, S.paper_nonlinear_heavy())):
            sc = S.Scenario(sc.events, sc.t_end, dt, sc.name)
            for out in (None, "delta", "Vt"):
                ctrl = None if out is None else design_lead_lag(om.linearize(op), "M2", out)
                ed, ew, status = compare(op, sc, ctrl)
                cases.append((dt, name, out or "none", ed, ew, status))
                print(f"dt={dt:.3f}  {name:26s} ctrl={out or 'none':5s}  max|err delta|={ed:.2e} rad  "
                      f"max|err omega|={ew:.2e} pu  ({status})", flush=True)
    worst = max(max(c[3], c[4]) for c in cases if c[0] == om.Scenario().dt)
    print(f"worst error at the default dt = {om.Scenario().dt} s: {worst:.2e} (limit 1e-4)")


if __name__ == "__main__":
    main()
