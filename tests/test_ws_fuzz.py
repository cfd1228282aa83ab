"""Websocket fuzz (issue 13, Deliver 6): hostile traffic to a real server on 127.0.0.1.

**Attacked**: a real :class:`owpp_dash.app.DashboardApp` (port 0, in-process,
tests/harness.py), over viser's own wire protocol (msgpack frames on a
``viser-v<version>`` websocket), with ``N_MESSAGES`` seeded messages:

* frames the server cannot decode (random bytes, text frames, msgpack of the
  wrong shape, unknown or half-filled message types, camera reports whose
  fields do not cast), each on a throw-away connection: viser closes it;
* messages that decode, on an attacker's own session: ``GuiUpdateMessage``
  for its real GUI ids with wrong-typed values (strings for numbers, NaN,
  ±inf, ±1e308, huge strings, nested dicts, lists, None), values outside a
  dropdown's options, updates of other properties (``min``, ``options``,
  ``_impl``, ...), unknown ids, the *victim's* ids, non-text ids, non-dict
  updates; button holds, form and command messages, uploads, scene clicks
  and pointer events with odd fields, camera reports with NaN or huge sizes,
  ``ShareUrlRequest`` / ``ShareUrlDisconnect``, client-bound message types.

**Asserted**: every undecodable frame closes only its own connection; the
attacker's connection stays open and its controls keep the values the page
can offer; a victim session connected throughout is unaffected (its slider
changes during the attack give exactly ``pipeline.analyse`` of its inputs, its
controls' values and properties are as before); a fresh client afterwards
gets its GUI and the analysis of the defaults; no exception escapes the
server's threads (``threading.excepthook``, asyncio's "never retrieved"
errors, viser's thread-pool tracebacks on stderr, ERROR records) besides
viser's own "connection handler failed" for the frames that closed their
sender; nothing is written outside the test's tmp dirs.
"""

from __future__ import annotations

import importlib.util
import logging
import math
import os
import random
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import pytest
import viser
import websockets.sync.client

from owpp_dash import controls as ctl
from owpp_dash import pipeline as pl

_spec = importlib.util.spec_from_file_location("owpp_dash_harness_fuzz",
                                               Path(__file__).with_name("harness.py"))
assert _spec is not None and _spec.loader is not None
_harness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_harness)

SEED = 20261220
N_CLOSING = 150          # undecodable frames, one throw-away connection each
N_DECODED = 1400         # decodable hostile messages on the attacker's session
VICTIM_EVERY = 200       # the victim moves its slider after this many attack messages
EVIL = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0, 2**63 - 1, -2**63, "1",
        "0.5", "nan", "", "x" * 100_000, "y" * 2_000_000, "é∞\x00", None, True, False, [], [1, 2], {"a": 1},
        {"value": {"value": [math.nan]}}, [[[[[]]]]], b"\x00\xff", 1, 0, -1]
PROPS = ["min", "max", "step", "options", "visible", "disabled", "label", "hint", "_impl",
         "update_cb", "uuid", "is_button", "removed", "order", "sync_cb", "container_uuid"]


def _camera(**over: Any) -> dict[str, Any]:
    m = {"type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": (0.0, 0.0, 5.0),
         "fov": 0.9, "near": 0.01, "far": 1000.0, "image_height": 1000, "image_width": 480,
         "look_at": (0.0, 0.0, 0.0), "up_direction": (0.0, 0.0, 1.0)}
    return {**m, **over}


def _closing(rng: random.Random) -> bytes | str:
    """A frame viser cannot turn into a message (it closes the connection)."""
    enc = msgspec.msgpack.encode
    kind = rng.randrange(9)
    if kind == 0:
        return bytes(rng.getrandbits(8) for _ in range(rng.randrange(1, 600)))
    if kind == 1:
        return "a text frame " * rng.randrange(1, 50)
    if kind == 2:
        return enc(rng.choice([1, -5, 1.5, "GuiUpdateMessage", None, [1, 2], [[{}]], True]))
    if kind == 3:
        return enc({"uuid": "x", "updates": {"value": 1}})
    if kind == 4:
        return enc({"type": rng.choice(["NoSuchMessage", "", 5, None, "Message", "__class__"])})
    if kind == 5:
        return enc({"type": "GuiUpdateMessage", "uuid": "x"})
    if kind == 6:
        return enc({"type": "GuiUpdateMessage", "uuid": "x", "updates": {}, "evil": 1})
    if kind == 7:
        key = rng.choice(["image_width", "image_height", "fov", "near"])
        bad = ["x", None, [1]] + ([math.nan, math.inf] if key.startswith("image") else [])
        return enc(_camera(**{key: rng.choice(bad)}))
    if rng.random() < 0.5:
        return enc({"type": "ScenePointerMessage", "event_type": "click", "ray_origin": None,
                    "ray_direction": None, "screen_pos": 5, "modifier": None})
    return enc({"type": rng.choice(["NotificationShowMessage", "RunJavascriptMessage",
                                    "ResetGuiMessage", "GuiFormDirtyMessage"]),
                "uuid": "n", "source": "alert(1)", "dirty": True})


def _upd(uuid: Any, updates: Any) -> dict[str, Any]:
    return {"type": "GuiUpdateMessage", "uuid": uuid, "updates": updates}


def _evil_value(rng: random.Random, h: Any, **_: Any) -> dict:
    """A real id with a wrong-typed or non-finite value."""
    return _upd(h._impl.uuid, {"value": rng.choice(EVIL)})


def _off_options(rng: random.Random, own: list[Any], **_: Any) -> dict:
    d = rng.choice([h for h in own if getattr(h._impl.props, "options", None) is not None])
    return _upd(d._impl.uuid, {"value": rng.choice(["no such option", d.value + " ",
                                                    d.value.upper(), 0, None, list(d.options)])})


def _other_props(rng: random.Random, h: Any, **_: Any) -> dict:
    ups = {p: rng.choice(EVIL) for p in rng.sample(PROPS, rng.randrange(1, 4))}
    if rng.random() < 0.5:
        ups["value"] = h.value
    return _upd(h._impl.uuid, ups)


def _victims_id(rng: random.Random, victim: list[Any], **_: Any) -> dict:
    v = rng.choice(victim)
    return _upd(v._impl.uuid, {"value": rng.choice([v.value, *EVIL[:6]])})


def _odd_types(rng: random.Random, h: Any, **_: Any) -> dict:
    uuid = h._impl.uuid
    return _upd(rng.choice(["", "no-such-id", "root", 5, None, [uuid], {"u": uuid}]),
                rng.choice([{"value": 1}, [("value", 1)], "value", None, {1: 2},
                            {"value": 1, 2: 3}, {(): 1}]))


def _share(rng: random.Random, **_: Any) -> dict:
    return {"type": rng.choice(["ShareUrlRequest", "ShareUrlDisconnect", "ReplayDoneMessage"])}


def _other_gui(rng: random.Random, h: Any, **_: Any) -> dict:
    t = rng.choice(["GuiButtonHoldMessage", "GuiFormSubmitMessage", "GuiFormDirtyMessage",
                    "CommandTriggerMessage", "GuiCloseModalMessage"])
    m: dict[str, Any] = {"type": t, "uuid": rng.choice([h._impl.uuid, "nope", [h._impl.uuid], 7])}
    if t == "GuiButtonHoldMessage":
        m["frequency"] = rng.choice([1e308, -1.0, 0.0, 5e-324])
    return m


def _upload(rng: random.Random, h: Any, **_: Any) -> dict:
    """Uploads to any element (viser would set its value to the file) and oversized ones."""
    if rng.random() < 0.5:
        return {"type": "FileTransferStartUpload", "source_component_uuid": h._impl.uuid,
                "transfer_uuid": rng.choice(["t", [1]]), "filename": "../../evil",
                "mime_type": "x", "part_count": rng.choice([0, -1, 10**9]),
                "size_bytes": rng.choice([0, -1, 10**15])}
    return {"type": "FileTransferPart", "source_component_uuid": h._impl.uuid,
            "transfer_uuid": rng.choice(["t", "u"]), "part_index": rng.choice([0, -1, 10**9]),
            "content": b"\x00" * rng.randrange(100)}


def _scene(rng: random.Random, nodes: list[str], **_: Any) -> dict:
    return {"type": "SceneNodeClickMessage", "name": rng.choice(nodes + ["/no/such"]),
            "instance_index": rng.choice([None, -1, 10**9]),
            "ray_origin": (math.nan, 0.0, 0.0), "ray_direction": (0.0, math.inf, 0.0),
            "screen_pos": (1e308, -1e308), "modifier": None}


def _odd_camera(rng: random.Random, **_: Any) -> dict:
    """Camera reports that decode: NaN, ±inf, huge or zero sizes."""
    return _camera(**{rng.choice(["image_width", "image_height"]): rng.choice(
        [0, -1, 1, 10**12, 1e300, "7"]),
        rng.choice(["fov", "near", "far"]): rng.choice([math.nan, math.inf, -1.0, "nan"]),
        "position": rng.choice([(math.nan,) * 3, (1e308, 0.0, 0.0), (0.0, 0.0, 5.0)])})


def _server_bound(rng: random.Random, h: Any, **_: Any) -> dict:
    """Types only a server sends, and answers to requests never made."""
    if rng.random() < 0.3:
        return {"type": rng.choice(["RemoveNotificationMessage", "GuiRemoveMessage",
                                    "GuiCloseModalMessage"]), "uuid": rng.choice([h._impl.uuid, "n"])}
    return {"type": "LocalStorageGetItemResponseMessage", "value": rng.choice([None, "x" * 1000]),
            "error": None, "request_uuid": rng.choice(["r", h._impl.uuid])}


DECODED = [(_evil_value, 4), (_off_options, 1), (_other_props, 1), (_victims_id, 1),
           (_odd_types, 1), (_share, 1), (_other_gui, 1), (_upload, 1), (_scene, 1),
           (_odd_camera, 1), (_server_bound, 1)]
"""Kinds of decodable hostile messages and their weights."""


def _decoded(rng: random.Random, own: list[Any], victim: list[Any], nodes: list[str]) -> dict:
    """A hostile message that decodes (the attacker's connection stays open)."""
    make = rng.choices([f for f, _ in DECODED], weights=[w for _, w in DECODED])[0]
    return make(rng, h=rng.choice(own), own=own, victim=victim, nodes=nodes)


def _inputs_of(gui: Any) -> list[Any]:
    return [h for h in gui._gui_input_handle_from_uuid.values() if not h._impl.removed]


def _state(handles: list[Any]) -> dict[str, tuple]:
    """Value and page-visible properties of every input handle, by uuid."""
    out = {}
    for h in handles:
        p = h._impl.props
        out[h._impl.uuid] = (repr(h.value), *(repr(getattr(p, k, None)) for k in
                                              ("min", "max", "step", "options", "visible",
                                               "disabled", "label")))
    return out


def _files(*roots: Path) -> dict[str, tuple[int, int]]:
    skip = {".git", "__pycache__", ".pytest_cache", ".ruff_cache", ".mypy_cache", ".hypothesis"}
    out = {}
    for root in roots:
        for dirpath, dirs, names in os.walk(root):
            dirs[:] = [d for d in dirs if d not in skip]
            for n in names:
                p = os.path.join(dirpath, n)
                try:
                    st = os.stat(p)
                except OSError:
                    continue
                out[p] = (st.st_mtime_ns, st.st_size)
    return out


def _raw(h: Any) -> websockets.sync.client.ClientConnection:
    """A connection that never reports a camera (viser builds no session for it)."""
    with h._lock:                    # keep the harness's count of client ids right
        h._connections += 1
        return websockets.sync.client.connect(
            h.url, subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            max_size=None, compression=None, open_timeout=30)


def _closed_by_server(ws: Any, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            ws.recv(timeout=max(0.01, deadline - time.monotonic()))
    except websockets.exceptions.ConnectionClosed:
        return True
    except TimeoutError:
        return False
    return False


@pytest.fixture
def watched(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[[], list]]:
    """Run in tmp dirs; collect exceptions that escape threads; say what was written."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("OWPP_CACHE_DIR", str(tmp_path / "cache"))
    escaped: list[Any] = []
    monkeypatch.setattr(threading, "excepthook", lambda args: escaped.append(args))
    roots = [Path(__file__).parents[1], Path.home() / ".cache" / "owpp-dash"]
    before = _files(*roots)
    yield lambda: escaped
    after = _files(*roots)
    written = sorted(p for p in after if before.get(p) != after[p])
    assert not written, f"files written outside the tmp dirs: {written[:10]}"


def test_hostile_websocket_traffic_leaves_the_server_and_other_sessions_intact(
        watched: Callable[[], list], caplog: pytest.LogCaptureFixture,
        capfd: pytest.CaptureFixture[str]) -> None:
    rng = random.Random(SEED)
    caplog.set_level(logging.WARNING)
    t0 = time.monotonic()
    with _harness.harness() as h:
        victim = h.connect()
        victim.settle()
        v_handles = _inputs_of(victim.session.client.gui)
        v_before = _state(v_handles)
        attacker = h.connect()
        attacker.settle()
        own = _inputs_of(attacker.session.client.gui)
        a_before = _state(own)
        nodes = list(getattr(attacker.session.client.scene, "_handle_from_node_name", {})) or ["/"]
        sent = closed = 0
        pw_values = iter(np.round(np.linspace(0.3, 1.0, N_DECODED // VICTIM_EVERY + 1), 2))

        def victim_step() -> None:
            pw = float(next(pw_values))
            victim.set(victim.controls.sliders["Pw"], pw)
            shown = victim.settle(timeout=60)
            inputs = ctl.read_inputs(victim.controls)
            assert inputs == pl.DashInputs(Pw=pw)
            expected = pl.analyse(inputs)
            assert isinstance(shown, pl.Analysis) and isinstance(expected, pl.Analysis)
            np.testing.assert_allclose(shown.em, expected.em, rtol=1e-9)
            x, y, meta = victim.bars()
            d = ctl.read_display(victim.controls)
            _, cv, *_ = pl.bar_values(expected, d.kind, pair_input=d.pair_input,
                                      pair_output=d.pair_output)
            np.testing.assert_allclose(y, cv, rtol=1e-9, atol=1e-15)
            assert meta["stale"] is False and meta["inputs"]["Pw"] == pytest.approx(pw)

        for i in range(N_CLOSING):                      # frames that close their sender
            ws = _raw(h)
            frame = _closing(rng)
            ws.send(frame)
            sent += 1
            closed += _closed_by_server(ws)
            assert closed == i + 1, f"the server kept a connection open after {frame[:200]!r}"
        for i in range(N_DECODED):                      # decodable, on the attacker's session
            attacker._ws.send(msgspec.msgpack.encode(_decoded(rng, own, v_handles, nodes)))
            sent += 1
            if (i + 1) % 50 == 0:
                attacker.sync(timeout=60)               # raises if the connection was closed
            if (i + 1) % VICTIM_EVERY == 0:
                victim_step()
        attacker.sync(timeout=60)
        # the attacker's own controls hold what the page can offer; a legitimate change works
        after = _state(_inputs_of(attacker.session.client.gui))
        for uuid, (*_v, label) in a_before.items():
            assert after[uuid][1:] == a_before[uuid][1:], label       # properties untouched
        attacker.set(attacker.controls.sliders["Qw"], 0.2)
        assert attacker.settle(timeout=60).inputs.Qw == pytest.approx(0.2)
        # the victim's controls are as they were, but for its own slider moves
        pw_uuid = victim.controls.sliders["Pw"]._impl.uuid
        v_after = _state(v_handles)
        assert {k: v for k, v in v_after.items() if k != pw_uuid} == \
            {k: v for k, v in v_before.items() if k != pw_uuid}
        assert not [n for n in victim.session.notes if n.color == "red"]
        # a fresh client still connects and gets its GUI and the analysis of the defaults
        fresh = h.connect()
        first = fresh.settle(timeout=60)
        assert isinstance(first, pl.Analysis) and first.inputs == pl.DashInputs()
        assert fresh.types.get("GuiSliderMessage", 0) >= len(ctl.SLIDERS)
        assert h.app.server._share_tunnel is None
    elapsed = time.monotonic() - t0
    with capfd.disabled():
        print(f"\nws fuzz: {sent} messages ({closed} closed their connection) in {elapsed:.1f} s")
    assert sent >= 1000
    assert elapsed < 600, "hang guard"
    assert not watched(), [str(a.exc_value) for a in watched()]
    bad = [r for r in caplog.records if r.levelno >= logging.ERROR and not (
        r.name == "websockets.server" and r.getMessage() == "connection handler failed"
        and r.exc_info and "_message_consumer" in logging.Formatter().formatException(r.exc_info))]
    assert not bad, [f"{r.name}: {r.getMessage()}" for r in bad[:5]]
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Task failed" not in err, err[-3000:]
