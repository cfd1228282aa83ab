"""The dashboard in a real headless Chromium: load, bars, simulation, limits, clients."""

from __future__ import annotations

import dataclasses
import importlib.util
import io
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from owpp_dash import pipeline as pl

# The helpers live in this directory's conftest.py; load it under its own name so
# that a tests/conftest.py elsewhere can never shadow it.
_spec = importlib.util.spec_from_file_location("owpp_dash_browser_helpers",
                                               Path(__file__).with_name("conftest.py"))
assert _spec is not None and _spec.loader is not None
_helpers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers)
open_dashboard = _helpers.open_dashboard
page_text = _helpers.page_text
read_plot = _helpers.read_plot
select = _helpers.select
slider = _helpers.slider
slider_value = _helpers.slider_value
wait_plot = _helpers.wait_plot

pytestmark = pytest.mark.browser


def _expected_bars(**changes: float) -> tuple[list[float], list[float]]:
    a = pl.analyse(dataclasses.replace(pl.DashInputs(), **changes))
    assert isinstance(a, pl.Analysis)
    return list(a.measures.controllability), list(a.measures.observability)


def test_page_loads_with_the_analysis_of_the_defaults(page: Any) -> None:
    text = page_text(page)
    assert "OWPP damping lab" in text
    assert "EM mode" in text
    ctrl = read_plot(page, "ctrl_bars")
    obs = read_plot(page, "obs_bars")
    assert ctrl is not None and obs is not None
    c_exp, o_exp = _expected_bars()
    np.testing.assert_allclose(ctrl["y"], c_exp, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(obs["y"], o_exp, rtol=1e-9, atol=1e-15)
    assert ctrl["meta"]["stale"] is False
    for tab in ("Selection", "Modes", "Ranking", "Sweep", "Simulation", "Neural learning",
                "Operating point"):
        assert page.get_by_role("tab", name=tab).count() == 1


def test_moving_the_pw_slider_changes_the_bars(page: Any) -> None:
    before = read_plot(page, "ctrl_bars")
    assert before is not None
    s = slider(page, "Pw wind P (pu)")
    s.focus()
    for _ in range(10):
        page.keyboard.press("ArrowLeft")
    pw = slider_value(page, "Pw wind P (pu)")
    assert pw == pytest.approx(0.8)
    after = wait_plot(page, "ctrl_bars", f"Math.abs(m.inputs.Pw - {pw}) < 1e-9")
    assert after["y"] != before["y"]
    c_exp, _ = _expected_bars(Pw=pw)
    np.testing.assert_allclose(after["y"], c_exp, rtol=1e-9, atol=1e-15)


def _uplot_series_js(title: str) -> str:
    return f"""() => {{
      const reg = (window.__viserTestpoints || {{}}).uplots || {{}};
      for (const v of Object.values(reg)) {{
        const c = v.chart;
        if (c && c.root && c.root.textContent.includes({title!r})) return c;
      }}
      return null; }}"""


def test_fault_simulation_streams_traces_and_ends_with_metrics(page: Any) -> None:
    page.get_by_role("tab", name="Simulation").click()
    select(page, "Preset", pl.DISTURBANCES["custom"])
    page.get_by_label("Simulated time (s)", exact=True).fill("120")
    page.get_by_label("Fault at (s)", exact=True).fill("2")
    page.get_by_label("Fault duration (cycles)", exact=True).fill("7")
    select(page, "Controller", "lead-lag")
    time.sleep(0.5)
    # Record, every animation frame, how many finite δ samples the lead-lag line shows.
    page.evaluate(f"""() => {{
      window.__stream = [];
      const find = {_uplot_series_js("δ load angle (deg)")};
      function tick() {{
        const c = find();
        if (c && c.series[2] && c.series[2].show) {{
          const y = c.data[2];
          let n = 0; for (let i = 0; i < y.length; i++) if (Number.isFinite(y[i])) n++;
          if (!window.__stream.length || window.__stream[window.__stream.length - 1] !== n)
            window.__stream.push(n);
        }}
        requestAnimationFrame(tick);
      }}
      tick(); }}""")
    page.get_by_role("button", name="Run", exact=True).click()
    page.wait_for_function("() => document.body.innerText.includes('Finished')",
                           timeout=60_000)
    counts = page.evaluate("() => window.__stream")
    full = counts[-1]
    partial = [n for n in counts if 0 < n < full]
    assert len(partial) >= 2, f"no streaming seen: {counts}"
    assert counts == sorted(counts)
    chart_t_end = page.evaluate(f"() => {{ const c = ({_uplot_series_js('δ load angle (deg)')})();"
                                " return c.data[0][c.data[0].length - 1]; }")
    assert chart_t_end == pytest.approx(120.0)
    text = page_text(page)
    assert "lead-lag delta→M2" in text
    assert "itae_omega" in text and "settling_time_s" in text


def test_infeasible_setting_shows_the_message_and_keeps_stale_results(page: Any) -> None:
    before = read_plot(page, "ctrl_bars")
    assert before is not None
    s = slider(page, "P SG loading (pu)")
    s.focus()
    page.keyboard.press("End")
    after = wait_plot(page, "ctrl_bars", "m.stale === true")
    text = page_text(page)
    assert "Infeasible setting" in text
    assert "operating point" in text and "limit" in text
    assert "STALE" in after["title"]
    np.testing.assert_allclose(after["y"], before["y"])
    assert after["meta"]["inputs"]["P"] == pytest.approx(1.5)
    assert after["meta"]["result_inputs"]["P"] == pytest.approx(before["meta"]["inputs"]["P"])
    page.keyboard.press("Home")
    back = wait_plot(page, "ctrl_bars", "m.stale === false && m.inputs.P === 0")
    c_exp, _ = _expected_bars(P=0.0)
    np.testing.assert_allclose(back["y"], c_exp, rtol=1e-9, atol=1e-15)
    assert "Infeasible setting" not in page_text(page)


def test_two_clients_have_independent_sessions(browser: Any, dash_server: Any) -> None:
    a = open_dashboard(browser, dash_server.url)
    b = open_dashboard(browser, dash_server.url)
    try:
        slider(a, "Pw wind P (pu)").focus()
        for _ in range(5):
            a.keyboard.press("ArrowLeft")
        wait_plot(a, "ctrl_bars", "Math.abs(m.inputs.Pw - 0.85) < 1e-9")
        slider(b, "Qw wind Q (pu)").focus()
        for _ in range(3):
            b.keyboard.press("ArrowRight")
        wait_plot(b, "ctrl_bars", "Math.abs(m.inputs.Qw - 0.13) < 1e-9")
        ma, mb = read_plot(a, "ctrl_bars"), read_plot(b, "ctrl_bars")
        assert ma is not None and mb is not None
        assert ma["meta"]["inputs"]["Qw"] == pytest.approx(0.1)
        assert mb["meta"]["inputs"]["Pw"] == pytest.approx(0.9)
        np.testing.assert_allclose(ma["y"], _expected_bars(Pw=0.85)[0], rtol=1e-9,
                                   atol=1e-15)
        np.testing.assert_allclose(mb["y"], _expected_bars(Qw=0.13)[0], rtol=1e-9,
                                   atol=1e-15)
    finally:
        a.close()
        b.close()


def test_four_clients_at_once(browser: Any, dash_server: Any) -> None:
    pages = [open_dashboard(browser, dash_server.url, width=1280, height=900)
             for _ in range(4)]
    try:
        steps = [1, 2, 3, 4]
        for p, n in zip(pages, steps, strict=True):
            slider(p, "Pw wind P (pu)").focus()
            for _ in range(n):
                p.keyboard.press("ArrowRight")
        for p, n in zip(pages, steps, strict=True):
            pw = round(0.9 + 0.01 * n, 2)
            d = wait_plot(p, "ctrl_bars", f"Math.abs(m.inputs.Pw - {pw}) < 1e-9")
            np.testing.assert_allclose(d["y"], _expected_bars(Pw=pw)[0], rtol=1e-9,
                                       atol=1e-15)
        # A simulation in one browser does not disturb another's analysis.
        pages[0].get_by_role("button", name="Run", exact=True).click()
        slider(pages[1], "Vt SG voltage (pu)").focus()
        pages[1].keyboard.press("ArrowRight")
        wait_plot(pages[1], "ctrl_bars", "Math.abs(m.inputs.Vt - 1.005) < 1e-9")
        pages[0].wait_for_function("() => document.body.innerText.includes('Finished')",
                                   timeout=60_000)
    finally:
        for p in pages:
            p.close()
    assert dash_server.alive()


def test_worker_error_is_a_notification_and_the_server_keeps_serving(page: Any) -> None:
    # The linear model cannot simulate a fault: the simulation worker raises.
    select(page, "Model", "linear (small-signal)")
    page.get_by_role("button", name="Run", exact=True).click()
    page.wait_for_function("() => document.body.innerText.includes('not a small disturbance')",
                           timeout=30_000)
    assert "Simulation failed" in page_text(page)
    slider(page, "Pw wind P (pu)").focus()
    page.keyboard.press("ArrowRight")
    wait_plot(page, "ctrl_bars", "Math.abs(m.inputs.Pw - 0.91) < 1e-9")
    # A valid linear run afterwards works in the same session.
    select(page, "Preset", pl.DISTURBANCES["paper_linear"])
    page.get_by_role("button", name="Run", exact=True).click()
    page.wait_for_function("() => document.body.innerText.includes('Finished')",
                           timeout=30_000)


def test_export_downloads_a_zip_of_the_results(page: Any) -> None:
    page.get_by_role("button", name="Run", exact=True).click()
    page.wait_for_function("() => document.body.innerText.includes('Finished')",
                           timeout=30_000)
    with page.expect_download(timeout=60_000) as info:
        page.get_by_role("button", name="Download results (zip)").click()
    data = open(info.value.path(), "rb").read()
    z = zipfile.ZipFile(io.BytesIO(data))
    names = set(z.namelist())
    assert {"analysis.json", "runs.csv", "figures.html", "ranking.csv"} <= names


def test_best_pair_button_sets_the_controller_pair(page: Any) -> None:
    select(page, "Input (actuator)", "Upss")
    select(page, "Output (measured)", "Vm")
    page.get_by_role("button", name="Best pair from the ranking").click()
    a = pl.analyse(pl.DashInputs())
    assert isinstance(a, pl.Analysis)
    inp, out = a.best_pair(zeta=0.15)          # the default lead-lag target in the panel
    page.wait_for_function(
        f"() => document.querySelector('input[value=\"{inp}\"]') !== null", timeout=10_000)
    assert page.get_by_label("Input (actuator)", exact=True).input_value() == inp
    assert page.get_by_label("Output (measured)", exact=True).input_value() == out


def test_stop_cancels_a_running_simulation(page: Any) -> None:
    # Heavy condition, a ΔPm step and the lead-lag: a stable run, 2,000 s long
    # (several seconds of wall time).
    page.get_by_role("button", name="heavy", exact=True).click()
    select(page, "Preset", pl.DISTURBANCES["custom"])
    select(page, "Fault location", "no fault")
    page.get_by_label("Simulated time (s)", exact=True).fill("2000")
    select(page, "Controller", "lead-lag")
    time.sleep(0.3)
    page.get_by_role("button", name="Run", exact=True).click()
    page.wait_for_function("() => document.body.innerText.includes('Running')", timeout=30_000)
    t0 = time.perf_counter()
    page.get_by_role("button", name="Stop", exact=True).click()
    page.wait_for_function("() => document.body.innerText.includes('Stopped.')",
                           timeout=30_000)
    assert time.perf_counter() - t0 < 10.0
    assert "Finished" not in page_text(page)
