"""Bars of one measure per input (controllability) or per output (observability).

The dashboard draws one set of bars at the current operating point; the report
draws the same figure with one group of bars per operating condition (or per
model variant) on a log axis, where exact zeros are labelled instead of drawn.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .base import (
    GRID,
    INPUT_LABELS,
    OUTPUT_LABELS,
    PALETTE,
    STALE_COLOR,
    FigureSpec,
    base_layout,
    finite_list,
)

__all__ = ["measure_bars", "bottom_margin"]

_BAR_COLOR = "#2b6cb0"
_BAR_BEST = "#c05621"

Values = np.ndarray | Sequence[float]

_TICK_ANGLE = -30
"""Angle of the category labels, degrees."""


def bottom_margin(labels: Sequence[str], font_px: float = 12.0) -> int:
    """Bottom margin (px) that holds category labels slanted at 30 degrees.

    ``(40 + 2 n) * font_px / 12`` px for the longest label of ``n``
    characters: plotly's automargin measured 77 px for the 20 characters of
    "M1 (rectifier index)" and 75 px for the 18 of "V1 (wind terminal)" at
    12 px (this gives 80 and 76).

    Parameters
    ----------
    labels : sequence of str
        The category labels.
    font_px : float
        Font size of the labels, px.

    Returns
    -------
    int
        At least the base layout's 54 px.
    """
    n = max((len(t) for t in labels), default=0)
    return max(54, round((40 + 2 * n) * font_px / 12.0))


def _zero_mask(vals: np.ndarray, atol: float) -> np.ndarray:
    """True where a finite value has ``|v| <= atol``."""
    return np.isfinite(vals) & (np.abs(vals) <= atol)


def _texts(vals: np.ndarray, zero: np.ndarray) -> list[str]:
    return ["n/a" if not math.isfinite(v) else "0" if z else f"{v:.3g}"
            for v, z in zip(vals, zero, strict=True)]


def _as_groups(names: Sequence[str], values: Values | Mapping[str, Values]
               ) -> dict[str | None, np.ndarray]:
    groups = values if isinstance(values, Mapping) else {None: values}
    out: dict[str | None, np.ndarray] = {}
    for g, v in groups.items():
        arr = np.asarray(v, dtype=float).ravel()
        if arr.shape[0] != len(names):
            raise ValueError(f"{len(names)} names but {arr.shape[0]} values"
                             + (f" in group {g!r}" if g is not None else ""))
        out[g] = arr
    return out


def _zero_annotations(labels: list[str], zeros: dict[str | None, np.ndarray]) -> list[dict]:
    """'= 0' at the foot of each category whose value is an exact zero (log axes only)."""
    ann = []
    for k, label in enumerate(labels):
        hit = [g for g, z in zeros.items() if z[k]]
        if not hit:
            continue
        if len(hit) == len(zeros):
            text = "= 0"
        elif len(zeros) <= 2:
            text = " & ".join(str(g) for g in hit) + " = 0"
        else:                       # long group names would overlap: count them instead
            text = f"{len(hit)} of {len(zeros)} = 0"
        ann.append({"text": text, "x": label, "xref": "x", "y": 0.04, "yref": "y domain",
                    "showarrow": False, "font": {"size": 10, "color": "#555555"}})
    return ann


def _bar_colors(names: Sequence[str], group: str | None, k: int, highlight: str | None,
                stale: bool, group_colors: Mapping[str, str] | None) -> Any:
    if stale:
        return [STALE_COLOR] * len(names)
    if group is not None:
        return (group_colors or {}).get(group, PALETTE[k % len(PALETTE)])
    return [_BAR_BEST if highlight is not None and n == highlight else _BAR_COLOR for n in names]


def measure_bars(
    names: Sequence[str],
    values: Values | Mapping[str, Values],
    *,
    title: str,
    y_title: str,
    kind: str = "input",
    highlight: str | None = None,
    stale: bool = False,
    log_y: bool = False,
    zero_tol: float = 1e-9,
    zero_atol: float = 0.0,
    group_colors: Mapping[str, str] | None = None,
) -> FigureSpec:
    """Bar chart of one measure per input (controllability) or output (observability).

    Parameters
    ----------
    names : sequence of str
        Input or output names, one bar (or one group of bars) each, in display order.
    values : array_like, shape (n,), or mapping of str to array_like, shape (n,)
        The measure for each name (dimension as in ``y_title``). A mapping
        draws one trace per key (e.g. per operating condition), grouped, with a legend.
    title, y_title : str
        Figure and y-axis titles.
    kind : {"input", "output"}
        Selects the readable tick labels.
    highlight : str, optional
        Name whose bar is drawn in the accent colour (single set of bars only).
    stale : bool
        Grey the bars and say that they are stale.
    log_y : bool
        Logarithmic y axis: exact zeros are not drawn (``y`` is ``None``) and
        are labelled "= 0" at the foot of the axis.
    zero_tol, zero_atol : float
        A value is an exact zero when ``|v| <= max(zero_atol, zero_tol * max|v|)``
        (the maximum over every group); it is labelled "0" in the bar text.
    group_colors : mapping of str to str, optional
        Colour of each group (default: :data:`~owpp_dash.figures.base.PALETTE`).

    Returns
    -------
    dict
        Plotly figure spec with one ``bar`` trace per group whose ``y`` equals
        the values (on a log axis with the zeros as ``None``).
    """
    groups = _as_groups(names, values)
    allv = np.concatenate(list(groups.values())) if groups else np.zeros(0)
    finite = allv[np.isfinite(allv)]
    vmax = float(np.max(np.abs(finite))) if finite.size else 0.0
    atol = max(zero_atol, zero_tol * max(vmax, 1e-300))
    labels = [(INPUT_LABELS if kind == "input" else OUTPUT_LABELS).get(n, n) for n in names]
    zeros = {g: _zero_mask(v, atol) for g, v in groups.items()}
    data = []
    for k, (g, vals) in enumerate(groups.items()):
        y = np.where(zeros[g], np.nan, vals) if log_y else vals
        trace = {"type": "bar", "x": labels, "y": finite_list(y), "customdata": list(names),
                 "text": _texts(vals, zeros[g]), "textposition": "outside", "cliponaxis": False,
                 "marker": {"color": _bar_colors(names, g, k, highlight, stale, group_colors)},
                 "hovertemplate": ("%{x}: %{y:.4g}<extra></extra>" if g is None
                                   else "%{x}: %{text}<extra>" + g + "</extra>")}
        if g is not None:
            trace.update(name=g, legendgroup=g)
        data.append(trace)
    layout = base_layout(title, stale=stale)
    # Fixed margins, no automargin: plotly then draws a figure once, instead of
    # drawing it, measuring the tick labels and drawing it again (and a redraw
    # left pending that way outlived its plot when viser re-mounted it).
    layout["margin"] = {**layout["margin"], "b": bottom_margin(labels)}
    layout["xaxis"] = {"tickangle": _TICK_ANGLE, "automargin": False}
    layout["yaxis"] = {"title": {"text": y_title}, "gridcolor": GRID, "automargin": False,
                       **({"type": "log"} if log_y else {"rangemode": "tozero"})}
    if None not in groups:
        layout["showlegend"] = True
        layout["barmode"] = "group"
    if log_y:
        layout.setdefault("annotations", []).extend(_zero_annotations(labels, zeros))
    return {"data": data, "layout": layout}
