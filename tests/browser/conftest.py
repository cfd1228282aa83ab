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
    """

    def __init__(self, timeout: float = 30.0) -> None:
        exe = Path(sys.executable).with_name("owpp-dash")
        cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "owpp_dash.cli"]
        port = free_port()
        t0 = time.perf_counter()
        self.proc = subprocess.Popen(
            [*cmd, "--port", str(port)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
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
    """
    page = browser.new_page(viewport={"width": width, "height": height})
    page.goto(url)
    page.wait_for_function("() => !document.body.innerText.includes('Connecting')",
                           timeout=timeout * 1000)
    page.wait_for_function(f"() => ({FIND_PLOT_JS})('ctrl_bars') !== null",
                           timeout=timeout * 1000)
    return page


# JS returning the plotly div whose layout.meta.id is the given id (or null).
FIND_PLOT_JS = """(id) => {
  for (const el of document.querySelectorAll('.js-plotly-plot')) {
    const m = el.layout && el.layout.meta;
    if (m && m.id === id) return el;
  }
  return null;
}"""

BARS_JS = f"""(id) => {{
  const el = ({FIND_PLOT_JS})(id);
  if (!el || !el._fullData || !el._fullData.length) return null;
  return {{y: Array.from(el._fullData[0].y), x: Array.from(el._fullData[0].x),
          meta: el.layout.meta, title: el.layout.title.text}};
}}"""


def read_plot(page: Any, plot_id: str) -> dict | None:
    """``{"x", "y", "meta", "title"}`` of the first trace of a plotly plot by meta id."""
    return page.evaluate(BARS_JS, plot_id)


@pytest.fixture
def page(browser: Any, dash_server: DashServer) -> Iterator[Any]:
    """A fresh dashboard page (a new client, hence a new session)."""
    p = open_dashboard(browser, dash_server.url)
    yield p
    p.close()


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
        f"""() => {{ const el = ({FIND_PLOT_JS})({plot_id!r});
             if (!el || !el._fullData || !el._fullData.length) return false;
             const m = el.layout.meta; const y = Array.from(el._fullData[0].y);
             return ({condition_js}); }}""", timeout=timeout * 1000)
    d = read_plot(page, plot_id)
    assert d is not None
    return d


def page_text(page: Any) -> str:
    """All visible text of the page."""
    return str(page.evaluate("() => document.body.innerText"))
