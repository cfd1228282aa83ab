"""The page's Selection bars drawn as SVG, from the same spec the report draws with plotly.

:func:`~owpp_dash.figures.bars.measure_bars` says what the chart shows
(labels, values, value texts, colours, titles, STALE); :func:`bars_svg` draws
a single-set spec as an inline SVG string, sent to the page as HTML. The page
then needs no plotly.js for its first picture, and a slider step redraws the
bars by replacing one element instead of a plotly layout pass (measured in
``benchmarks/bench_page_load.py`` and ``bench_browser_latency.py``).

The SVG carries what a test needs to check the drawing against the numbers:
``data-plot-id`` and ``data-meta`` (the spec's ``layout.meta`` as JSON) on the
root, ``data-name``, ``data-label`` and ``data-y`` (``repr`` of the value,
empty for "n/a") on each bar. The geometry is linear: a bar's height in the
viewBox is ``(y / y_top) * plot_height``.
"""

from __future__ import annotations

import html
import json
import math
import re
from typing import Any

from .base import GRID, FigureSpec

__all__ = ["VIEW_W", "VIEW_H", "bars_svg", "nice_ticks", "read_meta", "tick_text"]

VIEW_W = 720
"""Width of the SVG's viewBox (user units; the page scales it to the panel's width)."""
VIEW_H = 396
"""Height of the viewBox: aspect 0.55, as the plotly bars had."""
_M_LEFT, _M_RIGHT, _M_TOP = 64, 14, 44
_TEXT = "#2a3f5f"
_FONT = "Inter, Helvetica, Arial, sans-serif"
_CHAR_W = 6.6
"""Mean width of a 12 px character, user units (for the room the slanted labels need)."""
_HEADROOM = 1.12
"""The axis ends 12 % above the tallest bar, so that its value text fits."""


def nice_ticks(top: float, n: int = 5) -> list[float]:
    """Ticks 0, s, 2s, … up to ``top`` with a step s of 1, 2 or 5 × 10^k (about ``n`` of them).

    Parameters
    ----------
    top : float
        Upper end of the axis (> 0).
    n : int
        About how many intervals.

    Returns
    -------
    list of float
        Starting at 0, each ≤ ``top`` (to rounding).
    """
    if not (math.isfinite(top) and top > 0):
        return [0.0]
    raw = top / n
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1.0, 2.0, 5.0, 10.0) if m * mag >= raw * (1 - 1e-12))
    k_max = int(math.floor(top / step * (1 + 1e-9)))
    return [round(k * step, 12) for k in range(k_max + 1)]


_META_RE = re.compile(r"data-meta='([^']*)'")


def read_meta(markup: str) -> dict[str, Any] | None:
    """The ``layout.meta`` a chart drawn by :func:`bars_svg` carries (None if it carries none)."""
    m = _META_RE.search(markup)
    return None if m is None else json.loads(html.unescape(m.group(1)))


def tick_text(v: float) -> str:
    """A tick value as plotly writes it: ``0``, ``0.01``, ``0.15``, ``2``, ``1e-05``."""
    return "0" if v == 0 else f"{float(f'{v:.6g}'):g}"


def _t(x: float, y: float, text: str, *, size: float = 12, anchor: str = "middle",
       color: str = _TEXT, extra: str = "") -> str:
    return (f'<text x="{x:.1f}" y="{y:.1f}" font-size="{size}" text-anchor="{anchor}" '
            f'fill="{html.escape(color)}"{extra}>{html.escape(text)}</text>')


def _single_set(spec: FigureSpec) -> dict[str, Any]:
    data = spec.get("data", [])
    if len(data) != 1 or data[0].get("type") != "bar":
        raise ValueError(f"bars_svg draws one set of bars; the spec has {len(data)} traces "
                         "(grouped bars are drawn by plotly, in the report)")
    return data[0]


def _root(lay: dict[str, Any], title: str, y_top: float, y0: float, y1: float) -> str:
    """The ``<svg>`` tag: size, accessible name and the data a test reads back."""
    meta = lay.get("meta")
    tag = (f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {VIEW_W} {VIEW_H}" '
           f'width="100%" role="img" aria-label="{html.escape(title)}" '
           f'font-family="{_FONT}" style="display:block;height:auto"')
    if meta:
        tag += (f' data-plot-id="{html.escape(str(meta.get("id", "")))}" '
                f"data-meta='{html.escape(json.dumps(meta), quote=True)}'")
    return tag + f' data-y-top="{y_top!r}" data-plot-top="{y0}" data-plot-bottom="{y1}">'


def _notes(lay: dict[str, Any], x_mid: float, y0: float) -> list[str]:
    """The spec's notes above the plot area (e.g. the STALE line), in their colour."""
    return [_t(x_mid, y0 - 4, str(a.get("text", "")), size=11,
               color=str(a.get("font", {}).get("color", _TEXT)))
            for a in lay.get("annotations", []) if a.get("yref") == "paper"]


def _y_axis(ticks: list[float], y_title: str, y_top: float, x0: float, x1: float,
            y0: float, y1: float) -> list[str]:
    """Grid lines, tick values and the (rotated) axis title."""
    out = []
    for tv in ticks:
        ty = y1 - tv / y_top * (y1 - y0)
        out.append(f'<line x1="{x0}" x2="{x1}" y1="{ty:.1f}" y2="{ty:.1f}" stroke="{GRID}"/>')
        out.append(_t(x0 - 6, ty + 4, tick_text(tv), anchor="end"))
    ym = (y0 + y1) / 2
    out.append(_t(16, ym, y_title, extra=f' transform="rotate(-90 16 {ym:.1f})"'))
    return out


def _bar(cx: float, band: float, v: float | None, h: float, y1: float, *, label: str,
         name: str, text: str, color: str) -> list[str]:
    """One bar (with its value as a tooltip), its value text above it, its slanted label."""
    tip = f"{label}: {'n/a' if v is None else f'{v:.4g}'}"
    return [
        f'<rect class="owpp-bar" x="{cx - 0.4 * band:.2f}" y="{y1 - h:.3f}" '
        f'width="{0.8 * band:.2f}" height="{h:.3f}" fill="{html.escape(color)}" '
        f'data-name="{html.escape(name)}" data-label="{html.escape(label)}" '
        f'data-y="{"" if v is None else repr(v)}"><title>{html.escape(tip)}</title></rect>',
        _t(cx, y1 - h - 5, text, extra=' class="owpp-bar-text"'),
        _t(cx, y1 + 16, label, anchor="end",
           extra=f' class="owpp-tick" transform="rotate(-30 {cx:.1f} {y1 + 16:.1f})"'),
    ]


def bars_svg(spec: FigureSpec) -> str:
    """Draw a single-set :func:`~owpp_dash.figures.bars.measure_bars` spec as inline SVG.

    Parameters
    ----------
    spec : dict
        Plotly figure spec with one ``bar`` trace (``x`` labels, ``y`` values
        or ``None``, ``text``, ``customdata`` names, ``marker.color`` per bar),
        its ``layout.title``, ``layout.yaxis.title``, ``layout.margin.b`` (room
        for the slanted labels) and, optionally, ``layout.meta``.

    Returns
    -------
    str
        ``<svg>`` markup, ``viewBox 0 0 VIEW_W VIEW_H``, 100 % of its container's width.

    Raises
    ------
    ValueError
        If the spec has not exactly one bar trace, or a value is negative
        (the Selection measures are magnitudes).
    """
    tr = _single_set(spec)
    lay = spec.get("layout", {})
    labels = [str(x) for x in tr["x"]]
    ys = [None if v is None or not math.isfinite(float(v)) else float(v) for v in tr["y"]]
    if any(v is not None and v < 0 for v in ys):
        raise ValueError("bars_svg draws non-negative measures; a value is negative")
    texts = [str(t) for t in (tr.get("text") or ["" for _ in ys])]
    names = [str(n) for n in (tr.get("customdata") or labels)]
    colors = tr.get("marker", {}).get("color", "#2b6cb0")
    colors = list(colors) if isinstance(colors, list) else [colors] * len(ys)
    title = str(lay.get("title", {}).get("text", ""))
    n = max(len(ys), 1)
    # the first slanted label reaches left of its bar's centre by its width × cos 30°
    reach = (_CHAR_W * len(labels[0]) * math.cos(math.radians(30))
             - (VIEW_W - _M_LEFT - _M_RIGHT) / n / 2) if labels else 0.0
    x0, x1 = max(_M_LEFT, math.ceil(reach) + 4), VIEW_W - _M_RIGHT
    y0, y1 = _M_TOP, VIEW_H - int(lay.get("margin", {}).get("b", 80))   # plot top, axis line
    vmax = max((v for v in ys if v is not None), default=0.0)
    ticks = nice_ticks(vmax * _HEADROOM) if vmax > 0 else [0.0, 1.0]
    y_top = max(vmax * _HEADROOM, ticks[-1]) if vmax > 0 else 1.0
    out = [_root(lay, title, y_top, y0, y1), f"<title>{html.escape(title)}</title>",
           f'<rect x="{x0}" y="{y0}" width="{x1 - x0}" height="{y1 - y0}" '
           f'fill="{html.escape(str(lay.get("plot_bgcolor", "#f7f9fc")))}"/>',
           _t(14, 24, title, size=14, anchor="start"), *_notes(lay, (x0 + x1) / 2, y0),
           *_y_axis(ticks, str(lay.get("yaxis", {}).get("title", {}).get("text", "")), y_top,
                    x0, x1, y0, y1)]
    band = (x1 - x0) / n
    for k, v in enumerate(ys):
        h = 0.0 if v is None else v / y_top * (y1 - y0)
        out += _bar(x0 + (k + 0.5) * band, band, v, h, y1, label=labels[k], name=names[k],
                    text=texts[k], color=str(colors[k]))
    out.append(f'<line x1="{x0}" x2="{x1}" y1="{y1}" y2="{y1}" stroke="#444"/>')
    out.append("</svg>")
    return "".join(out)
