"""What only a browser can show: the page loads and draws, a drag redraws, a run streams.

The dashboard's logic (latest wins, stale results, stop, best pair, export,
independent sessions, worker errors) is tested in-process without a browser
in ``tests/test_dash_session.py``. Here every wait is on a condition in the
page, and any uncaught JavaScript error (``pageerror``) fails the test.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.views.panel import LEARN_PLOTS, SIM_SIGNALS

# The helpers live in this directory's conftest.py; load it under its own name so
# that a tests/conftest.py elsewhere can never shadow it.
_spec = importlib.util.spec_from_file_location("owpp_dash_browser_helpers",
                                               Path(__file__).with_name("conftest.py"))
assert _spec is not None and _spec.loader is not None
_helpers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers)
page_text = _helpers.page_text
read_plot = _helpers.read_plot
select = _helpers.select
slider = _helpers.slider
slider_value = _helpers.slider_value
wait_plot = _helpers.wait_plot
click_tab = _helpers.click_tab
record_sent = _helpers.record_sent
wait_sent = _helpers.wait_sent
text_box = _helpers.text_box

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def page(browser: Any, dash_server: Any) -> Any:
    """One page for this module's checks (each leaves the page usable for the next:
    loading costs seconds with software WebGL); fails on any JavaScript error."""
    p = _helpers.open_dashboard(browser, dash_server.url)
    yield p
    errors = list(p.page_errors)
    p.close()
    assert not errors, f"JavaScript errors in the page: {errors}"


def _expected_bars(**changes: float) -> list[float]:
    a = pa.analyse(dataclasses.replace(pa.DashInputs(), **changes))
    assert isinstance(a, pa.Analysis)
    return list(a.measures.controllability)


def test_page_loads_and_draws_the_bars_of_the_defaults(page: Any) -> None:
    text = page_text(page)
    assert "OWPP damping lab" in text and "EM mode" in text
    ctrl = read_plot(page, "ctrl_bars")
    assert ctrl is not None and ctrl["meta"]["stale"] is False
    np.testing.assert_allclose(ctrl["y"], _expected_bars(), rtol=1e-9, atol=1e-15)
    # what is drawn: one bar per input, each as tall as its value on one linear scale,
    # the largest in the accent colour, its value written above it, the labels apart
    for plot, values in (("ctrl_bars", ctrl["y"]), ("obs_bars", read_plot(page, "obs_bars")["y"])):
        g = _helpers.read_bar_geometry(page, plot)
        assert g is not None and len(g["bars"]) == len(values)
        scale = [b["height"] / b["y"] for b in g["bars"] if b["y"] > 1e-6 * max(values)]
        assert len(scale) >= 2 and max(scale) / min(scale) < 1.01, (plot, scale)
        best = int(np.argmax(values))
        assert g["bars"][best]["fill"] != g["bars"][(best + 1) % len(values)]["fill"]
        for b, v in zip(g["bars"], g["values"], strict=True):
            assert v["bottom"] <= b["top"] + 1 and abs((v["left"] + v["right"]) / 2
                                                      - (b["left"] + b["right"]) / 2) < 1
        assert g["values"][best]["text"] == f"{values[best]:.3g}"
        assert _helpers.quads_overlap(g["ticks"][0]["corners"], g["ticks"][0]["corners"])
        for k, t in enumerate(g["ticks"]):
            assert g["svg"]["left"] - 0.5 <= t["left"] and t["bottom"] <= g["svg"]["bottom"] + 0.5
            assert not any(_helpers.quads_overlap(t["corners"], u["corners"], pad=0.5)
                           for u in g["ticks"][k + 1:]), (plot, t["text"])
    tabs = page.evaluate("() => Array.from(document.querySelectorAll('[role=tab]'))"
                         ".map(t => t.getAttribute('title'))")
    from owpp_dash.controls.panel import DETAIL_TABS

    assert tabs == [*DETAIL_TABS, "Selection", "Modes", "Mode & controller", "Ranking", "Sweep",
                    "Atlas", "Simulation", "Neural learning", "Operating point", "Lessons"]


FIRST_SEEN_JS = """(() => {
  const seen = window.__firstSeen = {bars: null, slider: null};
  new MutationObserver(() => {
    const now = performance.now();
    if (seen.bars === null && document.querySelector('#root svg[data-plot-id="ctrl_bars"]'))
      seen.bars = now;                                  // viser's client's bars, not the splash's
    if (seen.slider === null && document.querySelector('[role=slider]')) seen.slider = now;
  }).observe(document, {childList: true, subtree: true});
})();"""


def test_a_new_page_paints_the_bars_before_the_controls_and_plotly_after(
        browser: Any, dash_server: Any) -> None:
    """owpp_dash.page.first_paint: the bars (SVG) are in the page before any control, the page
    says so at once (the controls follow well inside the server's 3 s wait for a page that
    does not answer) and plotly.js is evaluated only after the bars."""
    from owpp_dash.page.first_paint import FIRST_PAINT_TIMEOUT_S

    ctx = browser.new_context(viewport={"width": 1280, "height": 720})
    ctx.add_init_script(FIRST_SEEN_JS)
    p = ctx.new_page()
    errors: list[str] = []
    p.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        p.goto(dash_server.url)
        p.wait_for_function(_helpers.PAGE_COMPLETE_JS, timeout=120_000)
        p.wait_for_function("() => window.__owppPlotly && window.__owppPlotly.loadedAt > 0",
                            timeout=120_000)
        seen = p.evaluate("() => window.__firstSeen")
        plotly_at = p.evaluate("() => window.__owppPlotly.loadedAt")
        assert seen["bars"] is not None and seen["slider"] is not None
        assert seen["bars"] < seen["slider"] < seen["bars"] + 0.8 * FIRST_PAINT_TIMEOUT_S * 1e3
        assert plotly_at > seen["bars"]
        assert not errors, errors
    finally:
        ctx.close()


SPLASH_JS = """(() => {
  const r = window.__splash = {seen: false, shownAt: null, rootEmpty: null, y: null,
                               barsEverShown: false, linked: null, goneAt: null, appBarsAt: null,
                               metaAtGone: null};
  const tick = () => {
    const now = performance.now(), s = document.getElementById('owpp-splash');
    if (s) {
      r.seen = true;
      r.linked = s.classList.contains('owpp-linked');
      const bars = s.querySelector('.owpp-splash-bars');
      if (bars && getComputedStyle(bars).display !== 'none'
          && bars.getBoundingClientRect().height > 100) {
        r.barsEverShown = true;
        if (r.shownAt === null) {
          r.shownAt = now;
          r.rootEmpty = !document.querySelector('#root *');
          r.y = Array.from(bars.querySelectorAll('svg[data-plot-id="ctrl_bars"] rect.owpp-bar'),
                           e => Number(e.dataset.y));
        }
      }
    } else if (r.seen && r.goneAt === null) {
      r.goneAt = now;                          // what the page shows as the splash goes:
      const app = document.querySelector('#root svg[data-plot-id="ctrl_bars"]');
      r.metaAtGone = app ? JSON.parse(app.dataset.meta) : null;
    }
    if (r.appBarsAt === null && document.querySelector('#root svg[data-plot-id="ctrl_bars"]'))
      r.appBarsAt = now;
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
})();"""


def _load_recording_splash(browser: Any, url: str) -> tuple[dict[str, Any], Any, Any]:
    ctx = browser.new_context(viewport={"width": 1280, "height": 720})
    ctx.add_init_script(SPLASH_JS)
    p = ctx.new_page()
    errors: list[str] = []
    p.on("pageerror", lambda exc: errors.append(str(exc)))
    p.goto(url)
    p.wait_for_function(_helpers.PAGE_COMPLETE_JS, timeout=120_000)
    p.wait_for_function("() => window.__splash.goneAt !== null", timeout=30_000)
    assert not errors, errors
    return p.evaluate("() => window.__splash"), p, ctx


def test_the_splash_paints_the_defaults_bars_before_viser_and_leaves_for_its_bars(
        browser: Any, dash_server: Any) -> None:
    """owpp_dash.views.splash: the served page's own bars are on screen before viser's client has
    drawn anything, they are the analysis of the defaults, and the splash is removed only
    once viser's client has drawn its bars (the two are never both missing)."""
    r, p, ctx = _load_recording_splash(browser, dash_server.url)
    try:
        assert r["shownAt"] is not None and r["rootEmpty"] is True and r["linked"] is False
        np.testing.assert_allclose(r["y"], _expected_bars(), rtol=1e-9, atol=1e-15)
        assert r["appBarsAt"] is not None and r["shownAt"] < r["appBarsAt"] <= r["goneAt"]
        assert p.evaluate("() => document.getElementById('owpp-splash')") is None
        assert read_plot(p, "ctrl_bars") is not None
    finally:
        ctx.close()


def test_a_page_opened_with_a_link_shows_no_splash_bars(browser: Any, dash_server: Any) -> None:
    """The splash's bars are the defaults'; a link with settings must not show them, and the
    splash stays until viser's client shows the link's bars (not its first picture's)."""
    r, p, ctx = _load_recording_splash(browser, dash_server.url + "/?pw=0.6")
    try:
        assert r["seen"] and r["linked"] is True and r["barsEverShown"] is False
        assert r["metaAtGone"] is not None and r["metaAtGone"]["inputs"]["Pw"] == 0.6
    finally:
        ctx.close()


def test_dragging_the_pw_slider_redraws_the_bars(page: Any) -> None:
    before = read_plot(page, "ctrl_bars")
    assert before is not None
    thumb = slider(page, "Pw wind P (pu)")
    box = thumb.bounding_box()
    assert box is not None
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, 11):               # a real drag: many small moves with the button down
        page.mouse.move(x - 6 * k, y)
    page.mouse.up()
    pw = slider_value(page, "Pw wind P (pu)")
    assert pw != 0.9
    t0 = time.perf_counter()
    after = wait_plot(page, "ctrl_bars", f"Math.abs(m.inputs.Pw - {pw}) < 1e-9")
    print(f"drag released -> bars for Pw={pw} drawn in {1e3 * (time.perf_counter() - t0):.0f} ms")
    assert after["y"] != before["y"]
    np.testing.assert_allclose(after["y"], _expected_bars(Pw=pw), rtol=1e-9, atol=1e-15)


_LL = 1 + pr.CONTROLLER_KINDS.index("lead-lag")
"""Column of the lead-lag run in the simulation charts (after time and the kinds before it)."""


def _uplot_js(title: str) -> str:
    return f"""() => {{
      const reg = (window.__viserTestpoints || {{}}).uplots || {{}};
      for (const v of Object.values(reg)) {{
        const c = v.chart;
        if (c && c.root && c.root.textContent.includes({title!r})) return c;
      }}
      return null; }}"""


def test_a_run_streams_into_the_chart_and_is_drawn_to_the_end(page: Any) -> None:
    record_sent(page)
    click_tab(page, "Simulation")
    select(page, "Disturbance", pr.DISTURBANCES["custom"])
    wait_sent(page, pr.DISTURBANCES["custom"])
    page.get_by_role("tab", name="Disturbance", exact=True).click()
    # The server shows the custom fields once it has the preset.
    text_box(page, "Simulated time (s)").fill("120")
    wait_sent(page, "120")                  # the default controller is the lead-lag
    # Record, every animation frame, what the δ chart draws for the lead-lag line.
    page.evaluate(f"""() => {{
      window.__stream = [];
      const find = {_uplot_js("δ load angle (deg)")};
      function tick() {{
        const c = find();
        if (c && c.series[{_LL}] && c.series[{_LL}].show) {{
          const y = c.data[{_LL}];
          let n = 0; for (let i = 0; i < y.length; i++) if (Number.isFinite(y[i])) n++;
          const last = window.__stream[window.__stream.length - 1];
          if (!last || last.n !== n) window.__stream.push({{n, xmax: c.scales.x.max}});
        }}
        requestAnimationFrame(tick);
      }}
      tick(); }}""")
    page.get_by_role("button", name="Run", exact=True).click()
    page.wait_for_function("() => document.body.innerText.includes('Finished')",
                           timeout=60_000)
    page.wait_for_function(f"""() => {{ const c = ({_uplot_js('δ load angle (deg)')})();
        return c && Math.abs(c.scales.x.max - 120) < 1e-6; }}""", timeout=10_000)
    frames = page.evaluate("() => window.__stream")
    counts = [f["n"] for f in frames]
    full = counts[-1]
    assert len([n for n in counts if 0 < n < full]) >= 2, f"no streaming seen: {counts}"
    assert counts == sorted(counts)
    drawn = page.evaluate(f"""() => {{ const c = ({_uplot_js('δ load angle (deg)')})();
        return {{min: c.scales.x.min, max: c.scales.x.max, t_end: c.data[0][c.data[0].length - 1],
                 ymin: c.scales.y.min, ymax: c.scales.y.max, show: c.series[{_LL}].show}}; }}""")
    assert drawn["min"] == pytest.approx(0.0) and drawn["max"] == pytest.approx(120.0)
    assert drawn["t_end"] == pytest.approx(120.0) and drawn["show"] is True
    assert drawn["ymax"] > drawn["ymin"]
    text = page_text(page)
    assert "lead-lag M2 → δ" in text and "ITAE of Δω" in text


def test_compare_all_draws_every_time_chart_over_the_simulated_time(page: Any) -> None:
    """After *Compare all*, each time chart's drawn x range is the time the runs produced
    (a user saw 0–1 s here once: viser kept relative bounds across a chart rebuild)."""
    click_tab(page, "Simulation")
    page.get_by_role("button", name="Compare all", exact=True).click()
    page.wait_for_function("() => document.body.innerText.includes('Finished')",
                           timeout=180_000)
    # every chart with data in this model: the |I2| chart has data under vector control only
    titles = [label for key, (label, _fn) in SIM_SIGNALS.items() if key != "I2"]
    drawn_js = """(titles) => {
        const reg = (window.__viserTestpoints || {}).uplots || {};
        const out = {};
        for (const v of Object.values(reg)) {
          const c = v.chart;
          if (!c || !c.root) continue;
          const t = titles.find(x => c.root.textContent.includes(x));
          if (!t) continue;
          const shown = c.series.slice(1).map((s, i) => s.show ? i + 1 : 0).filter(i => i);
          const last = Math.max(...shown.map(i => {
              const y = c.data[i]; let k = y.length - 1;
              while (k > 0 && !Number.isFinite(y[k])) k--; return c.data[0][k]; }));
          out[t] = {min: c.scales.x.min, max: c.scales.x.max, last: last,
                    n_shown: shown.length};
        }
        return out; }"""
    # every chart drawn with every run (the last run's data can arrive after "Finished")
    page.wait_for_function(f"""(titles) => {{ const d = ({drawn_js})(titles);
        return titles.every(t => d[t] && d[t].n_shown >= 3 && d[t].max > 1.5); }}""",
                           arg=titles, timeout=60_000)
    drawn = page.evaluate(drawn_js, titles)
    assert set(drawn) == set(titles)
    for title, d in drawn.items():
        assert d["n_shown"] >= 3, f"{title}: only {d['n_shown']} runs drawn"
        assert d["min"] == pytest.approx(0.0), title
        assert d["max"] == pytest.approx(d["last"], rel=1e-6), (
            f"{title}: drawn 0–{d['max']} s, the runs' data end at {d['last']} s")
    # the neural learning charts are drawn on the same time axis as the Simulation charts
    x_end = max(d["max"] for d in drawn.values())
    click_tab(page, "Neural learning")
    learn = [label for label, _series in LEARN_PLOTS.values()]
    same_axis = f"""([titles, x_end]) => {{ const d = ({drawn_js})(titles);
        return titles.every(t => d[t] && d[t].n_shown >= 1 && d[t].min === 0
                                 && Math.abs(d[t].max - x_end) <= 1e-9 * x_end); }}"""
    try:
        page.wait_for_function(same_axis, arg=[learn, x_end], timeout=60_000)
    except Exception as exc:          # say what was drawn instead
        raise AssertionError(f"learning charts not on 0–{x_end} s: "
                             f"{page.evaluate(drawn_js, learn)}") from exc


def test_a_typed_number_reaches_the_server_as_typed_and_a_refusal_is_shown(page: Any) -> None:
    """A browser number box turned "1e9" into 19; the text box sends what was typed, the
    server refuses it with a sentence under the field and keeps the last valid value."""
    import json
    import re

    record_sent(page)
    page.get_by_role("tab", name="Model", exact=True).click()
    box = text_box(page, "KA exciter gain (pu)")
    box.select_text()
    box.press_sequentially("1e9", delay=30)          # key by key, as a person types
    wait_sent(page, "1e9")
    shown = "“1e9” is outside the allowed range 0 ≤ KA ≤ 1000 pu"
    page.wait_for_function(f"() => document.body.innerText.includes({json.dumps(shown)})",
                           timeout=15_000)
    assert box.input_value() == "1e9"                # the box keeps what was typed
    m = re.search(r"The last valid value, (\S+) pu, stays in force", page_text(page))
    assert m is not None
    kept = float(m.group(1))             # 140, or 1 if the page sent the "1" typed on the way
    d = wait_plot(page, "ctrl_bars", f"m.inputs.KA === {kept} && !m.stale")
    a = pa.analyse(pa.DashInputs(**d["meta"]["inputs"]))     # the other controls as the page has them
    assert isinstance(a, pa.Analysis) and a.inputs.KA == kept
    np.testing.assert_allclose(d["y"], a.measures.controllability, rtol=1e-9, atol=1e-15)
    box.fill("140")
    wait_sent(page, "140")
    wait_plot(page, "ctrl_bars", "m.inputs.KA === 140")
    page.wait_for_function(
        "() => !document.body.innerText.includes('stays in force')", timeout=15_000)
