"""What makes the first page and a slider drag fast, checked in-process.

* The dashboard's 3D diagram adds its nodes only when its first frame is
  drawn (``defer_build``), so a page receives its controls and bars first;
  its default light casts no shadows.
* The analysis job sends the bars first and designs the controller (and
  computes the sweep) only once the setting stays put: a burst of slider
  changes designs once, for the final setting.
* The server reads viser's GUI icons at start (``owpp_dash.server.warmup``).
* The bars have fixed margins that hold their slanted labels.

The browser's side (the timings, what is drawn) is measured by
``benchmarks/bench_page_load.py`` and ``benchmarks/bench_browser_latency.py``
and checked by ``tests/browser/test_stress.py``.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import viser

from owpp_dash.figures import measure_bars
from owpp_dash.figures.bars import bottom_margin
from owpp_dash.figures.base import INPUT_LABELS, OUTPUT_LABELS
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.scene import DEFAULT_STATE, SystemScene
from owpp_dash.scene.diagram import Diagram
from owpp_dash.server import warmup
from owpp_dash.session import jobs
from owpp_dash.views import control_view as cv

_spec = importlib.util.spec_from_file_location("owpp_dash_harness_speed",
                                               Path(__file__).with_name("harness.py"))
assert _spec is not None and _spec.loader is not None
_harness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_harness)


@pytest.fixture
def server() -> Iterator[viser.ViserServer]:
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    srv.stop()


def _lights_messages(server: viser.ViserServer) -> list[Any]:
    buf = server._websock_server.get_message_buffer()  # type: ignore[attr-defined]
    with buf.buffer_lock:
        return [m for m in buf.message_from_id.values() if type(m).__name__ == "EnableLightsMessage"]


def test_a_deferred_diagram_adds_its_nodes_on_its_first_frame(server: viser.ViserServer) -> None:
    s = SystemScene(server, defer_build=True)
    try:
        names = server.scene._handle_from_node_name  # type: ignore[attr-defined]
        assert not s.built and s.nodes == {}
        assert "/diagram/ac/sg/rotor" not in names
        assert s.wait_idle(2.0)                  # nothing drawn, nothing sent
        assert s.frames == 0 and not s.built
        s.show_state(dataclasses.replace(DEFAULT_STATE, delta=0.7))
        assert s.wait_idle(10.0)
        assert s.built and s.frames == 1
        assert "/diagram/ac/sg/rotor" in names
        assert "label_sg" in s.nodes and "δ 40.1°" in s.nodes["label_sg"].text
        (lights,) = _lights_messages(server)
        assert lights.enabled and not lights.cast_shadow
    finally:
        s.close()


def test_an_immediate_diagram_is_there_at_once_and_can_have_shadows(
        server: viser.ViserServer) -> None:
    s = SystemScene(server, shadows=True)
    try:
        assert s.built and "/diagram/ac/sg/rotor" in server.scene._handle_from_node_name  # type: ignore[attr-defined]
        (lights,) = _lights_messages(server)
        assert lights.cast_shadow
    finally:
        s.close()
    d = Diagram(server.scene, "/lazy", build=False)
    assert not d.built and d.nodes == {} and len(d.path_names) == len(d.paths) > 0
    d.build()
    d.build()                                   # once
    assert d.built and "flow" in d.nodes


def test_a_burst_of_changes_designs_the_controller_once_for_the_final_setting(
        monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[float] = []
    lock = threading.Lock()
    real = cv.controller_summary

    def counted(a: pa.Analysis, spec: Any, ctrl: Any = None) -> str:
        with lock:
            calls.append(a.inputs.Pw)
        return real(a, spec, ctrl)

    monkeypatch.setattr(jobs.cv, "controller_summary", counted)
    h = _harness.Harness()
    try:
        c = h.connect()
        c.settle()
        with lock:
            calls.clear()
        ctrl_kind = c.controls.ctrl_kind.value
        values = [round(0.80 + 0.01 * k, 2) for k in range(8)]
        for v in values:                       # faster than DESIGN_QUIET apart
            c.send(c.controls.sliders["Pw"], v)
        a = c.settle()
        assert isinstance(a, pa.Analysis) and a.inputs.Pw == values[-1]
        with lock:
            seen = list(calls)
        assert seen and seen[-1] == values[-1]
        assert len(seen) < len(values), seen
        spec = pr.ControllerSpec(kind=ctrl_kind)
        assert c.controls.ctrl_md.content.endswith(real(a, spec))
        c.close()
    finally:
        h.close()


class _Render:
    """Records what an analysis job shows; ``newer`` is set right after the bars
    (a newer request cancelling the job)."""

    def __init__(self, cancel: threading.Event, newer: bool) -> None:
        self.cancel, self.newer, self.shown = cancel, newer, []

    def show_analysis(self, *_a: Any) -> None:
        self.shown.append("analysis")
        if self.newer:
            self.cancel.set()

    def show_controller(self, *_a: Any, **_k: Any) -> None:
        self.shown.append("controller")

    def show_teaching(self, *_a: Any) -> None:      # follows the design (not timed here)
        pass

    def show_feasibility(self, *_a: Any, **_k: Any) -> None:
        pass

    def show_sweep(self, *_a: Any) -> None:
        self.shown.append("sweep")


@pytest.mark.parametrize("newer", [True, False])
def test_the_design_and_the_sweep_wait_for_the_setting_to_stay_put(newer: bool) -> None:
    from owpp_dash.controls.panel import Display
    from owpp_dash.session.state import SessionModel

    model = SessionModel()
    cancel = threading.Event()
    render = _Render(cancel, newer)
    req = model.new_request(dataclasses.replace(pa.DashInputs(), Pw=0.85), Display())
    jobs.analysis_job(model, render, req, cancel)  # type: ignore[arg-type]
    assert render.shown == (["analysis"] if newer else ["analysis", "controller", "sweep"])


def test_the_icons_the_dashboard_names_are_read_at_start() -> None:
    from viser._icons import svg_from_icon

    icons = warmup.used_icons()
    assert viser.Icon.CHART_BAR in icons and viser.Icon.PLAYER_PLAY in icons
    svg_from_icon.cache_clear()
    assert warmup.start().join(60) is None
    info = svg_from_icon.cache_info()
    assert info.currsize == len(icons)
    for icon in icons:
        assert svg_from_icon(icon).lstrip().startswith("<svg")
    assert svg_from_icon.cache_info().hits >= len(icons)


def test_bar_margins_are_fixed_and_hold_the_longest_label() -> None:
    for labels in (INPUT_LABELS, OUTPUT_LABELS):
        keys = list(labels)
        spec = measure_bars(keys, np.linspace(0.1, 1.0, len(keys)), title="t", y_title="y",
                            kind="input" if labels is INPUT_LABELS else "output")
        lay = spec["layout"]
        assert lay["xaxis"]["automargin"] is False and lay["yaxis"]["automargin"] is False
        longest = max(len(v) for v in labels.values())
        # plotly's own automargin measured 77 px (20 characters) and 75 px (18).
        assert lay["margin"]["b"] == bottom_margin(list(labels.values()))
        assert lay["margin"]["b"] >= {20: 77, 18: 75}.get(longest, 0)
    assert bottom_margin(["Pm"]) == 54 and bottom_margin(["x" * 30], font_px=24) == 200


def test_waiting_for_the_page_asks_it_once_and_gives_up_on_no_answer(
        caplog: pytest.LogCaptureFixture) -> None:
    from owpp_dash.scene import PAGE_SYNC_TIMEOUT_S, wait_for_page

    asked: list[tuple[str, float]] = []

    class Storage:
        def __init__(self, answer: bool) -> None:
            self.answer = answer

        def get_item(self, key: str, timeout: float) -> None:
            asked.append((key, timeout))
            if not self.answer:
                raise TimeoutError("no answer")

    class Client:
        def __init__(self, answer: bool) -> None:
            self.local_storage = Storage(answer)

    wait_for_page(Client(True))
    assert asked == [("owpp-dash-sync", PAGE_SYNC_TIMEOUT_S)]
    with caplog.at_level("INFO", logger="owpp_dash.scene.page"):
        wait_for_page(Client(False))                   # returns: the diagram is built anyway
    assert "without waiting for the page" in caplog.text
    wait_for_page(object())                            # a server's scene: nothing to wait for
    assert len(asked) == 2
