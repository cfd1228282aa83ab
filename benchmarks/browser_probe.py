"""What the browser benchmarks share: the dashboard server, the page hooks, CPU accounting.

The two browser benchmarks (:mod:`bench_page_load`, :mod:`bench_browser_latency`)
start ``owpp-dash`` with the browser tests' :class:`DashServer` and measure
inside the page on its own clock (``performance.now()``, milliseconds since
the navigation started). :data:`HOOK_JS` is installed before any page script
runs: it records every drawing of a Selection bar chart (the page draws them
as SVG, :mod:`owpp_dash.figures.svg_bars`): each new ``svg[data-plot-id]``
element with its ``data-meta``, the values its bars carry (``data-y``), when
it entered the page, and the time of the next animation frame (the frame that
shows it) with its drawn width and its container's. It also notes when the
page's plotly.js was evaluated (``plotlyAt``, from
:data:`owpp_dash.page.plotly_bundle.LOADER_JS`) and when the whole page was there
(``completeAt``: the frame after the four operating-point sliders and the last
view tab appeared; the bars come first, :mod:`owpp_dash.page.first_paint`).

A drawing counts as *drawn* once that animation frame has passed; the
benchmarks then compare the drawn ``y`` with the analysis they expect.

The machine is shared: besides wall time the benchmarks report the load
average and the CPU seconds the browser's and the server's processes used
(``/proc``), which vary less with the load than wall time does.
"""

from __future__ import annotations

import collections
import importlib.util
import os
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

_spec = importlib.util.spec_from_file_location(
    "owpp_dash_browser_conftest", ROOT / "tests" / "browser" / "conftest.py")
assert _spec is not None and _spec.loader is not None
conftest = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(conftest)

__all__ = ["ROOT", "conftest", "HOOK_JS", "DRAWN_JS", "cpu_seconds", "tree", "launch",
           "close_enough", "Hooked"]

HOOK_JS = """
(() => {
  if (window.__owppProbe) return;
  const probe = window.__owppProbe = {plotlyAt: null, completeAt: null, drawn: []};
  const seen = new WeakSet();
  const scan = () => {
    const p = window.__owppPlotly;
    if (probe.plotlyAt === null && p && p.loadedAt > 0) probe.plotlyAt = p.loadedAt;
    if (probe.completeAt === null && document.querySelectorAll('[role=slider]').length >= 4
        && [...document.querySelectorAll('[role=tab]')].some(t => t.title === 'Lessons')) {
      probe.completeAt = -1;
      requestAnimationFrame(() => { probe.completeAt = performance.now(); });
    }
    for (const svg of document.querySelectorAll('svg[data-plot-id]')) {
      if (seen.has(svg)) continue;
      seen.add(svg);
      const rec = {id: svg.dataset.plotId, meta: JSON.parse(svg.dataset.meta || 'null'),
                   app: svg.closest('#root') !== null,
                   t: performance.now(), frame: null, width: null, box: null,
                   y: Array.from(svg.querySelectorAll('rect.owpp-bar'),
                                 r => r.dataset.y === '' ? null : Number(r.dataset.y))};
      probe.drawn.push(rec);
      requestAnimationFrame(() => {
        rec.frame = performance.now();
        rec.width = svg.getBoundingClientRect().width;
        rec.box = svg.parentElement ? svg.parentElement.clientWidth : null;
      });
    }
  };
  new MutationObserver(scan).observe(document, {childList: true, subtree: true});
  const poll = setInterval(() => { scan(); if (probe.plotlyAt !== null) clearInterval(poll); }, 50);
})();
"""
"""Page hook (an init script): records the bar charts' drawings in ``window.__owppProbe``."""

DRAWN_JS = """([id, since]) => (window.__owppProbe ? window.__owppProbe.drawn : [])
  .filter(d => d.id === id && d.t >= since && d.frame !== null)"""
"""``[plot id, since (ms)] ->`` the drawings of that plot since then whose frame has passed."""


def close_enough(a: list[float | None] | None, b: list[float], rtol: float = 1e-9) -> bool:
    """Whether a drawn ``y`` equals the expected values (relative tolerance ``rtol``)."""
    if a is None or len(a) != len(b):
        return False
    return all(x is not None and abs(x - y) <= rtol * max(abs(y), 1e-300) + 1e-15
               for x, y in zip(a, b, strict=True))


def _children() -> dict[int, list[int]]:
    kids: dict[int, list[int]] = collections.defaultdict(list)
    for p in os.listdir("/proc"):
        if not p.isdigit():
            continue
        try:
            with open(f"/proc/{p}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        kids[ppid].append(int(p))
    return kids


def tree(root: int, exclude: set[int] | None = None) -> list[int]:
    """``root`` and its descendant processes, without the subtrees of ``exclude``."""
    kids = _children()
    out, todo = [], [root]
    skip = exclude or set()
    while todo:
        p = todo.pop()
        if p in skip:
            continue
        out.append(p)
        todo.extend(kids.get(p, []))
    return out


def cpu_seconds(pids: list[int]) -> float:
    """User + system CPU seconds used so far by the processes ``pids`` (those alive)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0
    for p in pids:
        try:
            with open(f"/proc/{p}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            total += int(fields[11]) + int(fields[12])
        except (OSError, ValueError, IndexError):
            continue
    return total / tick


def launch(pw: Any) -> Any:
    """Headless Debian chromium with the browser tests' flags."""
    return pw.chromium.launch(executable_path=conftest.CHROMIUM, args=conftest.CHROMIUM_ARGS)


class Hooked:
    """A browser whose ``new_page`` opens a page in a fresh context with :data:`HOOK_JS`
    installed (for :func:`conftest.open_dashboard`, which calls ``new_page``)."""

    def __init__(self, browser: Any) -> None:
        self.browser = browser

    def new_page(self, viewport: dict[str, int]) -> Any:
        """A page in a new context of size ``viewport``, with the hooks."""
        ctx = self.browser.new_context(viewport=viewport)
        ctx.add_init_script(HOOK_JS)
        return ctx.new_page()
