"""The *Atlas* tab: ζ_min of each controller over a grid of operating points around this one.

The map is :func:`owpp_model.atlas.small_signal_atlas` (batched, about 0.2 s for
the :data:`GRID_N` × :data:`GRID_N` cells here), computed on the session's own
atlas worker (latest wins) after each settled analysis while *Follow the
operating point* is ticked, or on *Compute*. The fixed PSS and lead-lag are
designed at the point the map is computed for (the ◆); the re-designed
lead-lag is designed again in every cell: the map "re-designed minus fixed"
shows what an adaptive design could gain at best, per cell.

A click on a cell writes its coordinates into the *Move to cell* box (a page
script, :data:`CLICK_JS`); the box can also be typed into ("0.9, 0.3"): the
two axis sliders are then set there.

The CCT maps (:mod:`owpp_dash.views.atlas_cct`) share the figure and the *Map*
choice; they are computed only on *Compute the CCT map*, on their own worker.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from owpp_dash import figures as fg
from owpp_dash.content import names, texts
from owpp_dash.controls.number_input import NumberInputError, parse_number
from owpp_dash.figures.atlas import ATLAS_MAPS, atlas_figure, map_values
from owpp_dash.page.page_script import run_script
from owpp_dash.pipeline.analysis import DashInputs
from owpp_dash.views import atlas_cct as cct
from owpp_model.atlas import AtlasMap, small_signal_atlas

log = logging.getLogger(__name__)

GRID_N = 24
"""Cells per axis of the live map."""
AXES: dict[str, tuple[str, str]] = {"Pw × P": ("Pw", "P"), "Pw × Qw": ("Pw", "Qw"),
                                    "P × Vt": ("P", "Vt")}
"""The axis pairs offered: label -> (x, y) condition names."""
AXIS_LABELS = {"Pw": "Pw wind P (pu)", "Qw": "Qw wind Q (pu)", "P": "P SG loading (pu)",
               "Vt": "Vt SG voltage (pu)"}
"""Axis titles, as the sliders name them."""

CLICK_JS = """
if (!window.__owppAtlasClick) {
  window.__owppAtlasClick = true;
  const hook = () => {
    for (const gd of document.querySelectorAll('.js-plotly-plot')) {
      const m = gd.layout && gd.layout.meta;
      if (!m || m.id !== 'atlas' || gd.__owppClick || typeof gd.on !== 'function') continue;
      gd.__owppClick = true;
      gd.on('plotly_click', (ev) => {
        const p = ev.points && ev.points[0];
        if (!p || !p.customdata) return;
        let node = Array.from(document.querySelectorAll('label')).find(
            l => l.textContent.trim() === 'Move to cell'), box = null;
        for (let k = 0; k < 6 && node && !box; k++) {    // as share_view: up to the row
          node = node.parentElement;
          box = node && node.querySelector('input');
        }
        if (!box) return;
        const set = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
        set.call(box, p.customdata[0].toFixed(4) + ', ' + p.customdata[1].toFixed(4));
        box.dispatchEvent(new Event('input', {bubbles: true}));
      });
    }
  };
  new MutationObserver(hook).observe(document.body, {childList: true, subtree: true});
  hook();
}
"""
"""Page script: a click on an atlas cell types its coordinates into *Move to cell*."""


@dataclass
class AtlasView:
    """The tab's handles."""

    map_choice: viser.GuiDropdownHandle[str]
    axes: viser.GuiDropdownHandle[str]
    follow: viser.GuiCheckboxHandle
    compute: viser.GuiButtonHandle
    cell: viser.GuiTextHandle
    status: viser.GuiMarkdownHandle
    fig: viser.GuiPlotlyHandle
    summary: viser.GuiMarkdownHandle
    cct: cct.CctHandles


def build_atlas_tab(gui: viser.GuiApi, panel: Any) -> AtlasView:
    """Add the *Atlas* tab to the view panel."""
    with panel.add_tab("Atlas", viser.Icon.GRID_DOTS):
        gui.add_markdown(texts.TEACH_ATLAS)
        map_choice = gui.add_dropdown("Map", (*ATLAS_MAPS, *cct.CCT_MAPS))
        axes = gui.add_dropdown("Axes", tuple(AXES))
        follow = gui.add_checkbox("Follow the operating point", True)
        compute = gui.add_button("Compute the atlas here")
        cct_compute = gui.add_button(f"Compute the CCT map ({cct.CCT_GRID_N} × {cct.CCT_GRID_N}, "
                                     "10-60 s)", hint="Transient maps: the critical clearing time")
        cct_neural = gui.add_checkbox("CCT map with the neural controller", False,
                                      hint="Pre-trained at ◆, learning online: minutes, not seconds")
        cct_stop = gui.add_button("Stop the CCT map")
        cct_progress = gui.add_progress_bar(0.0)
        cct_status = gui.add_markdown("")
        cell = gui.add_text("Move to cell", "", hint="Click a cell, or type 'x, y' in the axes' units")
        status = gui.add_markdown("")
        fig = gui.add_plotly(fg.PrebuiltFigure(  # type: ignore[arg-type]
            fg.empty_figure("Atlas", "computing…")), aspect=0.85)
        summary = gui.add_markdown("")
        gui.add_markdown(texts.TEACH_CCT)
    return AtlasView(map_choice, axes, follow, compute, cell, status, fig, summary,
                     cct.CctHandles(cct_status, cct_progress, cct_stop, cct_compute,
                                    cct_neural))


def install_click(client: Any) -> None:
    """Send :data:`CLICK_JS` to one browser (a ``viser.ClientHandle``)."""
    run_script(client, CLICK_JS)


def compute_atlas(inputs: DashInputs, axes_label: str) -> AtlasMap:
    """The map around ``inputs`` (pure; raises ``owpp_model.atlas.AtlasError`` naming why not).

    The fixed controllers are the atlas' own designs at ``inputs``
    (:func:`owpp_model.atlas.design_controllers`: the lead-lag on M2 → δ, the PSS on Δω).
    """
    x, y = AXES[axes_label]
    return small_signal_atlas(inputs.params(), inputs.conditions(), inputs.options(), x=x, y=y,
                              n_x=GRID_N, n_y=GRID_N)


def figure_of(m: AtlasMap, label: str, inputs: DashInputs, *, stale: bool = False) -> dict:
    """The spec of map ``label`` of ``m`` with the current point ``inputs`` marked."""
    g = m.grid
    cond = inputs.conditions()
    values = map_values(m.zeta_min, m.controllers, label)
    spec = atlas_figure(g.x, g.y, values, m.limit, m.feasible, x_label=AXIS_LABELS[g.x_name],
                        y_label=AXIS_LABELS[g.y_name], title=label,
                        current=(getattr(cond, g.x_name), getattr(cond, g.y_name)),
                        design=(getattr(m.design.conditions, g.x_name),
                                getattr(m.design.conditions, g.y_name)),
                        difference=len(ATLAS_MAPS[label]) == 2, stale=stale)
    spec["layout"]["meta"] = {"id": "atlas", "map": label, "x": g.x_name, "y": g.y_name}
    return spec


def summary_text(m: AtlasMap) -> str:
    """One line per controller: the share of feasible cells with ζ_min ≥ 0.1 and ≥ 0."""
    rows = ["| controller | cells with ζ_min ≥ 0 | cells with ζ_min ≥ 0.1 |", "|---|---|---|"]
    for k, name in enumerate(m.controllers):
        v = m.zeta_min[k][m.feasible]
        rows.append(f"| {names.ATLAS_CONTROLLERS[name]} | {np.mean(v >= 0):.0%} | "
                    f"{np.mean(v >= 0.1):.0%} |")
    n_bad = int((~m.feasible).sum())
    rows.append(f"\n{m.feasible.size} cells, {n_bad} infeasible (✕, hover names the limit).")
    return "\n".join(rows)


def parse_cell(text: str) -> tuple[float, float]:
    """``"x, y"`` (or ``"x y"``) as two numbers; :class:`NumberInputError` with a sentence if not."""
    parts = [p for p in text.replace(";", ",").replace(",", " ").split() if p]
    if len(parts) != 2:
        raise NumberInputError(f"Move to cell: {text.strip()!r} is not two numbers 'x, y'.")
    return parse_number(parts[0]), parse_number(parts[1])


class AtlasJob:
    """The session's atlas computation: one at a time, latest wins, shown when done.

    Parameters
    ----------
    view : AtlasView
    submit : callable
        Queues ``job(cancel)`` on the session's atlas worker.
    """

    def __init__(self, view: AtlasView, submit: Callable[[Callable[[threading.Event], None]], Any]
                 ) -> None:
        self.view = view
        self.submit = submit
        self.map: AtlasMap | None = None
        self.inputs: DashInputs | None = None
        self._lock = threading.Lock()
        self.cct: cct.CctJob | None = None

    def request(self, inputs: DashInputs) -> None:
        """Compute the map around ``inputs`` on the worker, then show it."""
        axes = self.view.axes.value
        self.view.status.content = f"_Computing the atlas around {inputs.describe()}…_"

        def job(cancel: threading.Event) -> None:
            try:
                m = compute_atlas(inputs, axes)
            except ValueError as exc:                 # AtlasError and parameter errors
                log.info("atlas not computed: %s", exc)
                self.view.status.content = f"**No atlas here:** {exc}"
                return
            if cancel.is_set():
                return
            with self._lock:
                self.map, self.inputs = m, inputs
            self.show(inputs)
            self.view.status.content = ""

        self.submit(job)

    def request_cct(self, now: DashInputs) -> None:
        """Compute the CCT maps around ``now`` with the ζ_min map's designs (if it is of ``now``)."""
        with self._lock:
            design = self.map.design if self.map is not None and self.inputs == now else None
        x, y = AXES[self.view.axes.value]
        if self.cct is not None:
            self.cct.request(now, x, y, design)

    def show(self, now: DashInputs, *, stale: bool = False) -> None:
        """Draw the chosen map (ζ_min or CCT) of the last computed atlas, the point ``now`` marked."""
        label = self.view.map_choice.value
        if label in cct.CCT_MAPS:
            self._show_cct(label, now)
            return
        with self._lock:
            m = self.map
        if m is None:
            return
        self.view.summary.content = summary_text(m)
        self.view.fig.figure = fg.PrebuiltFigure(  # type: ignore[assignment]
            figure_of(m, label, now, stale=stale))

    def _show_cct(self, label: str, now: DashInputs) -> None:
        """Draw CCT map ``label``, or say how to get one."""
        tm, at = self.cct.latest() if self.cct is not None else (None, None)
        if tm is None or at is None or not cct.has_map(tm, label):
            hint = ("tick “CCT map with the neural controller” and press “Compute the CCT map”"
                    if tm is not None else "press “Compute the CCT map” above")
            self.view.summary.content = ""
            self.view.fig.figure = fg.PrebuiltFigure(  # type: ignore[assignment]
                fg.empty_figure(label, hint))
            return
        g = tm.grid
        self.view.summary.content = cct.cct_summary(tm)
        self.view.fig.figure = fg.PrebuiltFigure(  # type: ignore[assignment]
            cct.cct_figure(tm, label, now, x_label=AXIS_LABELS[g.x_name],
                           y_label=AXIS_LABELS[g.y_name],
                           stale=cct.is_stale(at, now, g.x_name, g.y_name)))


def wire_cct(view: AtlasView, job: AtlasJob, jobs: Any, current: Callable[[], DashInputs]) -> None:
    """Give ``job`` its CCT job on the session's ``transient`` worker; connect Compute and Stop."""
    cct_job = cct.CctJob(view.cct, jobs.transient, lambda: job.show(current()))
    job.cct = cct_job

    @view.cct.compute.on_click
    def _(_e: viser.GuiEvent) -> None:
        job.request_cct(current())

    @view.cct.stop.on_click
    def _(_e: viser.GuiEvent) -> None:
        cct_job.stop()


def wire(view: AtlasView, client: Any, jobs: Any, current: Callable[[], DashInputs],
         sliders: dict[str, Any], analyse: Callable[[], None]) -> AtlasJob:
    """Connect the tab: compute after settled analyses (if followed) or on *Compute*, redraw
    on a map choice, move the sliders on a cell click or typed cell.

    Parameters
    ----------
    view : AtlasView
    client : viser.ClientHandle
        Gets the click script.
    jobs : owpp_dash.session.jobs.Jobs
        Its ``atlas`` worker runs the computation; its ``on_settled`` hook is set.
    current : callable
        The dashboard's inputs now.
    sliders : dict of str to slider handle
        The operating-point sliders by condition name (Pw, Qw, P, Vt).
    analyse : callable
        Requests the analysis of the controls (after the sliders moved).
    """
    job = AtlasJob(view, jobs.atlas.submit)
    wire_cct(view, job, jobs, current)
    install_click(client)

    def settled(result: Any) -> None:
        if view.follow.value:
            job.request(result.inputs)
    jobs.on_settled = settled

    @view.compute.on_click
    def _(_e: viser.GuiEvent) -> None:
        job.request(current())

    @view.axes.on_update
    def _(_e: viser.GuiEvent) -> None:
        job.request(current())

    @view.map_choice.on_update
    def _(_e: viser.GuiEvent) -> None:
        job.show(current())

    @view.cell.on_update
    def _(_e: viser.GuiEvent) -> None:
        text = str(view.cell.value)
        if not text.strip():
            return
        x_name, y_name = AXES[view.axes.value]
        try:
            x, y = parse_cell(text)
        except NumberInputError as exc:
            view.status.content = f"**{exc}**"
            return
        moved = []
        for name, value in ((x_name, x), (y_name, y)):
            sl = sliders[name]
            if not sl.min <= value <= sl.max:
                view.status.content = (f"**Move to cell:** {name} = {value:g} is outside its "
                                       f"slider's range {sl.min:g}…{sl.max:g}.")
                return
            moved.append((sl, value))
        for sl, value in moved:
            sl.value = value
        view.status.content = f"_Moved to {x_name} = {x:.3f}, {y_name} = {y:.3f}._"
        analyse()

    return job
