"""Hand-crafted client messages (issue 13 item 9): only values the page offers get through.

A real server and websocket client in-process (tests/harness.py): the raw
``GuiUpdateMessage`` a hostile client could send, then checks that the handle
kept its value, no analysis ran with it, and the session still works.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest

from owpp_dash import pipeline as pl
from owpp_dash.client_input import refusal

_spec = importlib.util.spec_from_file_location("owpp_dash_harness_ci",
                                               Path(__file__).parent / "harness.py")
assert _spec is not None and _spec.loader is not None
_harness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_harness)


class _Slider:
    value, min, max = 0.9, 0.0, 1.6


class _Dropdown:
    value, options = "a", ("a", "b")


@pytest.mark.parametrize("state, updates, refused", [
    (_Slider, {"value": 1.2}, False),
    (_Slider, {"value": math.nan}, True),
    (_Slider, {"value": math.inf}, True),
    (_Slider, {"value": 2.0}, True),
    (_Slider, {"value": "1"}, True),
    (_Slider, {"value": True}, True),
    (_Slider, {"max": 0.0}, True),
    (_Slider, {"value": 1.0, "min": 0.5}, True),
    (_Dropdown, {"value": "b"}, False),
    (_Dropdown, {"value": "zzz"}, True),
    (_Dropdown, {"options": ("x",)}, True),
])
def test_refusal(state: Any, updates: dict, refused: bool) -> None:
    assert (refusal(state, updates) is not None) is refused


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    with _harness.harness() as h:
        c = h.connect()
        c.settle()
        yield c


def _raw(client: Any, handle: Any, updates: dict) -> None:
    client._ws.send(msgspec.msgpack.encode({"type": "GuiUpdateMessage",
                                            "uuid": handle._impl.uuid, "updates": updates}))


def test_hand_crafted_updates_change_nothing_and_the_session_keeps_serving(client: Any) -> None:
    k = client.controls
    pw = k.sliders["Pw"]
    before = (pw.value, pw.min, pw.max, k.frame.value, k.frame.options)
    n_analyses = client.session.model.snapshot().valid
    for h, upd in ((pw, {"value": math.nan}), (pw, {"value": 1e300}), (pw, {"max": 0.0}),
                   (pw, {"value": 1.0, "min": 0.5}), (pw, {"_impl": None}),
                   (k.frame, {"value": "no such frame"}), (k.frame, {"options": ("x",)}),
                   (k.hvdc, {"value": "yes"}), (k.run_group, {"value": "Explode"}),
                   (k.export_button, {"value": True, "label": "pwned"})):
        _raw(client, h, upd)
    client.sync()
    assert (pw.value, pw.min, pw.max, k.frame.value, k.frame.options) == before
    assert k.export_button.label != "pwned"
    assert client.session.model.snapshot().valid is n_analyses       # nothing recomputed
    # a legitimate change still works afterwards
    client.set(pw, 1.0)
    a = client.settle()
    assert isinstance(a, pl.Analysis) and a.inputs.Pw == 1.0
