"""The report's time-domain section equals direct simulations (issues 4 and 5)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import owpp_model as om
from owpp_dash.report import ReportContext, run_report
from owpp_model import scenarios as S

DATA = Path(om.__file__).parent / "data"


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    ctx = ReportContext(out=out, quick=True, plotlyjs="directory", log=lambda m: None)
    before = sorted(p.name for p in DATA.iterdir())
    run_report(ctx, only=["time_domain"])
    # the neural controllers' weights are read, never written into the package
    assert sorted(p.name for p in DATA.iterdir()) == before
    return out, json.loads((out / "summary.json").read_text())["sections"]["time_domain"]


def test_pages_and_all_controllers_are_there(summary):
    out, s = summary
    for key in ("linear_study", "nonlinear_heavy"):
        assert (out / f"time_{key}.html").is_file()
        assert set(s[key]) == {"none", "lead-lag delta→M2", "lead-lag Vt→M2", "neural delta→M2",
                               "neural Vt→M2"}


def test_numbers_equal_a_direct_simulation(summary):
    _, s = summary
    p = om.SystemParams()
    op = om.solve_operating_point(p, om.HEAVY)
    lin = om.linearize(p, op)
    direct = om.simulate(p, op, S.paper_nonlinear_heavy(), om.design_lead_lag(lin, "M2", "delta"))
    rep = s["nonlinear_heavy"]["lead-lag delta→M2"]
    assert rep["status"] == direct.status == "ok"
    assert rep["metrics"]["itae_omega"] == pytest.approx(direct.metrics["itae_omega"], rel=1e-12)
    # without a controller the heavy case loses synchronism, and the report says so
    assert s["nonlinear_heavy"]["none"]["status"] == "pole_slip"
    lres = om.simulate_linear(om.linearize(p, om.solve_operating_point(p, om.LIGHT)), S.paper_linear())
    assert s["linear_study"]["none"]["metrics"]["itae_omega"] == pytest.approx(
        lres.metrics["itae_omega"], rel=1e-12)


def test_a_controller_added_to_the_list_is_simulated_and_a_refused_one_reported(tmp_path):
    from owpp_dash.report.time_domain import (
        CONTROLLERS,
        STUDIES,
        ControllerChoice,
        lead_lag_choice,
        section_time_domain,
    )

    def refuse(ctx, lin, cond):
        raise ValueError("this pair has no phase margin")

    choices = (CONTROLLERS[0], lead_lag_choice("Pe", "M2"), ControllerChoice("refused", refuse))
    ctx = ReportContext(out=tmp_path, quick=True, plotlyjs="directory", log=lambda m: None)
    res = section_time_domain(ctx, controllers=choices, studies=STUDIES[:1])
    s = res.summary["linear_study"]
    assert list(s) == ["none", "lead-lag Pe→M2", "refused"]
    assert s["refused"] == {"error": "not designed: this pair has no phase margin"}
    p = om.SystemParams()
    lin = om.linearize(p, om.solve_operating_point(p, om.LIGHT))
    direct = om.simulate_linear(lin, S.paper_linear(), om.design_lead_lag(lin, "M2", "Pe"))
    assert s["lead-lag Pe→M2"]["metrics"]["itae_omega"] == pytest.approx(
        direct.metrics["itae_omega"], rel=1e-12)
    assert res.files == ["time_domain.html", "time_linear_study.html"]
    assert sorted(f.name for f in tmp_path.iterdir()) == sorted([*res.files, "plotly.min.js"])
