"""Hand-crafted client messages (issue 13 item 9): only values the page offers get through.

A real server and websocket client in-process (tests/harness.py): the raw
``GuiUpdateMessage`` a hostile client could send, then checks that the handle
kept its value, no analysis ran with it, and the session still works.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest

from owpp_dash.controls import settings as st
from owpp_dash.pipeline import analysis as pa
from owpp_dash.server.client_input import refusal, shape_refusal, upload_refusal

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


def _camera(**over: Any) -> Any:
    from viser import _messages as m
    kw = dict(wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.0, 0.0, 5.0), fov=0.9, near=0.01, far=1e3,
              image_height=600, image_width=800, look_at=(0.0, 0.0, 0.0), up_direction=(0, 0, 1.0))
    return m.ViewerCameraMessage(**{**kw, **over})


def _update(uuid: Any, updates: Any) -> Any:
    from viser import _messages as m
    return m.GuiUpdateMessage(uuid=uuid, updates=updates)


@pytest.mark.parametrize("message, refused", [
    (_update("abc", {"value": 1}), False),
    (_update(["abc"], {"value": 1}), True),            # unhashable id: TypeError in viser
    (_update({"u": 1}, {"value": 1}), True),
    (_update("abc", [("value", 1)]), True),
    (_update("abc", {1: 2}), True),
    (_update("x" * 20_000, {"value": 1}), True),
    (_camera(), False),
    (_camera(position=(math.nan, 0.0, 0.0)), True),    # poisons the camera: later re-framing raises
    (_camera(fov=math.inf), True),
    (_camera(look_at=(1e300, 0.0, 0.0)), True),
    (_camera(image_width=10**12), True),
    (_camera(image_height=-1), True),
    (_camera(position=(0.0, 0.0)), True),
])
def test_shape_refusal(message: Any, refused: bool) -> None:
    assert (shape_refusal(message) is not None) is refused


def test_an_upload_must_name_an_upload_button_and_stay_small() -> None:
    from viser import _messages as m
    uploaded = type("UploadedFile", (), {})()
    gui = type("Gui", (), {})()
    gui._gui_input_handle_from_uuid = {"up": type("H", (), {"_impl": type("S", (), {"value": uploaded})}),
                                       "pw": type("H", (), {"_impl": _Slider})}
    gui._current_file_upload_states = {"t": {"transferred_bytes": 90, "total_bytes": 100}}

    def start(uuid: str, size: int, parts: int) -> Any:
        return m.FileTransferStartUpload(source_component_uuid=uuid, transfer_uuid="t",
                                         filename="s.json", mime_type="x", part_count=parts,
                                         size_bytes=size)
    assert upload_refusal(gui, start("up", 100, 1)) is None
    assert upload_refusal(gui, start("pw", 100, 1))          # viser would set Pw to a file
    assert upload_refusal(gui, start("nope", 100, 1))
    assert upload_refusal(gui, start("up", 10**9, 1))
    assert upload_refusal(gui, start("up", 10, 11))

    def part(n: int) -> Any:
        return m.FileTransferPart(source_component_uuid="up", transfer_uuid="t", part_index=1,
                                  content=b"x" * n)
    assert upload_refusal(gui, part(10)) is None
    assert upload_refusal(gui, part(11))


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
    assert isinstance(a, pa.Analysis) and a.inputs.Pw == 1.0


def _upload(client: Any, handle: Any, content: bytes, tid: str) -> None:
    """Send a file the way viser's upload button does (start, then one part)."""
    for msg in ({"type": "FileTransferStartUpload", "source_component_uuid": handle._impl.uuid,
                 "transfer_uuid": tid, "filename": "s.json", "mime_type": "application/json",
                 "part_count": 1, "size_bytes": len(content)},
                {"type": "FileTransferPart", "source_component_uuid": handle._impl.uuid,
                 "transfer_uuid": tid, "part_index": 0, "content": content}):
        client._ws.send(msgspec.msgpack.encode(msg))


def test_an_upload_to_a_dropdown_is_refused_and_one_to_the_upload_button_still_loads(
        client: Any) -> None:
    k = client.controls
    s = dataclasses.replace(st.settings_from_controls(k), Pw=0.55)
    data = st.to_json(s).encode()
    _upload(client, k.frame, data, "to-a-dropdown")          # viser would set it to the file
    client.sync()
    assert k.frame.value in k.frame.options
    _upload(client, client.session.share.upload, data, "to-the-button")
    client.wait_for(lambda: k.sliders["Pw"].value == 0.55, what="the uploaded settings")
    assert client.settle().inputs.Pw == 0.55
