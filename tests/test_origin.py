"""Same-origin policy and the share tunnel (issue 13 items 1 and 2), on 127.0.0.1 only."""

from __future__ import annotations

import logging
import time

import msgspec
import pytest
import viser
import websockets.sync.client

from owpp_dash.server.app import DashboardApp
from owpp_dash.server.origin import normalise_origin, origin_allowed


@pytest.mark.parametrize("origin, host, allowed, ok", [
    (None, "127.0.0.1:8080", (), True),                              # not a browser
    ("http://127.0.0.1:8080", "127.0.0.1:8080", (), True),           # the page we served
    ("http://LOCALHOST:8080", "localhost:8080", (), True),
    ("http://evil.example", "127.0.0.1:8080", (), False),            # another site
    ("http://127.0.0.1:9999", "127.0.0.1:8080", (), False),          # another local port
    ("null", "127.0.0.1:8080", (), False),                            # sandboxed iframe
    ("https://lab.example.org", "127.0.0.1:8080", ("https://lab.example.org",), True),
    ("https://lab.example.org:443", "127.0.0.1:8080", ("https://lab.example.org",), True),
    ("http://lab.example.org", "127.0.0.1:8080", ("https://lab.example.org",), False),
    ("http://127.0.0.1:8080", None, (), False),
])
def test_origin_allowed(origin, host, allowed, ok) -> None:
    assert origin_allowed(origin, host, allowed) is ok


def test_a_bad_allow_origin_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="http"):
        normalise_origin("lab.example.org")


def _connect(port: int, origin: str | None) -> websockets.sync.client.ClientConnection:
    ws = websockets.sync.client.connect(
        f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
        origin=origin, max_size=None, compression=None, open_timeout=30)  # type: ignore[arg-type]
    ws.send(msgspec.msgpack.encode({
        "type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": (0.0, 0.0, 5.0),
        "fov": 0.9, "near": 0.01, "far": 1000.0, "image_height": 600, "image_width": 800,
        "look_at": (0.0, 0.0, 0.0), "up_direction": (0.0, 0.0, 1.0)}))
    return ws


def test_another_sites_page_is_refused_and_the_share_tunnel_never_opens(caplog) -> None:
    app = DashboardApp(host="127.0.0.1", port=0, stock_client=True)   # nothing unpacked
    try:
        port = app.port
        caplog.set_level(logging.WARNING)
        evil = _connect(port, "http://evil.example")
        with pytest.raises(websockets.exceptions.ConnectionClosed) as closed:
            for _ in range(10_000):
                evil.recv(timeout=30)
        assert closed.value.rcvd is not None and closed.value.rcvd.code == 1008
        assert app.sessions == {}
        assert "Origin 'http://evil.example'" in caplog.text
        good = _connect(port, f"http://127.0.0.1:{port}")
        try:
            session = app.wait_for_session(1, timeout=30)
            assert session is not None
            good.send(msgspec.msgpack.encode({"type": "ShareUrlRequest"}))
            t0 = time.monotonic()
            while "share tunnel" not in caplog.text and time.monotonic() - t0 < 10:
                time.sleep(0.05)
            assert "ignored a request to open the public share tunnel" in caplog.text
            assert app.server._share_tunnel is None          # no tunnel, not even trying
        finally:
            good.close()
    finally:
        app.close()
