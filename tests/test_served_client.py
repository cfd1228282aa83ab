"""viser's client unpacked into the cache and served by the dashboard's server."""

from __future__ import annotations

import base64
import gzip
import re
import urllib.request
from pathlib import Path

import pytest
import viser

from owpp_dash.server import served_client as scl


def _loader_sizes(html: str) -> tuple[int, int]:
    m = re.search(r'data-ss="(\d+)" data-cs="(\d+)"', html)
    assert m is not None
    return int(m.group(1)), int(m.group(2))


def test_unpacking_gives_viser_s_css_js_and_decoder() -> None:
    html = scl.stock_index().read_text(encoding="utf-8")
    css, js, wasm, page = scl.unpack(html)
    ss, cs = _loader_sizes(html)
    assert (len(css), len(js)) == (ss, cs)
    assert wasm.startswith(b"\0asm")
    assert b"__viserZstdWasm" in js                  # the app reads the decoder the loader publishes
    assert page.count("{{HEAD}}") == 1 and "data-p=" not in page
    assert '<div id="root"></div>' in page


def test_base88_round_trip_matches_viser_s_encoder() -> None:
    alphabet = scl._B88

    def encode(data: bytes) -> str:                  # viser's toBase88 (vite-plugin-compress-html)
        out = []
        for i in range(0, len(data) - len(data) % 4, 4):
            v = int.from_bytes(data[i:i + 4], "big")
            g = []
            for _ in range(5):
                g.append(alphabet[v % 88])
                v //= 88
            out.append("".join(reversed(g)))
        r = len(data) % 4
        if r:
            v = int.from_bytes(data[-r:], "big")
            g = []
            for _ in range(r + 1):
                g.append(alphabet[v % 88])
                v //= 88
            out.append("".join(reversed(g)))
        return "".join(out)

    for data in (b"", b"\x00", b"\xff\xfe", b"abc", b"\x00\xff\x10\x80", bytes(range(256)) * 3 + b"xy"):
        assert scl._from_base88(encode(data)) == data


def test_a_page_without_viser_s_loader_is_refused_by_name() -> None:
    with pytest.raises(scl.UnpackError, match="no <script data-p"):
        scl.unpack("<html><head><script>1</script></head></html>")
    good = scl.stock_index().read_text(encoding="utf-8")
    broken = re.sub(r'data-p="[^"]{40}', 'data-p="' + "!" * 40, good, count=1)
    with pytest.raises(scl.UnpackError, match="does not decompress"):
        scl.unpack(broken)


def test_prepare_writes_the_plain_page_under_the_cache_only(tmp_path: Path) -> None:
    root = scl.prepare(tmp_path)
    assert root is not None and root.parent == tmp_path / scl.CLIENT_DIR_NAME
    assert [p.name for p in root.iterdir()] == ["index.html"]
    index = (root / "index.html").read_text(encoding="utf-8")
    css, js, wasm, _page = scl.unpack(scl.stock_index().read_text(encoding="utf-8"))
    assert f"<style>{css.decode()}</style>" in index
    assert (f'<script type="text/plain" id="viser-app">{scl.patch_gui_sender(js.decode())}</script>'
            in index)                                  # (its GUI sender's interval set, below)
    assert base64.b64encode(wasm).decode() in index and "__viserZstdWasm" in index
    assert "data-p=" not in index and '<div id="root"></div>' in index
    assert [p.name for p in (tmp_path / scl.CLIENT_DIR_NAME).iterdir()] == [root.name]   # no temp left
    # a second start serves the same file, not a rewritten one (its mtime marks the use)
    before = (root / "index.html").stat()
    assert scl.prepare(tmp_path) == root
    after = (root / "index.html").stat()
    assert (after.st_ino, after.st_size) == (before.st_ino, before.st_size)


def test_text_that_would_end_its_element_is_refused_by_name() -> None:
    for css, js in ((b"a{}", b"x='</script>'"), (b"</style>", b"1"), (b"a{}", b"<!-- x")):
        with pytest.raises(scl.UnpackError, match="cannot be put in the page"):
            scl.plain_page(css, js, b"\0asm", "{{HEAD}}")


def test_an_unwritable_cache_serves_the_stock_client(tmp_path: Path,
                                                     caplog: pytest.LogCaptureFixture) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert scl.prepare(blocker) is None
    assert "serving viser's own client" in caplog.text


def _get(url: str) -> bytes:
    req = urllib.request.Request(url, headers={"Accept-Encoding": "gzip"})
    with urllib.request.urlopen(req, timeout=30) as resp:
        body = resp.read()
        return gzip.decompress(body) if resp.headers.get("Content-Encoding") == "gzip" else body


def test_a_server_built_in_serving_serves_the_unpacked_client(tmp_path: Path) -> None:
    root = scl.prepare(tmp_path)
    assert root is not None
    with scl.serving(root) as state:
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    other = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)   # after: stock again
    try:
        assert state.served
        base = f"http://127.0.0.1:{server.get_port()}/"
        assert _get(base) == (root / "index.html").read_bytes()
        stock = _get(f"http://127.0.0.1:{other.get_port()}/")
        assert stock == scl.stock_index().read_bytes()
    finally:
        server.stop()
        other.stop()


def test_without_a_root_nothing_is_swapped() -> None:
    import viser.infra as infra

    before = infra.WebsockServer
    with scl.serving(None) as state:
        assert infra.WebsockServer is before
    assert not state.served and infra.WebsockServer is before



def test_warm_has_the_server_compress_every_file_before_a_page_asks(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root = scl.prepare(tmp_path)
    assert root is not None
    with scl.serving(root):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        seen: list[str] = []
        real = urllib.request.urlopen

        def spy(req: urllib.request.Request, *a: object, **k: object) -> object:
            seen.append(req.full_url)
            assert req.get_header("Accept-encoding") == "gzip"
            return real(req, *a, **k)   # type: ignore[arg-type]

        monkeypatch.setattr(urllib.request, "urlopen", spy)
        scl.warm("0.0.0.0", server.get_port(), root).join(30)
        base = f"http://127.0.0.1:{server.get_port()}/"
        assert seen == [base + "index.html"]
    finally:
        server.stop()


def test_the_dashboard_serves_the_plain_page_from_the_user_cache(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from owpp_dash.server.app import DashboardApp

    monkeypatch.setenv("OWPP_CACHE_DIR", str(tmp_path))
    app = DashboardApp(host="127.0.0.1", port=0)
    stock = DashboardApp(host="127.0.0.1", port=0, stock_client=True)
    try:
        assert app.client_dir is not None and app.client_dir.parent == tmp_path / scl.CLIENT_DIR_NAME
        page = _get(f"http://127.0.0.1:{app.port}/")
        assert page == (app.client_dir / "index.html").read_bytes() and b"viser-app" in page
        assert stock.client_dir is None
        assert _get(f"http://127.0.0.1:{stock.port}/") == scl.stock_index().read_bytes()
    finally:
        app.close()
        stock.close()


_SENDER = re.compile(r"\.guiActions\.updateGuiProps,[\w$]+=[\w$]+\((\d+)\)\.send,")


def test_the_served_client_sends_gui_changes_every_frame_not_every_50_ms(tmp_path: Path) -> None:
    _css, js_b, _wasm, _page = scl.unpack(scl.stock_index().read_text(encoding="utf-8"))
    js = js_b.decode("utf-8")
    sender = _SENDER
    assert sender.findall(js) == ["50"]                       # viser's own
    patched = scl.patch_gui_sender(js)
    assert sender.findall(patched) == [str(scl.GUI_SEND_INTERVAL_MS)]
    # nothing else changed: the scene's and the camera's senders keep their intervals
    assert re.sub(sender, "", patched) == re.sub(sender, "", js)
    root = scl.prepare(tmp_path)
    assert root is not None
    assert sender.findall((root / "index.html").read_text(encoding="utf-8")) == ["16"]


def test_a_client_whose_sender_is_not_found_is_served_as_viser_made_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    with pytest.raises(scl.UnpackError, match="found 0 times"):
        scl.patch_gui_sender("let x = 1;")
    twice = ".guiActions.updateGuiProps,n=LL(50).send,;.guiActions.updateGuiProps,m=LL(50).send,"
    with pytest.raises(scl.UnpackError, match="found 2 times"):
        scl.patch_gui_sender(twice)

    def refuse(js: str, interval_ms: int = 16) -> str:
        raise scl.UnpackError("not here")

    monkeypatch.setattr(scl, "patch_gui_sender", refuse)
    root = scl.prepare(tmp_path)
    assert root is not None and "keeps viser's 50 ms GUI sender: not here" in caplog.text
    assert _SENDER.findall((root / "index.html").read_text(encoding="utf-8")) == ["50"]
