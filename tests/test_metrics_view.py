"""The metrics table compares like with like (:mod:`owpp_dash.views.metrics_view`).

Control effort is marked best only among runs on the same input (its unit is
the input's); a limit's row is shown only when a run modelled that limit.
"""

from __future__ import annotations

import numpy as np

import owpp_model as om
from owpp_dash.pipeline.runs import ControllerSpec, RunRecord
from owpp_dash.views import metrics_view as mv
from owpp_model.simulation import scenarios as S
from owpp_model.simulation.exciter import EXCITER_SIGNAL
from owpp_model.simulation.result import CURRENT_SIGNAL

T = np.linspace(0.0, 20.0, 5)


def _run(kind: str, inp: str, out: str, peak_u: float, *, status: str = "ok",
         flags: tuple[str, ...] = ()) -> RunRecord:
    metrics = {"itae_omega": 0.1 + peak_u, "peak_u": peak_u, "peak_u_cmd": 2 * peak_u,
               "time_at_limit_pct": 0.0, "time_at_exciter_limit_s": 0.0,
               "time_at_current_limit_s": 0.0}
    y = {"delta": T, "omega": T, "u": T} | {f: np.zeros_like(T) for f in flags}
    return RunRecord(ControllerSpec(kind=kind, input=inp, output=out), T, y, status, "", metrics, {})


def _row(d: mv.MetricsData, name: str) -> tuple[tuple[str, ...], tuple[bool, ...]] | None:
    return next(((cells, marks) for n, _what, cells, marks in d.rows if n == name), None)


def test_control_effort_is_marked_only_among_runs_on_the_same_input() -> None:
    runs = {"none": _run("none", "M2", "delta", 0.0),
            "PSS": _run("PSS", "Upss", "omega", 0.01),        # the smallest number, other input
            "lead-lag": _run("lead-lag", "M2", "delta", 0.10),
            "neural": _run("neural", "M2", "delta", 0.09)}
    d = mv.metrics_data(runs)
    assert d is not None
    cells, marks = _row(d, "peak |applied u|")
    by = dict(zip(d.labels, zip(cells, marks, strict=True), strict=True))
    assert by["none"] == ("–", False)                      # no controller, no u
    assert by["PSS Upss → Δω"] == ("0.01 pu", False)       # alone on Upss: nothing to compare
    assert by["lead-lag M2 → δ"] == ("0.1 pu", False)
    assert by["neural M2 → δ"] == ("0.09 pu", True)        # the best of the two on M2
    # a row in one unit compares every run with a value (none, which stayed stable here, too)
    cells, marks = _row(d, "ITAE of Δω")
    assert [lab for lab, m in zip(d.labels, marks, strict=True) if m] == ["none"]
    table = mv.metrics_table(runs)
    assert "**0.09 pu ★**" in table and "compared on the same input" in table


def test_two_inputs_with_one_run_each_mark_no_effort_at_all_and_angles_are_in_rad() -> None:
    runs = {"PSS": _run("PSS", "Upss", "omega", 0.05),
            "lead-lag": _run("lead-lag", "delta2", "delta", 0.02)}
    cells, marks = _row(mv.metrics_data(runs), "peak |commanded u|")
    assert cells == ("0.1 pu", "0.04 rad") and marks == (False, False)


def test_a_limit_row_appears_only_when_a_run_modelled_that_limit() -> None:
    plain = {"PSS": _run("PSS", "Upss", "omega", 0.05),
             "lead-lag": _run("lead-lag", "M2", "delta", 0.02)}
    d = mv.metrics_data(plain)
    assert _row(d, "time at the exciter ceiling") is None
    assert _row(d, "time at the inverter current limit") is None
    limited = {**plain, "neural": _run("neural", "M2", "delta", 0.03, flags=(EXCITER_SIGNAL,))}
    d = mv.metrics_data(limited)
    assert _row(d, "time at the exciter ceiling") is not None
    assert _row(d, "time at the inverter current limit") is None
    both = {"x": _run("lead-lag", "M2", "delta", 0.02, flags=(EXCITER_SIGNAL, CURRENT_SIGNAL))}
    assert _row(mv.metrics_data(both), "time at the inverter current limit") is not None


def test_the_library_flags_a_ceiling_only_when_it_models_one() -> None:
    """The premise of the limit rows: without a ceiling a run reports 0 s at it and records no
    flag; with one it records the flag (the row then shows a measured time)."""
    sc = S.paper_nonlinear_heavy()
    op = om.solve_operating_point(om.SystemParams(), om.HEAVY)
    res = om.simulate(op, sc, om.design_lead_lag(om.linearize(op), "M2", "delta"))
    assert EXCITER_SIGNAL not in res.y and res.metrics["time_at_exciter_limit_s"] == 0.0
    assert CURRENT_SIGNAL not in res.y and res.metrics["time_at_current_limit_s"] == 0.0
    opc = om.solve_operating_point(om.SystemParams(), om.HEAVY,
                                   om.ModelOptions(Efd_min=-5.0, Efd_max=5.0))
    assert EXCITER_SIGNAL in om.simulate(opc, sc).y
