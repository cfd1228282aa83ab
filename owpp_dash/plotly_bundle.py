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
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from owpp_dash.page_script import run_script

BUNDLE_PATH = Path(__file__).with_name("vendor") / "plotly-basic.min.js"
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


def install(client: Any) -> None:
    """Send the basic bundle to one browser before its first plot (a ``viser.ClientHandle``).

    Sets viser's per-GUI flag that the library was sent, so that viser does
    not send its full copy.

    Raises
    ------
    RuntimeError
        If this viser has no such flag (the way viser loads plotly.js changed):
        the page would get both bundles, so the dashboard refuses to start.
    """
    gui = client.gui
    if not hasattr(gui, "_setup_plotly_js"):
        raise RuntimeError("viser no longer has GuiApi._setup_plotly_js; "
                           "owpp_dash.plotly_bundle must follow how it loads plotly.js")
    if gui._setup_plotly_js:
        return
    run_script(client, bundle_source())
    gui._setup_plotly_js = True
