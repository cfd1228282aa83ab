"""A page script that lets plotly finish a drawing before viser purges its plot.

viser 1.1.1's plotly component (``client/src/components/PlotlyComponent.tsx``)
draws with ``Plotly.react`` in a React effect and calls ``Plotly.purge`` when
the component unmounts. ``Plotly.react`` finishes asynchronously: a few
promise steps after the call, plotly reads ``gd._fullLayout`` again
(``_rehover``, then ``_redrawFromAutoMarginCount`` before it emits
``plotly_afterplot``). When React flushes the effect of one commit and the
unmount of the next in the same task (a plot drawn and re-mounted at once,
as viser's dock does when it re-parents a panel while a page loads, more
often on a loaded machine: four browsers at once), the purge deletes
``_fullLayout`` first and the page throws "Cannot read properties of
undefined (reading '_redrawFromAutoMarginCount')". A purge one task after the
``react`` call throws nothing (checked in Chromium with plotly.js 3).

:data:`PLOTLY_PURGE_GUARD_JS` wraps ``Plotly.react`` to remember each
drawing's promise on its plot and ``Plotly.purge`` to wait for it: the plot
is still purged (its listeners and WebGL contexts freed), only after its last
drawing has finished. :func:`install` sends the script to one browser
(:func:`owpp_dash.page.page_script.run_script`, the message viser itself
loads plotly.js with), after the plots it guards were added, so that
plotly.js is there.
"""

from __future__ import annotations

from typing import Any

from owpp_dash.page.page_script import run_script

__all__ = ["PLOTLY_PURGE_GUARD_JS", "install"]

PLOTLY_PURGE_GUARD_JS: str = """
(() => {
  const guard = (P) => {
    if (!P || P.__owppPurgeGuard) return;
    P.__owppPurgeGuard = true;
    const react = P.react, purge = P.purge;
    P.react = function (gd, ...rest) {
      const drawing = react.call(this, gd, ...rest);
      if (gd && typeof gd === "object" && drawing && typeof drawing.then === "function") {
        gd.__owppDrawing = drawing.then(() => undefined, () => undefined);
      }
      return drawing;
    };
    P.purge = function (gd, ...rest) {
      const drawing = gd && typeof gd === "object" ? gd.__owppDrawing : undefined;
      if (drawing) {
        delete gd.__owppDrawing;
        drawing.then(() => purge.call(P, gd, ...rest));
        return gd;
      }
      return purge.call(this, gd, ...rest);
    };
  };
  const lazy = window.__owppPlotly;
  if (lazy && lazy.loadedAt === null) {
    lazy.hooks.push(() => guard(window.Plotly));    // reading window.Plotly would load it
  } else if (window.Plotly) {
    guard(window.Plotly);
  } else if (!Object.getOwnPropertyDescriptor(window, "Plotly")) {
    let P;
    Object.defineProperty(window, "Plotly", {configurable: true,
      get() { return P; }, set(v) { P = v; guard(v); }});
  }
})();
"""
"""The page script (idempotent; also waits for plotly.js if it is not loaded yet: with
:mod:`owpp_dash.page.plotly_bundle`'s loader it guards the library as soon as it is evaluated,
without reading ``window.Plotly``, which would evaluate it at once)."""


def install(client: Any) -> None:
    """Send :data:`PLOTLY_PURGE_GUARD_JS` to one browser (a ``viser.ClientHandle``)."""
    run_script(client, PLOTLY_PURGE_GUARD_JS)
