"""Figure builders: valid plotly specs that carry exactly the numbers given."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from owpp_dash import figures as fg


def test_measure_bars_carry_the_values_and_validate() -> None:
    names = ("M1", "delta1", "M2", "Upss")
    vals = np.array([0.0, 1e-16, 0.05, 0.01])
    spec = fg.measure_bars(names, vals, title="t", y_title="σ", highlight="M2")
    fg.to_go(spec)
    tr = spec["data"][0]
    assert tr["y"] == [0.0, 1e-16, 0.05, 0.01]
    assert tr["customdata"] == list(names)
    # Round-off zeros are labelled as zeros, real values with their digits.
    assert tr["text"][:2] == ["0", "0"] and tr["text"][2] == "0.05"
    assert tr["marker"]["color"][2] != tr["marker"]["color"][3]
    assert "STALE" not in spec["layout"]["title"]["text"]


def test_measure_bars_stale_and_nan() -> None:
    spec = fg.measure_bars(("a", "b"), [float("nan"), 1.0], title="t", y_title="y",
                           kind="output", stale=True)
    fg.to_go(spec)
    assert spec["data"][0]["y"] == [None, 1.0]
    assert spec["data"][0]["text"][0] == "n/a"
    assert "STALE" in spec["layout"]["title"]["text"]
    assert any("STALE" in a["text"] for a in spec["layout"]["annotations"])
    json.loads(fg.PrebuiltFigure(spec).to_json())


def test_measure_bars_length_mismatch() -> None:
    with pytest.raises(ValueError, match="names"):
        fg.measure_bars(("a",), [1.0, 2.0], title="t", y_title="y")


def test_prebuilt_figure_sends_its_config_and_keeps_the_spec() -> None:
    spec = {"data": [{"type": "bar", "y": [1.0]}], "layout": {}, "config": {"responsive": False}}
    sent = json.loads(fg.PrebuiltFigure(spec, config={"staticPlot": True}).to_json())
    assert sent["config"] == {"responsive": False, "staticPlot": True}
    assert sent["data"] == spec["data"] and spec["config"] == {"responsive": False}


def test_a_pending_figure_is_viser_s_draw_nothing() -> None:
    assert fg.PendingFigure().to_json() == ""       # viser's page renders an empty <div>
    assert not isinstance(fg.PendingFigure(), fg.PrebuiltFigure)     # exports skip it


def test_prebuilt_figure_refuses_nan() -> None:
    with pytest.raises(ValueError):
        fg.PrebuiltFigure({"data": [{"type": "bar", "y": [float("nan")]}], "layout": {}})


def test_eigen_map_highlights_the_em_pair() -> None:
    lam = np.array([0.2 + 2.5j, 0.2 - 2.5j, -20.0, -46.0])
    spec = fg.eigen_map(lam, em_index=0, state_labels=["a", "b", "c", "d"])
    fg.to_go(spec)
    em = spec["data"][1]
    assert em["x"] == [0.2, 0.2] and em["y"] == [2.5, -2.5]
    assert spec["data"][0]["x"] == [0.2, 0.2, -20.0, -46.0]
    text = " ".join(a["text"] for a in spec["layout"]["annotations"])
    assert "outside the view" in text            # the fast modes are off the default view
    zeta = -0.2 / abs(lam[0])
    assert f"{zeta * 100:.2f}" in text
    with pytest.raises(ValueError):
        fg.eigen_map(lam, em_index=7)
    with pytest.raises(ValueError):
        fg.eigen_map(lam, em_index=0, damping_lines=(1.5,))


def test_sweep_figure_masks_infeasible_points() -> None:
    x = np.linspace(0, 1, 5)
    ok = np.array([True, True, False, False, True])
    spec = fg.sweep_figure(x, {"M2": np.arange(5.0)}, {"delta": np.ones(5)},
                           np.full(5, 0.1), ok, x_title="Pw", current_x=0.5)
    fg.to_go(spec)
    assert spec["data"][0]["y"] == [0.0, 1.0, None, None, 4.0]
    assert spec["data"][2]["y"] == pytest.approx([10.0, 10.0, None, None, 10.0])
    rects = [s for s in spec["layout"]["shapes"] if s["type"] == "rect"]
    assert len(rects) == 1 and rects[0]["x0"] < 0.5 < rects[0]["x1"]
    assert any(s["type"] == "line" and s["x0"] == 0.5 for s in spec["layout"]["shapes"])
    with pytest.raises(ValueError):
        fg.sweep_figure(x, {"M2": np.arange(4.0)}, {}, np.zeros(5), ok, x_title="Pw")


def test_modes_table_marks_em_and_skips_conjugates() -> None:
    lam = np.array([0.2 + 2.5j, 0.2 - 2.5j, -20.0])
    z = -lam.real / np.abs(lam)
    md = fg.modes_table(lam, z, np.abs(lam.imag) / (2 * math.pi), ["d,w", "d,w", "Eq"],
                        em_index=0)
    rows = [r for r in md.splitlines() if r.startswith("| ") and "eigenvalue" not in r]
    assert len(rows) == 2
    assert "**EM**" in rows[0] and "0.200 ± j2.500" in rows[0]
    assert "STALE" in fg.modes_table(lam, z, z, ["a"] * 3, em_index=0, stale=True)


def test_ranking_and_metrics_tables() -> None:
    md = fg.ranking_table([("M2", "delta"), ("Upss", "Pe")], np.array([0.5, 0.1]),
                          np.array([1.0, 2.0]), np.array([10.0, -20.0]), top=1)
    assert "M2 → δ" in md and "Upss" not in md
    mt = fg.metrics_table({"none": {"status": "pole_slip", "itae": float("nan")},
                           "lead-lag": {"status": "ok", "itae": 0.25,
                                        "settling": float("inf")}},
                          {"itae": "pu·s²", "settling": "s"})
    assert "itae (pu·s²)" in mt and "0.25" in mt and "∞" in mt and "pole_slip" in mt
    assert fg.metrics_table({}, {}).startswith("_No")


def test_align_runs_resamples_and_leaves_gaps_after_the_end() -> None:
    grid = np.linspace(0, 10, 11)
    out = fg.align_runs({"a": (np.array([0.0, 10.0]), np.array([0.0, 10.0])),
                         "b": (np.array([0.0, 4.0]), np.array([1.0, 1.0])),
                         "c": (np.zeros(0), np.zeros(0))}, grid)
    np.testing.assert_allclose(out[1], grid)
    assert np.all(out[2][:5] == 1.0) and np.all(np.isnan(out[2][5:]))
    assert np.all(np.isnan(out[3]))
    with pytest.raises(ValueError):
        fg.align_runs({"a": (np.zeros(3), np.zeros(2))}, grid)


def test_time_series_and_empty_figures_validate() -> None:
    fg.to_go(fg.time_series_figure("δ", "deg", {"none": (np.arange(3.0), np.ones(3))},
                                   {"none": "#000000"}))
    fg.to_go(fg.empty_figure("x", "nothing yet"))
    fg.to_go(fg.operating_point_table and fg.empty_figure("y", "z"))
    assert "| Pe | 0.5 pu |" in fg.operating_point_table({"Pe": 0.5}, {"Pe": "pu"})


# --------------------------------------------------------------------------- shared with the report


def test_grouped_log_bars_leave_out_and_label_exact_zeros() -> None:
    names = ("M1", "M2", "Pw")
    spec = fg.measure_bars(names, {"light": [0.0, 0.05, 2e-13], "heavy": [0.0, 0.04, 0.003]},
                           title="t", y_title="σ", log_y=True, zero_atol=1e-9,
                           group_colors={"light": "#111111"})
    fg.to_go(spec)
    light, heavy = spec["data"]
    assert light["name"] == "light" and heavy["name"] == "heavy"
    assert light["y"] == [None, 0.05, None] and heavy["y"] == [None, 0.04, 0.003]
    assert light["marker"]["color"] == "#111111" and heavy["marker"]["color"] != "#111111"
    assert light["text"] == ["0", "0.05", "0"]
    labels = {a["x"]: a["text"] for a in spec["layout"]["annotations"]}
    assert labels == {fg.INPUT_LABELS["M1"]: "= 0", fg.INPUT_LABELS["Pw"]: "light = 0"}
    assert spec["layout"]["barmode"] == "group" and spec["layout"]["yaxis"]["type"] == "log"
    with pytest.raises(ValueError, match="group 'heavy'"):
        fg.measure_bars(names, {"light": [1, 2, 3], "heavy": [1, 2]}, title="t", y_title="y")


def test_em_locus_draws_the_feasible_path_coloured_by_the_swept_value() -> None:
    x = np.linspace(0.0, 1.0, 4)
    em = np.array([0.1 + 2.5j, np.nan, 0.2 + 2.4j, 0.3 + 2.3j])
    spec = fg.em_locus({"light": (x, em)}, title="locus", x_name="Pw", color_range=(0.0, 1.2))
    fg.to_go(spec)
    path = next(t for t in spec["data"] if t.get("name") == "light")
    assert path["x"] == pytest.approx([0.1, 0.2, 0.3]) and path["y"] == pytest.approx([2.5, 2.4, 2.3])
    assert path["marker"]["color"] == pytest.approx([0.0, 2 / 3, 1.0])
    assert path["marker"]["cmax"] == 1.2
    lo, hi = spec["layout"]["xaxis"]["range"]
    assert lo < 0.0 < 0.3 < hi                           # the stability limit is in view
    with pytest.raises(ValueError, match="swept values"):
        fg.em_locus({"a": (x, em[:2])}, title="t", x_name="Pw")


def test_panels_move_each_spec_onto_its_own_axes() -> None:
    a = fg.measure_bars(("M2", "Pw"), {"light": [1.0, 0.0]}, title="first", y_title="σ", log_y=True)
    b = fg.measure_bars(("M2", "Pw"), {"light": [2.0, 3.0]}, title="second", y_title="cos")
    spec = fg.panels([a, b], title="both", shared_x=True, height=500)
    fg.to_go(spec)
    t1, t2 = spec["data"]
    assert (t1["xaxis"], t1["yaxis"], t2["xaxis"], t2["yaxis"]) == ("x", "y", "x2", "y2")
    assert t2["y"] == [2.0, 3.0] and t2["showlegend"] is False       # one legend entry per group
    lay = spec["layout"]
    assert lay["yaxis"]["type"] == "log" and lay["yaxis2"]["title"]["text"] == "cos"
    assert lay["yaxis"]["domain"][0] > lay["yaxis2"]["domain"][1]     # first panel on top
    assert lay["xaxis2"]["matches"] == "x" and lay["height"] == 500
    refs = {(x["text"], x["xref"], x["yref"]) for x in lay["annotations"]}
    assert ("= 0", "x", "y domain") in refs
    assert ("second", "x2 domain", "y2 domain") in refs
    with pytest.raises(ValueError, match="single-panel"):
        fg.panels([fg.sweep_figure(np.arange(3.0), {}, {}, np.zeros(3), np.ones(3, bool),
                                   x_title="x")], title="t")


def test_sweep_figure_with_residues_frequency_and_reasons() -> None:
    x = np.linspace(0, 1, 5)
    ok = np.array([True, True, False, True, True])
    errs = ["", "", "modulation index above 1", "", ""]
    spec = fg.sweep_figure(x, {"M2": np.array([1e-12, 1.0, 2.0, 3.0, 4.0])}, {"delta": np.ones(5)},
                           np.full(5, 0.1), ok, x_title="Pw", residues={"M2": np.full(5, 0.5)},
                           freq_hz=np.full(5, 0.4), errors=errs, log_y=True, zero_atol=1e-9,
                           panel_titles=["a", "b", "c", "d"])
    fg.to_go(spec)
    ctrl, obs, res, zeta, freq, mark = spec["data"]
    assert ctrl["y"] == [None, 1.0, None, 3.0, 4.0]                # exact zero and infeasible: gaps
    assert res["yaxis"] == "y3" and zeta["yaxis"] == freq["yaxis"] == "y4"
    assert freq["y"] == pytest.approx([0.4, 0.4, None, 0.4, 0.4])
    assert mark["hovertext"] == ["modulation index above 1"] and mark["x"] == [0.5]
    assert [spec["layout"][f"yaxis{k}"].get("type") for k in ("", "2", "3", "4")] == [
        "log", "log", "log", None]


def test_line_figure_log_axes() -> None:
    spec = fg.line_figure("t", "Cdc", "|R|", {"M2": ([1.0, 0.1], [0.02, float("inf")])},
                          {"M2": "#000000"}, log_x=True, log_y=True, markers=True)
    fg.to_go(spec)
    assert spec["data"][0]["y"] == [0.02, None] and spec["data"][0]["mode"] == "lines+markers"
    assert spec["layout"]["xaxis"]["type"] == spec["layout"]["yaxis"]["type"] == "log"


def test_a_growing_swing_without_a_pole_slip_is_never_called_ok() -> None:
    """5 s of the open loop at the light point (ζ = −11 %) ends "ok" (no pole slip yet): the
    page says the swing grows; a damped run (the lead-lag) is "ok"."""
    import owpp_model as om
    from owpp_dash.pipeline import runs as pr
    from owpp_dash.views import metrics_view as mv

    op = om.solve_operating_point(om.SystemParams(), om.LIGHT)
    sc = om.scenarios.step_Pm(0.05, t_end=5.0)

    def record(ctrl, kind):
        r = om.simulate(op, sc, ctrl)
        return pr.RunRecord(pr.ControllerSpec(kind=kind), r.t, r.y, r.status, r.message,
                            r.metrics, {})

    none = record(None, "none")
    assert none.status == "ok" and none.metrics["zeta_est"] < 0
    words = mv.status_words(none)
    assert words.startswith("no pole slip by t = 5.0 s") and "grows" in words
    ll = record(om.design_lead_lag(om.linearize(op)), "lead-lag")
    assert ll.status == "ok" and mv.status_words(ll) == "ok"
