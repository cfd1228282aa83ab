"""The exported ``figures.html`` in a real browser: offline, every figure drawn, the settings
and the metrics table above them, the traces in the page's units."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from owpp_dash.export import bundle as export
from owpp_dash.export import runs as export_runs
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import run_info
from owpp_dash.pipeline import runs as pr
from owpp_dash.views.panel import SIM_SIGNALS

pytestmark = pytest.mark.browser

DRAWN_JS = """() => [...document.querySelectorAll('.js-plotly-plot')].map(e => ({
    title: e.layout.title ? e.layout.title.text : '',
    traces: (e._fullData || []).map(t => ({name: t.name, x: t.x, y: t.y})),
    svg: e.querySelectorAll('.main-svg').length}))"""


def _runs(a: pa.Analysis) -> dict[str, pr.RunRecord]:
    dist = pr.DisturbanceSpec(preset="step_Pm")
    out = {}
    for spec in (pr.ControllerSpec(), pr.ControllerSpec(kind="lead-lag")):
        ctrl = pr.make_controller(spec, a)
        params = run_info.controller_parameters(spec, ctrl)
        res = pr.run_simulation(a, dist, ctrl)
        out[spec.kind] = pr.RunRecord(spec, res.t, res.y, res.status, res.message,
                                      dict(res.metrics), {}, params)
    return out


def test_the_exported_page_draws_offline_with_settings_and_metrics_first(
        browser: Any, tmp_path: Path) -> None:
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    runs = _runs(a)
    data = export.bundle(a, None, runs, {}, disturbance=pr.DisturbanceSpec(preset="step_Pm"),
                         runs_inputs=a.inputs)
    zipfile.ZipFile(io.BytesIO(data)).extractall(tmp_path)
    page = browser.new_page(viewport={"width": 1100, "height": 1400})
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto((tmp_path / "figures.html").as_uri())
        n = len(export_runs.simulation_figures(runs))
        page.wait_for_function(f"() => [...document.querySelectorAll('.js-plotly-plot')]"
                               f".filter(e => e._fullData).length >= {n}", timeout=60_000)
        drawn = page.evaluate(DRAWN_JS)
        text = page.inner_text("body")
        top = page.evaluate("() => document.querySelector('.js-plotly-plot')"
                            ".getBoundingClientRect().top + window.scrollY")
        metrics_y = page.evaluate("() => [...document.querySelectorAll('h2')]"
                                  ".find(h => h.textContent.startsWith('Metrics'))"
                                  ".getBoundingClientRect().top + window.scrollY")
    finally:
        page.close()
    assert not errors, errors
    assert all(u.startswith("file:") for u in requests), requests      # nothing from the network
    assert metrics_y < top                       # the metrics table comes before the figures
    assert "★" in text and "Operating point and model options" in text
    assert all(d["svg"] > 0 for d in drawn)
    delta = next(d for d in drawn if d["title"] == SIM_SIGNALS["delta"][0])
    ll = runs["lead-lag"]
    line = next(t for t in delta["traces"] if t["name"] == ll.spec.label())
    # drawn in degrees, as the dashboard's chart (rounded to the export's figure digits)
    idx, _ = export_runs.keep_index(ll.t.size)
    np.testing.assert_allclose(np.array(line["y"], dtype=float), np.degrees(ll.y["delta"])[idx],
                               rtol=10.0 ** (1 - export_runs.FIG_DIGITS))
