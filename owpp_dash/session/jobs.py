"""The session's jobs: analysis, simulation (and Best pair), export, each kind on its own
latest-wins worker.

A job gets plain values (an :class:`~owpp_dash.session.state.AnalysisRequest` or a
:class:`~owpp_dash.session.state.SimRequest` read from the controls when the user
acted), computes with :mod:`owpp_dash.pipeline`, stores results in the
:class:`~owpp_dash.session.state.SessionModel` and hands them to the
:class:`~owpp_dash.views.render.Renderer`. Jobs never read a GUI handle.

Threads: :class:`Jobs` owns one :class:`~owpp_dash.session.worker.LatestWinsWorker`
per kind of job, so a session runs at most one job of each kind: a newer
analysis request drops a waiting one and cancels the running one; so does a
newer Run or Best pair press (they share the simulation worker) and a newer
Export press; Stop cancels the running simulation or ranking, and
:meth:`Jobs.close` (the browser left) cancels all of them. The warm start
(``model.warm``) is used only by the analysis worker's thread.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from owpp_dash.content.messages import person_text, user_message
from owpp_dash.controls import input_hints as ih
from owpp_dash.export import html as export_html
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import run_info
from owpp_dash.pipeline import runs as pr
from owpp_dash.session.pair_job import BEST_PAIR_SECONDS, Notify, best_pair_job
from owpp_dash.session.state import AnalysisRequest, PairRequest, SessionModel, SimRequest
from owpp_dash.session.worker import LatestWinsWorker
from owpp_dash.views import control_view as cv
from owpp_dash.views import metrics_view as mv
from owpp_dash.views import mode_controller_view as tv
from owpp_dash.views import pretrain_view
from owpp_dash.views.render import Renderer
from owpp_dash.views.result_views import sweep_grid
from owpp_model.analysis.feasibility import SearchStopped

__all__ = ["Jobs", "Notify", "analysis_job", "best_pair_job", "simulation_job", "STREAM_PERIOD",
           "BEST_PAIR_SECONDS", "DESIGN_QUIET"]

STREAM_PERIOD = 0.04
"""Seconds between two streamed updates of the traces (about 25 per second)."""


DESIGN_QUIET = 0.15
"""Seconds the setting must stay put after its bars are sent before the controller
design (``tune_lead_lag``, about 0.2 s) and the sweep are computed: a slider drag then
redraws the bars at every step instead of waiting behind a design per step, and the
design and the sweep follow once the drag rests."""


def analysis_job(model: SessionModel, render: Renderer, req: AnalysisRequest,
                 cancel: threading.Event, rest: float = 0.0,
                 on_settled: Callable[[pa.Analysis], None] | None = None) -> None:
    """Analyse ``req.inputs``, show it, then the chosen controller's design, the Mode &
    controller tab, the sweep and where each slider is feasible.

    The bars, the eigenvalue map and the tables go out first; the design, the
    teaching views and the sweep only once no newer request came for
    :data:`DESIGN_QUIET` seconds (a newer request cancels this job). The sweep
    is recomputed only when what it depends on changed (not for a change of
    the controller alone). The feasible ranges come last, after ``rest``
    seconds without a newer request (the inputs are moving when ``rest > 0``).
    """
    result = pa.analyse(req.inputs, model.warm)
    valid = model.record_result(result)
    if cancel.is_set():
        return
    render.show_analysis(result, valid, req.display)
    if (not cancel.is_set() and isinstance(result, pa.Analysis)
            and not cancel.wait(DESIGN_QUIET)):
        d = req.display
        ctrl, why = tv.designed_controller(result, d.controller)      # designed once, shown twice
        render.show_controller(cv.headroom_text(result, d.controller),
                               cv.controller_summary(result, d.controller, ctrl),
                               note=ih.no_effect_note(result, d.pair_input),
                               input_hint=ih.input_hint(result))
        if not cancel.is_set():
            render.show_teaching(tv.teaching_updates(result, d.controller, ctrl, why))
        if not cancel.is_set():
            _sweep(model, render, result, d, cancel)
        if not cancel.is_set() and on_settled is not None:
            on_settled(result)        # e.g. the atlas, on its own worker
    if not cancel.is_set() and (isinstance(result, pa.Analysis)
                                or result.stage == "operating point"):
        _feasibility(render, req.inputs, cancel, rest)


def _sweep(model: SessionModel, render: Renderer, result: pa.Analysis, d: Any,
           cancel: threading.Event) -> None:
    """The sweep of ``result`` (from the model if it was computed for the same key)."""
    key = (result.inputs, *d.sweep_key())
    if model.has_sweep(key):
        sw = model.snapshot().sweep
        assert sw is not None
        render.show_sweep(result, sw, d)     # the eigenvalue map again with the EM path
        return
    # The slower sweep only once the quick views are on their way.
    sw = pa.sweep(result.inputs, d.sweep_var, sweep_grid(result, d.sweep_var), d.kind,
                  pair_input=d.pair_input, pair_output=d.pair_output)
    if cancel.is_set():
        return
    model.record_sweep({"var": d.sweep_var, **sw}, key)
    render.show_sweep(result, sw, d)


def _feasibility(render: Renderer, inputs: pa.DashInputs, cancel: threading.Event,
                 rest: float) -> None:
    """Where each operating-point slider is feasible here (after ``rest`` s of no change)."""
    render.show_feasibility(None, inputs=inputs)          # mark the line as updating
    if rest > 0 and cancel.wait(rest):
        return
    try:
        sets = ih.feasibility(inputs, stop=cancel.is_set)
    except SearchStopped:
        return
    if not cancel.is_set():
        render.show_feasibility(ih.feasibility_line(sets), ih.slider_hints(sets), inputs=inputs)


def _history(ctrl: Any) -> dict[str, np.ndarray]:
    """The learning traces of a neural controller, ``{}`` for any other."""
    hist = getattr(ctrl, "history", None)
    return dict(hist) if isinstance(hist, dict) else {}


def _check(req: SimRequest, a: pa.Analysis | pa.Infeasible | None, render: Renderer,
           notify: Notify) -> Any:
    """The scenario of ``req`` if it can run on ``a``, else None (after saying why)."""
    if not isinstance(a, pa.Analysis) or a.inputs != req.inputs:
        msg = (a.text() if isinstance(a, pa.Infeasible)
               else "the analysis of the current setting is not available yet")
        render.sim_status(f"**Cannot simulate:** {msg}")
        notify("Cannot simulate", msg, color="yellow", auto_close_seconds=8.0)
        return None
    try:
        scenario = pr.make_scenario(req.disturbance)
        scenario.check_faults(a.params.f0)
    except ValueError as exc:
        msg = user_message(exc, action="The disturbance")
        render.sim_status(f"**Invalid disturbance:** {msg}")
        notify("Invalid disturbance", msg, color="yellow", auto_close_seconds=8.0)
        return None
    return scenario


PRETRAIN_PERIOD = 0.25
"""Seconds between two updates of the status line while the neural controller is pre-trained."""
_STOPPED = object()
"""What :func:`_make` returns when Stop (or a newer Run) cancelled the pre-training."""


def _make(spec: pr.ControllerSpec, a: pa.Analysis, render: Renderer,
          cancel: threading.Event) -> Any:
    """The controller of ``spec``; a neural one's pre-training shows its progress and stops
    on ``cancel`` (then :data:`_STOPPED`). Raises ValueError as ``make_controller``."""
    if spec.kind != "neural":
        return pr.make_controller(spec, a)
    render.sim_status("_Preparing the neural controller: loading torch (the first neural run of "
                      "the server only) and the weights for this operating point…_")
    # torch is imported here, with the neural controller (it takes seconds)
    from owpp_model.controllers.pretrain import PretrainCancelled

    t0 = time.monotonic()
    last = -1.0

    def progress(frac: float, message: str) -> None:
        nonlocal last
        now = time.monotonic()
        if now - last < PRETRAIN_PERIOD and frac < 1.0:
            return
        last = now
        render.sim_status(pretrain_view.pretrain_text(frac, now - t0, message),
                          progress=100.0 * frac)

    try:
        return pr.make_controller(spec, a, progress=progress, cancel=cancel)
    except PretrainCancelled:
        return _STOPPED


def _run_one(model: SessionModel, render: Renderer, a: pa.Analysis, req: SimRequest,
             spec: pr.ControllerSpec, ctrl: Any, t_grid: np.ndarray, n_done: int,
             cancel: threading.Event) -> pr.RunRecord:
    """Simulate one controller, streaming partial traces into the page."""
    last_push = 0.0
    n_total = len(req.kinds)
    params = run_info.controller_parameters(spec, ctrl)   # before the run: the starting weights

    def progress(frac: float, t: np.ndarray, y: dict[str, np.ndarray]) -> None:
        nonlocal last_push
        now = time.perf_counter()
        if now - last_push < STREAM_PERIOD and frac < 1.0:
            return
        last_push = now
        partial = pr.RunRecord(spec, t.copy(), {k: v.copy() for k, v in y.items()},
                               "running", "", {}, _history(ctrl), params)
        model.put_run(spec.kind, partial, streaming=True)
        render.sim_status(progress=100.0 * (n_done + frac) / n_total)
        render.show_runs(model.runs_copy(), t_grid, a.inputs)

    res = pr.run_simulation(a, req.disturbance, ctrl, progress=progress, cancel=cancel)
    return pr.RunRecord(spec, res.t, res.y, res.status, res.message, dict(res.metrics),
                        _history(ctrl), params)


def simulation_job(model: SessionModel, render: Renderer, req: SimRequest,
                   cancel: threading.Event, notify: Notify) -> None:
    """Run each controller kind of ``req`` on the analysed operating point."""
    a = model.snapshot().result
    scenario = _check(req, a, render, notify)
    if scenario is None:
        return
    assert isinstance(a, pa.Analysis)
    model.start_runs((a.inputs, req.disturbance))
    t_grid = np.linspace(0.0, scenario.t_end, int(min(1501, scenario.t_end / scenario.dt + 1)))
    problems: list[str] = []
    for n_done, kind in enumerate(req.kinds):
        if cancel.is_set():
            break
        spec = req.controllers[kind]
        render.sim_status(animated=True)
        try:
            ctrl = _make(spec, a, render, cancel)
        except ValueError as exc:
            msg = user_message(exc, action=f"The {kind} design")
            problems.append(f"{spec.label()}: {msg}")
            notify(f"No {kind} controller", msg, color="yellow", auto_close_seconds=8.0)
            continue
        if ctrl is _STOPPED or cancel.is_set():
            break
        render.sim_status(f"_Running **{spec.label()}** ({n_done + 1}/{len(req.kinds)})…_")
        rec = _run_one(model, render, a, req, spec, ctrl, t_grid, n_done, cancel)
        model.put_run(kind, rec)
        render.show_runs(model.runs_copy(), t_grid, a.inputs)
        if rec.status not in ("ok", "cancelled"):
            problems.append(f"{spec.label()}: {mv.status_words(rec)} — "
                            f"{person_text(rec.message, action='The simulation')}")
    render.sim_status(animated=False)
    export_html.warm_up()        # plotly.js compressed for the download that usually follows
    if cancel.is_set():
        render.sim_status("_Stopped._")
        return
    _finish(model, render, a, req, problems)


def _finish(model: SessionModel, render: Renderer, a: pa.Analysis, req: SimRequest,
            problems: list[str]) -> None:
    """Progress 100 %, the chosen run in the 3D diagram, the summary line."""
    render.sim_status(progress=100.0)
    runs = model.runs_copy()
    done = [k for k in req.kinds if k in runs]
    pick = req.show_kind if req.show_kind in runs else (done[-1] if done else None)
    if pick is not None and runs[pick].t.size >= 2:
        rec = runs[pick]
        render.play(rec.t, pr.scene_run_arrays(a, req.disturbance, rec))
    text = (f"**Finished** ({', '.join(runs)}) — {a.inputs.describe()}, "
            f"{pr.DISTURBANCES[req.disturbance.preset]}")
    if problems:
        text += "\n\n" + "\n".join(f"- {p}" for p in problems)
    render.sim_status(text)


class Jobs:
    """The analysis, simulation and export workers of one session.

    Parameters
    ----------
    name : str
        Suffix of the worker threads' names (the client id).
    model : SessionModel
    render : Renderer
    notify : callable
        Shows a notification in the session's browser.
    """

    def __init__(self, name: str, model: SessionModel, render: Renderer,
                 notify: Notify) -> None:
        self.model = model
        self.render = render
        self.notify = notify
        self.analysis = LatestWinsWorker(f"analysis-{name}",
                                         on_error=self._error("Analysis failed", "The analysis"))
        self.simulation = LatestWinsWorker(f"simulation-{name}", on_error=self._sim_error)
        self.atlas = LatestWinsWorker(f"atlas-{name}",
                                      on_error=self._error("Atlas failed", "The atlas"))
        self.transient = LatestWinsWorker(f"transient-{name}",
                                          on_error=self._error("CCT map failed", "The CCT map"))
        self.on_settled: Callable[[pa.Analysis], None] | None = None
        self.exporter = LatestWinsWorker(f"export-{name}",
                                         on_error=self._error("Export failed", "The export"))
        self._ranking = threading.Lock()       # held by a running best_pair (jobs._rank)
        self._last_analyse = -1e9              # monotonic time of the last analysis request

    def _error(self, title: str, action: str) -> Callable[[BaseException], None]:
        def report(exc: BaseException) -> None:
            self.notify(title, user_message(exc, action=action), color="red",
                        auto_close_seconds=12.0)
        return report

    def _sim_error(self, exc: BaseException) -> None:
        msg = user_message(exc, action="The simulation")
        self.render.sim_status(f"**Simulation failed:** {msg}", animated=False)
        self.notify("Simulation failed", msg, color="red", auto_close_seconds=12.0)

    def analyse(self, req: AnalysisRequest) -> None:
        """Queue an analysis (latest wins).

        A request that follows the previous one within ``FEASIBILITY_REST``
        seconds (a slider being dragged, a number being typed) searches the
        feasible ranges only once the inputs have rested that long.
        """
        now = time.monotonic()
        rest = ih.FEASIBILITY_REST if now - self._last_analyse < ih.FEASIBILITY_REST else 0.0
        self._last_analyse = now
        self.analysis.submit(
            lambda cancel: analysis_job(self.model, self.render, req, cancel, rest,
                                        self.on_settled))

    def _wait_analysed(self, inputs: pa.DashInputs, timeout: float = 5.0) -> None:
        """Until the analysis of ``inputs`` (read at the press) is stored or the worker is idle.

        Not until the worker is idle: the feasible ranges it searches after
        the bars are not needed to simulate.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            r = self.model.snapshot().result
            if (r is not None and r.inputs == inputs) or self.analysis.wait_idle(0.02):
                return

    def simulate(self, req: SimRequest) -> None:
        """Queue a simulation (latest wins); it starts after the pending analysis."""
        def job(cancel: threading.Event) -> None:
            self._wait_analysed(req.inputs)
            simulation_job(self.model, self.render, req, cancel, self.notify)
        self.simulation.submit(job)

    def best_pair(self, req: PairRequest) -> None:
        """Queue a Best pair ranking on the simulation worker (a Run, Stop or newer press cancels it)."""
        def job(cancel: threading.Event) -> None:
            self._wait_analysed(req.inputs)
            best_pair_job(self.model, self.render, req, cancel, self.notify, self._ranking)
        self.simulation.submit(job)

    def export(self, build: Callable[[threading.Event], bytes],
               send: Callable[[bytes], None]) -> None:
        """Queue an export (latest wins): ``send(build(cancel))``. A newer press or the
        session's close cancels it: ``build`` checks ``cancel`` between the zip's members
        (``owpp_dash.export.bundle.bundle``) and nothing is sent. Nothing to export (a ValueError
        of ``build``) is a notification."""
        def job(cancel: threading.Event) -> None:
            try:
                data = build(cancel)
            except ValueError as exc:
                self.notify("Nothing to export", user_message(exc, action="The export"),
                            color="yellow")
                return
            if not cancel.is_set():
                send(data)
        self.exporter.submit(job)

    def stop(self) -> None:
        """Cancel the running simulation (the Stop button)."""
        self.simulation.cancel()

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until every worker has nothing left to do."""
        deadline = time.monotonic() + timeout
        return all(w.wait_idle(max(0.0, deadline - time.monotonic()))
                   for w in (self.analysis, self.simulation, self.exporter, self.atlas,
                             self.transient))

    def close(self) -> None:
        """Cancel everything and stop the threads."""
        self.analysis.close()
        self.simulation.close()
        self.exporter.close()
        self.atlas.close()
        self.transient.close()
