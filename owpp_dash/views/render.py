"""Results -> what one browser shows: pure builders and the handle updates.

The figure and text builders (``status_text``, ``analysis_figures``, ``sweep_figures``
in :mod:`owpp_dash.views.result_views`; ``learning_data`` and ``best_pair_table`` in
:mod:`owpp_dash.views.control_view`) are pure functions of results;
:class:`Renderer` writes their output into the handles that
:func:`owpp_dash.views.panel.build_views` made. A renderer only
*writes* handles (the pair dropdowns' options included); it never reads a
control's value, so the workers that call it never see the GUI.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

import owpp_model as om
from owpp_dash import figures as fg
from owpp_dash import scene as sc
from owpp_dash.content import names
from owpp_dash.controls.panel import DESIGN_CHOICES, PSS_CHOICES, Display
from owpp_dash.page import plotly_bundle, plotly_guard
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.views import control_view as cv
from owpp_dash.views import metrics_view as mv
from owpp_dash.views.control_view import best_pair_table, learning_data
from owpp_dash.views.panel import (
    LEARN_PLOTS,
    SIM_SIGNALS,
    Views,
    efd_series,
    limit_series,
    run_series,
    sim_scales,
    u_series,
)
from owpp_dash.views.result_views import (  # the pure builders, re-exported
    SCENE_DELAY,
    bar_figures,
    current_traces,
    efd_traces,
    mode_views,
    ranking_text,
    status_text,
    sweep_figures,
    u_traces,
)

__all__ = [
    "Renderer",
]



class Renderer:
    """Writes results into one browser's handles.

    Parameters
    ----------
    client : viser.ClientHandle
        For ``atomic()`` groups of updates.
    views : Views
    status, run_status : viser.GuiMarkdownHandle
        The status lines of the control panel.
    progress : viser.GuiProgressBarHandle
    pair : tuple of two dropdown handles
        The controller's input and output; their *options* follow the model.
    scene : owpp_dash.scene.SystemScene
    choice : dict of str to handle, optional
        ``kind``, ``pss_signal``, ``ll_design`` dropdowns and the ``ctrl_md``
        (headroom, design) and ``pair_md`` (Best pair sentence) markdowns.
    hints : dict, optional
        ``feasible_md`` (the line under the sliders) and ``sliders`` (name ->
        slider handle, whose hints say where each is feasible).
    """

    def __init__(self, client: viser.ClientHandle, views: Views, *, status: Any,
                 run_status: Any, progress: Any, pair: tuple[Any, Any],
                 scene: sc.SystemScene, choice: dict[str, Any] | None = None,
                 hints: dict[str, Any] | None = None) -> None:
        self.client = client
        self.choice = choice or {}
        self.hints = hints or {}
        self._feasible: tuple[pa.DashInputs | None, str] = (None, "")   # shown line, its setting
        self.views = views
        self.status = status
        self.run_status = run_status
        self.progress = progress
        self.pair = pair
        self.scene = scene
        self.closed = False
        self._options: tuple[tuple[str, ...], tuple[str, ...]] | None = None
        self._scene_lock = threading.Lock()
        self._scene_pending: sc.SceneState | None = None
        self._scene_timer: threading.Timer | None = None
        self._stale_lock = threading.Lock()
        self._run_inputs: pa.DashInputs | None = None      # the shown runs' setting
        self._now_inputs: pa.DashInputs | None = None      # the latest analysis' setting
        self._metrics = fg.metrics_table({}, {})
        self._ranking: tuple[pa.Analysis, bool] | None = None   # shown analysis, stale
        self._rank_sort = "joint"
        self._plotly_released = False
        self._when_shown: tuple[pa.DashInputs, Display, Callable[[], None]] | None = None
        self._when_lock = threading.Lock()
        # After the views' plots were added (plotly.js is loaded first): a purge of a
        # plot waits for its last drawing (see owpp_dash.page.plotly_guard).
        plotly_guard.install(client)

    def show_analysis(self, result: pa.Analysis | pa.Infeasible, valid: pa.Analysis | None,
                      display: Display) -> None:
        """Status line, bars, eigenvalue map and tables (STALE if infeasible).

        The status line and the bars go out at once (``client.flush()``: not at
        the end of viser's 1/60 s message window), in one batch; the views of the
        other tabs follow in a second one, the 3D diagram after SCENE_DELAY.
        """
        if self.closed:
            return
        v = self.views
        with self.client.atomic():
            self.status.content = status_text(result, valid)
            self._now_inputs = result.inputs
            self._mark_stale()
            if valid is None:
                return
            if self.views.teaching is not None:
                self.views.teaching.set_stale(isinstance(result, pa.Infeasible))
            if isinstance(result, pa.Analysis):
                self._pair_options(result)
            f = bar_figures(result, valid, display)
            v.fig_ctrl.show(f["ctrl_bars"])
            v.fig_obs.show(f["obs_bars"])
        self.client.flush()
        self._shown(result.inputs, display)
        if not self._plotly_released:        # the bars are SVG: plotly.js can wait for them
            self._plotly_released = True
            plotly_bundle.release(self.client)
        f = mode_views(result, valid)            # after the bars are on their way
        with self.client.atomic():
            v.fig_eig.figure = fg.PrebuiltFigure(f["eig_map"])  # type: ignore[assignment]
            v.modes_md.content = f["modes_md"]
            self._ranking = (valid, isinstance(result, pa.Infeasible))
            v.ranking_md.content = ranking_text(valid, stale=self._ranking[1],
                                                sort=self._rank_sort)
            v.op_md.content = f["op_md"]
        if isinstance(result, pa.Analysis):
            self.scene_later(sc.SceneState(**pr.scene_state_kwargs(result)))

    def when_shown(self, inputs: pa.DashInputs, display: Display,
                   fn: Callable[[], None]) -> None:
        """Call ``fn()`` once the bars of ``inputs`` shown as ``display`` have been sent
        (replaces an earlier wish)."""
        with self._when_lock:
            self._when_shown = (inputs, display, fn)

    def _shown(self, inputs: pa.DashInputs, display: Display) -> None:
        with self._when_lock:
            wish = self._when_shown
            if wish is None or (wish[0], wish[1]) != (inputs, display):
                return
            self._when_shown = None
        wish[2]()

    def sort_ranking(self, sort: str) -> None:
        """Redraw the Ranking table in another order (a value of ``fg.RANKING_SORTS``)."""
        self._rank_sort = sort
        shown = self._ranking
        if shown is not None and not self.closed:
            self.views.ranking_md.content = ranking_text(shown[0], stale=shown[1], sort=sort)

    def show_sweep(self, a: pa.Analysis, sw: dict[str, Any], display: Display) -> None:
        """The sweep figure and the EM mode's path on the eigenvalue map."""
        if self.closed:
            return
        f = sweep_figures(a, sw, display)
        self.views.fig_sweep.figure = fg.PrebuiltFigure(f["sweep"])  # type: ignore[assignment]
        if "eig_map" in f:
            self.views.fig_eig.figure = fg.PrebuiltFigure(f["eig_map"])  # type: ignore[assignment]

    def show_controller(self, headroom_md: str, summary_md: str, *, note: str = "",
                        input_hint: str | None = None) -> None:
        """The chosen actuator's headroom (and warning) and the controller's design table.

        ``note`` (e.g. "M1 has no effect on the EM mode here …") comes first;
        ``input_hint`` becomes the Input dropdown's hint.
        """
        if self.closed or "ctrl_md" not in self.choice:
            return
        if input_hint is not None:
            self.pair[0].hint = input_hint
        self.choice["ctrl_md"].content = "\n\n".join(
            t for t in (note, headroom_md, summary_md) if t)

    def show_feasibility(self, line: str | None, slider_hints: dict[str, str] | None = None, *,
                         inputs: pa.DashInputs | None = None) -> None:
        """The line under the sliders (and their hints) for the setting ``inputs``.

        ``line=None`` marks the line shown as *updating* when it belongs to
        another setting (the search runs once the inputs rest).
        """
        md = self.hints.get("feasible_md")
        if self.closed or md is None:
            return
        shown_for, shown = self._feasible
        if line is None:
            if shown and shown_for != inputs:
                md.content = shown.replace("**Feasible here**", "**Feasible here** _(updating…)_")
            return
        self._feasible = (inputs, line)
        md.content = line
        for k, text in (slider_hints or {}).items():
            if k in self.hints.get("sliders", {}):
                self.hints["sliders"][k].hint = text

    def show_teaching(self, update: Any) -> None:
        """The Mode & controller tab (an :class:`owpp_dash.views.mode_controller_view.TeachingUpdate`)."""
        if not self.closed and self.views.teaching is not None:
            with self.client.atomic():
                self.views.teaching.show(update)

    def pair_text(self, text: str) -> None:
        """The line under the Best pair button."""
        if not self.closed and "pair_md" in self.choice:
            self.choice["pair_md"].content = text

    def show_best_pair(self, bp: om.BestPair) -> None:
        """Set the controller to the pick, say why in one sentence, show the ranking."""
        if self.closed:
            return
        p = bp.pick
        h = self.choice
        if p.input == "Upss" and p.output in PSS_CHOICES.values():
            h["pss_signal"].value = next(k for k, v in PSS_CHOICES.items() if v == p.output)
            h["kind"].value = "PSS"
        else:
            # best_pair designs with design_lead_lag (residue, optimiser if it misses).
            h["ll_design"].value = next(k for k, v in DESIGN_CHOICES.items() if v == "residue")
            h["kind"].value = "lead-lag"
            self.pair[0].value = names.display(p.input)
            self.pair[1].value = names.display(p.output)
        self.pair_text(f"**Best pair: {names.pair(p.input, p.output)}.** {cv.pair_reason(p)}")
        self.views.best_md.content = best_pair_table(bp)

    def _pair_options(self, a: pa.Analysis) -> None:
        """Offer only the inputs and outputs this model has (display names)."""
        ins = tuple(names.display(i) for i in a.lin.inputs if i in om.CANDIDATE_INPUTS)
        outs = tuple(names.display(o) for o in a.lin.outputs)
        if self._options != (ins, outs):
            self._options = (ins, outs)
            self.pair[0].options = ins
            self.pair[1].options = outs

    def scene_later(self, state: sc.SceneState) -> None:
        """Show ``state`` in the 3D diagram once it stays put for SCENE_DELAY.

        The bars and the eigenvalue map are the views a slider move is for;
        the diagram follows when the operating point stops changing, so that
        its (possibly software-rendered) WebGL frame never delays the plots.
        """
        with self._scene_lock:
            self._scene_pending = state
            if self._scene_timer is not None:
                self._scene_timer.cancel()
            self._scene_timer = threading.Timer(SCENE_DELAY, self._scene_flush)
            self._scene_timer.daemon = True
            self._scene_timer.start()

    def _scene_flush(self) -> None:
        with self._scene_lock:
            state, self._scene_pending = self._scene_pending, None
            self._scene_timer = None
        if state is not None and not self.closed:
            self.scene.show_state(state)

    def show_runs(self, runs: dict[str, pr.RunRecord], t_grid: np.ndarray,
                  inputs: pa.DashInputs | None = None) -> None:
        """Every run's traces on the common grid, the metrics and the learning plots.

        The x axis is static (:func:`~owpp_dash.views.panel.sim_scales`) and ends
        where the runs' data does (:func:`~owpp_dash.views.control_view.data_end`),
        the neural learning plots' too, so both tabs share one time axis;
        ``inputs`` (the setting the runs were computed for) lets the charts be
        marked STALE once the setting moves on.
        """
        if self.closed:
            return
        labels = {k: r.spec.label() + ("" if r.status in ("ok", "running") else f" ({r.status})")
                  for k, r in runs.items()}
        present = {k for k, r in runs.items() if r.t.size >= 2}
        series = run_series(labels, present)
        x_end = cv.data_end(runs, float(t_grid[-1]))
        grid = t_grid[t_grid <= x_end]
        grid = grid if grid.size and grid[-1] == x_end else np.append(grid, x_end)
        with self.client.atomic():
            for key, (_label, fn) in SIM_SIGNALS.items():
                if key == "u":
                    traces, ser = u_traces(runs, present, grid), u_series(labels, present)
                elif key == "Efd":
                    traces = efd_traces(runs, present, grid, inputs)
                    ser = efd_series(labels, present, bool(inputs and inputs.exciter_ceiling))
                elif key == "I2":
                    traces = current_traces(runs, present, grid, inputs)
                    ser = limit_series("I2", labels, present,
                                       bool(inputs and inputs.options().I_max is not None))
                else:
                    traces = {kind: ((runs[kind].t, fn(runs[kind].y)) if kind in present
                                     else (grid, np.zeros_like(grid)))
                              for kind in pr.CONTROLLER_KINDS}
                    ser = series
                h = self.views.sim_plots[key]
                scales = sim_scales(x_end)
                if h.scales != scales:
                    h.scales = scales  # type: ignore[assignment]
                h.data = fg.align_runs(traces, grid)
                if h.series != ser:
                    h.series = ser  # type: ignore[assignment]
            self._metrics = mv.metrics_table(runs)
            self._run_inputs = inputs
            self._mark_stale()
            nr = runs.get("neural")
            if nr is not None and nr.history:
                self._show_learning(nr, x_end)

    def _mark_stale(self) -> None:
        """Title the simulation and learning charts and the metrics STALE while the setting
        differs from the one the shown runs were computed for; the plain titles otherwise."""
        with self._stale_lock:
            note = cv.stale_note(self._run_inputs, self._now_inputs, changes=False)
            full = cv.stale_note(self._run_inputs, self._now_inputs)
            plots = [(SIM_SIGNALS[k][0], h) for k, h in self.views.sim_plots.items()]
            plots += [(LEARN_PLOTS[k][0], h) for k, h in self.views.learn_plots.items()]
            for base, h in plots:
                title = base + (f" — {note}" if note else "")
                if h.title != title:
                    h.title = title
            md = (f"**{full}**\n\n" if full else "") + self._metrics
            if self.views.metrics_md.content != md:
                self.views.metrics_md.content = md

    def _show_learning(self, r: pr.RunRecord, x_end: float) -> None:
        """The neural run's learning plots, on the Simulation charts' time axis [0, x_end] s."""
        d = learning_data(r)
        if d is None:
            return
        scales = sim_scales(x_end)
        for key in LEARN_PLOTS:
            h = self.views.learn_plots[key]
            if h.scales != scales:
                h.scales = scales  # type: ignore[assignment]
            h.data = d[key]
        if d["text"] is not None:
            self.views.learn_md.content = d["text"]

    def sim_status(self, text: str | None = None, *, progress: float | None = None,
                   animated: bool | None = None) -> None:
        """Update the run status line and the progress bar (0-100)."""
        if self.closed:
            return
        # the bar first: whoever sees the new text then sees the bar of the same moment
        if progress is not None:
            self.progress.value = float(np.clip(progress, 0.0, 100.0))
        if text is not None:
            self.run_status.content = text
        if animated is not None:
            self.progress.animated = animated

    def play(self, t: np.ndarray, arrays: dict[str, Any]) -> None:
        """Play a run back in the 3D diagram."""
        if not self.closed:
            self.scene.load_run(t, arrays, autoplay=True)

    def close(self) -> None:
        """Stop updating (the client has gone)."""
        self.closed = True
        with self._scene_lock:
            if self._scene_timer is not None:
                self._scene_timer.cancel()
