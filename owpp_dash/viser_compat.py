"""Everything owpp-dash needs from viser beyond its public API, in one place.

viser 1.1.1 does not expose, publicly, the handshake headers of a client, the
dispatch of incoming messages, the state behind a GUI handle, the message
that runs a script in the page, its plotly.js flag or its icon reader; nor
does its client offer a way to change its GUI send interval. The dashboard
needs each of them (see the docstrings below for which module needs what and
why). Every access to a private name of viser (an attribute with a leading
underscore reached on a viser object or module, an import from ``viser._…``,
a global the viser client defines in the page, a pattern of viser's minified
client) is made here and nowhere else in ``owpp_dash``: an upgrade of viser is
checked in this one file and in its canary tests (``tests/test_viser_compat.py``,
which also scans the package for private names used elsewhere).

Version check. viser is pinned ``==1.1.1`` (``pyproject.toml``). Importing
this module with another version raises :class:`UnsupportedViserError`
(an ``ImportError``): two of the private accesses are security guards (the
same-origin check and the input checks of ``owpp_dash.server``), and a guard
that silently stops guarding on an untested viser is worse than a dashboard
that refuses to start. To try another version, change :data:`SUPPORTED_VISER`
(and the pin), then run ``tests/test_viser_compat.py``.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Coroutine
from typing import Any

import viser
from viser import _messages

__all__ = [
    "SUPPORTED_VISER", "UnsupportedViserError", "ViserCompatError", "check_version",
    "messages", "VISER_MUTABLE_JS", "ZSTD_WASM_JS", "GUI_SEND_INTERVAL_MS_VISER",
    "run_javascript", "websock_interface", "element_uuid", "element_state", "input_state",
    "upload_state", "gui_update_handler", "upload_handlers", "gui_server", "websock_server",
    "incoming_dispatch", "set_incoming_dispatch", "prepend_connect_callback",
    "live_connections", "event_loop", "plotly_js_sent", "mark_plotly_js_sent",
    "svg_from_icon", "patch_gui_send_interval",
]

SUPPORTED_VISER = "1.1.1"
"""The one viser version whose internals this module was written against and tested on."""


class UnsupportedViserError(ImportError):
    """The installed viser is not :data:`SUPPORTED_VISER`."""


class ViserCompatError(RuntimeError):
    """A private part of viser is not as this module relies on (an upgrade changed it)."""


def check_version(version: str) -> None:
    """Refuse a viser other than :data:`SUPPORTED_VISER`.

    Parameters
    ----------
    version : str
        ``viser.__version__`` (called with it when this module is imported).

    Raises
    ------
    UnsupportedViserError
        If ``version`` is not :data:`SUPPORTED_VISER`.
    """
    if version != SUPPORTED_VISER:
        raise UnsupportedViserError(
            f"owpp-dash supports viser {SUPPORTED_VISER} only (it uses viser internals, "
            f"gathered in owpp_dash/viser_compat.py), but viser {version} is installed; "
            f"install it with: pip install 'viser=={SUPPORTED_VISER}'")


check_version(viser.__version__)


# ---------------------------------------------------------------- the wire messages
messages = _messages
"""viser's message module ``viser._messages``: the dataclasses of the websocket protocol
(``GuiUpdateMessage``, ``ViewerCameraMessage``, ``FileTransferStartUpload``, …).

``owpp_dash.server.client_input`` checks each decoded message against the
annotations of its class here, and replaces the handlers of some of them."""


# ---------------------------------------------------------------- page globals
VISER_MUTABLE_JS = "window.__viserMutable"
"""The page global viser 1.1.1's client sets to its mutable viewer state
(``client/src/App.tsx``, for its end-to-end tests); its ``sendMessage`` sends a
message as the client does. ``owpp_dash.page.first_paint`` answers through it."""

ZSTD_WASM_JS = "globalThis.__viserZstdWasm"
"""Where viser 1.1.1's loader publishes the compiled zstd decoder the app decodes its
websocket messages with; ``owpp_dash.server.served_client``'s plain page does the same."""


# ---------------------------------------------------------------- page scripts
def websock_interface(gui: Any) -> Any:
    """The websocket interface (server or one connection) of a ``viser.GuiApi``.

    viser 1.1.1: ``GuiApi._websock_interface``, with public ``queue_message``,
    ``register_handler`` and ``unregister_handler``.
    """
    return gui._websock_interface


def run_javascript(target: Any, source: str) -> None:
    """Queue a ``RunJavascriptMessage`` with ``source`` on ``target``'s GUI connection.

    viser 1.1.1 uses this message itself to load plotly.js; it has no public
    way to run a script. ``owpp_dash.page.page_script.run_script`` sends all
    the dashboard's page scripts with it.

    Parameters
    ----------
    target : viser.ViserServer or viser.ClientHandle
        A server's goes to every client, present and future; a client's to that browser.
    source : str
        The script (JavaScript).
    """
    websock_interface(target.gui).queue_message(_messages.RunJavascriptMessage(source=source))


def plotly_js_sent(gui: Any) -> bool:
    """Whether viser thinks it has sent plotly.js on ``gui`` (its ``GuiApi._setup_plotly_js``).

    viser 1.1.1's ``add_plotly`` sends its full plotly.js (4.6 MB) unless this
    flag is set; ``owpp_dash.page.plotly_bundle`` sends the basic bundle and sets it.

    Raises
    ------
    ViserCompatError
        If this viser has no such flag: the page would get both bundles.
    """
    if not hasattr(gui, "_setup_plotly_js"):
        raise ViserCompatError("viser no longer has GuiApi._setup_plotly_js; "
                               "owpp_dash.page.plotly_bundle must follow how it loads plotly.js")
    return bool(gui._setup_plotly_js)


def mark_plotly_js_sent(gui: Any) -> None:
    """Tell viser plotly.js was sent on ``gui``, so its ``add_plotly`` sends none (see
    :func:`plotly_js_sent`)."""
    plotly_js_sent(gui)
    gui._setup_plotly_js = True


# ---------------------------------------------------------------- GUI handles
def element_state(handle: Any) -> Any:
    """The state behind a GUI handle (viser 1.1.1: ``handle._impl``: ``uuid``, ``value``,
    ``props``, ``is_button``), read by the input checks of ``owpp_dash.server.client_input``."""
    return handle._impl


def element_uuid(handle: Any) -> str:
    """The id viser's client knows a GUI element by (``handle._impl.uuid``).

    A page script finds or answers to the element with it
    (``owpp_dash.page.first_paint``, ``owpp_dash.views.share_view``)."""
    return element_state(handle).uuid


def input_state(gui: Any, uuid: str) -> Any | None:
    """The state of the input element ``uuid`` of ``gui`` (None: no such input).

    viser 1.1.1: ``GuiApi._gui_input_handle_from_uuid[uuid]._impl``, the
    lookup its own ``GuiUpdateMessage`` handler makes."""
    handle = gui._gui_input_handle_from_uuid.get(uuid)
    return None if handle is None else element_state(handle)


def upload_state(gui: Any, transfer_uuid: str) -> dict[str, Any] | None:
    """viser's record of an upload in progress (``GuiApi._current_file_upload_states``:
    ``transferred_bytes``, ``total_bytes``), None if unknown."""
    return gui._current_file_upload_states.get(transfer_uuid)


def gui_update_handler(gui: Any) -> Callable[[int, Any], Coroutine[Any, Any, None]]:
    """viser's registered handler of ``GuiUpdateMessage`` on ``gui``
    (``GuiApi._handle_gui_updates``), to be unregistered and wrapped."""
    return gui._handle_gui_updates


def upload_handlers(gui: Any) -> tuple[tuple[type, Callable[[int, Any], None]], ...]:
    """viser's registered upload handlers of ``gui``, as (message class, handler) pairs
    (``GuiApi._handle_file_transfer_start`` and ``_handle_file_transfer_part``)."""
    return ((_messages.FileTransferStartUpload, gui._handle_file_transfer_start),
            (_messages.FileTransferPart, gui._handle_file_transfer_part))


def gui_server(gui: Any) -> Any | None:
    """The ``viser.ViserServer`` a ``GuiApi`` belongs to (None if it has no websocket server).

    viser 1.1.1: ``GuiApi._owner`` is the server, or a ``ClientHandle`` whose
    ``_viser_server`` is."""
    owner = gui._owner
    server = getattr(owner, "_viser_server", owner)
    return server if hasattr(server, "_websock_server") else None


# ---------------------------------------------------------------- the websocket server
def websock_server(server: Any) -> Any:
    """The websocket server of a ``viser.ViserServer`` (``ViserServer._websock_server``)."""
    return server._websock_server


def incoming_dispatch(iface: Any) -> Callable[[int, Any], Coroutine[Any, Any, None]]:
    """The coroutine that hands each decoded message of ``iface`` to its handlers.

    viser 1.1.1: ``WebsockMessageHandler._handle_incoming_message``, looked
    up on the instance for every message, so an instance attribute replaces
    it (:func:`set_incoming_dispatch`). ``owpp_dash.server.client_input``
    checks every message's shape in front of it."""
    return iface._handle_incoming_message


def set_incoming_dispatch(iface: Any,
                          dispatch: Callable[[int, Any], Coroutine[Any, Any, None]]) -> None:
    """Make ``dispatch`` the message dispatch of ``iface`` (see :func:`incoming_dispatch`)."""
    iface._handle_incoming_message = dispatch


def prepend_connect_callback(ws: Any, callback: Callable[[Any], None]) -> None:
    """Call ``callback(connection)`` first when the websocket server ``ws`` accepts a
    connection, before the connection's first message is dispatched.

    viser 1.1.1: ``WebsockServer._client_connect_cb``, called in order with the
    new ``WebsockClientConnection`` (the public ``on_client_connect`` appends)."""
    ws._client_connect_cb.insert(0, callback)


def live_connections(server: Any) -> dict[int, Any] | None:
    """The open websocket connections of a ``viser.ViserServer`` by client id (None if
    viser keeps none where 1.1.1 does).

    viser 1.1.1: ``ViserServer._websock_server._live_connections``, each a
    ``websockets`` ``ServerConnection`` (``.request.headers``, ``.close``). viser's
    ``ClientHandle`` does not expose the handshake's headers;
    ``owpp_dash.server.origin`` reads ``Origin`` and ``Host`` here and closes refused ones."""
    return getattr(getattr(server, "_websock_server", None), "_live_connections", None)


def event_loop(server: Any) -> Any:
    """The asyncio loop a ``viser.ViserServer`` runs its websocket on (``_event_loop``)."""
    return server._event_loop


# ---------------------------------------------------------------- icons
def svg_from_icon(icon: Any) -> str:
    """The SVG of a ``viser.Icon`` (``viser._icons.svg_from_icon``, cached per icon).

    viser reads each icon from its zip archive on first use;
    ``owpp_dash.server.warmup`` reads the dashboard's icons at start."""
    from viser._icons import svg_from_icon as read

    return read(icon)


# ---------------------------------------------------------------- the client bundle
GUI_SEND_INTERVAL_MS_VISER = 50
"""The interval (ms) of viser 1.1.1's throttled GUI message sender in its client."""
_SENDER_RE = re.compile(r"(\.guiActions\.updateGuiProps,[\w$]+=[\w$]+\()50(\)\.send,)")


def patch_gui_send_interval(js: str, interval_ms: int) -> str:
    """viser's minified client JavaScript with its GUI sender's interval set to ``interval_ms``.

    viser 1.1.1's GUI context sends control changes through
    ``updateGuiProps, n = throttledSender(50).send``; viser has no option for
    it. ``owpp_dash.server.served_client`` serves its page with a one-frame interval.

    Raises
    ------
    ViserCompatError
        If the sender is not found exactly once.
    """
    found = _SENDER_RE.findall(js)
    if len(found) != 1:
        raise ViserCompatError(f"viser's GUI message sender (throttled at "
                               f"{GUI_SEND_INTERVAL_MS_VISER} ms) was found "
                               f"{len(found)} times, not once")
    return _SENDER_RE.sub(lambda m: f"{m.group(1)}{int(interval_ms)}{m.group(2)}", js)
