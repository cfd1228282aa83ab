"""The viser application: one independent dashboard per browser connection.

Shared versus per-client state
------------------------------
**Everything a user can change is per client.** Every browser tab that
connects gets its own :class:`Session`: its own controls (built on
``client.gui``), its own last valid analysis and warm start, its own
simulation runs, its own two worker threads (analysis and simulation) and its
own 3D scene. Moving a slider in one browser never changes what another
browser shows; a student's simulation never cancels another student's. The
reason is the product: a class of students opens the same server and each
explores on their own.

What is shared by the process: the server itself, the theme, and read-only
things (the model's code, the cache of pre-trained neural weights inside
``owpp_model``). Reloading a page gives a fresh session with the defaults.

Threads
-------
viser runs plain callbacks on a 32-thread pool where they may overlap and
arrive out of order. Callbacks here only *signal*: each hands a job to one of
the session's :class:`~owpp_dash.worker.LatestWinsWorker` s. The analysis
job reads all control values when it starts (not when it was queued), so the
last job to run always sees the final inputs; a newer request cancels an older
one. The simulation worker runs one simulation at a time; Run cancels a
running one (latest wins) and Stop cancels it. Errors in either worker become
a notification in that browser; the server keeps serving.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

import owpp_model as om
from owpp_dash import figures as fg
from owpp_dash import pipeline as pl
from owpp_dash import scene as sc
from owpp_dash.worker import LatestWinsWorker

__all__ = ["DashboardApp", "Session"]

log = logging.getLogger(__name__)

MEASURE_CHOICES: dict[str, pl.MeasureKind] = {
    "PBH σ_min (paper)": "paper",
    "Scale-aware (eigenvector angle)": "geometric",
    "Residue |R| with the chosen pair": "residue",
}
FRAME_CHOICES = {"rotor d-q frame (paper)": "machine", "network frame (PLL)": "network"}
TARGET_CHOICES = {"hold PCC voltage |Vm| = 1": "pcc_voltage", "unity power factor": "unity_pf"}
WIND_CHOICES = {"constant power (paper)": "constant_power",
                "voltage-dependent (const. impedance)": "constant_impedance"}
SWEEP_CHOICES = {"wind power Pw": "Pw", "wind reactive power Qw": "Qw", "SG loading P": "P"}

SIM_MODELS = {"nonlinear (full model)": "nonlinear", "linear (small-signal)": "linear"}
FAULT_CHOICES = {"infinite bus end of the line": "infinite_bus", "PCC": "pcc", "no fault": "none"}
DIST_KEYS = {label: key for key, label in pl.DISTURBANCES.items()}

SIM_SIGNALS: dict[str, tuple[str, Callable[[dict[str, np.ndarray]], np.ndarray]]] = {
    "delta": ("δ load angle (deg)", lambda y: np.degrees(y["delta"])),
    "omega": ("Δω speed deviation (pu)", lambda y: y["omega"]),
    "Pe": ("Pe SG electrical power (pu)", lambda y: y["Pe"]),
    "Vdc": ("Vdc DC-link voltage (pu)", lambda y: y["Vdc"] if "Vdc" in y
            else np.full_like(y["omega"], np.nan)),
    "u": ("u damping signal added to the input (pu or rad)", lambda y: y["u"]),
}
SIM_UNITS = {"delta": "deg", "omega": "pu", "Pe": "pu", "Vdc": "pu", "u": "pu / rad"}
_W_COLORS = ("#2b6cb0", "#3182ce", "#63b3ed", "#90cdf4", "#c53030", "#e53e3e", "#fc8181",
             "#feb2b2")
LEARN_PLOTS: dict[str, tuple[str, tuple[dict[str, Any], ...]]] = {
    "omega": ("Δω: plant vs identifier (pu)", (
        {"label": "plant Δω", "stroke": "#2d3748", "width": 1.5},
        {"label": "identifier Δω̂", "stroke": "#dd6b20", "width": 1.5, "dash": (6, 3)})),
    "e_id": ("identifier error |Δω − Δω̂| (10⁻³ pu)", (
        {"label": "|Δω − Δω̂|", "stroke": "#c05621", "width": 1.5},)),
    "weights": ("output-layer weights", tuple(
        {"label": (f"identifier w{i + 1}" if i < 4 else f"controller w{i - 3}"),
         "stroke": _W_COLORS[i], "width": 1.2} for i in range(8))),
    "u": ("neural damping signal u", (
        {"label": "u", "stroke": fg.CONTROLLER_COLORS["neural"], "width": 1.5},)),
}

TEACH_SIM = """\
**Time responses of the full nonlinear model** (or its linearisation), computed
in a worker thread and streamed here while they run. Run uses the chosen
controller; *Compare all 3* overlays none, lead-lag and neural on the same
disturbance. Without a controller the EM mode grows when its damping is
negative — the rotor swings wider until it slips a pole (the run stops and says
so). The lead-lag is designed on the linear model by residue phase compensation
for the target ζ. The neural controller starts from weights pre-trained for
this operating point (the paper's pre-control phase: shipped for Table 1's
conditions, computed in a few seconds for any other point) and keeps learning
online while it acts.
"""

TEACH_NEURAL = """\
**What the neural controller is doing.** Two tiny networks keep learning while
the system runs. The *identifier* predicts the next speed deviation Δω from
past Δω and past control outputs (top: plant and prediction on top of each
other once it has learnt). Its error (second plot) is small after the
pre-control phase, jumps when a fault suddenly changes the plant, and falls
again as it re-learns. The *controller* is trained through the identifier: each
sample its output is nudged so that the identifier's predicted Δω moves
towards zero. The weights plot shows both output layers adapting; the last plot
is the damping signal it adds to the chosen input.
"""

SLIDERS = {
    # name: (label, min, max, step, hint)
    "Pw": ("Pw wind P (pu)", 0.0, 1.6, 0.01, "Active power of the offshore wind farm"),
    "Qw": ("Qw wind Q (pu)", -0.6, 0.8, 0.01, "Reactive power of the offshore wind farm"),
    "P": ("P SG loading (pu)", 0.0, 1.5, 0.01, "Active power of the synchronous generator"),
    "Vt": ("Vt SG voltage (pu)", 0.9, 1.1, 0.005, "Terminal voltage of the generator"),
}

TEACH_SELECTION = """\
**What the bars mean.** For the electromechanical (EM) mode λ — the rotor
swinging against the grid — each bar on the left says how strongly an input can
*move* the mode (controllability), each bar on the right how strongly the mode
*shows* in a measured signal (observability). The paper's measure is the
smallest singular value of the PBH matrix `[λI − A, b_i]` (`[λI − A; c_j]`):
**zero means the input cannot touch the mode at all.**

**Why some inputs show 0.** With lossless converters and a constant-power wind
farm, the power entering the DC link is exactly Pw whatever M1, δ1 or Qw do: the
rectifier side cannot reach the generator. Choose the voltage-dependent wind
model under *Model options* and they come alive.

**Units matter.** σ_min carries the units of `b_i` and `c_j` (radians vs per
unit), so compare inputs with the scale-aware measure (*Analysis display*)
before concluding which is "best".
"""

TEACH_MODES = """\
**The eigenvalue map.** Each cross is an eigenvalue of `A`; left of the axis
decays, right of it grows. Dotted rays are constant damping ratio ζ. The circled
pair is the EM mode (largest participation of δ and Δω).

**Why the mode grows without a controller.** The fast static exciter
(KA = 140, TA = 15 ms) holds the terminal voltage tightly and in doing so adds a
*negative* damping torque at the EM frequency, while D = 0 adds none: the
classical Heffron–Phillips result. Lower KA or raise D under *Advanced
parameters* and watch the circle move left. A damping controller exists to do
this without giving up voltage control.
"""

TEACH_RANKING = """\
**Ranking the pairs.** The joint measure is
`|w b_i| |c_j v| / (‖w‖‖b_i‖‖c_j‖‖v‖)`: the product of the scale-aware
controllability and observability, unchanged if a signal is rescaled. The
residue `R_ij = (c_j v)(w b_i)` is the gain from input *i* to output *j* through
the mode; its angle is what a lead-lag controller must compensate. **Best
pair** (control panel) takes the top pair with a non-zero residue.
"""

TEACH_SWEEP = """\
**The paper's Fig. 3 algorithm.** Step the wind farm's P (or Q, or the SG
loading) around the current point; at each step solve the load flow, linearise,
find the EM mode and compute every measure. The dashed line is where you are.
Red shading: no operating point exists there (a line, transformer or converter
limit) — those points are not dropped silently.
"""

TEACH_OP = """\
**The operating point** solved from your sliders: the generator's load angle,
its internal voltages, the converters' modulation indices and the voltages at
each bus. Everything else on this page is linearised around it.
"""


class DashboardApp:
    """The dashboard server: one :class:`Session` per connected browser.

    Parameters
    ----------
    host : str
        Address to bind.
    port : int
        Requested port; viser takes the next free one if it is busy (see
        :attr:`port`).
    verbose : bool
        Let viser print its own log lines.
    animate_idle : bool
        Animate the 3D diagram (turbines, power flows) also while no run plays
        back. Off by default: the diagram then draws a frame only when the
        operating point changes or during playback, which keeps the page
        responsive on machines that render WebGL in software.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, *,
                 verbose: bool = False, animate_idle: bool = False) -> None:
        self.animate_idle = animate_idle
        self.server = viser.ViserServer(host=host, port=port, label="owpp-dash",
                                        verbose=verbose)
        self._sessions: dict[int, Session] = {}
        self._lock = threading.Lock()
        self._closed = False
        # Initial camera of new connections; each session then frames its own view.
        sc.set_initial_camera(self.server)
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)

    @property
    def port(self) -> int:
        """The port actually served."""
        return self.server.get_port()

    @property
    def sessions(self) -> dict[int, Session]:
        """Live sessions by client id (a copy)."""
        with self._lock:
            return dict(self._sessions)

    def _on_connect(self, client: viser.ClientHandle) -> None:
        if self._closed:
            return
        session = Session(client, animate_idle=self.animate_idle)
        with self._lock:
            self._sessions[client.client_id] = session
        session.start()

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            session = self._sessions.pop(client.client_id, None)
        if session is not None:
            session.close()

    def close(self) -> None:
        """Stop every session's workers and the server."""
        self._closed = True
        with self._lock:
            sessions = list(self._sessions.values())
            self._sessions.clear()
        for s in sessions:
            s.close()
        self.server.stop()


class Session:
    """One browser's dashboard: its controls, views, workers and results.

    Parameters
    ----------
    client : viser.ClientHandle
        The connection; every GUI element is built on ``client.gui``.
    animate_idle : bool
        Keep the 3D diagram's turbines and power flows moving while no run
        plays back (one WebGL frame per 1/30 s; costly without a GPU).
    """

    def __init__(self, client: viser.ClientHandle, *, animate_idle: bool = False) -> None:
        self.client = client
        self.gui = client.gui
        self.warm = pl.WarmStart()
        self.last_valid: pl.Analysis | None = None
        self.last_result: pl.Analysis | pl.Infeasible | None = None
        self.last_sweep: dict[str, Any] | None = None
        self.analysis_count = 0
        self._closed = False
        self._analysis_worker = LatestWinsWorker(
            f"analysis-{client.client_id}", on_error=self._notify_error("Analysis failed"))
        self._sim_worker = LatestWinsWorker(
            f"simulation-{client.client_id}", on_error=self._on_sim_error)
        self._runs_lock = threading.Lock()
        self.runs: dict[str, pl.RunRecord] = {}
        self._runs_key: tuple[Any, ...] | None = None
        self.sim_count = 0
        self.stream_updates = 0
        # The 3D single-line diagram in this client's own scene.
        self.scene = sc.SystemScene(client, idle_motion=animate_idle)
        self._framed: tuple[float, np.ndarray] | None = None
        client.camera.on_update(self._on_camera)
        self._notify_lock = threading.Lock()
        self._last_notes: dict[tuple[str, str], float] = {}
        self._scene_lock = threading.Lock()
        self._scene_pending: sc.SceneState | None = None
        self._scene_timer: threading.Timer | None = None
        self._build_gui()

    # ---------------------------------------------------------------- GUI
    def _build_gui(self) -> None:
        gui = self.gui
        gui.configure_theme(show_share_button=False, show_logo=False, control_width="large",
                            brand_color=(43, 108, 176))
        gui.set_panel_label("OWPP damping lab")
        gui.main_panel.dock_left()
        gui.main_panel.set_width(360)

        self.status = gui.add_markdown("_Computing…_")
        with gui.add_folder("Operating point"):
            self.preset = gui.add_button_group("Table 1 preset", ("light", "heavy"),
                                               hint="Paper Table 1: light Pw=0.9, Qw=0.1; "
                                                    "heavy Pw=1.2, Qw=0.4")
            d = pl.DashInputs()
            self.sliders: dict[str, viser.GuiSliderHandle[float]] = {}
            for name, (label, lo, hi, step, hint) in SLIDERS.items():
                self.sliders[name] = gui.add_slider(label, lo, hi, step,
                                                    float(getattr(d, name)), hint=hint)
        with gui.add_folder("Model options"):
            self.hvdc = gui.add_checkbox("HVDC link + wind farm", True,
                                         hint="Off: the classical single machine on an "
                                              "infinite bus")
            self.frame = gui.add_dropdown("Converter angles", tuple(FRAME_CHOICES),
                                          hint="Frame in which δ1, δ2 are held constant")
            self.target = gui.add_dropdown("Inverter target", tuple(TARGET_CHOICES))
            self.wind = gui.add_dropdown("Wind farm model", tuple(WIND_CHOICES))
        with gui.add_folder("Advanced parameters", expand_by_default=False):
            p0 = om.SystemParams()
            self.KA = gui.add_number("KA exciter gain (pu)", p0.KA, step=1.0)
            self.D = gui.add_number("D damping (pu)", p0.D, step=0.5)
            self.X3 = gui.add_number("X3 line reactance (pu)", p0.X3, step=0.01)
        with gui.add_folder("Analysis display"):
            self.measure = gui.add_dropdown("Measure", tuple(MEASURE_CHOICES))
            self.sweep_var = gui.add_dropdown("Sweep over", tuple(SWEEP_CHOICES))
        with gui.add_folder("Damping controller"):
            self.ctrl_kind = gui.add_dropdown("Controller", pl.CONTROLLER_KINDS,
                                              initial_value="lead-lag")
            self.ctrl_input = gui.add_dropdown("Input (actuator)", om.CONTROL_INPUTS,
                                               initial_value="M2")
            self.ctrl_output = gui.add_dropdown("Output (measured)", om.OUTPUTS,
                                                initial_value="delta")
            self.best_pair = gui.add_button("Best pair from the ranking",
                                            icon=viser.Icon.TROPHY,
                                            hint="Top-ranked input/output pair with a "
                                                 "non-zero residue")
            self.zeta = gui.add_number("Lead-lag target ζ", 0.15, min=0.01, max=0.9,
                                       step=0.01)
        with gui.add_folder("Disturbance"):
            self.dist = gui.add_dropdown("Preset", tuple(pl.DISTURBANCES.values()))
            self.sim_model = gui.add_dropdown("Model", tuple(SIM_MODELS))
            self.dPm = gui.add_number("ΔPm at 0 s (pu)", 0.05, step=0.01, visible=False)
            self.fault_loc = gui.add_dropdown("Fault location", tuple(FAULT_CHOICES),
                                              visible=False)
            self.fault_t = gui.add_number("Fault at (s)", 1.0, step=0.1, visible=False)
            self.fault_cycles = gui.add_number("Fault duration (cycles)", 7.0, step=1.0,
                                               visible=False)
            self.t_end = gui.add_number("Simulated time (s)", 20.0, step=1.0, visible=False)
        self.run_group = gui.add_button_group("Simulation", ("Run", "Compare all 3", "Stop"))
        self.progress = gui.add_progress_bar(0.0, animated=False)
        self.run_status = gui.add_markdown("_No simulation yet: choose a controller and a "
                                           "disturbance, then Run._")
        folder = gui.add_folder("3D diagram playback", expand_by_default=False)
        self.playback = self.scene.add_playback_gui(gui, container=folder)
        self.export_button = gui.add_button("Download results (zip)",
                                            icon=viser.Icon.DOWNLOAD,
                                            hint="CSV/JSON of the analysis and runs, plus "
                                                 "the figures as HTML")

        self._build_views()

        for h in (*self.sliders.values(), self.hvdc, self.frame, self.target, self.wind,
                  self.KA, self.D, self.X3, self.measure, self.sweep_var):
            h.on_update(lambda _e: self.request_analysis())

        @self.preset.on_click
        def _(event: viser.GuiEvent) -> None:
            self.apply_preset(str(event.target.value))

        @self.best_pair.on_click
        def _(_event: viser.GuiEvent) -> None:
            self.choose_best_pair()

        @self.dist.on_update
        def _(_event: viser.GuiEvent) -> None:
            custom = DIST_KEYS[self.dist.value] == "custom"
            for h in (self.dPm, self.fault_loc, self.fault_t, self.fault_cycles, self.t_end):
                h.visible = custom

        @self.run_group.on_click
        def _(event: viser.GuiEvent) -> None:
            what = str(event.target.value)
            if what == "Stop":
                self.stop_simulation()
            elif what == "Run":
                self.request_simulation((self.ctrl_kind.value,))
            else:
                self.request_simulation(pl.CONTROLLER_KINDS)

        @self.export_button.on_click
        def _(_event: viser.GuiEvent) -> None:
            self.send_export()

        for h in (self.ctrl_input, self.ctrl_output):
            h.on_update(lambda _e: self.request_analysis())

    def _build_views(self) -> None:
        gui = self.gui
        self.views = gui.add_panel()
        with self.views.add_tab("Selection", viser.Icon.CHART_BAR):
            gui.add_markdown(TEACH_SELECTION)
            self.fig_ctrl = gui.add_plotly(fg.PrebuiltFigure(  # type: ignore[arg-type]
                fg.empty_figure("Controllability of the EM mode", "computing…")), aspect=0.55)
            self.fig_obs = gui.add_plotly(fg.PrebuiltFigure(  # type: ignore[arg-type]
                fg.empty_figure("Observability of the EM mode", "computing…")), aspect=0.55)
        with self.views.add_tab("Modes", viser.Icon.CHART_DOTS):
            gui.add_markdown(TEACH_MODES)
            self.fig_eig = gui.add_plotly(fg.PrebuiltFigure(  # type: ignore[arg-type]
                fg.empty_figure("Eigenvalues", "computing…")), aspect=0.75)
            self.modes_md = gui.add_markdown("")
        with self.views.add_tab("Ranking", viser.Icon.LIST_NUMBERS):
            gui.add_markdown(TEACH_RANKING)
            self.ranking_md = gui.add_markdown("")
        with self.views.add_tab("Sweep", viser.Icon.CHART_LINE):
            gui.add_markdown(TEACH_SWEEP)
            self.fig_sweep = gui.add_plotly(fg.PrebuiltFigure(  # type: ignore[arg-type]
                fg.empty_figure("Fig. 3 sweep", "computing…")), aspect=1.0)
        with self.views.add_tab("Simulation", viser.Icon.ACTIVITY):
            gui.add_markdown(TEACH_SIM)
            self.sim_plots: dict[str, viser.GuiUplotHandle] = {}
            # No NaN here: uPlot draws nothing for a series that starts with NaN.
            empty = (np.array([0.0, 20.0]), *(np.zeros(2) for _ in pl.CONTROLLER_KINDS))
            for key, (label, _fn) in SIM_SIGNALS.items():
                self.sim_plots[key] = gui.add_uplot(
                    empty, _run_series({}, set()), title=label,
                    scales={"x": {"time": False}, "y": {"auto": True}},
                    axes=({"label": "t (s)", "size": 36}, {"label": SIM_UNITS[key], "size": 64}),
                    height=190, padding=(14, 24, 0, 0))
            gui.add_markdown("**Metrics of the finished runs**")
            self.metrics_md = gui.add_markdown(fg.metrics_table({}, {}))
        with self.views.add_tab("Neural learning", viser.Icon.BRAIN):
            gui.add_markdown(TEACH_NEURAL)
            self.learn_plots: dict[str, viser.GuiUplotHandle] = {}
            for key, (label, series) in LEARN_PLOTS.items():
                self.learn_plots[key] = gui.add_uplot(
                    (np.array([0.0, 20.0]), *(np.zeros(2) for _ in series)),
                    ({"label": "t (s)"}, *series), title=label,
                    scales={"x": {"time": False}, "y": {"auto": True}},
                    axes=({"label": "t (s)", "size": 36}, {"size": 64}), height=190,
                    padding=(14, 24, 0, 0))
            self.learn_md = gui.add_markdown("_Run the neural controller to see it learn._")
        with self.views.add_tab("Operating point", viser.Icon.BOLT):
            gui.add_markdown(TEACH_OP)
            self.op_md = gui.add_markdown("")
        self.views.dock_right()
        self.views.set_width(760)

    # ----------------------------------------------------------- lifecycle
    def start(self) -> None:
        """Compute the first analysis."""
        self.request_analysis()

    def close(self) -> None:
        """Stop the session's workers (the client has gone)."""
        self._closed = True
        self._analysis_worker.close()
        self._sim_worker.close()
        self.scene.close()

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
        self.client.add_notification(title, body, color=color,  # type: ignore[arg-type]
                                     auto_close_seconds=auto_close_seconds)

    def _on_camera(self, cam: Any) -> None:
        """Re-frame the diagram when the 3D viewport's shape changes (the
        panels dock after the first camera report), until the user moves the
        camera themselves."""
        if self._closed or cam.image_height <= 0 or cam.image_width <= 0:
            return
        aspect = cam.image_width / cam.image_height
        if self._framed is not None:
            framed_aspect, framed_pos = self._framed
            if np.linalg.norm(np.asarray(cam.position) - framed_pos) > 1e-3:
                return          # the user navigated: leave their view alone
            if abs(aspect / framed_aspect - 1.0) < 0.03:
                return
        pos, _look = sc.camera_pose(aspect)
        self._framed = (aspect, pos)
        sc.set_initial_camera(self.client)

    def _notify_error(self, title: str) -> Callable[[BaseException], None]:
        def notify(exc: BaseException) -> None:
            if self._closed:
                return
            self.notify(title, f"{type(exc).__name__}: {exc}",
                        color="red", auto_close_seconds=12.0)
        return notify

    # ------------------------------------------------------------ controls
    def read_inputs(self) -> pl.DashInputs:
        """Snapshot of the controls that affect the analysis."""
        s = self.sliders
        return pl.DashInputs(
            Pw=float(s["Pw"].value), Qw=float(s["Qw"].value), P=float(s["P"].value),
            Vt=float(s["Vt"].value), hvdc=bool(self.hvdc.value),
            converter_frame=FRAME_CHOICES[self.frame.value],
            inverter_target=TARGET_CHOICES[self.target.value],
            wind_model=WIND_CHOICES[self.wind.value],
            KA=float(self.KA.value), D=float(self.D.value), X3=float(self.X3.value))

    def apply_preset(self, name: str) -> None:
        """Set the sliders to a Table 1 preset ("light" or "heavy")."""
        cond = pl.PRESETS[name]
        for k in ("Pw", "Qw", "P", "Vt"):
            sl = self.sliders[k]
            sl.value = float(min(max(getattr(cond, k), sl.min), sl.max))
        self.request_analysis()

    def request_analysis(self) -> None:
        """Queue a recompute with the latest control values (latest wins)."""
        if not self._closed:
            self._analysis_worker.submit(self._analysis_job)

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until both workers have nothing left to do."""
        t0 = time.monotonic()
        ok = self._analysis_worker.wait_idle(timeout)
        return ok and self._sim_worker.wait_idle(max(0.0, timeout - (time.monotonic() - t0)))

    def read_disturbance(self) -> pl.DisturbanceSpec:
        """Snapshot of the disturbance controls."""
        return pl.DisturbanceSpec(
            preset=DIST_KEYS[self.dist.value], dPm=float(self.dPm.value),
            fault_location=FAULT_CHOICES[self.fault_loc.value],
            fault_t=float(self.fault_t.value), fault_cycles=float(self.fault_cycles.value),
            t_end=float(self.t_end.value), model=SIM_MODELS[self.sim_model.value])

    def read_controller(self, kind: str | None = None) -> pl.ControllerSpec:
        """Snapshot of the controller controls (``kind`` overrides the dropdown)."""
        return pl.ControllerSpec(kind=kind or self.ctrl_kind.value,
                                 input=self.ctrl_input.value, output=self.ctrl_output.value,
                                 zeta=float(self.zeta.value))

    def choose_best_pair(self) -> None:
        """Set the controller's input and output to the best-ranked pair."""
        a = self.last_result
        if not isinstance(a, pl.Analysis):
            self.notify("No valid analysis",
                        "The current setting is infeasible: there is no "
                        "ranking to take the best pair from.",
                        color="yellow", auto_close_seconds=6.0)
            return
        zeta = float(self.zeta.value)
        try:
            inp, out, rank = a.best_pair_rank(zeta)
        except ValueError as exc:
            self.notify("No pair damps the mode", str(exc), color="yellow",
                        auto_close_seconds=6.0)
            return
        self.ctrl_input.value = inp
        self.ctrl_output.value = out
        why = ("ranked first" if rank == 1 else
               f"ranked {rank}: the pairs above it cannot reach ζ = {zeta:g} with a lead-lag")
        self.notify("Best pair", f"{out} → {inp} ({why})", color="blue", auto_close_seconds=6.0)

    # ----------------------------------------------------------- simulation
    def request_simulation(self, kinds: tuple[str, ...]) -> None:
        """Run (latest wins) a simulation for each controller kind in ``kinds``."""
        if self._closed:
            return
        self._sim_worker.submit(lambda cancel: self._sim_job(cancel, tuple(kinds)))

    def stop_simulation(self) -> None:
        """Cancel the running simulation (the Stop button)."""
        self._sim_worker.cancel()

    def _on_sim_error(self, exc: BaseException) -> None:
        if self._closed:
            return
        self.progress.animated = False
        self.run_status.content = f"**Simulation failed:** `{type(exc).__name__}: {exc}`"
        self._notify_error("Simulation failed")(exc)

    def _sim_job(self, cancel: threading.Event, kinds: tuple[str, ...]) -> None:
        # Make sure the analysis reflects the current controls before simulating.
        self._analysis_worker.wait_idle(5.0)
        a = self.last_result
        if not isinstance(a, pl.Analysis) or a.inputs != self.read_inputs():
            msg = (a.text() if isinstance(a, pl.Infeasible)
                   else "the analysis of the current setting is not available yet")
            self.run_status.content = f"**Cannot simulate:** {msg}"
            self.notify("Cannot simulate", msg, color="yellow",
                        auto_close_seconds=8.0)
            return
        dist = self.read_disturbance()
        try:
            sc = pl.make_scenario(dist)
            sc.check_faults(a.params.f0)
        except ValueError as exc:
            self.run_status.content = f"**Invalid disturbance:** {exc}"
            self.notify("Invalid disturbance", str(exc), color="yellow",
                        auto_close_seconds=8.0)
            return
        key = (a.inputs, dist)
        with self._runs_lock:
            if key != self._runs_key:
                self.runs = {}
                self._runs_key = key
        t_grid = np.linspace(0.0, sc.t_end, int(min(1501, sc.t_end / sc.dt + 1)))
        self.sim_count += 1
        problems: list[str] = []
        for n_done, kind in enumerate(kinds):
            if cancel.is_set():
                break
            spec = self.read_controller(kind)
            self.progress.animated = True
            if kind == "neural":
                self.run_status.content = ("_Preparing the neural controller (pre-training "
                                           "for a new operating point takes a few "
                                           "seconds)…_")
            try:
                ctrl = pl.make_controller(spec, a)
            except (ValueError, NotImplementedError) as exc:
                problems.append(f"{spec.label()}: {exc}")
                self.notify(f"No {kind} controller", str(exc),
                            color="yellow", auto_close_seconds=8.0)
                continue
            if cancel.is_set():
                break
            self.run_status.content = (f"_Running **{spec.label()}** "
                                       f"({n_done + 1}/{len(kinds)})…_")
            rec = self._run_one(a, dist, spec, ctrl, t_grid, n_done, len(kinds), cancel)
            with self._runs_lock:
                self.runs[kind] = rec
            self._push_runs(t_grid)
            if rec.status not in ("ok", "cancelled"):
                problems.append(f"{spec.label()}: {rec.status} — {rec.message}")
        self.progress.animated = False
        if self._closed:
            return
        if cancel.is_set():
            self.run_status.content = "_Stopped._"
            return
        self.progress.value = 100.0
        self._play_in_scene(a, dist, kinds)
        done = ", ".join(self.runs)
        text = f"**Finished** ({done}) — {a.inputs.describe()}, {pl.DISTURBANCES[dist.preset]}"
        if problems:
            text += "\n\n" + "\n".join(f"- {p}" for p in problems)
        self.run_status.content = text

    def _play_in_scene(self, a: pl.Analysis, dist: pl.DisturbanceSpec,
                       kinds: tuple[str, ...]) -> None:
        """Play the chosen controller's run (else the last one) in the 3D diagram."""
        with self._runs_lock:
            runs = dict(self.runs)
        pick = self.ctrl_kind.value if self.ctrl_kind.value in runs else None
        if pick is None:
            done = [k for k in kinds if k in runs]
            if not done:
                return
            pick = done[-1]
        rec = runs[pick]
        if rec.t.size < 2:
            return
        self.scene.load_run(rec.t, pl.scene_run_arrays(a, dist, rec), autoplay=True)

    def _run_one(self, a: pl.Analysis, dist: pl.DisturbanceSpec, spec: pl.ControllerSpec,
                 ctrl: Any, t_grid: np.ndarray, n_done: int, n_total: int,
                 cancel: threading.Event) -> pl.RunRecord:
        """Simulate one controller, streaming partial traces into the page."""
        last_push = 0.0

        def progress(frac: float, t: np.ndarray, y: dict[str, np.ndarray]) -> None:
            nonlocal last_push
            now = time.perf_counter()
            if now - last_push < STREAM_PERIOD and frac < 1.0:
                return
            last_push = now
            partial = pl.RunRecord(spec, t.copy(), {k: v.copy() for k, v in y.items()},
                                "running", "", {}, _history(ctrl))
            with self._runs_lock:
                self.runs[spec.kind] = partial
            self.progress.value = float(np.clip(100.0 * (n_done + frac) / n_total, 0, 100))
            self.stream_updates += 1
            self._push_runs(t_grid)

        res = pl.run_simulation(a, dist, ctrl, progress=progress, cancel=cancel)
        return pl.RunRecord(spec, res.t, res.y, res.status, res.message, dict(res.metrics),
                         _history(ctrl))

    def _push_runs(self, t_grid: np.ndarray) -> None:
        if self._closed:
            return
        with self._runs_lock:
            runs = dict(self.runs)
        labels = {k: r.spec.label() + ("" if r.status in ("ok", "running") else f" ({r.status})")
                  for k, r in runs.items()}
        with self.client.atomic():
            present = {k for k, r in runs.items() if r.t.size >= 2}
            series = _run_series(labels, present)
            for key, (_label, fn) in SIM_SIGNALS.items():
                traces = {}
                for kind in pl.CONTROLLER_KINDS:
                    r = runs.get(kind)
                    traces[kind] = ((r.t, fn(r.y)) if kind in present and r is not None
                                    else (t_grid, np.zeros_like(t_grid)))
                h = self.sim_plots[key]
                h.data = fg.align_runs(traces, t_grid)
                if h.series != series:
                    h.series = series  # type: ignore[assignment]
            finished = {r.spec.label(): {"status": r.status, **r.metrics}
                        for r in runs.values() if r.status != "running"}
            self.metrics_md.content = fg.metrics_table(finished, METRIC_UNITS)
            nr = runs.get("neural")
            if nr is not None and nr.history:
                self._push_learning(nr)

    def _push_learning(self, r: pl.RunRecord) -> None:
        h = r.history
        # uPlot draws nothing when a series starts with NaN (the identifier has
        # no prediction at k = 0): show the samples from the first prediction on.
        ok = np.flatnonzero(np.isfinite(h["omega_hat"]))
        if ok.size < 2:
            return
        k0 = int(ok[0])
        h = {k: v[k0:] for k, v in h.items()}
        t = h["t"]
        self.learn_plots["omega"].data = (t, h["omega"], h["omega_hat"])
        err = np.sqrt(2.0 * np.where(np.isfinite(h["e_id"]), h["e_id"], 0.0)) * 1e3
        self.learn_plots["e_id"].data = (t, err)
        w = np.concatenate([h["id_w_out"], h["co_w_out"]], axis=1)
        self.learn_plots["weights"].data = (t, *(w[:, i] for i in range(w.shape[1])))
        self.learn_plots["u"].data = (t, h["u"])
        e = h["e_id"][np.isfinite(h["e_id"])]
        if e.size >= 20:
            k = max(1, e.size // 10)
            first, last = float(np.mean(e[:k])), float(np.mean(e[-k:]))
            self.learn_md.content = (
                f"Identifier error, mean of the first vs last tenth of the run: "
                f"{first:.3g} → {last:.3g} pu² ({r.spec.label()}, status {r.status}).")

    # ------------------------------------------------------------ analysis
    def _analysis_job(self, cancel: threading.Event) -> None:
        inputs = self.read_inputs()
        result = pl.analyse(inputs, self.warm)
        self.last_result = result
        if isinstance(result, pl.Analysis):
            self.last_valid = result
        self.analysis_count += 1
        if cancel.is_set():
            return
        self._show_analysis(result)
        if cancel.is_set() or not isinstance(result, pl.Analysis):
            return
        # The slower sweep only once the quick views are on their way.
        self._show_sweep(result, cancel)

    def _meta(self, inputs: pl.DashInputs, stale: bool) -> dict[str, Any]:
        d = {k: getattr(inputs, k) for k in ("Pw", "Qw", "P", "Vt", "hvdc", "KA", "D", "X3",
                                               "converter_frame", "inverter_target",
                                               "wind_model")}
        return {"inputs": d, "stale": stale}

    def _show_analysis(self, result: pl.Analysis | pl.Infeasible) -> None:
        if self._closed:
            return
        stale = isinstance(result, pl.Infeasible)
        a = self.last_valid
        with self.client.atomic():
            if stale:
                assert isinstance(result, pl.Infeasible)
                self.status.content = (
                    "### ⚠ Infeasible setting\n"
                    f"**{result.stage}:** {result.message}\n\n"
                    f"_Views show the last valid result"
                    f"{' (' + a.inputs.describe() + ')' if a else ''}, marked **STALE**._")
            else:
                assert isinstance(result, pl.Analysis)
                em = result.em
                zeta = -em.real / abs(em)
                verdict = "grows (unstable)" if em.real > 0 else "decays"
                self.status.content = (
                    f"**EM mode** {em.real:+.3f} ± j{abs(em.imag):.3f} 1/s — "
                    f"f = {abs(em.imag) / (2 * math.pi):.3f} Hz, ζ = {zeta * 100:.2f} % "
                    f"({verdict})  \n"
                    f"<small>{result.inputs.describe()} · computed in "
                    f"{result.seconds * 1e3:.1f} ms</small>")
            if a is None:
                return
            if not stale:
                self._sync_pair_options(a)
                self._scene_later(sc.SceneState(**pl.scene_state_kwargs(a)))
            meta = self._meta(result.inputs if stale else a.inputs, stale)
            meta["result_inputs"] = self._meta(a.inputs, False)["inputs"]
            kind = MEASURE_CHOICES[self.measure.value]
            ins, cv, outs, ov, ct, ot = pl.bar_values(a, kind,
                                                     pair_input=self.ctrl_input.value,
                                                     pair_output=self.ctrl_output.value)
            f1 = fg.measure_bars(ins, cv, title="Controllability of the EM mode per input",
                                 y_title=ct, kind="input", stale=stale,
                                 highlight=ins[int(np.argmax(cv))] if len(cv) else None)
            f1["layout"]["meta"] = {**meta, "id": "ctrl_bars", "kind": kind}
            f2 = fg.measure_bars(outs, ov, title="Observability of the EM mode per output",
                                 y_title=ot, kind="output", stale=stale,
                                 highlight=outs[int(np.argmax(ov))] if len(ov) else None)
            f2["layout"]["meta"] = {**meta, "id": "obs_bars", "kind": kind}
            self.fig_ctrl.figure = fg.PrebuiltFigure(f1)  # type: ignore[assignment]
            self.fig_obs.figure = fg.PrebuiltFigure(f2)  # type: ignore[assignment]
            dom = pl.dominant_labels(a.modes)
            f3 = fg.eigen_map(a.modes.eigenvalues, em_index=a.modes.em_index,
                              state_labels=dom, stale=stale)
            f3["layout"]["meta"] = {**meta, "id": "eig_map"}
            self.fig_eig.figure = fg.PrebuiltFigure(f3)  # type: ignore[assignment]
            self.modes_md.content = fg.modes_table(
                a.modes.eigenvalues, a.modes.damping, a.modes.freq_hz, dom,
                em_index=a.modes.em_index, stale=stale)
            r = a.ranking
            self.ranking_md.content = fg.ranking_table(
                r.pairs, r.joint, r.residue_abs, r.residue_deg, stale=stale)
            vals, units = pl.operating_point_summary(a)
            self.op_md.content = (("**STALE** (last valid result)\n\n" if stale else "")
                                  + fg.operating_point_table(vals, units))

    def _scene_later(self, state: sc.SceneState) -> None:
        """Show ``state`` in the 3D diagram once the sliders pause for SCENE_DELAY.

        The bars and the eigenvalue map are the views a slider move is for; the
        diagram follows when the operating point stops changing, so that its
        (possibly software-rendered) WebGL frame never delays the plots.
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
        if state is not None and not self._closed:
            self.scene.show_state(state)

    def _sync_pair_options(self, a: pl.Analysis) -> None:
        """Offer only the inputs and outputs this model has."""
        ins = tuple(i for i in a.lin.inputs if i in om.CONTROL_INPUTS)
        if tuple(self.ctrl_input.options) != ins:
            self.ctrl_input.options = ins
        if tuple(self.ctrl_output.options) != tuple(a.lin.outputs):
            self.ctrl_output.options = a.lin.outputs

    def current_figures(self) -> dict[str, dict[str, Any]]:
        """Every figure of the page as plotly specs (the simulations as line charts)."""
        specs: dict[str, dict[str, Any]] = {}
        for name, h in (("controllability", self.fig_ctrl), ("observability", self.fig_obs),
                        ("eigenvalues", self.fig_eig), ("sweep", self.fig_sweep)):
            fig = h.figure
            if isinstance(fig, fg.PrebuiltFigure):
                specs[name] = fig.spec
        with self._runs_lock:
            runs = dict(self.runs)
        if runs:
            colors = {r.spec.label(): fg.CONTROLLER_COLORS[k] for k, r in runs.items()}
            for key, (label, fn) in SIM_SIGNALS.items():
                traces = {r.spec.label(): (r.t, fn(r.y)) for r in runs.values()}
                specs[f"simulation {key}"] = fg.time_series_figure(label, label, traces, colors)
        return specs

    def send_export(self) -> None:
        """Zip the current results and send them to this browser."""
        from owpp_dash import export

        with self._runs_lock:
            runs = dict(self.runs)
        try:
            data = export.bundle(self.last_valid, self.last_sweep, runs,
                                 self.current_figures())
        except ValueError as exc:
            self.notify("Nothing to export", str(exc), color="yellow",
                        auto_close_seconds=6.0)
            return
        self.client.send_file_download("owpp-dash-results.zip", data, save_immediately=True)

    def _show_sweep(self, a: pl.Analysis, cancel: threading.Event) -> None:
        var = SWEEP_CHOICES[self.sweep_var.value]
        lo, hi = SLIDERS[var][1], SLIDERS[var][2]
        centre = float(getattr(a.inputs, var))
        span = 0.4 * (hi - lo)
        x = np.linspace(max(lo, centre - span), min(hi, centre + span), 41)
        kind = MEASURE_CHOICES[self.measure.value]
        sw = pl.sweep(a.inputs, var, x, kind, pair_input=self.ctrl_input.value,
                      pair_output=self.ctrl_output.value)
        if cancel.is_set():
            return
        self.last_sweep = {"var": var, **sw}
        spec = fg.sweep_figure(sw["x"], sw["controllability"], sw["observability"],
                               sw["damping"], sw["feasible"],
                               x_title=SWEEP_CHOICES_REV[var], current_x=centre,
                               measure_name=self.measure.value)
        spec["layout"]["meta"] = {**self._meta(a.inputs, False), "id": "sweep", "var": var,
                                  "kind": kind}
        self.fig_sweep.figure = fg.PrebuiltFigure(spec)  # type: ignore[assignment]
        # The EM mode's path over the sweep (a root locus over the operating point).
        ok = sw["feasible"]
        if ok.any() and not cancel.is_set():
            dom = pl.dominant_labels(a.modes)
            f3 = fg.eigen_map(a.modes.eigenvalues, em_index=a.modes.em_index,
                              state_labels=dom,
                              extra={f"EM mode over the {var} sweep": sw["em"][ok]})
            f3["layout"]["meta"] = {**self._meta(a.inputs, False), "id": "eig_map",
                                    "result_inputs": self._meta(a.inputs, False)["inputs"]}
            self.fig_eig.figure = fg.PrebuiltFigure(f3)  # type: ignore[assignment]


SCENE_DELAY = 0.3
"""Seconds the operating point must stay put before the 3D diagram follows it."""

STREAM_PERIOD = 0.04
"""Seconds between two streamed updates of the traces (about 25 per second)."""

METRIC_UNITS = {"overshoot_pct": "%", "peak_ddelta_deg": "°", "settling_time_s": "s",
                "itae_omega": "pu·s²", "zeta_est": "", "peak_u": "input unit", "status": ""}


def _history(ctrl: Any) -> dict[str, np.ndarray]:
    """The learning traces of a neural controller, ``{}`` for any other."""
    hist = getattr(ctrl, "history", None)
    return dict(hist) if isinstance(hist, dict) else {}


def _run_series(labels: dict[str, str], present: set[str]) -> tuple[dict[str, Any], ...]:
    """uPlot series for one signal: time, then one line per controller kind.

    A kind without a run is hidden (``show: False``): uPlot draws nothing at
    all for a chart whose series starts with NaN, so absent runs are sent as
    zeros and hidden instead.
    """
    out: list[dict[str, Any]] = [{"label": "t (s)"}]
    for kind in pl.CONTROLLER_KINDS:
        out.append({"label": labels.get(kind, kind), "stroke": fg.CONTROLLER_COLORS[kind],
                    "width": 1.6 if kind != "none" else 1.2, "show": kind in present})
    return tuple(out)


SWEEP_CHOICES_REV = {v: k + (" (pu)") for k, v in SWEEP_CHOICES.items()}


def _json_dumps(obj: Any) -> str:
    return json.dumps(obj, default=fg._json_default)
