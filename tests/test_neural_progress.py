"""Neural pre-training reports real progress and stops on request; the learning summary says
how the run ended (issue 12, item 8) in the units of its plot."""

from __future__ import annotations

import dataclasses
import importlib.util
import re
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import owpp_model as om
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.views import control_view as cv
from owpp_dash.views import metrics_view as mv
from owpp_dash.views import pretrain_view
from owpp_dash.views.panel import LEARN_PLOTS
from owpp_model.controllers.pretrain import (
    UNIT_COST,
    PretrainCancelled,
    Tracker,
    default_weights_path,
    plant_problem,
    pretrain,
    pretrain_key,
    pretrained_controller,
)
from owpp_model.testing.toy_plant import toy_problem

SMALL = {"identifier_epochs": 60, "n_excite": 1, "n_cascade": 1, "n_record": 1}
"""A short pre-training (every stage, few units of work)."""


# ------------------------------------------------------------------ the tracker
def test_the_tracker_weights_each_stage_by_its_cost() -> None:
    t = Tracker([("record", 2), ("epoch", 100), ("episode", 3)])
    total = 2 * UNIT_COST["record"] + 100 * UNIT_COST["epoch"] + 3 * UNIT_COST["episode"]
    assert t.fraction(0, 0.0) == 0.0
    assert t.fraction(0, 1.0) == pytest.approx(2 * UNIT_COST["record"] / total)
    assert t.fraction(1, 0.5) == pytest.approx((2 * UNIT_COST["record"] + 50) / total)
    assert t.fraction(2, 1.0) == 1.0
    with pytest.raises(ValueError, match="unknown kind of pre-training work 'epochs'"):
        Tracker([("epochs", 3)])
    with pytest.raises(ValueError, match="cannot have -1 units"):
        Tracker([("epoch", -1)])


# -------------------------------------------------------------- pre-training itself
def _state(res: Any) -> list[np.ndarray]:
    sd = res.controller.state_dict()
    return [v.numpy() for part in ("identifier", "controller") for v in sd[part].values()]


def test_pretraining_reports_the_fraction_done_from_0_to_1_and_learns_the_same() -> None:
    problem = toy_problem(output="delta")
    seen: list[tuple[float, str]] = []
    res = pretrain(problem, progress=lambda f, m: seen.append((f, m)), **SMALL)
    fractions = [f for f, _ in seen]
    assert fractions[0] == 0.0 and fractions[-1] == 1.0
    assert all(b >= a for a, b in zip(fractions, fractions[1:], strict=False))
    text = " | ".join(m for _, m in seen)
    for stage in ("recording plant episode 1 of 2", "identifier epoch 60 of 60",
                  "learning episode 1 of 2", "2 learning episodes done"):
        assert stage in text
    # every epoch below a hundred epochs (then about every hundredth), and the start
    assert sum("identifier epoch" in m for _, m in seen) == 61
    # reporting changes nothing: same weights as without a callback
    plain = pretrain(problem, **SMALL)
    for a, b in zip(_state(res), _state(plain), strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_set_cancel_event_stops_pretraining_at_the_next_report() -> None:
    problem = toy_problem(output="delta")
    stop = threading.Event()
    seen: list[float] = []

    def progress(f: float, _m: str) -> None:
        seen.append(f)
        if f > 0.3:
            stop.set()

    with pytest.raises(PretrainCancelled):
        pretrain(problem, progress=progress, cancel=stop, **SMALL)
    assert seen and seen[-1] > 0.3 and sum(f > 0.3 for f in seen) == 1
    stop2 = threading.Event()
    stop2.set()
    with pytest.raises(PretrainCancelled):
        pretrain(problem, progress=lambda f, m: pytest.fail("reported after cancel"),
                 cancel=stop2, **SMALL)


def test_pretrained_controller_says_where_its_weights_came_from(heavy, tmp_path) -> None:
    op, _lin = heavy
    params = om.SystemParams()
    shipped = pretrained_controller(params, op, save=False)
    assert shipped.pretrain_info["source"] == "shipped"
    stop = threading.Event()
    stop.set()
    kw = dict(cache_dir=tmp_path, shipped=False, **SMALL)
    with pytest.raises(PretrainCancelled):
        pretrained_controller(params, op, cancel=stop, **kw)
    key, _ = pretrain_key(plant_problem(params, op), **SMALL)
    assert not default_weights_path(key, tmp_path).exists()       # nothing stored
    trained = pretrained_controller(params, op, **kw)
    info = trained.pretrain_info
    assert info["source"] == "trained" and info["key"] == key
    assert (tmp_path / info["file"]).is_file()
    again = pretrained_controller(params, op, **kw)
    assert again.pretrain_info == {**info, "source": "cache"}


# ------------------------------------------------------------------ the status line
def test_the_time_left_is_the_elapsed_time_scaled_by_the_fraction_left() -> None:
    assert pretrain_view.time_left(0.25, 10.0) == pytest.approx(30.0)
    assert pretrain_view.time_left(1.0, 10.0) == 0.0
    assert pretrain_view.time_left(pretrain_view.MIN_FRACTION / 2, 10.0) is None
    text = pretrain_view.pretrain_text(0.4, 8.0, "identifier epoch 600 of 1500")
    assert "**40 %**" in text and "8 s elapsed" in text and "about 12 s left" in text
    assert "identifier epoch 600 of 1500" in text
    assert "estimating the time left" in pretrain_view.pretrain_text(0.01, 1.0, "recording")


_spec = importlib.util.spec_from_file_location(
    "owpp_dash_test_harness", Path(__file__).with_name("harness.py"))
assert _spec is not None and _spec.loader is not None
_harness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_harness)


@pytest.fixture
def client(tmp_path, monkeypatch) -> Iterator[Any]:
    monkeypatch.setenv("OWPP_CACHE_DIR", str(tmp_path))     # no stored weights for new points
    h = _harness.Harness()
    c = h.connect()
    c.settle()
    yield c
    h.close()


def test_the_page_shows_pretraining_progress_and_stop_cancels_it(client: Any) -> None:
    k = client.controls
    client.set(k.sliders["Pw"], 0.83)        # no shipped weights here
    client.set(k.ctrl_kind, "neural")
    a = client.settle()
    assert isinstance(a, pa.Analysis)
    client.click(k.run_group, "Run")
    pattern = re.compile(r"\*\*(\d+) %\*\*.* elapsed, about (\d+) s left")
    m = client.wait_for(lambda: pattern.search(k.run_status.content), timeout=120.0,
                        what="the pre-training's progress with an estimate")
    assert "Pre-training the neural controller" in k.run_status.content
    assert int(m.group(1)) >= round(100 * pretrain_view.MIN_FRACTION)
    assert abs(k.progress.value - int(m.group(1))) <= 10        # the bar shows the same fraction
    t0 = time.monotonic()
    client.click(k.run_group, "Stop")
    client.wait_sim("Stopped", timeout=30.0)
    assert time.monotonic() - t0 < 30.0        # a whole pre-training would take minutes here
    assert "neural" not in client.session.model.runs_copy()


# ------------------------------------------------------------- the learning summary
def _synthetic_neural_run(status: str, t_end: float, *, n: int = 400) -> pr.RunRecord:
    """A neural run record as the simulator leaves it (history of n samples)."""
    t = np.linspace(0.0, t_end, n)
    omega = 1e-3 * np.sin(2 * np.pi * t) * np.exp(-0.1 * t)
    omega_hat = np.concatenate([[np.nan], omega[:-1] + 2e-5 * np.cos(t[1:])])
    e_id = 0.5 * (omega - omega_hat) ** 2
    hist = {"t": t, "omega": omega, "omega_hat": omega_hat, "e_id": e_id, "u": 0.01 * omega,
            "id_w_out": np.zeros((n, 4)), "co_w_out": np.zeros((n, 4))}
    spec = pr.ControllerSpec(kind="neural")
    return pr.RunRecord(spec, t, {"delta": t, "omega": omega}, status, "", {}, hist)


def test_a_pole_slip_run_summary_says_so_first_and_never_success() -> None:
    r = _synthetic_neural_run("pole_slip", 12.2)
    text = cv.learning_summary(r)
    assert text.startswith("**Run status: pole slip at t = 12.2 s**")
    assert "lost synchronism" in text and "failed" in text
    assert "success" not in text.lower() and "Run status: ok" not in text
    assert cv.learning_data(r)["text"] == text
    for status in ("unstable", "diverged", "controller_fault"):
        assert "failed" in cv.learning_summary(dataclasses.replace(r, status=status))
    ok = cv.learning_summary(_synthetic_neural_run("ok", 20.0))
    assert ok.startswith("**Run status: ok**") and "t = 20.0 s" in ok and "failed" not in ok


def test_the_summary_and_the_plot_give_the_identifier_error_in_one_unit() -> None:
    r = _synthetic_neural_run("ok", 20.0)
    d = cv.learning_data(r)
    assert cv.ERR_UNIT in LEARN_PLOTS["e_id"][0] and f"({cv.ERR_UNIT})" in d["text"]
    _t, plotted = d["e_id"]
    m = re.search(r"run: ([\d.e+-]+) → ([\d.e+-]+)\.", d["text"])
    assert m
    k = plotted.size // 10
    # the summary's numbers are means of the plotted values (first vs last tenth)
    assert float(m.group(1)) == pytest.approx(np.mean(plotted[:k]), rel=2e-3)
    assert float(m.group(2)) == pytest.approx(np.mean(plotted[-k:]), rel=2e-3)


def test_the_default_points_neural_run_summary_states_its_status() -> None:
    """At the dashboard's default (light) point on the default disturbance, as the page runs it."""
    a = pa.analyse(pa.DashInputs())
    spec = pr.ControllerSpec(kind="neural")
    ctrl = pr.make_controller(spec, a)
    res = pr.run_simulation(a, pr.DisturbanceSpec(), ctrl)
    rec = pr.RunRecord(spec, res.t, res.y, res.status, res.message, dict(res.metrics),
                       dict(ctrl.history))
    text = cv.learning_summary(rec)
    assert text.startswith(f"**Run status: {mv.status_words(rec)}**")
    assert ("failed" in text) == (rec.status != "ok")
