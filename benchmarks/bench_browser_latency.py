"""Slider moved in the browser -> controllability bars redrawn: latency benchmark.

Starts ``owpp-dash`` on a free port, opens it in headless Debian chromium and
moves the Pw slider with the mouse, clicking on its track alternately at two
positions (Pw about 0.85 and 0.95 pu), many times. Each latency is measured
inside the page on one clock: from the ``pointerdown`` on the slider to the
``plotly_afterplot`` event of the controllability bars whose figure carries
the new Pw (``layout.meta``).

The mouse, not the keyboard: viser 1.1.1's camera controls also react to the
arrow keys while a slider has the focus (its form-element check does not
cover ``role="slider"``), so arrow keys would rotate the 3D view and render
WebGL frames that a person dragging the slider does not cause.
That covers the browser -> server message, the recompute (operating point,
linearisation, modes, all measures, ranking), the figure build, the server ->
browser message and plotly's redraw.

Usage::

    python benchmarks/bench_browser_latency.py [--runs 40] [--json out.json]

Budget: median <= 150 ms (design.md). Exit code 1 if the median exceeds it.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BUDGET_MS = 150.0

_spec = importlib.util.spec_from_file_location(
    "owpp_dash_browser_conftest", ROOT / "tests" / "browser" / "conftest.py")
assert _spec is not None and _spec.loader is not None
_conftest = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_conftest)

INSTALL_JS = """() => {
  const find = (id) => [...document.querySelectorAll('.js-plotly-plot')]
      .find(e => e.layout && e.layout.meta && e.layout.meta.id === id);
  const el = find('ctrl_bars');
  window.__lat = {down: null, done: []};
  window.addEventListener('pointerdown', (e) => { window.__lat.down = performance.now(); },
                          true);
  el.on('plotly_afterplot', () => {
    const m = el.layout.meta;
    window.__lat.done.push({t: performance.now(), Pw: m && m.inputs ? m.inputs.Pw : null});
  });
  return true;
}"""

WAIT_JS = """([pw, since]) => {
  const d = window.__lat.done.filter(x => x.t >= since && Math.abs(x.Pw - pw) < 1e-9);
  return d.length ? d[0].t - window.__lat.down : null;
}"""


def measure(runs: int, *, settle: float = 0.15) -> dict[str, Any]:
    """Run the benchmark.

    Parameters
    ----------
    runs : int
        Number of slider moves measured.
    settle : float
        Pause between moves, s (so that moves do not queue behind each other).

    Returns
    -------
    dict
        ``latencies_ms`` (list), ``median_ms``, ``p90_ms``, ``min_ms``,
        ``max_ms``, ``budget_ms``, ``startup_s``.
    """
    from playwright.sync_api import sync_playwright

    srv = _conftest.DashServer()
    lat: list[float] = []
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=_conftest.CHROMIUM,
                                         args=_conftest.CHROMIUM_ARGS)
            page = _conftest.open_dashboard(browser, srv.url)
            time.sleep(1.0)
            page.evaluate(INSTALL_JS)
            thumb = _conftest.slider(page, "Pw wind P (pu)")
            # The track is the thumb's parent; Pw runs from 0 to 1.6 pu across it.
            box = thumb.locator("xpath=..").bounding_box()
            assert box is not None
            y = box["y"] + box["height"] / 2
            for k in range(runs + 2):
                before = float(thumb.get_attribute("aria-valuenow") or "nan")
                goal = 0.95 if before < 0.9 else 0.85
                x = box["x"] + box["width"] * goal / 1.6
                since = page.evaluate("() => performance.now()")
                page.mouse.click(x, y)
                page.wait_for_function(
                    "(v) => Math.abs(Number(document.querySelectorAll('[role=slider]')[0]"
                    ".getAttribute('aria-valuenow')) - v) > 1e-9", arg=before, timeout=10_000)
                target = float(thumb.get_attribute("aria-valuenow") or "nan")
                page.wait_for_function(
                    "([pw, since]) => window.__lat.done.some(x => x.t >= since && "
                    "Math.abs(x.Pw - pw) < 1e-9)", arg=[target, since], timeout=10_000)
                ms = page.evaluate(WAIT_JS, [target, since])
                if k >= 2:               # the first moves warm up the page
                    lat.append(float(ms))
                time.sleep(settle)
            browser.close()
    finally:
        srv.stop()
    lat_sorted = sorted(lat)
    return {
        "latencies_ms": lat,
        "median_ms": statistics.median(lat),
        "p90_ms": lat_sorted[int(0.9 * (len(lat) - 1))],
        "min_ms": lat_sorted[0],
        "max_ms": lat_sorted[-1],
        "budget_ms": BUDGET_MS,
        "runs": len(lat),
        "startup_s": srv.startup_seconds,
    }


def main(argv: list[str] | None = None) -> int:
    """Command-line entry; prints the numbers, optionally writes them as JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40, help="slider moves measured")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    args = ap.parse_args(argv)
    r = measure(args.runs)
    print(f"slider -> bars redrawn, {r['runs']} moves: median {r['median_ms']:.1f} ms, "
          f"p90 {r['p90_ms']:.1f} ms, min {r['min_ms']:.1f} ms, max {r['max_ms']:.1f} ms "
          f"(budget {BUDGET_MS:.0f} ms); server start {r['startup_s']:.2f} s")
    if args.json is not None:
        args.json.write_text(json.dumps(r, indent=2))
    return 0 if r["median_ms"] <= BUDGET_MS else 1


if __name__ == "__main__":
    sys.exit(main())
