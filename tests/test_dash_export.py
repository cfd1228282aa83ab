"""Export of the current results: CSV, JSON and offline HTML figures in one zip."""

from __future__ import annotations

import csv
import io
import json
import zipfile

import numpy as np
import pytest

from owpp_dash import export
from owpp_dash import figures as fg
from owpp_dash import pipeline as pl


@pytest.fixture(scope="module")
def analysis() -> pl.Analysis:
    a = pl.analyse(pl.DashInputs())
    assert isinstance(a, pl.Analysis)
    return a


def _run(a: pl.Analysis) -> dict[str, pl.RunRecord]:
    spec = pl.ControllerSpec(kind="lead-lag")
    res = pl.run_simulation(a, pl.DisturbanceSpec(preset="step_Pm"), pl.make_controller(spec, a))
    return {"lead-lag": pl.RunRecord(spec, res.t, res.y, res.status, res.message,
                                     res.metrics, {})}


def test_bundle_holds_every_result(analysis: pl.Analysis) -> None:
    runs = _run(analysis)
    sw = pl.sweep(analysis.inputs, "Pw", np.linspace(0.2, 1.5, 7))
    spec = fg.measure_bars(analysis.measures.inputs, analysis.measures.controllability,
                           title="c", y_title="σ")
    data = export.bundle(analysis, {"var": "Pw", **sw}, runs, {"controllability": spec})
    z = zipfile.ZipFile(io.BytesIO(data))
    names = set(z.namelist())
    assert {"analysis.json", "modes.csv", "measures_inputs.csv", "measures_outputs.csv",
            "ranking.csv", "sweep.csv", "runs.csv", "runs.json", "figures.html"} <= names
    js = json.loads(z.read("analysis.json"))
    assert js["settings"]["Pw"] == analysis.inputs.Pw
    np.testing.assert_allclose(js["measures"]["controllability"],
                               analysis.measures.controllability)
    assert js["modes"]["em_index"] == analysis.modes.em_index
    rows = list(csv.reader(io.StringIO(z.read("measures_inputs.csv").decode())))
    assert rows[0][:3] == ["input", "pbh_sigma_min", "ctrl_geom"]
    assert [r[0] for r in rows[1:]] == list(analysis.measures.inputs)
    assert float(rows[1 + analysis.measures.inputs.index("M2")][1]) == pytest.approx(
        analysis.measures.controllability[analysis.measures.inputs.index("M2")])
    run_rows = list(csv.reader(io.StringIO(z.read("runs.csv").decode())))
    assert len(run_rows) == 1 + runs["lead-lag"].t.size
    assert run_rows[0][:2] == ["run", "t_s"]
    sweep_rows = list(csv.reader(io.StringIO(z.read("sweep.csv").decode())))
    assert len(sweep_rows) == 8
    feasible_col = [int(r[1]) for r in sweep_rows[1:]]
    assert feasible_col == [int(v) for v in sw["feasible"]]
    meta = json.loads(z.read("runs.json"))
    assert meta["lead-lag M2 → δ"]["status"] == "ok"
    html = z.read("figures.html").decode()
    assert "Plotly.newPlot" in html and "<script src" not in html
    assert len(html) > 1_000_000          # plotly.js embedded: opens offline


def test_nothing_to_export_is_an_error() -> None:
    with pytest.raises(ValueError, match="nothing to export"):
        export.bundle(None, None, {}, {})


def test_json_is_strict(analysis: pl.Analysis) -> None:
    # NaN never leaks into the JSON (it is not valid JSON).
    text = json.dumps(export.analysis_dict(analysis), allow_nan=False)
    assert "NaN" not in text


def test_measures_csv_rejects_unknown_side(analysis: pl.Analysis) -> None:
    with pytest.raises(ValueError):
        export.measures_csv(analysis, "both")
