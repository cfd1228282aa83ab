"""Fixtures for driving the dashboard in a real (headless) Chromium.

``dash_server`` starts ``owpp-dash --port <free>`` as a subprocess, waits for
its "serving at" line and yields the URL; teardown sends SIGTERM (SIGKILL
after a timeout) and fails the test session if the server died on its own.
``browser`` is Debian's chromium driven by playwright, with the flags the
sandbox needs; it is never downloaded (no ``playwright install``).
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

CHROMIUM = os.environ.get("OWPP_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
]
SERVE_RE = re.compile(r"serving at (http://[\d.]+:(\d+))")
ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    """A TCP port that is free on 127.0.0.1 right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class DashServer:
    """A running ``owpp-dash`` subprocess.

    Attributes
    ----------
    url : str
        ``http://127.0.0.1:PORT``.
    proc : subprocess.Popen
    output : list of str
        Every line the server printed so far (stdout and stderr merged).
    startup_seconds : float
        Time from launch to the "serving at" line.

    Parameters
    ----------
    timeout : float
        Seconds to wait for the "serving at" line.
    args : tuple of str
        Further command-line arguments of ``owpp-dash`` (e.g. ``("--stock-client",)``).
    """

    def __init__(self, timeout: float = 30.0, args: tuple[str, ...] = ()) -> None:
        exe = Path(sys.executable).with_name("owpp-dash")
        cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "owpp_dash.cli"]
        port = free_port()
        t0 = time.perf_counter()
        self.proc = subprocess.Popen(
            [*cmd, "--port", str(port), *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, bufsize=1, cwd=ROOT, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.output: list[str] = []
        found = threading.Event()
        self.url = ""

        def reader() -> None:
            assert self.proc.stdout is not None
            for line in self.proc.stdout:
                self.output.append(line.rstrip("\n"))
                m = SERVE_RE.search(line)
                if m and not found.is_set():
                    self.url = m.group(1)
                    found.set()

        self._reader = threading.Thread(target=reader, daemon=True)
        self._reader.start()
        if not found.wait(timeout):
            self.stop()
            raise RuntimeError("owpp-dash did not print 'serving at' within "
                               f"{timeout} s; output:\n" + "\n".join(self.output))
        self.startup_seconds = time.perf_counter() - t0

    def alive(self) -> bool:
        """True while the process runs."""
        return self.proc.poll() is None

    def log_text(self) -> str:
        """Everything printed so far."""
        return "\n".join(self.output)

    def stop(self, timeout: float = 10.0) -> int:
        """SIGTERM, then SIGKILL after ``timeout``; returns the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._reader.join(2)
        return int(self.proc.returncode)


@pytest.fixture(scope="session")
def dash_server() -> Iterator[DashServer]:
    """One dashboard server for the browser tests of a session."""
    server = DashServer()
    yield server
    died = not server.alive()
    code = server.stop()
    if died:
        pytest.fail(f"owpp-dash died during the tests (exit {code}):\n{server.log_text()}")


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    """Headless Debian chromium driven by playwright."""
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: install Debian's chromium (apt-get install "
                    "chromium); the browser tests need it")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        yield b
        b.close()


def open_dashboard(browser: Any, url: str, *, width: int = 1680, height: int = 1000,
                   timeout: float = 30.0) -> Any:
    """A new page on the dashboard, waited until its views are populated.

    Parameters
    ----------
    browser : playwright Browser
    url : str
    width, height : int
        Viewport size in CSS pixels.
    timeout : float
        Seconds to wait for the first bars.

    Returns
    -------
    playwright Page
        With ``page_errors``: every uncaught JavaScript error of the page.
    """
    page = browser.new_page(viewport={"width": width, "height": height})
    # Software WebGL makes every DOM query slow while the scene draws; 30 s (the
    # default) is too short on a loaded 2-core machine. Conditions, not sleeps.
    page.set_default_timeout(90_000)
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.page_errors = errors          # read by assert_no_page_errors
    page.goto(url)
    page.wait_for_function("() => !document.body.innerText.includes('Connecting')",
                           timeout=timeout * 1000)
    page.wait_for_function(f"() => ({PLOT_DATA_JS})('ctrl_bars') !== null",
                           timeout=timeout * 1000)
    # the bars are painted before the rest of the page is sent (owpp_dash.page.first_paint)
    page.wait_for_function(PAGE_COMPLETE_JS, timeout=timeout * 1000)
    return page


PAGE_COMPLETE_JS = """() => document.querySelectorAll('[role=slider]').length >= 4
  && [...document.querySelectorAll('[role=tab]')].some(t => t.getAttribute('title') === 'Lessons')"""
"""True once the whole page is there: the operating-point sliders and the last view tab."""


# JS returning the plotly div whose layout.meta.id is the given id (or null).
FIND_PLOT_JS = """(id) => {
  for (const el of document.querySelectorAll('.js-plotly-plot')) {
    const m = el.layout && el.layout.meta;
    if (m && m.id === id) return el;
  }
  return null;
}"""

BAR_SVG_JS = """(id) => document.querySelector(`#root svg[data-plot-id="${id}"]`)"""
"""JS returning the Selection bar chart (SVG, :mod:`owpp_dash.figures.svg_bars`) of an id, as
viser's client draws it (not the splash's, :mod:`owpp_dash.views.splash`, outside viser's ``#root``)."""

PLOT_DATA_JS = f"""(id) => {{
  const svg = ({BAR_SVG_JS})(id);
  if (svg) {{
    const bars = [...svg.querySelectorAll('rect.owpp-bar')];
    return {{x: bars.map(r => r.dataset.label),
            y: bars.map(r => r.dataset.y === '' ? null : Number(r.dataset.y)),
            meta: JSON.parse(svg.dataset.meta), title: svg.querySelector('title').textContent}};
  }}
  const el = ({FIND_PLOT_JS})(id);
  if (!el || !el._fullData || !el._fullData.length) return null;
  return {{y: Array.from(el._fullData[0].y), x: Array.from(el._fullData[0].x),
          meta: el.layout.meta, title: el.layout.title.text}};
}}"""
"""``{x, y, meta, title}`` of a drawn chart by id: a bar chart's SVG (the values its bars
carry) or a plotly plot's first trace; null before it is drawn."""


BAR_GEOMETRY_JS = f"""(id) => {{
  const svg = ({BAR_SVG_JS})(id);
  if (!svg) return null;
  const box = (e) => {{ const b = e.getBoundingClientRect();
    return {{left: b.left, right: b.right, top: b.top, bottom: b.bottom, width: b.width,
            height: b.height}}; }};
  return {{svg: box(svg),
          bars: [...svg.querySelectorAll('rect.owpp-bar')].map(r => ({{
            ...box(r), y: r.dataset.y === '' ? null : Number(r.dataset.y),
            fill: r.getAttribute('fill'), name: r.dataset.name}})),
          values: [...svg.querySelectorAll('text.owpp-bar-text')].map(t => ({{
            ...box(t), text: t.textContent}})),
          ticks: [...svg.querySelectorAll('text.owpp-tick')].map(t => {{
            const b = t.getBBox(), m = t.getScreenCTM();
            const corner = (x, y) => {{ const p = new DOMPoint(x, y).matrixTransform(m);
                                       return [p.x, p.y]; }};
            return {{...box(t), text: t.textContent,
                    corners: [corner(b.x, b.y), corner(b.x + b.width, b.y),
                              corner(b.x + b.width, b.y + b.height), corner(b.x, b.y + b.height)]}};
          }})}};
}}"""
"""What a Selection bar chart draws, in page px: the SVG's box, each bar's box, value and
fill, the value texts' and the slanted labels' boxes (null before it is drawn)."""


def read_bar_geometry(page: Any, plot_id: str) -> dict | None:
    """:data:`BAR_GEOMETRY_JS` of a bar chart."""
    return page.evaluate(BAR_GEOMETRY_JS, plot_id)


def overlaps(a: dict, b: dict, pad: float = 0.0) -> bool:
    """Whether two page boxes overlap (by more than ``pad`` px)."""
    return (min(a["right"], b["right"]) - max(a["left"], b["left"]) > pad
            and min(a["bottom"], b["bottom"]) - max(a["top"], b["top"]) > pad)


def quads_overlap(p: list, q: list, pad: float = 0.0) -> bool:
    """Whether two convex quadrilaterals (4 page points each, e.g. slanted text) overlap
    by more than ``pad`` px (separating-axis test)."""
    for poly in (p, q):
        for k in range(4):
            (x0, y0), (x1, y1) = poly[k], poly[(k + 1) % 4]
            nx, ny = y0 - y1, x1 - x0
            norm = (nx * nx + ny * ny) ** 0.5 or 1.0
            a = [(x * nx + y * ny) / norm for x, y in p]
            b = [(x * nx + y * ny) / norm for x, y in q]
            if min(max(a), max(b)) - max(min(a), min(b)) <= pad:
                return False
    return True


def read_plot(page: Any, plot_id: str) -> dict | None:
    """``{"x", "y", "meta", "title"}`` of a chart by id (:data:`PLOT_DATA_JS`)."""
    return page.evaluate(PLOT_DATA_JS, plot_id)


def assert_no_page_errors(page: Any) -> None:
    """Fail if the page raised an uncaught JavaScript error (``pageerror``)."""
    errors = getattr(page, "page_errors", [])
    assert not errors, f"JavaScript errors in the page: {errors}"


@pytest.fixture
def page(browser: Any, dash_server: DashServer) -> Iterator[Any]:
    """A fresh dashboard page (a new client, hence a new session); fails on page errors."""
    p = open_dashboard(browser, dash_server.url)
    yield p
    errors = list(p.page_errors)
    p.close()
    assert not errors, f"JavaScript errors in the page: {errors}"


SLIDER_LABELS_JS = """() => Array.from(document.querySelectorAll('[role=slider]')).map(s => {
  let n = s;
  for (let k = 0; k < 8 && n; k++) {
    n = n.parentElement;
    const l = n && n.querySelector('label');
    if (l) return l.textContent;
  }
  return null;
})"""


def slider(page: Any, label: str) -> Any:
    """The slider thumb whose row carries ``label`` (viser does not link them)."""
    labels = page.evaluate(SLIDER_LABELS_JS)
    if label not in labels:
        raise AssertionError(f"no slider labelled {label!r}; sliders: {labels}")
    return page.get_by_role("slider").nth(labels.index(label))


def slider_value(page: Any, label: str) -> float:
    """``aria-valuenow`` of a slider."""
    return float(slider(page, label).get_attribute("aria-valuenow"))


def text_box(page: Any, label: str) -> Any:
    """The text box labelled ``label`` (a number field of the dashboard).

    viser's text input does not carry the id its ``<label for=...>`` names, so
    ``get_by_label`` cannot find it: take the input next to the label instead.
    """
    return page.locator("label").filter(has_text=label).locator(
        "xpath=ancestor::*[.//input][1]//input").first


def select(page: Any, label: str, option: str) -> None:
    """Pick ``option`` in the dropdown labelled ``label``."""
    page.get_by_label(label, exact=True).click()
    page.get_by_role("option", name=option, exact=True).click()


def open_folder(page: Any, title: str) -> None:
    """Expand a collapsed GUI folder by clicking its title (no-op if open)."""
    head = page.get_by_text(title, exact=True).first
    head.click()


def plot_meta(page: Any, plot_id: str) -> dict | None:
    """``layout.meta`` of a plotly plot by id."""
    d = read_plot(page, plot_id)
    return None if d is None else d["meta"]


def wait_plot(page: Any, plot_id: str, condition_js: str, *, timeout: float = 15.0) -> dict:
    """Wait until ``condition_js`` (a JS expression over ``m``, the plot's
    layout.meta, and ``y``, its first trace's y) holds; return the plot."""
    page.wait_for_function(
        f"""() => {{ const d = ({PLOT_DATA_JS})({plot_id!r});
             if (!d) return false;
             const m = d.meta; const y = d.y;
             return ({condition_js}); }}""", timeout=timeout * 1000)
    d = read_plot(page, plot_id)
    assert d is not None
    return d


def page_text(page: Any) -> str:
    """All visible text of the page."""
    return str(page.evaluate("() => document.body.innerText"))


RECORD_SENT_JS = """() => {
  const m = window.__viserMutable;
  if (!m || m.__recording) return !!m;
  const orig = m.sendMessage;
  window.__sent = [];
  m.sendMessage = (msg) => { window.__sent.push(msg); return orig(msg); };
  m.__recording = true;
  return true;
}"""


def record_sent(page: Any) -> None:
    """Record every message the page sends to the server in ``window.__sent``.

    viser's client sends GUI updates through one throttled slot (50 ms) shared
    by all controls: a change made while another is still waiting replaces
    it. A test that changes several controls therefore waits, after each
    change, until the page has *sent* it (:func:`wait_sent`); the websocket
    keeps the order, so the server then sees every change.
    """
    page.wait_for_function(RECORD_SENT_JS, timeout=30_000)


def wait_sent(page: Any, value: Any, *, timeout: float = 15.0) -> None:
    """Wait until the page has sent a GUI update whose value is ``value``."""
    import json

    want = json.dumps(json.dumps(value, ensure_ascii=False))
    page.wait_for_function(
        f"""() => (window.__sent || []).some(m => m.type === 'GuiUpdateMessage'
              && m.updates && JSON.stringify(m.updates.value) === {want})""",
        timeout=timeout * 1000)


def click_tab(page: Any, name: str) -> None:
    """Select a tab of the view panel: a raw mouse click on it (no scroll or
    actionability wait, which software WebGL makes slow), then wait until the
    tab is selected. viser's dock tabs react to pointer events, not to a DOM
    ``click()``."""
    tab = page.locator(f"[role=tab][title={name!r}]")
    box = tab.bounding_box()
    assert box is not None, f"no tab {name!r}"
    page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.wait_for_function(
        f"""() => {{ const t = document.querySelector("[role=tab][title={name!r}]");
             return t !== null && t.getAttribute('aria-selected') === 'true'; }}""",
        timeout=30_000)
