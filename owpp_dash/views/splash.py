"""The page's first picture inside the page itself: the Selection bars of the defaults.

viser's client needs 1.5–2.1 s on this machine before it can draw anything
(its 2.5 MB of JavaScript compiled and run, the websocket opened, the first
messages applied), measured with a page of viser's showing nothing but the two
bar charts (``benchmarks/floor_page.py``). The first bars of a page therefore
cannot come sooner through viser. But the bars of the default setting are
known before any page asks: the server computes them once when it starts
(:func:`splash_html`, the same analysis and the same SVG drawing as the page's
own Selection bars) and the page it serves (:mod:`owpp_dash.server.served_client`)
carries them in its HTML. The browser paints them as soon as the HTML is
parsed, before viser's client has started.

The splash covers the page until viser's client has painted its own bars: the
first-paint script (:mod:`owpp_dash.page.first_paint`) removes it then, so the two
never show together. A page opened with a link that carries settings gets a
splash without bars (its own inline script, before the first paint: they
would be the defaults' bars, not the link's), and it stays until the session
has sent the bars of the link's settings (or refused the link), so that the
defaults' bars of viser's first picture are never seen either. If viser's
client never comes (the server went away), a line says so after
:data:`STALLED_AFTER_S`.
"""

from __future__ import annotations

import html
import json

from owpp_dash.controls.panel import Display
from owpp_dash.controls.settings_fields import FIELDS
from owpp_dash.figures.svg_bars import bars_svg
from owpp_dash.pipeline import analysis as pa
from owpp_dash.views.panel import BARS_FRAME
from owpp_dash.views.result_views import bar_figures

__all__ = ["SPLASH_ID", "LINKED_CLASS", "REMOVE_JS", "AFTER_FIRST_PAINT_JS", "LINK_WAIT_S",
           "STALLED_AFTER_S", "default_caption",
           "splash_markup", "splash_html"]

SPLASH_ID = "owpp-splash"
"""The ``id`` of the splash element."""
LINKED_CLASS = "owpp-linked"
"""The class the splash gets when the page's address carries settings (no bars are shown)."""
STALLED_AFTER_S = 20.0
"""After this long (s) without viser's client, the splash says the server may be unreachable."""
LINK_WAIT_S = 5.0
"""Longest time (s) a linked page's splash stays after viser's client painted (a fallback)."""
REMOVE_JS = f"document.getElementById('{SPLASH_ID}')?.remove();"
"""Removes the splash (the session runs it once the bars of a link's settings are sent)."""
AFTER_FIRST_PAINT_JS = (
    f"(() => {{ const s = document.getElementById('{SPLASH_ID}'); if (!s) return;"
    f" if (!s.classList.contains('{LINKED_CLASS}')) s.remove();"
    f" else setTimeout(() => s.remove(), {int(LINK_WAIT_S * 1000)}); }})();")
"""Run by the page once viser's client has painted its first picture (the defaults' bars):
removes the splash, except on a page opened with a link, whose splash waits for the link's
bars (:data:`REMOVE_JS`), at most :data:`LINK_WAIT_S`."""

_STYLE = f"""<style>
#{SPLASH_ID} {{ position: fixed; inset: 0; z-index: 10000; background: #fff; display: flex;
  font-family: Inter, system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: #212529; }}
#{SPLASH_ID} .owpp-splash-side {{ width: 360px; flex: none; padding: 16px 20px;
  border-right: 1px solid #dee2e6; box-sizing: border-box; }}
#{SPLASH_ID} .owpp-splash-side h1 {{ font-size: 17px; font-weight: 500; margin: 12px 0 14px; }}
#{SPLASH_ID} .owpp-splash-side p {{ font-size: 14px; line-height: 1.45; margin: 0 0 8px; }}
#{SPLASH_ID} .owpp-splash-bars {{ margin-left: auto; width: min(760px, calc(100vw - 360px));
  padding: 16px 4px; box-sizing: border-box; overflow: hidden; }}
#{SPLASH_ID} .owpp-splash-bars p {{ font-size: 14px; margin: 0 10px 6px; color: #495057; }}
#{SPLASH_ID}.{LINKED_CLASS} .owpp-splash-bars, #{SPLASH_ID} .owpp-splash-linked,
#{SPLASH_ID} .owpp-splash-stalled {{ display: none; }}
#{SPLASH_ID}.{LINKED_CLASS} .owpp-splash-linked,
#{SPLASH_ID}.owpp-stalled .owpp-splash-stalled {{ display: block; }}
@media (max-width: 800px) {{ #{SPLASH_ID} {{ flex-direction: column; overflow: auto; }}
  #{SPLASH_ID} .owpp-splash-side {{ width: auto; border-right: 0; }}
  #{SPLASH_ID} .owpp-splash-bars {{ width: 100%; margin: 0; }} }}
</style>"""

_SCRIPT = """<script>(function () {{
  var s = document.getElementById({id});
  var q = new URLSearchParams(location.search), keys = {keys};
  if (keys.some(function (k) {{ return q.has(k); }})) s.classList.add({linked});
  setTimeout(function () {{ s.classList.add('owpp-stalled'); }}, {stalled_ms});
}})();</script>"""


def default_caption(inputs: pa.DashInputs) -> str:
    """The line above the splash's bars: which setting they are of (plain text)."""
    return (f"Selection bars of the default setting: Pw = {inputs.Pw:g}, Qw = {inputs.Qw:g}, "
            f"P = {inputs.P:g}, Vt = {inputs.Vt:g} pu.")


def splash_markup(ctrl_svg: str, obs_svg: str, caption: str) -> str:
    """The splash element (style, markup and its inline script) around two drawn bar charts.

    Parameters
    ----------
    ctrl_svg, obs_svg : str
        ``<svg>`` markup of the controllability and observability bars
        (:func:`owpp_dash.figures.svg_bars.bars_svg`).
    caption : str
        Plain text above the bars (escaped here).

    Returns
    -------
    str
        HTML to put first in the page's ``<body>``.
    """
    keys = json.dumps(sorted({f.key for f in FIELDS}))
    script = _SCRIPT.format(id=json.dumps(SPLASH_ID), keys=keys, linked=json.dumps(LINKED_CLASS),
                            stalled_ms=int(STALLED_AFTER_S * 1000))
    return (f'{_STYLE}<div id="{SPLASH_ID}" role="status" aria-live="polite">'
            '<div class="owpp-splash-side"><h1>OWPP damping lab</h1>'
            "<p>Starting the dashboard…</p>"
            '<p class="owpp-splash-linked">Opening the settings of the link…</p>'
            '<p class="owpp-splash-stalled">This is taking long: the dashboard\'s server may '
            "not be reachable. Reload the page, or check that owpp-dash is running.</p></div>"
            f'<div class="owpp-splash-bars"><p>{html.escape(caption)}</p>'
            f"{BARS_FRAME.format(ctrl_svg)}{BARS_FRAME.format(obs_svg)}</div></div>{script}")


def splash_html() -> str:
    """The splash of the default setting: analysed now, drawn as the page draws its bars.

    Returns
    -------
    str
        :func:`splash_markup` of the defaults' bars, or ``""`` if the defaults are
        infeasible (nothing to show; the page then starts without a splash).
    """
    inputs = pa.DashInputs()
    result = pa.analyse(inputs)
    if not isinstance(result, pa.Analysis):
        return ""
    figs = bar_figures(result, result, Display())
    return splash_markup(bars_svg(figs["ctrl_bars"]), bars_svg(figs["obs_bars"]),
                         default_caption(inputs))
