"""Stress in a real browser: a burst of slider key presses; four browsers dragging at once.

The logic of latest-wins under 1,000 random changes of every control is tested
in-process (``tests/test_dash_session.py``), where it takes a second. What only
a browser shows is that viser's client, its throttled sender and the page keep
up with a burst of key presses on a slider: afterwards the page draws the bars
of the slider's final value (read back from the page, evaluated here), no
JavaScript error occurred and the server logged no traceback; and that four
pages loading and dragging sliders at the same time raise no JavaScript error.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from owpp_dash.pipeline import analysis as pa

_spec = importlib.util.spec_from_file_location("owpp_dash_browser_helpers",
                                               Path(__file__).with_name("conftest.py"))
assert _spec is not None and _spec.loader is not None
_helpers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers)
open_dashboard = _helpers.open_dashboard
assert_no_page_errors = _helpers.assert_no_page_errors
slider = _helpers.slider
slider_value = _helpers.slider_value
wait_plot = _helpers.wait_plot

pytestmark = [pytest.mark.browser, pytest.mark.slow]

N_PRESSES = 40
KEYS = ["ArrowRight", "ArrowLeft", "ArrowRight", "PageUp", "PageDown", "ArrowLeft"]


def test_a_burst_of_key_presses_ends_with_the_bars_of_the_final_value(
        browser: Any, dash_server: Any) -> None:
    rng = random.Random(7)
    log_start = len(dash_server.output)
    page = open_dashboard(browser, dash_server.url, width=1280, height=800)
    try:
        thumb = slider(page, "Qw wind Q (pu)")
        thumb.focus()
        for _ in range(N_PRESSES):
            page.keyboard.press(rng.choice(KEYS))
        qw = slider_value(page, "Qw wind Q (pu)")
        final = wait_plot(page, "ctrl_bars", f"Math.abs(m.inputs.Qw - ({qw})) < 1e-9",
                          timeout=30)
        expected = pa.analyse(dataclasses.replace(pa.DashInputs(), Qw=qw))
        if isinstance(expected, pa.Analysis):
            assert final["meta"]["stale"] is False
            np.testing.assert_allclose(final["y"], expected.measures.controllability,
                                       rtol=1e-9, atol=1e-15)
        else:
            assert final["meta"]["stale"] is True
        assert_no_page_errors(page)
    finally:
        page.close()
    assert dash_server.alive()
    log = "\n".join(dash_server.output[log_start:])
    assert "Traceback" not in log, log[-4000:]


N_PAGES = 4
N_ROUNDS = 4

def _labels_inside(page: Any, plot_id: str) -> bool:
    """True if every slanted label of a bar chart lies inside its SVG (none clipped)."""
    g = _helpers.read_bar_geometry(page, plot_id)
    return (g is not None and len(g["ticks"]) > 0
            and all(t["bottom"] <= g["svg"]["bottom"] + 0.5 and t["left"] >= g["svg"]["left"] - 0.5
                    for t in g["ticks"]))


RACE_JS = """() => new Promise((resolve) => {
  // What viser's plot component does when React re-mounts a plot: draw, then purge
  // in the same task. Unguarded, plotly throws a few promise steps later.
  const div = document.createElement('div');
  document.body.appendChild(div);
  Plotly.react(div, [{type: 'bar', x: ['a', 'b'], y: [1, 2]}],
               {width: 300, height: 200, xaxis: {automargin: true}});
  Plotly.purge(div);
  div.remove();
  setTimeout(() => resolve(div._fullLayout === undefined && div.emit === undefined), 300);
})"""
"""A plot drawn and purged at once; resolves to whether it was purged in the end."""


def _open_pages(browser: Any, url: str, n: int) -> list[Any]:
    """``n`` dashboard pages loading at the same time, each waited until its bars are drawn."""
    pages = []
    for _ in range(n):
        p = browser.new_page(viewport={"width": 1280, "height": 800})
        p.page_errors = []
        p.on("pageerror", lambda exc, p=p: p.page_errors.append(str(exc)))
        p.goto(url)
        pages.append(p)
    for p in pages:
        p.wait_for_function("() => !document.body.innerText.includes('Connecting')",
                            timeout=300_000)
        p.wait_for_function(f"() => ({_helpers.PLOT_DATA_JS})('ctrl_bars') !== null",
                            timeout=300_000)
        p.wait_for_function(_helpers.PAGE_COMPLETE_JS, timeout=300_000)
    return pages


def _drag(page: Any, thumb: Any, dx: float) -> None:
    """A mouse drag of a slider thumb by ``dx`` px in small steps (button held)."""
    box = thumb.bounding_box(timeout=300_000)
    assert box is not None
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, 6):
        page.mouse.move(x + dx * k / 5, y)
    page.mouse.up()


def test_four_browsers_moving_sliders_raise_no_page_error(browser: Any, dash_server: Any) -> None:
    """Four pages load at once and each drags its Pw slider back and forth while the
    others do the same: no page may raise a JavaScript error (plotly's
    ``_redrawFromAutoMarginCount`` of a redraw that outlived its plot was one),
    each page ends with the bars of its own final Pw, and the bars' slanted
    labels fit their fixed margins. A plot drawn and purged in one task (what a
    re-mount does) is purged without an error."""
    log_start = len(dash_server.output)
    pages: list[Any] = []
    try:
        pages = _open_pages(browser, dash_server.url, N_PAGES)
        thumbs = [slider(p, "Pw wind P (pu)") for p in pages]
        for r in range(N_ROUNDS):
            for p, th in zip(pages, thumbs, strict=True):
                _drag(p, th, -40.0 if r % 2 == 0 else 25.0)
        for p in pages:
            pw = float(slider(p, "Pw wind P (pu)").get_attribute("aria-valuenow",
                                                                 timeout=300_000))
            final = wait_plot(p, "ctrl_bars", f"Math.abs(m.inputs.Pw - ({pw})) < 1e-9",
                              timeout=120)
            expected = pa.analyse(dataclasses.replace(pa.DashInputs(), Pw=pw))
            assert isinstance(expected, pa.Analysis)
            np.testing.assert_allclose(final["y"], expected.measures.controllability,
                                       rtol=1e-9, atol=1e-15)
            for plot in ("ctrl_bars", "obs_bars"):
                assert _labels_inside(p, plot), f"{plot}: a label is clipped"
        # The race itself, on purpose (owpp_dash.page.plotly_guard), then let every page
        # finish its frames before reading the errors.
        for p in pages:
            assert p.evaluate(RACE_JS) is True
            p.evaluate("() => new Promise(r => requestAnimationFrame(() => setTimeout(r, 0)))")
        errors = {k: list(p.page_errors) for k, p in enumerate(pages) if p.page_errors}
        assert not errors, f"JavaScript errors in the pages: {errors}"
    finally:
        for p in pages:
            p.close()
    assert dash_server.alive()
    log = "\n".join(dash_server.output[log_start:])
    assert "Traceback" not in log, log[-4000:]
