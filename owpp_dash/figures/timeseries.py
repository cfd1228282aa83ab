"""Time series: resampling runs onto one grid (uPlot) and static line charts (export, report)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .base import GRID, FigureSpec, base_layout, finite_list

__all__ = ["align_runs", "time_series_figure", "line_figure"]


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


def line_figure(
    title: str,
    x_title: str,
    y_title: str,
    traces: Mapping[str, tuple[np.ndarray, np.ndarray]],
    colors: Mapping[str, str] | None = None,
    *,
    log_x: bool = False,
    log_y: bool = False,
    markers: bool = False,
) -> FigureSpec:
    """A line chart of several named series ``y(x)``.

    Parameters
    ----------
    title, x_title, y_title : str
    traces : mapping of label to (x, y)
        One line each; NaN/inf are gaps.
    colors : mapping of label to colour, optional
    log_x, log_y : bool
        Logarithmic axes.
    markers : bool
        Draw a marker at every point too.

    Returns
    -------
    dict
        Plotly figure spec with one ``scatter`` trace per label, in order.
    """
    data = []
    for label, (x, y) in traces.items():
        tr: dict = {"type": "scatter", "mode": "lines+markers" if markers else "lines",
                    "name": label, "legendgroup": label, "x": finite_list(x), "y": finite_list(y)}
        if colors and label in colors:
            tr["line"] = {"color": colors[label]}
        data.append(tr)
    layout = base_layout(title)
    layout["showlegend"] = True
    layout["xaxis"] = {"title": {"text": x_title}, "gridcolor": GRID, **({"type": "log"} if log_x else {})}
    layout["yaxis"] = {"title": {"text": y_title}, "gridcolor": GRID, **({"type": "log"} if log_y else {})}
    return {"data": data, "layout": layout}


def time_series_figure(
    title: str,
    y_title: str,
    traces: Mapping[str, tuple[np.ndarray, np.ndarray]],
    colors: Mapping[str, str] | None = None,
) -> FigureSpec:
    """A static line chart of several time series (export and report).

    Parameters
    ----------
    title, y_title : str
    traces : mapping of label to (t, y)
        Time in s and the signal.
    colors : mapping of label to colour, optional

    Returns
    -------
    dict
        Plotly figure spec with one ``scatter`` line per trace (x axis "t (s)").
    """
    return line_figure(title, "t (s)", y_title, traces, colors)
