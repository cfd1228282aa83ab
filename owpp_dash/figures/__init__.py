"""Pure builders of the figures and tables of the dashboard and the report.

Every function takes plain numbers (numpy arrays, names, flags) computed by
``owpp_model`` and returns a *plotly figure specification* as a plain dict
(``{"data": [...], "layout": {...}}``), a markdown string, or the tuple of
arrays a uPlot chart takes. No physics is done here: only layout, colours,
labels and the conversion rad -> deg for display. The dashboard hands the
specs to viser (:class:`PrebuiltFigure`); the report (:mod:`owpp_dash.report`)
validates them with :func:`to_go` and writes them as HTML, so one figure is
drawn by one function wherever it appears.

Modules, one kind of figure each:

- :mod:`.base`: the spec type, labels, colours, layout, JSON, :func:`to_go`;
- :mod:`.bars`: :func:`measure_bars` (controllability / observability);
- :mod:`.svg_bars`: :func:`bars_svg` (the page's single-set bars, as SVG);
- :mod:`.eigen`: :func:`eigen_map` and :func:`em_locus` (complex plane);
- :mod:`.sweep`: :func:`sweep_figure` (the Fig. 3 sweep);
- :mod:`.timeseries`: :func:`align_runs`, :func:`time_series_figure`, :func:`line_figure`;
- :mod:`.layout`: :func:`panels` (several specs as the panels of one figure);
- :mod:`.tables`: the markdown tables.
"""

from __future__ import annotations

from .bars import measure_bars
from .base import (
    CONTROLLER_COLORS,
    INPUT_LABELS,
    OUTPUT_LABELS,
    PALETTE,
    FigureSpec,
    PendingFigure,
    PrebuiltFigure,
    base_layout,
    empty_figure,
    finite_list,
    to_go,
)
from .base import _json_default as _json_default  # used by owpp_dash.server.app; not public
from .eigen import eigen_map, em_locus
from .layout import panels
from .svg_bars import bars_svg
from .sweep import infeasible_runs, sweep_figure
from .tables import (
    RANKING_SORTS,
    metrics_table,
    modes_table,
    operating_point_table,
    ranking_order,
    ranking_table,
)
from .timeseries import align_runs, line_figure, time_series_figure

__all__ = [
    "CONTROLLER_COLORS",
    "INPUT_LABELS",
    "OUTPUT_LABELS",
    "PALETTE",
    "FigureSpec",
    "PrebuiltFigure",
    "PendingFigure",
    "to_go",
    "base_layout",
    "finite_list",
    "empty_figure",
    "measure_bars",
    "bars_svg",
    "eigen_map",
    "em_locus",
    "sweep_figure",
    "infeasible_runs",
    "panels",
    "line_figure",
    "modes_table",
    "ranking_table",
    "ranking_order",
    "RANKING_SORTS",
    "metrics_table",
    "operating_point_table",
    "align_runs",
    "time_series_figure",
]

