"""The page's plotly.js is the vendored basic bundle, and no page figure needs more."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import plotly
import pytest
import viser

from owpp_dash.figures.base import PrebuiltFigure
from owpp_dash.page import plotly_bundle as pb


def test_the_vendored_bundle_is_the_basic_build_of_the_report_s_plotly_js() -> None:
    full = (Path(plotly.__file__).parent / "package_data" / "plotly.min.js").read_text()
    src = pb.bundle_source()
    assert src.lstrip().startswith("/**\n* plotly.js (basic - minified)")
    assert pb.bundle_version(src) == pb.bundle_version(full)      # same release as the report's
    assert "window.Plotly = Plotly" in src[-200:]                 # what viser's page calls
    assert len(src) < len(full) / 3


def test_a_trace_the_bundle_cannot_draw_is_refused_by_name() -> None:
    with pytest.raises(pb.UnsupportedTraceError, match="'scatterpolar'.*bar, pie, scatter"):
        PrebuiltFigure({"data": [{"type": "bar"}, {"type": "scatterpolar"}], "layout": {}})
    PrebuiltFigure({"data": [{"type": "bar"}, {"x": [0]}], "layout": {}})   # default: scatter


class _Client:
    def __init__(self, gui: Any) -> None:
        self.gui = gui


def test_viser_sends_the_basic_bundle_and_not_its_own(monkeypatch: pytest.MonkeyPatch) -> None:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        sent: list[Any] = []
        iface = server.gui._websock_interface
        monkeypatch.setattr(iface, "queue_message", sent.append)
        pb.install(_Client(server.gui))
        pb.install(_Client(server.gui))                           # once per browser
        server.gui.add_plotly(PrebuiltFigure({"data": [{"type": "bar", "y": np.ones(3)}],
                                              "layout": {}}))  # type: ignore[arg-type]
        js = [m.source for m in sent if type(m).__name__ == "RunJavascriptMessage"]
        assert len(js) == 1                     # the loader, carrying the basic bundle as text
        m = re.search(r"const src = (\".*?\");\n  const st = ", js[0], re.S)
        assert m is not None and json.loads(m.group(1)) == pb.bundle_source()
        assert js[0] == pb.LOADER_JS % m.group(1)
        pb.release(_Client(server.gui))          # evaluate it after the next paint
        js = [m.source for m in sent if type(m).__name__ == "RunJavascriptMessage"]
        assert js[1:] == [pb.RELEASE_JS]
    finally:
        server.stop()


def test_a_viser_without_the_flag_stops_the_dashboard() -> None:
    class _Gui:
        pass

    with pytest.raises(RuntimeError, match="_setup_plotly_js"):
        pb.install(_Client(_Gui()))
