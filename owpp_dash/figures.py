"""Pure builders of the dashboard's figures and tables.

Every function here takes plain numbers (numpy arrays, names, flags) computed
by ``owpp_model`` and returns a *plotly figure specification* as a plain dict
(``{"data": [...], "layout": {...}}``), a markdown string, or the tuple of
arrays a uPlot chart takes. No physics is done here: only layout, colours,
labels and the conversion rad -> deg for display.

Plain dicts are used instead of ``plotly.graph_objects.Figure`` because
building and validating a ``Figure`` costs about 5 ms, a dict about 10 µs;
a slider move redraws several figures and the whole budget from the slider to
the redrawn bars is 150 ms. :func:`to_go` validates a spec (the unit tests do
this for every builder) and :class:`PrebuiltFigure` hands a spec to viser.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "CONTROLLER_COLORS",
    "PrebuiltFigure",
    "to_go",
    "measure_bars",
    "eigen_map",
    "sweep_figure",
    "modes_table",
    "ranking_table",
    "metrics_table",
    "operating_point_table",
    "align_runs",
    "empty_figure",
    "time_series_figure",
]

FigureSpec = dict[str, Any]

INPUT_LABELS: dict[str, str] = {
    "M1": "M1 (rectifier index)",
    "delta1": "δ1 (rectifier angle)",
    "M2": "M2 (inverter index)",
    "delta2": "δ2 (inverter angle)",
    "Pw": "Pw (wind P)",
    "Qw": "Qw (wind Q)",
    "Upss": "Upss (PSS input)",
    "Pm": "Pm",
    "Vref": "Vref",
}
OUTPUT_LABELS: dict[str, str] = {
    "delta": "δ (load angle)",
    "omega": "Δω (speed)",
    "Pe": "Pe (SG power)",
    "Vt": "Vt (SG terminal)",
    "Vm": "Vm (PCC voltage)",
    "V1": "V1 (wind terminal)",
    "Vdc": "Vdc (DC voltage)",
    "Phvdc": "P HVDC",
    "Qhvdc": "Q HVDC",
}

CONTROLLER_COLORS: dict[str, str] = {
    "none": "#7f7f7f",
    "lead-lag": "#1f77b4",
    "neural": "#d62728",
}

_FONT = {"family": "Inter, Helvetica, Arial, sans-serif", "size": 12}
_BAR_COLOR = "#2b6cb0"
_BAR_BEST = "#c05621"
_STALE_COLOR = "#a0aec0"


class PrebuiltFigure:
    """A figure spec that viser's ``GuiPlotlyHandle.figure`` setter accepts.

    viser only calls ``figure.to_json()`` on what it is given; this object
    serialises the prepared dict once, skipping plotly's validation.

    Parameters
    ----------
    spec : dict
        ``{"data": [...], "layout": {...}}`` as built by this module.
    """

    def __init__(self, spec: FigureSpec) -> None:
        self.spec = spec
        self._json = json.dumps(spec, allow_nan=False, default=_json_default)

    def to_json(self) -> str:
        """Return the JSON text of the spec (what viser sends to the browser)."""
        return self._json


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
        A figure spec from this module.

    Returns
    -------
    plotly.graph_objects.Figure
        Raises ``ValueError`` if any property is invalid.
    """
    import plotly.graph_objects as go

    return go.Figure(spec)


def _finite_list(values: np.ndarray | Sequence[float]) -> list[float | None]:
    """Floats as a JSON-safe list: NaN/inf become ``None`` (a gap in plotly)."""
    arr = np.asarray(values, dtype=float).ravel()
    return [float(v) if math.isfinite(v) else None for v in arr]


def _base_layout(title: str, *, stale: bool = False, height_hint: int | None = None) -> dict:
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
    layout = _base_layout(title)
    layout["xaxis"] = {"visible": False}
    layout["yaxis"] = {"visible": False}
    layout["annotations"] = [{"text": message, "xref": "paper", "yref": "paper",
                              "x": 0.5, "y": 0.5, "showarrow": False,
                              "font": {"size": 13, "color": "#4a5568"}}]
    return {"data": [], "layout": layout}


def measure_bars(
    names: Sequence[str],
    values: np.ndarray | Sequence[float],
    *,
    title: str,
    y_title: str,
    kind: str = "input",
    highlight: str | None = None,
    stale: bool = False,
    log_y: bool = False,
    zero_tol: float = 1e-9,
) -> FigureSpec:
    """Bar chart of one measure per input (controllability) or output (observability).

    Parameters
    ----------
    names : sequence of str
        Input or output names, one bar each, in display order.
    values : array_like, shape (n,)
        The measure for each name (dimension as in ``y_title``).
    title, y_title : str
        Figure and y-axis titles.
    kind : {"input", "output"}
        Selects the readable tick labels.
    highlight : str, optional
        Name whose bar is drawn in the accent colour (the chosen actuator or
        measurement).
    stale : bool
        Grey the bars and say that they are stale.
    log_y : bool
        Logarithmic y axis (zeros are then drawn at the bottom with a label).
    zero_tol : float
        Values with ``|v| <= zero_tol * max|v|`` are labelled "0" in the text.

    Returns
    -------
    dict
        Plotly figure spec with one ``bar`` trace whose ``y`` equals ``values``.
    """
    vals = np.asarray(values, dtype=float).ravel()
    if vals.shape[0] != len(names):
        raise ValueError(f"{len(names)} names but {vals.shape[0]} values")
    labels = INPUT_LABELS if kind == "input" else OUTPUT_LABELS
    finite = vals[np.isfinite(vals)]
    vmax = float(np.max(np.abs(finite))) if finite.size else 0.0
    text = []
    for v in vals:
        if not math.isfinite(v):
            text.append("n/a")
        elif abs(v) <= zero_tol * max(vmax, 1e-300):
            text.append("0")
        else:
            text.append(f"{v:.3g}")
    colors = []
    for n in names:
        if stale:
            colors.append(_STALE_COLOR)
        elif highlight is not None and n == highlight:
            colors.append(_BAR_BEST)
        else:
            colors.append(_BAR_COLOR)
    layout = _base_layout(title, stale=stale)
    layout["xaxis"] = {"tickangle": -30, "automargin": True}
    layout["yaxis"] = {"title": {"text": y_title}, "rangemode": "tozero",
                       "gridcolor": "#dde3ea", "automargin": True}
    if log_y:
        layout["yaxis"] = {"title": {"text": y_title}, "type": "log",
                           "gridcolor": "#dde3ea", "automargin": True}
    trace = {
        "type": "bar",
        "x": [labels.get(n, n) for n in names],
        "y": _finite_list(vals),
        "customdata": list(names),
        "text": text,
        "textposition": "outside",
        "cliponaxis": False,
        "marker": {"color": colors},
        "hovertemplate": "%{x}: %{y:.4g}<extra></extra>",
    }
    return {"data": [trace], "layout": layout}


def eigen_map(
    eigenvalues: np.ndarray,
    *,
    em_index: int,
    state_labels: Sequence[str] | None = None,
    damping_lines: Sequence[float] = (0.0, 0.05, 0.1, 0.15, 0.3),
    extra: Mapping[str, np.ndarray] | None = None,
    stale: bool = False,
) -> FigureSpec:
    """Eigenvalues in the complex plane with constant-damping rays.

    Parameters
    ----------
    eigenvalues : ndarray of complex, shape (n,)
        Eigenvalues of the linearised model, 1/s.
    em_index : int
        Index of the electromechanical mode (drawn large, red, with its
        conjugate).
    state_labels : sequence of str, optional
        Hover label for each eigenvalue (e.g. its dominant state).
    damping_lines : sequence of float
        Damping ratios ζ whose rays ``σ = -ζ |λ|`` are drawn.
    extra : mapping of str to ndarray of complex, optional
        Further named point sets (e.g. the closed loop with a controller).
    stale : bool
        Mark the figure stale.

    Returns
    -------
    dict
        Plotly figure spec; trace 0 holds all eigenvalues, trace 1 the EM pair.
    """
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    if not 0 <= em_index < lam.size:
        raise ValueError(f"em_index {em_index} outside 0..{lam.size - 1}")
    em = lam[em_index]
    hover = list(state_labels) if state_labels is not None else [""] * lam.size
    # A view that shows the EM mode well; faster modes sit to the left (zoom out).
    wmax = max(abs(em.imag) * 1.6, 2.0)
    re_em = em.real
    x_lo = min(-4.0, re_em * 2.0 - 1.0)
    x_hi = max(1.0, re_em * 1.5 + 0.5)
    far = [v for v in lam if v.real < x_lo or abs(v.imag) > wmax]
    data: list[dict[str, Any]] = []
    data.append({
        "type": "scatter", "mode": "markers", "name": "modes",
        "x": _finite_list(lam.real), "y": _finite_list(lam.imag),
        "text": hover,
        "marker": {"symbol": "x", "size": 9, "color": "#2d3748" if not stale else _STALE_COLOR},
        "hovertemplate": "σ=%{x:.3f} 1/s, ω=%{y:.3f} rad/s<br>%{text}<extra></extra>",
    })
    data.append({
        "type": "scatter", "mode": "markers", "name": "EM mode",
        "x": [float(em.real), float(em.real)], "y": [float(em.imag), float(-em.imag)],
        "marker": {"symbol": "circle-open", "size": 16, "line": {"width": 3},
                   "color": "#e53e3e" if not stale else _STALE_COLOR},
        "hovertemplate": "EM mode σ=%{x:.4f}, ω=%{y:.3f}<extra></extra>",
    })
    r = math.hypot(x_lo, wmax) * 1.5
    for z in damping_lines:
        if not 0.0 <= z < 1.0:
            raise ValueError(f"damping ratio {z} outside [0, 1)")
        s = -z * r
        w = math.sqrt(1.0 - z * z) * r
        data.append({
            "type": "scatter", "mode": "lines", "name": f"ζ = {z:g}",
            "x": [s, 0.0, s], "y": [w, 0.0, -w],
            "line": {"dash": "dot", "width": 1, "color": "#e53e3e" if z == 0 else "#a0aec0"},
            "hoverinfo": "skip", "showlegend": False,
        })
    for name, pts in (extra or {}).items():
        p = np.asarray(pts, dtype=complex).ravel()
        data.append({
            "type": "scatter", "mode": "lines+markers", "name": name,
            "x": _finite_list(p.real), "y": _finite_list(p.imag),
            "marker": {"symbol": "circle", "size": 4, "color": "#38a169"},
            "line": {"width": 1, "color": "#38a169"},
            "hovertemplate": name + ": σ=%{x:.3f}, ω=%{y:.3f}<extra></extra>",
        })
    layout = _base_layout("Eigenvalues (EM mode circled)", stale=stale)
    if extra:
        layout["showlegend"] = True
        layout["legend"] = {"x": 0.01, "y": 0.92, "xanchor": "left", "yanchor": "top",
                            "bgcolor": "rgba(255,255,255,0.85)", "font": {"size": 10}}
    zeta_em = -em.real / abs(em) if abs(em) > 0 else float("nan")
    fem = abs(em.imag) / (2 * math.pi)
    ann = layout.setdefault("annotations", [])
    ann.append({
        "text": f"EM mode: {em.real:.3f} ± j{abs(em.imag):.3f}  (f = {fem:.3f} Hz, "
                f"ζ = {zeta_em * 100:.2f} %)",
        "xref": "paper", "yref": "paper", "x": 0.01, "y": 0.99, "xanchor": "left",
        "yanchor": "top", "showarrow": False, "bgcolor": "rgba(255,255,255,0.85)",
        "font": {"color": "#c53030" if em.real > 0 else "#2f855a"},
    })
    for k, z in enumerate(zz for zz in damping_lines if zz > 0):
        # Staggered heights so that the labels of close rays do not overlap.
        yk = wmax * (0.95 - 0.08 * (k % 3))
        ann.append({"text": f"ζ={z:g}", "x": -z * yk / math.sqrt(1 - z * z), "y": yk,
                    "showarrow": False, "xanchor": "right",
                    "font": {"size": 10, "color": "#718096"}})
    if far:
        ann.append({"text": f"{len(far)} faster mode(s) outside the view: zoom out",
                    "xref": "paper", "yref": "paper", "x": 0.01, "y": 0.01,
                    "xanchor": "left", "yanchor": "bottom", "showarrow": False,
                    "font": {"size": 10, "color": "#718096"}})
    layout["xaxis"] = {"title": {"text": "real part σ (1/s)"}, "range": [x_lo, x_hi],
                       "zeroline": True, "zerolinecolor": "#4a5568", "gridcolor": "#dde3ea"}
    layout["yaxis"] = {"title": {"text": "imaginary part ω (rad/s)"}, "range": [-wmax, wmax],
                       "zeroline": True, "zerolinecolor": "#4a5568", "gridcolor": "#dde3ea"}
    return {"data": data, "layout": layout}


_PALETTE = ("#2b6cb0", "#c05621", "#2f855a", "#b7791f", "#6b46c1", "#c53030", "#319795",
            "#97266d", "#4a5568")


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
        region is shaded and labelled.
    x_title : str
        Axis title of the swept quantity.
    current_x : float, optional
        The dashboard's current value; drawn as a vertical line.
    measure_name : str
        Name of the measure the curves show (in the title).
    stale : bool
        Mark the figure stale.

    Returns
    -------
    dict
        Plotly spec with three stacked panels sharing the x axis.
    """
    xs = np.asarray(x, dtype=float).ravel()
    ok = np.asarray(feasible, dtype=bool).ravel()
    if ok.shape != xs.shape:
        raise ValueError("feasible must have the shape of x")

    def masked(v: np.ndarray) -> list[float | None]:
        arr = np.asarray(v, dtype=float).ravel()
        if arr.shape != xs.shape:
            raise ValueError("every swept measure must have the shape of x")
        return _finite_list(np.where(ok, arr, np.nan))

    data: list[dict[str, Any]] = []
    xl = _finite_list(xs)
    for i, (name, v) in enumerate(controllability.items()):
        data.append({"type": "scatter", "mode": "lines", "name": INPUT_LABELS.get(name, name),
                     "x": xl, "y": masked(v), "xaxis": "x", "yaxis": "y",
                     "legendgroup": "in", "line": {"color": _PALETTE[i % len(_PALETTE)]}})
    for i, (name, v) in enumerate(observability.items()):
        data.append({"type": "scatter", "mode": "lines", "name": OUTPUT_LABELS.get(name, name),
                     "x": xl, "y": masked(v), "xaxis": "x2", "yaxis": "y2",
                     "legendgroup": "out",
                     "line": {"color": _PALETTE[i % len(_PALETTE)], "dash": "dash"}})
    data.append({"type": "scatter", "mode": "lines+markers", "name": "EM damping ζ (%)",
                 "x": xl, "y": masked(np.asarray(damping, dtype=float) * 100.0),
                 "xaxis": "x3", "yaxis": "y3", "marker": {"size": 4},
                 "line": {"color": "#c53030"}, "showlegend": False})
    layout = _base_layout(f"Fig. 3 sweep around the current point — {measure_name}",
                          stale=stale)
    layout["showlegend"] = True
    layout["legend"] = {"font": {"size": 10}, "x": 1.01, "y": 1.0, "tracegroupgap": 40}
    layout["margin"] = {"l": 58, "r": 10, "t": 40, "b": 48}
    layout["xaxis"] = {"anchor": "y", "matches": "x3", "showticklabels": False,
                       "gridcolor": "#dde3ea"}
    layout["xaxis2"] = {"anchor": "y2", "matches": "x3", "showticklabels": False,
                        "gridcolor": "#dde3ea"}
    layout["xaxis3"] = {"anchor": "y3", "title": {"text": x_title}, "gridcolor": "#dde3ea"}
    layout["yaxis"] = {"domain": [0.68, 1.0], "title": {"text": "controll."},
                       "gridcolor": "#dde3ea"}
    layout["yaxis2"] = {"domain": [0.35, 0.65], "title": {"text": "observ."},
                        "gridcolor": "#dde3ea"}
    layout["yaxis3"] = {"domain": [0.0, 0.30], "title": {"text": "ζ EM (%)"},
                        "zeroline": True, "zerolinecolor": "#c53030", "gridcolor": "#dde3ea"}
    shapes: list[dict[str, Any]] = []
    # Shade maximal runs of infeasible points.
    if xs.size >= 2 and not ok.all():
        dx = float(np.median(np.diff(xs))) if xs.size > 1 else 0.0
        i = 0
        while i < xs.size:
            if not ok[i]:
                j = i
                while j + 1 < xs.size and not ok[j + 1]:
                    j += 1
                shapes.append({"type": "rect", "xref": "x3", "yref": "paper",
                               "x0": float(xs[i] - dx / 2), "x1": float(xs[j] + dx / 2),
                               "y0": 0, "y1": 1, "fillcolor": "rgba(229,62,62,0.10)",
                               "line": {"width": 0}, "layer": "below"})
                i = j + 1
            else:
                i += 1
        layout.setdefault("annotations", []).append({
            "text": "shaded: no feasible operating point", "xref": "paper", "yref": "paper",
            "x": 1.0, "y": -0.12, "xanchor": "right", "showarrow": False,
            "font": {"size": 10, "color": "#c53030"}})
    if current_x is not None and math.isfinite(current_x):
        shapes.append({"type": "line", "xref": "x3", "yref": "paper", "x0": current_x,
                       "x1": current_x, "y0": 0, "y1": 1,
                       "line": {"color": "#2d3748", "width": 1.5, "dash": "dash"}})
    layout["shapes"] = shapes
    return {"data": data, "layout": layout}


def _md_escape(s: str) -> str:
    return s.replace("|", "\\|")


def modes_table(
    eigenvalues: np.ndarray,
    damping: np.ndarray,
    freq_hz: np.ndarray,
    dominant: Sequence[str],
    *,
    em_index: int,
    stale: bool = False,
) -> str:
    """Markdown table of the modes (one row per complex pair or real mode).

    Parameters
    ----------
    eigenvalues : ndarray of complex, shape (n,)
    damping : ndarray, shape (n,)
        Damping ratios (fraction).
    freq_hz : ndarray, shape (n,)
        Damped frequencies, Hz.
    dominant : sequence of str, length n
        The dominant states of each mode (from the participation factors).
    em_index : int
        Index of the EM mode (marked).
    stale : bool
        Prefix a STALE marker.

    Returns
    -------
    str
        Markdown; conjugates with negative imaginary part are omitted.
    """
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    rows = ["| | eigenvalue (1/s) | f (Hz) | ζ (%) | dominant states |",
            "|---|---|---|---|---|"]
    order = np.argsort(-lam.real)
    for i in order:
        v = lam[i]
        if v.imag < -1e-12:
            continue
        mark = "**EM**" if i == em_index or (abs(lam[i] - np.conj(lam[em_index])) < 1e-12
                                             ) else ""
        eig = f"{v.real:.3f} ± j{v.imag:.3f}" if v.imag > 1e-12 else f"{v.real:.3f}"
        z = damping[i]
        zs = f"{z * 100:.2f}" if math.isfinite(z) else "–"
        rows.append(f"| {mark} | {eig} | {freq_hz[i]:.3f} | {zs} | "
                    f"{_md_escape(dominant[i])} |")
    head = "**STALE** (last valid result)\n\n" if stale else ""
    return head + "\n".join(rows)


def ranking_table(
    pairs: Sequence[tuple[str, str]],
    score: np.ndarray,
    residue_mag: np.ndarray,
    residue_deg: np.ndarray,
    *,
    top: int = 10,
    stale: bool = False,
) -> str:
    """Markdown table of the best input-output pairs.

    Parameters
    ----------
    pairs : sequence of (input, output)
        Pairs in ranked order (best first).
    score : ndarray, shape (n,)
        The joint measure the ranking is by (dimensionless).
    residue_mag, residue_deg : ndarray, shape (n,)
        Residue magnitude and angle (degrees) of each pair at the EM mode.
    top : int
        Rows shown.
    stale : bool
        Prefix a STALE marker.

    Returns
    -------
    str
        Markdown.
    """
    rows = ["| # | input → output | joint measure | residue \\|R\\| | ∠R (°) |",
            "|---|---|---|---|---|"]
    for k, ((i, o), s, m, a) in enumerate(zip(pairs, score, residue_mag, residue_deg,
                                              strict=True)):
        if k >= top:
            break
        rows.append(f"| {k + 1} | {i} → {o} | {s:.3g} | {m:.3g} | {a:.1f} |")
    head = "**STALE** (last valid result)\n\n" if stale else ""
    return head + "\n".join(rows)


def metrics_table(metrics: Mapping[str, Mapping[str, float]], units: Mapping[str, str]) -> str:
    """Markdown table comparing the runs' metrics.

    Parameters
    ----------
    metrics : mapping of run label to mapping of metric name to value
        E.g. ``{"none": {"overshoot": 0.1, ...}, "lead-lag": {...}}``.
    units : mapping of metric name to unit string
        Column unit shown in the header.

    Returns
    -------
    str
        Markdown table, one row per run.
    """
    if not metrics:
        return "_No finished run yet._"
    names: list[str] = []
    for m in metrics.values():
        for k in m:
            if k not in names:
                names.append(k)
    head = "| run | " + " | ".join(
        f"{k} ({units[k]})" if units.get(k) else k for k in names) + " |"
    rows = [head, "|---" * (len(names) + 1) + "|"]
    for label, m in metrics.items():
        cells = []
        for k in names:
            v = m.get(k)
            if v is None:
                cells.append("–")
            elif isinstance(v, str):
                cells.append(v)
            elif isinstance(v, float) and not math.isfinite(v):
                cells.append("∞" if v > 0 else "–")
            else:
                cells.append(f"{v:.4g}")
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def operating_point_table(values: Mapping[str, float], units: Mapping[str, str]) -> str:
    """Compact two-column markdown table of operating-point quantities.

    Parameters
    ----------
    values : mapping of str to float
        Quantity -> value.
    units : mapping of str to str
        Quantity -> unit.

    Returns
    -------
    str
        Markdown.
    """
    rows = ["| quantity | value |", "|---|---|"]
    for k, v in values.items():
        u = units.get(k, "")
        rows.append(f"| {k} | {v:.4g} {u} |")
    return "\n".join(rows)


def align_runs(
    runs: Mapping[str, tuple[np.ndarray, np.ndarray]],
    t_grid: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """Resample several (t, y) traces onto one time grid for a uPlot chart.

    uPlot's aligned mode needs one shared x array. Each run is linearly
    interpolated onto ``t_grid``; beyond a run's last sample (a run still
    streaming, or stopped early) the values are NaN, which uPlot leaves out.

    Parameters
    ----------
    runs : mapping of label to (t, y)
        Each ``t`` increasing, s; ``y`` the same length.
    t_grid : ndarray, shape (n,)
        The shared grid, s.

    Returns
    -------
    tuple of ndarray
        ``(t_grid, y_run1, y_run2, ...)`` in the mapping's order.
    """
    tg = np.asarray(t_grid, dtype=float)
    out: list[np.ndarray] = [tg]
    for t, y in runs.values():
        t = np.asarray(t, dtype=float)
        y = np.asarray(y, dtype=float)
        if t.shape != y.shape:
            raise ValueError(f"t and y shapes differ: {t.shape} vs {y.shape}")
        if t.size == 0:
            out.append(np.full(tg.shape, np.nan))
            continue
        yi = np.interp(tg, t, y)
        yi[(tg > t[-1] + 1e-12) | (tg < t[0] - 1e-12)] = np.nan
        out.append(yi)
    return tuple(out)


def time_series_figure(
    title: str,
    y_title: str,
    traces: Mapping[str, tuple[np.ndarray, np.ndarray]],
    colors: Mapping[str, str] | None = None,
) -> FigureSpec:
    """A static line chart of several time series (for the export).

    Parameters
    ----------
    title, y_title : str
    traces : mapping of label to (t, y)
        Time in s and the signal.
    colors : mapping of label to colour, optional

    Returns
    -------
    dict
        Plotly figure spec with one ``scatter`` line per trace.
    """
    data = []
    for label, (t, y) in traces.items():
        tr: dict[str, Any] = {"type": "scatter", "mode": "lines", "name": label,
                              "x": _finite_list(t), "y": _finite_list(y)}
        if colors and label in colors:
            tr["line"] = {"color": colors[label]}
        data.append(tr)
    layout = _base_layout(title)
    layout["showlegend"] = True
    layout["xaxis"] = {"title": {"text": "t (s)"}, "gridcolor": "#dde3ea"}
    layout["yaxis"] = {"title": {"text": y_title}, "gridcolor": "#dde3ea"}
    return {"data": data, "layout": layout}
