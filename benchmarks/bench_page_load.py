"""Page load -> first bars drawn: how long a fresh browser page takes to show the bars.

Starts ``owpp-dash`` on a free port and opens it in headless Debian chromium
``--pages`` times, each in a fresh browser context (no cache, its own
session), one after the other. For each page it reports, on the page's own
clock (ms since the navigation started):

* **bars drawn**: the controllability bars of the default setting are drawn:
  the SVG of the ``ctrl_bars`` chart entered the page with the values its bars
  carry (``data-y``) equal to the analysis of the defaults (computed here,
  relative tolerance 1e-9), and an animation frame has passed since (the
  frame that shows it). The headline figure. The first such drawing is the
  page's splash (:mod:`owpp_dash.views.splash`: the bars in the served HTML).
* **by viser's client**: the same bars drawn by viser's client (inside its
  ``#root``), at their width: when the splash gives way to the dashboard.
* **at its width**: the same, for a drawing at the width of its container
  (within 4 px).
* **page complete**: the frame after the rest of the page (the controls and
  the other view tabs) appeared; the dashboard sends it once the page has
  painted the bars (:mod:`owpp_dash.page.first_paint`).
* **plotly.js**: when the page's plotly.js was evaluated (after the bars; the
  Selection bars do not need it);
* the browser's and the server's CPU seconds from the navigation to the bars,
  and the load average (the machine is shared: CPU seconds vary less with
  the load than wall time does).

The first page after the server starts is reported on its own (it pays
whatever the server does once); the median is over the pages after it.

``--floor`` also loads, alternately, viser's client showing nothing but the
two bar charts (:mod:`floor_page`): what viser's client itself costs on the
machine at that moment (the same code measured 1.84 s and 2.41 s an hour
apart); the dashboard's own part is the difference.

``--compare-stock`` also starts a second server that serves viser's own
single-file page (``owpp-dash --stock-client``) and loads pages from the two
alternately (A/B interleaved, so that both see the same machine load); the
budget applies to the dashboard's default (the unpacked client,
:mod:`owpp_dash.server.served_client`).

Usage::

    python benchmarks/bench_page_load.py [--pages 6] [--compare-stock] [--floor] [--json out.json]

Budget: median <= 2 s (design.md). Exit code 1 if the median exceeds it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import browser_probe as bp  # noqa: E402

BUDGET_S = 2.0
WIDTH, HEIGHT = 1680, 1000


def expected_bars() -> list[float]:
    """Controllability bars of the dashboard's default setting (the model, in this process)."""
    from owpp_dash.pipeline import analysis as pa

    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    return [float(v) for v in a.measures.controllability]


def _first(drawn: list[dict[str, Any]], want: list[float], *, full_width: bool,
           app: bool = False) -> float | None:
    """Frame time (ms) of the first drawing of ``want`` (with ``app``: by viser's client)."""
    for d in drawn:
        if not bp.close_enough(d["y"], want) or (app and not d.get("app")):
            continue
        if full_width and abs(float(d["width"] or 0) - float(d["box"] or -1)) > 4:
            continue
        return float(d["frame"])
    return None


WAIT_JS = """([want, tol]) => (window.__owppProbe ? window.__owppProbe.drawn : []).some(d =>
  d.id === 'ctrl_bars' && d.app && d.frame !== null && d.y && d.y.length === want.length
  && d.y.every((v, k) => v !== null && Math.abs(v - want[k]) <= tol * Math.abs(want[k]) + 1e-15)
  && Math.abs(d.width - d.box) <= 4)"""
"""True once viser's client drew the default bars at the plot's width (module docstring)."""


def load_once(browser: Any, url: str, want: list[float], server_pid: int,
              timeout_s: float = 300.0) -> dict[str, Any]:
    """Open one fresh page and wait until the default bars are drawn at their width."""
    me = os.getpid()
    ctx = browser.new_context(viewport={"width": WIDTH, "height": HEIGHT})
    page = ctx.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.add_init_script(bp.HOOK_JS)
    b0 = bp.cpu_seconds(bp.tree(me, exclude={server_pid}))
    s0 = bp.cpu_seconds(bp.tree(server_pid))
    page.goto(url)
    try:
        page.wait_for_function(WAIT_JS, arg=[want, 1e-9], timeout=timeout_s * 1000, polling=100)
    except Exception:
        probe = page.evaluate("() => window.__owppProbe")
        raise RuntimeError(f"no drawing of the default bars within {timeout_s} s; page errors "
                           f"{errors}; drawings {probe and probe['drawn']}; want {want}") from None
    browser_cpu = bp.cpu_seconds(bp.tree(me, exclude={server_pid})) - b0
    server_cpu = bp.cpu_seconds(bp.tree(server_pid)) - s0
    complete = _complete_s(page)
    page.wait_for_function("() => window.__owppProbe.plotlyAt !== null", timeout=60_000)
    probe = page.evaluate("() => window.__owppProbe")
    drawn = [d for d in probe["drawn"] if d["id"] == "ctrl_bars" and d["frame"] is not None]
    out = {
        "bars_s": (_first(drawn, want, full_width=False) or float("nan")) / 1e3,
        "bars_full_width_s": (_first(drawn, want, full_width=True) or float("nan")) / 1e3,
        "app_bars_s": (_first(drawn, want, full_width=True, app=True) or float("nan")) / 1e3,
        "plotly_js_s": (probe["plotlyAt"] or float("nan")) / 1e3,
        "complete_s": complete,
        "bar_drawings": len(drawn),
        "browser_cpu_s": browser_cpu,
        "server_cpu_s": server_cpu,
        "load": os.getloadavg()[0],
        "page_errors": errors,
    }
    ctx.close()
    return out


def load_floor_once(browser: Any, url: str, want: list[float], timeout_s: float = 300.0) -> float:
    """Seconds from navigation to the floor page's bars drawn (:mod:`floor_page`)."""
    ctx = browser.new_context(viewport={"width": WIDTH, "height": HEIGHT})
    page = ctx.new_page()
    page.add_init_script(bp.HOOK_JS)
    page.goto(url)
    page.wait_for_function(WAIT_JS, arg=[want, 1e-9], timeout=timeout_s * 1000, polling=100)
    drawn = [d for d in page.evaluate("() => window.__owppProbe.drawn")
             if d["id"] == "ctrl_bars" and d["frame"] is not None]
    ctx.close()
    return (_first(drawn, want, full_width=True, app=True) or float("nan")) / 1e3


def _complete_s(page: Any, timeout_s: float = 120.0) -> float:
    """Seconds from navigation to the frame after the whole page appeared."""
    page.wait_for_function("() => window.__owppProbe.completeAt > 0", timeout=timeout_s * 1000,
                           polling=50)
    return float(page.evaluate("() => window.__owppProbe.completeAt")) / 1e3


def _summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    rest = runs[1:] or runs

    def med(key: str) -> float:
        return float(statistics.median(r[key] for r in rest))

    return {
        "runs": runs, "first_page": runs[0], "pages": len(rest),
        "median_bars_s": med("bars_s"), "median_bars_full_width_s": med("bars_full_width_s"),
        "median_app_bars_s": med("app_bars_s"), "median_plotly_js_s": med("plotly_js_s"),
        "median_browser_cpu_s": med("browser_cpu_s"),
        "median_complete_s": med("complete_s"),
        "median_server_cpu_s": med("server_cpu_s"),
        "page_errors": [e for r in runs for e in r["page_errors"]],
    }


def measure(pages: int, *, compare_stock: bool = False, floor: bool = False) -> dict[str, Any]:
    """Start a server (two with ``compare_stock``), load ``pages`` fresh pages from each,
    one after the other (alternating between the servers; with ``floor`` also the
    :mod:`floor_page`), summarise."""
    from floor_page import FloorServer
    from playwright.sync_api import sync_playwright

    want = expected_bars()
    load0 = os.getloadavg()
    variants = {"served": ()}
    if compare_stock:
        variants["stock"] = ("--stock-client",)
    servers: dict[str, Any] = {}
    runs: dict[str, list[dict[str, Any]]] = {name: [] for name in variants}
    floor_s: list[float] = []
    floor_srv = None
    try:
        for name, args in variants.items():
            servers[name] = bp.conftest.DashServer(args=args)
        if floor:
            floor_srv = FloorServer(bp.conftest.free_port())
        with sync_playwright() as pw:
            browser = bp.launch(pw)
            for k in range(pages):
                for name, srv in servers.items():
                    r = load_once(browser, srv.url, want, srv.proc.pid)
                    runs[name].append(r)
                    print(f"  {name} page {k}: bars {r['bars_s']:.2f} s, at width "
                          f"{r['bars_full_width_s']:.2f} s, by viser's client "
                          f"{r['app_bars_s']:.2f} s, page complete {r['complete_s']:.2f} s, "
                          f"plotly.js {r['plotly_js_s']:.2f} s, "
                          f"{r['bar_drawings']} drawings; CPU browser {r['browser_cpu_s']:.1f} s, "
                          f"server {r['server_cpu_s']:.2f} s; load {r['load']:.1f}", flush=True)
                    time.sleep(1.0)      # let the closed page's session go
                if floor_srv is not None:
                    floor_s.append(load_floor_once(browser, floor_srv.url, want))
                    print(f"  floor page {k}: bars {floor_s[-1]:.2f} s", flush=True)
            browser.close()
    finally:
        for srv in servers.values():
            srv.stop()
        if floor_srv is not None:
            floor_srv.stop()
    out = _summary(runs["served"])
    out.update({"load_before": load0, "load_after": os.getloadavg(), "budget_s": BUDGET_S,
                "startup_s": servers["served"].startup_seconds})
    if compare_stock:
        out["stock"] = _summary(runs["stock"])
    if floor:
        out["floor_runs_s"] = floor_s
        out["median_floor_s"] = float(statistics.median(floor_s[1:] or floor_s))
    return out


def main(argv: list[str] | None = None) -> int:
    """Command-line entry; prints the numbers, optionally writes them as JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pages", type=int, default=6,
                    help="fresh pages loaded (the first is reported apart; >= 6 for a median of 5)")
    ap.add_argument("--compare-stock", action="store_true",
                    help="also load pages, alternately, from a server serving viser's own page")
    ap.add_argument("--floor", action="store_true",
                    help="also load, alternately, viser's client showing only the bars "
                         "(floor_page.py): what the machine costs at the moment")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    args = ap.parse_args(argv)
    print("page load -> bars drawn: the ctrl_bars SVG in the page with the values of the "
          "analysis of the defaults, then one animation frame; times from navigation start")
    r = measure(max(2, args.pages), compare_stock=args.compare_stock, floor=args.floor)
    f = r["first_page"]
    print(f"first page after server start: bars {f['bars_s']:.2f} s "
          f"(at width {f['bars_full_width_s']:.2f} s)")
    print(f"median of {r['pages']} fresh pages: bars drawn {r['median_bars_s']:.2f} s, at its "
          f"width {r['median_bars_full_width_s']:.2f} s, by viser's client (after the splash) "
          f"{r['median_app_bars_s']:.2f} s, page complete "
          f"{r['median_complete_s']:.2f} s, plotly.js evaluated "
          f"{r['median_plotly_js_s']:.2f} s; CPU browser {r['median_browser_cpu_s']:.1f} s, "
          f"server {r['median_server_cpu_s']:.2f} s (budget {BUDGET_S:.0f} s); load average "
          f"{r['load_before'][0]:.1f} before, {r['load_after'][0]:.1f} after")
    if "stock" in r:
        st = r["stock"]
        print(f"viser's own page, interleaved: median of {st['pages']} fresh pages: bars drawn "
              f"{st['median_bars_s']:.2f} s, plotly.js evaluated {st['median_plotly_js_s']:.2f} s; "
              f"CPU browser {st['median_browser_cpu_s']:.1f} s, server "
              f"{st['median_server_cpu_s']:.2f} s")
    if "median_floor_s" in r:
        print(f"viser's client showing only the bars (floor_page.py), interleaved: median "
              f"{r['median_floor_s']:.2f} s; the dashboard's own part "
              f"{r['median_app_bars_s'] - r['median_floor_s']:+.2f} s (its client's bars)")
    if r["page_errors"]:
        print(f"page errors: {r['page_errors']}")
    if args.json is not None:
        args.json.write_text(json.dumps(r, indent=2))
    return 0 if r["median_bars_s"] <= BUDGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
