"""The Atlas tab as drawn: a square per cell, the current point starred, and a click on a
square moves the operating point there (the Pw and P sliders follow)."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import pytest

from owpp_dash.views.atlas_cct import CCT_UPPER

_spec = importlib.util.spec_from_file_location("owpp_dash_browser_helpers_atlas",
                                               Path(__file__).with_name("conftest.py"))
assert _spec is not None and _spec.loader is not None
_helpers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers)

pytestmark = pytest.mark.browser

ATLAS_JS = f"""() => {{
  const el = ({_helpers.FIND_PLOT_JS})('atlas');
  if (!el || !el._fullData || el._fullData.length < 4 || !el._fullLayout) return null;
  const L = el._fullLayout, box = el.getBoundingClientRect();
  const cells = el._fullData[0];
  const k = Math.floor(cells.x.length / 3);              // a cell away from the star
  return {{n: cells.x.length, drawn: el.querySelectorAll('.scatterlayer .point').length,
          star: [el._fullData[2].x[0], el._fullData[2].y[0]],
          cell: [cells.x[k], cells.y[k]],
          px: [box.left + L.margin.l + L.xaxis.l2p(cells.x[k]),
               box.top + L.margin.t + L.yaxis.l2p(cells.y[k])]}};
}}"""


def test_the_atlas_is_drawn_and_a_click_moves_the_point(browser: Any, dash_server: Any) -> None:
    page = _helpers.open_dashboard(browser, dash_server.url, width=1600, height=1000)
    page.set_default_timeout(120_000)
    try:
        _helpers.click_tab(page, "Atlas")
        page.wait_for_function(f"() => {{ const d = ({ATLAS_JS})(); return d && d.drawn > 100; }}",
                               timeout=120_000)
        d = page.evaluate(ATLAS_JS)
        assert d["drawn"] >= d["n"] > 400                   # 24 x 24 cells, most feasible
        assert d["star"] == [pytest.approx(0.9), pytest.approx(0.4)]
        page.mouse.move(*d["px"])                          # plotly picks the point on hover
        page.wait_for_function("() => document.querySelector('.hoverlayer .hovertext')",
                               timeout=30_000)
        page.mouse.click(*d["px"])
        x, y = (round(v, 4) for v in d["cell"])
        pw = _helpers.slider(page, "Pw wind P (pu)")
        page.wait_for_function("([el, x]) => Math.abs(Number(el.getAttribute('aria-valuenow')) - x)"
                               " < 0.006", arg=[pw.element_handle(), x], timeout=60_000)
        p = _helpers.slider(page, "P SG loading (pu)")
        assert abs(float(p.get_attribute("aria-valuenow") or "nan") - y) < 0.006
        _helpers.assert_no_page_errors(page)
    finally:
        page.close()


CCT_JS = f"""() => {{
  const el = ({_helpers.FIND_PLOT_JS})('atlas');
  if (!el || !el._fullData || !el._fullLayout || !el.layout.meta) return null;
  const cells = el._fullData[0], bar = el.querySelector('.colorbar .cbtitle');
  return {{map: el.layout.meta.map, n: cells.x.length,
          drawn: el.querySelectorAll('.scatterlayer .trace:first-child .point').length,
          bar: bar ? bar.textContent : '', cmax: cells.marker.cmax}};
}}"""


def test_the_cct_map_is_computed_on_request_with_progress(browser: Any, dash_server: Any) -> None:
    """Compute the CCT map: its progress is written while it runs, then the chosen CCT map is
    drawn: 12 x 12 cells (the feasible ones as squares), the colour bar in seconds up to the
    search's bound (CCT_UPPER, 2 s)."""
    page = _helpers.open_dashboard(browser, dash_server.url, width=1600, height=1000)
    page.set_default_timeout(180_000)
    try:
        _helpers.click_tab(page, "Atlas")
        page.get_by_role("button", name="Compute the CCT map").click()
        page.wait_for_function("() => /CCT map: [0-9,]+ of [0-9,]+ simulations/"
                               ".test(document.body.innerText)", timeout=120_000)
        page.locator("input[value^='ζ_min']").first.click()
        page.get_by_role("option", name="CCT with the lead-lag designed at ◆").click()
        page.wait_for_function(f"() => {{ const d = ({CCT_JS})(); return d && d.map.startsWith('CCT')"
                               " && d.drawn > 100; }", timeout=240_000)
        d = page.evaluate(CCT_JS)
        assert d["map"] == "CCT with the lead-lag designed at ◆"
        assert 100 < d["drawn"] == d["n"] <= 144
        assert d["bar"].startswith("CCT (s)") and d["cmax"] == CCT_UPPER   # the search's bound
        assert "median CCT" in page.inner_text("body")
        assert "simulations…" not in page.inner_text("body")
        _helpers.assert_no_page_errors(page)
    finally:
        page.close()
