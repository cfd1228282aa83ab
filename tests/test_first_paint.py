"""A new page gets its first picture first (:mod:`owpp_dash.page.first_paint`), checked in-process.

The status line and the Selection bars of the defaults are sent, then a
request to say when they are painted; the controls and the other views follow
only after the answer (or after :data:`~owpp_dash.page.first_paint.FIRST_PAINT_TIMEOUT_S`
from a page that never answers). plotly.js follows the first picture too.
The browser's side is ``tests/browser/test_dashboard.py``.
"""

from __future__ import annotations

import importlib.util
import logging
import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from owpp_dash.figures.svg_bars import read_meta
from owpp_dash.page import first_paint
from owpp_dash.pipeline import analysis as pa
from owpp_dash.views import splash

_spec = importlib.util.spec_from_file_location("owpp_dash_harness_first_paint",
                                               Path(__file__).with_name("harness.py"))
assert _spec is not None and _spec.loader is not None
_harness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_harness)

_Y_RE = re.compile(r'data-y="([^"]*)"')


class Recorder(_harness.Client):
    """A client that notes every message it receives, with its arrival time."""

    def __init__(self, url: str, session_of: Any) -> None:
        self.log: list[tuple[float, dict[str, Any]]] = []
        super().__init__(url, session_of)

    def _on_messages(self, messages: list[dict[str, Any]]) -> None:
        now = time.perf_counter()
        self.log.extend((now, m) for m in messages)
        super()._on_messages(messages)


class Silent(Recorder):
    """A client that never says it painted (a page without the hook)."""

    answers_first_paint = False


@pytest.fixture
def h() -> Iterator[Any]:
    with _harness.harness() as hh:
        yield hh


def _arrived(c: Any, pred: Any, what: str) -> int:
    """Index of the first message matching ``pred``, once it has arrived.

    The session exists (and ``connect`` returns) while viser is still sending
    the page's messages, so a test waits for the ones it reads.
    """
    def found() -> int | None:
        k = next((k for k, (_t, m) in enumerate(list(c.log)) if pred(m)), None)
        return None if k is None else k + 1     # 0 is a valid index, wait_for needs truthy
    return c.wait_for(found, what=what) - 1


def _is_bars(m: dict[str, Any], plot_id: str) -> bool:
    text = str(m.get("props", {}).get("content", "")) + str(m.get("updates", {}))
    return f'data-plot-id="{plot_id}"' in text


def _is_ask(m: dict[str, Any]) -> bool:
    return m.get("type") == "RunJavascriptMessage" and first_paint.ack_uuid(m["source"]) is not None


def test_the_status_and_the_bars_come_first_and_the_rest_after_the_answer(h: Any) -> None:
    c = h.connect(Recorder)
    status = _arrived(c, lambda m: "EM mode" in str(m.get("updates", {}).get("content", "")),
                      "the status line")
    bars = [_arrived(c, lambda m, p=p: _is_bars(m, p), p) for p in ("ctrl_bars", "obs_bars")]
    ask = _arrived(c, _is_ask, "the first-paint question")
    slider = _arrived(c, lambda m: m.get("type") == "GuiSliderMessage", "a slider")
    plotly = _arrived(c, lambda m: m.get("type") == "RunJavascriptMessage"
                      and "__owppPlotly" in m["source"] and "new Function(src)" in m["source"],
                      "plotly.js")
    log = c.log
    assert max(status, *bars) < ask < min(slider, plotly)
    # the page removes its splash once it has painted these bars (owpp_dash.views.splash),
    # unless it was opened with a link: then the session removes it (next test)
    assert splash.AFTER_FIRST_PAINT_JS in log[ask][1]["source"]
    assert not any(_is_removal(m) for _t, m in log)
    # what the first picture shows is the analysis of the defaults the controls start at
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    m = log[bars[0]][1]
    markup = m.get("props", {}).get("content") or m["updates"]["content"]
    drawn = [float(v) for v in _Y_RE.findall(markup)]
    np.testing.assert_allclose(drawn, a.measures.controllability, rtol=1e-12, atol=0)
    assert read_meta(markup)["inputs"]["Pw"] == pytest.approx(pa.DashInputs().Pw)
    # and the first job shows the same again
    _, y, _ = c.bars()
    np.testing.assert_allclose(y, drawn, rtol=1e-12, atol=0)


def test_a_page_that_never_answers_is_built_after_the_timeout(
        h: Any, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO, logger="owpp_dash.page.first_paint"):
        c = h.connect(Silent)
        ask = _arrived(c, _is_ask, "the first-paint question")
        slider = _arrived(c, lambda m: m.get("type") == "GuiSliderMessage", "a slider")
    t_ask, t_slider = c.log[ask][0], c.log[slider][0]
    assert t_slider - t_ask >= 0.9 * first_paint.FIRST_PAINT_TIMEOUT_S
    assert any("did not report its first paint" in r.getMessage() for r in caplog.records)
    c.wait_for(lambda: c.session.model.snapshot().result is not None, what="the first analysis")


def test_the_answer_is_matched_to_its_own_box() -> None:
    src = first_paint._JS.format(uuid="abc-123", painted=first_paint.PAINTED,
                                 after_paint="window.__x = 1;")
    assert first_paint.ack_uuid(src) == "abc-123"
    assert "'abc-123'" in src and f"'{first_paint.PAINTED}'" in src
    assert src.index("window.__x = 1;") < src.index("sendMessage(")   # run, then answer
    assert first_paint.ack_uuid("console.log(1)") is None


def _is_removal(m: dict[str, Any]) -> bool:
    return m.get("type") == "RunJavascriptMessage" and m["source"] == splash.REMOVE_JS


def _bars_pw(m: dict[str, Any]) -> float | None:
    if not _is_bars(m, "ctrl_bars"):
        return None
    markup = m.get("props", {}).get("content") or m["updates"]["content"]
    return float(read_meta(markup)["inputs"]["Pw"])


def test_a_linked_page_s_splash_goes_after_the_bars_of_the_link_not_before(h: Any) -> None:
    c = h.connect(Recorder)
    c.settle()
    c.send(c.session.share.link, "http://h/?pw=0.6&measure=residue")   # as the page script does
    c.wait_for(lambda: any(_is_removal(m) for _t, m in c.log), what="the splash removed")
    log = [m for _t, m in c.log]
    gone = next(k for k, m in enumerate(log) if _is_removal(m))
    # what the page shows when its splash goes: the bars of the link's Pw, in its measure
    last = max(k for k, m in enumerate(log[:gone]) if _bars_pw(m) is not None)
    assert _bars_pw(log[last]) == pytest.approx(0.6)
    markup = log[last].get("props", {}).get("content") or log[last]["updates"]["content"]
    assert read_meta(markup)["kind"] == "residue"
    assert sum(_is_removal(m) for m in log) == 1


def test_a_refused_link_removes_the_splash_at_once(h: Any) -> None:
    c = h.connect(Recorder)
    c.settle()
    c.send(c.session.share.link, "http://h/?pw=abc")
    c.wait_for(lambda: any(_is_removal(m) for _t, m in c.log), what="the splash removed")
    assert "pw" in c.session.share.status.content
