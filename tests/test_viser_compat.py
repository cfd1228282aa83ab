"""owpp_dash.viser_compat: each private part of viser still exists and behaves as relied on,
and no other module of ``owpp_dash`` reaches viser's private names.

The canaries run against the installed viser, in this process, with a real
``viser.ViserServer`` on 127.0.0.1 and a websocket client that speaks viser's
protocol (no browser). They fail on an upgrade of viser that changes what
the dashboard relies on; the scan fails when a module other than
``viser_compat.py`` takes a private name of viser again.

What counts as a private name of viser (the scan, :func:`private_uses`):

* an import of a private viser module or name: ``viser._x``, ``from viser
  import _x``, ``from viser._x import …``, ``from viser.infra._x …``;
* an attribute ``obj._name`` (one leading underscore, not a dunder) on any
  object other than ``self`` / ``cls``, where ``_name`` is a private name
  viser defines (a private module, function, class, or attribute assigned
  or read anywhere in viser's source): the module cannot know ``obj``'s type,
  so a private name viser also uses counts wherever it is reached;
* the same name as a string given to ``getattr`` / ``hasattr`` / ``setattr``;
* the page globals viser's client defines (any text, docstrings included,
  containing ``__viser``).

Allowed exceptions: none in ``owpp_dash``. ``tests/`` is not scanned: the
tests speak viser's wire protocol and inspect its state on purpose (this file
most of all).
"""

from __future__ import annotations

import ast
import asyncio
import dataclasses
import re
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest
import viser
import websockets.sync.client
import zstandard

from owpp_dash import viser_compat as vc
from owpp_dash.server import served_client

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "owpp_dash"
COMPAT = PACKAGE / "viser_compat.py"
VISER = Path(viser.__file__).resolve().parent


# ---------------------------------------------------------------- version
def test_the_installed_viser_is_the_supported_one() -> None:
    assert viser.__version__ == vc.SUPPORTED_VISER
    vc.check_version(vc.SUPPORTED_VISER)


def test_another_viser_is_refused_with_the_supported_version_named() -> None:
    with pytest.raises(vc.UnsupportedViserError, match=r"supports viser 1\.1\.1 only.*1\.2\.0"):
        vc.check_version("1.2.0")
    assert issubclass(vc.UnsupportedViserError, ImportError)


def test_the_pin_is_the_supported_version() -> None:
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert f'"viser=={vc.SUPPORTED_VISER}"' in text


# ---------------------------------------------------------------- messages
def _field_names(cls: type) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def test_the_message_classes_have_the_fields_relied_on() -> None:
    m = vc.messages
    assert _field_names(m.RunJavascriptMessage) >= {"source"}
    assert _field_names(m.GuiUpdateMessage) >= {"uuid", "updates"}
    assert _field_names(m.ViewerCameraMessage) >= {"image_width", "image_height", "position"}
    assert _field_names(m.FileTransferStartUpload) >= {"source_component_uuid", "size_bytes",
                                                        "part_count", "transfer_uuid"}
    assert _field_names(m.FileTransferPart) >= {"transfer_uuid", "content"}


# ---------------------------------------------------------------- a live server
def _decode(raw: bytes) -> list[dict[str, Any]]:
    n_inner = int.from_bytes(raw[0:8], "little")
    n_comp = int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16:16 + n_comp], max_output_size=n_inner)
    return list(msgspec.msgpack.decode(inner)["messages"])


class _Browser:
    """A websocket client of viser's protocol that records the messages it receives."""

    def __init__(self, port: int) -> None:
        self.ws = websockets.sync.client.connect(
            f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            origin=f"http://127.0.0.1:{port}", max_size=None, compression=None,  # type: ignore[arg-type]
            open_timeout=30)
        self.received: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        threading.Thread(target=self._read, daemon=True).start()
        self.send({"type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0),
                   "position": (0.0, 0.0, 5.0), "fov": 0.9, "near": 0.01, "far": 1000.0,
                   "image_height": 600, "image_width": 800, "look_at": (0.0, 0.0, 0.0),
                   "up_direction": (0.0, 0.0, 1.0)})

    def _read(self) -> None:
        try:
            for raw in self.ws:
                if isinstance(raw, bytes):
                    with self._lock:
                        self.received.extend(_decode(raw))
        except websockets.exceptions.ConnectionClosed:
            pass

    def send(self, message: dict[str, Any]) -> None:
        self.ws.send(msgspec.msgpack.encode(message))

    def scripts(self) -> list[str]:
        with self._lock:
            return [m["source"] for m in self.received if m.get("type") == "RunJavascriptMessage"]


def _wait(predicate: Any, timeout: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return bool(predicate())


@pytest.fixture(scope="module")
def server() -> Iterator[viser.ViserServer]:
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield s
    finally:
        s.stop()


@pytest.fixture
def connected(server: viser.ViserServer) -> Iterator[tuple[_Browser, viser.ClientHandle]]:
    before = set(server.get_clients())
    browser = _Browser(server.get_port())
    assert _wait(lambda: set(server.get_clients()) - before)
    (client_id,) = set(server.get_clients()) - before
    try:
        yield browser, server.get_clients()[client_id]
    finally:
        browser.ws.close()


def test_run_javascript_reaches_the_browser(connected) -> None:
    browser, client = connected
    vc.run_javascript(client, "/*canary-run*/ 1;")
    assert _wait(lambda: "/*canary-run*/ 1;" in browser.scripts())


def test_the_plotly_flag_stops_viser_sending_its_plotly(connected) -> None:
    import plotly.graph_objects as go

    browser, client = connected
    assert vc.plotly_js_sent(client.gui) is False          # a new GUI has sent nothing
    vc.mark_plotly_js_sent(client.gui)
    assert vc.plotly_js_sent(client.gui) is True
    client.gui.add_plotly(go.Figure())
    vc.run_javascript(client, "/*canary-fence*/")
    assert _wait(lambda: "/*canary-fence*/" in browser.scripts())
    assert all(len(s) < 100_000 for s in browser.scripts())   # viser's plotly.js: 4.6 MB


def test_a_missing_plotly_flag_is_a_named_error() -> None:
    with pytest.raises(vc.ViserCompatError, match="_setup_plotly_js"):
        vc.plotly_js_sent(object())


def test_element_state_and_input_lookup(server: viser.ViserServer) -> None:
    box = server.gui.add_text("canary box", "hello")
    slider = server.gui.add_slider("canary slider", min=0.0, max=2.0, step=0.5, initial_value=1.0)
    uuid = vc.element_uuid(box)
    assert isinstance(uuid, str) and uuid
    assert vc.input_state(server.gui, uuid) is vc.element_state(box)
    assert vc.input_state(server.gui, "no such element") is None
    state = vc.input_state(server.gui, vc.element_uuid(slider))
    assert state.value == 1.0 and state.props.min == 0.0 and state.props.max == 2.0
    assert state.is_button is False
    button = server.gui.add_button("canary button")
    assert vc.element_state(button).is_button is True
    for h in (box, slider, button):
        h.remove()


def test_a_browser_update_goes_through_the_handler_relied_on(connected) -> None:
    browser, client = connected
    box = client.gui.add_text("canary update", "a")
    original = vc.gui_update_handler(client.gui)
    iface = vc.websock_interface(client.gui)
    seen: list[str] = []

    async def wrapped(client_id: int, message: Any) -> None:
        seen.append(message.uuid)
        await original(client_id, message)

    iface.unregister_handler(vc.messages.GuiUpdateMessage, original)   # it was registered
    iface.register_handler(vc.messages.GuiUpdateMessage, wrapped)
    browser.send({"type": "GuiUpdateMessage", "uuid": vc.element_uuid(box),
                  "updates": {"value": "b"}})
    assert _wait(lambda: box.value == "b")
    assert seen == [vc.element_uuid(box)]


def test_the_upload_handlers_are_registered_and_upload_state_is_empty(connected) -> None:
    _browser, client = connected
    iface = vc.websock_interface(client.gui)
    for cls, handler in vc.upload_handlers(client.gui):
        iface.unregister_handler(cls, handler)          # asserts it was registered
        iface.register_handler(cls, handler)
    assert vc.upload_state(client.gui, "no such transfer") is None


def test_gui_server_finds_the_server_of_its_and_its_clients_guis(server, connected) -> None:
    _browser, client = connected
    assert vc.gui_server(server.gui) is server
    assert vc.gui_server(client.gui) is server


def test_the_dispatch_and_connect_callbacks_see_a_connection_first(server) -> None:
    ws = vc.websock_server(server)
    order: list[str] = []

    def on_open(conn: Any) -> None:
        dispatch = vc.incoming_dispatch(conn)
        assert asyncio.iscoroutinefunction(dispatch)

        async def seen(client_id: int, message: Any) -> None:
            order.append(type(message).__name__)
            await dispatch(client_id, message)

        order.append("open")
        vc.set_incoming_dispatch(conn, seen)

    vc.prepend_connect_callback(ws, on_open)
    try:
        browser = _Browser(server.get_port())
        try:
            assert _wait(lambda: "ViewerCameraMessage" in order)
            assert order[0] == "open" and order[1] == "ViewerCameraMessage"
        finally:
            browser.ws.close()
    finally:
        ws._client_connect_cb.remove(on_open)


def test_live_connections_hold_the_handshake_and_the_loop_runs(server, connected) -> None:
    _browser, client = connected
    conns = vc.live_connections(server)
    assert conns is not None and client.client_id in conns
    headers = conns[client.client_id].request.headers
    assert headers.get("Host") == f"127.0.0.1:{server.get_port()}"
    assert headers.get("Origin") == f"http://127.0.0.1:{server.get_port()}"
    loop = vc.event_loop(server)
    assert isinstance(loop, asyncio.AbstractEventLoop) and loop.is_running()
    assert vc.live_connections(object()) is None


def test_an_icon_reads_as_svg() -> None:
    assert vc.svg_from_icon(viser.Icon.DOWNLOAD).lstrip().startswith("<svg")


# ---------------------------------------------------------------- the client bundle
@pytest.fixture(scope="module")
def client_js() -> str:
    _css, js, _wasm, _page = served_client.unpack(served_client.stock_index().read_text("utf-8"))
    return js.decode("utf-8")


def test_the_gui_sender_patch_finds_viser_s_sender_once(client_js: str) -> None:
    patched = vc.patch_gui_send_interval(client_js, 7)
    assert len(patched) == len(client_js) - 1                   # "50" -> "7"
    assert re.search(r"updateGuiProps,[\w$]+=[\w$]+\(7\)\.send,", patched)
    with pytest.raises(vc.ViserCompatError, match="found 0 times"):
        vc.patch_gui_send_interval(patched, 7)                  # no 50 ms sender left


def test_the_page_globals_are_viser_s(client_js: str) -> None:
    name = vc.VISER_MUTABLE_JS.removeprefix("window.")
    assert re.search(re.escape(name) + r"\s*=", client_js)      # the app sets it
    assert "sendMessage" in client_js
    loader = served_client.stock_index().read_text("utf-8")
    assert vc.ZSTD_WASM_JS.split(".")[-1] in loader               # viser's loader publishes it


# ---------------------------------------------------------------- the scan
def viser_private_names() -> frozenset[str]:
    """Every private name viser defines or uses: modules, functions, classes, attributes."""
    names: set[str] = set()
    for path in VISER.rglob("*.py"):
        if path.stem.startswith("_") and not path.stem.startswith("__"):
            names.add(path.stem)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Attribute):
                names.add(node.attr)
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                names.add(node.id)
    return frozenset(n for n in names if re.fullmatch(r"_[A-Za-z]\w*", n) and not n.startswith("__"))


def private_uses(source: str, private: frozenset[str]) -> list[str]:
    """Where ``source`` (a module's text) reaches a private name of viser, as ``line: code``."""
    found = [f"{i}: {line.strip()}" for i, line in enumerate(source.splitlines(), 1)
             if "__viser" in line]
    for node in ast.walk(ast.parse(source)):
        hit = None
        if isinstance(node, ast.ImportFrom) and node.module and (
                re.match(r"viser(\.\w+)*\._", node.module)
                or node.module.startswith("viser") and any(a.name.startswith("_") for a in node.names)):
            hit = node
        elif isinstance(node, ast.Import) and any(re.match(r"viser(\.\w+)*\._", a.name)
                                                   for a in node.names):
            hit = node
        elif (isinstance(node, ast.Attribute) and node.attr in private
              and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))):
            hit = node
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
              and node.func.id in ("getattr", "hasattr", "setattr") and len(node.args) >= 2
              and isinstance(node.args[1], ast.Constant) and node.args[1].value in private):
            hit = node
        if hit is not None:
            found.append(f"{hit.lineno}: {ast.unparse(hit)}")
    return found


def test_the_scan_finds_each_kind_of_private_use() -> None:
    private = viser_private_names()
    assert {"_websock_interface", "_live_connections", "_impl", "_messages", "_icons"} <= private
    for text in ("from viser import _messages", "import viser._icons",
                 "from viser._icons import svg_from_icon", "x = gui._websock_interface",
                 "getattr(s, '_websock_server', None)", "js = 'window.__viserMutable'"):
        assert private_uses(text, private), text
    for text in ("self._impl = 1", "import viser", "x = gui.add_text('a', '')",
                 "n[f'fault_{loc}_label']"):
        assert not private_uses(text, private), text


def test_only_viser_compat_reaches_viser_s_private_names() -> None:
    private = viser_private_names()
    offenders = {
        str(path.relative_to(ROOT)): uses
        for path in sorted(PACKAGE.rglob("*.py")) if path != COMPAT
        if (uses := private_uses(path.read_text(encoding="utf-8"), private))}
    assert offenders == {}, "use owpp_dash.viser_compat instead: " + repr(offenders)
    assert private_uses(COMPAT.read_text(encoding="utf-8"), private)   # they are all there
