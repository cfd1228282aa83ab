"""The Best pair job: ``owpp_model.best_pair`` for the analysed point, cancellable.

A press of *Best pair* queues :func:`best_pair_job` on the session's
simulation worker (:class:`owpp_dash.session.jobs.Jobs`): a Run, Stop, a newer press
or the browser leaving sets its cancel event, which reaches
``owpp_model.best_pair(cancel=...)``: the ranking ends within one design or
one simulation's cancel check, and nothing is stored.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import owpp_model as om
from owpp_dash.content.messages import user_message
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.session.state import PairRequest, SessionModel
from owpp_dash.views.render import Renderer
from owpp_model.controllers.best_pair import NoActingPairError

__all__ = ["BEST_PAIR_SECONDS", "Notify", "best_pair_job"]

Notify = Callable[..., None]
"""``notify(title, body, color=..., auto_close_seconds=...)``."""

BEST_PAIR_SECONDS = 2.0
"""Typical wall time of ``owpp_model.best_pair`` (the progress bar's scale; docs/control.md)."""


def _pair_analysis(model: SessionModel, req: PairRequest) -> tuple[pa.Analysis | None, str]:
    """The analysis and scenario check of a Best pair press: (analysis, "") or (None, why)."""
    a = model.snapshot().result
    if not isinstance(a, pa.Analysis) or a.inputs != req.inputs:
        return None, (a.text() if isinstance(a, pa.Infeasible)
                      else "the analysis of the current setting is not available yet")
    try:
        pr.make_scenario(req.disturbance).check_faults(a.params.f0)
    except ValueError as exc:
        return None, f"invalid disturbance: {user_message(exc, action='The disturbance')}"
    return a, ""


def _rank(a: pa.Analysis, req: PairRequest, render: Renderer, cancel: threading.Event,
          busy: threading.Lock) -> om.BestPair | None:
    """``owpp_model.best_pair`` on a helper thread (this one moves the progress bar);
    None when cancelled.

    On Stop, a newer request or the session's close this job returns at once,
    and ``cancel``, passed to ``best_pair``, ends the helper within one design
    or one simulation's cancel check (``owpp_model.Cancelled``, dropped). The
    helper holds ``busy`` while it computes and a new ranking waits for it, so
    a session never has two rankings running.
    """
    box: dict[str, Any] = {}
    scenario = pr.make_scenario(req.disturbance)
    while not busy.acquire(timeout=0.05):
        if cancel.is_set():
            return None

    def work() -> None:
        try:
            box["bp"] = om.best_pair(a.op, scenario, lin=a.lin, zeta=req.zeta, cancel=cancel)
        except BaseException as exc:  # noqa: BLE001 - handed to the job's thread
            box["err"] = exc
        finally:
            busy.release()

    th = threading.Thread(target=work, name="best-pair", daemon=True)
    t0 = time.monotonic()
    th.start()
    while th.is_alive():
        th.join(0.05)
        if cancel.is_set():
            return None
        render.sim_status(progress=min(95.0, 100.0 * (time.monotonic() - t0) / BEST_PAIR_SECONDS))
    if "err" in box:
        raise box["err"]
    return box["bp"]


def best_pair_job(model: SessionModel, render: Renderer, req: PairRequest,
                  cancel: threading.Event, notify: Notify,
                  busy: threading.Lock | None = None) -> None:
    """Rank the pairs by what their controller achieves on the chosen disturbance; set the pick."""
    a, why = _pair_analysis(model, req)
    if a is None:
        render.pair_text(f"_Best pair: cannot choose — {why}._")
        notify("No best pair", why, color="yellow", auto_close_seconds=8.0)
        return
    render.pair_text(f"_Choosing the best pair: a controller for each pair that can act, run on "
                     f"“{pr.DISTURBANCES[req.disturbance.preset]}”…_")
    render.sim_status(progress=0.0, animated=True)
    try:
        bp = _rank(a, req, render, cancel, busy or threading.Lock())
    except NoActingPairError as exc:
        msg = user_message(exc, action="The Best pair ranking").rstrip(".")
        render.pair_text(f"_Best pair: {msg}._")
        return
    except ValueError as exc:       # the model could not rank the pairs here (logged)
        msg = user_message(exc, action="The Best pair ranking")
        render.pair_text(f"_Best pair: {msg}_")
        notify("No best pair", msg, color="yellow", auto_close_seconds=8.0)
        return
    finally:
        render.sim_status(animated=False)
    if bp is None:
        render.pair_text("_Best pair stopped._")
        return
    now = model.snapshot().result
    if now is None or now.inputs != req.inputs:
        render.pair_text("_The operating point changed while the pairs were ranked: press Best "
                         "pair again._")
        return
    model.record_best_pair(bp)
    render.sim_status(progress=100.0)
    render.show_best_pair(bp)
    if bp.pick.status != "ok":
        notify("No pair keeps synchronism", bp.reason, color="yellow", auto_close_seconds=10.0)
