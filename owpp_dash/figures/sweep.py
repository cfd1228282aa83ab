"""The Fig. 3 sweep: measures and the EM mode's damping against a swept quantity.

Stacked panels sharing the x axis: controllability per input, observability
per output, optionally the residue |R(ω, i)| per input, and the EM damping
ratio (with, optionally, its frequency). Infeasible points (no operating
point) are gaps in every curve and a shaded band.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .base import GRID, INPUT_LABELS, OUTPUT_LABELS, PALETTE, FigureSpec, base_layout, finite_list

__all__ = ["sweep_figure", "infeasible_runs"]


def infeasible_runs(feasible: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of infeasible points as inclusive index pairs ``(first, last)``."""
    ok = np.asarray(feasible, dtype=bool).ravel()
    runs: list[tuple[int, int]] = []
    i = 0
    while i < ok.size:
        if ok[i]:
            i += 1
            continue
        j = i
        while j + 1 < ok.size and not ok[j + 1]:
            j += 1
        runs.append((i, j))
        i = j + 1
    return runs


def _domains(n: int, gap: float = 0.05) -> list[tuple[float, float]]:
    """Vertical domains of ``n`` stacked panels, top first."""
    h = (1.0 - gap * (n - 1)) / n
    return [(max(0.0, 1.0 - k * (h + gap) - h), min(1.0, 1.0 - k * (h + gap))) for k in range(n)]


def _axes(layout: dict[str, Any], titles: Sequence[str], x_title: str, log_y: Sequence[bool],
          panel_titles: Sequence[str] | None) -> None:
    n = len(titles)
    for k, ((lo, hi), yt, log) in enumerate(zip(_domains(n), titles, log_y, strict=True), start=1):
        sfx = "" if k == 1 else str(k)
        last = k == n
        layout[f"xaxis{sfx}"] = {"anchor": f"y{sfx}", "gridcolor": GRID,
                                 **({"title": {"text": x_title}} if last else
                                    {"matches": f"x{n}", "showticklabels": False})}
        layout[f"yaxis{sfx}"] = {"domain": [lo, hi], "title": {"text": yt, "font": {"size": 11}},
                                 "gridcolor": GRID,
                                 **({"type": "log"} if log else {})}
        if panel_titles:
            layout.setdefault("annotations", []).append({
                "text": panel_titles[k - 1], "xref": "paper", "yref": "paper", "x": 0.5, "y": hi,
                "xanchor": "center", "yanchor": "bottom", "showarrow": False, "font": {"size": 12}})
    layout["yaxis" + ("" if n == 1 else str(n))].update(zeroline=True, zerolinecolor="#c53030")


def _infeasible_marks(xs: np.ndarray, ok: np.ndarray, xref: str, errors: Sequence[str] | None,
                      yaxis: str) -> tuple[list[dict], list[dict]]:
    """Shaded bands over the infeasible runs, and (with ``errors``) a hover marker per run."""
    shapes, marks = [], []
    dx = float(np.median(np.diff(xs))) if xs.size > 1 else 0.0
    for i, j in infeasible_runs(ok):
        shapes.append({"type": "rect", "xref": xref, "yref": "paper",
                       "x0": float(xs[i] - dx / 2), "x1": float(xs[j] + dx / 2),
                       "y0": 0, "y1": 1, "fillcolor": "rgba(229,62,62,0.10)",
                       "line": {"width": 0}, "layer": "below"})
        if errors is not None:
            marks.append({"type": "scatter", "mode": "markers", "name": "infeasible",
                          "x": [float(0.5 * (xs[i] + xs[j]))], "y": [0.0], "xaxis": xref,
                          "yaxis": yaxis, "showlegend": False, "hoverinfo": "text",
                          "hovertext": [html.escape(errors[i])],
                          "marker": {"symbol": "x", "color": "black", "size": 10}})
    return shapes, marks


SYMBOLS = ("circle", "square", "diamond", "triangle-up", "x", "cross", "star",
           "triangle-down", "pentagon")
"""Marker of the k-th curve of a panel: colour *and* shape tell the lines apart."""
GROUP_TITLES = {"in": "inputs (solid)", "out": "outputs (dashed)"}


def _curves(group: Mapping[str, np.ndarray], masked: Any, xl: list, axis: str, labels: Mapping,
            legendgroup: str, dash: str | None, show: bool, prefix: str = "") -> list[dict]:
    out = []
    for i, (name, v) in enumerate(group.items()):
        line = {"color": PALETTE[i % len(PALETTE)], **({"dash": dash} if dash else {})}
        out.append({"type": "scatter", "mode": "lines+markers",
                    "name": prefix + labels.get(name, name),
                    "x": xl, "y": masked(v), "xaxis": f"x{axis}", "yaxis": f"y{axis}",
                    "legendgroup": legendgroup, "line": line, "showlegend": show,
                    "marker": {"symbol": SYMBOLS[i % len(SYMBOLS)], "size": 6,
                               "maxdisplayed": 8},
                    **({"legendgrouptitle": {"text": GROUP_TITLES[legendgroup]}}
                       if show and i == 0 and legendgroup in GROUP_TITLES else {})})
    return out


def sweep_figure(
    x: np.ndarray,
    controllability: Mapping[str, np.ndarray],
    observability: Mapping[str, np.ndarray],
    damping: np.ndarray,
    feasible: np.ndarray,
    *,
    x_title: str,
    current_x: float | None = None,
    measure_name: str = "PBH σ_min",
    stale: bool = False,
    residues: Mapping[str, np.ndarray] | None = None,
    freq_hz: np.ndarray | None = None,
    errors: Sequence[str] | None = None,
    log_y: bool = False,
    zero_atol: float = 0.0,
    title: str | None = None,
    panel_titles: Sequence[str] | None = None,
    measure_unit: str = "σ_min",
) -> FigureSpec:
    """The Fig. 3 sweep: measures and EM damping against the swept quantity.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Swept values (e.g. wind-farm power Pw, pu).
    controllability : mapping of str to ndarray, shape (n,)
        Input name -> measure along the sweep.
    observability : mapping of str to ndarray, shape (n,)
        Output name -> measure along the sweep.
    damping : ndarray, shape (n,)
        EM-mode damping ratio along the sweep (fraction, drawn in %).
    feasible : ndarray of bool, shape (n,)
        False where no operating point exists; those points are gaps, and the
        region is shaded.
    x_title : str
        Axis title of the swept quantity.
    current_x : float, optional
        The dashboard's current value; drawn as a vertical line.
    measure_name : str
        Name of the measure the curves show (in the default title).
    stale : bool
        Mark the figure stale.
    residues : mapping of str to ndarray, shape (n,), optional
        Input name -> |R(ω, i)| along the sweep; adds a panel above the damping.
    freq_hz : ndarray, shape (n,), optional
        EM-mode frequency, Hz, drawn dashed on the damping panel.
    errors : sequence of str, length n, optional
        Why each point is infeasible ("" where feasible); one hover marker per
        infeasible run shows the first reason.
    log_y : bool
        Logarithmic measure panels; values ``<= zero_atol`` (exact zeros) are gaps.
    zero_atol : float
        Threshold of the exact zeros on log panels.
    title : str, optional
        Default: "Fig. 3 sweep around the current point — <measure_name>".
    panel_titles : sequence of str, optional
        A title above each panel.
    measure_unit : str
        The measure and its unit, under "controllability" / "observability"
        on the y axes (e.g. "σ_min, pu/rad mixed").

    Returns
    -------
    dict
        Plotly spec with three (four with ``residues``) stacked panels sharing
        the x axis; traces in the order controllability, observability,
        residues, damping, frequency, infeasible markers.
    """
    xs = np.asarray(x, dtype=float).ravel()
    ok = np.asarray(feasible, dtype=bool).ravel()
    if ok.shape != xs.shape:
        raise ValueError("feasible must have the shape of x")

    def masked(v: np.ndarray, measure: bool = True) -> list[float | None]:
        arr = np.asarray(v, dtype=float).ravel()
        if arr.shape != xs.shape:
            raise ValueError("every swept measure must have the shape of x")
        hide = ~ok | (log_y & measure & (np.abs(arr) <= zero_atol))
        return finite_list(np.where(hide, np.nan, arr))

    xl = finite_list(xs)
    n = 4 if residues is not None else 3
    data = _curves(controllability, masked, xl, "", INPUT_LABELS, "in", None, True)
    data += _curves(observability, masked, xl, "2", OUTPUT_LABELS, "out", "dash", True)
    if residues is not None:
        data += _curves(residues, masked, xl, "3", INPUT_LABELS, "in", None, False, "|R| ")
    zx = str(n)
    data.append({"type": "scatter", "mode": "lines+markers", "name": "EM damping ζ (%)",
                 "x": xl, "y": masked(np.asarray(damping, dtype=float) * 100.0, False),
                 "xaxis": f"x{zx}", "yaxis": f"y{zx}", "marker": {"size": 4},
                 "line": {"color": "#c53030"}, "showlegend": freq_hz is not None})
    if freq_hz is not None:
        data.append({"type": "scatter", "mode": "lines", "name": "EM f (Hz)", "x": xl,
                     "y": masked(freq_hz, False), "xaxis": f"x{zx}", "yaxis": f"y{zx}",
                     "line": {"dash": "dash", "color": "#555555"}})
    layout = base_layout(title or f"Fig. 3 sweep around the current point — {measure_name}",
                         stale=stale)
    layout["showlegend"] = True
    layout["legend"] = {"font": {"size": 10}, "x": 1.01, "y": 1.0, "tracegroupgap": 40}
    layout["margin"] = {"l": 58, "r": 10, "t": 40, "b": 48}
    titles = [f"controllability<br>{measure_unit}", f"observability<br>{measure_unit}",
              *(["|R(ω, i)|"] if residues is not None else []), "EM damping ζ (%)"]
    _axes(layout, titles, x_title, [log_y] * (n - 1) + [False], panel_titles)
    shapes: list[dict[str, Any]] = []
    if xs.size >= 2 and not ok.all():
        shapes, marks = _infeasible_marks(xs, ok, f"x{zx}", errors, f"y{zx}")
        data += marks
        layout.setdefault("annotations", []).append({
            "text": "shaded: no feasible operating point", "xref": "paper", "yref": "paper",
            "x": 1.0, "y": -0.12, "xanchor": "right", "showarrow": False,
            "font": {"size": 10, "color": "#c53030"}})
    if current_x is not None and math.isfinite(current_x):
        shapes.append({"type": "line", "xref": f"x{zx}", "yref": "paper", "x0": current_x,
                       "x1": current_x, "y0": 0, "y1": 1,
                       "line": {"color": "#2d3748", "width": 1.5, "dash": "dash"}})
    layout["shapes"] = shapes
    return {"data": data, "layout": layout}
