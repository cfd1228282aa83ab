"""One browser's dashboard: its controls, plain state, jobs and renderer, wired.

:class:`Session` builds a connection's page (the status line and the
Selection bars first, :mod:`owpp_dash.page.first_paint`, then the controls and the
other views) and binds the controls to jobs. :mod:`owpp_dash.server.app` makes one
per connection; see there for what is shared and what is per client.
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from typing import Any

import numpy as np
import viser

from owpp_dash import figures as fg
from owpp_dash import scene as sc
from owpp_dash.content.lessons import Lesson
from owpp_dash.controls.panel import (
    DIST_KEYS,
    Controls,
    Display,
    analysis_handles,
    build_controls,
    build_header,
    read_controller,
    read_display,
    read_disturbance,
    read_inputs,
)
from owpp_dash.export import bundle as export
from owpp_dash.page import first_paint, fold_keys, page_script, plotly_bundle
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.scene.diagram_layout import DiagramLayout
from owpp_dash.server import client_input
from owpp_dash.session.jobs import Jobs
from owpp_dash.session.state import PairRequest, SessionModel, SimRequest
from owpp_dash.views import atlas_view, splash
from owpp_dash.views.lesson_view import apply_setup
from owpp_dash.views.panel import Selection, Views, build_selection, build_views
from owpp_dash.views.render import Renderer
from owpp_dash.views.result_views import bar_figures, status_text
from owpp_dash.views.share_view import ShareView, build_share_view

__all__ = ["Session", "Note"]

log = logging.getLogger(__name__)


Note = collections.namedtuple("Note", "title body color")
"""A notification shown in the browser (kept for tests and the log)."""


class Session(DiagramLayout):
    """One browser's dashboard: controls, plain state, jobs and renderer wired.

    Parameters
    ----------
    client : viser.ClientHandle
        The connection; every GUI element is built on ``client.gui``.
    animate_idle : bool
        Keep the 3D diagram's turbines and power flows moving while no run
        plays back (one WebGL frame per 1/30 s; costly without a GPU).

    Attributes
    ----------
    controls : owpp_dash.controls.panel.Controls
    views : owpp_dash.views.panel.Views
    model : owpp_dash.session.state.SessionModel
    jobs : owpp_dash.session.jobs.Jobs
    render : owpp_dash.views.render.Renderer
    share : owpp_dash.views.share_view.ShareView
        The link and settings file (a page opened with a link is set from it).
    notes : collections.deque of Note
        The last notifications sent to this browser (newest last).
    """

    def __init__(self, client: viser.ClientHandle, *, animate_idle: bool = False) -> None:
        self.client = client
        self.model = SessionModel()
        self.notes: collections.deque[Note] = collections.deque(maxlen=50)
        self._closed = False
        self._notify_lock = threading.Lock()
        self._last_notes: dict[tuple[str, str], float] = {}
        self._framed: tuple[float, np.ndarray] | None = None
        self._diagram_shown = True
        status, first = self._first_picture()
        plotly_bundle.install(client)        # before the first plot: the small plotly.js
        fold_keys.install(client)            # folds open from the keyboard too
        # The 3D single-line diagram in this client's own scene.
        # Screen-sized labels: the diagram sits in a narrow gap between the panels,
        # where scene-sized ones are a few px tall (SystemScene's label_size).
        # Its nodes are added on its first frame, after the first analysis is sent.
        self.scene = sc.SystemScene(client, idle_motion=animate_idle, label_size="screen",
                                    defer_build=True)
        self.controls: Controls = build_controls(
            client.gui, lambda gui, folder: self.scene.add_playback_gui(gui, container=folder),
            status)
        # A folder, not a tab: viser unmounts hidden tabs, and the page script needs
        # the link box in the page to report the page's address.
        with client.gui.add_folder("Share this view", expand_by_default=False):
            self.share: ShareView = build_share_view(client.gui)
        self.views: Views = build_views(client.gui, first)
        client_input.guard(client.gui)     # only values, and only values the page offers
        c = self.controls
        self.render = Renderer(client, self.views, status=c.status, run_status=c.run_status,
                               progress=c.progress, pair=(c.ctrl_input, c.ctrl_output),
                               scene=self.scene,
                               choice={"kind": c.ctrl_kind, "pss_signal": c.pss_signal,
                                       "ll_design": c.ll_design, "ctrl_md": c.ctrl_md,
                                       "pair_md": c.pair_md},
                               hints={"feasible_md": c.feasible_md, "sliders": c.sliders})
        self.jobs = Jobs(str(client.client_id), self.model, self.render, self.notify)
        client.camera.on_update(self._on_camera)
        self.views.lessons.on_setup(self.apply_lesson)
        self._bind()
        self.atlas = atlas_view.wire(self.views.atlas, client, self.jobs,
                                     lambda: read_inputs(self.controls), c.sliders,
                                     self.request_analysis)
        # link and settings file: a page opened with ?pw=...&ctrl=... is set from it
        self.share.bind(c, self._analyse_loaded, self.notify, on_refused=self._remove_splash)

    def _first_picture(self) -> tuple[viser.GuiMarkdownHandle, Selection]:
        """The status line and the Selection bars of the default setting, painted
        before the rest of the page is sent (:mod:`owpp_dash.page.first_paint`).

        The analysis is the one the first job then shows again (the controls
        start at the defaults, ``DashInputs()`` and ``Display()``).
        """
        status = build_header(self.client.gui)
        first = build_selection(self.client.gui)
        result = pa.analyse(pa.DashInputs(), self.model.warm)
        valid = self.model.record_result(result)
        status.content = status_text(result, valid)
        if valid is not None:
            f = bar_figures(result, valid, Display())
            first.fig_ctrl.show(f["ctrl_bars"])
            first.fig_obs.show(f["obs_bars"])
        painted = first_paint.request(self.client, after_paint=splash.AFTER_FIRST_PAINT_JS)
        self.client.flush()
        painted.wait()
        return status, first

    def _bind(self) -> None:
        c = self.controls
        for h in analysis_handles(c):
            h.on_update(lambda _e: self.request_analysis())

        @c.preset.on_click
        def _(event: viser.GuiEvent) -> None:
            self.apply_preset(str(event.target.value))

        @c.best_pair.on_click
        def _(_event: viser.GuiEvent) -> None:
            self.choose_best_pair()

        @c.dist.on_update
        def _(_event: viser.GuiEvent) -> None:
            custom = DIST_KEYS[c.dist.value] == "custom"
            for h in c.custom_disturbance:
                h.visible = custom

        @c.run_group.on_click
        def _(event: viser.GuiEvent) -> None:
            what = str(event.target.value)
            if what == "Stop":
                self.stop_simulation()
            elif what == "Run":
                self.request_simulation((c.ctrl_kind.value,))
            else:
                self.request_simulation(pr.CONTROLLER_KINDS)

        @c.export_button.on_click
        def _(_event: viser.GuiEvent) -> None:
            self.send_export()

        @self.views.ranking_sort.on_update
        def _(_event: viser.GuiEvent) -> None:
            self.render.sort_ranking(fg.RANKING_SORTS[self.views.ranking_sort.value])

        @c.diagram_large.on_update
        def _(_event: viser.GuiEvent) -> None:
            self.show_large_diagram(bool(c.diagram_large.value))

    # ----------------------------------------------------------- lifecycle
    def start(self) -> None:
        """Compute the first analysis."""
        self.request_analysis()

    def close(self) -> None:
        """Stop the session's workers (the client has gone)."""
        self._closed = True
        self.render.close()
        self.jobs.close()
        self.scene.close()

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until every worker has nothing left to do."""
        return self.jobs.wait_idle(timeout)

    def notify(self, title: str, body: str, *, color: str = "blue",
               auto_close_seconds: float = 6.0) -> None:
        """Show a notification in this browser, unless the same one is already up.

        Repeated identical messages (e.g. Run pressed again on an infeasible
        setting) within their display time are not stacked.
        """
        if self._closed:
            return
        now = time.monotonic()
        key = (title, body)
        with self._notify_lock:
            if self._last_notes.get(key, -1e9) > now - auto_close_seconds:
                return
            self._last_notes[key] = now
            self.notes.append(Note(title, body, color))
        self.client.add_notification(title, body, color=color,  # type: ignore[arg-type]
                                     auto_close_seconds=auto_close_seconds)

    # ------------------------------------------------------------- actions
    def request_analysis(self) -> None:
        """Read the controls and queue their analysis (latest wins)."""
        if self._closed:
            return
        with self.model.lock:    # read + submit atomically: the last submit is the newest read
            req = self.model.new_request(read_inputs(self.controls),
                                         read_display(self.controls))
            self.jobs.analyse(req)

    def _analyse_loaded(self) -> None:
        """Analyse the settings a link or a file just set; the page's splash
        (:mod:`owpp_dash.views.splash`), which waits on a page opened with a link, goes once
        their bars are sent."""
        self.render.when_shown(read_inputs(self.controls), read_display(self.controls),
                               self._remove_splash)
        self.request_analysis()

    def _remove_splash(self) -> None:
        if not self._closed:
            page_script.run_script(self.client, splash.REMOVE_JS)

    def apply_preset(self, name: str) -> None:
        """Set the sliders to a Table 1 preset ("light" or "heavy")."""
        cond = pa.PRESETS[name]
        for k in ("Pw", "Qw", "P", "Vt"):
            sl = self.controls.sliders[k]
            sl.value = float(min(max(getattr(cond, k), sl.min), sl.max))
        self.request_analysis()

    def apply_lesson(self, lesson: Lesson) -> None:
        """Set the controls to a lesson's setting (as a user would) and analyse it."""
        apply_setup(self.controls, lesson.setup)
        self.request_analysis()

    def choose_best_pair(self) -> None:
        """Rank the pairs by what their controller achieves (``owpp_model.best_pair``) in a job.

        The job runs on the simulation worker with the disturbance and design
        target read now; Stop, a Run or a newer press cancels it. It sets the
        controller to the pick and explains the pick in one sentence.
        """
        if self._closed:
            return
        c = self.controls
        with self.model.lock:
            inputs = read_inputs(c)
        self.jobs.best_pair(PairRequest(inputs=inputs, disturbance=read_disturbance(c),
                                        zeta=read_controller(c).zeta))

    def request_simulation(self, kinds: tuple[str, ...]) -> None:
        """Run (latest wins) a simulation for each controller kind in ``kinds``."""
        if self._closed:
            return
        c = self.controls
        with self.model.lock:
            inputs = read_inputs(c)
        req = SimRequest(inputs=inputs, kinds=tuple(kinds),
                         controllers={k: read_controller(c, k) for k in kinds},
                         disturbance=read_disturbance(c), show_kind=c.ctrl_kind.value)
        self.jobs.simulate(req)

    def stop_simulation(self) -> None:
        """Cancel the running simulation (the Stop button)."""
        self.jobs.stop()

    # -------------------------------------------------------------- export
    def current_figures(self) -> dict[str, dict[str, Any]]:
        """Every figure of the page as plotly specs (the simulations as line charts)."""
        return {**self.views.figures(), **export.simulation_figures(self.model.runs_copy())}

    def export_bytes(self, *, share_query: str | None = None,
                     base_url: str | None = None, cancel: Any = None) -> bytes:
        """The zip of the current results (raises ValueError when there is nothing)."""
        snap = self.model.snapshot()
        with self.model.lock:
            runs, key = self.model.runs_copy(), self.model.runs_key
        inputs, dist = key if key is not None and runs else (None, None)
        return export.bundle(snap.valid, snap.sweep, runs, self.views.figures(),
                             disturbance=dist, runs_inputs=inputs, share_query=share_query,
                             base_url=base_url, cancel=cancel)

    def send_export(self) -> None:
        """Zip the current results and send them to this browser (on the export worker)."""
        # the bundle carries the page's link (when the page has told its address)
        self.jobs.export(
            lambda cancel: self.export_bytes(share_query=self.share.query,
                                             base_url=self.share.base or None, cancel=cancel),
            lambda data: self.client.send_file_download("owpp-dash-results.zip", data,
                                                        save_immediately=True))
