"""What a browser may send: messages of the declared shape, and only values its page offers.

viser 1.1.1 trusts what a client sends. It applies every property a client
names in a ``GuiUpdateMessage`` to the handle (``setattr`` on its state:
``min``, ``options``, ``visible``, even internal fields), and casts a value
with the handle's type, so a hand-crafted client could set its Pw slider to
NaN, a dropdown to an option that does not exist (KeyError tracebacks
downstream) or overwrite the slider's range (it "killed" its own Pw slider).
Nor does it check a decoded message's fields against their declared types: a
list where an id belongs raises ``TypeError: unhashable type`` in every GUI
handler (an asyncio "Task exception was never retrieved"), and a camera
report with a NaN position poisons the client's camera, so the next
re-framing of the diagram raises in the thread pool and stops the scene's
update loop. The real page only ever sends ``{"value": v}``
(``client/src/ControlPanel/Generated.tsx``, ``Button.tsx``,
``ButtonGroup.tsx``) and finite camera poses.

Two checks, both pure, both refusing with a reason for the log:

* :func:`shape_refusal`: a message's fields against their annotations in
  viser's message classes (:data:`owpp_dash.viser_compat.messages`: text
  where text is declared, finite floats of at most
  :data:`MAX_FLOAT`, ints of at most :data:`MAX_INT`, dicts keyed by text,
  tuples of the declared length, literals among their values; strings of at
  most :data:`MAX_TEXT` characters; camera images of at most
  :data:`MAX_IMAGE_PX` pixels a side);
* :func:`refusal`: a ``GuiUpdateMessage`` against the handle it names (only
  ``value``, of the handle's type, finite and in range, among the options).

:func:`guard_server` puts the shape check in front of every handler of a
server and of each connection it accepts from then on; :func:`guard` puts
:func:`refusal` in front of one GUI's (a browser's ``client.gui``) update
handler, and guards the GUI's connection and its server too. A refused
message is dropped and logged as a warning; nothing else happens.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import typing
from typing import Any, Literal, Union

from owpp_dash import viser_compat
from owpp_dash.viser_compat import messages as wire

__all__ = ["refusal", "shape_refusal", "guard", "guard_server",
           "upload_refusal", "MAX_FLOAT", "MAX_INT", "MAX_TEXT", "MAX_IMAGE_PX", "MAX_UPLOAD_BYTES"]

log = logging.getLogger(__name__)

MAX_FLOAT = 1e9
"""Largest magnitude of a float field of a client's message (camera coordinates, rays, ...)."""
MAX_INT = 2**31 - 1
"""Largest magnitude of an int field (indices, sizes, part counts)."""
MAX_TEXT = 10_000
"""Longest text a client may send in one field or value (ids, typed numbers, the page's link)."""
MAX_IMAGE_PX = 100_000
"""Largest camera image side a client may report (px)."""
MAX_UPLOAD_BYTES = 1 << 20
"""Largest file a client may upload (bytes; the page's only upload is a settings JSON)."""

_CHECKED = "_owpp_client_input_checked"


# ---------------------------------------------------------------- message shapes
@functools.cache
def _fields(cls: type) -> tuple[tuple[str, Any], ...]:
    hints = typing.get_type_hints(cls)
    return tuple((f.name, hints.get(f.name, Any)) for f in dataclasses.fields(cls))


def _scalar_refusal(value: Any, ann: Any) -> str | None:
    """Why ``value`` is not the scalar ``ann`` (bool, int, float, str, bytes, None)."""
    if ann is type(None):
        return None if value is None else "is not None"
    if ann is bool:
        return None if isinstance(value, bool) else "is not true/false"
    if ann is str or ann is bytes:
        if not isinstance(value, ann):
            return f"is not {'text' if ann is str else 'bytes'}"
        too_long = ann is str and len(value) > MAX_TEXT
        return f"is longer than {MAX_TEXT} characters" if too_long else None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return "is not a number"
    if ann is int and not isinstance(value, int):
        return "is not an integer"
    bound = MAX_INT if ann is int else MAX_FLOAT
    return None if math.isfinite(value) and abs(value) <= bound else f"is not finite or beyond ±{bound:g}"


def _tuple_refusal(value: Any, args: tuple[Any, ...]) -> str | None:
    if not isinstance(value, (tuple, list)):
        return "is not a list"
    arms = (args[0],) * len(value) if len(args) == 2 and args[1] is Ellipsis else args
    if len(arms) != len(value):
        return f"has {len(value)} entries, not {len(arms)}"
    return next((f"[{i}] {w}" for i, (v, a) in enumerate(zip(value, arms, strict=True))
                 if (w := _type_refusal(v, a))), None)


def _type_refusal(value: Any, ann: Any) -> str | None:
    """Why ``value`` does not fit the annotation ``ann`` (None: it fits)."""
    origin, args = typing.get_origin(ann), typing.get_args(ann)
    if ann in (type(None), bool, int, float, str, bytes):
        return _scalar_refusal(value, ann)
    if origin is Literal:
        ok = any(type(value) is type(a) and value == a for a in args)
        return None if ok else "is not one of the allowed words"
    if origin is Union:
        whys = [_type_refusal(value, a) for a in args]
        return None if None in whys else next(w for w in whys if w)
    if origin is tuple:
        return _tuple_refusal(value, args)
    if origin is dict:
        if not isinstance(value, dict):
            return "is not a mapping"
        if args and args[0] is str and not all(isinstance(k, str) for k in value):
            return "has keys that are not text"
    return None                                   # Any, or an annotation not checked here


def shape_refusal(message: Any) -> str | None:
    """Why a client's decoded message does not have its declared shape (None: it has).

    Parameters
    ----------
    message : viser message
        As viser's ``Message.deserialize`` returns it (floats cast, lists made tuples).

    Returns
    -------
    str or None
    """
    cls = type(message)
    if not dataclasses.is_dataclass(cls):
        return None
    for name, ann in _fields(cls):
        why = _type_refusal(getattr(message, name, None), ann)
        if why is not None:
            return f"{cls.__name__}.{name} {why}"
    if isinstance(message, wire.ViewerCameraMessage) and not (
            0 <= message.image_width <= MAX_IMAGE_PX and 0 <= message.image_height <= MAX_IMAGE_PX):
        return f"camera image {message.image_width}×{message.image_height} px is beyond {MAX_IMAGE_PX} px"
    return None


def _check_dispatch(iface: Any) -> None:
    """Drop a message failing :func:`shape_refusal` before ``iface`` hands it to any handler."""
    if getattr(iface, _CHECKED, False):
        return
    dispatch = viser_compat.incoming_dispatch(iface)

    async def checked(client_id: int, message: Any) -> None:
        why = shape_refusal(message)
        if why is not None:
            log.warning("client %s: message refused: %s", client_id, why)
            return
        await dispatch(client_id, message)

    viser_compat.set_incoming_dispatch(iface, checked)
    setattr(iface, _CHECKED, True)


def guard_server(server: Any) -> None:
    """Check the shape of every message ``server`` and its later connections receive.

    Idempotent. ``server`` is a ``viser.ViserServer``; a connection is guarded
    as it opens, before its first message.
    """
    ws = viser_compat.websock_server(server)
    if getattr(ws, _CHECKED, False):
        return
    _check_dispatch(ws)
    viser_compat.prepend_connect_callback(ws, _check_dispatch)


# ---------------------------------------------------------------- GUI values
def _prop(state: Any, name: str) -> Any:
    """A property of a handle state (``state.props.<name>`` in viser 1.1.1), else None."""
    props = getattr(state, "props", None)
    if props is not None and hasattr(props, name):
        return getattr(props, name)
    return getattr(state, name, None)


def _number_refusal(state: Any, value: Any) -> str | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"value {value!r:.80} is not a number"
    if not math.isfinite(value):
        return f"value {value!r} is not finite"
    lo, hi = _prop(state, "min"), _prop(state, "max")
    if lo is not None and value < lo or hi is not None and value > hi:
        return f"value {value!r} is outside [{lo}, {hi}]"
    return None


def refusal(state: Any, updates: dict[str, Any]) -> str | None:
    """Why a client's update of a GUI element must be refused (None: accept it).

    Parameters
    ----------
    state : viser handle state
        The element's state (:func:`owpp_dash.viser_compat.element_state`): its current ``value``, and
        ``options`` / ``min`` / ``max`` in ``state.props`` (or on ``state``).
    updates : dict
        The message's ``updates``.

    Returns
    -------
    str or None
    """
    if not isinstance(updates, dict) or set(updates) != {"value"}:
        keys = sorted(map(repr, updates)) if isinstance(updates, dict) else type(updates).__name__
        return f"a client may change only an element's value, not {keys}"
    value, current = updates["value"], state.value
    options = _prop(state, "options")
    if options is not None and not isinstance(current, tuple):      # dropdown, button group
        ok = isinstance(value, str) and value in tuple(options)
        return None if ok else f"{value!r:.80} is not one of the options"
    if isinstance(current, bool):
        return None if isinstance(value, bool) else f"value {value!r:.80} is not true/false"
    if isinstance(current, (int, float)):
        return _number_refusal(state, value)
    if isinstance(current, str):
        if not isinstance(value, str):
            return f"value {value!r:.80} is not text"
        return None if len(value) <= MAX_TEXT else f"a text of {len(value)} characters (at most {MAX_TEXT})"
    return None                                                        # buttons, uploads, …


def guard(gui: Any) -> None:
    """Put :func:`refusal` in front of viser's ``GuiUpdateMessage`` handler of ``gui``.

    Also checks the shape of every message of ``gui``'s connection and of its
    server (:func:`guard_server`), for a caller that has not done so.
    """
    iface = viser_compat.websock_interface(gui)
    _check_dispatch(iface)
    server = viser_compat.gui_server(gui)
    if server is not None:
        guard_server(server)
    original = viser_compat.gui_update_handler(gui)

    async def checked(client_id: int, message: wire.GuiUpdateMessage) -> None:
        uuid = message.uuid
        state = viser_compat.input_state(gui, uuid) if isinstance(uuid, str) else None
        if state is not None:
            if state.is_button and _prop(state, "options") is None:
                ok = isinstance(message.updates, dict) and set(message.updates) == {"value"}
                why = None if ok else "a client may only press a button, not set other properties"
                if ok and not isinstance(state.value, bool):
                    why = "an upload's value comes only from a file transfer"
            else:
                why = refusal(state, message.updates)
            if why is not None:
                log.warning("client %s: update of %r refused: %s", client_id,
                            _prop(state, "label") or uuid, why)
                return
        elif not isinstance(uuid, str):
            return
        await original(client_id, message)

    iface.unregister_handler(wire.GuiUpdateMessage, original)
    iface.register_handler(wire.GuiUpdateMessage, checked)
    _guard_uploads(gui)


# ---------------------------------------------------------------- uploads
def upload_refusal(gui: Any, message: Any) -> str | None:
    """Why a client's upload message to ``gui`` must be refused (None: accept it).

    A transfer must name an upload button of ``gui`` (viser would otherwise set
    any element's value to the uploaded file) and stay within
    :data:`MAX_UPLOAD_BYTES` in all its parts.
    """
    if isinstance(message, wire.FileTransferStartUpload):
        state = viser_compat.input_state(gui, message.source_component_uuid)
        value = getattr(state, "value", None) if state is not None else None
        if state is None or isinstance(value, (bool, int, float, str, tuple)):
            return "the transfer does not name an upload button"
        size, parts = message.size_bytes, message.part_count
        if not (0 <= size <= MAX_UPLOAD_BYTES and 0 <= parts <= size):
            return (f"{message.size_bytes} bytes in {message.part_count} parts "
                    f"(at most {MAX_UPLOAD_BYTES} bytes)")
        return None
    state = viser_compat.upload_state(gui, message.transfer_uuid)
    if state is not None and state["transferred_bytes"] + len(message.content) > state["total_bytes"]:
        return "the parts exceed the declared size"
    return None


def _guard_uploads(gui: Any) -> None:
    iface = viser_compat.websock_interface(gui)
    for cls, original in viser_compat.upload_handlers(gui):
        def checked(client_id: int, message: Any, original: Any = original) -> None:
            why = upload_refusal(gui, message)
            if why is not None:
                log.warning("client %s: upload refused: %s", client_id, why)
                return
            original(client_id, message)

        iface.unregister_handler(cls, original)
        iface.register_handler(cls, checked)
