"""A shared link in a real browser: opening it sets the page; the address follows the page.

The server never sees the page's address (viser's websocket URL has no
query); the share view's page script reads it and hands it over, and puts the
page's settings back into the address bar (owpp_dash/views/share_view.py). Only a
browser can show that this works, so this is checked here; the validation,
the round trips and the session's handling are tested in-process in
``tests/test_dash_settings.py``.
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from playwright.sync_api import expect

from owpp_dash.pipeline import analysis as pa

_spec = importlib.util.spec_from_file_location("owpp_dash_browser_helpers_share",
                                               Path(__file__).with_name("conftest.py"))
assert _spec is not None and _spec.loader is not None
_helpers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers)

pytestmark = pytest.mark.browser

PW = "Pw wind P (pu)"
SEARCH_JS = "() => window.location.search"
LINK_BOX_JS = """() => {
  for (const label of document.querySelectorAll('label')) {
    if (label.textContent !== 'Link') continue;
    let node = label;
    for (let k = 0; k < 6 && node; k++) {
      node = node.parentElement;
      const box = node && node.querySelector('input');
      if (box) return box.value;
    }
  }
  return null;
}"""


def _em_zeta(**changes: float) -> tuple[float, list[float]]:
    a = pa.analyse(dataclasses.replace(pa.DashInputs(), **changes))
    assert isinstance(a, pa.Analysis)
    return float(a.modes.damping[a.modes.em_index]), list(a.measures.controllability)


def _shows_point(page: Any, pw: float, kind: str) -> None:
    """The drawn slider, the status line's ζ, the bars and the controller show the point."""
    expect(_helpers.slider(page, PW)).to_have_attribute("aria-valuenow", repr(pw), timeout=60_000)
    zeta, bars = _em_zeta(Pw=pw)
    page.wait_for_function("(t) => document.body.innerText.includes(t)",
                           arg=f"ζ = {zeta * 100:.2f} %", timeout=60_000)
    drawn = _helpers.wait_plot(page, "ctrl_bars", f"Math.abs(m.inputs.Pw - {pw}) < 1e-12",
                               timeout=60)
    np.testing.assert_allclose(drawn["y"], bars, rtol=1e-9, atol=1e-15)
    expect(page.get_by_label("Controller", exact=True)).to_have_value(kind, timeout=60_000)


def test_a_link_sets_the_page_and_the_address_bar_follows_it(browser: Any,
                                                             dash_server: Any) -> None:
    page = _helpers.open_dashboard(browser, f"{dash_server.url}/?pw=0.5&ctrl=PSS&darkMode",
                                   timeout=90)
    second = None
    try:
        _shows_point(page, 0.5, "PSS")
        status = "Set from the link: pw=0.5, ctrl=PSS."
        page.wait_for_function("(t) => document.body.textContent.includes(t)", arg=status,
                               timeout=60_000)
        # the address keeps viser's own parameter and holds the page's settings
        page.wait_for_function(f"() => ({SEARCH_JS})() === '?darkMode=&pw=0.5&ctrl=PSS'",
                               timeout=60_000)
        thumb = _helpers.slider(page, PW)
        thumb.focus()
        thumb.press("ArrowRight")
        expect(thumb).to_have_attribute("aria-valuenow", "0.51", timeout=60_000)
        page.wait_for_function(
            "() => new URLSearchParams(window.location.search).get('pw') === '0.51'",
            timeout=60_000)
        assert page.evaluate(SEARCH_JS) == "?darkMode=&pw=0.51&ctrl=PSS"
        # the link box (viser's <label for> does not point at the text input: find it by its row)
        page.wait_for_function(f"() => ({LINK_BOX_JS})() === {f'{dash_server.url}/?pw=0.51&ctrl=PSS'!r}",
                               timeout=60_000)
        # what a colleague sees who opens the copied address (a new session)
        second = _helpers.open_dashboard(browser, page.url, timeout=90)
        _shows_point(second, 0.51, "PSS")
        _helpers.assert_no_page_errors(second)
        _helpers.assert_no_page_errors(page)
    finally:
        page.close()
        if second is not None:
            second.close()
