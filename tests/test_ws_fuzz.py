"""Websocket fuzz (issue 13, Deliver 6): hostile traffic to a real server on 127.0.0.1.

**Attacked**: a real :class:`owpp_dash.server.app.DashboardApp` (port 0, in-process,
tests/harness.py), over viser's own wire protocol (msgpack frames on a
``viser-v<version>`` websocket), with ``N_CLOSING + N_DECODED`` seeded
messages (made by tests/ws_fuzz_messages.py):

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
attacker's connection stays open, its controls' properties (range, options,
label, visibility) are untouched and each holds a value its page could send;
a victim session connected throughout is unaffected (its slider changes
during the attack give exactly ``pipeline.analyse`` of its inputs, its
controls' values and properties are as before); a fresh client afterwards
gets its GUI and the analysis of the defaults; no exception escapes the
server's threads (``threading.excepthook``, asyncio's "never retrieved"
errors, viser's thread-pool tracebacks on stderr, ERROR records) besides
viser's own "connection handler failed" for the frames that closed their
sender; nothing is written outside the test's tmp dirs.
"""

from __future__ import annotations

import logging
import os
import random
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import harness as _harness  # noqa: E402  (tests/ is on the path)
import msgspec
import numpy as np
import pytest
import viser
import websockets.sync.client
import ws_fuzz_messages as wm  # noqa: E402

from owpp_dash.controls import panel as ctl
from owpp_dash.pipeline import analysis as pa
from owpp_dash.server import client_input

SEED = 20261220
N_CLOSING = 150          # undecodable frames, one throw-away connection each
N_DECODED = 1400         # decodable hostile messages on the attacker's session
VICTIM_EVERY = 200       # the victim moves its slider after this many attack messages


def _inputs_of(client: Any) -> list[Any]:
    """The dashboard's input handles of a harness client (not the harness's own fence box)."""
    gui = client.session.client.gui
    return [h for h in gui._gui_input_handle_from_uuid.values()
            if not h._impl.removed and h is not client.fence_box]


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
        v_handles = _inputs_of(victim)
        v_before = _state(v_handles)
        attacker = h.connect()
        attacker.settle()
        own = _inputs_of(attacker)
        a_before = _state(own)
        nodes = list(getattr(attacker.session.client.scene, "_handle_from_node_name", {})) or ["/"]
        sent = closed = 0
        pw_values = iter(np.round(np.linspace(0.3, 1.0, N_DECODED // VICTIM_EVERY + 1), 2))

        def victim_step() -> None:
            pw = float(next(pw_values))
            victim.set(victim.controls.sliders["Pw"], pw)
            shown = victim.settle(timeout=60)
            inputs = ctl.read_inputs(victim.controls)
            assert inputs == pa.DashInputs(Pw=pw)
            expected = pa.analyse(inputs)
            assert isinstance(shown, pa.Analysis) and isinstance(expected, pa.Analysis)
            np.testing.assert_allclose(shown.em, expected.em, rtol=1e-9)
            x, y, meta = victim.bars()
            d = ctl.read_display(victim.controls)
            _, cv, *_ = pa.bar_values(expected, d.kind, pair_input=d.pair_input,
                                      pair_output=d.pair_output)
            np.testing.assert_allclose(y, cv, rtol=1e-9, atol=1e-15)
            assert meta["stale"] is False and meta["inputs"]["Pw"] == pytest.approx(pw)

        for i in range(N_CLOSING):                      # frames that close their sender
            ws = _raw(h)
            frame = wm.closing(rng)
            ws.send(frame)
            sent += 1
            closed += _closed_by_server(ws)
            assert closed == i + 1, f"the server kept a connection open after {frame[:200]!r}"
        for i in range(N_DECODED):                      # decodable, on the attacker's session
            attacker._ws.send(msgspec.msgpack.encode(wm.decoded(rng, own, v_handles, nodes)))
            sent += 1
            if (i + 1) % 50 == 0:
                attacker.sync(timeout=60)               # raises if the connection was closed
            if (i + 1) % VICTIM_EVERY == 0:
                victim_step()
        attacker.sync(timeout=60)
        # the attacker's own controls hold what the page can offer; a legitimate change works
        after = _state(_inputs_of(attacker))
        for uuid, (*_v, label) in a_before.items():
            assert after[uuid][1:] == a_before[uuid][1:], label       # properties untouched
        for hd in own:
            assert client_input.refusal(hd._impl, {"value": hd.value}) is None, hd.label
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
        assert isinstance(first, pa.Analysis) and first.inputs == pa.DashInputs()
        assert fresh.types.get("GuiSliderMessage", 0) >= len(ctl.SLIDERS)
        assert h.app.server._share_tunnel is None
    elapsed = time.monotonic() - t0
    refused = sum(r.name == "owpp_dash.server.client_input" for r in caplog.records)
    with capfd.disabled():
        print(f"\nws fuzz: {sent} messages ({closed} closed their connection, {refused} refused "
              f"by owpp_dash.server.client_input) in {elapsed:.1f} s")
    assert refused > N_DECODED // 2
    assert sent >= 1000
    assert elapsed < 600, "hang guard"
    assert not watched(), [str(a.exc_value) for a in watched()]
    bad = [r for r in caplog.records if r.levelno >= logging.ERROR and not (
        r.name == "websockets.server" and r.getMessage() == "connection handler failed"
        and r.exc_info and "_message_consumer" in logging.Formatter().formatException(r.exc_info))]
    assert not bad, [f"{r.name}: {r.getMessage()}" for r in bad[:5]]
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Task failed" not in err, err[-3000:]
