"""Common pieces of every figure builder: the spec type, labels, colours, layout, JSON.

A *figure spec* is a plain dict ``{"data": [...], "layout": {...}}`` in
plotly's schema. Plain dicts are used instead of
``plotly.graph_objects.Figure`` because building and validating a ``Figure``
costs about 5 ms, a dict about 10 µs; a slider move redraws several figures
and the whole budget from the slider to the redrawn bars is 150 ms.
:func:`to_go` validates a spec (the unit tests do this for every builder, the
report does it for every figure it writes) and :class:`PrebuiltFigure` hands
a spec to viser.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from owpp_dash.content import names
from owpp_dash.page.plotly_bundle import require_page_traces

__all__ = [
    "FigureSpec",
    "INPUT_LABELS",
    "OUTPUT_LABELS",
    "CONTROLLER_COLORS",
    "PALETTE",
    "PrebuiltFigure",
    "PendingFigure",
    "to_go",
    "finite_list",
    "base_layout",
    "empty_figure",
    "GRID",
]

FigureSpec = dict[str, Any]
"""``{"data": [trace dict, ...], "layout": {...}}`` in plotly's schema."""

INPUT_LABELS: dict[str, str] = {
    k: names.describe(k) for k in ("M1", "delta1", "M2", "delta2", "Pw", "Qw", "Upss", "Pm", "Vref",
                                          "Efd_ref")}
"""Input key -> bar/legend label, e.g. ``"δ2 (inverter angle)"`` (:mod:`owpp_dash.content.names`)."""
OUTPUT_LABELS: dict[str, str] = {
    k: names.describe(k) for k in ("delta", "omega", "Pe", "Vt", "Vm", "V1", "Vdc", "Phvdc", "Qhvdc")}
"""Output key -> bar/legend label, e.g. ``"Vm (PCC voltage)"``, ``"P HVDC"``."""

CONTROLLER_COLORS: dict[str, str] = {
    "none": "#7f7f7f",
    "lead-lag": "#1f77b4",
    "neural": "#d62728",
}

PALETTE: tuple[str, ...] = ("#2b6cb0", "#c05621", "#2f855a", "#b7791f", "#6b46c1", "#c53030",
                            "#319795", "#97266d", "#4a5568")
"""Colours of named series (the k-th series takes ``PALETTE[k % len(PALETTE)]``)."""

GRID = "#dde3ea"
"""Grid-line colour of every axis."""

_FONT = {"family": "Inter, Helvetica, Arial, sans-serif", "size": 12}
STALE_COLOR = "#a0aec0"


class PrebuiltFigure:
    """A figure spec that viser's ``GuiPlotlyHandle.figure`` setter accepts.

    viser only calls ``figure.to_json()`` on what it is given; this object
    serialises the prepared dict once, skipping plotly's validation.

    Parameters
    ----------
    spec : dict
        ``{"data": [...], "layout": {...}}`` as built by this package.
    config : dict, optional
        plotly config sent with it (e.g. ``{"staticPlot": True}``), for a plot
        added without viser's own ``config`` (which re-parses the JSON of every
        figure to merge it in, and cannot take a :class:`PendingFigure`).
    """

    def __init__(self, spec: FigureSpec, config: dict[str, Any] | None = None) -> None:
        require_page_traces(spec.get("data", ()))
        self.spec = spec
        payload = spec if config is None else {**spec, "config": {**spec.get("config", {}),
                                                                  **config}}
        self._json = json.dumps(payload, allow_nan=False, default=_json_default)

    def to_json(self) -> str:
        """Return the JSON text of the spec (what viser sends to the browser)."""
        return self._json


class PendingFigure:
    """A plot's place before its first figure: viser's page draws nothing for it.

    viser sends an empty figure text as "render nothing", so the page spends
    no plotly drawing on a placeholder that the first analysis replaces a
    moment later (two bar charts, 50-130 ms each while a page loads). Not a
    :class:`PrebuiltFigure`: exports skip it.
    """

    spec = None

    def to_json(self) -> str:
        """The empty text (viser: draw nothing)."""
        return ""


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def to_go(spec: FigureSpec) -> Any:
    """Validate ``spec`` by building a ``plotly.graph_objects.Figure`` from it.

    Parameters
    ----------
    spec : dict
        A figure spec from this package.

    Returns
    -------
    plotly.graph_objects.Figure
        Raises ``ValueError`` if any property is invalid.
    """
    import plotly.graph_objects as go

    return go.Figure(spec)


def finite_list(values: np.ndarray | Sequence[float]) -> list[float | None]:
    """Floats as a JSON-safe list: NaN/inf become ``None`` (a gap in plotly)."""
    arr = np.asarray(values, dtype=float).ravel()
    return [float(v) if math.isfinite(v) else None for v in arr]


def base_layout(title: str, *, stale: bool = False, height_hint: int | None = None) -> dict:
    """The layout every figure starts from (title, font, margins, no legend).

    Parameters
    ----------
    title : str
        Figure title (plotly's HTML subset: ``<br>``, ``<sub>``).
    stale : bool
        Append "STALE" to the title, grey the plot area, add an explanation.
    height_hint : int, optional
        Figure height in px (default: the container's).
    """
    layout: dict[str, Any] = {
        "title": {"text": title + ("  — STALE" if stale else ""), "x": 0.02,
                  "font": {"size": 14}},
        "font": _FONT,
        "margin": {"l": 58, "r": 14, "t": 40, "b": 54},
        "paper_bgcolor": "#ffffff",
        "plot_bgcolor": "#f7f9fc" if not stale else "#edf0f4",
        "showlegend": False,
    }
    if height_hint is not None:
        layout["height"] = height_hint
    if stale:
        layout["annotations"] = [{
            "text": "STALE: last valid result, the current setting is infeasible",
            "xref": "paper", "yref": "paper", "x": 0.5, "y": 1.0, "yanchor": "bottom",
            "showarrow": False, "font": {"color": "#c53030", "size": 11},
        }]
    return layout


def empty_figure(title: str, message: str) -> FigureSpec:
    """A blank figure carrying only a centred message.

    Parameters
    ----------
    title : str
        Figure title.
    message : str
        Text shown in the middle (e.g. "run a simulation first").

    Returns
    -------
    dict
        Plotly figure spec.
    """
    layout = base_layout(title)
    layout["xaxis"] = {"visible": False}
    layout["yaxis"] = {"visible": False}
    layout["annotations"] = [{"text": message, "xref": "paper", "yref": "paper",
                              "x": 0.5, "y": 0.5, "showarrow": False,
                              "font": {"size": 13, "color": "#4a5568"}}]
    return {"data": [], "layout": layout}
