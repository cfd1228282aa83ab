"""Dashboard sessions driven in-process: a real viser server, a websocket client, no browser.

Every control change goes through the server exactly as a browser's would (a
``GuiUpdateMessage`` handled on viser's thread pool); every wait is on a
condition; what is checked is what the handles show, compared with
``owpp_model`` evaluated here.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import io
import json
import logging
import math
import random
import re
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import owpp_model as om
from owpp_dash.content import names
from owpp_dash.controls import panel as ctl
from owpp_dash.figures.svg_bars import read_meta
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.views import control_view as cv

_spec = importlib.util.spec_from_file_location("owpp_dash_harness",
                                               Path(__file__).with_name("harness.py"))
assert _spec is not None and _spec.loader is not None
_harness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_harness)
Harness = _harness.Harness


@pytest.fixture(scope="module")
def server() -> Iterator[Any]:
    h = Harness()
    yield h
    h.close()


@pytest.fixture
def client(server: Any) -> Iterator[Any]:
    c = server.connect()
    c.settle()
    yield c
    c.close()


def _analysis(**changes: Any) -> pa.Analysis:
    a = pa.analyse(dataclasses.replace(pa.DashInputs(), **changes))
    assert isinstance(a, pa.Analysis)
    return a


def _assert_bars_of(c: Any, a: pa.Analysis, display: ctl.Display) -> None:
    _, cv, _, ov, _, _ = pa.bar_values(a, display.kind, pair_input=display.pair_input,
                                       pair_output=display.pair_output)
    _, y1, m1 = c.bars("fig_ctrl")
    _, y2, _ = c.bars("fig_obs")
    np.testing.assert_allclose(y1, cv, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(y2, ov, rtol=1e-9, atol=1e-15)
    assert m1["kind"] == display.kind


def test_first_page_shows_the_analysis_of_the_defaults(client: Any) -> None:
    a = _analysis()
    _assert_bars_of(client, a, ctl.Display())
    _, _, meta = client.bars()
    assert meta["stale"] is False and meta["inputs"]["Pw"] == pytest.approx(0.9)
    for h in (client.views.fig_ctrl, client.views.fig_obs):     # drawn as SVG, carrying the meta
        assert '<svg' in h.html.content and read_meta(h.html.content) == h.figure.spec["layout"]["meta"]
    status = client.controls.status.content
    zeta = a.modes.damping[a.modes.em_index]           # owpp_model's ζ, not recomputed
    assert "EM mode" in status and f"ζ = {zeta * 100:.2f} %" in status
    sweep = client.figure("fig_sweep")
    assert sweep["layout"]["meta"]["var"] == "Pw"
    assert client.views.ranking_md.content and client.views.op_md.content


def test_a_slider_change_redraws_the_bars_for_the_new_inputs(client: Any) -> None:
    client.set(client.controls.sliders["Pw"], 0.8)
    r = client.settle()
    assert isinstance(r, pa.Analysis) and r.inputs.Pw == pytest.approx(0.8)
    _assert_bars_of(client, _analysis(Pw=0.8), ctl.Display())
    assert client.bars()[2]["inputs"]["Pw"] == pytest.approx(0.8)


def test_the_dc_link_preset_changes_the_analysis_to_the_fast_link(client: Any) -> None:
    client.set(client.controls.dc_link, "Cdc = 1/ω0 = 3.2 ms (base admittance)")
    r = client.settle()
    assert isinstance(r, pa.Analysis) and r.op.params.Cdc == pytest.approx(1 / (2 * math.pi * 50))
    fast = dataclasses.replace(om.SystemParams(), Cdc=om.DC_LINK_PRESETS["base admittance"])
    lam = om.modal_analysis(om.linearize(om.solve_operating_point(fast, om.LIGHT))).em
    assert r.em == pytest.approx(lam, rel=1e-9)


def _random_change(c: Any, rng: random.Random) -> None:
    """One random user action: a slider, dropdown, number, checkbox or button."""
    k = c.controls
    kind = rng.choices(["slider", "dropdown", "number", "checkbox", "preset", "run", "stop",
                        "best"], weights=[55, 14, 16, 4, 5, 3, 3, 1])[0]
    if kind == "slider":
        name, (_l, lo, hi, step, _h) = rng.choice(list(ctl.SLIDERS.items()))
        v = rng.choice([lo, hi, round(lo + step * rng.randrange(int((hi - lo) / step) + 1), 6)])
        c.send(k.sliders[name], float(v))
    elif kind == "dropdown":
        h = rng.choice([k.frame, k.target, k.wind, k.dc_link, k.measure, k.sweep_var, k.ctrl_kind,
                        k.ctrl_input, k.ctrl_output, k.pss_signal, k.ll_design])
        c.send(h, rng.choice(h.options))
    elif kind == "number":
        h, values = rng.choice([(k.KA, [-5, 0, 1, 140, 5000, 1e6, 1e-6, 60]),
                                (k.D, [-1, 0, 2, 50, 1e5, 0.5]),
                                (k.X3, [-0.6, 0, 1e-6, 0.3, 0.6, 5, 1000])])
        c.send(h, float(rng.choice(values)))
    elif kind == "checkbox":
        c.send(k.hvdc, not k.hvdc.value)
    elif kind == "preset":
        c.click(k.preset, rng.choice(["light", "heavy"]))
    elif kind == "run":
        c.click(k.run_group, "Run")
    elif kind == "best":
        c.click(k.best_pair)
    else:
        c.click(k.run_group, "Stop")


def test_thousand_random_changes_end_with_the_final_inputs(
        server: Any, caplog: pytest.LogCaptureFixture) -> None:
    rng = random.Random(20240613)
    c = server.connect()
    try:
        c.settle()
        c.send(c.controls.ctrl_kind, "lead-lag")     # keep Run cheap (no neural pre-training)
        with caplog.at_level(logging.ERROR):
            for _ in range(1000):
                _random_change(c, rng)
            c.click(c.controls.run_group, "Stop")
            result = c.settle(timeout=120)
            assert c.session.jobs.wait_idle(120)
        inputs = ctl.read_inputs(c.controls)
        display = ctl.read_display(c.controls)
        expected = pa.analyse(inputs)
        shown = c.bars()[2]
        for key in ("Pw", "Qw", "P", "Vt", "KA", "D", "X3", "hvdc", "converter_frame",
                    "inverter_target", "wind_model"):
            assert shown["inputs"][key] == getattr(inputs, key), key
        assert type(result) is type(expected)
        if isinstance(expected, pa.Infeasible):
            assert shown["stale"] is True
            assert "Infeasible setting" in c.controls.status.content
            assert expected.message in c.controls.status.content
        else:
            assert shown["stale"] is False
            _assert_bars_of(c, expected, display)
        errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
        assert not errors, [r.getMessage() for r in errors]
        assert not [n for n in c.session.notes if n.color == "red"]
        assert c.session.model.analysis_count > 1
    finally:
        c.close()


def test_infeasible_setting_keeps_the_last_valid_views_marked_stale(client: Any) -> None:
    _, before, _ = client.bars()
    client.set(client.controls.sliders["P"], 1.5)
    r = client.settle()
    assert isinstance(r, pa.Infeasible) and r.stage == "operating point"
    _, after, meta = client.bars()
    assert meta["stale"] is True
    assert "STALE" in client.figure("fig_ctrl")["layout"]["title"]["text"]
    np.testing.assert_allclose(after, before)
    assert meta["inputs"]["P"] == pytest.approx(1.5)
    assert meta["result_inputs"]["P"] == pytest.approx(pa.DashInputs().P)
    status = client.controls.status.content
    assert "Infeasible setting" in status and r.message in status
    # Run on an infeasible setting says why, once.
    client.click(client.controls.run_group, "Run")
    client.wait_sim("Cannot simulate")
    client.set(client.controls.sliders["P"], 0.0)
    back = client.settle()
    assert isinstance(back, pa.Analysis)
    assert client.bars()[2]["stale"] is False
    _assert_bars_of(client, _analysis(P=0.0), ctl.Display())
    assert "Infeasible" not in client.controls.status.content


def test_stop_cancels_a_running_simulation(client: Any) -> None:
    k = client.controls
    client.click(k.preset, "heavy")
    client.set(k.dist, pr.DISTURBANCES["custom"])
    client.set(k.fault_loc, "no fault")
    client.set(k.t_end, f"{ctl.T_END_MAX:g}")            # the longest run allowed
    client.set(k.ctrl_kind, "lead-lag")
    client.settle()
    assert ctl.read_disturbance(k).t_end == ctl.T_END_MAX
    client.click(k.run_group, "Run")
    client.wait_for(lambda: "Running" in k.run_status.content, what="the run to start")
    client.click(k.run_group, "Stop")
    client.wait_sim("_Stopped._", timeout=10)
    rec = client.session.model.runs_copy()["lead-lag"]
    assert rec.status == "cancelled" and rec.t[-1] < ctl.T_END_MAX
    assert "Finished" not in k.run_status.content


def test_a_run_streams_into_the_charts_and_ends_with_metrics(client: Any) -> None:
    k = client.controls
    client.set(k.dist, pr.DISTURBANCES["custom"])
    client.set(k.t_end, "120")
    client.set(k.fault_t, "2")
    client.set(k.ctrl_kind, "lead-lag")
    client.settle()
    before = client.session.model.stream_updates
    client.click(k.run_group, "Run")
    text = client.wait_sim("Finished")
    assert "lead-lag delta→M2" in text or "lead-lag" in text
    assert client.session.model.stream_updates - before >= 2
    data = client.views.sim_plots["delta"].data
    assert data[0][-1] == pytest.approx(120.0)
    rec = client.session.model.runs_copy()["lead-lag"]
    col = 1 + pr.CONTROLLER_KINDS.index("lead-lag")
    np.testing.assert_allclose(data[col][-1], np.degrees(rec.y["delta"][-1]), rtol=1e-6)
    md = client.views.metrics_md.content
    for key in ("itae_omega", "settling_time_s", "zeta_est", "zeta_em_cl", "time_at_limit_pct"):
        assert om.simulation.metrics.METRIC_LABELS[key][0] in md, key
    assert "s; lower is better" in md and "| status | ok |" in md


def test_best_pair_is_owpp_models_pick_explained_in_one_sentence_and_survives_its_run(
        client: Any) -> None:
    k = client.controls
    client.set(k.ctrl_input, "Upss")
    client.set(k.ctrl_output, "Vm")
    client.set(k.ctrl_kind, "none")
    a = client.settle()
    assert isinstance(a, pa.Analysis)
    client.click(k.best_pair)
    client.wait_for(lambda: "Best pair:" in k.pair_md.content, what="the pick's sentence")
    client.settle()
    bp = client.session.model.best_pair
    want = om.best_pair(a.op, pr.make_scenario(ctl.read_disturbance(k)), lin=a.lin, zeta=0.15)
    assert (bp.pick.input, bp.pick.output) == (want.pick.input, want.pick.output)
    assert bp.reason == want.reason and cv.pair_reason(bp.pick) in k.pair_md.content
    assert bp.reason.count(". ") == 0 and bp.reason.endswith(".")      # one sentence
    spec = ctl.read_controller(k)
    assert (spec.input, spec.output) == (bp.pick.input, bp.pick.output)
    assert spec.kind == ("PSS" if bp.pick.input == "Upss" and bp.pick.output in pr.PSS_SIGNALS
                         else "lead-lag")
    assert names.pair(bp.pick.input, bp.pick.output) in client.views.best_md.content
    client.click(k.run_group, "Run")
    client.wait_sim("Finished")
    rec = client.session.model.runs_copy()[spec.kind]
    assert rec.spec == spec and rec.status == "ok"


def test_stop_cancels_a_best_pair_ranking(client: Any) -> None:
    k = client.controls
    before = (k.ctrl_kind.value, k.ctrl_input.value, k.ctrl_output.value)
    client.click(k.best_pair)
    client.wait_for(lambda: "Choosing the best pair" in k.pair_md.content, what="the ranking")
    client.click(k.run_group, "Stop")
    client.wait_for(lambda: "Best pair stopped" in k.pair_md.content, timeout=5,
                    what="the ranking to stop")
    client.settle()
    assert (k.ctrl_kind.value, k.ctrl_input.value, k.ctrl_output.value) == before
    assert client.session.model.best_pair is None


def test_the_controller_panel_shows_the_design_and_the_headroom_before_a_run(client: Any) -> None:
    k = client.controls
    a = client.settle()
    assert isinstance(a, pa.Analysis)
    md = k.ctrl_md.content
    down, up = om.headroom(a.op, "M2")
    assert f"down {down:.3g} pu, up {up:.3g} pu" in md
    assert om.headroom_warning(a.op, "M2", -0.1, 0.1) in md        # M2 sits near M_max
    ll = om.design_lead_lag(a.lin, "M2", "delta", 0.15)
    assert f"{ll.K:.4g} pu/rad" in md and "target 0.15 reached" in md
    client.set(k.ctrl_kind, "PSS")
    client.set(k.pss_signal, "electrical power Pe")
    client.settle()
    md = k.ctrl_md.content
    pss = om.design_pss(a.lin, "Pe", 0.15)
    assert "PSS Upss → Pe" in md and f"{pss.K:.4g} pu/pu" in md
    for t1, t2 in pss.stage_list:
        assert f"{t1:.3g} s / {t2:.3g} s" in md
    assert f"{pss.design['zeta_min']:.3f}" in md
    down, up = om.headroom(a.op, "Upss")
    assert f"down {down:.3g} pu, up {up:.3g} pu" in md and "⚠" not in md
    client.set(k.ctrl_kind, "lead-lag")
    client.set(k.ll_design, pr.LEAD_LAG_DESIGNS["optimised"])
    client.set(k.ctrl_output, "Vt")
    client.settle()
    opt = om.tune_lead_lag([a.lin], "M2", "Vt", zeta=0.15)
    md = k.ctrl_md.content
    assert f"{opt.K:.4g} pu/pu" in md and f"{opt.design['zeta_min']:.3f}" in md


def test_a_growing_linear_run_says_unstable_in_words(client: Any) -> None:
    k = client.controls
    client.set(k.ctrl_kind, "none")
    client.set(k.sim_model, "linear (small-signal)")
    client.set(k.dist, pr.DISTURBANCES["paper_linear"])
    client.settle()
    client.click(k.run_group, "Run")
    client.wait_sim("Finished")
    assert client.session.model.runs_copy()["none"].status == "unstable"
    assert "unstable: the oscillation still grows" in client.views.metrics_md.content


def test_export_sends_a_zip_of_what_is_shown(client: Any) -> None:
    k = client.controls
    client.click(k.run_group, "Run")
    client.wait_sim("Finished")
    client.click(k.export_button)
    data = client.wait_for(lambda: client.downloads.get("owpp-dash-results.zip"),
                           what="the zip download")
    z = zipfile.ZipFile(io.BytesIO(data))
    assert {"analysis.json", "runs.csv", "runs.json", "figures.html", "ranking.csv",
            "sweep.csv"} <= set(z.namelist())
    settings = json.loads(z.read("analysis.json"))["settings"]
    assert settings == dataclasses.asdict(pa.DashInputs())
    runs = json.loads(z.read("runs.json"))
    assert runs["lead-lag M2 → δ"]["status"] == "ok"


def test_each_session_has_its_own_3d_diagram_aimed_at_its_viewport(server: Any) -> None:
    """Per-client scenes (what the browser test of the scene draws): the nodes live in
    ``client.scene``, not in the shared ``server.scene``, and each client's camera is aimed."""
    from owpp_dash.scene import CAMERA_LOOK_AT

    a, b = server.connect(), server.connect()
    try:
        sa, sb = a.session, b.session
        assert sa.scene is not sb.scene
        for s in (sa, sb):
            # The nodes are added on the diagram's first frame, after the first analysis.
            a.wait_for(lambda s=s: "/diagram/ac/sg/rotor" in s.client.scene._handle_from_node_name,
                       what="the diagram's nodes in the client's scene")
            a.wait_for(lambda s=s: np.allclose(s.client.camera.look_at, CAMERA_LOOK_AT, atol=1e-3),
                       what="the camera aimed at the diagram")
        assert "/diagram/ac/sg/rotor" not in sa.client._viser_server.scene._handle_from_node_name
    finally:
        a.close()
        b.close()


def test_sessions_are_independent(server: Any) -> None:
    a, b = server.connect(), server.connect()
    try:
        a.settle()
        b.settle()
        a.set(a.controls.sliders["Pw"], 0.85)
        b.set(b.controls.sliders["Qw"], 0.13)
        a.click(a.controls.run_group, "Run")
        ra, rb = a.settle(), b.settle()
        assert isinstance(ra, pa.Analysis) and isinstance(rb, pa.Analysis)
        assert ra.inputs == pa.DashInputs(Pw=0.85) and rb.inputs == pa.DashInputs(Qw=0.13)
        _assert_bars_of(a, _analysis(Pw=0.85), ctl.Display())
        _assert_bars_of(b, _analysis(Qw=0.13), ctl.Display())
        a.wait_sim("Finished")
        assert "No simulation yet" in b.controls.run_status.content
        assert not b.session.model.runs
    finally:
        a.close()
        b.close()


def test_a_worker_error_is_a_notification_and_the_session_keeps_serving(client: Any) -> None:
    k = client.controls
    client.set(k.sim_model, "linear (small-signal)")        # cannot simulate a fault
    client.click(k.run_group, "Run")
    client.wait_sim("Simulation failed")
    assert "not a small disturbance" in k.run_status.content
    client.wait_for(lambda: any(t == "Simulation failed" for t, _ in client.notifications),
                    what="the error notification in the client")
    client.set(k.sliders["Pw"], 0.91)
    assert client.settle().inputs.Pw == pytest.approx(0.91)
    client.set(k.dist, pr.DISTURBANCES["paper_linear"])
    client.click(k.run_group, "Run")
    client.wait_sim("Finished")


def test_compare_all_runs_pss_lead_lag_and_neural_and_shows_applied_and_commanded_u(
        client: Any) -> None:
    k = client.controls
    client.click(k.preset, "heavy")                # Table 1: shipped pre-trained weights
    client.settle()
    client.click(k.run_group, "Compare all")
    client.wait_sim("Finished", timeout=120)
    runs = client.session.model.runs_copy()
    assert tuple(runs) == pr.CONTROLLER_KINDS
    assert runs["none"].status == "pole_slip" and runs["PSS"].spec.input == "Upss"
    md = client.views.metrics_md.content
    assert f"pole slip at t = {runs['none'].t[-1]:.1f} s" in md
    assert md.count("★") >= len(om.simulation.metrics.METRIC_LABELS) - 4
    # the u chart: applied (solid) and commanded (dashed) per controller, clearly named
    u = client.views.sim_plots["u"]
    names = [s_["label"] for s_ in u.series[1:]]
    ll = runs["lead-lag"]
    i = names.index(f"{ll.spec.label()} applied")
    assert names[i + 1] == f"{ll.spec.label()} commanded" and "dash" in u.series[i + 2]
    t = u.data[0]
    np.testing.assert_allclose(u.data[i + 1], np.interp(t, ll.t, ll.y["u"]), atol=1e-12)
    np.testing.assert_allclose(u.data[i + 2], np.interp(t, ll.t, ll.y["u_cmd"]), atol=1e-12)
    assert ll.metrics["time_at_limit_pct"] > 0          # M2 hits M_max at the heavy point
    assert np.max(np.abs(ll.y["u_cmd"] - ll.y["u"])) > 1e-3
    assert np.max(ll.y["u"]) <= om.headroom(client.session.model.valid.op, "M2")[1] + 1e-12
    _check_the_neural_learning_plots(client, runs["neural"])


def _check_the_neural_learning_plots(client: Any, run: pr.RunRecord) -> None:
    h = run.history
    t, err = client.views.learn_plots["e_id"].data
    k0 = int(np.flatnonzero(np.isfinite(h["omega_hat"]))[0])
    e = h["e_id"][k0:]
    ok = np.isfinite(e)
    # The plotted |Δω − Δω̂| is the error whose cost the controller recorded (½ err²).
    np.testing.assert_allclose(0.5 * (err[ok] * 1e-3) ** 2, e[ok], rtol=1e-6, atol=1e-18)
    np.testing.assert_allclose(t, h["t"][k0:])
    assert "Identifier error" in client.views.learn_md.content
    # the learning plots share the Simulation charts' time axis: 0 to where the runs end
    sim_x = client.views.sim_plots["delta"].scales["x"]["range"]
    assert sim_x[0] == 0.0 and sim_x[1] == max(r.t[-1] for r in client.session.model.runs_copy().values())
    for key, plot in client.views.learn_plots.items():
        assert plot.scales["x"]["range"] == sim_x, key


# ------------------------------------------------ results that read themselves (issue 12, 3)
_RAW = re.compile(r"delta\d|\bdelta\b|Phvdc|Qhvdc|Eq_prime|->|\bomega\b")
"""Internal signal keys and ASCII arrows that must not reach the page."""


def _shown_text(client: Any) -> list[str]:
    """Every piece of text the page shows: markdown, figure titles/axes/ticks/legends, charts."""
    v, k = client.views, client.controls
    out = [h.content for h in (v.modes_md, v.ranking_md, v.best_md, v.metrics_md, v.op_md,
                               v.learn_md, k.ctrl_md, k.pair_md, k.status, k.run_status)]
    for spec in v.figures().values():
        lay = spec["layout"]
        out.append(lay.get("title", {}).get("text", ""))
        out += [a.get("text", "") for a in lay.get("annotations", ())]
        for ax in (x for key, x in lay.items() if key.startswith(("xaxis", "yaxis"))):
            t = ax.get("title", "")
            out.append(t.get("text", "") if isinstance(t, dict) else str(t))
            out += [str(s) for s in ax.get("ticktext", ())]
        for tr in spec["data"]:
            out.append(str(tr.get("name", "")))
            out += [str(s) for key in ("x", "text", "hovertext") for s in (tr.get(key) or ())
                    if isinstance(s, str)]
            out.append(str(tr.get("hovertemplate", "")))
    for h in (k.ctrl_input, k.ctrl_output):
        out += [h.value, *h.options]
    for h in (*v.sim_plots.values(), *v.learn_plots.values()):
        out.append(h.title or "")
        out += [s.get("label", "") for s in h.series]
    return out


def test_the_page_shows_display_names_and_one_pair_notation(client: Any) -> None:
    k = client.controls
    client.set(k.ctrl_kind, "lead-lag")
    client.set(k.measure, "Residue |R| with the chosen pair")     # axis titles name the pair
    client.settle()
    client.click(k.best_pair)
    client.wait_for(lambda: "Best pair:" in k.pair_md.content, timeout=120, what="the pick")
    client.settle()
    client.click(k.run_group, "Run")
    client.wait_sim("Finished")
    spec = ctl.read_controller(k)
    assert spec.label().endswith(names.pair(spec.input, spec.output))
    bp = client.session.model.best_pair
    assert f"Best pair: {names.pair(bp.pick.input, bp.pick.output)}." in k.pair_md.content
    assert spec.label() in client.views.metrics_md.content
    assert "E'q" in client.views.modes_md.content + client.views.op_md.content
    texts = _shown_text(client)
    assert f"|R| with output {names.display(spec.output)}" in texts
    bad = [(t, m.group()) for t in texts for m in [_RAW.search(t)] if m]
    assert not bad, bad[:5]


def test_the_ranking_lists_every_pair_with_hvdc(client: Any) -> None:
    a = client.settle()
    assert isinstance(a, pa.Analysis)
    md = client.views.ranking_md.content
    pairs = a.ranking.pairs
    assert len(pairs) == 63
    rows = [line for line in md.splitlines() if re.match(r"\| \d+ \|", line)]
    assert len(rows) == len(pairs)
    for n, ((i, o), row) in enumerate(zip(pairs, rows, strict=True), 1):
        assert row.startswith(f"| {n} | {names.pair(i, o)} |"), row


def test_the_ranking_sorts_by_residue_and_by_input_on_request(client: Any) -> None:
    from owpp_dash import figures as fg

    a = client.settle()
    assert isinstance(a, pa.Analysis)
    r = a.ranking
    label = {v: k for k, v in fg.RANKING_SORTS.items()}
    client.set(client.views.ranking_sort, label["residue"])
    client.wait_for(lambda: client.views.ranking_md.content.splitlines()[2].startswith(
        f"| {int(np.nanargmax(r.residue_abs)) + 1} |"), what="the residue order")
    rows = [line for line in client.views.ranking_md.content.splitlines()
            if re.match(r"\| \d+ \|", line)]
    shown = [float(row.split("|")[4]) for row in rows]      # the |R| column, as printed
    assert len(rows) == 63 and shown == sorted(shown, reverse=True)
    client.set(client.views.ranking_sort, label["input"])
    client.wait_for(lambda: "| M1 → " in client.views.ranking_md.content.splitlines()[2],
                    what="the input order")
    rows = [line for line in client.views.ranking_md.content.splitlines()
            if re.match(r"\| \d+ \|", line)]
    firsts = [row.split("|")[2].split("→")[0].strip() for row in rows]
    groups = [k for n, k in enumerate(firsts) if n == 0 or firsts[n - 1] != k]
    assert len(groups) == len(set(firsts)) == 7            # each input in one block
    ranks = [int(row.split("|")[1]) for row in rows[:9]]
    assert ranks == sorted(ranks)                            # ranked order inside a block


def test_a_run_that_slips_a_pole_ends_the_charts_where_its_data_ends(client: Any) -> None:
    k = client.controls
    client.click(k.preset, "heavy")
    client.set(k.ctrl_kind, "none")
    client.settle()
    client.click(k.run_group, "Run")
    client.wait_sim("Finished")
    rec = client.session.model.runs_copy()["none"]
    t_end = float(k.t_end.value)
    assert rec.status == "pole_slip" and rec.t[-1] < 0.9 * t_end
    for key, h in client.views.sim_plots.items():
        lo, hi = h.scales["x"]["range"]
        assert (lo, hi) == (0.0, pytest.approx(float(rec.t[-1]), rel=1e-12)), key
        assert h.data[0][-1] == pytest.approx(float(rec.t[-1]), rel=1e-12), key


def test_simulation_plots_are_marked_stale_when_the_point_moves_on(client: Any) -> None:
    k = client.controls
    client.set(k.t_end, "5")
    client.settle()
    client.click(k.run_group, "Run")
    client.wait_sim("Finished")
    plots = {**client.views.sim_plots, **{f"learn {n}": h for n, h in
                                          client.views.learn_plots.items()}}
    assert not any("STALE" in (h.title or "") for h in plots.values())
    assert "STALE" not in client.views.metrics_md.content
    before = pa.DashInputs()
    client.set(k.sliders["Pw"], 0.8)
    client.settle()
    for key, h in plots.items():
        assert h.title.endswith(f" — STALE: computed at {before.describe()}"), key
    md = client.views.metrics_md.content
    assert f"STALE: computed at {before.describe()}; changed since: Pw {before.Pw:.4g} → 0.8" in md
    titles = [h.title for h in plots.values()]
    client.set(k.sliders["Pw"], 0.7)                    # moving on: titles stay, the note follows
    client.settle()
    assert [h.title for h in plots.values()] == titles
    assert f"Pw {before.Pw:.4g} → 0.7" in client.views.metrics_md.content
    client.click(k.run_group, "Run")
    client.wait_sim("Finished")
    client.wait_for(lambda: not any("STALE" in (h.title or "") for h in plots.values()),
                    what="the STALE marker to go")
    assert "STALE" not in client.views.metrics_md.content


# ----------------------------------------------------------------- typed numbers, messages, hints
_FORBIDDEN = ("Error", "simulate_linear", "internal check", "Traceback")


def _shown_texts(c: Any) -> list[str]:
    """Every text of the control panel that can carry a message, and the notifications."""
    k = c.controls
    texts = [k.status.content, k.run_status.content, k.pair_md.content, k.ctrl_md.content,
             k.feasible_md.content, *(f.message.content for f in k.numbers.values())]
    return [t for t in texts if t] + [f"{t}: {b}" for t, b in c.notifications]


def test_typed_1e9_in_ka_is_refused_with_a_sentence_and_nothing_is_recomputed(
        client: Any) -> None:
    k = client.controls
    before_bars = client.bars()[1]
    count = client.session.model.analysis_count
    client.set(k.KA, "1e9")
    client.settle()
    f = k.numbers["KA"]
    client.wait_for(lambda: f.message.visible, what="the refusal under the field")
    text = f.message.content
    assert "KA exciter gain" in text and "“1e9”" in text and "0 ≤ KA ≤ 1000 pu" in text
    assert "The last valid value, 140 pu, stays in force." in text
    assert k.KA.value == "1e9"                            # the box keeps what was typed
    assert ctl.read_inputs(k).KA == 140.0
    assert client.session.model.analysis_count == count   # no analysis with another value
    assert client.session.model.snapshot().request.inputs.KA == 140.0
    np.testing.assert_array_equal(client.bars()[1], before_bars)
    client.set(k.KA, "120")                               # a valid text: message gone, analysed
    r = client.settle()
    assert r.inputs.KA == 120.0 and not f.message.visible and f.message.content == ""


def test_typed_1e_minus_3_in_x3_is_read_as_0_001(client: Any) -> None:
    k = client.controls
    client.set(k.X3, "1e-3")
    r = client.settle()
    assert isinstance(r, pa.Analysis) and r.inputs.X3 == 0.001 and r.params.X3 == 0.001
    _assert_bars_of(client, _analysis(X3=0.001), ctl.Display())
    assert not k.numbers["X3"].message.visible
    client.set(k.X3, "1,2")
    client.settle()
    assert "use a point as the decimal separator (1.2)" in k.numbers["X3"].message.content
    assert ctl.read_inputs(k).X3 == 0.001


def test_ka_zero_is_manual_excitation_and_a_fault_on_the_linear_model_is_a_sentence(
        client: Any) -> None:
    from owpp_dash.content import messages as msg
    k = client.controls
    client.set(k.KA, "0")
    r = client.settle()
    assert isinstance(r, pa.Analysis) and r.params.KA == 0.0
    zeta = r.modes.damping[r.modes.em_index]
    assert "EM mode" in k.status.content and f"ζ = {zeta * 100:.2f} %" in k.status.content
    client.set(k.KA, "140")
    client.set(k.sim_model, "linear (small-signal)")
    client.set(k.dist, pr.DISTURBANCES["fault"])
    client.settle()
    client.click(k.run_group, "Run")
    client.wait_sim("Simulation failed")
    client.wait_for(lambda: any(msg.LINEAR_FAULT in b for _, b in client.notifications),
                    what="the notification")
    assert msg.LINEAR_FAULT in k.run_status.content
    for text in _shown_texts(client):
        assert not any(w in text for w in _FORBIDDEN), text
        assert msg.is_for_a_person(text), text


def test_the_exciter_ceiling_holds_efd_in_a_fault_run_and_its_chart_draws_the_limits(
        client: Any) -> None:
    k = client.controls
    lo, hi = om.model.options.EXCITER_CEILING_EXAMPLE
    client.set(k.ceiling, True)
    client.set(k.ctrl_kind, "lead-lag")
    client.set(k.dist, pr.DISTURBANCES["fault"])
    r = client.settle()
    assert isinstance(r, pa.Analysis) and (r.options.Efd_min, r.options.Efd_max) == (lo, hi)
    client.click(k.run_group, "Run")
    client.wait_sim("Finished")
    rec = client.session.model.runs_copy()["lead-lag"]
    assert rec.status == "ok"
    assert lo <= rec.y["Efd"].min() and rec.y["Efd"].max() == hi        # the fault reaches it
    h = client.views.sim_plots["Efd"]
    n_kinds = len(pr.CONTROLLER_KINDS)
    assert [s["show"] for s in h.series[1 + n_kinds:]] == [True, True]
    np.testing.assert_array_equal(h.data[1 + n_kinds], hi)
    np.testing.assert_array_equal(h.data[2 + n_kinds], lo)
    col = 1 + pr.CONTROLLER_KINDS.index("lead-lag")
    assert np.nanmax(h.data[col]) <= hi
    md = client.views.metrics_md.content
    assert om.simulation.metrics.METRIC_LABELS["time_at_exciter_limit_s"][0] in md
    assert rec.metrics["time_at_exciter_limit_s"] > 0.0
    client.set(k.ceiling, False)
    client.settle()


def test_the_feasibility_line_follows_pw_and_the_hints_name_the_dead_inputs(
        client: Any) -> None:
    from owpp_dash.controls import input_hints as ih
    k = client.controls
    client.wait_for(lambda: "P 0–0.5 ·" in k.feasible_md.content, what="the first line")
    lines = []
    for pw in (0.3, 1.2, 0.6):                            # 1.2: no operating point at P = 0.4
        client.set(k.sliders["Pw"], pw)
        r = client.settle()
        assert isinstance(r, pa.Infeasible) is (pw == 1.2)
        sets = ih.feasibility(r.inputs)
        assert k.feasible_md.content == ih.feasibility_line(sets)
        assert k.sliders["P"].hint == ih.slider_hints(sets)["P"]
        lines.append(k.feasible_md.content)
    assert len(set(lines)) == 3 and "P 0–0.5 ·" not in lines[0]    # it moved with Pw
    assert "P not here" in lines[1]
    client.set(k.ctrl_input, "M1")
    a = client.settle()
    assert "**M1 has no effect on the EM mode here**" in k.ctrl_md.content
    assert k.ctrl_input.hint == ih.input_hint(a)


def test_every_message_of_a_random_session_is_a_sentence_for_a_person(server: Any) -> None:
    from owpp_dash.content import messages as msg
    rng = random.Random(12)
    c = server.connect()
    try:
        c.settle()
        k = c.controls
        odd = ["1e9", "0", "-1", "abc", "1,2", "", "nan", "inf", "1e-3", "0.5", "5", "300",
               "−0.2", " 7 ", "1e999"]
        seen: set[str] = set()
        for _ in range(150):
            what = rng.choice(["number", "number", "slider", "dropdown", "run", "best"])
            if what == "number":
                c.send(k.numbers[rng.choice(list(k.numbers))].handle, rng.choice(odd))
            elif what == "slider":
                name, (_l, lo, hi, _s, _h) = rng.choice(list(ctl.SLIDERS.items()))
                c.send(k.sliders[name], float(rng.choice([lo, hi, (lo + hi) / 2])))
            elif what == "dropdown":
                h, opts = rng.choice([(k.dist, list(pr.DISTURBANCES.values())),
                                      (k.sim_model, list(ctl.SIM_MODELS)),
                                      (k.ctrl_kind, ["none", "PSS", "lead-lag"]),
                                      (k.ctrl_input, list(k.ctrl_input.options)),
                                      (k.hvdc, [True, False])])
                c.send(h, rng.choice(opts))
            elif what == "run":
                c.click(k.run_group, "Run")
            else:
                c.click(k.best_pair)
            seen.update(_shown_texts(c))
        c.click(k.run_group, "Stop")
        c.settle(timeout=120)
        seen.update(_shown_texts(c))
        assert len(seen) > 10 and any("stays in force" in t for t in seen)
        for text in seen:
            assert not any(w in text for w in _FORBIDDEN), text
            assert msg.is_for_a_person(text), text
    finally:
        c.close()


def test_the_diagram_is_drawn_only_where_it_has_room(client: Any) -> None:
    """Hidden in the narrow gap between the panels (its labels would pile up), shown when
    *Large 3D diagram* (or a wide window) gives the 3D viewport room."""
    from types import SimpleNamespace

    from owpp_dash.scene.diagram_layout import DIAGRAM_MIN_PX

    s = client.session
    client.wait_for(lambda: s.scene.built, what="the diagram to be built")

    def report(width: int) -> None:
        s._on_camera(SimpleNamespace(image_width=width, image_height=720,
                                     position=(0.0, 0.0, 0.0)))

    report(152)                                    # 1280×720 with both panels docked
    assert s.scene.visible is False
    report(DIAGRAM_MIN_PX + 236)                   # the results panel folded away
    assert s.scene.visible is True
    report(DIAGRAM_MIN_PX - 1)
    assert s.scene.visible is False


def test_a_model_failure_inside_best_pair_is_a_sentence_and_a_logged_warning(
        client: Any, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    """owpp_model.best_pair raised "math domain error" at KA = 60 with the fast DC link in the
    network frame (a model bug, reported); whatever the model raises, the page says so."""
    def broken(*_a: Any, **_k: Any) -> Any:
        raise ValueError("math domain error")

    monkeypatch.setattr(om, "best_pair", broken)
    with caplog.at_level(logging.WARNING):
        client.click(client.controls.best_pair)
        client.wait_for(lambda: "failed unexpectedly" in client.controls.pair_md.content,
                        what="the sentence under Best pair")
        client.wait_for(lambda: any(t == "No best pair" for t, _ in client.notifications),
                        what="the notification")
    assert "the details are in the server log" in client.controls.pair_md.content
    assert "math domain error" not in client.controls.pair_md.content
    logged = [r for r in caplog.records if "math domain error" in r.getMessage()]
    assert logged and logged[0].levelno == logging.WARNING and logged[0].exc_info is not None
    assert not [r for r in caplog.records if r.levelno >= logging.ERROR]
