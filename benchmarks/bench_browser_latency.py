"""Slider dragged in the browser -> controllability bars redrawn: latency benchmark.

Starts ``owpp-dash`` on a free port and opens it in headless Debian chromium.

**Mouse drags** (the headline): each drag presses the mouse on the Pw
slider's thumb, moves it in five steps of 6 px with the button held and
releases it (alternately to the left and to the right, so that Pw stays near
its default). The latency of a drag runs from the last ``pointermove`` (the
event that set the final value) to the bars of that value being *drawn*:
the SVG of the ``ctrl_bars`` chart (:mod:`owpp_dash.figures.svg_bars`) whose
``data-meta`` carries the slider's final Pw (``aria-valuenow``) entered the
page with the values its bars carry (``data-y``) equal to the analysis of
that Pw computed here (relative tolerance 1e-9), and an animation frame has
passed since. It covers viser's throttled sender (50 ms), the browser ->
server message, the analysis, the figure build, the server -> browser
message and the page's drawing.

**Arrow keys** (``--keys``, for comparison): ArrowRight / ArrowLeft on the
focused thumb, from the ``keydown`` to the bars of the new value drawn, the
same way.

Between two moves the page rests ``--settle`` seconds (a person's pause;
the controller design and the sweep, which follow each setting once it stays
put, then run in the pause as they would). The first two moves warm up and
are not counted. Times are taken inside the page on one clock
(``performance.now()``). The load average is printed: the machine is shared.

Usage::

    python benchmarks/bench_browser_latency.py [--runs 40] [--keys 20] [--json out.json]

Budget: median of the drags <= 80 ms (design.md). Exit code 1 if it exceeds it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import browser_probe as bp  # noqa: E402

BUDGET_MS = 80.0
LABEL = "Pw wind P (pu)"

INPUT_JS = """() => {
  if (window.__inputs) return true;
  window.__inputs = [];
  for (const type of ['pointermove', 'pointerdown', 'pointerup', 'keydown'])
    window.addEventListener(type, (e) => window.__inputs.push([type, performance.now()]), true);
  return true;
}"""

WAIT_JS = """([pw, since]) => (window.__owppProbe ? window.__owppProbe.drawn : []).some(d =>
  d.id === 'ctrl_bars' && d.t >= since && d.frame !== null && d.meta
  && Math.abs(d.meta.inputs.Pw - pw) < 1e-9)"""


def _expected(pw: float) -> list[float]:
    from owpp_dash.pipeline import analysis as pa

    a = pa.analyse(dataclasses.replace(pa.DashInputs(), Pw=pw))
    assert isinstance(a, pa.Analysis)
    return [float(v) for v in a.measures.controllability]


def _drawn_after(page: Any, pw: float, since: float, t_input: float) -> float:
    """Latency (ms) from ``t_input`` to the first drawing of the bars of ``pw`` since ``since``."""
    page.wait_for_function(WAIT_JS, arg=[pw, since], timeout=30_000, polling=10)
    drawn = [d for d in page.evaluate(bp.DRAWN_JS, ["ctrl_bars", since])
             if abs(d["meta"]["inputs"]["Pw"] - pw) < 1e-9]
    d = drawn[0]
    if not bp.close_enough(d["y"], _expected(pw)):
        raise AssertionError(f"the bars drawn for Pw={pw} are not its analysis: {d['y']}")
    return float(d["frame"]) - t_input


def _value(thumb: Any) -> float:
    return float(thumb.get_attribute("aria-valuenow", timeout=300_000) or "nan")


def drag_once(page: Any, thumb: Any, dx: float) -> float:
    """One mouse drag of ``dx`` px in five steps; its latency, ms."""
    box = thumb.bounding_box(timeout=300_000)   # DOM queries are slow while WebGL draws
    assert box is not None
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    before = _value(thumb)
    since = float(page.evaluate("() => performance.now()"))
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, 6):
        page.mouse.move(x + dx * k / 5, y)
    page.mouse.up()
    pw = _value(thumb)
    if abs(pw - before) < 1e-9:
        raise AssertionError(f"the drag did not move the slider (Pw {pw})")
    moves = [t for kind, t in page.evaluate("() => window.__inputs")
             if kind == "pointermove" and t >= since]
    return _drawn_after(page, pw, since, moves[-1])


def key_once(page: Any, thumb: Any, key: str) -> float:
    """One arrow-key press on the focused thumb; its latency, ms."""
    before = _value(thumb)
    since = float(page.evaluate("() => performance.now()"))
    page.keyboard.press(key)
    pw = _value(thumb)
    if abs(pw - before) < 1e-9:
        raise AssertionError(f"{key} did not move the slider (Pw {pw})")
    downs = [t for kind, t in page.evaluate("() => window.__inputs")
             if kind == "keydown" and t >= since]
    return _drawn_after(page, pw, since, downs[0])


def _stats(lat: list[float]) -> dict[str, float]:
    s = sorted(lat)
    return {"median_ms": statistics.median(s), "p90_ms": s[int(0.9 * (len(s) - 1))],
            "min_ms": s[0], "max_ms": s[-1], "runs": len(s)}


def measure(runs: int, keys: int = 0, *, settle: float = 0.5) -> dict[str, Any]:
    """Run the benchmark: ``runs`` counted drags, then ``keys`` counted key presses.

    Returns
    -------
    dict
        ``latencies_ms``, ``median_ms``, ``p90_ms``, ``min_ms``, ``max_ms``,
        ``runs`` (the drags), ``keys`` (the same for the key presses, if any),
        ``budget_ms``, ``startup_s``, ``load``.
    """
    from playwright.sync_api import sync_playwright

    load0 = os.getloadavg()
    srv = bp.conftest.DashServer()
    lat: list[float] = []
    key_lat: list[float] = []
    try:
        with sync_playwright() as pw:
            browser = bp.launch(pw)
            page = bp.conftest.open_dashboard(bp.Hooked(browser), srv.url, timeout=300)
            page.evaluate(INPUT_JS)
            thumb = bp.conftest.slider(page, LABEL)
            for k in range(runs + 2):
                ms = drag_once(page, thumb, -30.0 if k % 2 == 0 else 30.0)
                if k >= 2:
                    lat.append(ms)
                time.sleep(settle)
            if keys:
                thumb.focus()
                for k in range(keys + 2):
                    ms = key_once(page, thumb, "ArrowLeft" if k % 2 == 0 else "ArrowRight")
                    if k >= 2:
                        key_lat.append(ms)
                    time.sleep(settle)
            errors = list(page.page_errors)
            browser.close()
    finally:
        srv.stop()
    out: dict[str, Any] = {"latencies_ms": lat, **_stats(lat), "budget_ms": BUDGET_MS,
                           "startup_s": srv.startup_seconds, "settle_s": settle,
                           "load": [load0, os.getloadavg()], "page_errors": errors}
    if key_lat:
        out["keys"] = {"latencies_ms": key_lat, **_stats(key_lat)}
    return out


def main(argv: list[str] | None = None) -> int:
    """Command-line entry; prints the numbers, optionally writes them as JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40, help="mouse drags measured (>= 30)")
    ap.add_argument("--keys", type=int, default=0, help="arrow-key presses measured after them")
    ap.add_argument("--settle", type=float, default=0.5, help="pause between moves, s")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    args = ap.parse_args(argv)
    print("slider -> bars drawn: the ctrl_bars SVG with the final Pw in its "
          "meta and y equal to that Pw's analysis, then one animation frame; from the last "
          "pointermove of a drag (or the keydown)")
    r = measure(args.runs, args.keys, settle=args.settle)
    print(f"mouse drags, {r['runs']}: median {r['median_ms']:.1f} ms, p90 {r['p90_ms']:.1f} ms, "
          f"min {r['min_ms']:.1f} ms, max {r['max_ms']:.1f} ms (budget {BUDGET_MS:.0f} ms); "
          f"server start {r['startup_s']:.2f} s")
    if "keys" in r:
        k = r["keys"]
        print(f"arrow keys, {k['runs']}: median {k['median_ms']:.1f} ms, p90 {k['p90_ms']:.1f} ms, "
              f"min {k['min_ms']:.1f} ms, max {k['max_ms']:.1f} ms")
    print(f"load average {r['load'][0][0]:.1f} before, {r['load'][1][0]:.1f} after; "
          f"page errors: {r['page_errors'] or 'none'}")
    if args.json is not None:
        args.json.write_text(json.dumps(r, indent=2))
    return 0 if r["median_ms"] <= BUDGET_MS else 1


if __name__ == "__main__":
    sys.exit(main())
