"""What a browser may change: only the *value* of an input, and only to a value it offers.

viser 1.1.1 applies every property a client names in a ``GuiUpdateMessage``
to the handle (``setattr`` on its state: ``min``, ``options``, ``visible``, even
internal fields), and casts a value with the handle's type, so a hand-crafted
client could set its Pw slider to NaN, a dropdown to an option that does not
exist (KeyError tracebacks downstream) or overwrite the slider's range (it
"killed" its own Pw slider). The real page only ever sends ``{"value": v}``
(``client/src/ControlPanel/Generated.tsx``, ``Button.tsx``, ``ButtonGroup.tsx``).

:func:`refusal` (pure) says why an update is refused, or None; :func:`guard`
puts it in front of viser's handler of one GUI (a browser's ``client.gui``):
a refused message is dropped and logged, the handle keeps its value, nothing
else happens.
"""

from __future__ import annotations

import logging
import math
from typing import Any

from viser import _messages

__all__ = ["refusal", "guard"]

log = logging.getLogger(__name__)


def _prop(state: Any, name: str) -> Any:
    """A property of a handle state (``state.props.<name>`` in viser 1.1.1), else None."""
    props = getattr(state, "props", None)
    if props is not None and hasattr(props, name):
        return getattr(props, name)
    return getattr(state, name, None)


def _number_refusal(state: Any, value: Any) -> str | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"value {value!r} is not a number"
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
        ``handle._impl`` of the element: its current ``value``, and
        ``options`` / ``min`` / ``max`` in ``state.props`` (or on ``state``).
    updates : dict
        The message's ``updates``.

    Returns
    -------
    str or None
    """
    if set(updates) != {"value"}:
        return f"a client may change only an element's value, not {sorted(updates)}"
    value, current = updates["value"], state.value
    options = _prop(state, "options")
    if options is not None and not isinstance(current, tuple):      # dropdown, button group
        return None if value in tuple(options) else f"{value!r} is not one of the options"
    if isinstance(current, bool):
        return None if isinstance(value, bool) else f"value {value!r} is not true/false"
    if isinstance(current, (int, float)):
        return _number_refusal(state, value)
    if isinstance(current, str):
        return None if isinstance(value, str) else f"value {value!r} is not text"
    return None                                                        # buttons, uploads, …


def guard(gui: Any) -> None:
    """Put :func:`refusal` in front of viser's ``GuiUpdateMessage`` handler of ``gui``."""
    iface = gui._websock_interface
    original = gui._handle_gui_updates

    async def checked(client_id: int, message: _messages.GuiUpdateMessage) -> None:
        handle = gui._gui_input_handle_from_uuid.get(message.uuid)
        state = None if handle is None else handle._impl
        if state is not None:
            if state.is_button and _prop(state, "options") is None:
                why = (None if set(message.updates) == {"value"}
                       else f"a client may only press a button, not set {sorted(message.updates)}")
            else:
                why = refusal(state, dict(message.updates))
            if why is not None:
                log.warning("client %s: update of %r refused: %s", client_id,
                            _prop(state, "label") or message.uuid, why)
                return
        await original(client_id, message)

    iface.unregister_handler(_messages.GuiUpdateMessage, original)
    iface.register_handler(_messages.GuiUpdateMessage, checked)
