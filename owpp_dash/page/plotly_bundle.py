"""The page's plotly.js: the 1.2 MB *basic* bundle instead of viser's 4.8 MB full one.

viser sends the Python plotly package's ``plotly.min.js`` (every trace type,
4.8 MB) to a browser before its first plot, and the browser evaluates it
before it can draw anything: most of the time from page load to the first
bars. The dashboard draws only ``bar`` and ``scatter`` traces, so each browser
gets the vendored basic distribution of the same plotly.js release
(``vendor/plotly-basic.min.js``: bar, pie, scatter and every layout component)
and viser is told the library is already there.

A figure with another trace type would be drawn blank by that bundle; it is
refused where figures are made (:func:`require_page_traces`, called by
:class:`owpp_dash.figures.base.PrebuiltFigure`). The offline report keeps the
full bundle.
"""

from __future__ import annotations

import functools
import json
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from owpp_dash import viser_compat
from owpp_dash.page.page_script import run_script

BUNDLE_PATH = Path(__file__).resolve().parents[1] / "vendor" / "plotly-basic.min.js"
"""The vendored plotly.js basic bundle."""
PAGE_TRACES = frozenset({"bar", "pie", "scatter"})
"""Trace types the page's bundle draws."""


class UnsupportedTraceError(ValueError):
    """A figure for the page uses a trace type its plotly bundle does not have."""


@functools.cache
def bundle_source() -> str:
    """The bundle's JavaScript text (read once)."""
    return BUNDLE_PATH.read_text(encoding="utf-8")


def bundle_version(source: str) -> str:
    """The plotly.js version in a bundle's header comment, e.g. ``"4.1.1"``.

    Raises
    ------
    ValueError
        If the header names no version.
    """
    m = re.search(r"plotly\.js[^\n]*? v(\d+\.\d+\.\d+)", source[:400])
    if m is None:
        raise ValueError("no plotly.js version in the bundle's header")
    return m.group(1)


def require_page_traces(data: Iterable[dict[str, Any]]) -> None:
    """Raise :class:`UnsupportedTraceError` if a trace's type is not in :data:`PAGE_TRACES`."""
    for trace in data:
        kind = trace.get("type", "scatter")
        if kind not in PAGE_TRACES:
            raise UnsupportedTraceError(
                f"trace type {kind!r} is not in the page's plotly bundle "
                f"({', '.join(sorted(PAGE_TRACES))}); draw it with those or vendor a larger bundle")


LOADER_JS = """(() => {
  if (window.__owppPlotly) return;
  const src = %s;
  const st = window.__owppPlotly = {loadedAt: null, hooks: []};
  st.load = () => {
    if (st.loadedAt !== null) return;
    st.loadedAt = -1;
    delete window.Plotly;
    new Function(src)();
    st.loadedAt = performance.now();
    for (const hook of st.hooks) hook();
  };
  st.later = () => requestAnimationFrame(() => setTimeout(st.load, 0));
  Object.defineProperty(window, 'Plotly', {configurable: true,
                                            get() { st.load(); return window.Plotly; }});
})();"""
"""The page script :func:`install` sends (``%s``: the bundle as a JavaScript string).

It keeps the bundle as text and evaluates it (``load``) on the first read of
``window.Plotly`` (a plot about to be drawn) or when :func:`release` asks,
after the next paint, whichever comes first. ``loadedAt`` is the page time
(ms) the evaluation ended; ``hooks`` run then (page scripts that wrap the
library, :mod:`owpp_dash.page.plotly_guard`, wait there instead of reading
``window.Plotly``)."""

RELEASE_JS = "window.__owppPlotly && window.__owppPlotly.later();"
"""Evaluate the bundle after the page's next paint (sent by :func:`release`)."""


def install(client: Any) -> None:
    """Send the basic bundle to one browser, to be evaluated when first needed.

    Sets viser's per-GUI flag that the library was sent, so that viser does
    not send its full copy. The bundle (1.2 MB) takes the page 0.3-0.6 s to
    evaluate; the page's first picture (the Selection bars, drawn as SVG)
    does not need it, so it is evaluated after that picture is painted
    (:func:`release`) or when a plot first reads ``window.Plotly``
    (:data:`LOADER_JS`), whichever is first: a plot never finds it missing.

    Raises
    ------
    owpp_dash.viser_compat.ViserCompatError
        If this viser has no such flag (the way viser loads plotly.js changed):
        the page would get both bundles, so the dashboard refuses to start.
    """
    gui = client.gui
    if viser_compat.plotly_js_sent(gui):
        return
    run_script(client, LOADER_JS % json.dumps(bundle_source()))
    viser_compat.mark_plotly_js_sent(gui)


def release(client: Any) -> None:
    """Ask one browser to evaluate the bundle after its next paint (see :func:`install`)."""
    run_script(client, RELEASE_JS)
