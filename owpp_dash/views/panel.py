"""The view panel of one browser: tabs of figures and tables, built by one function.

:func:`build_views` makes the right-hand panel and returns :class:`Views`, a
dataclass of its output handles; :mod:`owpp_dash.views.render` writes into them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from owpp_dash import figures as fg
from owpp_dash.content import texts
from owpp_dash.pipeline import runs as pr
from owpp_dash.views.atlas_view import build_atlas_tab
from owpp_dash.views.control_view import ERR_UNIT
from owpp_dash.views.lesson_view import build_lesson_view
from owpp_dash.views.mode_controller_view import build_teaching_tab

__all__ = ["CEILING_SERIES", "LIMIT_SERIES", "Views", "build_views", "efd_series",
           "limit_series", "run_series", "u_series", "BarsView", "BARS_FRAME", "Selection",
           "build_selection",
           "SIM_SIGNALS", "SIM_UNITS",
           "LEARN_PLOTS", "KIND_COLORS", "U_CMD", "sim_scales"]

KIND_COLORS: dict[str, str] = {**fg.CONTROLLER_COLORS, "PSS": "#2f855a"}
"""Line colour of each controller kind (the figures' colours plus the PSS)."""

SIM_SIGNALS: dict[str, tuple[str, Callable[[dict[str, np.ndarray]], np.ndarray]]] = {
    "delta": ("δ load angle (deg)", lambda y: np.degrees(y["delta"])),
    "omega": ("Δω speed deviation (pu)", lambda y: y["omega"]),
    "Pe": ("Pe SG electrical power (pu)", lambda y: y["Pe"]),
    "Vdc": ("Vdc DC-link voltage (pu)", lambda y: y["Vdc"] if "Vdc" in y
            else np.full_like(y["omega"], np.nan)),
    "Efd": ("Efd field voltage (pu); dotted: the exciter ceiling, when on", lambda y: y["Efd"]),
    "I2": ("|I2| inverter current (pu), vector control only; dotted: the current limit, when on",
           lambda y: y["I2"] if "I2" in y else np.full_like(y["omega"], np.nan)),
    "u": ("u damping signal: applied (solid) and commanded (dashed), pu or rad",
          lambda y: y["u"]),
}
U_CMD: tuple[str, Callable[[dict[str, np.ndarray]], np.ndarray]] = (
    "u commanded by the controller (pu or rad)", lambda y: y.get("u_cmd", y["u"]))
"""The controller's command before the limits; the ``u`` chart shows it dashed beside the applied u."""
SIM_UNITS = {"delta": "deg", "omega": "pu", "Pe": "pu", "Vdc": "pu", "Efd": "pu", "I2": "pu",
             "u": "pu / rad"}
CEILING_SERIES = ("Efd_max", "Efd_min")
"""The Efd chart's two extra series after the runs': the exciter ceiling's limits."""
LIMIT_SERIES = {"Efd": CEILING_SERIES, "I2": ("I_max",)}
"""Each limited chart's extra series after the runs' (dotted limit lines)."""
_W_COLORS = ("#2b6cb0", "#3182ce", "#63b3ed", "#90cdf4", "#c53030", "#e53e3e", "#fc8181",
             "#feb2b2")
LEARN_PLOTS: dict[str, tuple[str, tuple[dict[str, Any], ...]]] = {
    "omega": ("Δω: plant vs identifier (pu)", (
        {"label": "plant Δω", "stroke": "#2d3748", "width": 1.5},
        {"label": "identifier Δω̂", "stroke": "#dd6b20", "width": 1.5, "dash": (6, 3)})),
    "e_id": (f"identifier error |Δω − Δω̂| ({ERR_UNIT})", (
        {"label": "|Δω − Δω̂|", "stroke": "#c05621", "width": 1.5},)),
    "weights": ("output-layer weights (dimensionless)", tuple(
        {"label": (f"identifier w{i + 1}" if i < 4 else f"controller w{i - 3}"),
         "stroke": _W_COLORS[i], "width": 1.2} for i in range(8))),
    "u": ("neural damping signal u (pu or rad)", (
        {"label": "u", "stroke": fg.CONTROLLER_COLORS["neural"], "width": 1.5},)),
}
_UPLOT = {"scales": {"x": {"time": False}, "y": {"auto": True}}, "height": 190,
          "padding": (14, 24, 0, 0)}


def sim_scales(t_end: float) -> dict[str, Any]:
    """uPlot scales of a simulation (and a neural learning) chart: x fixed to [0, t_end] s,
    y automatic.

    A static x range, not viser's automatic one: viser keeps the x bounds
    *relative* to the data across updates, and when a chart is rebuilt (its
    series change, e.g. a run's label gains "(pole_slip)") it can read unset
    bounds as [0, 1] and show only the first second of a 20 s run.
    """
    return {"x": {"time": False, "range": (0.0, float(t_end))}, "y": {"auto": True}}


BARS_FRAME = ('<div class="owpp-bars" style="border:1px solid var(--mantine-color-default-border,'
              '#dee2e6);border-radius:var(--mantine-radius-default,4px);'
              'margin:var(--mantine-spacing-xs,10px);padding:2px 0;background:#fff">{}</div>')
"""The box around a Selection bar chart (viser's frame of a plot: its border and margins)."""


class BarsView:
    """A Selection bar chart: the spec it shows, drawn as SVG in an HTML element.

    Parameters
    ----------
    html : viser.GuiHtmlHandle
        The element the SVG goes into (empty until the first analysis).
    """

    def __init__(self, html: viser.GuiHtmlHandle) -> None:
        self.html = html
        self._spec: dict[str, Any] | None = None

    def show(self, spec: dict[str, Any]) -> None:
        """Draw a single-set :func:`~owpp_dash.figures.measure_bars` spec."""
        content = BARS_FRAME.format(fg.bars_svg(spec))
        self._spec = spec
        self.html.content = content

    @property
    def figure(self) -> fg.PrebuiltFigure | None:
        """The spec shown (as the plotly views hold theirs), ``None`` before the first."""
        return None if self._spec is None else fg.PrebuiltFigure(self._spec)


@dataclass
class Views:
    """The output elements of one browser's view panel (viser handles)."""

    panel: Any
    fig_ctrl: BarsView
    fig_obs: BarsView
    fig_eig: viser.GuiPlotlyHandle
    modes_md: viser.GuiMarkdownHandle
    ranking_md: viser.GuiMarkdownHandle
    ranking_sort: viser.GuiDropdownHandle[str]
    best_md: viser.GuiMarkdownHandle
    fig_sweep: viser.GuiPlotlyHandle
    sim_plots: dict[str, viser.GuiUplotHandle]
    metrics_md: viser.GuiMarkdownHandle
    learn_plots: dict[str, viser.GuiUplotHandle]
    learn_md: viser.GuiMarkdownHandle
    op_md: viser.GuiMarkdownHandle
    lessons: Any = None
    """The Lessons tab (:class:`owpp_dash.views.lesson_view.LessonView`)."""
    teaching: Any = None
    """The Mode & controller tab (:class:`owpp_dash.views.mode_controller_view.TeachingView`)."""
    atlas: Any = None
    """The Atlas tab (:class:`owpp_dash.views.atlas_view.AtlasView`)."""

    def figures(self) -> dict[str, dict[str, Any]]:
        """The plotly specs the analysis figures show now, by export name."""
        out = {}
        for name, h in (("controllability", self.fig_ctrl), ("observability", self.fig_obs),
                        ("eigenvalues", self.fig_eig), ("sweep", self.fig_sweep)):
            if isinstance(h.figure, fg.PrebuiltFigure):
                out[name] = h.figure.spec
        if self.teaching is not None:
            out.update(self.teaching.figures())
        return out


def _plotly(gui: viser.GuiApi, title: str, aspect: float) -> viser.GuiPlotlyHandle:
    return gui.add_plotly(fg.PrebuiltFigure(  # type: ignore[arg-type]
        fg.empty_figure(title, "computing…")), aspect=aspect)


def _bars(gui: viser.GuiApi) -> BarsView:
    """A Selection bar chart: nothing drawn until the first analysis (the tab shown when a
    page opens), then SVG (:func:`~owpp_dash.figures.bars_svg`, set by the renderer)."""
    return BarsView(gui.add_html(""))


def _sim_tab(gui: viser.GuiApi, panel: Any) -> dict[str, Any]:
    with panel.add_tab("Simulation", viser.Icon.ACTIVITY):
        gui.add_markdown(texts.TEACH_SIM)
        # No NaN here: uPlot draws nothing for a series that starts with NaN.
        plots = {}
        for key, (label, _fn) in SIM_SIGNALS.items():
            series = (u_series({}, set()) if key == "u" else
                      limit_series(key, {}, set(), False) if key in LIMIT_SERIES
                      else run_series({}, set()))
            empty = (np.array([0.0, 20.0]), *(np.zeros(2) for _ in series[1:]))
            plots[key] = gui.add_uplot(empty, series, title=label,
                                       axes=({"label": "t (s)", "size": 36},
                                             {"label": SIM_UNITS[key], "size": 64}),
                                       **{**_UPLOT, "scales": sim_scales(20.0)})
        gui.add_markdown("**Metrics of the finished runs** (★ the best of each row)")
        metrics = gui.add_markdown(fg.metrics_table({}, {}))
    return {"sim_plots": plots, "metrics_md": metrics}


def _learn_tab(gui: viser.GuiApi, panel: Any) -> dict[str, Any]:
    with panel.add_tab("Neural learning", viser.Icon.BRAIN):
        gui.add_markdown(texts.TEACH_NEURAL)
        plots = {key: gui.add_uplot((np.array([0.0, 20.0]), *(np.zeros(2) for _ in series)),
                                    ({"label": "t (s)"}, *series), title=label,
                                    axes=({"label": "t (s)", "size": 36}, {"size": 64}),
                                    **{**_UPLOT, "scales": sim_scales(20.0)})
                 for key, (label, series) in LEARN_PLOTS.items()}
        md = gui.add_markdown("_Run the neural controller to see it learn._")
    return {"learn_plots": plots, "learn_md": md}


@dataclass
class Selection:
    """The view panel with its first tab, *Selection*: the page's first picture."""

    panel: Any
    fig_ctrl: BarsView
    fig_obs: BarsView


def build_selection(gui: viser.GuiApi) -> Selection:
    """The view panel (right dock) and its Selection tab (sent before the other tabs)."""
    panel = gui.add_panel()
    # Dock before adding content: docking later re-mounts the plots, and plotly
    # then throws on a pending auto-margin redraw of the purged plot.
    panel.dock_right()
    panel.set_width(760)
    with panel.add_tab("Selection", viser.Icon.CHART_BAR):
        gui.add_markdown(texts.TEACH_SELECTION)
        return Selection(panel, _bars(gui), _bars(gui))


def build_views(gui: viser.GuiApi, first: Selection) -> Views:
    """Add the other tabs of the view panel after ``first`` (:func:`build_selection`)."""
    panel = first.panel
    h: dict[str, Any] = {"panel": panel, "fig_ctrl": first.fig_ctrl, "fig_obs": first.fig_obs}
    with panel.add_tab("Modes", viser.Icon.CHART_DOTS):
        gui.add_markdown(texts.TEACH_MODES)
        h["fig_eig"] = _plotly(gui, "Eigenvalues", 0.75)
        h["modes_md"] = gui.add_markdown("")
    h["teaching"] = build_teaching_tab(gui, panel)
    with panel.add_tab("Ranking", viser.Icon.LIST_NUMBERS):
        gui.add_markdown(texts.TEACH_RANKING)
        h["ranking_sort"] = gui.add_dropdown("Sort by", tuple(fg.RANKING_SORTS))
        h["ranking_md"] = gui.add_markdown("")
        gui.add_markdown(texts.TEACH_BEST_PAIR)
        h["best_md"] = gui.add_markdown("_Press **Best pair** in the control panel._")
    with panel.add_tab("Sweep", viser.Icon.CHART_LINE):
        gui.add_markdown(texts.TEACH_SWEEP)
        h["fig_sweep"] = _plotly(gui, "Fig. 3 sweep", 1.0)
    h["atlas"] = build_atlas_tab(gui, panel)
    h.update(_sim_tab(gui, panel))
    h.update(_learn_tab(gui, panel))
    with panel.add_tab("Operating point", viser.Icon.BOLT):
        gui.add_markdown(texts.TEACH_OP)
        h["op_md"] = gui.add_markdown("")
    with panel.add_tab("Lessons", viser.Icon.SCHOOL):
        h["lessons"] = build_lesson_view(gui)
    return Views(**h)


def run_series(labels: dict[str, str], present: set[str]) -> tuple[dict[str, Any], ...]:
    """uPlot series for one signal: time, then one line per controller kind.

    A kind without a run is hidden (``show: False``): uPlot draws nothing at
    all for a chart whose series starts with NaN, so absent runs are sent as
    zeros and hidden instead.
    """
    out: list[dict[str, Any]] = [{"label": "t (s)"}]
    for kind in pr.CONTROLLER_KINDS:
        out.append({"label": labels.get(kind, kind), "stroke": KIND_COLORS[kind],
                    "width": 1.6 if kind != "none" else 1.2, "show": kind in present})
    return tuple(out)


def limit_series(key: str, labels: dict[str, str], present: set[str], on: bool
                 ) -> tuple[dict[str, Any], ...]:
    """uPlot series of a limited chart (:data:`LIMIT_SERIES`): :func:`run_series`, then its
    limit lines (dotted grey, shown only when the limit is on): the exciter ceiling's upper
    and lower limit on the Efd chart, the current limit on the |I2| chart."""
    lines = tuple({"label": f"limit {name}", "stroke": "#718096", "width": 1.0,
                   "dash": (2, 3), "show": on} for name in LIMIT_SERIES[key])
    return (*run_series(labels, present), *lines)


def efd_series(labels: dict[str, str], present: set[str], ceiling: bool
               ) -> tuple[dict[str, Any], ...]:
    """uPlot series of the Efd chart (:func:`limit_series` of ``"Efd"``)."""
    return limit_series("Efd", labels, present, ceiling)


def u_series(labels: dict[str, str], present: set[str]) -> tuple[dict[str, Any], ...]:
    """uPlot series of the control signal: time, then per controller kind (without
    "none") the applied u (solid) and the commanded u (dashed)."""
    out: list[dict[str, Any]] = [{"label": "t (s)"}]
    for kind in pr.CONTROLLER_KINDS[1:]:
        lab = labels.get(kind, kind)
        out.append({"label": f"{lab} applied", "stroke": KIND_COLORS[kind], "width": 1.6,
                    "show": kind in present})
        out.append({"label": f"{lab} commanded", "stroke": KIND_COLORS[kind], "width": 1.0,
                    "dash": (5, 4), "show": kind in present})
    return tuple(out)
