"""The Atlas view's map: ζ_min of one controller (or a difference) over a grid of operating points.

Plain arrays in (from :func:`owpp_model.atlas.small_signal_atlas`), a plotly
spec out; no physics. Drawn as square markers on cartesian axes (the page's
plotly bundle has no heatmap trace, see :mod:`owpp_dash.page.plotly_bundle`): one
marker per feasible cell coloured by its value on a diverging scale centred
at 0 (red: the closed loop is unstable there), infeasible cells as grey
crosses named with their limit, the current point as a star and the point the
fixed controllers were designed at as a diamond.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .base import GRID, FigureSpec, base_layout

__all__ = ["ATLAS_MAPS", "atlas_figure", "map_values", "share_above"]

ATLAS_MAPS: dict[str, tuple[str, ...]] = {
    "ζ_min without a damping controller": ("none",),
    "ζ_min with the PSS (designed at ◆)": ("pss",),
    "ζ_min with the lead-lag designed at ◆": ("lead_lag_fixed",),
    "ζ_min with the lead-lag re-designed in every cell": ("lead_lag_redesigned",),
    "re-designed minus fixed lead-lag (what adapting gains)": ("lead_lag_redesigned",
                                                               "lead_lag_fixed"),
}
"""The maps the view offers: label -> the controller (or the pair whose difference is shown)."""
_SCALE = [[0.0, "#b2182b"], [0.5, "#f7f7f7"], [1.0, "#2166ac"]]
"""Diverging colour scale: red below 0, white at 0, blue above."""
_SEQUENTIAL = [[0.0, "#b2182b"], [0.5, "#fddbc7"], [1.0, "#2166ac"]]
"""Sequential colour scale for a positive quantity (the CCT): red at 0, blue at the top."""


def map_values(zeta_min: np.ndarray, controllers: Sequence[str], label: str) -> np.ndarray:
    """The (n_x, n_y) values of map ``label`` of :data:`ATLAS_MAPS`.

    Parameters
    ----------
    zeta_min : ndarray, shape (n_c, n_x, n_y)
        ζ_min per controller (NaN where infeasible).
    controllers : sequence of str
        The controller of each first index.
    label : str
        A key of :data:`ATLAS_MAPS`.
    """
    keys = ATLAS_MAPS[label]
    first = zeta_min[list(controllers).index(keys[0])]
    return first if len(keys) == 1 else first - zeta_min[list(controllers).index(keys[1])]


def atlas_figure(x: np.ndarray, y: np.ndarray, values: np.ndarray, limits: np.ndarray,
                 feasible: np.ndarray, *,
                 x_label: str, y_label: str, title: str, current: tuple[float, float],
                 design: tuple[float, float], difference: bool = False,
                 stale: bool = False, quantity: str = "ζ_min", unit: str = "",
                 sequential_max: float | None = None,
                 notes: np.ndarray | None = None) -> FigureSpec:
    """The map as a plotly spec.

    Parameters
    ----------
    x, y : ndarray, shape (n_x,), (n_y,)
        Grid values of the two axes, pu.
    values : ndarray, shape (n_x, n_y)
        The cell values (ζ_min or a difference of two, dimensionless); NaN where infeasible.
    limits : ndarray of str, shape (n_x, n_y)
        The limit that makes a cell infeasible (``""`` where feasible).
    feasible : ndarray of bool, shape (n_x, n_y)
        Whether the cell has an operating point; a feasible cell without a value
        is one where the controller could not be designed (marked as such).
    x_label, y_label : str
        Axis titles with units.
    title : str
    current, design : (float, float)
        The current operating point and the fixed controllers' design point, in axis units.
    difference : bool
        Colour-bar title for a difference map (``Δ`` before ``quantity``).
    stale : bool
        Grey title marked STALE (the operating point moved on since).
    quantity, unit : str
        What the colour is (``"ζ_min"``, ``"CCT"``) and its unit (``""``, ``"s"``).
    sequential_max : float, optional
        Colour the values on a sequential scale from 0 (red) to this value
        (blue), e.g. the CCT search's upper bound; default: the diverging
        scale centred at 0.
    notes : ndarray of str, shape (n_x, n_y), optional
        A remark per cell shown on hover after the value (e.g. "at least").

    Returns
    -------
    dict
        ``data[0]``: the feasible cells (``customdata`` = [x, y] of each cell, for a click);
        ``data[1]``: the cells without a value (infeasible, or no design), ``text`` says
        which; ``data[2]``, ``data[3]``: the current and design point.
    """
    X, Y = np.meshgrid(x, y, indexing="ij")
    ok = np.isfinite(values)
    v = values[ok]
    span = float(np.max(np.abs(v))) if v.size else 1.0
    span = span if span > 0 else 1.0
    c_lo, c_hi, scale = (-span, span, _SCALE) if sequential_max is None else (
        0.0, float(sequential_max), _SEQUENTIAL)
    unit_s = f" {unit}" if unit else ""
    note = (np.full(values.shape, "", dtype=object) if notes is None else notes)[ok]
    size = max(4, int(round(min(560 / len(x), 360 / len(y)))) - 2)
    cells = {"type": "scatter", "mode": "markers", "name": "cells",
             "x": X[ok].tolist(), "y": Y[ok].tolist(),
             "customdata": np.column_stack([X[ok], Y[ok]]).tolist(),
             "marker": {"symbol": "square", "size": size, "color": v.tolist(),
                        "colorscale": scale, "cmin": c_lo, "cmax": c_hi,
                        "colorbar": {"title": {"text": ("Δ" if difference else "") + quantity
                                               + (f" ({unit})" if unit else "")},
                                     "thickness": 14}},
             "text": [str(t) for t in note],
             "hovertemplate": (f"{x_label} %{{x:.3f}}, {y_label} %{{y:.3f}}: "
                               f"%{{marker.color:.3f}}{unit_s} %{{text}}"
                               "<extra>click: move here</extra>"),
             "showlegend": False}
    bad = ~ok
    text = ["no value: the controller cannot be designed here" if f else
            f"infeasible: {lim or 'no operating point'}"
            for lim, f in zip(limits[bad], feasible[bad], strict=True)]
    infeasible = {"type": "scatter", "mode": "markers", "name": "✕ no operating point / no design",
                  "x": X[bad].tolist(), "y": Y[bad].tolist(), "text": text,
                  "marker": {"symbol": "x-thin", "size": max(4, size // 2),
                             "line": {"color": "#a0aec0", "width": 1}},
                  "hovertemplate": "%{text}<extra></extra>"}
    here = {"type": "scatter", "mode": "markers", "name": "current point",
            "x": [current[0]], "y": [current[1]],
            "marker": {"symbol": "star", "size": 16, "color": "#1a202c",
                       "line": {"color": "white", "width": 1}}}
    home = {"type": "scatter", "mode": "markers", "name": "design point ◆",
            "x": [design[0]], "y": [design[1]],
            "marker": {"symbol": "diamond-open", "size": 14, "color": "#1a202c",
                       "line": {"width": 2}}}
    layout = base_layout(title, stale=stale)
    pad_x = 0.5 * (x[1] - x[0]) if len(x) > 1 else 0.05
    pad_y = 0.5 * (y[1] - y[0]) if len(y) > 1 else 0.05
    layout["xaxis"] = {"title": {"text": x_label}, "range": [x[0] - pad_x, x[-1] + pad_x],
                       "gridcolor": GRID, "zeroline": False}
    layout["yaxis"] = {"title": {"text": y_label}, "range": [y[0] - pad_y, y[-1] + pad_y],
                       "gridcolor": GRID, "zeroline": False}
    layout["showlegend"] = True
    layout["legend"] = {"orientation": "h", "x": 0.0, "y": -0.18, "font": {"size": 11}}
    layout["margin"] = {"l": 60, "r": 10, "t": 48, "b": 80}
    return {"data": [cells, infeasible, here, home], "layout": layout}


def share_above(values: np.ndarray, threshold: float) -> float:
    """Fraction of the feasible cells with a value ≥ ``threshold`` (NaN if none is feasible)."""
    v = values[np.isfinite(values)]
    return float(np.mean(v >= threshold)) if v.size else math.nan

