"""The page at projector and laptop sizes, as drawn: what is in view without scrolling.

At 1280×720 (a projector) the operating point, the controller choice, the
disturbance and Run / Compare must be inside the viewport when the page has
loaded; *Large 3D diagram* folds the results panel away so the diagram takes
the centre; the detail tabs are reachable with the keyboard. At 1024 px wide
no panel is cut off.
"""

from __future__ import annotations

from typing import Any

import pytest

from tests.browser.conftest import assert_no_page_errors, open_dashboard

pytestmark = pytest.mark.browser

MAIN_CONTROLS = ("Pw wind P (pu)", "Qw wind Q (pu)", "P SG loading (pu)", "Vt SG voltage (pu)",
                 "Controller", "Disturbance", "Large 3D diagram")
"""Labels of the controls a lecturer needs in view (the Run buttons are checked by name)."""

BOXES_JS = """(labels) => {
  const out = {};
  for (const lab of document.querySelectorAll('label')) {
    const t = lab.textContent.trim();
    if (!labels.includes(t)) continue;
    // the control: the element the label is for, else the label's row
    const target = lab.htmlFor ? document.getElementById(lab.htmlFor) : null;
    const row = lab.parentElement.parentElement;
    const el = target || row;
    let r = el.getBoundingClientRect();
    if (target && target.getAttribute('type') === 'hidden') r = row.getBoundingClientRect();
    out[t] = [r.left, r.top, r.right, r.bottom];
  }
  for (const name of ['Run', 'Compare all', 'Stop', 'light', 'heavy']) {
    const b = Array.from(document.querySelectorAll('button')).find(
      x => x.textContent.trim() === name);
    if (b) { const r = b.getBoundingClientRect(); out[name] = [r.left, r.top, r.right, r.bottom]; }
  }
  return out;
}"""


def _slider_boxes(page: Any) -> list[list[float]]:
    return page.evaluate("""() => Array.from(document.querySelectorAll('[role=slider]'))
        .slice(0, 4).map(s => { const r = s.getBoundingClientRect();
                                return [r.left, r.top, r.right, r.bottom]; })""")


def test_main_controls_are_in_view_at_1280x720_and_the_diagram_enlarges(
        browser: Any, dash_server: Any) -> None:
    page = open_dashboard(browser, dash_server.url, width=1280, height=720, timeout=60)
    page.set_default_timeout(120_000)    # software WebGL on a busy machine
    try:
        boxes = page.evaluate(BOXES_JS, list(MAIN_CONTROLS))
        missing = [k for k in (*MAIN_CONTROLS, "Run", "Compare all", "light", "heavy")
                   if k not in boxes]
        assert not missing, f"not on the page: {missing}"
        for name, (left, top, right, bottom) in boxes.items():
            assert 0 <= left < right <= 1280 and 0 <= top < bottom <= 720, (
                f"{name!r} is drawn at {left:.0f},{top:.0f}–{right:.0f},{bottom:.0f}: "
                "outside the 1280×720 viewport without scrolling")
        for box in _slider_boxes(page):
            assert box[3] <= 720
        large = page.get_by_label("Large 3D diagram", exact=True)
        large.evaluate("e => e.click()")   # no actionability wait (slow with software WebGL)
        # The view panel folds to a rail: its tabs turn vertical and narrow.
        page.wait_for_function("""() => {
            const t = document.querySelector('[role=tab][title=Selection]');
            if (!t) return false;
            const r = t.getBoundingClientRect();
            return r.left > 1100 && r.width < 60; }""", timeout=30_000)
        large.evaluate("e => e.click()")
        page.wait_for_function("""() => {
            const t = document.querySelector('[role=tab][title=Selection]');
            const r = t.getBoundingClientRect();
            return r.left < 800 && r.height < 60; }""", timeout=30_000)
        assert_no_page_errors(page)
    finally:
        page.close()


def test_detail_tabs_work_from_the_keyboard_and_nothing_is_cut_at_1024(
        browser: Any, dash_server: Any) -> None:
    page = open_dashboard(browser, dash_server.url, width=1024, height=768, timeout=60)
    page.set_default_timeout(120_000)
    try:
        tab = page.get_by_role("tab", name="Controller", exact=True)
        tab.focus()
        page.keyboard.press("ArrowRight")
        page.wait_for_function("""() => {
            const t = Array.from(document.querySelectorAll('[role=tab]')).find(
                x => x.textContent.trim() === 'Disturbance');
            return t && t.getAttribute('aria-selected') === 'true'; }""", timeout=15_000)
        page.keyboard.press("ArrowRight")
        # the Model tab's controls are now shown (the KA box, drawn with a size)
        page.wait_for_function("""() => {
            const l = Array.from(document.querySelectorAll('label')).find(
                x => x.textContent.trim() === 'KA exciter gain (pu)');
            return l && l.getBoundingClientRect().width > 0; }""", timeout=15_000)
        # nothing cut: every panel lies inside the window
        right = page.evaluate("""() => Math.max(...Array.from(
            document.querySelectorAll('[role=tab]')).map(t => t.getBoundingClientRect().right))""")
        assert right <= 1024
        boxes = page.evaluate(BOXES_JS, list(MAIN_CONTROLS))
        for name, (left, _top, r, _bottom) in boxes.items():
            assert 0 <= left and r <= 1024, f"{name!r} cut at the window's edge"
        # the folded "Share this view" opens and closes from the keyboard
        fold = page.get_by_role("button", name="Share this view", exact=True)
        fold.focus()
        assert fold.get_attribute("aria-expanded") == "false"
        page.keyboard.press("Enter")
        page.wait_for_function("""() => {
            const l = Array.from(document.querySelectorAll('label')).find(
                x => x.textContent.trim() === 'Link');
            return l && l.getBoundingClientRect().height > 0; }""", timeout=15_000)
        assert fold.get_attribute("aria-expanded") == "true"
        page.keyboard.press(" ")
        page.wait_for_function("""() => { const b = Array.from(document.querySelectorAll(
            '[role=button]')).find(x => x.textContent.trim() === 'Share this view');
            return b && b.getAttribute('aria-expanded') === 'false'; }""", timeout=15_000)
        assert_no_page_errors(page)
    finally:
        page.close()
