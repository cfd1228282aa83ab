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
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, *,
                 verbose: bool = False) -> None:
        self.server = viser.ViserServer(host=host, port=port, label="owpp-dash",
                                        verbose=verbose)
        self._sessions: dict[int, Session] = {}
        self._lock = threading.Lock()
        self._closed = False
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
        session = Session(client)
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
    """

    def __init__(self, client: viser.ClientHandle) -> None:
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

        self._build_views()

        for h in (*self.sliders.values(), self.hvdc, self.frame, self.target, self.wind,
                  self.KA, self.D, self.X3, self.measure, self.sweep_var):
            h.on_update(lambda _e: self.request_analysis())

        @self.preset.on_click
        def _(event: viser.GuiEvent) -> None:
            self.apply_preset(str(event.target.value))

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
        with self.views.add_tab("Operating point", viser.Icon.BOLT):
            gui.add_markdown(TEACH_OP)
            self.op_md = gui.add_markdown("")
        self.views.dock_right()
        self.views.set_width(800)

    # ----------------------------------------------------------- lifecycle
    def start(self) -> None:
        """Compute the first analysis."""
        self.request_analysis()

    def close(self) -> None:
        """Stop the session's workers (the client has gone)."""
        self._closed = True
        self._analysis_worker.close()

    def _notify_error(self, title: str) -> Callable[[BaseException], None]:
        def notify(exc: BaseException) -> None:
            if self._closed:
                return
            self.client.add_notification(title, f"{type(exc).__name__}: {exc}",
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
        """Block until the analysis worker has nothing left to do."""
        return self._analysis_worker.wait_idle(timeout)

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
        time.sleep(0.02)
        if cancel.is_set():
            return
        self._show_sweep(result, cancel)

    def _meta(self, inputs: pl.DashInputs, stale: bool) -> dict[str, Any]:
        d = {k: getattr(inputs, k) for k in ("Pw", "Qw", "P", "Vt", "hvdc", "KA", "D", "X3",
                                               "converter_frame", "inverter_target",
                                               "wind_model")}
        return {"inputs": d, "stale": stale}

    def _show_analysis(self, result: pl.Analysis | pl.Infeasible) -> None:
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
            meta = self._meta(result.inputs if stale else a.inputs, stale)
            meta["result_inputs"] = self._meta(a.inputs, False)["inputs"]
            kind = MEASURE_CHOICES[self.measure.value]
            ins, cv, outs, ov, ct, ot = pl.bar_values(a, kind, pair_input="M2",
                                                     pair_output="delta")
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

    def _show_sweep(self, a: pl.Analysis, cancel: threading.Event) -> None:
        var = SWEEP_CHOICES[self.sweep_var.value]
        lo, hi = SLIDERS[var][1], SLIDERS[var][2]
        centre = float(getattr(a.inputs, var))
        span = 0.4 * (hi - lo)
        x = np.linspace(max(lo, centre - span), min(hi, centre + span), 41)
        sw = pl.sweep(a.inputs, var, x)
        if cancel.is_set():
            return
        self.last_sweep = {"var": var, **sw}
        spec = fg.sweep_figure(sw["x"], sw["controllability"], sw["observability"],
                               sw["damping"], sw["feasible"],
                               x_title=SWEEP_CHOICES_REV[var], current_x=centre)
        spec["layout"]["meta"] = {**self._meta(a.inputs, False), "id": "sweep", "var": var}
        self.fig_sweep.figure = fg.PrebuiltFigure(spec)  # type: ignore[assignment]


SWEEP_CHOICES_REV = {v: k + (" (pu)") for k, v in SWEEP_CHOICES.items()}


def _json_dumps(obj: Any) -> str:
    return json.dumps(obj, default=fg._json_default)
