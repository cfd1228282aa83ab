"""Export of the current results: CSV, JSON and offline HTML figures in one zip."""

from __future__ import annotations

import csv
import dataclasses
import html
import io
import json
import re
import zipfile
from typing import Any

import numpy as np
import pytest

from owpp_dash import figures as fg
from owpp_dash.export import bundle as export
from owpp_dash.export import html as export_html
from owpp_dash.export import runs as export_runs
from owpp_dash.export import zipwrite
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import run_info
from owpp_dash.pipeline import runs as pr
from owpp_dash.views import metrics_view as mv
from owpp_dash.views.panel import SIM_SIGNALS, SIM_UNITS
from owpp_model.simulation import scenarios as oms


@pytest.fixture(scope="module")
def analysis() -> pa.Analysis:
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    return a


def _record(a: pa.Analysis, spec: pr.ControllerSpec, dist: pr.DisturbanceSpec) -> pr.RunRecord:
    """A run as the dashboard's simulation job records it (parameters before the run)."""
    ctrl = pr.make_controller(spec, a)
    params = run_info.controller_parameters(spec, ctrl)
    res = pr.run_simulation(a, dist, ctrl)
    hist = dict(ctrl.history) if spec.kind == "neural" else {}
    return pr.RunRecord(spec, res.t, res.y, res.status, res.message, dict(res.metrics), hist,
                        params)


STEP = pr.DisturbanceSpec(preset="step_Pm")
LL = pr.ControllerSpec(kind="lead-lag")
PSS = pr.ControllerSpec(kind="PSS", input="Upss", output="omega")


@pytest.fixture(scope="module")
def runs(analysis: pa.Analysis) -> dict[str, pr.RunRecord]:
    return {"none": _record(analysis, pr.ControllerSpec(), STEP),
            "PSS": _record(analysis, PSS, STEP), "lead-lag": _record(analysis, LL, STEP)}


def _rows(text: str) -> list[list[str]]:
    """A CSV without its ``#`` comment lines."""
    return list(csv.reader(io.StringIO("".join(
        line for line in io.StringIO(text) if not line.startswith("#")))))


def _zip(data: bytes) -> zipfile.ZipFile:
    z = zipfile.ZipFile(io.BytesIO(data))
    assert z.testzip() is None          # every member's CRC-32 checks
    return z


def test_bundle_holds_every_result(analysis: pa.Analysis, runs: dict[str, pr.RunRecord]) -> None:
    sw = pa.sweep(analysis.inputs, "Pw", np.linspace(0.2, 1.5, 7))
    spec = fg.measure_bars(analysis.measures.inputs, analysis.measures.controllability,
                           title="c", y_title="σ")
    data = export.bundle(analysis, {"var": "Pw", **sw}, runs, {"controllability": spec},
                         disturbance=STEP, runs_inputs=analysis.inputs)
    z = _zip(data)
    names = set(z.namelist())
    assert {"settings.json", "analysis.json", "modes.csv", "measures_inputs.csv",
            "measures_outputs.csv", "ranking.csv", "sweep.csv", "runs.csv", "runs.json",
            "figures.html"} <= names
    js = json.loads(z.read("analysis.json"))
    assert js["settings"]["Pw"] == analysis.inputs.Pw
    np.testing.assert_allclose(js["measures"]["controllability"],
                               analysis.measures.controllability)
    assert js["modes"]["em_index"] == analysis.modes.em_index
    rows = _rows(z.read("measures_inputs.csv").decode())
    assert rows[0][:3] == ["input", "pbh_sigma_min (-)", "ctrl_geom (-)"]
    assert [r[0] for r in rows[1:]] == list(analysis.measures.inputs)
    assert float(rows[1 + analysis.measures.inputs.index("M2")][1]) == pytest.approx(
        analysis.measures.controllability[analysis.measures.inputs.index("M2")])
    run_rows = _rows(z.read("runs.csv").decode())
    assert len(run_rows) == 1 + sum(r.t.size for r in runs.values())
    assert run_rows[0][:4] == ["run", "t (s)", "delta (deg)", "omega (pu)"]
    sweep_rows = _rows(z.read("sweep.csv").decode())
    assert len(sweep_rows) == 8 and sweep_rows[0][0] == "Pw (pu)"
    assert [int(r[1]) for r in sweep_rows[1:]] == [int(v) for v in sw["feasible"]]
    meta = json.loads(z.read("runs.json"))
    assert meta["lead-lag M2 → δ"]["status"] == "ok"
    html_text = z.read("figures.html").decode()
    assert "Plotly.newPlot" in html_text and "<script src" not in html_text
    assert export_html.plotly_js() in html_text       # plotly.js embedded: opens offline


_LABEL_COLUMNS = {"run", "input", "output", "rank", "infeasible_reason"}


def test_every_csv_column_header_carries_its_unit(analysis: pa.Analysis,
                                                  runs: dict[str, pr.RunRecord]) -> None:
    sw = pa.sweep(analysis.inputs, "Qw", np.linspace(-0.2, 0.4, 3))
    z = _zip(export.bundle(analysis, {"var": "Qw", **sw}, runs, {}))
    csvs = [n for n in z.namelist() if n.endswith(".csv")]
    assert len(csvs) == 6
    for name in csvs:
        head = _rows(z.read(name).decode())[0]
        bare = [h for h in head if h not in _LABEL_COLUMNS and not re.fullmatch(r".+ \(.+\)", h)]
        assert not bare, f"{name}: columns without a unit: {bare}"


def test_runs_csv_is_in_the_pages_units_rounded_as_it_says(runs: dict[str, pr.RunRecord]) -> None:
    text = export_runs.runs_csv(runs)
    assert f"rounded to {export_runs.SIG_DIGITS} significant digits" in text
    rows = _rows(text)
    head = rows[0]
    # the page's one definition of display units and conversions (views.SIM_SIGNALS / SIM_UNITS)
    for key in ("delta", "omega", "Pe", "Vdc"):
        col = head.index(f"{key} ({SIM_UNITS[key]})")
        for r in runs.values():
            got = np.array([float(x[col]) for x in rows[1:] if x[0] == r.spec.label()])
            want = SIM_SIGNALS[key][1](r.y)
            np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-12 * np.max(np.abs(want)))
    assert "delta (deg)" in head and "Vt (pu)" in head and "u (pu)" in head
    ll = runs["lead-lag"]
    t = np.array([float(x[1]) for x in rows[1:] if x[0] == ll.spec.label()])
    np.testing.assert_allclose(t, ll.t, atol=1e-9)
    assert f"# {ll.spec.label()}: all {ll.t.size} samples." in text


def test_a_long_run_is_decimated_and_the_file_says_so(analysis: pa.Analysis) -> None:
    # The largest run the page can ask for is bounded by the decimation, not by t_end.
    long = pr.DisturbanceSpec(preset="custom", dPm=0.05, fault_location="none", t_end=60.0)
    rec = _record(analysis, LL, long)
    assert rec.status == "ok" and rec.t.size == 6001
    text = export_runs.runs_csv({"lead-lag": rec})
    rows = _rows(text)[1:]
    assert len(rows) <= export_runs.MAX_SAMPLES
    idx, step = export_runs.keep_index(rec.t.size)
    assert step > 1 and len(rows) == idx.size
    assert (f"# {rec.spec.label()}: DECIMATED, {idx.size} of {rec.t.size} samples kept "
            f"(one in {step}") in text
    t = np.array([float(r[1]) for r in rows])
    np.testing.assert_allclose(t, rec.t[idx], atol=1e-9)
    assert t[0] == 0.0 and t[-1] == pytest.approx(60.0)           # first and last kept
    meta = json.loads(export_runs.runs_json({"lead-lag": rec}))[rec.spec.label()]
    assert (meta["samples"], meta["samples_exported"]) == (rec.t.size, idx.size)
    figs = export_runs.simulation_figures({"lead-lag": rec})
    assert all(len(f["data"][0]["x"]) == idx.size for f in figs.values())
    # four runs ten times as long: the zip stays as small (the bound is MAX_SAMPLES, not t_end)
    n = 10 * rec.t.size
    huge = dataclasses.replace(rec, t=np.linspace(0.0, 600.0, n),
                               y={k: np.resize(v, n) for k, v in rec.y.items()})
    four = {k: dataclasses.replace(huge, spec=dataclasses.replace(LL, kind=k))
            for k in pr.CONTROLLER_KINDS}
    data = export.bundle(analysis, None, four, {})
    assert len(data) < 6_000_000


def test_keep_index_keeps_the_ends_and_at_most_the_bound() -> None:
    for n in (0, 1, 2, 5, 4001, 4002, 12001, 30001, 99999):
        idx, step = export_runs.keep_index(n, 4001)
        assert idx.size <= 4001 and (n == 0 or (idx[0] == 0 and idx[-1] == n - 1))
        assert np.all(np.diff(idx) > 0) and (step == 1) == (n <= 4001)
    with pytest.raises(ValueError, match="at least 2"):
        export_runs.keep_index(10, 1)


def test_settings_json_holds_the_disturbance_and_every_controllers_parameters(
        analysis: pa.Analysis, runs: dict[str, pr.RunRecord]) -> None:
    dist = pr.DisturbanceSpec(preset="custom", dPm=0.03, fault_location="pcc", fault_t=2.0,
                              fault_cycles=5.0, t_end=12.0)
    data = export.bundle(analysis, None, runs, {}, disturbance=dist,
                         runs_inputs=analysis.inputs)
    s = json.loads(_zip(data).read("settings.json"))
    assert s["share"] is None
    assert s["analysis_inputs"] == dataclasses.asdict(analysis.inputs)
    sims = s["simulations"]
    assert sims["inputs"] == dataclasses.asdict(analysis.inputs)
    d = sims["disturbance"]
    sc = pr.make_scenario(dist)
    assert (d["model"], d["t_end_s"], d["dt_s"]) == ("nonlinear", 12.0, sc.dt)
    step, fault = d["events"]
    assert step == {"type": "step", "t_s": 0.0, "input": "Pm", "value": 0.03, "unit": "pu"}
    f0 = analysis.params.f0
    assert fault["location"] == "pcc" and fault["t_s"] == 2.0 and fault["cycles"] == 5.0
    assert fault["duration_s"] == pytest.approx(5.0 / f0)
    assert fault["cleared_at_s"] == pytest.approx(2.0 + 5.0 / f0)
    ll = pr.make_controller(LL, analysis)
    p = sims["controllers"][LL.label()]
    assert p["gain_K"] == pytest.approx(ll.K) and p["gain_unit"] == "pu/rad"
    assert p["stages_T1_T2_s"] == [list(st) for st in ll.stage_list]
    assert (p["washout_Tw_s"], p["u_min"], p["u_max"]) == (ll.Tw, ll.u_min, ll.u_max)
    assert p["pair"] == "M2 → δ" and p["design"]["zeta_min"] == pytest.approx(
        ll.design["zeta_min"])
    assert sims["controllers"][PSS.label()]["input"] == "Upss"
    assert json.loads(_zip(data).read("runs.json"))[LL.label()]["parameters"] == p


def test_a_preset_disturbance_reports_its_own_simulated_time(analysis: pa.Analysis) -> None:
    d = run_info.disturbance_dict(pr.DisturbanceSpec(t_end=99.0), analysis.params.f0)
    sc = oms.paper_nonlinear_heavy()
    assert d["t_end_s"] == sc.t_end != 99.0
    assert [e["t_s"] for e in d["events"]] == [e.t for e in sc.events]


def test_the_neural_controllers_parameters_name_its_structure_rates_and_weights(
        analysis: pa.Analysis) -> None:
    from owpp_model.controllers.pretrain import SHIPPED_DIR, plant_problem, pretrain_key

    spec = pr.ControllerSpec(kind="neural")
    ctrl = pr.make_controller(spec, analysis)
    p = run_info.controller_parameters(spec, ctrl)
    cfg, opts = ctrl.config(), ctrl.options()
    st = p["structure"]
    assert (st["identifier"]["past_omega_n"], st["identifier"]["past_u_m"],
            st["identifier"]["hidden_tanh"]) == (cfg["n"], cfg["m"], cfg["id_hidden"])
    assert (st["controller"]["past_y_n_y"], st["controller"]["past_u_n_u"]) == (cfg["n_y"],
                                                                                  cfg["n_u"])
    assert (p["learning"]["eta_id"], p["learning"]["eta_co"]) == (opts["eta_id"],
                                                                  opts["eta_co"])
    pre = p["pretraining"]
    key, _ = pretrain_key(plant_problem(analysis.params, analysis.op))
    assert pre["key"] == key
    assert pre["source"] == "shipped" and (SHIPPED_DIR / pre["file"]).is_file()
    assert len(p["start_weights_sha256"]) == 64
    # the digest is of the weights it starts from: learning changes them
    pr.run_simulation(analysis, STEP, ctrl)
    assert run_info.controller_parameters(spec, ctrl)["start_weights_sha256"] != (
        p["start_weights_sha256"])


def test_the_share_link_goes_into_the_json_and_the_page(analysis: pa.Analysis,
                                                        runs: dict[str, pr.RunRecord]) -> None:
    q = "Pw=0.9&Qw=0.1&ctrl=lead-lag"
    z = _zip(export.bundle(analysis, None, runs, {}, share_query=q,
                           base_url="http://127.0.0.1:8803/"))
    share = json.loads(z.read("settings.json"))["share"]
    assert share["query"] == q and share["url"] == "http://127.0.0.1:8803/?" + q
    page = z.read("figures.html").decode()
    assert f"href='{html.escape(share['url'])}'" in page
    assert export_html.share_url(q, None) == "?" + q
    assert export_html.share_url("?" + q, "http://h/?lang=en") == "http://h/?lang=en&" + q
    assert "Shareable link" not in _zip(export.bundle(analysis, None, runs, {})).read(
        "figures.html").decode()


def _cells(page: str, row: str) -> list[str]:
    m = re.search(r"<tr><td>" + re.escape(html.escape(row)) + r"</td>(.*?)</tr>", page)
    assert m, f"no row {row!r}"
    return re.findall(r"<td[^>]*>(.*?)</td>", m.group(1))


def test_figures_html_opens_with_the_settings_and_the_metrics_table(
        analysis: pa.Analysis, runs: dict[str, pr.RunRecord]) -> None:
    page = _zip(export.bundle(analysis, None, runs, {}, disturbance=STEP,
                              runs_inputs=analysis.inputs)).read("figures.html").decode()
    body = page[page.index("<body>"):]
    first_figure = body.index("Plotly.newPlot")
    for heading in ("Operating point and model options", "Disturbance", "Controllers",
                    "Metrics of the finished runs"):
        assert -1 < body.index(heading) < first_figure, heading
    assert _cells(body, "Pw") == [f"{analysis.inputs.Pw:.6g}", "pu"]
    labels = [r.spec.label() for r in runs.values()]
    assert _cells(body, "gain_K")[labels.index(LL.label())] == f"{runs['lead-lag'].controller['gain_K']:.6g}"
    assert _cells(body, "washout_Tw_s")[labels.index(PSS.label())] == (
        f"{runs['PSS'].controller['washout_Tw_s']:.6g}")
    md = mv.metrics_data(runs)
    assert md is not None
    assert _cells(body, "status") == [html.escape(s) for s in md.status]
    for name, what, cells, marks in md.rows:
        shown = _cells(body, f"{name} ({what})")
        assert shown == [html.escape(c) + (" ★" if m else "") for c, m in zip(cells, marks,
                                                                             strict=True)]
    assert any(any(m) for *_x, m in md.rows)      # some row has a best run
    for key in (*SIM_SIGNALS, "u_cmd"):
        assert f"<h3>simulation {key}</h3>" in body


def test_figures_html_in_the_zip_is_exactly_the_page(analysis: pa.Analysis,
                                                     runs: dict[str, pr.RunRecord]) -> None:
    """The zip splices plotly.js compressed once per process; the file is the whole page."""
    specs = {"c": fg.measure_bars(analysis.measures.inputs, analysis.measures.controllability,
                                  title="c", y_title="σ")}
    z = _zip(export.bundle(analysis, None, {}, specs))
    head = export_html.header_html(inputs=dataclasses.asdict(analysis.inputs))
    assert z.read("figures.html").decode() == export_html.figures_html(specs, header=head)
    assert export_html.plotly_part() is export_html.plotly_part()       # cached


def test_nothing_to_export_is_an_error() -> None:
    with pytest.raises(ValueError, match="nothing to export"):
        export.bundle(None, None, {}, {})


def test_json_is_strict(analysis: pa.Analysis, runs: dict[str, pr.RunRecord]) -> None:
    # NaN never leaks into the JSON (it is not valid JSON).
    text = json.dumps(export.analysis_dict(analysis), allow_nan=False)
    assert "NaN" not in text
    json.loads(export_runs.runs_json(runs))
    json.dumps(export.settings_dict(analysis, runs, disturbance=STEP), allow_nan=False)


def test_measures_csv_rejects_unknown_side(analysis: pa.Analysis) -> None:
    with pytest.raises(ValueError):
        export.measures_csv(analysis, "both")


@pytest.mark.parametrize("parts", [
    [b"abc"], [b""], [], [b"x" * 70_000, b"", b"tail"],
    [b"<head>", "DEFLATED", b"<tail>" * 1000], ["DEFLATED", "DEFLATED"],
])
def test_zip_writer_members_read_back_with_zipfile(parts: list[Any]) -> None:
    rng = np.random.default_rng(0)
    shared = zipwrite.deflated(bytes(rng.integers(0, 40, 300_000, dtype=np.uint8)))
    real = [shared if p == "DEFLATED" else p for p in parts]
    w = zipwrite.ZipWriter()
    w.add_parts("m.html", real)
    w.add("résumé.txt", "ünïcode")
    w.add("empty", b"")
    z = _zip(w.getvalue())
    want = b"".join(p.raw if isinstance(p, zipwrite.Deflated) else p for p in real)
    assert z.read("m.html") == want
    assert z.read("résumé.txt").decode() == "ünïcode" and z.read("empty") == b""
    assert [i.compress_type for i in z.infolist()] == [zipfile.ZIP_DEFLATED] * 3


def test_zip_writer_refuses_a_member_twice() -> None:
    w = zipwrite.ZipWriter()
    w.add("a", b"1")
    with pytest.raises(ValueError, match="already has a member 'a'"):
        w.add("a", b"2")
    with pytest.raises(ValueError, match="level must be 0-9, got 10"):
        zipwrite.ZipWriter(10)


def test_the_warm_up_leaves_plotly_compressed_for_the_first_export() -> None:
    export.warm_up().join(60.0)
    part = export_html.plotly_part()
    assert part.raw == export_html.plotly_js().encode()
