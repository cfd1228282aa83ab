"""The per-browser resource caps (issue 13): the export's size bound, one export at a time and
cancelled with its session, and the page's sentence naming the caps with the code's numbers."""

from __future__ import annotations

import dataclasses
import importlib.util
import io
import re
import threading
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from owpp_dash.content import texts
from owpp_dash.controls.number_field import T_END_MAX
from owpp_dash.export import bundle as export
from owpp_dash.export.runs import MAX_SAMPLES
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.session.jobs import Jobs
from owpp_dash.session.state import SessionModel
from owpp_model.simulation.result import Cancelled

_spec = importlib.util.spec_from_file_location("owpp_dash_harness_bounds",
                                               Path(__file__).with_name("harness.py"))
assert _spec is not None and _spec.loader is not None
_harness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_harness)


def _longest_run_samples() -> int:
    """Samples of the longest run a person can ask for (a custom disturbance of T_END_MAX)."""
    sc = pr.make_scenario(dataclasses.replace(pr.DisturbanceSpec(), preset="custom",
                                              t_end=T_END_MAX))
    return int(round(sc.t_end / sc.dt)) + 1


# ------------------------------------------------------------------ the export's size
def test_the_largest_possible_export_stays_below_its_documented_cap() -> None:
    """Every controller kind run for T_END_MAX, every signal a run has, random values (which
    compress worst): the zip is at most EXPORT_MAX_BYTES and the traces were decimated."""
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    spec = pr.ControllerSpec(kind="lead-lag")
    res = pr.run_simulation(a, dataclasses.replace(pr.DisturbanceSpec(), preset="custom",
                                                   t_end=2.0), pr.make_controller(spec, a))
    n = _longest_run_samples()
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, T_END_MAX, n)
    runs = {k: pr.RunRecord(dataclasses.replace(spec, kind=k), t,
                            {s: rng.standard_normal(n) for s in res.y}, "ok", "",
                            dict(res.metrics), {}, {})
            for k in pr.CONTROLLER_KINDS}
    data = export.bundle(a, None, runs, {}, disturbance=pr.DisturbanceSpec(),
                         runs_inputs=a.inputs)
    assert len(data) <= export.EXPORT_MAX_BYTES
    rows = zipfile.ZipFile(io.BytesIO(data)).read("runs.csv").decode().splitlines()
    body = [r for r in rows if r and not r.startswith("#")]
    assert len(body) - 1 <= len(runs) * MAX_SAMPLES < len(runs) * n       # decimated
    stop = threading.Event()
    stop.set()
    with pytest.raises(Cancelled):           # a cancelled export stops between its members
        export.bundle(a, None, runs, {}, runs_inputs=a.inputs, cancel=stop)


# ------------------------------------------------------------------ the export job
class _Build:
    """A zip build that waits until released (how long a build lasts is the test's choice)."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.started = threading.Event()
        self.release = threading.Event()

    def __call__(self, _cancel: threading.Event) -> bytes:
        self.started.set()
        assert self.release.wait(30)
        return self.data


@pytest.fixture
def jobs() -> Iterator[tuple[Jobs, list[tuple[str, str]]]]:
    notes: list[tuple[str, str]] = []
    j = Jobs("test", SessionModel(), None,  # type: ignore[arg-type]  # the export never renders
             lambda title, body, **_kw: notes.append((title, body)))
    yield j, notes
    j.close()


def test_a_newer_export_press_replaces_the_running_one(jobs: Any) -> None:
    j, _notes = jobs
    sent: list[bytes] = []
    first, second = _Build(b"first"), _Build(b"second")
    j.export(first, sent.append)
    assert first.started.wait(30)
    j.export(second, sent.append)           # while the first is being built
    first.release.set()
    second.release.set()
    assert j.wait_idle(30)
    assert sent == [b"second"]              # one export at a time; the newest is sent


def test_a_closed_sessions_export_is_not_sent(jobs: Any) -> None:
    j, _notes = jobs
    sent: list[bytes] = []
    build = _Build(b"zip")
    j.export(build, sent.append)
    assert build.started.wait(30)
    closer = threading.Thread(target=j.close)        # the browser left mid-build
    closer.start()
    running = j.exporter._running
    for _ in range(6000):                             # until close has cancelled the build
        if running is None or running.cancel.is_set():
            break
        threading.Event().wait(0.005)
    build.release.set()
    closer.join(30)
    assert sent == []


def test_nothing_to_export_is_a_notification(jobs: Any) -> None:
    j, notes = jobs

    def empty(_cancel: threading.Event) -> bytes:
        raise ValueError("nothing to export yet: no valid analysis and no simulation run")

    j.export(empty, lambda _d: pytest.fail("sent"))
    assert j.wait_idle(30)
    assert notes and notes[0][0] == "Nothing to export" and "nothing to export yet" in notes[0][1]


# ------------------------------------------------------------------ the page's sentence
def _numbers(text: str) -> str:
    return " ".join(text.split())


def test_the_limits_sentence_names_the_codes_caps() -> None:
    t = _numbers(texts.RESOURCE_LIMITS)
    m = re.search(r"simulated time ≤ (\d+) s \(at most (\d+) samples per run\)", t)
    assert m, t
    assert float(m.group(1)) == T_END_MAX
    assert int(m.group(2)) == _longest_run_samples()
    m = re.search(r"an export is at most (\d+) MB", t)
    assert m and int(m.group(1)) * 1_000_000 == export.EXPORT_MAX_BYTES
    assert "one job of each kind at a time" in t and "closing the page stops its work" in t


def test_the_page_shows_the_limits_beside_the_simulated_time() -> None:
    h = _harness.Harness()
    try:
        c = h.connect()
        gui = c.session.client.gui
        box = c.controls.t_end
        tab = gui._container_handle_from_uuid[box._impl.parent_container_id]
        shown = [getattr(ch, "content", None) for ch in tab._children.values()]
        assert texts.RESOURCE_LIMITS in shown
    finally:
        h.close()
