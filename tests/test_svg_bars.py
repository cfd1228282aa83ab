"""The Selection bars drawn as SVG (:mod:`owpp_dash.figures.svg_bars`), read back as XML."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from owpp_dash import figures as fg
from owpp_dash.controls.panel import Display
from owpp_dash.figures.svg_bars import VIEW_H, VIEW_W, nice_ticks, read_meta, tick_text
from owpp_dash.pipeline import analysis as pa
from owpp_dash.views.result_views import analysis_figures

NS = {"s": "http://www.w3.org/2000/svg"}


def _parse(markup: str) -> ET.Element:
    return ET.fromstring(markup)


def _bars(root: ET.Element) -> list[ET.Element]:
    return [r for r in root.iter("{http://www.w3.org/2000/svg}rect")
            if r.get("class") == "owpp-bar"]


def _texts(root: ET.Element, cls: str) -> list[str]:
    return [t.text or "" for t in root.iter("{http://www.w3.org/2000/svg}text")
            if t.get("class") == cls]


@pytest.mark.parametrize("top", [1e-6, 0.0572, 0.19, 1.0, 7.3, 1234.5])
def test_nice_ticks_are_round_steps_from_zero_up_to_the_top(top: float) -> None:
    ticks = nice_ticks(top)
    assert ticks[0] == 0.0 and ticks[-1] <= top * (1 + 1e-9) and 3 <= len(ticks) <= 11
    step = ticks[1] - ticks[0]
    mantissa = step / 10 ** math.floor(math.log10(step))
    assert min(abs(mantissa - m) for m in (1, 2, 5, 10)) < 1e-9
    assert np.allclose(np.diff(ticks), step, rtol=1e-9)
    assert ticks[-1] + step > top * (1 - 1e-9)          # no room for one more


def test_tick_text_writes_numbers_as_plotly_does() -> None:
    assert [tick_text(v) for v in (0.0, 0.01, 0.15, 2.0, 1e-5, 0.30000000000000004)] == [
        "0", "0.01", "0.15", "2", "1e-05", "0.3"]


def test_the_default_bars_are_drawn_to_scale_with_their_values_and_meta() -> None:
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    figs = analysis_figures(a, a, Display())
    for key, values in (("ctrl_bars", a.measures.controllability),
                        ("obs_bars", a.measures.observability)):
        spec = figs[key]
        markup = fg.bars_svg(spec)
        root = _parse(markup)
        assert root.get("viewBox") == f"0 0 {VIEW_W} {VIEW_H}"
        assert read_meta(markup) == spec["layout"]["meta"] and root.get("data-plot-id") == key
        bars = _bars(root)
        assert [float(b.get("data-y")) for b in bars] == [float(v) for v in values]
        y_top = float(root.get("data-y-top"))
        top, bottom = float(root.get("data-plot-top")), float(root.get("data-plot-bottom"))
        assert y_top >= max(values)
        for b, v in zip(bars, values, strict=True):
            h = float(b.get("height"))
            assert h == pytest.approx(v / y_top * (bottom - top), abs=1e-3)
            assert float(b.get("y")) + h == pytest.approx(bottom, abs=1e-3)   # on the axis
        assert _texts(root, "owpp-bar-text") == spec["data"][0]["text"]
        assert _texts(root, "owpp-tick") == spec["data"][0]["x"]
        fills = [b.get("fill") for b in bars]
        best = int(np.argmax(values))
        assert fills.count(fills[best]) == 1                # the largest bar stands out
        assert "STALE" not in markup


def test_stale_nan_and_awkward_text_are_drawn_as_such() -> None:
    spec = fg.measure_bars(("M2", "Pw"), [float("nan"), 0.5], title="Bars <&> 'q'",
                           y_title="σ", stale=True)
    spec["layout"]["meta"] = {"id": "x", "note": "it's \"quoted\" <b>"}
    markup = fg.bars_svg(spec)
    root = _parse(markup)                                 # well-formed despite the text
    assert read_meta(markup) == spec["layout"]["meta"]
    bars = _bars(root)
    assert bars[0].get("data-y") == "" and float(bars[0].get("height")) == 0.0
    assert _texts(root, "owpp-bar-text") == ["n/a", "0.5"]
    assert "STALE" in root.find("s:title", NS).text
    assert any("STALE: last valid result" in (t.text or "")
               for t in root.iter("{http://www.w3.org/2000/svg}text"))
    assert {b.get("fill") for b in bars} == {fg.base.STALE_COLOR}


def test_what_it_cannot_draw_is_refused() -> None:
    grouped = fg.measure_bars(("M2",), {"light": [1.0], "heavy": [2.0]}, title="t", y_title="y")
    with pytest.raises(ValueError, match="one set of bars"):
        fg.bars_svg(grouped)
    negative = fg.measure_bars(("M2",), [-1.0], title="t", y_title="y")
    with pytest.raises(ValueError, match="non-negative"):
        fg.bars_svg(negative)


def test_the_first_slanted_label_stays_inside_with_many_bars() -> None:
    names = ("M1", "delta1", "M2", "delta2", "Pw", "Qw", "Upss", "id_sup", "iq_sup")
    spec = fg.measure_bars(names, np.linspace(0.1, 1.0, len(names)), title="t", y_title="y")
    root = _parse(fg.bars_svg(spec))
    first = _bars(root)[0]
    cx = float(first.get("x")) + float(first.get("width")) / 2
    label = fg.base.INPUT_LABELS.get("M1", "M1")
    reach = 6.6 * len(label) * math.cos(math.radians(30))
    assert cx - reach >= 0
