"""The work of a browser that leaves stops at once; sessions share identical pre-trainings
(issue 13, resource bounds per client).

Sessions are driven in-process (tests/harness.py). A browser leaving is the
websocket closing: the server then runs ``Session.close`` -> ``Jobs.close``,
which cancels the running job. Each test makes the job long in a way that
does not depend on the machine's speed (a simulation whose progress reports
are slowed, a ranking whose simulations wait for their cancel event, a real
pre-training of 10-30 s) and checks that it ended *because it was
cancelled*: by its status or by what the computation saw, not by a time.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

import owpp_model.controllers.pretrain as optr
import owpp_model.controllers.pretrain.phase as phase
from owpp_dash.controls import panel as ctl
from owpp_dash.pipeline import runs as pr
from owpp_dash.pipeline.neural_weights import pretraining
from owpp_dash.session import jobs

_spec = importlib.util.spec_from_file_location("owpp_dash_harness_departed",
                                               Path(__file__).with_name("harness.py"))
assert _spec is not None and _spec.loader is not None
_harness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_harness)

obp = importlib.import_module("owpp_model.controllers.best_pair")  # the module; om.best_pair is the function

SMALL = {"identifier_epochs": 60, "n_excite": 1, "n_cascade": 1, "n_record": 1}
"""A short pre-training (every stage, few units of work)."""


@pytest.fixture
def server(tmp_path, monkeypatch) -> Iterator[Any]:
    monkeypatch.setenv("OWPP_CACHE_DIR", str(tmp_path))     # no stored weights for new points
    h = _harness.Harness()
    yield h
    h.close()


def _leave(server: Any, c: Any) -> None:
    """Close the browser's connection; wait until the server has closed its session."""
    s = c.session
    c.close()
    c.wait_for(lambda: s.client.client_id not in server.app.sessions and s._closed,
               what="the server to close the departed session")
    s.jobs.simulation._thread.join(30)
    assert not s.jobs.simulation._thread.is_alive()


def test_a_departed_clients_simulation_is_cancelled(server: Any, monkeypatch) -> None:
    real = pr.run_simulation

    def slowed(a: Any, dist: Any, ctrl: Any, *, progress: Any = None, cancel: Any = None) -> Any:
        def slow_progress(frac: float, t: Any, y: Any) -> None:
            time.sleep(0.01)              # 300 s in 0.25 s reports: 12 s if never cancelled
            if progress is not None:
                progress(frac, t, y)
        return real(a, dist, ctrl, progress=slow_progress, cancel=cancel)

    monkeypatch.setattr(pr, "run_simulation", slowed)
    c = server.connect()
    k = c.controls
    c.set(k.dist, pr.DISTURBANCES["custom"])
    c.set(k.t_end, f"{ctl.T_END_MAX:g}")
    c.set(k.ctrl_kind, "lead-lag")
    c.settle()
    session = c.session
    c.click(k.run_group, "Run")
    c.wait_for(lambda: "lead-lag" in session.model.runs_copy(), what="the run to stream")
    _leave(server, c)
    rec = session.model.runs_copy()["lead-lag"]
    assert rec.status == "cancelled" and rec.t[-1] < ctl.T_END_MAX


def test_a_departed_clients_best_pair_ranking_is_cancelled(server: Any, monkeypatch) -> None:
    seen: dict[str, Any] = {"threads": [], "cancel": []}
    real = obp.simulate

    def waiting(op: Any, sc: Any, ctrl: Any = None, *, cancel: Any = None, **kw: Any) -> Any:
        """Each candidate's simulation lasts until its cancel event is set (60 s without)."""
        seen["threads"].append(threading.current_thread())
        seen["cancel"].append(cancel)
        if cancel is None:
            time.sleep(60.0)
            return real(op, sc, ctrl, **kw)
        cancel.wait(60.0)
        return SimpleNamespace(status="cancelled")

    monkeypatch.setattr(obp, "simulate", waiting)
    c = server.connect()
    c.settle()
    c.click(c.controls.best_pair)
    c.wait_for(lambda: seen["threads"], what="the ranking to simulate its first candidate")
    ranking = seen["threads"][0]
    _leave(server, c)
    ranking.join(10.0)                 # 6 candidates x 60 s if the cancel never reached it
    assert not ranking.is_alive()
    assert len(seen["threads"]) == 1 and seen["cancel"][0] is not None
    assert c.session.model.best_pair is None


def test_a_departed_clients_pretraining_is_cancelled(server: Any, monkeypatch) -> None:
    outcome: list[str] = []
    ended = threading.Event()
    real = phase.pretrain

    def watched(*args: Any, **kwargs: Any) -> Any:
        try:
            res = real(*args, **kwargs)
        except optr.PretrainCancelled:
            outcome.append("cancelled")
            raise
        finally:
            ended.set()
        outcome.append("finished")
        return res

    shown: list[float] = []
    real_text = jobs.pretrain_view.pretrain_text

    def text(frac: float, elapsed: float, message: str) -> str:
        shown.append(frac)
        return real_text(frac, elapsed, message)

    monkeypatch.setattr(phase, "pretrain", watched)
    monkeypatch.setattr(jobs.pretrain_view, "pretrain_text", text)
    c = server.connect()
    k = c.controls
    c.set(k.sliders["Pw"], 0.77)        # no shipped weights here
    c.set(k.ctrl_kind, "neural")
    c.settle()
    c.click(k.run_group, "Run")
    c.wait_for(lambda: shown, timeout=120.0, what="the pre-training's first report")
    _leave(server, c)
    n_shown = len(shown)
    assert ended.wait(60.0), "the pre-training did not end"
    assert outcome == ["cancelled"]       # not run to its end for nobody
    assert len(shown) == n_shown          # the departed page heard nothing more
    assert pretraining().running() == []


def test_two_sessions_asking_for_the_same_pretraining_share_one(server: Any,
                                                                 monkeypatch) -> None:
    calls: list[dict[str, Any]] = []
    go = threading.Event()
    real = optr.pretrained_controller

    def small(*args: Any, **kwargs: Any) -> Any:
        calls.append(kwargs)
        go.wait(60.0)                    # until both sessions wait on this one
        return real(*args, **{**kwargs, **SMALL})

    monkeypatch.setattr(optr, "pretrained_controller", small)
    a, b = server.connect(), server.connect()
    for c in (a, b):
        c.set(c.controls.sliders["Pw"], 0.79)
        c.set(c.controls.ctrl_kind, "neural")
        c.settle()
    for c in (a, b):
        c.click(c.controls.run_group, "Run")
    shared = pretraining()

    def both_wait() -> bool:
        flights = list(shared._flights.values())
        return len(flights) == 1 and len(flights[0].waiters) == 2

    a.wait_for(both_wait, timeout=60.0, what="both sessions to wait on one pre-training")
    go.set()
    for c in (a, b):
        c.wait_sim("Finished", timeout=120.0)
    assert len(calls) == 1
    ra, rb = (c.session.model.runs_copy()["neural"] for c in (a, b))
    assert ra.controller["start_weights_sha256"] == rb.controller["start_weights_sha256"]
    assert ra.controller["pretraining"]["source"] == "trained"
    assert dataclasses.asdict(ra.spec) == dataclasses.asdict(rb.spec)
