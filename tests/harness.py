"""Drive dashboard sessions in-process: a real viser server, a client without a browser.

:class:`Harness` starts :class:`owpp_dash.server.app.DashboardApp` on a free port of
127.0.0.1 in this process. :meth:`Harness.connect` opens a websocket
connection the way the browser does (viser's ``viser-v<version>`` subprotocol),
so the server builds a real :class:`owpp_dash.session.session.Session` for it on
``client.gui``. The returned :class:`Client`:

* **sets controls** by sending the browser's own ``GuiUpdateMessage``; viser
  then runs the session's callbacks on its thread pool, overlapping and out
  of order, exactly as for a browser;
* **waits on conditions** (:meth:`Client.wait_for`, :meth:`Client.settle`):
  every wait polls a predicate against a deadline; nothing sleeps a fixed time;
* **reads what the page would show** from the session's handles (figure specs,
  markdown, uPlot data) and from the messages the server sent to this
  connection (decoded from viser's wire format: notifications, downloads).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import msgspec
import viser
import websockets.sync.client
import zstandard

from owpp_dash import figures as fg
from owpp_dash.controls import panel as ctl
from owpp_dash.page import first_paint
from owpp_dash.pipeline import analysis as pa
from owpp_dash.server.app import DashboardApp
from owpp_dash.session.session import Session

__all__ = ["Harness", "Client", "harness"]


def _decode(raw: bytes) -> list[dict[str, Any]]:
    """The messages of one server -> client websocket frame (binary buffers left out).

    Layout (viser's hybrid format): 8 bytes decompressed size, 8 bytes
    compressed size, the zstd-compressed msgpack of ``{"messages": [...]}``,
    then raw aligned binary buffers (numpy arrays), which are not decoded.
    """
    n_inner = int.from_bytes(raw[0:8], "little")
    n_comp = int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16:16 + n_comp],
                                                    max_output_size=n_inner)
    return list(msgspec.msgpack.decode(inner)["messages"])


class Client:
    """One connection to the harness's server and the session built for it.

    Attributes
    ----------
    session : owpp_dash.session.session.Session
    types : dict of str to int
        How many messages of each type the server sent to this connection.
    notifications : list of (title, body)
        Notifications received (in order).
    downloads : dict of str to bytes
        Files received, by file name (complete transfers only).
    """

    answers_first_paint = True
    """Say "painted" when the server asks (:mod:`owpp_dash.page.first_paint`), as a page does."""

    def __init__(self, url: str, session_of: Callable[[], Session]) -> None:
        self._ws = websockets.sync.client.connect(
            url, subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            max_size=None, compression=None, open_timeout=30)
        self._cond = threading.Condition()
        self.types: dict[str, int] = {}
        self.notifications: list[tuple[str, str]] = []
        self.downloads: dict[str, bytes] = {}
        self._transfers: dict[str, dict[str, Any]] = {}
        self._fence = 0
        self._closed = False
        self._reader = threading.Thread(target=self._read, name="harness-client", daemon=True)
        self._reader.start()
        # viser counts a client as connected after its first camera report.
        self._ws.send(msgspec.msgpack.encode({
            "type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0),
            "position": (0.0, 0.0, 5.0), "fov": 0.9, "near": 0.01, "far": 1000.0,
            "image_height": 1000, "image_width": 480, "look_at": (0.0, 0.0, 0.0),
            "up_direction": (0.0, 0.0, 1.0)}))
        self.session = session_of()
        self.controls = self.session.controls
        self.views = self.session.views
        self.fence_box = self.session.client.gui.add_text("harness fence", "", visible=False)
        """The hidden text box :meth:`sync` uses as fence (the dashboard never touches it)."""

    # ------------------------------------------------------------ receiving
    def _read(self) -> None:
        try:
            for raw in self._ws:
                if isinstance(raw, bytes):
                    self._on_messages(_decode(raw))
        except websockets.exceptions.ConnectionClosed:
            pass

    def _on_messages(self, messages: list[dict[str, Any]]) -> None:
        with self._cond:
            for m in messages:
                t = m.get("type", "?")
                self.types[t] = self.types.get(t, 0) + 1
                if t == "LocalStorageGetItemRequestMessage":   # a browser answers in order
                    self._ws.send(msgspec.msgpack.encode({
                        "type": "LocalStorageGetItemResponseMessage", "value": None,
                        "error": None, "request_uuid": m["request_uuid"]}))
                elif (t == "RunJavascriptMessage" and self.answers_first_paint
                      and first_paint.ack_uuid(m["source"])):
                    self._ws.send(msgspec.msgpack.encode({   # as the page says it painted
                        "type": "GuiUpdateMessage", "uuid": first_paint.ack_uuid(m["source"]),
                        "updates": {"value": first_paint.PAINTED}}))
                elif t == "NotificationShowMessage":
                    self.notifications.append((m["props"]["title"], m["props"]["body"]))
                elif t == "FileTransferStartDownload":
                    self._transfers[m["transfer_uuid"]] = {"name": m["filename"], "parts": {},
                                                           "count": m["part_count"]}
                elif t == "FileTransferPart" and m["transfer_uuid"] in self._transfers:
                    tr = self._transfers[m["transfer_uuid"]]
                    tr["parts"][m["part_index"]] = bytes(m["content"])
                    if len(tr["parts"]) == tr["count"]:
                        self.downloads[tr["name"]] = b"".join(
                            tr["parts"][k] for k in range(tr["count"]))
            self._cond.notify_all()

    # -------------------------------------------------------------- sending
    def send(self, handle: Any, value: Any) -> None:
        """Send what the browser sends when the user changes ``handle`` to ``value``.

        For a button pass ``True``; for a button group the clicked label.
        """
        msg = {"type": "GuiUpdateMessage", "uuid": handle._impl.uuid,
               "updates": {"value": value}}
        self._ws.send(msgspec.msgpack.encode(msg))

    def sync(self, *, timeout: float = 30.0) -> None:
        """Wait until the server has applied every message sent so far.

        The server handles one connection's messages in order; so once a
        unique value sent last has arrived, so has everything before it. The
        fence is a hidden text box of the harness's own (:attr:`fence_box`),
        which no code of the dashboard reads or writes: a control as fence
        (it was the simulated time's box) could be rewritten by the server
        (a link, a file or a lesson being applied in viser's callback pool)
        after the fence text arrived, and the fence then never closed.
        """
        h = self.fence_box
        self._fence += 1
        v = f"fence {self._fence}"
        self.send(h, v)
        self.wait_for(lambda: h.value == v, timeout=timeout,
                      what="the server to apply the messages sent")

    def set(self, handle: Any, value: Any, *, timeout: float = 10.0) -> None:
        """:meth:`send`, then wait until the server holds the value."""
        self.send(handle, value)
        if not handle._impl.is_button:
            self.wait_for(lambda: handle.value == type(handle.value)(value), timeout=timeout,
                          what=f"{handle.label!r} to become {value!r}")

    def click(self, handle: Any, label: str | None = None) -> None:
        """Click a button (``label`` for a button group)."""
        self.send(handle, True if label is None else label)

    # -------------------------------------------------------------- waiting
    def wait_for(self, predicate: Callable[[], Any], *, timeout: float = 30.0,
                 what: str = "condition") -> Any:
        """Poll ``predicate`` until it returns a truthy value; return that value.

        Raises
        ------
        TimeoutError
            Naming ``what`` after ``timeout`` seconds.
        """
        deadline = time.monotonic() + timeout
        while True:
            value = predicate()
            if value:
                return value
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
            with self._cond:
                self._cond.wait(0.005)

    def settle(self, *, simulation: bool = True, timeout: float = 60.0) -> pa.Analysis | pa.Infeasible:
        """Wait until the shown analysis is the one of the controls' current values.

        First :meth:`sync`; then the condition: viser's callback pool has no
        queued callback, the session's latest request carries exactly what the
        controls hold now, its result is stored for those inputs, and the
        analysis worker is idle (so the renderer has written every handle);
        with ``simulation=True`` also the simulation worker.
        """
        self.sync()
        pool = self.session.client.gui._thread_executor

        def done() -> Any:
            if not pool._work_queue.empty():  # type: ignore[attr-defined]
                return None
            inputs = ctl.read_inputs(self.controls)
            display = ctl.read_display(self.controls)
            snap = self.session.model.snapshot()
            if (snap.request is None or snap.request.inputs != inputs
                    or snap.request.display != display):
                return None
            if snap.result is None or snap.result.inputs != inputs:
                return None
            jobs = self.session.jobs
            if not jobs.analysis.wait_idle(0.0):
                return None
            if simulation and not jobs.simulation.wait_idle(0.0):
                return None
            return snap.result
        return self.wait_for(done, timeout=timeout, what="the analysis of the current controls")

    def wait_sim(self, text: str, *, timeout: float = 60.0) -> str:
        """Wait until the run status contains ``text`` and the simulation is idle."""
        def done() -> Any:
            s = self.controls.run_status.content
            return s if text in s and self.session.jobs.simulation.wait_idle(0.0) else None
        return self.wait_for(done, timeout=timeout, what=f"run status {text!r}")

    # -------------------------------------------------------------- reading
    def figure(self, name: str) -> dict[str, Any]:
        """The plotly spec a view shows (``fig_ctrl``, ``fig_obs``, ``fig_eig``, ``fig_sweep``)."""
        fig = getattr(self.views, name).figure
        assert isinstance(fig, fg.PrebuiltFigure), f"{name} shows no prebuilt figure"
        return fig.spec

    def bars(self, name: str = "fig_ctrl") -> tuple[list[Any], list[float], dict[str, Any]]:
        """x, y and ``layout.meta`` of a bar figure."""
        spec = self.figure(name)
        trace = spec["data"][0]
        return list(trace["x"]), [float(v) for v in trace["y"]], spec["layout"]["meta"]

    def close(self) -> None:
        """Close the connection (the server then closes the session)."""
        self._ws.close()
        self._reader.join(5)


class Harness:
    """A dashboard server in this process, with helpers to connect clients."""

    def __init__(self) -> None:
        # No browser here: viser's own page, nothing unpacked into the user's cache.
        self.app = DashboardApp(host="127.0.0.1", port=0, stock_client=True)
        self.url = f"ws://127.0.0.1:{self.app.port}"
        self._lock = threading.Lock()
        self._clients: list[Client] = []
        self._connections = 0

    def connect(self, cls: type[Client] = Client) -> Client:
        """A new connection (a ``cls``, e.g. a :class:`Client` subclass) and its session."""
        with self._lock:
            # viser numbers connections 0, 1, 2, ... per server; this harness
            # connects one at a time, so the next id is the number made so far.
            cid = self._connections
            self._connections += 1
            c = cls(self.url, lambda: self.app.wait_for_session(cid))
            self._clients.append(c)
        return c

    def close(self) -> None:
        """Close every client and stop the server."""
        for c in self._clients:
            c.close()
        self.app.close()


@contextmanager
def harness() -> Iterator[Harness]:
    """A :class:`Harness` that is closed afterwards."""
    h = Harness()
    try:
        yield h
    finally:
        h.close()
