"""viser's browser client served as a plain page instead of one that decompresses itself.

viser 1.1.1 serves its client as one ``index.html`` (818 kB) whose inline
loader decodes a base-88 text, inflates a zstd decoder (WebAssembly) and
decompresses 2.5 MB of JavaScript and 146 kB of CSS in the page, on the
page's main thread, before the app can start and connect. :func:`prepare`
does that once, in Python, into the per-user cache
(``<cache>/viser-client/<viser version>-<hash>/index.html``): the same page
with the CSS in a ``<style>``, the JavaScript and the decoder as plain text,
and a small loader that compiles the decoder, publishes it where viser's
loader does (:data:`owpp_dash.viser_compat.ZSTD_WASM_JS`; the app decodes its
websocket messages with it) and runs the app, as viser's loader does, minus
the decompression. Still
one request (3.3 MB, about 0.9 MB gzipped on the wire): files fetched apart
made the page wait for the server on a loaded machine.

:func:`serving` makes a ``viser.ViserServer`` built inside it serve that
directory instead of viser's build. viser has no option for it, so the server
class viser instantiates is swapped for the time of the call; if viser no
longer passes its build directory that way, the stock client is served and a
warning logged. If the cache cannot be written the stock client is served.

The served client sends GUI changes at most every :data:`GUI_SEND_INTERVAL_MS`
(16 ms) instead of viser's 50 ms (:func:`patch_gui_sender`, one number in
viser's code); if viser's code is not as expected, its own interval stays and
a warning is logged.

viser's server gzips each file on its first request and keeps the result
(0.3 s for this page, on the server's event loop); :func:`warm` requests the
page once when the server starts, so that the first browser does not wait.

The page's plotly.js still comes through the websocket
(:mod:`owpp_dash.page.plotly_bundle`): loading it with the page made the first
bars later, not sooner (measured A/B with ``benchmarks/bench_page_load.py
--compare-stock``).
"""

from __future__ import annotations

import base64
import contextlib
import gzip
import hashlib
import logging
import os
import re
import shutil
import tempfile
import threading
from collections.abc import Iterator
from importlib import metadata
from pathlib import Path

import numpy as np

from owpp_dash import viser_compat
from owpp_dash.server import client_cache

__all__ = ["CLIENT_DIR_NAME", "UnpackError", "plain_page", "prepare", "Serving", "serving",
           "stock_index", "unpack", "warm", "with_splash", "patch_gui_sender",
           "GUI_SEND_INTERVAL_MS"]

log = logging.getLogger(__name__)

CLIENT_DIR_NAME = "viser-client"
"""Subdirectory of the per-user cache holding unpacked clients."""
_B88 = "".join(chr(c) for c in range(0x21, 0x7F) if chr(c) not in "\"&<>'`")
_B88_LUT = np.full(256, -1, dtype=np.int16)
_B88_LUT[np.frombuffer(_B88.encode("ascii"), dtype=np.uint8)] = np.arange(88)
_LOADER_RE = re.compile(
    r'<script data-p="(?P<p>[^"]*)" data-ss="(?P<ss>\d+)" data-cs="(?P<cs>\d+)">'
    r'(?P<loader>.*?)</script>', re.S)
_WASM_RE = re.compile(r'const gzWasm="(?P<w>(?:[^"\\]|\\.)*)"')
_LOCK = threading.Lock()


class UnpackError(ValueError):
    """viser's ``index.html`` is not laid out as this module expects."""


def stock_index() -> Path:
    """viser's own ``client/build/index.html``."""
    import viser

    return Path(viser.__file__).resolve().parent / "client" / "build" / "index.html"


def _from_base88(text: str) -> bytes:
    """Decode viser's base-88 text (4 bytes per 5 characters, a shorter last group)."""
    codes = np.frombuffer(text.encode("ascii", errors="replace"), dtype=np.uint8)
    vals = _B88_LUT[codes]
    if (vals < 0).any():
        bad = text[int(np.argmax(vals < 0))]
        raise UnpackError(f"character {bad!r} is not in viser's base-88 alphabet")
    full = len(vals) // 5 * 5
    groups = vals[:full].reshape(-1, 5).astype(np.uint64)
    v = np.zeros(len(groups), dtype=np.uint64)
    for k in range(5):
        v = v * np.uint64(88) + groups[:, k]
    out = (v & np.uint64(0xFFFFFFFF)).astype(">u4").tobytes()
    rest = [int(x) for x in vals[full:]]
    if rest:
        r = 0
        for x in rest:
            r = r * 88 + x
        out += (r % (256 ** (len(rest) - 1))).to_bytes(len(rest) - 1, "big")
    return out


def _js_string(text: str) -> str:
    """The value of a JavaScript string literal body that escapes only ``\\\\`` and ``\\"``."""
    return re.sub(r'\\(.)', lambda m: m.group(1), text)


def unpack(html: str) -> tuple[bytes, bytes, bytes, str]:
    """Split viser's single-file client into CSS, JavaScript, the zstd WebAssembly and the
    rest of the page.

    Returns
    -------
    css, js, wasm : bytes
    page : str
        The HTML with the loader script cut out (``{{HEAD}}`` marks where it was).

    Raises
    ------
    UnpackError
        If the page has no loader script of the expected shape or it does not decode.
    """
    import zstandard

    m = _LOADER_RE.search(html)
    if m is None:
        raise UnpackError("viser's index.html has no <script data-p data-ss data-cs> loader")
    w = _WASM_RE.search(m.group("loader"))
    if w is None:
        raise UnpackError("viser's loader script has no gzWasm string")
    ss, cs = int(m.group("ss")), int(m.group("cs"))
    try:
        body = zstandard.ZstdDecompressor().decompress(_from_base88(m.group("p")),
                                                       max_output_size=ss + cs)
        wasm = gzip.decompress(_from_base88(_js_string(w.group("w"))))
    except (zstandard.ZstdError, OSError, EOFError) as exc:
        raise UnpackError(f"viser's client does not decompress: {exc}") from None
    if len(body) != ss + cs or not wasm.startswith(b"\0asm"):
        raise UnpackError(f"viser's client decompressed to {len(body)} bytes, not {ss + cs}, "
                          "or its decoder is not WebAssembly")
    page = html[:m.start()] + "{{HEAD}}" + html[m.end():]
    return body[:ss], body[ss:], wasm, page


GUI_SEND_INTERVAL_MS = 16
"""Shortest interval (ms) between two GUI messages of the served client (viser's: 50 ms).

viser's client sends a control's changes through one throttled sender: the
first at once, then at most one per 50 ms, the latest value when the interval
ends. A slider's final value therefore waited up to 50 ms, and longer when the
page was busy (the timer fired 20-100 ms after a drag's last move here). One
frame (16 ms) instead: mouse drags to redrawn bars, median of 30, 66.5 and
60.4 ms against 98.5 and 87.8 ms for viser's 50 ms, interleaved A/B
(2026-12-21). The server takes the extra messages in its stride: the analysis
is latest-wins."""


def patch_gui_sender(js: str, interval_ms: int = GUI_SEND_INTERVAL_MS) -> str:
    """viser's client JavaScript with its GUI sender's interval set to ``interval_ms``.

    Raises
    ------
    UnpackError
        If the sender is not found exactly once where viser 1.1.1 has it (the
        GUI context's ``updateGuiProps, n = throttledSender(50).send``).
    """
    try:
        return viser_compat.patch_gui_send_interval(js, interval_ms)
    except viser_compat.ViserCompatError as exc:
        raise UnpackError(str(exc)) from None


_LOADER = """<script type="module">
      const w = atob(document.getElementById("viser-zstd").textContent.trim());
      {zstd_wasm} = await WebAssembly.compile(
        Uint8Array.from(w, (c) => c.charCodeAt(0)));
      const app = document.createElement("script");
      app.type = "module";
      app.textContent = document.getElementById("viser-app").textContent;
      document.head.appendChild(app);
    </script>""".replace("{zstd_wasm}", viser_compat.ZSTD_WASM_JS)
"""Publishes the zstd decoder (as viser's loader does), then runs the app's module."""
_UNSAFE = re.compile(r"</script|</style|<!--", re.I)


def plain_page(css: bytes, js: bytes, wasm: bytes, page: str) -> str:
    """viser's page with its CSS, JavaScript and decoder inline as plain text.

    Raises
    ------
    UnpackError
        If the CSS or JavaScript holds text that would end (or change how the
        browser reads) the element it is put in: ``</script``, ``</style``, ``<!--``.
    """
    css_t, js_t = css.decode("utf-8"), js.decode("utf-8")
    if _UNSAFE.search(css_t) or _UNSAFE.search(js_t):
        raise UnpackError("viser's client holds </script, </style or <!--; "
                          "it cannot be put in the page as it is")
    head = (f"<style>{css_t}</style>\n"
            f'    <script type="text/plain" id="viser-zstd">{base64.b64encode(wasm).decode()}'
            "</script>\n"
            f'    <script type="text/plain" id="viser-app">{js_t}</script>\n    {_LOADER}')
    return page.replace("{{HEAD}}", head)


def with_splash(page: str, splash: str) -> str:
    """``page`` with ``splash`` (HTML, :mod:`owpp_dash.views.splash`) first in its ``<body>``.

    Raises
    ------
    UnpackError
        If the page has no ``<body>`` tag.
    """
    m = re.search(r"<body[^>]*>", page)
    if m is None:
        raise UnpackError("viser's page has no <body> to put the splash in")
    return page[:m.end()] + splash + page[m.end():]


def _key(html: bytes, splash: str) -> str:
    try:
        version = metadata.version("viser")
    except metadata.PackageNotFoundError:
        version = "unknown"
    extra = f"{_LOADER}{GUI_SEND_INTERVAL_MS}{splash}".encode()
    digest = hashlib.sha256(html + extra).hexdigest()[:16]
    return f"{version}-{digest}"


def _write(target: Path, html: str, splash: str) -> None:
    css, js, wasm, page = unpack(html)
    try:
        js = patch_gui_sender(js.decode("utf-8")).encode("utf-8")
    except UnpackError as exc:
        log.warning("the served client keeps viser's 50 ms GUI sender: %s", exc)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=target.name + ".", dir=target.parent))
    try:
        # the splash goes into viser's page before the client's code is put into it:
        # the first "<body" is then the page's, never a text inside that code
        page = with_splash(page, splash) if splash else page
        (tmp / "index.html").write_text(plain_page(css, js, wasm, page), encoding="utf-8")
        try:
            os.rename(tmp, target)
        except OSError:
            if not (target / "index.html").is_file():   # not another process's copy
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def prepare(cache_dir: Path | None = None, *, splash: str = "") -> Path | None:
    """The directory of the unpacked client (made on first use), or None if it cannot be made.

    Parameters
    ----------
    cache_dir : Path, optional
        Default: the per-user cache (``$OWPP_CACHE_DIR``, ...).
    splash : str, optional
        HTML put first in the page's body (:func:`owpp_dash.views.splash.splash_html`);
        each splash has its own directory (the key hashes it too).

    The directory is marked as used now and old ones are pruned
    (:mod:`owpp_dash.server.client_cache`).
    """
    from owpp_model.cache_dir import user_cache_dir

    base = (cache_dir if cache_dir is not None else user_cache_dir()) / CLIENT_DIR_NAME
    try:
        raw = stock_index().read_bytes()
        target = base / _key(raw, splash)
        if not (target / "index.html").is_file():
            _write(target, raw.decode("utf-8"), splash)
        client_cache.mark_used(target)
    except (OSError, UnpackError, UnicodeDecodeError) as exc:
        log.warning("serving viser's own client (could not unpack it into %s: %s)", base, exc)
        return None
    try:
        client_cache.prune(base, target)
    except OSError as exc:
        log.warning("could not prune the old unpacked clients in %s: %s", base, exc)
    return target


class Serving:
    """What :func:`serving` did: ``served`` is True once a server was built serving ``root``."""

    def __init__(self, root: Path | None) -> None:
        self.root = root
        self.served = False


@contextlib.contextmanager
def serving(root: Path | None) -> Iterator[Serving]:
    """Within this block a new ``viser.ViserServer`` serves ``root`` instead of viser's build.

    Yields a :class:`Serving` whose ``served`` tells, after the server is built,
    whether it serves ``root`` (not if ``root`` is None or viser no longer builds
    its server the way this expects: the stock client is then served).
    """
    import viser.infra as infra

    state = Serving(root)
    base = getattr(infra, "WebsockServer", None)
    if root is None or not isinstance(base, type):
        yield state
        return

    class _Served(base):  # type: ignore[misc, valid-type]
        def __init__(self, *args: object, **kwargs: object) -> None:
            if kwargs.get("http_server_root") is not None:
                kwargs["http_server_root"] = root
                state.served = True
            super().__init__(*args, **kwargs)  # type: ignore[arg-type]

    with _LOCK:
        infra.WebsockServer = _Served  # type: ignore[misc]
        try:
            yield state
        finally:
            infra.WebsockServer = base  # type: ignore[misc]
    if not state.served:
        log.warning("viser no longer passes http_server_root to infra.WebsockServer; "
                    "serving viser's own client")


def warm(host: str, port: int, root: Path) -> threading.Thread:
    """Request every file of ``root`` once from the server at ``host:port`` (gzip), in a
    daemon thread, so that viser's server has compressed them before the first page.

    Returns the thread (started). Failures are logged, not raised.
    """
    import urllib.request

    loopback = {"0.0.0.0": "127.0.0.1", "::": "::1", "localhost": "127.0.0.1"}
    addr = loopback.get(host, host)
    netloc = f"[{addr}]:{port}" if ":" in addr else f"{addr}:{port}"
    names = sorted(p.name for p in root.iterdir() if p.is_file())

    def run() -> None:
        for name in names:
            req = urllib.request.Request(f"http://{netloc}/{name}",
                                         headers={"Accept-Encoding": "gzip"})
            try:
                with urllib.request.urlopen(req, timeout=30) as resp:
                    resp.read()
            except OSError as exc:
                log.info("warming %s failed: %s", name, exc)
                return

    t = threading.Thread(target=run, name="owpp-client-warm", daemon=True)
    t.start()
    return t
