"""The report's time-domain section equals direct simulations (issues 4 and 5)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import owpp_model as om
from owpp_dash.report import ReportContext, run_report
from owpp_model.simulation import scenarios as S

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
        assert set(s[key]) == {"none", "PSS omega→Upss", "lead-lag residue delta→M2",
                               "lead-lag residue Vt→M2", "lead-lag optimised delta→M2",
                               "lead-lag optimised Vt→M2", "neural delta→M2", "neural Vt→M2"}


def test_numbers_equal_a_direct_simulation(summary):
    _, s = summary
    p = om.SystemParams()
    op = om.solve_operating_point(p, om.HEAVY)
    lin = om.linearize(op)
    direct = om.simulate(op, S.paper_nonlinear_heavy(), om.design_lead_lag(lin, "M2", "delta"))
    rep = s["nonlinear_heavy"]["lead-lag residue delta→M2"]
    assert rep["status"] == direct.status == "ok"
    assert rep["metrics"]["itae_omega"] == pytest.approx(direct.metrics["itae_omega"], rel=1e-12)
    # without a controller the heavy case loses synchronism, and the report says so
    assert s["nonlinear_heavy"]["none"]["status"] == "pole_slip"
    lres = om.simulate_linear(om.linearize(om.solve_operating_point(p, om.LIGHT)), S.paper_linear())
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
    assert list(s) == ["none", "lead-lag residue Pe→M2", "refused"]
    assert s["refused"] == {"error": "not designed: this pair has no phase margin"}
    p = om.SystemParams()
    lin = om.linearize(om.solve_operating_point(p, om.LIGHT))
    direct = om.simulate_linear(lin, S.paper_linear(), om.design_lead_lag(lin, "M2", "Pe"))
    assert s["lead-lag residue Pe→M2"]["metrics"]["itae_omega"] == pytest.approx(
        direct.metrics["itae_omega"], rel=1e-12)
    assert res.files == ["time_domain.html", "time_linear_study.html"]
    assert sorted(f.name for f in tmp_path.iterdir()) == sorted([*res.files, "plotly.min.js"])


def test_control_panel_draws_applied_and_commanded_and_the_page_the_headroom(summary, tmp_path):
    from owpp_dash.report.time_domain import CONTROLLERS, STUDIES, headroom_html, run_study, time_figure
    from owpp_model.model.actuators import headroom

    out, s = summary
    heavy = s["nonlinear_heavy"]["lead-lag residue delta→M2"]["metrics"]
    assert heavy["peak_u_cmd"] > heavy["peak_u"] and heavy["time_at_limit_pct"] > 0
    p = om.SystemParams()
    op = om.solve_operating_point(p, om.HEAVY)
    up = headroom(op, "M2")[1]
    assert f"{up:.3g}" in headroom_html(op) and "can move up by only" in headroom_html(op)
    page = (out / "time_nonlinear_heavy.html").read_text()
    assert f"{up:.3g}" in page and "commanded" in page
    ctx = ReportContext(out=tmp_path, quick=True, plotlyjs="directory", log=lambda m: None)
    study = next(st for st in STUDIES if st.key == "nonlinear_heavy")
    runs = run_study(ctx, study, [c for c in CONTROLLERS if c.name in ("none", "lead-lag residue delta→M2")])
    fig = time_figure(runs, "t")
    r = runs["lead-lag residue delta→M2"]
    u_traces = [tr for tr in fig["data"] if tr.get("yaxis", "y") == fig["data"][-1].get("yaxis", "y")]
    ys = {tr["name"]: tr["y"] for tr in u_traces}
    assert list(ys["lead-lag residue delta→M2"]) == list(r.y["u"])
    assert list(ys["lead-lag residue delta→M2 commanded"]) == list(r.y["u_cmd"])
    assert max(ys["lead-lag residue delta→M2 commanded"]) > max(ys["lead-lag residue delta→M2"])


def test_claim3_page_tables_equal_a_direct_simulation(tmp_path):
    from owpp_dash.report.claim3 import section_claim3
    from owpp_model.controllers.pss import design_pss

    ctx = ReportContext(out=tmp_path, quick=True, plotlyjs="directory", log=lambda m: None)
    res = section_claim3(ctx)
    assert res.files == ["claim3.html"] and (tmp_path / "claim3.html").is_file()
    t = res.summary["tables"]
    assert set(t) == {"headroom", "a", "c"}
    p = om.SystemParams()
    op = om.solve_operating_point(p, om.HEAVY)
    direct = om.simulate(op, S.paper_nonlinear_heavy(), design_pss(om.linearize(op)))
    row = next(r for r in t["a"]["rows"] if r[:2] == ["heavy", "PSS Δω→Upss"])
    assert row[2] == "ok" and float(row[3]) == pytest.approx(direct.metrics["itae_omega"], rel=5e-3)
    assert res.summary["lowest_itae"]["heavy"] == "PSS"
    assert "(a) Heavy paper scenario" in (tmp_path / "claim3.html").read_text()
